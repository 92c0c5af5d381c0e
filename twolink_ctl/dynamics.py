r"""The equations of the two-link planar elbow arm, in one place.

Every block in this package (the arm, each controller, the analysis) calls
these functions; none of them writes the equations again.

The arm moves in a vertical plane.  Point masses ``m1``, ``m2`` [kg] sit at
the far ends of links of length ``a1``, ``a2`` [m]; ``q[0]`` is the angle of
link 1 from the horizontal and ``q[1]`` the angle of link 2 relative to
link 1 [rad].  Gravity ``g`` [m/s^2] pulls along -y.  The dynamics are
(Lewis, Abdallah & Dawson, *Control of Robot Manipulators*, Example 3.2-2)

.. math::

    M(q)\,\ddot q + V(q, \dot q) + G(q) = \tau, \qquad
    V(q, \dot q) = C(q, \dot q)\,\dot q .

Functions taking ``q`` or ``dq`` accept a vector of shape ``(2,)`` or, where
it makes sense for plotting, an array of shape ``(2, N)`` (one column per
sample, the python-control convention).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .validation import bounded_number

__all__ = [
    "ArmParams", "ARM_FIELDS", "ARM_RANGES", "mass_matrix", "coriolis_matrix", "coriolis_vector",
    "gravity_torque", "nonlinear_torque", "forward_dynamics",
    "inverse_dynamics", "tool_position", "elbow_position", "tool_jacobian", "kinetic_energy",
    "potential_energy", "total_energy",
]


#: Plausible range of each arm parameter: (low, high) in kg, m or m/s^2.
ARM_RANGES = {"m1": (1e-3, 1e3), "m2": (1e-3, 1e3), "a1": (1e-3, 1e2),
              "a2": (1e-3, 1e2), "g": (1e-3, 1e3)}


@dataclass(frozen=True)
class ArmParams:
    """Physical parameters of the two-link arm.

    The defaults are those of Lewis Example 3.4-1.  Values are checked on
    construction; a bad one raises :class:`~twolink_ctl.ParameterError`.

    Parameters
    ----------
    m1, m2 : float
        Point masses at the ends of link 1 and link 2 [kg], 1e-3 to 1e3.
    a1, a2 : float
        Link lengths [m], 1e-3 to 1e2.
    g : float
        Gravitational acceleration [m/s^2], 1e-3 to 1e3.

    The ranges (:data:`ARM_RANGES`) hold every arm a study would build and
    keep the equations far from overflow and from stiffness no solver can
    step through.

    Examples
    --------
    >>> ArmParams(m2=2.0).m2
    2.0
    """

    m1: float = 1.0
    m2: float = 1.0
    a1: float = 1.0
    a2: float = 1.0
    g: float = 9.8

    def __post_init__(self):
        for name, value in asdict(self).items():
            object.__setattr__(self, name, bounded_number(name, value, *ARM_RANGES[name]))

    def to_dict(self):
        """Return the parameters as a plain ``dict`` of floats."""
        return asdict(self)


#: The names of the arm's parameters, in order.
ARM_FIELDS = tuple(ARM_RANGES)


def mass_matrix(q, arm):
    """Inertia matrix ``M(q)`` [kg m^2], shape ``(2, 2)`` (or ``(2, 2, N)``)."""
    q = np.asarray(q, dtype=float)
    c2 = np.cos(q[1])
    m22 = arm.m2 * arm.a2**2
    m12 = m22 + arm.m2 * arm.a1 * arm.a2 * c2
    m11 = (arm.m1 + arm.m2) * arm.a1**2 + m22 + 2 * arm.m2 * arm.a1 * arm.a2 * c2
    m22 = np.broadcast_to(m22, np.shape(c2))
    return np.array([[m11, m12], [m12, m22]])


def coriolis_matrix(q, dq, arm):
    """Coriolis/centripetal matrix ``C(q, dq)`` [kg m^2/s], with ``V = C dq``.

    This is the Christoffel-symbol factorisation, for which
    ``dM/dt - 2 C`` is skew-symmetric.
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    h = arm.m2 * arm.a1 * arm.a2 * np.sin(q[1])
    zero = np.zeros_like(h * dq[0])
    return np.array([[-h * dq[1], -h * (dq[0] + dq[1])],
                     [h * dq[0], zero]])


def coriolis_vector(q, dq, arm):
    """Coriolis/centripetal torque ``V(q, dq)`` [N m], shape ``(2,)`` or ``(2, N)``."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    h = arm.m2 * arm.a1 * arm.a2 * np.sin(q[1])
    return np.array([-h * (2 * dq[0] * dq[1] + dq[1]**2), h * dq[0]**2])


def gravity_torque(q, arm):
    """Gravity torque ``G(q) = dU/dq`` [N m], shape ``(2,)`` or ``(2, N)``."""
    q = np.asarray(q, dtype=float)
    c1 = np.cos(q[0])
    c12 = np.cos(q[0] + q[1])
    g2 = arm.m2 * arm.g * arm.a2 * c12
    return np.array([(arm.m1 + arm.m2) * arm.g * arm.a1 * c1 + g2, g2])


def nonlinear_torque(q, dq, arm):
    """``N(q, dq) = V(q, dq) + G(q)`` [N m], the seed's ``N1``, ``N2``."""
    return coriolis_vector(q, dq, arm) + gravity_torque(q, arm)


def forward_dynamics(q, dq, tau, arm):
    """Joint accelerations ``ddq = M(q)^-1 (tau - V - G)`` [rad/s^2].

    Single configuration only (``q``, ``dq``, ``tau`` of shape ``(2,)``);
    this is the arm block's right-hand side.
    """
    (m11, m12), (_, m22) = mass_matrix(q, arm)
    r1, r2 = np.asarray(tau, dtype=float) - nonlinear_torque(q, dq, arm)
    # Explicit 2x2 solve: M is symmetric positive definite, det > 0 always.
    det = m11 * m22 - m12 * m12
    return np.array([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det])


def inverse_dynamics(q, dq, ddq, arm):
    """Joint torques ``tau = M(q) ddq + V(q, dq) + G(q)`` [N m]."""
    return mass_matrix(q, arm) @ np.asarray(ddq, dtype=float) \
        + nonlinear_torque(q, dq, arm)


def tool_position(q, arm):
    """Tool (end-effector) position ``(x, y)`` [m], shape ``(2,)`` or ``(2, N)``."""
    q = np.asarray(q, dtype=float)
    q12 = q[0] + q[1]
    return np.array([arm.a1 * np.cos(q[0]) + arm.a2 * np.cos(q12),
                     arm.a1 * np.sin(q[0]) + arm.a2 * np.sin(q12)])


def elbow_position(q, arm):
    """Position ``(x, y)`` [m] of the elbow (end of link 1)."""
    q = np.asarray(q, dtype=float)
    return np.array([arm.a1 * np.cos(q[0]), arm.a1 * np.sin(q[0])])


def tool_jacobian(q, arm):
    """Jacobian ``d(x, y)/dq`` [m/rad] of :func:`tool_position`, shape ``(2, 2)``."""
    q = np.asarray(q, dtype=float)
    q12 = q[0] + q[1]
    s1, c1 = arm.a1 * np.sin(q[0]), arm.a1 * np.cos(q[0])
    s12, c12 = arm.a2 * np.sin(q12), arm.a2 * np.cos(q12)
    return np.array([[-s1 - s12, -s12], [c1 + c12, c12]])


def kinetic_energy(q, dq, arm):
    """Kinetic energy ``dq' M(q) dq / 2`` [J]; scalar or shape ``(N,)``."""
    dq = np.asarray(dq, dtype=float)
    m = mass_matrix(q, arm)
    return 0.5 * np.einsum("i...,ij...,j...->...", dq, m, dq)


def potential_energy(q, arm):
    """Potential energy ``U(q)`` [J], zero with both links horizontal at y = 0."""
    q = np.asarray(q, dtype=float)
    y1 = arm.a1 * np.sin(q[0])
    y2 = y1 + arm.a2 * np.sin(q[0] + q[1])
    return arm.g * (arm.m1 * y1 + arm.m2 * y2)


def total_energy(q, dq, arm):
    """Total mechanical energy ``kinetic + potential`` [J]."""
    return kinetic_energy(q, dq, arm) + potential_energy(q, arm)
