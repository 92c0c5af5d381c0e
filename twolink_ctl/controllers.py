"""The computed-torque family of control laws, and the controller block.

A law is data (:class:`Law`: which terms it keeps) plus one function
(:func:`commanded_torque`).  All four laws of Lewis Example 3.4-1 share the
shape

    tau = M(q) (a) + G(q) [+ V(q, dq)],
    a   = Kv de + Kp e [+ ddq_d] [+ Ki eps],

and differ only in the bracketed terms:

=====  ==============  ==========================================  ==================
#      name            law                                         drops
=====  ==============  ==========================================  ==================
1      ``ct``          ``M (ddq_d + Kv de + Kp e) + V + G``        nothing
2      ``ct-gravity``  ``M (ddq_d + Kv de + Kp e) + G``            Coriolis
3      ``pd-gravity``  ``M (Kv de + Kp e) + G``                    and feed-forward
4      ``pid``         ``M (Kv de + Kp e + Ki eps) + G``           as 3, adds integral
=====  ==============  ==========================================  ==================

Adding a fifth law means adding one :class:`Law` to :data:`LAWS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .dynamics import ArmParams, coriolis_vector, gravity_torque, mass_matrix
from .errors import ParameterError
from .signals import indexed
from .validation import nonnegative_number, positive_number, suggest

__all__ = ["Law", "LAWS", "Gains", "get_law", "commanded_torque",
           "controller_system"]


@dataclass(frozen=True)
class Law:
    """One control law of the computed-torque family.

    Attributes
    ----------
    name : str
        The name used on the command line and in file names, e.g. ``"pid"``.
    number : int
        The seed's ``Ctl_Option`` (1-4), accepted as an alias.
    title : str
        A few words for titles and tables.
    formula : str
        The law as a one-line formula.
    acceleration_feedforward : bool
        Whether ``ddq_d`` is fed forward through ``M(q)``.
    coriolis_compensation : bool
        Whether ``V(q, dq)`` is cancelled.
    integral_action : bool
        Whether ``Ki eps`` is added (the diagram then has an integrator).
    """

    name: str
    number: int
    title: str
    formula: str
    acceleration_feedforward: bool
    coriolis_compensation: bool
    integral_action: bool


LAWS = {law.name: law for law in (
    Law("ct", 1, "computed torque",
        "tau = M(q)(ddq_d + Kv de + Kp e) + V(q,dq) + G(q)",
        acceleration_feedforward=True, coriolis_compensation=True,
        integral_action=False),
    Law("ct-gravity", 2, "computed torque without Coriolis",
        "tau = M(q)(ddq_d + Kv de + Kp e) + G(q)",
        acceleration_feedforward=True, coriolis_compensation=False,
        integral_action=False),
    Law("pd-gravity", 3, "PD + gravity, no feed-forward",
        "tau = M(q)(Kv de + Kp e) + G(q)",
        acceleration_feedforward=False, coriolis_compensation=False,
        integral_action=False),
    Law("pid", 4, "PID + gravity",
        "tau = M(q)(Kv de + Kp e + Ki eps) + G(q)",
        acceleration_feedforward=False, coriolis_compensation=False,
        integral_action=True),
)}


def get_law(law):
    """Return the :class:`Law` for a name, a seed option number, or a Law.

    Accepts ``"ct"``, ``"ct-gravity"``, ``"pd-gravity"``, ``"pid"``, the
    numbers 1-4 (as ``int`` or string) and :class:`Law` instances.

    Examples
    --------
    >>> get_law(4).name
    'pid'
    """
    if isinstance(law, Law):
        return law
    key = str(law).strip().lower()
    for candidate in LAWS.values():
        if key in (candidate.name, str(candidate.number)):
            return candidate
    allowed = ", ".join(f"{l.name} ({l.number})" for l in LAWS.values())
    raise ParameterError(f"unknown control law {str(law)!r}{suggest(key, LAWS)}",
                         field="law", value=law, allowed=allowed)


@dataclass(frozen=True)
class Gains:
    """Scalar feedback gains, the same for both joints.

    Parameters
    ----------
    kp : float
        Proportional gain Kp [1/s^2], > 0.
    kv : float
        Derivative (velocity) gain Kv [1/s], > 0.
    ki : float
        Integral gain Ki [1/s^3], >= 0; used by ``pid`` only.
    """

    kp: float = 100.0
    kv: float = 20.0
    ki: float = 500.0

    def __post_init__(self):
        object.__setattr__(self, "kp", positive_number("kp", self.kp))
        object.__setattr__(self, "kv", positive_number("kv", self.kv))
        object.__setattr__(self, "ki", nonnegative_number("ki", self.ki))


def commanded_torque(law, model, gains, q, dq, e, de, ddq_d=None, eps=None):
    """The torque [N m] that `law` commands, using the arm model `model`.

    Parameters
    ----------
    law : Law
    model : ArmParams
        The arm the controller believes it drives (may differ from the plant).
    gains : Gains
    q, dq : array_like, shape (2,)
        Measured joint angles [rad] and rates [rad/s].
    e, de : array_like, shape (2,)
        Tracking error ``q_d - q`` [rad] and its rate ``dq_d - dq`` [rad/s].
    ddq_d : array_like, shape (2,), optional
        Desired acceleration [rad/s^2]; needed if the law feeds it forward.
    eps : array_like, shape (2,), optional
        Integral of the error [rad s]; needed if the law has integral action.
    """
    outer_loop = gains.kv * np.asarray(de) + gains.kp * np.asarray(e)
    if law.acceleration_feedforward:
        outer_loop = outer_loop + ddq_d
    if law.integral_action:
        outer_loop = outer_loop + gains.ki * np.asarray(eps)
    tau = mass_matrix(q, model) @ outer_loop + gravity_torque(q, model)
    if law.coriolis_compensation:
        tau = tau + coriolis_vector(q, dq, model)
    return tau


def controller_inputs(law):
    """Names of the input signals the controller of `law` reads."""
    law = get_law(law)
    names = indexed("q") + indexed("dq") + indexed("e") + indexed("de")
    if law.acceleration_feedforward:
        names += indexed("ddq_d")
    if law.integral_action:
        names += indexed("eps")
    return names


def controller_system(law, model=None, gains=None, name="controller"):
    """The controller of `law` as a static python-control IO system.

    States
    ------
    none (the PID law's integral is the separate ``integrator`` block)

    Inputs
    ------
    q[0], q[1] : measured joint angles [rad]
    dq[0], dq[1] : measured joint rates [rad/s]
    e[0], e[1] : tracking error ``q_d - q`` [rad]
    de[0], de[1] : rate error ``dq_d - dq`` [rad/s]
    ddq_d[0], ddq_d[1] : desired acceleration [rad/s^2] (laws with feed-forward)
    eps[0], eps[1] : integral of the error [rad s] (``pid`` only)

    Outputs
    -------
    tau[0], tau[1] : commanded joint torques [N m]

    Parameters
    ----------
    law : str, int or Law
        ``"ct"``, ``"ct-gravity"``, ``"pd-gravity"``, ``"pid"`` or 1-4.
    model : ArmParams, optional
        The controller's own model of the arm; defaults to the nominal arm.
        Give the plant different parameters to study model mismatch.
    gains : Gains, optional
        Kp, Kv, Ki; Lewis's 100, 20, 500 by default.
    name : str
        Block name, ``"controller"``.

    Examples
    --------
    >>> controller_system("pd-gravity").input_labels[-2:]
    ['de[0]', 'de[1]']
    """
    law = get_law(law)
    model = ArmParams() if model is None else model
    gains = Gains() if gains is None else gains

    def output(t, x, u, params):
        q, dq, e, de = u[0:2], u[2:4], u[4:6], u[6:8]
        rest = u[8:]
        ddq_d = rest[:2] if law.acceleration_feedforward else None
        eps = rest[-2:] if law.integral_action else None
        return commanded_torque(law, model, gains, q, dq, e, de, ddq_d, eps)

    return ct.nlsys(None, output, inputs=controller_inputs(law),
                    outputs=indexed("tau"), name=name)
