r"""Parameter sweeps: many closed-loop runs over a grid, in parallel.

:func:`sweep` runs one law over the Cartesian product of parameter values,
``{"ki": [...], "m2": [...]}``, and returns a :class:`SweepResult` with one
row per point: the parameters, the tracking metrics of
:meth:`~twolink_ctl.SimulationResult.metrics`, how the run ended and what it
cost.  The points are spread over processes by :mod:`joblib`, forked from
this one where that is safe (:mod:`twolink_ctl.forked`: they start with
python-control already imported); each worker builds the block diagram
once and runs every point it gets on that same diagram, with the point's
numbers handed to python-control as ``params``
(the blocks read ``kp, kv, ki``, the arm ``m1 ... g`` and the controller's
model ``model_m1 ... model_g`` from there: :mod:`twolink_ctl.blocks`).

The same sweep goes to a Dask cluster through joblib's Dask backend::

    from distributed import Client
    client = Client("tcp://scheduler:8786")     # or Client(LocalCluster())
    result = tc.sweep("pid", {"ki": np.linspace(0, 2500, 26)}, backend="dask")

A law of one's own, defined in a script or loaded from a file, travels to
the workers by value (joblib's process workers and Dask pickle functions
with cloudpickle).

Columns of a row, in order (:attr:`SweepResult.columns`):

=======================  ===================================================
the swept parameters     one column each, in the order of the grid
``max_error`` ...        the metrics of ``SimulationResult.metrics()``; a pair
                         becomes two columns (``peak_torque1``,
                         ``peak_torque2``); NaN for a run that failed
``diverged``             True if the loop went unstable (metrics then cover
                         the run up to the divergence)
``status``               ``"ok"``, ``"diverged"``, ``"stopped"`` (the solver's
                         budget ran out) or ``"failed"`` (the solver gave up)
``diverged_at``          when the loop was declared diverged [s], else NaN
``nfev``                 right-hand side calls of the solver
``max_real_part`` ...    with ``analyze=True``: the worst real part [1/s] and
                         the smallest damping ratio of the closed-loop poles
                         at rest, and for laws with integral action
                         ``ki_limit``, the Ki [1/s^3] at which the linearised
                         loop at rest loses stability
``wall_time``            seconds this point took in its worker
``reason``               why a run did not end "ok", in words ("" if it did)
=======================  ===================================================
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib
import importlib.machinery
import itertools
import math
import signal
import sys
import threading
import time
import uuid
import warnings

import numpy as np

from .errors import ParameterError, SimulationError, first_line
from . import parameters
from .parameters import parameter_table as parameters_table
from .laws import get_law
from .scenario import Scenario
from .sweep_result import SweepResult
from .validation import finite_number, suggest

__all__ = ["sweep", "SweepResult", "SWEEPABLE", "MAX_POINTS", "MAX_JOBS", "BACKENDS",
           "grid_points", "sweep_points", "run_point", "run_shipped_point", "stop_workers",
           "backend_for", "metric_columns"]


#: Parameters a sweep can vary: the gains, the real arm's numbers, the
#: numbers of the arm the controller believes in (``model_`` prefix) and a
#: digital controller's sample period; and the law's own parameters
#: (:attr:`~twolink_ctl.Law.params`).
SWEEPABLE = parameters.SWEEPABLE

#: Largest number of points in one sweep: more than a cluster runs in a
#: day, and few enough that a typo in a range is refused, not started.
MAX_POINTS = 100_000

#: Values of `backend`: processes forked from this one
#: (:class:`~twolink_ctl.forked.ForkedBackend`), joblib's own process,
#: thread and in-process backends, and Dask's (a running
#: ``distributed.Client``).
BACKENDS = ("fork", "loky", "threading", "sequential", "dask", "batch")


#: Relative width of the final bracket of ``ki_limit``: six digits are
#: plenty for a table.
_KI_LIMIT_RTOL = 1e-6


# -- the grid -----------------------------------------------------------------

def _parameter(name, law=None):
    allowed = tuple(p.name for p in parameters.parameter_table(law).values() if p.sweepable)
    if name not in allowed:
        raise ParameterError(f"cannot sweep {name!r}{suggest(name, allowed)}",
                             field="grid", value=name, allowed=", ".join(allowed))
    return name


def _too_many(count):
    if count > MAX_POINTS:
        raise ParameterError(f"the sweep has {count:,} points", field="grid", value=count,
                             allowed=f"at most {MAX_POINTS:,}")


def _checked_grid(grid, law=None):
    """`grid` as ``{name: tuple of floats}``, or a ParameterError."""
    if not hasattr(grid, "items"):
        raise ParameterError(f"a sweep grid maps parameter names to lists of values, "
                             f"got {type(grid).__name__}", field="grid", value=grid)
    checked = {}
    for name, values in grid.items():
        _parameter(name, law)
        values = tuple(finite_number(f"{name}[{i}]", v) for i, v in
                       enumerate(np.asarray(values, dtype=object).ravel()))
        if not values:
            raise ParameterError(f"{name}: no values to sweep (an empty list)",
                                 field=name, value=values, allowed="one value or more")
        checked[name] = values
    if not checked:
        raise ParameterError("a sweep needs at least one parameter to vary",
                             field="grid", value=grid, allowed=", ".join(SWEEPABLE))
    _too_many(math.prod(len(values) for values in checked.values()))
    return checked


def grid_points(grid, law=None):
    """The points of `grid`, its Cartesian product, as a list of dicts.

    The last parameter varies fastest, as in :func:`itertools.product`; a
    single number counts as one value.  Raises ParameterError for an unknown
    name (with a suggestion), an empty list, a value that is not a finite
    number, or more than :data:`MAX_POINTS` points.  Given a `law`, its own
    parameters are names too.

    Examples
    --------
    >>> grid_points({"kp": [100, 200], "ki": [0, 50]})
    [{'kp': 100.0, 'ki': 0.0}, {'kp': 100.0, 'ki': 50.0},
     {'kp': 200.0, 'ki': 0.0}, {'kp': 200.0, 'ki': 50.0}]
    """
    grid = _checked_grid(grid, law)
    return [dict(zip(grid, values)) for values in itertools.product(*grid.values())]


def sweep_points(grid, scenario=None, law=None):
    """The points a sweep runs: ``(parameters, points)``, all checked.

    Parameters
    ----------
    grid : mapping or sequence of mappings
        ``{name: values}``: its Cartesian product (:func:`grid_points`).  Or
        the points themselves, ``[{"m1": 1.1, "m2": 0.9}, ...]``, each with
        the same parameters: for draws that are no product, such as a Monte
        Carlo study.
    scenario : Scenario, optional
        Given, every point must also make a valid scenario from it (a
        negative mass, a gain out of range, a circle out of reach fail here).
    law : Law, optional
        Given, its own parameters may be swept too (checked against their
        ranges), and a gain it does not use may not.

    Returns
    -------
    parameters : tuple of str
    points : list of dict

    Examples
    --------
    >>> sweep_points([{"m2": 1.1}, {"m2": 0.9}])
    (('m2',), [{'m2': 1.1}, {'m2': 0.9}])
    """
    if hasattr(grid, "items"):
        parameters, points = tuple(_checked_grid(grid, law)), grid_points(grid, law)
    elif isinstance(grid, (str, bytes)) or not hasattr(grid, "__iter__"):
        raise ParameterError(f"a sweep grid maps parameter names to lists of values, "
                             f"got {type(grid).__name__}", field="grid", value=grid)
    else:
        parameters, points = _given_points(list(grid), law)
    if law is not None:
        _check_gains_read(law, parameters)
    if scenario is not None:
        for point in points:
            scenario.replace(law=law, **point)
    return parameters, points


def _given_points(points, law=None):
    if not points:
        raise ParameterError("no points to sweep (an empty list)", field="grid",
                             value=points, allowed="one point or more")
    _too_many(len(points))
    first = points[0]
    if not hasattr(first, "items") or not first:
        raise ParameterError(f"a point maps parameter names to values, got {first!r}",
                             field="grid[0]", value=first)
    parameters = tuple(_parameter(name, law) for name in first)
    checked = []
    for i, point in enumerate(points):
        if not hasattr(point, "keys") or set(point) != set(parameters):
            raise ParameterError(f"point {i} does not give the same parameters as the "
                                 f"first ({', '.join(parameters)}): {point!r}",
                                 field=f"grid[{i}]", value=point)
        checked.append({name: finite_number(f"grid[{i}].{name}", point[name])
                        for name in parameters})
    return parameters, checked


# -- one point, in a worker ------------------------------------------------------

# One closed loop per sweep and thread in each worker process: a sweep's
# points differ only in numbers the blocks read from params.  A sweep is
# known by a token, not by its law, because a law sent by value arrives as
# a new object with every task.  Threads do not share a system: a run
# stores its params on the system object.
_DIAGRAMS = {}
_DIAGRAMS_KEPT = 8


def _diagram(token, law, scenario):
    from .diagram import closed_loop

    key = (token, threading.get_ident())
    system = _DIAGRAMS.get(key)
    if system is None:
        while len(_DIAGRAMS) >= _DIAGRAMS_KEPT:
            _DIAGRAMS.pop(next(iter(_DIAGRAMS)))
        system = _DIAGRAMS[key] = closed_loop(law, scenario)
    return system


def metric_columns(result):
    """``SimulationResult.metrics()`` flattened: a pair becomes name1, name2."""
    columns = {}
    for name, value in result.metrics().items():
        if isinstance(value, (tuple, list)):
            columns.update({f"{name}{i + 1}": float(v) for i, v in enumerate(value)})
        else:
            columns[name] = float(value)
    return columns


def _analysis_columns(law, scenario):
    from . import analysis

    columns = {"max_real_part": math.nan, "min_damping": math.nan}
    try:
        poles = analysis.rest_analysis(law, scenario)
        columns.update(max_real_part=poles.max_real_part, min_damping=poles.min_damping)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        pass  # numbers the linearisation cannot take: NaN says so
    if law.integral_action:
        try:
            columns["ki_limit"] = float(analysis.ki_limit_linearized(
                scenario, rtol=_KI_LIMIT_RTOL, law=law))
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            columns["ki_limit"] = math.nan
    return columns


def run_point(law, scenario, point, analyze=False, token=None):
    """One row of a sweep: `law` simulated on `scenario` changed by `point`.

    Parameters
    ----------
    law : Law
    scenario : Scenario
        The sweep's scenario; `point` gives the values that differ.
    point : dict
        ``{parameter: value}``.
    analyze : bool
        Add the linearised columns.
    token : str, optional
        The sweep this point belongs to: points with the same token share
        one block diagram in this process.  None builds a fresh one.

    Returns
    -------
    dict
        The row (see the module's table of columns).
    """
    from .simulation import simulate

    started = time.perf_counter()
    point_scenario = scenario.replace(law=law, **point)
    row = dict(point)
    try:
        system = _diagram(token or uuid.uuid4().hex, law, scenario)
        result = simulate(law, point_scenario, system=system)
    except Exception as err:  # noqa: BLE001 - a law's own bug fails its point, not the sweep
        reason = str(err) if isinstance(err, SimulationError) else \
            f"law {law.name}: {type(err).__name__}: {first_line(err)}"
        row.update(diverged=False, status="failed", diverged_at=math.nan, nfev=0,
                   reason=reason)
    else:
        row.update(metric_columns(result) if len(result.t) else {})
        row.update(diverged=bool(result.diverged), status=result.status,
                   diverged_at=math.nan if result.diverged_at is None
                   else float(result.diverged_at), nfev=int(result.nfev or 0),
                   reason=result.stop_reason or result.divergence_reason or "")
    if analyze:
        row.update(_analysis_columns(law, point_scenario))
    row["wall_time"] = time.perf_counter() - started
    row["reason"] = row.pop("reason")  # text last: it is the one that may hold commas
    return row


# -- shipping a law to the workers ------------------------------------------------

def shipped_law(law):
    """`law` pickled by value with cloudpickle, for workers that cannot import it.

    A law loaded from a file (``FILE.py:NAME``) or defined in a script lives
    in a module that a fresh worker process, or a Dask worker on another
    machine, cannot import by name.  Dask pickles a task with the standard
    pickle first, which takes such a function by reference; bytes travel
    as they are, and :func:`run_shipped_point` unpickles them.  Laws of
    importable modules stay by reference.
    """
    import cloudpickle

    module = sys.modules.get(getattr(law.torque, "__module__", None) or "")
    by_value = module is not None and module.__name__ != "__main__" and \
        "." not in module.__name__ and \
        importlib.machinery.PathFinder.find_spec(module.__name__) is None
    if by_value:
        cloudpickle.register_pickle_by_value(module)
    try:
        return cloudpickle.dumps(law)
    finally:
        if by_value:
            cloudpickle.unregister_pickle_by_value(module)


_SHIPPED = {}


def run_shipped_point(shipped, scenario, point, analyze, token):
    """:func:`run_point` of a law :func:`shipped_law` by value (unpickled once per sweep)."""
    import cloudpickle

    if token not in _SHIPPED:
        _SHIPPED.clear()
        _SHIPPED[token] = cloudpickle.loads(shipped)
    return run_point(_SHIPPED[token], scenario, point, analyze, token)


# -- backends ----------------------------------------------------------------

def backend_for(backend=None, n_jobs=-1):
    """The name of the backend a sweep with these arguments runs its points on.

    None is joblib's default or what a surrounding ``parallel_config``
    sets; where that is joblib's process backend, loky (its default, or
    named by the ``parallel_config``), and forking is safe
    (:func:`~twolink_ctl.forked.fork_is_safe`), the workers are forked
    from this process instead (``"fork"``), so that they start without
    importing python-control again; ``backend="loky"`` insists on loky.

    ``"fork"`` where forking is not safe is ``"loky"``: so is the default
    after a sweep on loky, whose workers joblib keeps, with threads in this
    process, until :func:`stop_workers`.  One worker is ``"sequential"``
    (joblib runs the points in this process).

    Examples
    --------
    >>> backend_for("threading", n_jobs=1), backend_for("dask", n_jobs=1)
    ('sequential', 'dask')
    """
    import joblib
    from joblib.parallel import get_active_backend

    from .forked import fork_is_safe

    if backend is not None and backend not in BACKENDS:
        raise ParameterError(f"unknown sweep backend {backend!r}{suggest(backend, BACKENDS)}",
                             field="backend", value=backend,
                             allowed=", ".join(BACKENDS) + " or None")
    if backend is None:
        active = type(get_active_backend()[0]).__name__
        backend = "fork" if active == "LokyBackend" else _BACKEND_NAMES.get(active, active)
    if backend == "fork" and not fork_is_safe():
        backend = "loky"
    if backend != "dask" and (n_jobs == 1 or n_jobs < 0 and joblib.cpu_count() + 1 + n_jobs <= 1):
        return "sequential"
    return backend


#: joblib's names of its backends' classes.
_BACKEND_NAMES = {"LokyBackend": "loky", "ThreadingBackend": "threading",
                  "SequentialBackend": "sequential", "MultiprocessingBackend": "multiprocessing",
                  "DaskDistributedBackend": "dask"}


def _backend(backend, n_jobs):
    """``(context, name)``: a context that makes joblib run a sweep's points
    where :func:`backend_for` says, and that name."""
    import joblib

    from .forked import ForkedBackend

    name = backend_for(backend, n_jobs)
    if name == "dask":
        _check_dask_client()
    if backend is None and name != "fork":   # joblib's default, or the caller's
        return contextlib.nullcontext(), name
    return joblib.parallel_config(backend=ForkedBackend() if name == "fork" else name), name


@contextlib.contextmanager
def _workers_start_deaf(processes):
    """Block SIGINT and SIGHUP here while joblib starts its worker processes.

    A process inherits the signal mask of the thread that starts it, so
    workers started meanwhile (and by the threads joblib starts meanwhile)
    never see the Ctrl-C or hang-up a terminal sends to the whole process
    group: that is the caller's to handle, and it stops them.  A signal
    that arrives meanwhile is delivered here as the block ends.  Not
    SIGTERM, which forked workers hold back too: a loky worker keeps this
    mask for life (forked ones set their own), and ``kill`` must still end it.
    """
    names = ("SIGINT", "SIGHUP")
    stops = {getattr(signal, name) for name in names if hasattr(signal, name)}
    if not processes or not hasattr(signal, "pthread_sigmask") or \
            threading.current_thread() is not threading.main_thread():
        yield
        return
    # The standard library's resource tracker, which loky starts with the
    # first worker, unblocks SIGINT when it starts itself: start it first.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _cluster_failures(backend):
    """What a Dask cluster raises when it fails (a lost scheduler or worker)."""
    if backend != "dask":
        return ()
    import distributed

    return (concurrent.futures.CancelledError, OSError, TimeoutError,
            distributed.KilledWorker)


def _check_dask_client():
    try:
        import distributed
    except ImportError:
        raise ImportError("backend='dask' needs dask.distributed, which is not installed: "
                          "pip install 'twolink_ctl[dask]'") from None
    try:
        distributed.get_client()
    except ValueError:
        raise ParameterError(
            "backend='dask' needs a running distributed.Client: create one first, "
            "e.g. Client('tcp://HOST:8786') or Client(LocalCluster())",
            field="backend", value="dask") from None


# -- the sweep ---------------------------------------------------------------

def sweep(law, grid, scenario=None, n_jobs=-1, backend=None, analyze=False,
          progress=None, batch=None):
    """Simulate `law` at every point of `grid`, in parallel.

    Parameters
    ----------
    law : str, int or Law
        A registered name, a number 1-4, ``"FILE.py:NAME"`` or a
        :class:`~twolink_ctl.Law` (also one defined in a script).
    grid : mapping or sequence of mappings
        ``{parameter: values}``, any of :data:`SWEEPABLE`: ``kp, kv, ki``,
        ``m1, m2, a1, a2, g, payload`` (the real arm), ``model_m1 ...``
        (the arm the controller believes in), ``sample_period``, or one of
        the law's own parameters (``lam``).  The sweep runs the Cartesian
        product, the last parameter varying fastest.  Or the points
        themselves, ``[{"m1": 1.1, "m2": 0.93}, ...]`` (say, Monte Carlo
        draws), each with the same parameters (:func:`sweep_points`).  A
        scenario without a ``model`` lets the controller know the real arm,
        so ``m2`` changes both; with ``Scenario(model=ArmParams())`` it
        changes the plant alone.
    scenario : Scenario, optional
        What the points do not change; Lewis Example 3.4-1 by default.
        Short runs sweep fast: ``Scenario().replace(tf=2, samples=201)``.
    n_jobs : int
        Worker processes, joblib's convention: -1 one per CPU (or, on Dask,
        every worker), 1 in this process.
    backend : {None, "fork", "loky", "threading", "sequential", "dask", "batch"}
        None: processes, or what a surrounding ``joblib.parallel_config``
        sets.  The processes are forked from this one where that is safe
        (``"fork"``: on Linux, with no other thread running; see
        :mod:`twolink_ctl.forked`), so that they start at once; else they
        are joblib's default, loky's, which start as new interpreters.
        ``"dask"``: the workers of the running ``distributed.Client``.
        ``"batch"``: as ``batch=True``.  :attr:`SweepResult.backend` says
        which one ran.
    analyze : bool
        Also linearise each point at rest: ``max_real_part``,
        ``min_damping`` and, with integral action, ``ki_limit``.
    progress : callable, optional
        ``progress(done, total)``, called after each point arrives.
    batch : bool or None
        Integrate the points together, as one ensemble
        (:func:`~twolink_ctl.simulate_batch`: every row within 1e-8 rad of
        its own run, 30 to 80 times faster for a thousand points).  None
        (default): where that pays, 20 points or more of numbers a member
        may set and a law that takes rows of members; False: one run per
        point, each with its own solver steps.

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError
        For an unknown law, parameter (with a suggestion) or backend, an
        empty list of values, or a point that makes the scenario invalid
        (all points are checked before any is run).
    ImportError
        For ``backend="dask"`` without dask.distributed installed.

    Examples
    --------
    >>> short = Scenario().replace(tf=1.0, samples=51)
    >>> result = sweep("pid", {"ki": [0, 500]}, short, n_jobs=1)
    >>> len(result), result.column("ki").tolist(), result.column("status").tolist()
    (2, [0.0, 500.0], ['ok', 'ok'])
    """
    import joblib

    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario or None, got "
                             f"{type(scenario).__name__}", field="scenario", value=scenario)
    n_jobs = _checked_jobs(n_jobs)
    if not isinstance(analyze, (bool, np.bool_)):
        raise ParameterError(f"analyze must be True or False, got {analyze!r}",
                             field="analyze", value=analyze)
    if progress is not None and not callable(progress):
        raise ParameterError("progress must be a function progress(done, total), got "
                             f"{type(progress).__name__}", field="progress", value=progress)
    parameters, points = sweep_points(grid, scenario, law)  # bad values fail here, first
    n_jobs = min(n_jobs, len(points)) if n_jobs > 0 else n_jobs
    if backend == "batch":
        batch, backend = True, None
    from .batch import can_batch, sweep_batch
    if batch or (batch is None and can_batch(law, parameters, scenario, len(points))):
        return sweep_batch(law, grid, scenario, n_jobs=n_jobs, backend=backend,
                           analyze=analyze, progress=progress)
    context, used = _backend(backend, n_jobs)
    if used == "fork" and n_jobs < 0:   # never more workers than points
        n_jobs = min(joblib.cpu_count() + 1 + n_jobs, len(points))
    token = uuid.uuid4().hex
    if used in ("loky", "dask"):
        shipped = shipped_law(law)
        tasks = (joblib.delayed(run_shipped_point)(shipped, scenario, point, analyze, token)
                 for point in points)
    else:
        tasks = (joblib.delayed(run_point)(law, scenario, point, analyze, token)
                 for point in points)
    started = time.perf_counter()
    rows, outputs = [], None
    with context:
        try:
            with _workers_start_deaf(used == "loky"):
                outputs = joblib.Parallel(n_jobs=n_jobs, return_as="generator")(tasks)
            for row in outputs:
                rows.append(row)
                if progress is not None:
                    progress(len(rows), len(points))
        except concurrent.futures.BrokenExecutor as err:
            raise SimulationError(f"the sweep lost a worker process: {first_line(err)}") \
                from None
        except _cluster_failures(backend) as err:
            raise SimulationError(f"the sweep's Dask cluster failed: {first_line(err)}") \
                from None
        finally:
            # However the loop ended: an unfinished generator stops (and,
            # for processes, kills) the workers now, not when collected.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if outputs is not None:
                    outputs.close()
    grid = _checked_grid(grid, law) if hasattr(grid, "items") else None
    return SweepResult(law, scenario, parameters, rows, grid, time.perf_counter() - started,
                       used)


#: The most worker processes a sweep may ask for.
MAX_JOBS = 1024


def _checked_jobs(n_jobs):
    allowed = (f"a whole number from 1 to {MAX_JOBS:,}, or -1 for one per CPU "
               "(-2: all but one, ...)")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, (int, np.integer)) or \
            n_jobs == 0 or abs(n_jobs) > MAX_JOBS:
        raise ParameterError(f"n_jobs: {n_jobs!r} is no number of worker processes",
                             field="n_jobs", value=n_jobs, allowed=allowed)
    return int(n_jobs)


def _check_gains_read(law, parameters):
    """A gain the law never reads would be swept without changing a thing."""
    gains = ("kp", "kv", "ki")
    unread = [name for name in parameters if name in gains and name not in law.gain_names]
    if unread:
        used = ", ".join(law.gain_names) or "none of them"
        sweepable = [p.name for p in parameters_table(law).values() if p.sweepable]
        raise ParameterError(f"law {law.name} does not use {', '.join(unread)} (of kp, kv, "
                             f"ki it uses {used}): sweeping it changes nothing",
                             field="grid", value=unread[0],
                             allowed=", ".join(name for name in sweepable
                                               if name not in gains or name in law.gain_names))


def stop_workers():
    """Stop and join the worker processes joblib keeps for the next sweep.

    joblib's process workers (loky's reusable executor) outlive a sweep,
    so that the next one starts without their start-up cost, and end with
    the interpreter.  A command that ran a sweep in processes calls this
    before it exits, so that no worker outlives it even briefly.
    """
    from joblib.externals.loky import get_reusable_executor

    get_reusable_executor(reuse=True).shutdown(wait=True)
