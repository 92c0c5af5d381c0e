r"""Linearised analysis of the closed loop: poles, loop margins, ``Ki < Kp Kv``.

Everything here is computed by :func:`control.linearize` of the same
block diagram that :func:`twolink_ctl.simulate` integrates
(:func:`twolink_ctl.diagram.closed_loop` with ``reference="input"``); no
hand-linearised model is used.  Hand-derived results are what the tests
check these numbers against.

Three kinds of result
---------------------
**Frozen-time closed-loop poles.**  At times ``t_k`` over one cycle of the
reference (default 50), the closed loop is linearised at the desired state
(``q = q_d(t_k)``, ``dq = dq_d(t_k)``, ``eps = 0``) with the reference as
an input held at its value at ``t_k``.  The poles are those of the
tracking-error dynamics, not of the signal generator.  The same is done
*at rest*: a fixed configuration, zero velocity, a constant reference.

**Loop margins at the plant input.**  The loop is broken at the joint
torques (controller output ``tau_cmd``, arm input ``tau``), the
controller and arm are linearised, and for each joint the gain margin,
phase margin and crossover frequencies are computed with
:func:`control.stability_margins` with the other joint's loop closed
(loop-at-a-time), plus the MIMO disk margin (:func:`control.disk_margins`).
python-control assumes negative feedback, so the loop transfer function is
``L = -d tau_cmd / d tau``.

**The stability condition of PID, three ways.**  Routh-Hurwitz on
``s^3 + Kv s^2 + Kp s + Ki`` gives ``Ki < Kp Kv``
(:func:`ki_limit_routh_hurwitz`); bisection on ``Ki`` for the linearised
diagram's worst real part crossing zero (:func:`ki_limit_linearized`);
simulations of the nonlinear diagram just below and just above the limit
(:func:`simulation_check`).

What frozen-time analysis proves, and what it does not
------------------------------------------------------
At rest the linearisation is a genuine linear model of small motions, and
Lyapunov's indirect method applies: all poles in the open left half-plane
means the rest point is locally exponentially stable; a pole in the right
half-plane means it is unstable.  Along a moving reference the linearised
error dynamics are *time-varying*, ``de/dt = A(t) e``.  Freezing ``t`` and
asking whether each ``A(t_k)`` is Hurwitz is a heuristic: a time-varying
system can be unstable although every frozen ``A(t)`` is stable (and the
reverse), and samples at 50 instants say nothing about the instants in
between.  It is a sound test only when ``A(t)`` changes slowly compared
with the decay rates (or, as for exact computed torque, does not change at
all).  Frozen-time poles are evidence, not proof; the simulation is the
check.

Why the loop margins move with the configuration
------------------------------------------------
With exact model knowledge computed torque cancels the arm's nonlinear
terms, so the *closed-loop* error obeys ``e'' + Kv e' + Kp e = 0`` at every
configuration: its poles never move.  A loop broken at the torque does not
see that cancellation.  Linearised at ``q`` it is

    L(s) = (M (Kv s + Kp) - dG/dq) (M s^2 + dG/dq)^-1,

(at rest; moving points add velocity terms), so gravity's stiffness
``dG/dq`` shifts the loop.  It vanishes at ``q = (0, 0)`` (arm horizontal),
where each joint's loop is exactly ``(Kv s + Kp) / s^2`` (PID:
``(Kv s^2 + Kp s + Ki) / s^3``).  Where ``dG/dq`` has a negative eigenvalue
(near the horizontal: unless both links point below it) the arm with its
torque held fixed falls away: ``M s^2 + dG/dq`` has a real pole in the right
half-plane, and the loop can have a small *lower* gain margin (reduce the
gain that far and the controller no longer holds the arm up).  Where it is
positive definite the arm with fixed torque swings like a pendulum instead.
"""

from __future__ import annotations

import functools
import math
import time as _time
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy import optimize

from .laws import Law, get_law
from .diagram import blocks, closed_loop
from .errors import ParameterError
from .scenario import Scenario
from .signals import JOINTS, indexed
from .validation import finite_vector, nonnegative_number, positive_number, whole_number

__all__ = [
    "DEFAULT_TIMES", "REST_CONFIGURATION", "FINITE_DIFFERENCE_STEP",
    "LinearizationPoint", "rest_point", "trajectory_point", "frozen_times",
    "linearize_closed_loop", "open_loop_at_torque", "linearize_loop_at_torque",
    "joint_loop", "damping_ratios",
    "PoleAnalysis", "frozen_time_analysis", "rest_analysis",
    "JointMargins", "LoopMargins", "MarginRange", "loop_margins",
    "margins_along_trajectory", "disk_margin",
    "ki_limit_routh_hurwitz", "ki_limit_linearized", "KiSweep", "ki_sweep",
    "SimulationCheck", "simulation_check",
    "LawAnalysis", "analyze", "json_number", "markdown_report",
    "format_number", "format_poles",
]

#: Number of frozen times ``t_k`` over one cycle of the reference.
DEFAULT_TIMES = 50

#: The rest configuration of the margins and the Ki limit: arm horizontal,
#: where gravity's stiffness dG/dq vanishes [rad].
REST_CONFIGURATION = (0.0, 0.0)

#: Step of the central differences [rad, rad/s, rad s, N m]: the truncation
#: error of a central difference is O(h^2), its rounding error
#: O(1e-16 |f| / h); 1e-5 balances the two for signals of order 1-100.
#: Measured at rest against the analytic characteristic polynomials, the
#: coefficients agree to 4e-12 relative (forward differences at
#: control.linearize's default 1e-6 give 5e-11 and, away from rest, an
#: O(h) truncation error).
FINITE_DIFFERENCE_STEP = 1e-5

# A real part within this fraction of the largest pole magnitude of zero is
# "on the imaginary axis": the linearisation is accurate to ~1e-11
# relative, so anything smaller cannot be told from zero.
_AXIS_TOLERANCE = 1e-8


# -- operating points ---------------------------------------------------------

@dataclass(frozen=True)
class LinearizationPoint:
    """Where the diagram is linearised: the arm's state and the reference.

    Attributes
    ----------
    q, dq : tuple of 2 floats
        Joint angles [rad] and rates [rad/s]; the state of the arm, which is
        also the desired state (zero tracking error).
    ddq_d : tuple of 2 floats
        Desired acceleration [rad/s^2] (an input for laws with feed-forward).
    t : float or None
        Time on the reference [s], or None at rest.
    """

    q: tuple
    dq: tuple = (0.0, 0.0)
    ddq_d: tuple = (0.0, 0.0)
    t: float | None = None

    @property
    def label(self):
        """A few words for tables, e.g. ``"rest at q = (0, 0) rad"``."""
        q = f"({self.q[0]:.4g}, {self.q[1]:.4g}) rad"
        return f"rest at q = {q}" if self.t is None else f"t = {self.t:.4g} s, q_d = {q}"


def rest_point(q=REST_CONFIGURATION):
    """The arm at rest at configuration `q` [rad], with a constant reference.

    Examples
    --------
    >>> rest_point((0.5, 0.0)).label
    'rest at q = (0.5, 0) rad'
    """
    return LinearizationPoint(q=finite_vector("at", q, JOINTS))


def trajectory_point(scenario, t):
    """The desired state of `scenario`'s reference at time `t` [s]."""
    q_d, dq_d, ddq_d = scenario.trajectory.desired(float(t))
    return LinearizationPoint(q=tuple(map(float, q_d)), dq=tuple(map(float, dq_d)),
                              ddq_d=tuple(map(float, ddq_d)), t=float(t))


def frozen_times(scenario=None, count=DEFAULT_TIMES):
    """`count` evenly spaced times [s] over one cycle ``[0, 2P)`` of the reference.

    Examples
    --------
    >>> frozen_times(count=4).tolist()
    [0.0, 0.5, 1.0, 1.5]
    """
    scenario = Scenario() if scenario is None else scenario
    count = whole_number("times", count, 1)
    return np.linspace(0.0, scenario.trajectory.cycle_time, count, endpoint=False)


# -- linearisation ------------------------------------------------------------

def _central_linearization(system, x0, u0, step):
    """``control.linearize`` with central differences, signal names kept.

    The average of a forward (``eps = +h``) and a backward (``eps = -h``)
    difference is the central difference, accurate to O(h^2).
    """
    ahead = ct.linearize(system, x0, u0, eps=step)
    behind = ct.linearize(system, x0, u0, eps=-step)
    A, B, C, D = ((getattr(ahead, m) + getattr(behind, m)) / 2 for m in "ABCD")
    return ct.ss(A, B, C, D, inputs=system.input_labels,
                 outputs=system.output_labels, states=system.state_labels,
                 name=f"{system.name}$linearized")


def _set(vector, labels, name, value):
    """Set ``vector[labels.index(name)] = value``; names, not positions."""
    vector[labels.index(name)] = value


def _operating_vectors(system, point, state_prefix, reference_inputs=True):
    """State and input vectors of `system` at `point`, found by label."""
    x0 = np.zeros(system.nstates)
    u0 = np.zeros(system.ninputs)
    states, inputs = list(system.state_labels), list(system.input_labels)
    for j in range(JOINTS):
        _set(x0, states, f"{state_prefix}q[{j}]", point.q[j])
        _set(x0, states, f"{state_prefix}dq[{j}]", point.dq[j])
        if reference_inputs:
            _set(u0, inputs, f"q_d[{j}]", point.q[j])
            _set(u0, inputs, f"dq_d[{j}]", point.dq[j])
            if f"ddq_d[{j}]" in inputs:
                _set(u0, inputs, f"ddq_d[{j}]", point.ddq_d[j])
    # The PID integral starts (and is linearised) at eps = 0: zeros already.
    return x0, u0


def linearize_closed_loop(law, scenario=None, point=None, step=FINITE_DIFFERENCE_STEP):
    """The closed loop of `law` linearised at `point`, reference as input.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
        Lewis Example 3.4-1 by default.
    point : LinearizationPoint, optional
        Defaults to :func:`rest_point` at ``q = (0, 0)``.
    step : float
        Central-difference step.

    Returns
    -------
    control.StateSpace
        States ``arm_q[0..1]``, ``arm_dq[0..1]`` (and ``integrator_eps[0..1]``),
        inputs ``q_d``, ``dq_d`` (``ddq_d``), outputs as
        :func:`~twolink_ctl.closed_loop` with ``reference="input"``.

    Examples
    --------
    >>> import numpy as np
    >>> A = linearize_closed_loop("ct").A
    >>> np.round(np.poly(A), 6).tolist()     # (s^2 + 20 s + 100)^2
    [1.0, 40.0, 600.0, 4000.0, 10000.0]
    """
    scenario = Scenario() if scenario is None else scenario
    point = rest_point() if point is None else point
    system = _closed_loop_with_reference_input(get_law(law), scenario)
    x0, u0 = _operating_vectors(system, point, "arm_")
    return _central_linearization(system, x0, u0, step)


# Building a diagram costs more than linearising it; the frozen-time loops
# linearise one diagram at many points.  Laws and scenarios are frozen
# (hashable) dataclasses, and the cached systems are never modified.
@functools.lru_cache(maxsize=16)
def _closed_loop_with_reference_input(law, scenario):
    return closed_loop(law, scenario, reference="input")


@functools.lru_cache(maxsize=16)
def _cached_open_loop_at_torque(law, scenario):
    return open_loop_at_torque(law, scenario)


def open_loop_at_torque(law, scenario=None):
    r"""The diagram of `law` broken at the joint torques.

    The same blocks as :func:`~twolink_ctl.closed_loop` (from
    :func:`~twolink_ctl.diagram.blocks`), wired by name except for the one
    wire ``controller.tau -> arm.tau``, which is cut::

        q_d, dq_d, (ddq_d)      +------------+  tau_cmd
        ----------------------->| controller |---------->   (output)
                  +------------>|  (+ errors,|
                  |   q, dq     | integrator)|
                  |             +------------+
                  |   +-----+
                  +---| arm |<--------------------------   tau (input)
                      +-----+

    Inputs
    ------
    q_d[0..1], dq_d[0..1] (, ddq_d[0..1]) : the reference
    tau[0], tau[1] : torque applied to the arm [N m]

    Outputs
    -------
    tau_cmd[0], tau_cmd[1] : torque the controller commands [N m]

    Closing ``tau = tau_cmd`` gives back the closed loop.
    """
    law = get_law(law)
    parts = blocks(law, scenario, reference="input")
    providers = {}
    for part in parts:
        for name in part.output_labels:
            providers.setdefault(name, []).append(part.name)
    connections, external = [], {}
    for part in parts:
        for name in part.input_labels:
            cut = part.name == "arm" and name in indexed("tau")
            if name in providers and not cut:
                (source,) = providers[name]
                connections.append([f"{part.name}.{name}", f"{source}.{name}"])
            else:
                external.setdefault(name, []).append(f"{part.name}.{name}")
    names = list(external)
    return ct.interconnect(
        parts, connections=connections, inplist=[external[n] for n in names],
        inputs=names, outlist=[f"controller.{n}" for n in indexed("tau")],
        outputs=indexed("tau_cmd"), name=f"open_loop_at_torque[{law.name}]")


def linearize_loop_at_torque(law, scenario=None, point=None, step=FINITE_DIFFERENCE_STEP):
    """The 2x2 loop transfer function at the plant input, as state space.

    Linearises :func:`open_loop_at_torque` at `point` (the arm's torque
    input held at the controller's torque there, so closing the linear loop
    gives the closed-loop linearisation) and returns
    ``L = -d tau_cmd / d tau``: python-control's margins assume negative
    feedback, ``u = -L u``.

    Returns
    -------
    control.StateSpace
        Inputs ``tau[0], tau[1]``, outputs ``tau_cmd[0], tau_cmd[1]``.
    """
    scenario = Scenario() if scenario is None else scenario
    point = rest_point() if point is None else point
    system = _cached_open_loop_at_torque(get_law(law), scenario)
    x0, u0 = _operating_vectors(system, point, "arm_")
    inputs = list(system.input_labels)
    torque = [inputs.index(name) for name in indexed("tau")]
    # The torque the controller commands at the point: feed back its output.
    u0[torque] = system.output(0.0, x0, u0)
    linear = _central_linearization(system, x0, u0, step)
    return ct.ss(linear.A, -linear.B[:, torque], linear.C, -linear.D[:, torque],
                 inputs=indexed("tau"), outputs=indexed("tau_cmd"),
                 states=linear.state_labels, name=f"L[{get_law(law).name}]")


def joint_loop(loop, joint):
    """Loop-at-a-time: joint `joint`'s loop with the other joint's loop closed.

    For the 2x2 loop ``L`` this is ``L_ii - L_ij (1 + L_jj)^-1 L_ji``.
    """
    closing = np.zeros((JOINTS, JOINTS))
    other = 1 - joint
    closing[other, other] = 1.0
    closed = ct.feedback(loop, ct.ss([], [], [], closing), sign=-1)
    return closed[joint, joint]


# -- poles --------------------------------------------------------------------

def damping_ratios(poles):
    """Damping ratio ``-Re p / |p|`` of each pole; 0 for a pole at the origin.

    Examples
    --------
    >>> damping_ratios([-1 + 1j, -2, 0]).round(4).tolist()
    [0.7071, 1.0, 0.0]
    """
    poles = np.asarray(poles, dtype=complex)
    size = np.abs(poles)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(size > 0, -poles.real / np.where(size > 0, size, 1.0), 0.0)
    return zeta


def _sorted_poles(poles):
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, poles.real))]


@dataclass(frozen=True, eq=False)
class PoleAnalysis:
    """Closed-loop poles of one law at one or more linearisation points.

    Attributes
    ----------
    law : Law
    points : tuple of LinearizationPoint
    poles : list of ndarray (complex)
        Poles [1/s] at each point, sorted by real part.
    max_real_parts : ndarray
        Worst (largest) real part at each point [1/s].
    min_dampings : ndarray
        Smallest damping ratio at each point.
    """

    law: Law
    points: tuple
    poles: list = field(repr=False)

    @property
    def times(self):
        """Times ``t_k`` [s] of the points (NaN-free: rest points have none)."""
        return np.array([p.t for p in self.points if p.t is not None])

    @property
    def max_real_parts(self):
        return np.array([p.real.max() for p in self.poles])

    @property
    def min_dampings(self):
        return np.array([damping_ratios(p).min() for p in self.poles])

    @property
    def max_real_part(self):
        """The worst real part over all points [1/s]."""
        return float(self.max_real_parts.max())

    @property
    def min_damping(self):
        """The smallest damping ratio over all points."""
        return float(self.min_dampings.min())

    @property
    def worst_index(self):
        """Index of the point with the worst real part."""
        return int(np.argmax(self.max_real_parts))

    @property
    def axis_tolerance(self):
        """Real parts within this of zero count as on the imaginary axis [1/s]."""
        scale = max(1.0, max(float(np.abs(p).max()) for p in self.poles))
        return _AXIS_TOLERANCE * scale

    @property
    def stable(self):
        """True if every linearisation has all poles strictly in the left half-plane."""
        return self.max_real_part < -self.axis_tolerance

    @property
    def verdict(self):
        """``"stable"``, ``"marginally stable"`` or ``"unstable"``."""
        if self.stable:
            return "stable"
        return "marginally stable" if self.max_real_part <= self.axis_tolerance \
            else "unstable"

    def offending_poles(self):
        """``[(point, poles with Re >= -tolerance), ...]`` for the points that fail."""
        found = []
        for point, poles in zip(self.points, self.poles):
            bad = poles[poles.real >= -self.axis_tolerance]
            if bad.size:
                found.append((point, bad))
        return found


def _poles_at(law, scenario, points):
    return [_sorted_poles(np.linalg.eigvals(linearize_closed_loop(law, scenario, p).A))
            for p in points]


def frozen_time_analysis(law, scenario=None, times=None):
    """Frozen-time closed-loop poles along the reference.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
    times : array_like or int, optional
        Times [s], or a number of times over one cycle of the reference;
        :data:`DEFAULT_TIMES` by default.

    Returns
    -------
    PoleAnalysis
        With ``.times``, ``.poles``, ``.max_real_part``, ``.min_damping``,
        ``.stable``.

    Examples
    --------
    >>> r = frozen_time_analysis("ct", times=5)
    >>> r.stable, round(r.max_real_part, 3)
    (True, -10.0)
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    times = _times(scenario, times)
    points = tuple(trajectory_point(scenario, t) for t in times)
    return PoleAnalysis(law, points, _poles_at(law, scenario, points))


def rest_analysis(law, scenario=None, at=REST_CONFIGURATION):
    """Closed-loop poles at rest at configuration `at` [rad].

    With exact model knowledge the textbook theory is exact here: ``ct``,
    ``ct-gravity`` and ``pd-gravity`` give ``s^2 + Kv s + Kp`` per joint,
    ``pid`` gives ``s^3 + Kv s^2 + Kp s + Ki``.

    Examples
    --------
    >>> print(format_poles(rest_analysis("pid").poles[0]))
    -15.65 (×2), -2.174 ± 5.217j (×2)
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    points = (rest_point(at),)
    return PoleAnalysis(law, points, _poles_at(law, scenario, points))


def _times(scenario, times):
    if times is None:
        return frozen_times(scenario)
    if np.isscalar(times) and not isinstance(times, str):
        return frozen_times(scenario, times)
    values = np.atleast_1d(np.asarray(times, dtype=float))
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ParameterError(f"times must be finite and not empty, got {times!r}",
                             field="times", value=times)
    return values


# -- loop margins ---------------------------------------------------------------

@dataclass(frozen=True)
class JointMargins:
    """Classical margins of one joint's loop (loop-at-a-time).

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may change before instability (not
        dB).  ``inf`` if the Nyquist plot never crosses the negative real
        axis.  A value below 1 is a *lower* gain margin: the loop is
        conditionally stable and goes unstable if the gain is *reduced* by
        this factor (PID at rest: ``Ki / (Kp Kv)``).  Where the plot crosses
        the negative real axis more than once, :func:`control.stability_margins`
        returns the crossing whose margin is nearest to 1 (smallest
        ``|log gm|``), lower or upper.
    phase_margin_deg : float
        Phase margin [deg]; ``inf`` if ``|L|`` never crosses 1.
    gain_crossover_rad_s : float
        Frequency where ``|L(jw)| = 1`` [rad/s] (NaN if none).
    phase_crossover_rad_s : float
        Frequency where the phase crosses -180 deg, the one the gain margin
        belongs to [rad/s] (NaN if none).
    """

    gain_margin: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    phase_crossover_rad_s: float

    @property
    def gain_margin_kind(self):
        """``"lower"`` (below 1), ``"upper"``, or ``""`` when infinite."""
        if not math.isfinite(self.gain_margin):
            return ""
        return "lower" if self.gain_margin < 1 else "upper"

    @property
    def gain_margin_db(self):
        """The gain margin in dB (negative for a lower margin)."""
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def to_json_dict(self):
        return {name: json_number(getattr(self, name)) for name in FIGURES}


#: The figures of :class:`JointMargins`, in JSON order.
FIGURES = ("gain_margin", "phase_margin_deg", "gain_crossover_rad_s",
           "phase_crossover_rad_s")


@dataclass(frozen=True, eq=False)
class LoopMargins:
    """Margins of the loop broken at the joint torques, at one point.

    Attributes
    ----------
    point : LinearizationPoint
    joints : tuple of 2 JointMargins
        Joint 1 and joint 2 (loop-at-a-time, the other loop closed).
    disk_margin : float
        MIMO (balanced, skew 0) disk margin ``alpha``: the loop tolerates
        simultaneous, independent gain and phase changes in both channels
        within the disk of ``alpha`` (see :meth:`disk_gain_range`).
    loop : control.StateSpace
        The 2x2 loop transfer function ``L`` (negative-feedback convention).
    """

    point: LinearizationPoint
    joints: tuple
    disk_margin: float
    loop: ct.StateSpace = field(repr=False)

    def joint_loops(self):
        """Each joint's loop-at-a-time transfer function, round-off removed."""
        return [_clean_transfer_function(joint_loop(self.loop, j), name=f"joint {j + 1}")
                for j in range(JOINTS)]

    def disk_gain_range(self):
        """Gain factors ``(low, high)`` guaranteed by the disk margin."""
        a = self.disk_margin
        if a >= 2:
            return 0.0, math.inf
        return (1 - a / 2) / (1 + a / 2), (1 + a / 2) / (1 - a / 2)

    def disk_phase_margin_deg(self):
        """Phase change [deg] guaranteed in every channel at once by the disk margin."""
        a = self.disk_margin
        return 90.0 if a >= 2 else math.degrees(2 * math.atan(a / 2))

    def to_json_dict(self):
        data = {f"joint{j + 1}": m.to_json_dict() for j, m in enumerate(self.joints)}
        data["disk_margin"] = json_number(self.disk_margin)
        return data


def _clean_polynomial(coefficients, scale, tolerance=1e-9):
    """Zero the coefficients that are round-off at frequency `scale`.

    Term ``a_k s^k`` is compared with the largest term at ``s = scale``;
    below `tolerance` of it, ``a_k`` is finite-difference noise standing for
    an exact zero (e.g. the gravity stiffness at ``q = (0, 0)``).
    """
    c = np.array(coefficients, dtype=float)
    powers = scale ** np.arange(len(c) - 1, -1, -1, dtype=float)
    size = np.abs(c) * powers
    c[size < tolerance * size.max()] = 0.0
    nonzero = np.flatnonzero(c)
    return c[nonzero[0]:] if nonzero.size else np.zeros(1)


def _clean_transfer_function(system, name=None):
    """The SISO `system` as a transfer function with round-off removed.

    The conversion and the linearisation leave tiny coefficients where the
    exact loop has zeros (``s^2`` becomes ``s^2 + 4e-11 s + 2e-12``), and
    python-control's polynomial method then finds spurious crossings near
    1e-6 rad/s.  Coefficients below the accuracy of the linearisation at the
    loop's own frequency scale are set to exactly zero.
    """
    scale = float(np.abs(np.linalg.eigvals(system.A)).max()) if system.nstates else 1.0
    scale = scale if scale > 0 else 1.0
    tf = ct.tf(system)
    num = _clean_polynomial(tf.num_array[0, 0], scale)
    den = _clean_polynomial(tf.den_array[0, 0], scale)
    clean = ct.tf(num, den).minreal()
    return clean if name is None else ct.tf(clean, name=name)


def _joint_margins(siso):
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # A loop with integrators evaluates to infinity at w = 0; that is
        # expected and not a margin.
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(_clean_transfer_function(siso))
    return JointMargins(float(gm), float(pm), float(wgc), float(wpc))


def _structured_singular_value(matrices):
    """mu of 2x2 complex matrices for two independent complex scalars.

    mu equals the D-scaled bound ``min_d sigma_max(D M D^-1)``,
    ``D = diag(d, 1)``, for two complex scalar blocks.  Scaling leaves
    ``det M`` unchanged and minimises the Frobenius norm at
    ``d^2 = |m21| / |m12|``, to ``F = |m11|^2 + |m22|^2 + 2 |m12| |m21|``;
    the largest singular value of a 2x2 matrix with Frobenius norm^2 ``F``
    and determinant ``det`` is ``sqrt((F + sqrt(F^2 - 4 |det|^2)) / 2)``.

    Parameters
    ----------
    matrices : ndarray, shape (N, 2, 2)
    """
    m = np.asarray(matrices, dtype=complex)
    a, b, c, d = m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1]
    frobenius = abs(a)**2 + abs(d)**2 + 2 * abs(b) * abs(c)
    # F^2 - 4 |det|^2, expanded so that no two large terms cancel when the
    # matrix is (nearly) diagonal with |m11| = |m22|, as at rest.
    discriminant = (abs(a)**2 - abs(d)**2)**2 \
        + 4 * abs(b) * abs(c) * (abs(a)**2 + abs(d)**2) \
        + 8 * np.real(a * d * np.conj(b * c))
    return np.sqrt((frobenius + np.sqrt(np.maximum(discriminant, 0.0))) / 2)


def _disk_margin_at(loop, omega):
    """Balanced disk margin ``alpha(w)`` of `loop` at each frequency in `omega`."""
    try:
        return ct.disk_margins(loop, omega, skew=0.0, returnall=True)[0]
    except ct.ControlMIMONotImplemented:
        pass        # MIMO without slycot: the same formula, mu in closed form
    response = np.moveaxis(loop(1j * omega, squeeze=False), -1, 0)
    eye = np.eye(loop.noutputs)
    balanced = np.linalg.inv(eye + response) - eye / 2
    return 1.0 / _structured_singular_value(balanced)


def _frequency_grid(loop, points=800):
    """Frequencies [rad/s] three decades either side of the closed-loop poles.

    The sensitivity ``(I + L)^-1`` peaks near the closed-loop poles; the
    open-loop poles (integrators at 0) would not say where to look.
    """
    closed = ct.feedback(loop, ct.ss([], [], [], np.eye(loop.ninputs)), sign=-1)
    size = np.abs(np.linalg.eigvals(closed.A)) if closed.nstates else np.ones(1)
    size = size[size > 1e-9 * max(size.max(), 1.0)]
    low, high = (size.min(), size.max()) if size.size else (1.0, 1.0)
    return np.logspace(math.log10(low) - 3, math.log10(high) + 3, points)


def disk_margin(loop, omega=None):
    """The balanced (skew 0) disk margin of the square loop `loop`.

    ``alpha = 1 / max_w mu(S(jw) - I/2)`` with ``S = (I + L)^-1``.  Uses
    :func:`control.disk_margins` where it can (SISO, or MIMO with slycot
    installed); without slycot the MIMO value is the same formula with mu
    in closed form (:func:`_structured_singular_value`, exact for two
    independent complex scalar perturbations).  The worst frequency found on
    the grid is then refined.

    Parameters
    ----------
    loop : control.StateSpace
        Loop transfer function ``L`` (negative-feedback convention), 1x1 or 2x2.
    omega : array_like, optional
        Frequency grid [rad/s]; by default 800 points from three decades below to three above
        around the closed-loop poles.

    Returns
    -------
    float
    """
    if omega is None:
        omega = _frequency_grid(loop)
    omega = np.asarray(omega, dtype=float)
    with np.errstate(all="ignore"):
        values = _disk_margin_at(loop, omega)
        k = int(np.argmin(values))
        lo, hi = omega[max(k - 1, 0)], omega[min(k + 1, len(omega) - 1)]
        if not hi > lo:
            return float(values[k])
        refined = optimize.minimize_scalar(
            lambda lw: float(_disk_margin_at(loop, np.array([math.exp(lw)]))[0]),
            bounds=(math.log(lo), math.log(hi)), method="bounded",
            options={"xatol": 1e-10})
        return float(min(values[k], refined.fun))


def loop_margins(law, scenario=None, at=REST_CONFIGURATION, t=None):
    """Margins at the plant input: per joint (loop-at-a-time) and MIMO disk.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
    at : tuple of 2 floats
        Rest configuration [rad]; ``(0, 0)`` (arm horizontal) by default.
    t : float, optional
        If given, linearise instead at the desired state at time `t` [s].

    Returns
    -------
    LoopMargins

    Examples
    --------
    >>> m = loop_margins("ct")
    >>> m.joints[0].gain_margin, round(m.joints[0].phase_margin_deg, 3)
    (inf, 76.345)
    """
    scenario = Scenario() if scenario is None else scenario
    point = rest_point(at) if t is None else trajectory_point(scenario, t)
    loop = linearize_loop_at_torque(law, scenario, point)
    joints = tuple(_joint_margins(joint_loop(loop, j)) for j in range(JOINTS))
    return LoopMargins(point, joints, disk_margin(loop), loop)


@dataclass(frozen=True, eq=False)
class MarginRange:
    """Loop margins at a series of points, and their range.

    Attributes
    ----------
    margins : tuple of LoopMargins
    """

    margins: tuple

    @property
    def times(self):
        return np.array([m.point.t for m in self.margins])

    def values(self, joint, figure):
        """One figure of one joint (0 or 1) at every point, as an array."""
        return np.array([getattr(m.joints[joint], figure) for m in self.margins])

    def disk_margins(self):
        return np.array([m.disk_margin for m in self.margins])

    @staticmethod
    def _range(values):
        finite = values[~np.isnan(values)]
        if not finite.size:
            return math.nan, math.nan
        return float(finite.min()), float(finite.max())

    def range(self, joint, figure):
        """``(min, max)`` over the points, ignoring NaN (no crossover)."""
        return self._range(self.values(joint, figure))

    def to_json_dict(self):
        data = {}
        for joint in range(JOINTS):
            data[f"joint{joint + 1}"] = {
                figure: dict(zip(("min", "max"),
                                 map(json_number, self.range(joint, figure))))
                for figure in FIGURES}
        data["disk_margin"] = dict(zip(("min", "max"),
                                       map(json_number, self._range(self.disk_margins()))))
        return data


def margins_along_trajectory(law, scenario=None, times=None):
    """:func:`loop_margins` at each frozen time ``t_k``.

    Returns
    -------
    MarginRange
    """
    scenario = Scenario() if scenario is None else scenario
    return MarginRange(tuple(loop_margins(law, scenario, t=t)
                             for t in _times(scenario, times)))


# -- the stability condition of PID ---------------------------------------------

def ki_limit_routh_hurwitz(kp, kv):
    """The largest stable Ki by Routh-Hurwitz: ``Kp Kv`` [1/s^3].

    ``s^3 + Kv s^2 + Kp s + Ki`` has all roots in the left half-plane iff
    ``Kv > 0``, ``Ki > 0`` and ``Kv Kp > Ki`` (the first column of the Routh
    array is ``1, Kv, (Kv Kp - Ki)/Kv, Ki``).

    Examples
    --------
    >>> ki_limit_routh_hurwitz(100, 20)
    2000.0
    """
    return positive_number("kp", kp) * positive_number("kv", kv)


def _worst_real_part(scenario, ki, at):
    law = get_law("pid")
    return float(np.linalg.eigvals(
        linearize_closed_loop(law, scenario.replace(ki=ki), rest_point(at)).A).real.max())


def ki_limit_linearized(scenario=None, at=REST_CONFIGURATION, rtol=1e-9):
    """The Ki [1/s^3] where the linearised PID loop's poles cross the axis.

    Bisection on the worst real part of the poles of the diagram linearised
    at rest (:func:`rest_analysis`), bracketed by doubling from ``Ki = 1``
    without using the Routh-Hurwitz answer.

    Parameters
    ----------
    scenario : Scenario, optional
        Supplies Kp, Kv and the arm; its own Ki is ignored.
    at : tuple of 2 floats
        Rest configuration [rad].
    rtol : float
        Relative width of the final bracket.

    Examples
    --------
    >>> round(ki_limit_linearized(), 3)
    2000.0
    """
    scenario = Scenario() if scenario is None else scenario
    # The integrator pole sits at -Ki/Kp for small Ki: start from a small
    # Ki that is surely stable and double until the worst real part is > 0.
    low, high = 1.0, 2.0
    while _worst_real_part(scenario, low, at) >= 0:
        low /= 2
        if low < 1e-9:
            raise ParameterError("no stable Ki found for these Kp, Kv",
                                 field="ki", value=low)
    while _worst_real_part(scenario, high, at) < 0:
        low, high = high, 2 * high
        if high > 1e15:
            return math.inf
    while high - low > rtol * high:
        middle = 0.5 * (low + high)
        if _worst_real_part(scenario, middle, at) < 0:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


@dataclass(frozen=True, eq=False)
class KiSweep:
    """Worst real part of the linearised PID loop's poles against Ki.

    Attributes
    ----------
    ki : ndarray
        Integral gains [1/s^3].
    max_real_part : ndarray
        Worst real part [1/s] at each.
    kp, kv : float
        The other gains.
    """

    ki: np.ndarray
    max_real_part: np.ndarray
    kp: float
    kv: float


def ki_sweep(scenario=None, ki_values=None, at=REST_CONFIGURATION):
    """Worst real part of the poles at rest for a range of Ki (for a figure).

    Parameters
    ----------
    scenario : Scenario, optional
    ki_values : array_like, optional
        By default 101 values from 0 to twice the larger of ``Kp Kv`` and
        the scenario's Ki.
    at : tuple of 2 floats

    Returns
    -------
    KiSweep
    """
    scenario = Scenario() if scenario is None else scenario
    if ki_values is None:
        top = 2 * max(scenario.kp * scenario.kv, scenario.ki)
        ki_values = np.linspace(0.0, top, 101)
    ki_values = np.array([nonnegative_number("ki", float(k)) for k in ki_values])
    worst = np.array([_worst_real_part(scenario, k, at) for k in ki_values])
    return KiSweep(ki_values, worst, scenario.kp, scenario.kv)


@dataclass(frozen=True, eq=False)
class SimulationCheck:
    """One nonlinear simulation of ``pid`` at a chosen Ki.

    Attributes
    ----------
    ki : float
    factor : float
        ``ki`` divided by the limit it was chosen from.
    diverged : bool
        The simulation was stopped as diverged
        (:attr:`twolink_ctl.SimulationResult.divergence_reason` says why).
    diverged_at : float or None
    growth : float
        max |e| over the last quarter of the run divided by max |e| over
        its first quarter: below 1 the error dies out, above 1 it grows.
    tf : float
        Horizon [s].
    """

    ki: float
    factor: float
    diverged: bool
    diverged_at: float | None
    growth: float
    tf: float

    @property
    def converging(self):
        return not self.diverged and self.growth < 1.0

    @property
    def verdict(self):
        if self.diverged:
            return f"diverged at t = {self.diverged_at:.3g} s"
        return "error decays" if self.growth < 1.0 else "error grows"


def simulation_check(scenario=None, ki_limit=None, factors=(0.8, 1.25), tf=10.0,
                     samples=501):
    """Simulate ``pid`` just below and just above the Ki limit.

    Parameters
    ----------
    scenario : Scenario, optional
    ki_limit : float, optional
        Defaults to :func:`ki_limit_routh_hurwitz` of the scenario's gains.
    factors : sequence of float
        Multiples of the limit to try.
    tf : float
        Horizon [s] (short: the unstable run stops when it diverges).
    samples : int

    Returns
    -------
    list of SimulationCheck
    """
    from .simulation import simulate  # the simulation needs the solver; import late

    scenario = Scenario() if scenario is None else scenario
    if ki_limit is None:
        ki_limit = ki_limit_routh_hurwitz(scenario.kp, scenario.kv)
    checks = []
    for factor in factors:
        ki = factor * ki_limit
        result = simulate("pid", scenario, ki=ki, tf=tf, samples=samples)
        error = np.abs(result.e).max(axis=0)
        quarter = max(len(error) // 4, 1)
        first = error[:quarter].max()
        growth = float(error[-quarter:].max() / first) if first > 0 else math.inf
        checks.append(SimulationCheck(float(ki), float(factor), bool(result.diverged),
                                      result.diverged_at, growth, float(tf)))
    return checks


# -- one law, everything --------------------------------------------------------

def json_number(value):
    """`value` as JSON-safe data: ``"inf"``, ``"-inf"``, ``"nan"`` or a float.

    Examples
    --------
    >>> json_number(float("inf")), json_number(2)
    ('inf', 2.0)
    """
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


@dataclass(frozen=True, eq=False)
class LawAnalysis:
    """The full linearised analysis of one law (what ``twolink-analyze`` reports).

    Attributes
    ----------
    law : Law
    scenario : Scenario
    trajectory : PoleAnalysis
        Frozen-time poles at the ``t_k``.
    rest : PoleAnalysis
        Poles at rest at :data:`REST_CONFIGURATION`.
    margins : LoopMargins
        At the rest point.
    margins_along_trajectory : MarginRange
        At the ``t_k``.
    margins_at : tuple of LoopMargins
        At extra rest configurations the user asked for.
    ki_limit_routh_hurwitz, ki_limit_linearized : float or None
        ``pid`` only.
    ki_sweep : KiSweep or None
        ``pid`` only.
    simulation_checks : tuple of SimulationCheck
        ``pid`` only, when asked for.
    wall_time : float
        Seconds the analysis took.
    """

    law: Law
    scenario: Scenario
    trajectory: PoleAnalysis
    rest: PoleAnalysis
    margins: LoopMargins
    margins_along_trajectory: MarginRange
    margins_at: tuple = ()
    ki_limit_routh_hurwitz: float | None = None
    ki_limit_linearized: float | None = None
    ki_sweep: KiSweep | None = None
    simulation_checks: tuple = ()
    wall_time: float = 0.0

    @property
    def stable(self):
        """Every frozen-time linearisation and the rest point are stable."""
        return self.trajectory.stable and self.rest.stable

    @property
    def verdict(self):
        """One line: the law, stable or not, the worst pole, the Ki condition."""
        return _verdict(self)[0]

    def to_json_dict(self):
        """The machine-readable report; no bare Infinity or NaN anywhere."""
        data = {
            "law": self.law.name,
            "gains": {"kp": self.scenario.kp, "kv": self.scenario.kv,
                      "ki": self.scenario.ki},
            "times": [float(t) for t in self.trajectory.times],
            "poles": [[[json_number(p.real), json_number(p.imag)] for p in poles]
                      for poles in self.trajectory.poles],
            "max_real_part": json_number(self.trajectory.max_real_part),
            "min_damping": json_number(self.trajectory.min_damping),
            "stable": bool(self.trajectory.stable),
            "margins": self.margins.to_json_dict(),
            "margins_along_trajectory": self.margins_along_trajectory.to_json_dict(),
        }
        if self.law.integral_action:
            data["ki_limit_routh_hurwitz"] = json_number(self.ki_limit_routh_hurwitz)
            data["ki_limit_linearized"] = json_number(self.ki_limit_linearized)
        if self.margins_at:
            data["margins_at"] = [{"q": list(m.point.q), **m.to_json_dict()}
                                  for m in self.margins_at]
        return data

    def to_markdown(self, figures=()):
        """The report as Markdown, tables and a verdict line.

        `figures` are file names (relative to the report) shown at the end.
        """
        return markdown_report(self, figures=figures)


def analyze(law, scenario=None, times=None, at=(), simulation=False, simulation_tf=10.0):
    """Run every analysis of this module for one law.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
    times : array_like or int, optional
        Frozen times, or their number over one cycle (default 50).
    at : sequence of (q1, q2)
        Extra rest configurations [rad] for the loop margins.
    simulation : bool
        For ``pid``: also run :func:`simulation_check` (two short runs).
    simulation_tf : float
        Horizon of those runs [s].

    Returns
    -------
    LawAnalysis
    """
    start = _time.perf_counter()
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    times = _times(scenario, times)
    extra = {}
    if law.integral_action:
        rh = ki_limit_routh_hurwitz(scenario.kp, scenario.kv)
        extra = {
            "ki_limit_routh_hurwitz": rh,
            "ki_limit_linearized": ki_limit_linearized(scenario),
            "ki_sweep": ki_sweep(scenario),
            "simulation_checks": tuple(simulation_check(scenario, rh, tf=simulation_tf))
            if simulation else (),
        }
    result = LawAnalysis(
        law=law, scenario=scenario,
        trajectory=frozen_time_analysis(law, scenario, times),
        rest=rest_analysis(law, scenario),
        margins=loop_margins(law, scenario),
        margins_along_trajectory=margins_along_trajectory(law, scenario, times),
        margins_at=tuple(loop_margins(law, scenario, at=q) for q in at),
        **extra)
    return _replace_wall_time(result, _time.perf_counter() - start)


def _replace_wall_time(result, seconds):
    object.__setattr__(result, "wall_time", seconds)
    return result


def _verdict(analysis):
    """``(headline, details)``: one short line, and the evidence in a sentence."""
    law, rest, along = analysis.law.name, analysis.rest, analysis.trajectory
    condition = ""
    if analysis.law.integral_action:
        limit = analysis.ki_limit_routh_hurwitz
        sign = "<" if analysis.scenario.ki < limit else ">="
        condition = f"; Ki = {analysis.scenario.ki:g} {sign} Kp Kv = {limit:g}"
    if analysis.stable:
        headline = (f"law {law}: stable (worst real part {along.max_real_part:.4g} 1/s, "
                    f"smallest damping ratio {along.min_damping:.3g}{condition})")
        details = (f"The linearisation at rest and all {along.times.size} frozen-time "
                   "linearisations along the reference have every pole in the open "
                   "left half-plane.")
        return headline, details
    word = "UNSTABLE" if "unstable" in (rest.verdict, along.verdict) else "MARGINALLY STABLE"
    where = []
    rest_bad = rest.offending_poles()
    if rest_bad:
        on_axis = " on the imaginary axis" if rest.verdict == "marginally stable" else ""
        where.append(f"at rest, poles{on_axis} {format_poles(rest_bad[0][1])}")
    along_bad = along.offending_poles()
    if along_bad:
        k = along.worst_index
        poles = along.poles[k]
        where.append(f"along the reference at {len(along_bad)} of {along.times.size} "
                     f"times (worst t = {along.points[k].t:.3g} s: poles "
                     f"{format_poles(poles[poles.real >= -along.axis_tolerance])})")
    headline = f"law {law}: {word} ({'; '.join(where)}{condition})"
    details = ("A pole with a real part >= 0 (within the linearisation's accuracy) "
               "is listed above; an unstable gain set is a result of the analysis, "
               "not an error.")
    return headline, details


# -- the Markdown report --------------------------------------------------------

def format_number(value, digits=4):
    """A figure for a table: 4 significant digits, "inf", or "none" for NaN.

    Examples
    --------
    >>> format_number(76.34541525), format_number(float("inf")), format_number(float("nan"))
    ('76.35', 'inf', 'none')
    """
    value = float(value)
    if math.isnan(value):
        return "none"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}g}"


# Poles are shown to the accuracy a double pole has after linearisation
# (about 1e-5 relative): closer than this, two poles are one repeated pole.
_DISPLAY_TOLERANCE = 1e-4


def _pole_groups(poles):
    """Distinct poles as ``[(pole with Im >= 0, multiplicity), ...]``.

    Poles closer than :data:`_DISPLAY_TOLERANCE` (relative) count as one
    repeated pole, and a conjugate pair as one entry; the multiplicity of a
    pair is the number of pairs.  A real double pole split by round-off into
    ``-10 ± 2e-5j`` is shown as ``-10`` twice.
    """
    poles = np.asarray(poles, dtype=complex)
    if not poles.size:
        return []
    tol = _DISPLAY_TOLERANCE * max(1.0, float(np.abs(poles).max()))
    groups = []                      # [representative (Im >= 0), count of poles]
    for p in sorted(poles, key=lambda z: (z.real, abs(z.imag))):
        folded = complex(p.real, abs(p.imag))
        for group in groups:
            if abs(group[0] - folded) < tol:
                group[1] += 1
                break
        else:
            groups.append([folded, 1])
    out = []
    for p, count in groups:
        if p.imag < tol:
            out.append((complex(p.real, 0.0), count))
        else:
            out.append((p, count // 2 or 1))
    return out


def _pole_text(p, digits=4):
    if p.imag == 0:
        return f"{p.real:.{digits}g}"
    return f"{p.real:.{digits}g} ± {abs(p.imag):.{digits}g}j"


def format_poles(poles, digits=4):
    """Poles as text, conjugate pairs as ``a ± bj``, repeated ones counted.

    Examples
    --------
    >>> format_poles([-10, -10 + 2e-5j, -10 - 2e-5j, -10, -1 + 2j, -1 - 2j])
    '-10 (×4), -1 ± 2j'
    """
    parts = []
    for p, count in _pole_groups(poles):
        parts.append(_pole_text(p, digits) + (f" (×{count})" if count > 1 else ""))
    return ", ".join(parts)


def _textbook_polynomial(analysis):
    """The textbook characteristic polynomial per joint, as coefficients and text."""
    s = analysis.scenario
    if analysis.law.integral_action:
        return [1.0, s.kv, s.kp, s.ki], f"s^3 + {s.kv:g} s^2 + {s.kp:g} s + {s.ki:g}"
    return [1.0, s.kv, s.kp], f"s^2 + {s.kv:g} s + {s.kp:g}"


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def _rest_section(analysis):
    rest = analysis.rest
    poles = rest.poles[0]
    coefficients, polynomial = _textbook_polynomial(analysis)
    textbook = np.tile(np.roots(coefficients), JOINTS)
    rows = []
    for p, count in _pole_groups(poles):
        zeta = damping_ratios([p])[0]
        shown = f"{count} pair" + ("s" if count > 1 else "") if p.imag else str(count)
        rows.append([_pole_text(p, 6), shown,
                     f"{zeta:.4g}", f"{abs(p):.4g}"])
    exact_model = analysis.scenario.model is None or analysis.scenario.model == analysis.scenario.arm
    measured = np.poly(poles).real
    expected = np.poly(textbook).real
    agreement = float(np.max(np.abs(measured - expected) / np.maximum(np.abs(expected), 1e-300)))
    text = [
        "## Closed-loop poles at rest",
        "",
        f"Linearised at {rest.points[0].label}, zero velocity, constant reference: "
        f"**{rest.verdict}**; worst real part {rest.max_real_part:.6g} 1/s, smallest "
        f"damping ratio {rest.min_damping:.4g}.",
        "",
        _table(["pole [1/s]", "multiplicity", "damping ratio", "natural frequency [rad/s]"], rows),
        "",
        f"Textbook (exact model knowledge): each joint's error has the characteristic "
        f"polynomial `{polynomial}`, roots {format_poles(np.roots(coefficients), 6)}.",
    ]
    if exact_model:
        text.append(
            f"The linearised diagram's characteristic polynomial matches "
            f"`({polynomial})^2` to {agreement:.1e} relative in its coefficients.")
        if len({round(z.real, 2) for z in np.roots(coefficients)}) < len(coefficients) - 1:
            text.append(
                "(A repeated root is numerically sensitive: a perturbation d of the "
                "matrix moves a double pole by about sqrt(d), so the poles above "
                "agree with the textbook only to about 1e-5, although the polynomial "
                "agrees to 1e-11.)")
    else:
        text.append("The controller's model differs from the arm here, so the "
                    f"textbook polynomial is not exact (coefficients differ by "
                    f"{agreement:.2g} relative).")
    return "\n".join(text)


def _trajectory_section(analysis, rows_wanted=10):
    along = analysis.trajectory
    times = along.times
    worst = along.worst_index
    step = max(1, len(times) // rows_wanted)
    picks = sorted(set(range(0, len(times), step)) | {worst})
    rows = []
    for k in picks:
        point = along.points[k]
        mark = " (worst)" if k == worst else ""
        rows.append([f"{point.t:.3f}{mark}",
                     f"{point.q[0]:.4f}, {point.q[1]:.4f}",
                     f"{along.max_real_parts[k]:.5g}",
                     f"{along.min_dampings[k]:.4g}",
                     format_poles(along.poles[k])])
    period = analysis.scenario.trajectory.cycle_time
    feedforward = "" if analysis.law.feeds_forward else (
        " This law has no acceleration feed-forward, so the arm does not "
        "follow the reference exactly: the linearisation is taken at the desired "
        "state, which the real motion only approaches.")
    return "\n".join([
        "## Frozen-time poles along the reference",
        "",
        f"{len(times)} times over one cycle of the reference (0 <= t < {period:g} s), "
        "linearised at the desired state q = q_d(t), dq = dq_d(t), eps = 0, with the "
        f"reference as an input held at its value at t.{feedforward}",
        "",
        _table(["", "value"], [
            ["worst (largest) real part [1/s]", f"{along.max_real_part:.6g} at t = "
                                                f"{along.points[worst].t:.3f} s"],
            ["smallest damping ratio", f"{along.min_damping:.4g} at t = "
                                       f"{along.points[int(np.argmin(along.min_dampings))].t:.3f} s"],
            ["all poles in the left half-plane", "yes" if along.stable else "**no**"],
        ]),
        "",
        f"Every {step}th time (the full list is in the JSON file):",
        "",
        _table(["t [s]", "q_d [rad]", "worst real part [1/s]", "smallest damping",
                "poles [1/s]"], rows),
    ])


def _margin_rows(margins):
    rows = []
    for j, m in enumerate(margins.joints):
        gm = m.gain_margin
        kind = f" ({m.gain_margin_kind})" if m.gain_margin_kind else ""
        rows.append([f"joint {j + 1}", format_number(gm) + kind,
                     format_number(m.gain_margin_db, 4) if np.isfinite(gm) else "inf",
                     format_number(m.phase_margin_deg), format_number(m.gain_crossover_rad_s),
                     format_number(m.phase_crossover_rad_s)])
    return rows


_MARGIN_HEADER = ["loop", "gain margin", "gain margin [dB]", "phase margin [deg]",
                  "gain crossover [rad/s]", "phase crossover [rad/s]"]


def _disk_text(margins):
    low, high = margins.disk_gain_range()
    return (f"MIMO disk margin (balanced, both joints perturbed at once): "
            f"alpha = {margins.disk_margin:.4g}. The loop stays stable for any "
            f"simultaneous gain factors in [{low:.3g}, {format_number(high, 3)}] or phase "
            f"changes up to ±{margins.disk_phase_margin_deg():.3g} deg in both joints.")


def _margins_section(analysis):
    m, s = analysis.margins, analysis.scenario
    text = [
        "## Loop margins at the plant input (rest point)",
        "",
        f"The loop is broken at the joint torques and linearised at "
        f"{m.point.label} (arm horizontal: gravity's stiffness dG/dq is zero). "
        "L = -d tau_cmd / d tau (python-control's negative-feedback convention); "
        "each joint's margins are taken with the other joint's loop closed "
        "(`control.stability_margins`).",
        "",
        _table(_MARGIN_HEADER, _margin_rows(m)),
        "",
        _disk_text(m),
        "",
    ]
    wc2 = (s.kv**2 + math.sqrt(s.kv**4 + 4 * s.kp**2)) / 2
    if analysis.law.integral_action:
        text.append(
            f"Here each joint's loop is (Kv s^2 + Kp s + Ki) / s^3. Its phase crosses "
            f"-180 deg at w = sqrt(Ki/Kv) = {math.sqrt(s.ki / s.kv):.4g} rad/s, where "
            f"|L| = Kp Kv / Ki: the gain margin Ki / (Kp Kv) = "
            f"{s.ki / (s.kp * s.kv):.4g} is a *lower* gain margin. The loop is "
            "conditionally stable: the gain can be raised without limit, but scaling "
            "it by k < Ki/(Kp Kv) makes it unstable, since s^3 + k Kv s^2 + k Kp s + "
            "k Ki is stable iff k Kp Kv > Ki. That is the condition Ki < Kp Kv read "
            "as a margin (python-control reports the crossing nearest to gain 1, "
            "which here is this lower margin).")
    else:
        text.append(
            f"Here each joint's loop is (Kv s + Kp) / s^2: its phase, "
            f"atan(Kv w / Kp) - 180 deg, never reaches -180 deg at a finite "
            f"frequency, so the gain margin is infinite. |L(jw)| = 1 at "
            f"w^2 = (Kv^2 + sqrt(Kv^4 + 4 Kp^2)) / 2, w = {math.sqrt(wc2):.4g} rad/s, "
            f"phase margin atan(Kv w / Kp) = "
            f"{math.degrees(math.atan(s.kv * math.sqrt(wc2) / s.kp)):.4g} deg.")
    for extra in analysis.margins_at:
        text += ["", f"At {extra.point.label}:", "",
                 _table(_MARGIN_HEADER, _margin_rows(extra)), "", _disk_text(extra)]
    return "\n".join(text)


def _along_margins_section(analysis):
    along = analysis.margins_along_trajectory
    names = {"gain_margin": "gain margin", "phase_margin_deg": "phase margin [deg]",
             "gain_crossover_rad_s": "gain crossover [rad/s]",
             "phase_crossover_rad_s": "phase crossover [rad/s]"}
    rows = []
    for j in range(JOINTS):
        for figure in FIGURES:
            low, high = along.range(j, figure)
            rows.append([f"joint {j + 1}", names[figure], format_number(low), format_number(high)])
    low, high = along._range(along.disk_margins())
    rows.append(["both", "disk margin alpha", format_number(low), format_number(high)])
    return "\n".join([
        "## Loop margins along the reference",
        "",
        f"The same, at the {len(along.margins)} frozen times (desired state, "
        "torque at the controller's value there):",
        "",
        _table(["loop", "figure", "min", "max"], rows),
        "",
        "Why they move although the closed-loop poles of exact computed torque do "
        "not: in closed loop the controller cancels gravity, so the error dynamics "
        "are the same at every configuration. A loop broken at the torque sees the "
        "arm *without* that cancellation: linearised at rest at q it is "
        "L(s) = (M (Kv s + Kp) - K) (M s^2 + K)^-1 with K = dG/dq, gravity's "
        "stiffness (moving points add velocity terms). K = 0 with the arm "
        "horizontal, q = (0, 0), where L is the textbook loop above. Where K has a "
        "negative eigenvalue (near the horizontal: unless both links point below "
        "it) the arm with its torque held fixed falls away from the point: "
        "M s^2 + K has a real pole in the right half-plane, L(0) can be real and "
        "negative (a phase crossover at 0 rad/s), and the loop then has a *lower* "
        "gain margin, small because Kp M is large compared with K: scale the loop "
        "gain down by that factor and the controller no longer holds the arm up. "
        "Where K is positive definite the arm with fixed torque swings about the "
        "point like a pendulum and the gain margin can be infinite. Along the "
        "reference the links cross the horizontal, so the gain margin switches "
        "between such cases; the phase margin and the disk margin, set near the "
        "crossover frequency, move only slightly.",
    ])


def _ki_section(analysis):
    s = analysis.scenario
    rh, lin = analysis.ki_limit_routh_hurwitz, analysis.ki_limit_linearized
    rows = [["Routh-Hurwitz on s^3 + Kv s^2 + Kp s + Ki", f"Kp Kv = {rh:.6g}", ""],
            ["linearised diagram at rest, bisection on the worst real part",
             f"{lin:.10g}", f"{abs(lin - rh) / rh:.1e}"]]
    for check in analysis.simulation_checks:
        rows.append([f"simulation, Ki = {check.factor:g} x Kp Kv = {check.ki:.6g}, "
                     f"{check.tf:g} s", check.verdict,
                     f"error growth x{check.growth:.3g}"])
    text = [
        "## The stability condition Ki < Kp Kv, three ways",
        "",
        _table(["method", "Ki limit [1/s^3] / result", "relative difference"], rows),
        "",
        f"Ki = {s.ki:g} is {100 * s.ki / rh:.3g} % of the Routh-Hurwitz limit.",
    ]
    if not analysis.simulation_checks:
        text.append("(No simulation check was run; `--simulation-check` runs one.)")
    else:
        text.append("Error growth is max |e| over the last quarter of the run over "
                    "max |e| over its first quarter.")
    return "\n".join(text)


_LIMITS_OF_THE_METHOD = """\
## What this analysis shows, and what it does not

At rest the linearisation is a true linear model of small motions: poles in
the open left half-plane prove that the rest point is locally exponentially
stable (Lyapunov's indirect method), a pole in the right half-plane proves it
unstable. Along the moving reference the linearised error dynamics are
time-varying, de/dt = A(t) e. Checking that each frozen A(t_k) is stable is a
heuristic, not a proof: a time-varying system can be unstable although every
frozen A(t) is stable, and 50 samples say nothing about the instants between
them. It is trustworthy when A(t) changes slowly compared with the decay rates
(for exact computed torque A does not change at all). The margins are those
of the linearised loop: they bound small, linear, time-invariant gain and
phase changes, not large errors or model mismatch. The simulation is the
check."""


_FIGURE_CAPTIONS = {
    "poles": "Closed-loop poles at every frozen time (colour: time) and at rest (circles).",
    "bode": "Bode plot of each joint's loop at the rest point, margins marked.",
    "nyquist": "Nyquist plot of each joint's loop at the rest point.",
    "margins": "Loop margins at each frozen time along the reference.",
    "ki_sweep": "Worst real part of the poles against Ki, with the Routh-Hurwitz limit.",
}


def markdown_report(analysis, explain=True, figures=()):
    """The Markdown text of :meth:`LawAnalysis.to_markdown`.

    Parameters
    ----------
    analysis : LawAnalysis
    explain : bool
        Include the paragraph on what frozen-time analysis proves.
    figures : sequence of str
        File names of the figures, shown at the end with a caption.
    """
    law, s = analysis.law, analysis.scenario
    model = "exact (the controller's model is the arm)" if s.model is None or \
        s.model == s.arm else f"mismatched: {s.model.to_dict()}"
    parts = [
        f"# Linearised analysis of law `{law.name}` ({law.title})",
        "",
        f"**Verdict: {analysis.verdict}.** {_verdict(analysis)[1]}",
        "",
        _table(["", ""], [
            ["law", f"`{law.formula}`"],
            ["gains", f"Kp = {s.kp:g} 1/s^2, Kv = {s.kv:g} 1/s"
                      + (f", Ki = {s.ki:g} 1/s^3" if law.integral_action else "")],
            ["arm", ", ".join(f"{k} = {v:g}" for k, v in s.arm.to_dict().items())],
            ["controller model", model],
            ["reference", f"q_d = ({s.trajectory.amplitude[0]:g} sin(pi t/{s.trajectory.period:g}), "
                          f"{s.trajectory.amplitude[1]:g} cos(pi t/{s.trajectory.period:g})) rad"],
        ]),
        "",
        _rest_section(analysis),
        "",
        _trajectory_section(analysis),
        "",
        _margins_section(analysis),
        "",
        _along_margins_section(analysis),
    ]
    if law.integral_action:
        parts += ["", _ki_section(analysis)]
    if explain:
        parts += ["", _LIMITS_OF_THE_METHOD]
    if figures:
        parts += ["", "## Figures"]
        for name in figures:
            kind = str(name).rsplit(".", 1)[0].removeprefix(f"{law.name}_")
            caption = _FIGURE_CAPTIONS.get(kind, kind)
            parts += ["", f"![{caption}]({name})", "", f"*{caption}*"]
    return "\n".join(parts) + "\n"
