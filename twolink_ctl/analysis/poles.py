r"""Closed-loop poles: frozen-time along the reference, and at rest.

At rest the linearisation is a genuine linear model of small motions:
poles in the open left half-plane mean the rest point is locally
exponentially stable (Lyapunov's indirect method), a pole in the right
half-plane that it is unstable.  Along a moving reference the linearised
error dynamics are *time-varying*, and frozen-time poles are evidence, not
proof (see :mod:`twolink_ctl.analysis`).

At rest the linearised loop also reads as a mechanical system,
``M(q*) d'' + D d' + K d (+ K_I integral of d) = 0`` for a small
displacement ``d`` (:func:`rest_dynamics`): which law has which stiffness
and damping, and whether it scales them by the inertia, is what sets its
poles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dynamics import mass_matrix
from ..laws import Law
from ..signals import JOINTS, indexed
from .linearize import as_linearizer
from .points import REST_CONFIGURATION, resolve_times, trajectory_point

__all__ = ["damping_ratios", "sorted_poles", "poles_at", "relative_difference",
           "PoleAnalysis", "frozen_time_analysis", "rest_analysis", "RestDynamics",
           "rest_dynamics"]

# A real part within this fraction of the largest pole magnitude of zero is
# "on the imaginary axis": the linearisation is accurate to ~1e-11
# relative, so anything smaller cannot be told from zero.
_AXIS_TOLERANCE = 1e-8

# Frozen-time poles "move" along the reference when the characteristic
# polynomials at two times differ by more than this (relative, per
# coefficient): far above the linearisation's 1e-11, far below a motion a
# reader would see in the poles' four digits.
_MOTION_TOLERANCE = 1e-7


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


def sorted_poles(poles):
    """`poles` as a complex array sorted by real part, then imaginary part."""
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, poles.real))]


def relative_difference(a, b):
    """Largest coefficient difference of two polynomials, relative to their size.

    Examples
    --------
    >>> round(relative_difference([1.0, 2.0, 1.0], [1.0, 2.0, 1.0 + 1e-9]), 15)
    1e-09
    """
    a, b = np.real(a), np.real(b)
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300)))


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

    @property
    def moves(self):
        """True if the poles differ from one point to another.

        Compared through the characteristic polynomials (well conditioned
        where repeated poles are not): exact computed torque gives the same
        polynomial at every frozen time, the other laws do not.
        """
        first = np.poly(self.poles[0])
        return any(relative_difference(np.poly(p), first) > _MOTION_TOLERANCE
                   for p in self.poles[1:])

    def offending_poles(self):
        """``[(point, poles with Re >= -tolerance), ...]`` for the points that fail."""
        found = []
        for point, poles in zip(self.points, self.poles):
            bad = poles[poles.real >= -self.axis_tolerance]
            if bad.size:
                found.append((point, bad))
        return found


def poles_at(linearizer, points, **params):
    """Sorted closed-loop poles [1/s] at each of `points`, `params` overriding."""
    return [sorted_poles(np.linalg.eigvals(linearizer.state_matrix(p, **params)))
            for p in points]


def frozen_time_analysis(law, scenario=None, times=None):
    """Frozen-time closed-loop poles along the reference.

    Parameters
    ----------
    law : str, int, Law or Linearizer
        A :class:`Linearizer` reuses its diagrams (and its scenario).
    scenario : Scenario, optional
    times : array_like or int, optional
        Times [s], or a number of times over the reference's horizon;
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
    linearizer = as_linearizer(law, scenario)
    scenario = linearizer.scenario
    points = tuple(trajectory_point(scenario, t) for t in resolve_times(scenario, times))
    return PoleAnalysis(linearizer.law, points, poles_at(linearizer, points))


def rest_analysis(law, scenario=None, at=REST_CONFIGURATION):
    """Closed-loop poles at rest with the reference held at `at` [rad].

    With exact model knowledge the textbook theory is exact here: ``ct``,
    ``ct-gravity`` and ``pd-gravity`` give ``s^2 + Kv s + Kp`` per joint,
    ``pid`` gives ``s^3 + Kv s^2 + Kp s + Ki``, and ``pd`` the roots of
    ``det(M(q*) s^2 + Kv s + Kp I)``.

    Examples
    --------
    >>> from twolink_ctl.report import format_poles
    >>> print(format_poles(rest_analysis("pid").poles[0]))
    -15.65 (×2), -2.174 ± 5.217j (×2)
    """
    linearizer = as_linearizer(law, scenario)
    points = (linearizer.rest_point(at),)
    return PoleAnalysis(linearizer.law, points, poles_at(linearizer, points))


# -- the rest point as a mechanical system ------------------------------------------

@dataclass(frozen=True)
class RestDynamics:
    """The linearised closed loop at rest as ``M d'' + D d' + K d + K_I eps = 0``.

    ``d`` is a small displacement of the joints from the rest point and
    ``eps' = -d`` the integral of the error (the reference held).

    Attributes
    ----------
    inertia : ndarray (2, 2)
        The real arm's ``M(q)`` at the rest point [kg m^2].
    damping : ndarray (2, 2)
        ``D`` [N m s/rad]: the law's damping (the arm has none at rest).
    stiffness : ndarray (2, 2)
        ``K`` [N m/rad]: the law's stiffness plus gravity's, ``dG/dq``,
        which the law may cancel.
    integral_stiffness : ndarray (2, 2) or None
        ``K_I`` [N m/(rad s)], for a law with integral action.
    """

    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    integral_stiffness: np.ndarray | None = None

    def per_unit_inertia(self, tolerance=1e-7):
        """``(d, k, k_I)`` if ``D = d M``, ``K = k M`` (``K_I = k_I M``), else None.

        When the law scales its gains by the inertia, every joint obeys
        the same polynomial ``s^2 + d s + k`` (``s^3 + d s^2 + k s + k_I``),
        whatever the configuration.
        """
        inverse = np.linalg.inv(self.inertia)
        found = []
        for matrix in (self.damping, self.stiffness, self.integral_stiffness):
            if matrix is None:
                continue
            scaled = inverse @ matrix
            value = float(np.trace(scaled)) / JOINTS
            scale = max(abs(value), float(np.abs(scaled).max()), 1e-300)
            if np.max(np.abs(scaled - value * np.eye(JOINTS))) > tolerance * scale:
                return None
            found.append(value)
        return tuple(found) + ((None,) if self.integral_stiffness is None else ())

    def polynomial(self):
        """Coefficients of ``det(M s^2 + D s + K)`` (or ``det(M s^3 + D s^2 + K s + K_I)``)."""
        terms = [self.inertia, self.damping, self.stiffness]
        if self.integral_stiffness is not None:
            terms.append(self.integral_stiffness)
        entry = [[np.array([m[i, j] for m in terms]) for j in range(JOINTS)]
                 for i in range(JOINTS)]
        return np.polysub(np.polymul(entry[0][0], entry[1][1]),
                          np.polymul(entry[0][1], entry[1][0]))


def rest_dynamics(A, state_labels, point, arm):
    """Read :class:`RestDynamics` off the closed loop's state matrix `A` at rest.

    ``d'' = A_qq d + A_qv d' + A_qe eps`` in the rows of the arm's rates,
    so ``D = -M A_qv``, ``K = -M A_qq``, ``K_I = M A_qe`` with ``M`` the
    real arm's inertia at `point`.

    Parameters
    ----------
    A : ndarray
        The state matrix (:meth:`Linearizer.state_matrix` at `point`).
    state_labels : sequence of str
        Its states, ``arm_q[0]``, ... (:attr:`Linearizer.state_labels`).
    point : LinearizationPoint
    arm : ArmParams
        The real arm.

    Examples
    --------
    >>> from twolink_ctl.analysis import Linearizer
    >>> lin = Linearizer("ct")
    >>> point = lin.rest_point((0.0, 0.0))
    >>> reading = rest_dynamics(lin.state_matrix(point), lin.state_labels, point, lin.scenario.arm)
    >>> [round(v, 6) for v in reading.per_unit_inertia()[:2]]    # D = Kv M, K = Kp M
    [20.0, 100.0]
    """
    labels = list(state_labels)

    def columns(base):
        names = indexed(base)
        return [labels.index(n) for n in names] if names[0] in labels else None

    rows = columns("arm_dq")
    A = np.asarray(A, dtype=float)
    inertia = mass_matrix(np.asarray(point.q), arm)
    eps = columns("integrator_eps")
    integral = None if eps is None else inertia @ A[np.ix_(rows, eps)]
    return RestDynamics(inertia, -inertia @ A[np.ix_(rows, columns("arm_dq"))],
                        -inertia @ A[np.ix_(rows, columns("arm_q"))], integral)
