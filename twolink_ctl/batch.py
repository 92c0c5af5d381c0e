r"""Ensembles: many runs of one diagram as one integration.

:func:`simulate_batch` runs N *members* (the points of a parameter grid or
of a Monte Carlo draw) of one law as one
:func:`control.input_output_response` of one system whose right-hand side
evaluates the diagram's blocks for all members at once: the members' states
are stacked (state ``k`` of member ``i`` at ``k N + i``), the numbers a
point changes (gains, the real arm's and the controller's arm, a law's own
parameters) are arrays of shape ``(N,)``, and each block is evaluated once
per call on rows of ``N`` values, in the execution order of the compiled
diagram (:mod:`twolink_ctl.compiled`).  The equations are the package's own
(:mod:`twolink_ctl.dynamics`' ``*_entries`` functions and the laws' torque
functions, which take rows of arrays as they take floats).  NumPy then does
N arms per call for little more than the price of one.

The rows returned are those of :func:`twolink_ctl.sweep` (a
:class:`~twolink_ctl.SweepResult`), with two differences a batch implies:
``nfev`` is the number of right-hand-side calls of the batch while the
member ran (each call evaluates every member once), and ``wall_time`` is
the member's share of its chunk's time.

Tolerances are the member's, not the stack's
--------------------------------------------

SciPy's step-size control accepts a step when the *RMS* over all components
of ``error / (atol + rtol |y|)`` is below one.  Over a stack of N members
that RMS is ``sqrt(mean_i r_i^2)`` of the members' own norms ``r_i``: one
member may make ``sqrt(N)`` times the error its tolerance allows while the
others make none, and a batch of 1,000 would then be some 30 times less
accurate than each of its runs alone.  The rule here:

* explicit Runge-Kutta methods (``RK23``, ``RK45``, ``DOP853``; the
  default) take the error norm **member by member** and accept a step when
  the worst member's norm is below one: every member meets, on every step,
  the criterion it meets when run alone, and the step is the one its
  hardest member needs;
* implicit methods (``Radau``, ``BDF``), whose norm is not exposed, get
  ``rtol / sqrt(N)`` and ``atol / sqrt(N)``, which bounds every member's
  norm by one as well; their Jacobian is block-diagonal
  (``jac_sparsity``): one ``6 x 6`` block per member, so that a stiff batch
  costs linear in N, not a dense ``6N x 6N`` factorisation.

``LSODA``, the scenarios' default, switches to a dense Jacobian when it
meets stiffness; a batch of a scenario that names it runs ``DOP853`` at
the scenario's tolerances instead (every member within 1e-8 rad of its own
run; the tests and the benchmark measure it).

A member that diverges or uses up its budget
--------------------------------------------

After every accepted step each running member is checked against the
bounds of its own run (:func:`~twolink_ctl.simulation.divergence_bounds`:
a state, a tracking error, a non-finite value) and its budget of
right-hand-side calls (``max_steps``).  A member that crossed is *frozen*:
the time it crossed is found on the step's interpolant (bisection), its
samples end there, its derivative is zero from then on and its error
takes no part in the step-size control, so that the others go on as if it
had never been there.  Its row says ``diverged`` or ``stopped`` with the
time and reason its own run gives.

Chunks and workers
------------------

Members run in chunks (:data:`CHUNK` by default: arrays of a few thousand
values stay in the processor's cache, and a chunk's hardest member sets
the steps of that chunk only); chunks go to joblib's workers or a Dask
cluster as a sweep's points do.  A chunk's members are always the same for
the same points and ``chunk``, so a batch gives the same numbers wherever
its chunks run.

Laws that take one member at a time
-----------------------------------

The built-in laws of Example 3.4-1 are written on entries and take rows of
members as they take floats.  A law of one's own is tried once on the
batch's first call, all members at once against member by member; one that
does not take rows (a matrix product on 2-vectors, ``M(q) @ a``) is called
member by member by :func:`integrate_batch` (correct, at a member's cost
per call), and :func:`simulate_batch` runs its members one run each, as a
sweep does, which is then faster.

Stiff members
-------------

An explicit method pays for a stiff member with small steps for its whole
chunk.  A stiff study asks for ``method="Radau"`` or ``"BDF"``: their
Jacobian is block-diagonal, one block per member (``jac_sparsity``), so
the cost stays linear in N.  A right-hand side with kinks (a torque limit)
can defeat any step's error estimate at loose tolerances: 1e-9 or tighter
keeps such members within 1e-8 rad.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .batch_members import ARM_SCALARS, MEMBER_NUMBERS, Members, law_params, takes_rows
from .batch_solver import (BATCH_METHODS, STATUS_DIVERGED, STATUS_OK, BatchResponse,
                           NotOnRows, checked_batch, integrate_batch, member_tolerances)
from .errors import ParameterError, SimulationError
from .laws import get_law
from .scenario import Scenario
from .simulation import growth_reason
from .sweep_result import SweepResult
from .sweeps import shipped_law

__all__ = ["simulate_batch", "integrate_batch", "sweep_batch", "run_batches", "can_batch",
           "BatchResponse", "BATCH_METHODS", "CHUNK", "MEMBER_NUMBERS", "MINIMUM_MEMBERS",
           "member_tolerances"]

#: Members per chunk by default: large enough that NumPy's per-call cost is
#: spread over many members, small enough that a chunk's arrays stay in cache
#: (the benchmark's ensemble table, Performance page).
CHUNK = 1000

# -- rows --------------------------------------------------------------------------------

def _metric_rows(batch):
    """The columns of :meth:`SimulationResult.metrics`, flattened, per member."""
    n, samples = len(batch), len(batch.t)
    index = np.arange(samples)
    kept = batch.kept[:, None]
    mask = index[None, :] < kept                              # (N, T)
    last_t = batch.t[np.maximum(batch.kept - 1, 0)]
    half = mask & (batch.t[None, :] >= last_t[:, None] / 2)
    abs_e = np.abs(batch.e)
    with np.errstate(all="ignore"):
        masked = np.where(mask[:, None, :], abs_e, -np.inf)
        max_error = masked.max(axis=(1, 2))
        last_half = np.where(half[:, None, :], abs_e, -np.inf).max(axis=(1, 2))
        squares = np.where(mask[:, None, :], batch.e**2, 0.0).sum(axis=(1, 2))
        rms = np.sqrt(squares / (2 * np.maximum(batch.kept, 1)))
        final = abs_e[np.arange(n), :, np.maximum(batch.kept - 1, 0)].max(axis=1)
        peak = np.where(mask[:, None, :], np.abs(batch.tau), -np.inf).max(axis=2)
    rows = []
    for i in range(n):
        if batch.kept[i] == 0:
            rows.append({})
            continue
        rows.append({"max_error": float(max_error[i]), "max_error_last_half": float(last_half[i]),
                     "rms_error": float(rms[i]), "final_error": float(final[i]),
                     "peak_torque1": float(peak[i, 0]), "peak_torque2": float(peak[i, 1])})
    return rows


def _run_chunk(law, scenario, points, options, analyze):
    """The rows of one chunk (in a worker, or here)."""
    started = time.perf_counter()
    try:
        batch = integrate_batch(law, points, scenario, **options, _apart="runs")
    except NotOnRows:
        # A law whose functions take one member at a time gains nothing from a
        # batch: its members run as a sweep's points do, one run each.
        import uuid

        from .sweeps import run_point

        token = uuid.uuid4().hex
        return [run_point(law, scenario, point, analyze, token) for point in points]
    except SimulationError as err:
        share = (time.perf_counter() - started) / len(points)
        return [{**point, "diverged": False, "status": "failed", "diverged_at": math.nan,
                 "nfev": 0, "wall_time": share, "reason": str(err)} for point in points]
    metrics = _metric_rows(batch)
    share = (time.perf_counter() - started) / len(points)
    rows = []
    for i, point in enumerate(points):
        row = dict(point)
        row.update(metrics[i])
        status = str(batch.status[i])
        if status == STATUS_OK:     # a growing error's envelope: "unstable", as alone
            growing = growth_reason(batch.t, batch.e[i], scenario.trajectory)
            if growing is not None:
                status, batch.reason[i] = "unstable", growing
        diverged = status == STATUS_DIVERGED
        row.update(diverged=diverged, status=status,
                   diverged_at=float(batch.stop_time[i]) if diverged else math.nan,
                   nfev=int(batch.nfev[i]))
        if analyze:
            from .sweeps import _analysis_columns

            row.update(_analysis_columns(law, Members(law, scenario, [point])
                                         .member_scenario(0)))
        row["wall_time"] = share
        row["reason"] = str(batch.reason[i])
        rows.append(row)
    return rows


# -- workers ----------------------------------------------------------------------------

def _run_shipped_chunk(shipped, scenario, points, options, analyze):
    import cloudpickle

    return _run_chunk(cloudpickle.loads(shipped), scenario, points, options, analyze)


def _workers(backend, n_jobs):
    """``(context, name)``: joblib's configuration for chunks on `backend`, as a
    sweep chooses it (:func:`twolink_ctl.sweeps.backend_for`)."""
    import contextlib

    import joblib

    from .sweeps import backend_for

    name = backend_for(backend, n_jobs)
    if name == "dask":
        try:
            import distributed
            distributed.get_client()
        except (ImportError, ValueError):
            raise ParameterError("backend='dask' needs dask.distributed and a running "
                                 "distributed.Client", field="backend", value="dask") from None
    if name == "fork":
        try:
            from .forked import ForkedBackend
        except ImportError:
            name = "loky"
        else:
            return joblib.parallel_config(backend=ForkedBackend()), name
    if backend is None and name != "loky":
        return contextlib.nullcontext(), name
    return joblib.parallel_config(backend=name), name


def _in_workers(tasks, n_jobs, backend):
    """The rows of each task ``(law, scenario, points, options)``, in order, as they come."""
    import joblib

    context, name = _workers(backend, n_jobs)
    shipped = {}
    with context:
        outputs = joblib.Parallel(n_jobs=n_jobs, return_as="generator")(
            joblib.delayed(_run_shipped_chunk)(
                shipped.setdefault(id(law), shipped_law(law)), scenario, points, options, False)
            for law, scenario, points, options in tasks)
        try:
            yield from outputs
        finally:
            outputs.close()
    _in_workers.name = name


def simulate_batch(law, points, scenario=None, *, chunk=CHUNK, n_jobs=1, backend=None,
                   analyze=False, progress=None, method=None, rtol=None, atol=None):
    """Simulate every member of `points` in batched integrations: a SweepResult.

    Parameters
    ----------
    law : str, int or Law
        One law for all members.
    points : sequence of dict
        The members, ``[{"m1": 1.1, "m2": 0.93}, ...]``, each with the same
        names (:data:`MEMBER_NUMBERS` and the law's own parameters).
    scenario : Scenario, optional
        What the members share (Lewis Example 3.4-1 by default).
    chunk : int
        Members per integration (:data:`CHUNK`).
    n_jobs, backend :
        Where chunks run, as :func:`twolink_ctl.sweep`'s points do: one
        worker (this process) by default; ``backend="dask"`` for the workers
        of a running ``distributed.Client``.
    analyze : bool
        Add the linearised columns of each member.
    progress : callable, optional
        ``progress(done, total)`` in members, after each chunk.
    method, rtol, atol : optional
        The solver and each member's tolerances (:func:`integrate_batch`).

    Returns
    -------
    SweepResult
        One row per point, in order, as :func:`twolink_ctl.sweep` gives them;
        its ``backend`` is ``"batch"`` (or ``"batch+NAME"`` for chunks on workers).

    Examples
    --------
    >>> short = Scenario().replace(tf=1.0, samples=51)
    >>> r = simulate_batch("pid", [{"m2": 0.9}, {"m2": 1.1}], short)
    >>> r.column("status").tolist()
    ['ok', 'ok']
    """
    law, points, scenario = checked_batch(law, points, scenario)
    members = Members(law, scenario, points)      # every point checked before any runs
    _check_chunk(chunk)
    options = {"method": method, "rtol": rtol, "atol": atol}
    if analyze:
        # The linearised columns are made in this process, member by member.
        result = run_batches([(law, points, scenario, options)], chunk=chunk, n_jobs=n_jobs,
                             backend=backend, progress=progress)[0]
        from .sweeps import _analysis_columns

        for i, row in enumerate(result.rows):
            reason = row.pop("reason")
            wall = row.pop("wall_time")
            row.update(_analysis_columns(law, members.member_scenario(i)))
            row["wall_time"], row["reason"] = wall, reason
        return dataclasses.replace(result, rows=result.rows)
    return run_batches([(law, points, scenario, options)], chunk=chunk, n_jobs=n_jobs,
                       backend=backend, progress=progress)[0]


def run_batches(batches, *, chunk=CHUNK, n_jobs=1, backend=None, progress=None):
    """Several batches at once: every chunk of every batch on the same workers.

    Parameters
    ----------
    batches : sequence of tuples
        ``(law, points, scenario)`` or ``(law, points, scenario, options)``,
        `options` a dict of :func:`integrate_batch`'s ``method``, ``rtol``,
        ``atol``.  Batches of different diagrams (laws, torque limits) run
        side by side, which a single batch cannot.
    chunk, n_jobs, backend :
        As for :func:`simulate_batch`; the chunks of all batches are one
        list of tasks, so that small batches fill the workers too.
    progress : callable, optional
        ``progress(done, total)`` in members, after each chunk.

    Returns
    -------
    list of SweepResult
        One per batch, in order.
    """
    _check_chunk(chunk)
    tasks, shapes, total = [], [], 0
    for batch in batches:
        law, points, scenario = checked_batch(*batch[:3])
        options = dict(batch[3]) if len(batch) > 3 else {}
        Members(law, scenario, points)             # every point checked before any runs
        pieces = [points[start:start + chunk] for start in range(0, len(points), chunk)]
        shapes.append((law, scenario, tuple(points[0]), len(pieces)))
        tasks += [(law, scenario, piece, {"method": None, "rtol": None, "atol": None,
                                          **options}) for piece in pieces]
        total += len(points)
    started = time.perf_counter()
    done, outputs = 0, []
    # One chunk runs here: workers would only add their start.
    if backend in (None, "sequential") and (n_jobs == 1 or len(tasks) == 1):
        used = "batch"
        results = (_run_chunk(law, scenario, piece, options, False)
                   for law, scenario, piece, options in tasks)
        for rows in results:
            outputs.append(rows)
            done += len(rows)
            if progress is not None:
                progress(done, total)
    else:
        outputs_of = _in_workers(tasks, n_jobs, backend)
        for rows in outputs_of:
            outputs.append(rows)
            done += len(rows)
            if progress is not None:
                progress(done, total)
        used = f"batch+{_in_workers.name}"
    elapsed = time.perf_counter() - started
    found, at = [], 0
    for law, scenario, parameters, count in shapes:
        rows = [row for piece in outputs[at:at + count] for row in piece]
        at += count
        found.append(SweepResult(law, scenario, parameters, rows, None, elapsed, used))
    return found


#: Fewer members than this run faster one run each: a batch's call costs
#: some ten times a single run's, which N members share (the benchmark's
#: ensemble table: a batch of 10 took as long as 10 runs).
MINIMUM_MEMBERS = 20


def can_batch(law, parameters, scenario=None, count=None):
    """Whether a sweep of `law` over `parameters` (`count` points) gains from a batch.

    True when there are at least :data:`MINIMUM_MEMBERS` points (if `count`
    is given), every swept name is a number a member may set
    (:data:`MEMBER_NUMBERS`, the law's own parameters) and the law's
    functions take rows of members (tried on two members of `scenario`);
    False for a name that changes the diagram or the time grid, or a law
    written on 2-vectors, whose points are better run one by one.

    Examples
    --------
    >>> can_batch("pid", ("ki", "m2")), can_batch("pid", ("tf",))
    (True, False)
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if count is not None and count < MINIMUM_MEMBERS:
        return False
    allowed = set(MEMBER_NUMBERS) | set(law_params(law))
    if not parameters or not set(parameters) <= allowed:
        return False
    def base(name):
        if name in ("kp", "kv", "ki", "backcalc_gain", "max_steps"):
            return float(getattr(scenario, name))
        if name.startswith("model_"):
            return float(getattr(scenario.controller_model, name[len("model_"):]))
        if name in ARM_SCALARS:
            return float(getattr(scenario.arm, name))
        return float(law.param_values(scenario.law_params)[name])

    def near(name, k):
        value = base(name)
        if name == "max_steps":
            return value
        return value * (1.0 + 0.02 * k) if value else 0.02 * k

    # Three members that differ in what is swept: a law that mixes them
    # (a product over the whole array) shows it.
    points = [{name: near(name, k) for name in parameters} for k in range(3)]
    try:
        return takes_rows(law, scenario, points)
    except (ParameterError, SimulationError):
        return False


def _check_chunk(chunk):
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ParameterError(f"chunk must be a positive whole number of members, got "
                             f"{chunk!r}", field="chunk", value=chunk)


def sweep_batch(law, grid, scenario=None, n_jobs=1, backend=None, analyze=False,
                progress=None, chunk=CHUNK):
    """:func:`twolink_ctl.sweep`'s arguments, run as a batch: the same SweepResult.

    `grid` is a sweep's (``{name: values}`` or a list of points); the result
    keeps the grid of a product sweep.
    """
    from .sweeps import _checked_grid, sweep_points

    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    # A sweep's checks of the grid, a law's own parameters among them.
    parameters, points = sweep_points(grid, scenario, law)
    result = simulate_batch(law, points, scenario, chunk=chunk, n_jobs=n_jobs,
                            backend=backend, analyze=analyze, progress=progress)
    return dataclasses.replace(
        result, parameters=parameters,
        grid=_checked_grid(grid, law) if hasattr(grid, "items") else None)

