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

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import ParameterError
from .validation import bounded_number, finite_vector

__all__ = [
    "ArmParams", "ARM_FIELDS", "ARM_RANGES", "mass_matrix", "coriolis_matrix", "coriolis_vector",
    "arm_constants", "mass_matrix_entries", "coriolis_vector_entries", "gravity_torque_entries",
    "forward_dynamics_entries", "inverse_dynamics_entries",
    "gravity_torque", "friction_torque", "nonlinear_torque", "forward_dynamics",
    "inverse_dynamics", "tool_position", "elbow_position", "tool_jacobian", "kinetic_energy",
    "potential_energy", "total_energy", "regressor", "regressor_entries",
]


#: Plausible range of each arm parameter: (low, high) in kg, m or m/s^2.
ARM_RANGES = {"m1": (1e-3, 1e3), "m2": (1e-3, 1e3), "a1": (1e-3, 1e2),
              "a2": (1e-3, 1e2), "g": (1e-3, 1e3), "payload": (0.0, 1e3)}

#: Plausible range of each joint's friction coefficient: viscous [N m s/rad]
#: and Coulomb [N m].
FRICTION_RANGE = (0.0, 1e3)

#: Width of the smoothed Coulomb friction [rad/s]: ``Fc tanh(dq / width)``
#: reaches 96 % of ``Fc`` at twice the width, and keeps the right-hand side
#: smooth, so the solver takes ordinary steps through a velocity reversal.
COULOMB_WIDTH = 0.01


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
    payload : float
        A point mass [kg] held at the tool, 0 to 1e3; it adds to ``m2`` in
        every equation (:attr:`tip_mass`).
    viscous : tuple of 2 floats
        Viscous friction ``Fv`` of each joint [N m s/rad], 0 to 1e3.
    coulomb : tuple of 2 floats
        Coulomb friction ``Fc`` of each joint [N m], 0 to 1e3, smoothed as
        ``Fc tanh(dq / COULOMB_WIDTH)`` (:func:`friction_torque`).

    Attributes
    ----------
    tip_mass : float
        The mass at the end of link 2 [kg]: ``m2`` plus the payload, as
        every equation uses it.
    has_friction : bool
        Whether any joint has friction.
    constants : tuple of 5 floats
        The products of the parameters that the equations read
        (:func:`arm_constants`).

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
    payload: float = 0.0
    viscous: tuple = (0.0, 0.0)
    coulomb: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name, (low, high) in ARM_RANGES.items():
            object.__setattr__(self, name, bounded_number(name, getattr(self, name), low, high))
        for name in ("viscous", "coulomb"):
            pair = finite_vector(name, getattr(self, name), 2)
            object.__setattr__(self, name, tuple(
                bounded_number(f"{name}[{i}]", v, *FRICTION_RANGE) for i, v in enumerate(pair)))
        # Read by the equations on every call: computed once, here.  They are
        # no fields, so equality, asdict and model files know only the above.
        object.__setattr__(self, "tip_mass", self.m2 + self.payload)
        object.__setattr__(self, "has_friction", any(self.viscous) or any(self.coulomb))
        object.__setattr__(self, "constants", arm_constants(self.m1, self.tip_mass, self.a1,
                                                            self.a2, self.g))


    def to_dict(self):
        """The parameters as a plain ``dict``, the model-file ``[arm]`` table.

        Payload and friction appear only where they are not zero, so that
        Example 3.4-1's arm is written as the original gives it.
        """
        data = asdict(self)
        for name, value in {"payload": 0.0, "viscous": (0.0, 0.0),
                            "coulomb": (0.0, 0.0)}.items():
            if data[name] == value:
                del data[name]
            elif isinstance(value, tuple):
                data[name] = list(data[name])
        return data


#: The names of the arm's parameters, in order.
ARM_FIELDS = tuple(ARM_RANGES) + ("viscous", "coulomb")


# -- The equations, each written once, on entries ----------------------------
#
# The functions named *_entries take and return the entries of the vectors
# and matrices: floats, or arrays with one element per sample.  The same
# arithmetic serves both; only the trigonometric functions differ (math for
# a float, which costs a tenth of NumPy's call on a number, numpy for an
# array).  The blocks call them on floats, one configuration at a time; the
# functions on 2-vectors below call them on rows.

def _trig(angle):
    """The module whose ``sin`` and ``cos`` suit `angle`: math for a float, else numpy."""
    return math if isinstance(angle, float) else np


def arm_constants(m1, tip_mass, a1, a2, g):
    """The five products of the arm's parameters that its equations read.

    With ``m = tip_mass`` (``m2`` plus the payload), ``c2 = cos q2``,
    ``s2 = sin q2``:

    ====  ========================  ======  =======================================
    k     product                   unit    where
    ====  ========================  ======  =======================================
    k0    (m1 + m) a1^2 + m a2^2    kg m^2  M11 = k0 + 2 k1 c2
    k1    m a1 a2                   kg m^2  M12 = k2 + k1 c2; V: h = k1 s2
    k2    m a2^2                    kg m^2  M22 = k2
    k3    (m1 + m) g a1             N m     G1 = k3 cos q1 + G2
    k4    m g a2                    N m     G2 = k4 cos(q1 + q2)
    ====  ========================  ======  =======================================

    Computed once per arm (:attr:`ArmParams.constants`), on floats or on
    arrays (one arm per member of a batch).

    Examples
    --------
    >>> arm_constants(1.0, 1.0, 1.0, 1.0, 9.8)
    (3.0, 1.0, 1.0, 19.6, 9.8)
    """
    return ((m1 + tip_mass) * a1**2 + tip_mass * a2**2, tip_mass * a1 * a2,
            tip_mass * a2**2, (m1 + tip_mass) * g * a1, tip_mass * g * a2)


def mass_matrix_entries(q2, arm):
    """``(M11, M12, M22)`` [kg m^2] of ``M(q)``, which depends on ``q[1]`` only.

    Examples
    --------
    >>> mass_matrix_entries(0.0, ArmParams())
    (5.0, 2.0, 1.0)
    """
    k0, k1, k2 = arm.constants[:3]
    coupling = k1 * _trig(q2).cos(q2)
    return k0 + 2 * coupling, k2 + coupling, k2


def coriolis_vector_entries(q2, dq1, dq2, arm):
    """``(V1, V2)`` [N m], the Coriolis/centripetal torque on entries."""
    h = arm.constants[1] * _trig(q2).sin(q2)
    return -h * (2 * dq1 * dq2 + dq2**2), h * dq1**2


def gravity_torque_entries(q1, q2, arm):
    """``(G1, G2)`` [N m], the gravity torque on entries."""
    trig, (_, _, _, k3, k4) = _trig(q1), arm.constants
    g2 = k4 * trig.cos(q1 + q2)
    return k3 * trig.cos(q1) + g2, g2


def friction_torque_entries(dq1, dq2, arm):
    """``(F1, F2)`` [N m]: joint friction ``Fv dq + Fc tanh(dq / COULOMB_WIDTH)``."""
    tanh = _trig(dq1).tanh
    (fv1, fv2), (fc1, fc2) = arm.viscous, arm.coulomb
    return (fv1 * dq1 + fc1 * tanh(dq1 / COULOMB_WIDTH),
            fv2 * dq2 + fc2 * tanh(dq2 / COULOMB_WIDTH))


def forward_dynamics_entries(q1, q2, dq1, dq2, tau1, tau2, arm):
    """``(ddq1, ddq2)`` [rad/s^2] = ``M(q)^-1 (tau - V - G)`` on entries.

    The arm block's right-hand side.

    Examples
    --------
    At rest, a torque equal to gravity's holds the arm still:

    >>> arm = ArmParams()
    >>> g1, g2 = gravity_torque_entries(0.1, 0.2, arm)
    >>> forward_dynamics_entries(0.1, 0.2, 0.0, 0.0, g1, g2, arm)
    (0.0, 0.0)
    """
    m11, m12, m22 = mass_matrix_entries(q2, arm)
    v1, v2 = coriolis_vector_entries(q2, dq1, dq2, arm)
    g1, g2 = gravity_torque_entries(q1, q2, arm)
    r1, r2 = tau1 - (v1 + g1), tau2 - (v2 + g2)
    if arm.has_friction:
        f1, f2 = friction_torque_entries(dq1, dq2, arm)
        r1, r2 = r1 - f1, r2 - f2
    # Explicit 2x2 solve: M is symmetric positive definite, det > 0 always.
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def inverse_dynamics_entries(q1, q2, dq1, dq2, ddq1, ddq2, arm):
    """``(tau1, tau2)`` [N m] = ``M(q) ddq + V(q, dq) + G(q)`` on entries.

    With ``dq = 0`` the Coriolis term vanishes exactly: ``M(q) a + G(q)``,
    the torque of the computed-torque family without Coriolis cancelling.
    """
    m11, m12, m22 = mass_matrix_entries(q2, arm)
    g1, g2 = gravity_torque_entries(q1, q2, arm)
    # dq given as the numbers 0 (those laws): V and the friction are 0, and
    # adding them would change no bit; a batch saves a sine and nine
    # operations on its rows per call.
    if isinstance(dq1, float) and isinstance(dq2, float) and dq1 == dq2 == 0.0:
        return m11 * ddq1 + m12 * ddq2 + g1, m12 * ddq1 + m22 * ddq2 + g2
    v1, v2 = coriolis_vector_entries(q2, dq1, dq2, arm)
    tau1 = m11 * ddq1 + m12 * ddq2 + (v1 + g1)
    tau2 = m12 * ddq1 + m22 * ddq2 + (v2 + g2)
    if arm.has_friction:
        f1, f2 = friction_torque_entries(dq1, dq2, arm)
        tau1, tau2 = tau1 + f1, tau2 + f2
    return tau1, tau2


def regressor_entries(q1, q2, dq1, dq2, v1, v2, acc1, acc2, arm):
    r"""``(Y11, Y12, Y21, Y22)`` [m^2/s^2] of the regressor on entries.

    ``Y(q, dq, v, a) (m1, m2 + payload) = M(q) a + C(q, dq) v + G(q)``: the
    point-mass arm's torque is linear in its two masses.  Only the lengths
    ``a1, a2`` and ``g`` of `arm` are read; ``Y21 = 0`` (the mass at the
    elbow exerts no torque on joint 2).  Friction is not in it.
    """
    trig = _trig(q2)
    c2, s2 = trig.cos(q2), trig.sin(q2)
    c1, c12 = trig.cos(q1), trig.cos(q1 + q2)
    a1, a2, g = arm.a1, arm.a2, arm.g
    # The coefficients of the tip mass in M11, M12 = M21, M22, in C's
    # entries (h / tip mass) and in G1, G2.
    m11 = a1**2 + a2**2 + 2 * a1 * a2 * c2
    m12 = a2**2 + a1 * a2 * c2
    m22 = a2**2
    h = a1 * a2 * s2
    g2 = g * a2 * c12
    y11 = a1**2 * acc1 + g * a1 * c1
    y12 = (m11 * acc1 + m12 * acc2 - h * (dq2 * v1 + (dq1 + dq2) * v2)
           + g * a1 * c1 + g2)
    y22 = m12 * acc1 + m22 * acc2 + h * dq1 * v1 + g2
    return y11, y12, 0.0 * y11, y22


# -- The same equations on 2-vectors ------------------------------------------

def joint_vectors(*named):
    """``(name, value)`` pairs as float arrays of shape ``(2,)`` or ``(2, N)``.

    Raises :class:`~twolink_ctl.ParameterError` naming the argument for any
    other shape (a 3-vector, a scalar), which NumPy would otherwise accept
    or answer with a bare IndexError.  All must have the same shape.
    """
    arrays = []
    for name, value in named:
        array = np.asarray(value, dtype=float)
        if array.ndim not in (1, 2) or array.shape[0] != 2:
            raise ParameterError(
                f"{name} must have shape (2,) or (2, N): one row per joint, got shape "
                f"{array.shape}", field=name, allowed="shape (2,) or (2, N)")
        arrays.append(array)
    if len({a.shape for a in arrays}) > 1:
        shapes = ", ".join(f"{name} {a.shape}" for (name, _), a in zip(named, arrays))
        raise ParameterError(f"the joint vectors' shapes differ: {shapes}", field=named[0][0])
    return arrays if len(arrays) > 1 else arrays[0]

def mass_matrix(q, arm):
    """Inertia matrix ``M(q)`` [kg m^2], shape ``(2, 2)`` (or ``(2, 2, N)``)."""
    q = joint_vectors(("q", q))
    m11, m12, m22 = mass_matrix_entries(q[1], arm)
    m22 = np.broadcast_to(m22, np.shape(m11))
    return np.array([[m11, m12], [m12, m22]])


def coriolis_matrix(q, dq, arm):
    """Coriolis/centripetal matrix ``C(q, dq)`` [kg m^2/s], with ``V = C dq``.

    This is the Christoffel-symbol factorisation, for which
    ``dM/dt - 2 C`` is skew-symmetric.
    """
    q, dq = joint_vectors(("q", q), ("dq", dq))
    h = arm.constants[1] * np.sin(q[1])
    zero = np.zeros_like(h * dq[0])
    return np.array([[-h * dq[1], -h * (dq[0] + dq[1])],
                     [h * dq[0], zero]])


def coriolis_vector(q, dq, arm):
    """Coriolis/centripetal torque ``V(q, dq)`` [N m], shape ``(2,)`` or ``(2, N)``."""
    q, dq = joint_vectors(("q", q), ("dq", dq))
    return np.array(coriolis_vector_entries(q[1], dq[0], dq[1], arm))


def gravity_torque(q, arm):
    """Gravity torque ``G(q) = dU/dq`` [N m], shape ``(2,)`` or ``(2, N)``."""
    q = joint_vectors(("q", q))
    return np.array(gravity_torque_entries(q[0], q[1], arm))


def friction_torque(dq, arm):
    """Joint friction ``F(dq) = Fv dq + Fc tanh(dq / COULOMB_WIDTH)`` [N m].

    Shape ``(2,)`` or ``(2, N)``.  The plant is ``M ddq + V + G + F = tau``.
    A controller believes in no friction unless it is told (``[model]``
    ``viscous``, ``coulomb``); law ``ct``, the inverse dynamics of the arm it
    believes in, then cancels it; the other built-in laws do not, and a law
    of one's own may add ``friction_torque(dq, model)``.
    """
    dq = joint_vectors(("dq", dq))
    return np.array(friction_torque_entries(dq[0], dq[1], arm))


def nonlinear_torque(q, dq, arm):
    """``N(q, dq) = V(q, dq) + G(q)`` [N m], the original's ``N1``, ``N2``."""
    return coriolis_vector(q, dq, arm) + gravity_torque(q, arm)


def forward_dynamics(q, dq, tau, arm):
    """Joint accelerations ``ddq = M(q)^-1 (tau - V - G - F)`` [rad/s^2].

    ``q``, ``dq``, ``tau`` of shape ``(2,)`` (or ``(2, N)``, one column per
    sample).
    """
    q, dq, tau = joint_vectors(("q", q), ("dq", dq), ("tau", tau))
    return np.array(forward_dynamics_entries(q[0], q[1], dq[0], dq[1], tau[0], tau[1], arm))


def inverse_dynamics(q, dq, ddq, arm):
    """Joint torques ``tau = M(q) ddq + V(q, dq) + G(q) + F(dq)`` [N m]."""
    q, dq, ddq = joint_vectors(("q", q), ("dq", dq), ("ddq", ddq))
    return np.array(inverse_dynamics_entries(q[0], q[1], dq[0], dq[1], ddq[0], ddq[1], arm))


def regressor(q, dq, v, a, arm):
    r"""The regressor ``Y`` [m^2/s^2] of the point-mass arm, linear in its masses.

    .. math::

        Y(q, \dot q, v, a)\,\theta = M(q)\,a + C(q, \dot q)\,v + G(q),
        \qquad \theta = (m_1,\; m_2 + \text{payload}),

    with ``C`` the Christoffel form (:func:`coriolis_matrix`, ``C dq =
    V``).  With ``v = dq`` and ``a = ddq`` it gives the inverse dynamics
    without friction; the Slotine-Li adaptive law uses ``v = dq_d + lam e``,
    ``a = ddq_d + lam de``.  Only `arm`'s lengths ``a1, a2`` [m] and ``g``
    [m/s^2] are read: the masses are what ``Y`` multiplies.

    Parameters
    ----------
    q, dq : array_like, shape (2,) or (2, N)
        Joint angles [rad] and rates [rad/s].
    v, a : array_like, same shape
        The vectors ``C`` and ``M`` multiply [rad/s], [rad/s^2].
    arm : ArmParams

    Returns
    -------
    ndarray, shape (2, 2) or (2, 2, N)

    Examples
    --------
    With ``v = dq`` it is the inverse dynamics:

    >>> arm = ArmParams(m1=1.0, m2=1.5)
    >>> q, dq, ddq = [0.1, 0.2], [0.3, -0.4], [0.7, 0.8]
    >>> Y = regressor(q, dq, dq, ddq, arm)
    >>> bool(np.allclose(Y @ (arm.m1, arm.tip_mass), inverse_dynamics(q, dq, ddq, arm)))
    True
    """
    q, dq, v, a = joint_vectors(("q", q), ("dq", dq), ("v", v), ("a", a))
    y11, y12, y21, y22 = regressor_entries(q[0], q[1], dq[0], dq[1], v[0], v[1],
                                           a[0], a[1], arm)
    y21 = np.broadcast_to(y21, np.shape(y11))
    return np.array([[y11, y12], [y21, y22]])


def tool_position(q, arm):
    """Tool (end-effector) position ``(x, y)`` [m], shape ``(2,)`` or ``(2, N)``."""
    q = joint_vectors(("q", q))
    q12 = q[0] + q[1]
    return np.array([arm.a1 * np.cos(q[0]) + arm.a2 * np.cos(q12),
                     arm.a1 * np.sin(q[0]) + arm.a2 * np.sin(q12)])


def elbow_position(q, arm):
    """Position ``(x, y)`` [m] of the elbow (end of link 1)."""
    q = joint_vectors(("q", q))
    return np.array([arm.a1 * np.cos(q[0]), arm.a1 * np.sin(q[0])])


def tool_jacobian(q, arm):
    """Jacobian ``d(x, y)/dq`` [m/rad] of :func:`tool_position`, shape ``(2, 2)``."""
    q = joint_vectors(("q", q))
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
    return arm.g * (arm.m1 * y1 + arm.tip_mass * y2)


def total_energy(q, dq, arm):
    """Total mechanical energy ``kinetic + potential`` [J]."""
    return kinetic_energy(q, dq, arm) + potential_energy(q, arm)
