"""Running the closed loop: :func:`simulate` and :class:`SimulationResult`."""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field

import control as ct
import numpy as np

from .controllers import Law, get_law
from .diagram import closed_loop
from .dynamics import tool_position
from .errors import SimulationError
from .files import atomic_writer
from .scenario import STATE_LIMIT, Scenario

__all__ = ["simulate", "SimulationResult", "DIVERGENCE_LIMIT", "CSV_COLUMNS"]

#: A run is declared diverged once any state (angle [rad], rate [rad/s],
#: integral [rad s]) exceeds this in magnitude: far beyond any motion the
#: laws produce when stable (the seed's run stays below 1 rad/s), far below
#: overflow.  The initial state must lie inside it.
DIVERGENCE_LIMIT = STATE_LIMIT

#: ...or once a joint's tracking error exceeds what its start can explain by
#: more than half a turn [rad]: the arm has lost the reference and is
#: swinging over, whatever it does next.  What the start explains is
#: ``|e(0)| + |de(0)| / sqrt(Kp)``, a bound on the excursion of a well-damped
#: error with natural frequency ``sqrt(Kp)``.
DIVERGENCE_ERROR_GROWTH = np.pi

#: Column names of :meth:`SimulationResult.to_csv`; ``pid`` adds ``eps1, eps2``.
CSV_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "q1d", "q2d", "e1", "e2",
               "tau1", "tau2")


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
        Joint torques [N m].
    eps : ndarray or None
        Integral of the error [rad s], ``pid`` only.
    diverged : bool
        True if the run was stopped because the loop went unstable: a state
        left ``|x| <= DIVERGENCE_LIMIT``, a tracking error grew by more than
        ``DIVERGENCE_ERROR_GROWTH`` (half a turn) beyond what its initial
        value explains, or a value became non-finite.  The arrays end at
        that time.
    diverged_at : float or None
        Time [s] at which the bound was crossed (the arrays end at the last
        sample before it).
    divergence_reason : str or None
        Why the run was declared diverged, in words.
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
    diverged: bool = False
    diverged_at: float | None = None
    divergence_reason: str | None = None
    nfev: int | None = None
    wall_time: float = 0.0

    @property
    def complete(self):
        """True if the run reached ``tf``."""
        return not self.diverged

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
                             ("tau", self.tau), ("eps", self.eps)):
            if signal is None:
                continue
            for joint in range(2):
                label = name.format(joint + 1) if "{}" in name else f"{name}{joint + 1}"
                data[label] = signal[joint]
        return data

    def to_csv(self, path):
        """Write one row per sample, full precision (``repr`` of each float).

        Header ``t,q1,q2,dq1,dq2,q1d,q2d,e1,e2,tau1,tau2`` (``pid`` adds
        ``eps1,eps2``).  The file is written to a temporary name and renamed
        into place, so a failure never leaves a truncated file.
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


def simulate(law, scenario=None, **overrides):
    """Simulate the closed loop of `law` over ``linspace(0, tf, samples)``.

    Parameters
    ----------
    law : str, int or Law
        ``"ct"``, ``"ct-gravity"``, ``"pd-gravity"``, ``"pid"`` or 1-4.
    scenario : Scenario, optional
        Defaults to Lewis Example 3.4-1 (:class:`Scenario()`).
    **overrides
        Scenario fields to change for this run, e.g. ``ki=100``, ``tf=5``,
        ``method="RK23", rtol=1e-3, atol=1e-6`` (the seed's solver).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        For an unknown law or a bad override.
    SimulationError
        If the solver fails (its own message is included).  Divergence of
        an unstable loop is not an error: the result says ``diverged``.

    Examples
    --------
    >>> r = simulate("ct", tf=1.0, samples=11)
    >>> r.q.shape, r.diverged
    ((2, 11), False)
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if overrides:
        scenario = scenario.replace(**overrides)
    system = closed_loop(law, scenario)
    counter = _count_evaluations(system)
    timepts = np.linspace(0.0, scenario.tf, scenario.samples)

    left_bounds = _divergence_event(system, scenario)

    start = time.perf_counter()
    with np.errstate(all="ignore"):
        response = ct.input_output_response(
            system, timepts, 0.0, initial_state(system, scenario),
            solve_ivp_method=scenario.method, ignore_errors=True,
            solve_ivp_kwargs={"rtol": scenario.rtol, "atol": scenario.atol,
                              "events": left_bounds})
    wall_time = time.perf_counter() - start
    if not response.success:
        raise SimulationError(
            f"law {law.name}: the solver ({scenario.method}) failed at "
            f"t = {response.time[-1]:.6g} s: {response.message}")
    return _result(law, scenario, response, _stop(response, timepts, left_bounds),
                   counter(), wall_time)


def initial_state(system, scenario):
    """The closed loop's initial state vector, from ``scenario.x0``.

    The arm starts at ``x0``; the PID integrator at zero.
    """
    x0 = np.zeros(system.nstates)
    names = ("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]")
    for name, value in zip(names, scenario.x0):
        x0[system.state_labels.index(name)] = value
    return x0


def _divergence_event(system, scenario):
    """A terminal solver event: zero when the loop is declared diverged.

    The event remembers, from its last evaluation (the solver's root search
    ends at the crossing), the time and which bound was crossed.
    """
    rows = [system.state_labels.index(f"arm_q[{joint}]") for joint in range(2)]
    q_d0, dq_d0, _ = scenario.trajectory.desired(0.0)
    e0 = np.abs(q_d0 - np.asarray(scenario.x0[:2]))
    de0 = np.abs(dq_d0 - np.asarray(scenario.x0[2:]))
    error_limit = DIVERGENCE_ERROR_GROWTH + np.max(e0 + de0 / np.sqrt(scenario.kp))

    def margin(t, x):
        margin.time = t
        if not np.all(np.isfinite(x)):
            margin.reason = "a value became infinite or NaN"
            return -1.0
        error = np.max(np.abs(scenario.trajectory.desired(t)[0] - x[rows]))
        # Both margins are positive while the run is healthy; the smaller
        # crosses zero first.
        state_margin = DIVERGENCE_LIMIT - np.max(np.abs(x))
        error_margin = error_limit - error
        margin.reason = (
            f"a state passed {DIVERGENCE_LIMIT:g} rad, rad/s or rad s"
            if state_margin < error_margin else
            f"a tracking error grew half a turn ({DIVERGENCE_ERROR_GROWTH:.4g} rad) "
            "beyond what its initial value explains")
        return min(state_margin, error_margin)

    margin.terminal = True
    margin.time, margin.reason = None, None
    return margin


def _count_evaluations(system):
    # The number of right-hand side calls is a property of the run, not of
    # any block, so it is counted on this one closed-loop object only.
    calls = [0]
    rhs = system._rhs

    def counted(t, x, u):
        calls[0] += 1
        return rhs(t, x, u)

    system._rhs = counted
    return lambda: calls[0]


def _stop(response, timepts, event):
    """``(time, reason, samples to keep)`` of the run.

    Time and reason are None for a run that reached ``tf``.  Only the finite
    samples are kept: past a blow-up nothing is physical.
    """
    finite = np.all(np.isfinite(response.outputs), axis=0)
    keep = len(response.time) if finite.all() else int(np.argmin(finite))
    if len(response.time) < len(timepts):
        return event.time, event.reason, keep
    if keep < len(response.time):
        return response.time[keep], "a value became infinite or NaN", keep
    return None, None, keep


def _result(law, scenario, response, stop, nfev, wall_time):
    diverged_at, reason, keep = stop
    diverged = diverged_at is not None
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
        tau=signal("tau"), eps=signal("eps"), diverged=diverged,
        diverged_at=None if diverged_at is None else float(diverged_at),
        divergence_reason=reason, nfev=nfev,
        wall_time=wall_time)
