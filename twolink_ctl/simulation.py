"""Running the closed loop: :func:`simulate` and :class:`SimulationResult`."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import math
import threading
import time
from dataclasses import dataclass, field

import control as ct
import numpy as np

import scipy.integrate

from .compiled import CallCounter, compile_system
from .diagram import closed_loop, scenario_params
from .dynamics import tool_position
from .errors import ParameterError, SimulationError, described
from .files import atomic_writer
from .laws import Law, get_law, initial_law_state
from .scenario import STATE_LIMIT, Scenario
from .trajectories import reference_entries

__all__ = ["simulate", "SimulationResult", "DIVERGENCE_LIMIT", "divergence_bounds"]

#: A run is declared diverged once any state (angle [rad], rate [rad/s],
#: integral [rad s]) exceeds ``DIVERGENCE_LIMIT`` plus ten times the size of
#: the run itself (its initial state, its reference, and the rates its gains
#: can make of the initial error): far beyond any motion a stable loop
#: makes, far below overflow.
DIVERGENCE_LIMIT = STATE_LIMIT

#: ...or once a joint's tracking error exceeds what the run can explain by
#: more than half a turn [rad]: the arm has lost the reference and is
#: swinging over, whatever it does next.  What the run explains is
#: ``|e(0)| + |de(0)| / sqrt(Kp)`` (the excursion of a well-damped error of
#: natural frequency ``sqrt(Kp)``) plus ten times ``max |ddq_d| / Kp`` (the
#: lag of a loop without feed-forward).
DIVERGENCE_ERROR_GROWTH = np.pi

#: A run that reached ``tf`` is called "unstable" when its tracking error's
#: envelope grows: the largest ``|e|`` over the run's last window exceeds
#: that over the window before it by more than this fraction...
UNSTABLE_GROWTH = 0.02

#: ...and is larger than this [rad]: below it, what grows is the solver's
#: round-off (computed torque tracks to 1e-11 rad).
UNSTABLE_FLOOR = 1e-6

#: How often a progress callback is called at most [s].
PROGRESS_INTERVAL = 0.1

STOPPED_REASON = ("the solver is taking very small steps (a stiff or badly scaled "
                  "problem): it used up its budget of {budget:,} right-hand-side "
                  "calls at t = {t:.6g} s")


def stopped_reason(budget, t, method):
    """:data:`STOPPED_REASON`, and what to try: the stiff methods `method` is not."""
    others = " or ".join(f"method '{name}'" for name in ("Radau", "LSODA")
                         if name != str(method))
    return STOPPED_REASON.format(budget=budget, t=t) + f"; try {others}, or a larger max_steps"


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """What one closed-loop run produced.

    Arrays of joint signals have shape ``(2, N)`` (python-control's
    convention: one row per joint, one column per sample).

    Attributes
    ----------
    law : Law
    scenario : Scenario
        The scenario that was run, overrides applied.
    response : control.TimeResponseData
        The raw response of :func:`control.input_output_response`.
    t : ndarray, shape (N,)
        Sample times [s].
    q, dq : ndarray
        Joint angles [rad] and rates [rad/s].
    q_desired, dq_desired : ndarray
        The reference [rad], [rad/s].
    e, de : ndarray
        Tracking error ``q_d - q`` [rad] and its rate [rad/s].
    tau : ndarray
        Joint torques the arm receives [N m].
    tau_cmd : ndarray or None
        Torques the controller commands [N m], with a torque limit
        (``scenario.tau_max``) only; ``tau`` is then the limited torque.
    eps : ndarray or None
        Integral of the error [rad s], for laws with integral action.
    states : dict
        The controller's own states (a law's :attr:`~twolink_ctl.Law.states`)
        and those of the blocks a law brings, ``{name: ndarray (n, N)}``;
        empty for the built-in laws.
    status : {"ok", "unstable", "diverged", "stopped"}
        How the run ended: it reached ``tf``; it reached ``tf`` with a
        tracking error that grows (:func:`classified`); it was stopped because the
        loop went unstable (a state left ``|x| <= DIVERGENCE_LIMIT``, a
        tracking error grew by more than ``DIVERGENCE_ERROR_GROWTH``, half
        a turn, beyond what the run explains, or a value became non-finite:
        see :func:`divergence_bounds`); or it used up its budget of
        right-hand-side calls (``scenario.max_steps``).  The arrays end
        where it stopped.
    reason : str or None
        Why it did not reach ``tf``, in words.
    stopped_at : float or None
        Time [s] at which it stopped (a bound was crossed, the budget ran
        out); the arrays end at the last sample before it.
    nfev : int or None
        Number of right-hand side evaluations of the closed loop.
    wall_time : float
        Seconds spent in the solver.
    """

    law: Law
    scenario: Scenario
    response: ct.TimeResponseData = field(repr=False)
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    dq: np.ndarray = field(repr=False)
    q_desired: np.ndarray = field(repr=False)
    dq_desired: np.ndarray = field(repr=False)
    e: np.ndarray = field(repr=False)
    de: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    eps: np.ndarray | None = field(repr=False)
    tau_cmd: np.ndarray | None = field(default=None, repr=False)
    states: dict = field(default_factory=dict, repr=False)
    status: str = "ok"
    reason: str | None = None
    stopped_at: float | None = None
    nfev: int | None = None
    wall_time: float = 0.0

    # Derived, under the names users' scripts and the sweep's columns know.
    @property
    def diverged(self):
        """True if the run was stopped because the loop went unstable."""
        return self.status == "diverged"

    @property
    def diverged_at(self):
        """:attr:`stopped_at` of a diverged run, else None."""
        return self.stopped_at if self.diverged else None

    @property
    def divergence_reason(self):
        """:attr:`reason` of a diverged run, else None."""
        return self.reason if self.diverged else None

    @property
    def stop_reason(self):
        """:attr:`reason`, under its earlier name."""
        return self.reason

    @property
    def tool(self):
        """Tool position ``(x, y)`` [m] of the real arm, shape ``(2, N)``."""
        return tool_position(self.q, self.scenario.arm)

    @property
    def tool_desired(self):
        """Tool position [m] the reference asks for, shape ``(2, N)``."""
        return tool_position(self.q_desired, self.scenario.arm)

    def columns(self):
        """``{name: 1-D array}`` in the CSV column order."""
        data = {"t": self.t}
        for name, signal in (("q", self.q), ("dq", self.dq),
                             ("q{}d", self.q_desired), ("e", self.e),
                             ("tau", self.tau), ("tau{}_cmd", self.tau_cmd),
                             ("eps", self.eps), *self.states.items()):
            if signal is None:
                continue
            for row in range(len(signal)):
                label = name.format(row + 1) if "{}" in name else f"{name}{row + 1}"
                data[label] = signal[row]
        return data

    def to_csv(self, path):
        """Write one row per sample, full precision (``repr`` of each float).

        Header ``t,q1,q2,dq1,dq2,q1d,q2d,e1,e2,tau1,tau2``; with a torque
        limit ``tau1_cmd,tau2_cmd`` follow (``tau`` is the applied torque),
        laws with integral action add ``eps1,eps2``, and a law's own states
        ``NAME1, NAME2, ...`` (``theta_hat1,theta_hat2``).  The file is
        written to a temporary name and renamed into place, so a failure
        never leaves a truncated file.
        """
        data = self.columns()
        with atomic_writer(path, newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(data)
            writer.writerows(zip(*(map(repr, map(float, col)) for col in data.values())))

    def metrics(self):
        """Summary figures of the tracking performance.

        Returns
        -------
        dict
            ``max_error`` (max |e| over both joints and the whole run,
            [rad]), ``max_error_last_half`` (over ``t >= tf/2``),
            ``rms_error`` (RMS of |e| over samples and joints), ``final_error``
            (max over joints of |e| at the last sample), ``peak_torque``
            (tuple, per joint [N m]).
        """
        abs_e = np.abs(self.e)
        # The second half of what was computed: t >= tf/2 for a complete
        # run (linspace ends at tf), of the part before a divergence otherwise.
        last_half = self.t >= self.t[-1] / 2
        return {
            "max_error": float(abs_e.max()),
            "max_error_last_half": float(abs_e[:, last_half].max()),
            "rms_error": float(np.sqrt(np.mean(self.e**2))),
            "final_error": float(abs_e[:, -1].max()),
            "peak_torque": tuple(float(v) for v in np.abs(self.tau).max(axis=1)),
        }


def simulate(law, scenario=None, progress=None, *, system=None, **overrides):
    """Simulate the closed loop of `law` over ``linspace(0, tf, samples)``.

    Parameters
    ----------
    law : str, int or Law
        A registered name (``"ct"``, ``"pid"``, ...), a number 1-4,
        ``"FILE.py:NAME"`` or a :class:`~twolink_ctl.Law`.
    scenario : Scenario, optional
        Defaults to Lewis Example 3.4-1 (:class:`Scenario()`).
    progress : callable, optional
        ``progress(t, tf)``, called with the simulated time [s] at most ten
        times a second while the solver runs (for a progress bar).
    system : control.InterconnectedSystem, optional
        A closed loop of `law` built before (:func:`~twolink_ctl.closed_loop`),
        run again with this scenario's numbers as its ``params``: one diagram
        serves many runs, as in :func:`~twolink_ctl.sweep`.  Only numbers
        travel as params: it must have the blocks this scenario needs and
        give the outputs a result reads (``q, dq, q_d, dq_d, e, de, tau``).
        States other than the arm's, the integrator's and the law's start
        at zero, unless ``x0`` gives the whole initial state (one entry per
        state of `system`).
    **overrides
        Scenario fields to change for this run, e.g. ``ki=100``, ``tf=5``,
        ``m2=1.5``, or ``**tc.MATLAB_ODE23`` (the original's solver); and
        the law's own parameters by name (``lam=3.0``).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        For an unknown law or a bad override.
    SimulationError
        If the solver fails (its own message is included), also at its
        first step, or a block's computation fails.  Divergence of an
        unstable loop and a used-up budget are not errors: the result's
        ``status`` says so.

    Examples
    --------
    >>> r = simulate("ct", tf=1.0, samples=11)
    >>> r.q.shape, r.status
    ((2, 11), 'ok')
    """
    law = get_law(law)
    if scenario is None:
        scenario = Scenario()
    elif not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario, got {type(scenario).__name__} "
                             "(give changes as keywords: simulate(law, ki=100))",
                             field="scenario", value=scenario)
    whole_x0 = None
    if system is not None and np.size(overrides.get("x0", ())) == system.nstates != 4:
        whole_x0 = np.asarray(overrides.pop("x0"), dtype=float)
        overrides["x0"] = tuple(whole_x0[_arm_rows(system)])
    if overrides:
        scenario = scenario.replace(law=law, **overrides)
    law.param_values(scenario.law_params)  # names the law declares, in range
    if progress is not None and not callable(progress):
        raise ParameterError("progress must be a function progress(t, tf)",
                             field="progress", value=progress)
    if scenario.sample_period is not None:  # a digital controller
        from .sampled import simulate_sampled
        return classified(simulate_sampled(law, scenario, scenario.sample_period,
                                           scenario.compute_delay, progress))
    if system is None:
        compiled = _compiled_loop(law, scenario)
    else:
        _check_outputs(system)
        compiled = compile_system(system)
    system = compiled.system
    timepts = np.linspace(0.0, scenario.tf, scenario.samples)
    bounds = _Bounds(system, scenario, timepts)
    x0 = initial_state(system, scenario, law) if whole_x0 is None else whole_x0

    start = time.perf_counter()
    # First without a solver event, the right-hand side guarded: a run that
    # never comes near a bound takes exactly the steps it would take with
    # the watch, so it is done.  One that does is run again with the watch,
    # whose record says where and why it stopped.
    guard = _Guard(bounds, progress)
    response = _integrate(compiled, law, scenario, timepts, x0, guard, events=())
    watch = None
    if response is None:
        guard = CallCounter()
        watch = _Watch(bounds, guard, progress)
        response = _integrate(compiled, law, scenario, timepts, x0, guard, events=[watch])
    wall_time = time.perf_counter() - start
    if not response.success:
        raise SimulationError(
            f"law {law.name}: the solver ({scenario.method}) failed at "
            f"t = {response.time[-1]:.6g} s: {response.message}")
    return classified(_result(law, scenario, response, _stop(response, timepts, watch),
                              guard.calls, wall_time, system))


def classified(result):
    """`result`, "unstable" where it reached ``tf`` with a growing error.

    A loop past its stability limit may take longer than the run to cross
    a divergence bound; its error's envelope grows all the same.  The rule:
    over the last two cycles of a periodic reference (two quarters of the
    run otherwise), within its second half, the largest ``|e|`` grows by more than
    :data:`UNSTABLE_GROWTH` and ends above :data:`UNSTABLE_FLOOR`.
    """
    if result.status != "ok":
        return result
    reason = growth_reason(result.t, result.e, result.scenario.trajectory)
    return result if reason is None else dataclasses.replace(result, status="unstable",
                                                             reason=reason)


#: The outputs a diagram must give for a :class:`SimulationResult`.
RESULT_OUTPUTS = ("q", "dq", "q_d", "dq_d", "e", "de", "tau")


def _check_outputs(system):
    labels = set(system.output_labels)
    missing = [f"{base}[{joint}]" for base in RESULT_OUTPUTS for joint in range(2)
               if f"{base}[{joint}]" not in labels]
    if missing:
        raise ParameterError(
            f"system {system.name} does not give the outputs a run reads: "
            f"{', '.join(missing)} (name them in interconnect's outlist and outputs)",
            field="system", value=system.name, allowed=", ".join(RESULT_OUTPUTS))


def _scipy_before(major, minor):
    """Whether the installed SciPy is older than `major`.`minor`."""
    try:
        installed = tuple(int(part) for part in scipy.__version__.split(".")[:2])
    except ValueError:  # a version string we cannot read: assume a new one
        return False
    return installed < (major, minor)


#: SciPy's LSODA was Fortran with state of its own until SciPy 1.17: a
#: second run in another thread of the process (a sweep on threads, a Dask
#: worker's threads) stopped with ``IntegratorConcurrencyError``.  There,
#: LSODA runs take turns; the integration holds the GIL nearly all along,
#: so threads lose no speed by it.  Re-entrant: a failed run asks the solver
#: again for its reason (:func:`_failure`) before it lets go.
_LSODA_TURNS = threading.RLock() if _scipy_before(1, 17) else None


def _one_at_a_time(method):
    """The lock an integration by `method` must hold (or a context that holds none)."""
    if _LSODA_TURNS is not None and str(method).upper() == "LSODA":
        return _LSODA_TURNS
    return contextlib.nullcontext()


def _integrate(compiled, law, scenario, timepts, x0, counter, events):
    """The response of one run, or None where the guard gave up on it."""
    kwargs = {"rtol": scenario.rtol, "atol": scenario.atol}
    if events:  # scipy runs its event machinery for an empty list too
        kwargs["events"] = list(events)
    with np.errstate(all="ignore"), _one_at_a_time(scenario.method):
        try:
            # The compiled evaluation of the diagram, integrated by
            # python-control; the outputs come in one pass afterwards.
            return compiled.input_output_response(
                timepts, 0.0, x0, scenario_params(scenario), rhs_counter=counter,
                solve_ivp_method=scenario.method,
                ignore_errors=True, solve_ivp_kwargs=kwargs)
        except _NearBound:
            return None
        except ParameterError:
            raise
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as err:
            raise SimulationError(
                f"law {law.name}: "
                + _failure(compiled.system, scenario, x0, kwargs, err)) from None
        except (Exception, SystemExit) as err:  # a law's own code: a KeyError, sys.exit(), ...
            raise SimulationError(f"law {law.name}: {described(err)}") from None


#: Compiled closed loops kept per thread, by law and the scenario's structure.
_LOOPS = threading.local()
_LOOPS_KEPT = 32


def _compiled_loop(law, scenario):
    """The compiled closed loop of `law` for `scenario`, built once per structure.

    Only numbers travel as ``params`` (every run passes all of the
    scenario's, :func:`scenario_params`), so the loop of one law serves
    every scenario of the same structure: with or without a torque limit,
    the same anti-windup, a model of its own or none.  Kept per thread, as
    a compiled system holds the parameters of the run it serves.
    """
    key = (law, scenario.tau_max is not None, scenario.anti_windup, scenario.model is not None)
    try:
        hash(key)
    except TypeError:   # a law whose torque is an unhashable callable: not kept
        return compile_system(closed_loop(law, scenario))
    kept = getattr(_LOOPS, "kept", None)
    if kept is None:
        kept = _LOOPS.kept = {}
    compiled = kept.get(key)
    if compiled is None:
        if len(kept) >= _LOOPS_KEPT:
            kept.pop(next(iter(kept)))
        compiled = kept[key] = compile_system(closed_loop(law, scenario))
    return compiled


_ARM_STATES = ("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]")


def _arm_rows(system):
    return [system.state_labels.index(name) for name in _ARM_STATES]


def initial_state(system, scenario, law=None):
    """The closed loop's initial state vector, from ``scenario.x0``.

    The arm starts at ``x0``; an integrator at zero; the states of a law
    with states (``controller_NAME[i]``) and of the blocks it brings
    (``BLOCK_...``) where its ``initial`` puts them, from the law's reads at
    t = 0 (:func:`initial_signals`), else at zero.
    """
    x0 = np.zeros(system.nstates)
    x0[_arm_rows(system)] = scenario.x0
    if law is not None:
        for rows, values in placed_law_state(law, scenario, initial_signals(scenario),
                                             system.state_labels):
            x0[rows] = values
    return x0


def placed_law_state(law, scenario, signals, labels):
    """``[(rows, values)]``: where a law's ``initial`` puts its own states
    (``controller_NAME[i]``) and its blocks' (``BLOCK_...``) among `labels`,
    for `signals` (``{name: 2-vector}``, :func:`law_signals`)."""
    if law.initial is None:
        return []
    gains = law.gains(scenario.kp, scenario.kv, scenario.ki, scenario.law_params)
    values = initial_law_state(law, scenario.controller_model, gains,
                               {name: signals[name] for name in law.reads if name in signals})
    placed = []
    for name, value in values.items():
        prefix = f"controller_{name}[" if name in law.states else f"{name}_"
        rows = [i for i, label in enumerate(labels) if label.startswith(prefix)]
        if len(rows) != np.size(value):
            raise ParameterError(f"law {law.name}: initial() gives {np.size(value)} values "
                                 f"for {name!r}, which has {len(rows)} states",
                                 field="law.initial", value=name)
        placed.append((rows, np.reshape(value, -1)))
    return placed


def law_signals(q, dq, q_d, dq_d, ddq_d, eps=(0.0, 0.0)):
    """``{name: 2-vector}`` of every signal a law may read, the errors included."""
    q, dq, q_d, dq_d, ddq_d, eps = (np.asarray(v, dtype=float)
                                    for v in (q, dq, q_d, dq_d, ddq_d, eps))
    return {"q": q, "dq": dq, "q_d": q_d, "dq_d": dq_d, "ddq_d": ddq_d,
            "e": q_d - q, "de": dq_d - dq, "eps": eps}


def initial_signals(scenario):
    """The signals at t = 0: the arm's state, the reference and the errors;
    the integral of the error is zero."""
    return law_signals(scenario.x0[:2], scenario.x0[2:], *scenario.trajectory.desired(0.0))


def _failure(system, scenario, x0, kwargs, err):
    """The solver's own words for a run python-control could not wrap up.

    When the solver fails at its first step, python-control cannot build a
    response and says only "State vector is the wrong shape"; the solver's
    reason is found by asking it again directly.
    """
    try:
        with np.errstate(all="ignore"), _one_at_a_time(scenario.method):
            solution = scipy.integrate.solve_ivp(
                lambda t, x: system.dynamics(t, x, [], scenario_params(scenario)),
                (0.0, scenario.tf), x0, method=scenario.method,
                rtol=scenario.rtol, atol=scenario.atol)
        if not solution.success:
            return (f"the solver ({scenario.method}) failed at t = "
                    f"{solution.t[-1]:.6g} s: {solution.message}")
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as again:
        err = again
    return f"the computation failed: {type(err).__name__}: {err}"


def divergence_bounds(scenario, timepts=None):
    """``(state_limit, error_limit)`` of a run [rad, rad/s, rad s].

    Both scale with the run, so that no stable loop can cross them: the
    state limit is :data:`DIVERGENCE_LIMIT` plus ten times the largest
    angle and rate the run can explain (initial state, reference, and the
    rate ``sqrt(Kp) |e(0)|`` the gains make of the initial error); the
    error limit is half a turn plus the error the start and the reference
    explain.
    """
    if timepts is None:
        timepts = np.linspace(0.0, scenario.tf, min(scenario.samples, 2001))
    q_d, dq_d, ddq_d = scenario.trajectory.desired(np.asarray(timepts, dtype=float))
    q_d0, dq_d0, _ = scenario.trajectory.desired(0.0)
    x0 = np.asarray(scenario.x0)
    e0 = np.abs(q_d0 - x0[:2])
    de0 = np.abs(dq_d0 - x0[2:])
    root_kp = np.sqrt(scenario.kp)
    size = (np.max(np.abs(x0)) + np.max(np.abs(q_d)) + np.max(np.abs(dq_d))
            + root_kp * np.max(e0) + np.max(de0))
    state_limit = DIVERGENCE_LIMIT + 10.0 * size
    error_limit = (DIVERGENCE_ERROR_GROWTH + np.max(e0 + de0 / root_kp)
                   + 10.0 * np.max(np.abs(ddq_d)) / scenario.kp)
    return float(state_limit), float(error_limit)


class _Bounds:
    """What a run must stay within (:func:`divergence_bounds`), on floats."""

    def __init__(self, system, scenario, timepts):
        self.rows = [system.state_labels.index(f"arm_q[{joint}]") for joint in range(2)]
        self.state_limit, self.error_limit = divergence_bounds(scenario, timepts)
        # The reference's six floats; its angles are the first two.
        self.reference = reference_entries(scenario.trajectory)
        self.budget, self.tf, self.method = scenario.max_steps, scenario.tf, scenario.method


class _Progress:
    """Calls ``progress(t, tf)`` at most every :data:`PROGRESS_INTERVAL` s.

    The time reported never goes back: a solver tries a step before it
    takes it, and may try a shorter one.
    """

    def __init__(self, progress, tf):
        self.progress, self.tf = progress, tf
        self.next_report = time.monotonic() + PROGRESS_INTERVAL
        self.reached = 0.0

    def __call__(self, t):
        if time.monotonic() >= self.next_report:
            self.reached = min(max(self.reached, float(t)), self.tf)
            self.progress(self.reached, self.tf)
            self.next_report = time.monotonic() + PROGRESS_INTERVAL


class _NearBound(Exception):
    """Raised by :class:`_Guard` inside the solver: run this one watched."""


#: The guard gives up once a state or an error reaches this share of its
#: bound.  The solver's accepted states are right-hand-side arguments (the
#: Runge-Kutta methods) or within a corrector's tolerance of one (the
#: multistep methods), so a run the guard lets through never brings the
#: watch near its bound; giving up early costs only a second run.
_GUARD_SHARE = 0.9


class _Guard(CallCounter):
    """Counts a run's right-hand-side calls, and checks what the watch checks.

    :class:`_Watch` is a solver event, and scipy's event machinery costs
    about as much per step as the diagram's equations (some 12 us); this
    check costs about 1.5 us a call.  It raises :class:`_NearBound` as soon as a
    right-hand-side argument is not finite or reaches :data:`_GUARD_SHARE`
    of a bound, or the budget is used up, so that the run is made again
    with the watch.  It reports progress as the watch does.
    """

    def __init__(self, bounds, progress):
        super().__init__()
        self.bounds = bounds
        self.report = None if progress is None else _Progress(progress, bounds.tf)

    def wrap(self, function):
        bounds, report = self.bounds, self.report
        r1, r2 = bounds.rows
        state_limit = _GUARD_SHARE * bounds.state_limit
        error_limit = _GUARD_SHARE * bounds.error_limit
        reference, budget = bounds.reference, bounds.budget

        def guarded(t, x, u, params):
            self.calls += 1
            values = x.tolist()
            qd1, qd2 = reference(t)[:2]
            # A finite sum means finite values (a NaN or inf makes it so).
            if not (math.isfinite(sum(values)) and self.calls < budget
                    and max(values) < state_limit and -min(values) < state_limit
                    and abs(qd1 - values[r1]) < error_limit
                    and abs(qd2 - values[r2]) < error_limit):
                raise _NearBound
            if report is not None:
                report(t)
            return function(t, x, u, params)
        return guarded


class _Watch:
    """The run's one terminal solver event: zero when it must stop.

    Evaluated after every solver step (and in the root search that follows
    a sign change), so it is on floats: a state beyond the state limit, a
    tracking error beyond the error limit (:func:`divergence_bounds`), a
    value that is not finite, or the budget of right-hand side calls used
    up.  Each is a margin, positive while the run may go on, and the event
    is the smallest; which one it was at the last evaluation (the root
    search ends at the crossing) says why the run stopped.  It also
    reports progress.
    """

    terminal = True

    def __init__(self, bounds, counted, progress):
        self.rows, self.reference = bounds.rows, bounds.reference
        self.state_limit, self.error_limit = bounds.state_limit, bounds.error_limit
        self.counted, self.budget, self.method = counted, bounds.budget, bounds.method
        self.report = None if progress is None else _Progress(progress, bounds.tf)
        self.time = self.cause = self.used_up_at = None

    def __call__(self, t, x):
        if self.report is not None:
            self.report(t)
        self.time = t
        values = x.tolist()
        # A finite sum means finite values; only a blow-up pays for the scan.
        if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
            self.cause = "non-finite"
            return -1.0
        r1, r2 = self.rows
        qd1, qd2 = self.reference(t)[:2]
        margins = (
            (self.state_limit - max(max(values), -min(values)), "state"),
            (self.error_limit - max(abs(qd1 - values[r1]), abs(qd2 - values[r2])), "error"),
            (self._budget_margin(t), "budget"))
        margin, self.cause = min(margins)
        return margin

    def _budget_margin(self, t):
        left = self.budget - self.counted.calls
        if left <= 0 and self.used_up_at is None:
            self.used_up_at = t
        # Once used up, a function of t with its root where the budget ran
        # out: the solver's root search on the last step then finds it
        # (a constant gave it no sign change, and a ValueError).
        return float(left) if self.used_up_at is None else float(self.used_up_at - t)

    def stop(self):
        """``(status, reason)`` of the stop this event made, in words."""
        if self.cause == "budget":
            return "stopped", stopped_reason(self.budget, self.time, self.method)
        return "diverged", {
            "non-finite": "a value became infinite or NaN",
            "state": f"a state passed {self.state_limit:.4g} rad, rad/s or rad s",
            "error": f"a tracking error grew half a turn ({DIVERGENCE_ERROR_GROWTH:.4g} rad) "
                     "beyond what the run explains"}[self.cause]


def error_envelopes(t, e, trajectory):
    """``(before, last)``: the largest ``|e|`` [rad] over the run's two last windows.

    A window is one cycle of a periodic reference, so that a steady
    periodic error compares equal with itself, or a quarter of the run for
    one that is not periodic; both lie in the run's second half, past the
    start's transient.  None where two windows do not fit there.  See
    :data:`UNSTABLE_GROWTH`.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 4:
        return None
    span = t[-1] - t[0]
    window = getattr(trajectory, "cycle_time", None) or span / 4.0
    if 2.0 * window > span / 2.0 * (1.0 + 1e-9):
        return None
    last = t >= t[-1] - window
    before = (t >= t[-1] - 2.0 * window) & ~last
    if not before.any():
        return None
    size = np.max(np.abs(e), axis=0)
    return float(size[before].max()), float(size[last].max())


def growth_reason(t, e, trajectory):
    """The reason a complete run is unstable, in words, or None."""
    envelopes = error_envelopes(t, e, trajectory)
    if envelopes is None:
        return None
    before, last = envelopes
    if last > UNSTABLE_FLOOR and last > (1.0 + UNSTABLE_GROWTH) * before:
        windows = "cycles" if getattr(trajectory, "cycle_time", None) else "quarters"
        return (f"the tracking error's envelope grows ({before:.3g} to {last:.3g} rad over "
                f"the last two {windows} of the run): the loop is unstable")
    return None


def _stop(response, timepts, watch):
    """``(status, time, reason, samples to keep)`` of the run.

    Time and reason are None for a run that reached ``tf``.  Only the finite
    samples are kept: past a blow-up nothing is physical.
    """
    finite = np.all(np.isfinite(response.outputs), axis=0)
    keep = len(response.time) if finite.all() else int(np.argmin(finite))
    if len(response.time) < len(timepts):
        if watch is None or watch.cause is None:  # not stopped by the event: a non-finite value
            return "diverged", response.time[keep - 1] if keep else 0.0, \
                "a value became infinite or NaN", keep
        status, reason = watch.stop()
        return status, watch.time, reason, keep
    if keep < len(response.time):
        return "diverged", response.time[keep], "a value became infinite or NaN", keep
    return "ok", None, None, keep


def _result(law, scenario, response, stop, nfev, wall_time, system):
    status, stopped_at, reason, keep = stop
    t = np.asarray(response.time)[:keep]
    outputs = response.outputs[:, :keep]
    labels = list(response.output_labels)

    def signal(base):
        if f"{base}[0]" not in labels:
            return None
        rows = [labels.index(f"{base}[{joint}]") for joint in range(2)]
        return np.asarray(outputs[rows])

    return SimulationResult(
        law=law, scenario=scenario, response=response, t=t,
        q=signal("q"), dq=signal("dq"), q_desired=signal("q_d"),
        dq_desired=signal("dq_d"), e=signal("e"), de=signal("de"),
        tau=signal("tau"), eps=signal("eps"), tau_cmd=signal("tau_cmd"),
        states=_own_states(law, system, response, keep), status=status, reason=reason,
        stopped_at=None if stopped_at is None else float(stopped_at), nfev=nfev,
        wall_time=wall_time)


def _own_states(law, system, response, keep):
    """``{name: (n, N) array}`` of the law's own states and its blocks' states."""
    labels = list(response.state_labels)
    found = {}
    for name in law.states:
        rows = [i for i, label in enumerate(labels) if label.startswith(f"controller_{name}[")]
        found[name] = np.asarray(response.states[rows, :keep])
    for block in system.syslist:
        if block.nstates and block.name not in ("arm", "integrator", "controller"):
            rows = [labels.index(f"{block.name}_{label}") for label in block.state_labels]
            found[block.name] = np.asarray(response.states[rows, :keep])
    return found
