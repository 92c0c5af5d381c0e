r"""The blocks of the diagram, each a python-control IO system.

=================  ======================  ===================  =====================
block              states                  inputs               outputs
=================  ======================  ===================  =====================
``arm``            ``q``, ``dq``           ``tau``              ``q``, ``dq``
``trajectory``     none                    none                 ``q_d, dq_d, ddq_d``
``controller``     none                    the law's ``reads``  ``tau``
``integrator``     ``eps``                 ``e``                ``eps``
=================  ======================  ===================  =====================

Every block reads its numbers from python-control's ``params`` (the values
it was built with are the defaults), so one diagram serves a sweep or a
linearisation at other values::

    ct.input_output_response(tc.closed_loop("pid"), T, 0, X0, params={"ki": 100})

Parameter names: the arm ``m1, m2, a1, a2, g``; the controller ``kp, kv,
ki`` and the arm it believes in as ``model_m1, ..., model_g`` (without
those, it believes in ``m1, ..., g``: exact model knowledge); the
trajectory block ``trajectory`` (a trajectory object).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import control as ct
import numpy as np

from .dynamics import ArmParams, forward_dynamics
from .laws import Gains, commanded_torque, get_law
from .signals import JOINTS, indexed
from .trajectories import Sinusoid

__all__ = ["arm_system", "trajectory_system", "controller_system",
           "integrator_system", "ARM_PARAMETERS", "MODEL_PREFIX", "arm_params",
           "model_params"]

#: The arm parameters a block reads from ``params`` (fields of ArmParams).
ARM_PARAMETERS = tuple(f.name for f in dataclasses.fields(ArmParams))

#: Prefix of the controller's own model of the arm in ``params``.
MODEL_PREFIX = "model_"

_GAINS = tuple(f.name for f in dataclasses.fields(Gains))


def arm_params(arm):
    """``{"m1": ..., ...}``: an :class:`ArmParams` as block parameters."""
    return {name: getattr(arm, name) for name in ARM_PARAMETERS}


def model_params(model):
    """The controller's model of the arm as ``{"model_m1": ..., ...}``."""
    return {MODEL_PREFIX + name: value for name, value in arm_params(model).items()}


# Parameters are constant through a run while the blocks are called
# thousands of times: build (and check) each set once.
@lru_cache(maxsize=256)
def _arm(values):
    return ArmParams(**dict(zip(ARM_PARAMETERS, values)))


@lru_cache(maxsize=256)
def _gains(values):
    return Gains(*values)


def _arm_from(params, prefix=""):
    """The ArmParams named `prefix` + field in `params`, each falling back to the field."""
    return _arm(tuple(params[prefix + name] if prefix + name in params else params[name]
                      for name in ARM_PARAMETERS))


def arm_system(arm=None, name="arm"):
    """The plant: ``M(q) ddq + V(q, dq) + G(q) = tau``.

    States
    ------
    q[0], q[1] : joint angles [rad]
    dq[0], dq[1] : joint rates [rad/s]

    Inputs
    ------
    tau[0], tau[1] : joint torques [N m]

    Outputs
    -------
    q[0], q[1], dq[0], dq[1] : the full state (no direct feed-through)

    Parameters
    ----------
    arm : ArmParams, optional
        The real arm; Lewis Example 3.4-1's by default.  Its fields are the
        block's ``params`` defaults: ``m1, m2`` [kg], ``a1, a2`` [m], ``g``
        [m/s^2].
    name : str
        Block name, ``"arm"``.

    Examples
    --------
    >>> sys = arm_system()
    >>> sys.state_labels
    ['q[0]', 'q[1]', 'dq[0]', 'dq[1]']
    >>> sys.params["m2"]
    1.0
    """
    arm = ArmParams() if arm is None else arm

    def update(t, x, u, params):
        return np.concatenate((x[2:], forward_dynamics(x[:2], x[2:], u, _arm_from(params))))

    def output(t, x, u, params):
        return x

    signals = indexed("q") + indexed("dq")
    return ct.nlsys(update, output, inputs=indexed("tau"), outputs=signals,
                    states=signals, name=name, params=arm_params(arm))


def trajectory_system(trajectory=None, name="trajectory"):
    """The reference generator, a source block.

    States
    ------
    none

    Inputs
    ------
    none

    Outputs
    -------
    q_d[0], q_d[1] : desired joint angles [rad]
    dq_d[0], dq_d[1] : desired joint rates [rad/s]
    ddq_d[0], ddq_d[1] : desired joint accelerations [rad/s^2]

    Parameters
    ----------
    trajectory : trajectory, optional
        Any object of the trajectory protocol
        (:mod:`twolink_ctl.trajectories`); Example 3.4-1's sinusoid by
        default.  It is the block's ``params["trajectory"]``.
    name : str
        Block name, ``"trajectory"``.
    """
    trajectory = Sinusoid() if trajectory is None else trajectory

    def output(t, x, u, params):
        return np.concatenate(params["trajectory"].desired(t))

    return ct.nlsys(
        None, output, inputs=0, name=name, params={"trajectory": trajectory},
        outputs=indexed("q_d") + indexed("dq_d") + indexed("ddq_d"))


def controller_system(law, model=None, gains=None, name="controller"):
    """The controller of `law`: a static block, generic over laws.

    States
    ------
    none (a law's integral is the separate ``integrator`` block)

    Inputs
    ------
    the signals the law reads (``law.reads``), in that order, two channels
    each: e.g. ``q[0], q[1], e[0], e[1], de[0], de[1], eps[0], eps[1]`` for
    ``pid`` (units in :mod:`twolink_ctl.signals`)

    Outputs
    -------
    tau[0], tau[1] : commanded joint torques [N m]

    Parameters
    ----------
    law : str, int or Law
        A registered name, a number 1-4, ``FILE.py:NAME`` or a :class:`Law`.
    model : ArmParams, optional
        The arm the controller believes it drives.  Given, it becomes the
        ``params`` ``model_m1 ... model_g``; omitted, the controller reads
        ``m1 ... g``, the same as the arm block in a diagram (exact
        knowledge).
    gains : Gains, optional
        The ``params`` ``kp, kv, ki``; Lewis's 100, 20, 500 by default.
    name : str
        Block name, ``"controller"``.

    Examples
    --------
    >>> controller_system("pd-gravity").input_labels
    ['q[0]', 'q[1]', 'e[0]', 'e[1]', 'de[0]', 'de[1]']
    """
    law = get_law(law)
    gains = Gains() if gains is None else gains
    params = {name_: getattr(gains, name_) for name_ in _GAINS}
    params |= arm_params(ArmParams()) if model is None else model_params(model)
    reads = law.reads
    slices = [slice(JOINTS * i, JOINTS * (i + 1)) for i in range(len(reads))]

    def output(t, x, u, params):
        model = _arm_from(params, MODEL_PREFIX)
        gains = _gains(tuple(params[name_] for name_ in _GAINS))
        signals = {signal: u[where] for signal, where in zip(reads, slices)}
        return commanded_torque(law, model, gains, signals)

    inputs = [label for signal in reads for label in indexed(signal)]
    return ct.nlsys(None, output, inputs=inputs, outputs=indexed("tau"),
                    name=name, params=params)


def integrator_system(name="integrator"):
    """A two-channel integrator, ``d eps/dt = e``, as a linear state-space block.

    States
    ------
    eps[0], eps[1] : integral of the tracking error [rad s]

    Inputs
    ------
    e[0], e[1] : tracking error [rad]

    Outputs
    -------
    eps[0], eps[1] : the states

    Parameters
    ----------
    none.  It starts from ``eps = 0``; only diagrams of laws with integral
    action contain it.
    """
    zeros, eye = np.zeros((JOINTS, JOINTS)), np.eye(JOINTS)
    return ct.ss(zeros, eye, eye, zeros, inputs=indexed("e"),
                 outputs=indexed("eps"), states=indexed("eps"), name=name)
