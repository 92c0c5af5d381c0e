r"""Loop margins at the plant input: per joint (loop-at-a-time) and the disk margin.

The loop is broken at the joint torques (controller output ``tau_cmd``,
arm input ``tau``; :func:`~twolink_ctl.analysis.open_loop_at_torque`), the
diagram linearised, and for each joint the gain margin, phase margin and
crossover frequencies computed with :func:`control.stability_margins`
with the other joint's loop closed, plus the MIMO disk margin.
python-control assumes negative feedback, so the loop transfer function
is ``L = -d tau_cmd / d tau``.

Why the loop margins move with the configuration
------------------------------------------------
A loop broken at the torque sees the arm *without* the controller.
Linearised at rest at ``q`` it is

    L(s) = (D s + K_c) (M s^2 + dG/dq)^-1,

with ``D``, ``K_c`` the controller's damping and stiffness (computed
torque: ``M Kv`` and ``M Kp - dG/dq``), so gravity's stiffness ``dG/dq``
shifts the loop even where the closed loop cancels it.  It vanishes at
``q = (0, 0)`` (arm horizontal).  Where ``dG/dq`` has a negative eigenvalue
(near the horizontal: unless both links point below it) the arm with its
torque held fixed falls away: ``M s^2 + dG/dq`` has a real pole in the
right half-plane, and the loop can have a small *lower* gain margin
(reduce the gain that far and the controller no longer holds the arm up).
Where it is positive definite the arm with fixed torque swings like a
pendulum instead.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field

import control as ct
import numpy as np

from ..signals import JOINTS
from .linearize import as_linearizer, joint_loop, joint_loop_matrices
from .points import REST_CONFIGURATION, resolve_times, trajectory_point

__all__ = ["JointMargins", "LoopMargins", "MarginRange", "FIGURES", "gain_margin_kind",
           "json_number", "CANCELLATION_TOLERANCE", "loop_margins", "margins_along_trajectory", "disk_margin",
           "loop_matches"]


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


def gain_margin_kind(gain_margin):
    """``"lower"`` for a gain margin below 1, ``"upper"`` above, ``""`` if infinite or none.

    A lower margin is the factor by which the loop gain may be *reduced*
    before the loop goes unstable (a conditionally stable loop).

    Examples
    --------
    >>> gain_margin_kind(0.25), gain_margin_kind(4.0), gain_margin_kind(float("inf"))
    ('lower', 'upper', '')
    """
    if not math.isfinite(gain_margin):
        return ""
    return "lower" if gain_margin < 1 else "upper"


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
        """``"lower"``, ``"upper"`` or ``""`` (infinite): :func:`gain_margin_kind`."""
        return gain_margin_kind(self.gain_margin)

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

    point: object
    joints: tuple
    disk_margin: float
    loop: ct.StateSpace = field(repr=False)

    def joint_loops(self):
        """Each joint's loop-at-a-time transfer function, round-off and split pairs removed."""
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


# -- transfer functions without round-off -------------------------------------------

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


def _siso_polynomials(a, b, c, d):
    """Numerator and denominator of the SISO system ``(a, b, c, d)``.

    ``den = det(sI - a)`` and ``num = det(sI - a + b c) - den + d den``, the
    identity :func:`scipy.signal.ss2tf` also uses.
    """
    if not a.size:
        return np.array([d]), np.array([1.0])
    den = np.poly(a).real
    num = np.poly(a - np.outer(b, c)).real - den + d * den
    return num, den


#: Poles and zeros closer than this, relative to their size, are one exact
#: pair that the linearisation splits: the loop-at-a-time of a law whose
#: other joint's loop is closed keeps modes that do not reach its output.
#: Split by the finite differences (coefficients accurate to about 4e-12)
#: they land at most 2e-9 apart, relative (measured over every built-in law
#: at rest and at 50 times along the reference); genuine near pairs, which
#: the loop has and the margins depend on, lie 7e-7 and more apart.
CANCELLATION_TOLERANCE = 1e-7


def _cancel_pairs(numerator, denominator, scale):
    """``(zeros, poles, gain)`` with the pairs closer than :data:`CANCELLATION_TOLERANCE` removed.

    Distances are relative to the larger of the pair, and never to less than
    1e-9 of `scale` (a pair at the origin, exact zeros of both polynomials).
    """
    zeros = list(np.roots(numerator))
    poles = list(np.roots(denominator))
    kept = []
    for z in zeros:
        if poles:
            distance = np.abs(np.asarray(poles) - z)
            k = int(np.argmin(distance))
            size = max(abs(z), abs(poles[k]), 1e-9 * scale)
            if distance[k] <= CANCELLATION_TOLERANCE * size:
                del poles[k]
                continue
        kept.append(z)
    return kept, poles, numerator[0] / denominator[0]


def _clean_transfer_function(system, name=None):
    """The SISO `system` (a StateSpace, or its ``(a, b, c, d)``) as a clean transfer function.

    The conversion and the linearisation leave tiny coefficients where the
    exact loop has zeros (``s^2`` becomes ``s^2 + 4e-11 s + 2e-12``), and
    python-control's polynomial method then finds spurious crossings near
    1e-6 rad/s.  Coefficients below the accuracy of the linearisation at the
    loop's own frequency scale are set to exactly zero, and pole-zero pairs
    that the linearisation splits from one exact pair
    (:data:`CANCELLATION_TOLERANCE`) cancelled; nothing else is.  A genuine
    near pair, such as pid's pole at -15.56047 and zero at -15.56069 at
    t = 0.25 s, stays: :meth:`control.TransferFunction.minreal` at its
    default tolerance would cancel it and move the phase margin by 3e-4 deg.
    """
    if isinstance(system, tuple):
        a, b, c, d = system
    else:
        a, b = np.asarray(system.A, dtype=float), np.asarray(system.B, dtype=float)[:, 0]
        c, d = np.asarray(system.C, dtype=float)[0], float(np.asarray(system.D)[0, 0])
    scale = float(np.abs(np.linalg.eigvals(a)).max()) if a.size else 1.0
    scale = scale if scale > 0 else 1.0
    num, den = _siso_polynomials(a, b, c, d)
    num, den = _clean_polynomial(num, scale), _clean_polynomial(den, scale)
    if not np.any(num):
        clean = ct.tf([0.0], [1.0])
    else:
        zeros, poles, gain = _cancel_pairs(num, den, scale)
        clean = ct.tf(np.atleast_1d(gain * np.real(np.poly(zeros))),
                      np.atleast_1d(np.real(np.poly(poles))))
    return clean if name is None else ct.tf(clean, name=name)


def _joint_margins(siso):
    """:class:`JointMargins` of one joint's loop (a StateSpace or its matrices)."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        # A loop with integrators evaluates to infinity at w = 0; that is
        # expected and not a margin.
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(_clean_transfer_function(siso))
    return JointMargins(float(gm), float(pm), float(wgc), float(wpc))


def frequency_response(loop, omega):
    """``L(j w)`` at every frequency of `omega` [rad/s], shape ``(N, p, m)``.

    ``C (jw I - A)^-1 B + D`` by one batched linear solve.
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    A, B = np.asarray(loop.A, dtype=float), np.asarray(loop.B, dtype=float)
    C, D = np.asarray(loop.C, dtype=float), np.asarray(loop.D, dtype=float)
    if not A.size:
        return np.broadcast_to(D.astype(complex), (omega.size,) + D.shape).copy()
    shifted = 1j * omega[:, None, None] * np.eye(A.shape[0]) - A
    with np.errstate(all="ignore"):
        return C @ np.linalg.solve(shifted, np.broadcast_to(B, (omega.size,) + B.shape)) + D


def loop_matches(siso, numerator, denominator, rtol=1e-6):
    """True if the SISO loop `siso` equals ``numerator(s) / denominator(s)``.

    Compared at eight frequencies from 0.1 to 1000 rad/s, relative to the
    loop's size there.
    """
    omega = np.logspace(-1, 3, 8)
    response = frequency_response(siso, omega)[:, 0, 0]
    s = 1j * omega
    expected = np.polyval(numerator, s) / np.polyval(denominator, s)
    return bool(np.all(np.abs(response - expected) <= rtol * np.abs(expected)))


# -- the disk margin ----------------------------------------------------------------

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


def _disk_margin_function(loop):
    """``omega -> alpha(omega)``, the balanced disk margin at each frequency.

    :func:`control.disk_margins` where it works (SISO, or MIMO with slycot
    installed); otherwise, for the 2x2 loop, the same formula with mu in
    closed form (:func:`_structured_singular_value`).
    """
    if loop.ninputs == 1 or _python_control_has_mimo_disk_margins():
        return lambda omega: ct.disk_margins(loop, omega, skew=0.0, returnall=True)[0]
    eye = np.eye(loop.noutputs)

    def alpha(omega):
        balanced = np.linalg.inv(eye + frequency_response(loop, omega)) - eye / 2
        return 1.0 / _structured_singular_value(balanced)

    return alpha


@functools.cache
def _python_control_has_mimo_disk_margins():
    """Whether :func:`control.disk_margins` takes a MIMO loop here (it needs slycot)."""
    try:
        ct.disk_margins(ct.ss([], [], [], np.eye(2)), np.ones(1), skew=0.0, returnall=True)
    except ct.ControlMIMONotImplemented:
        return False
    return True


def _frequency_grid(loop, points=200):
    """Frequencies [rad/s] three decades either side of the closed-loop poles, and theirs.

    The sensitivity ``(I + L)^-1`` peaks near the closed-loop poles (the
    open-loop poles, integrators at 0, would not say where to look): the
    grid holds each pole's natural and damped frequency, so that the peak
    of a lightly damped pole is not stepped over.
    """
    A, B, C = (np.asarray(m, dtype=float) for m in (loop.A, loop.B, loop.C))
    D = np.asarray(loop.D, dtype=float)
    # Closing u = -y: A - B (I + D)^-1 C.
    poles = np.linalg.eigvals(A - B @ np.linalg.solve(np.eye(D.shape[0]) + D, C)) \
        if A.size else np.ones(1)
    scale = max(float(np.abs(poles).max()), 1.0)
    marks = np.concatenate([np.abs(poles), np.abs(poles.imag)])
    marks = marks[marks > 1e-9 * scale]
    low, high = (marks.min(), marks.max()) if marks.size else (1.0, 1.0)
    grid = np.logspace(math.log10(low) - 3, math.log10(high) + 3, points)
    return np.unique(np.concatenate([grid, marks]))


def disk_margin(loop, omega=None):
    """The balanced (skew 0) disk margin of the square loop `loop`.

    ``alpha = 1 / max_w mu(S(jw) - I/2)`` with ``S = (I + L)^-1``.  Uses
    :func:`control.disk_margins` where it can (SISO, or MIMO with slycot
    installed); without slycot the MIMO value is the same formula with mu
    in closed form (:func:`_structured_singular_value`, exact for two
    independent complex scalar perturbations).  The worst frequency found on
    the grid is then refined on finer grids around it (each evaluated in
    one batch), to a relative width of 1e-7 in frequency.

    Parameters
    ----------
    loop : control.StateSpace
        Loop transfer function ``L`` (negative-feedback convention), 1x1 or 2x2.
    omega : array_like, optional
        Frequency grid [rad/s]; by default 200 points from three decades
        below to three above the closed-loop poles, and the poles' own
        frequencies.

    Returns
    -------
    float
    """
    if omega is None:
        omega = _frequency_grid(loop)
    omega = np.asarray(omega, dtype=float)
    alpha = _disk_margin_function(loop)
    with np.errstate(all="ignore"):
        values = alpha(omega)
        best = float(np.min(values))
        grid = omega
        for _ in range(_REFINEMENTS):
            k = int(np.argmin(values))
            lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
            if not hi > lo:
                break
            grid = np.geomspace(lo, hi, _REFINED_POINTS)
            values = alpha(grid)
            best = min(best, float(np.min(values)))
        return best


# Each refinement narrows the bracket round the worst frequency by a factor
# of (points - 1) / 2 = 20: from the grid's 7 % steps to 1e-7 in four.
_REFINEMENTS, _REFINED_POINTS = 4, 41


# -- margins at one point, and along the reference --------------------------------------

def margins_of(loop, point):
    """:class:`LoopMargins` of the 2x2 loop `loop` linearised at `point`."""
    joints = tuple(_joint_margins(joint_loop_matrices(loop, j)) for j in range(JOINTS))
    return LoopMargins(point, joints, disk_margin(loop), loop)


def loop_margins(law, scenario=None, at=REST_CONFIGURATION, t=None):
    """Margins at the plant input: per joint (loop-at-a-time) and MIMO disk.

    Parameters
    ----------
    law : str, int, Law or Linearizer
    scenario : Scenario, optional
    at : tuple of 2 floats
        Rest configuration [rad] (where the reference holds the arm);
        ``(0, 0)`` (arm horizontal) by default.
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
    linearizer = as_linearizer(law, scenario)
    point = linearizer.rest_point(at) if t is None else \
        trajectory_point(linearizer.scenario, t)
    return margins_of(linearizer.loop_at(point), point)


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

    def extremes(self, figure, joints=(0, 1)):
        """The :class:`JointMargins` where `figure` is smallest and largest.

        Over the given joints and every point, NaN ignored: ``(None, None)``
        if every value is NaN.  The report reads a gain margin's kind
        (lower, upper) from them.
        """
        found = [(getattr(m.joints[j], figure), m.joints[j])
                 for m in self.margins for j in joints
                 if not math.isnan(getattr(m.joints[j], figure))]
        if not found:
            return None, None
        return (min(found, key=lambda pair: pair[0])[1],
                max(found, key=lambda pair: pair[0])[1])

    def overall_range(self, figure):
        """``(min, max)`` of `figure` over both joints and every point."""
        if figure == "disk_margin":
            return self._range(self.disk_margins())
        return self._range(np.concatenate([self.values(j, figure) for j in range(JOINTS)]))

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

    Parameters
    ----------
    law : str, int, Law or Linearizer
    scenario : Scenario, optional
    times : array_like or int, optional

    Returns
    -------
    MarginRange
    """
    linearizer = as_linearizer(law, scenario)
    scenario = linearizer.scenario
    return MarginRange(tuple(loop_margins(linearizer, t=t)
                             for t in resolve_times(scenario, times)))
