r"""The blocks of the diagram, each a python-control IO system.

=================  ======================  ===================  =====================
block              states                  inputs               outputs
=================  ======================  ===================  =====================
``arm``            ``q``, ``dq``           ``tau``              ``q``, ``dq``
``trajectory``     none                    none                 ``q_d, dq_d, ddq_d``
``controller``     the law's ``states``    the law's ``reads``  ``tau``
``integrator``     ``eps``                 ``e``                ``eps``
``actuators``      none                    ``tau_cmd``          ``tau``
=================  ======================  ===================  =====================

With a torque limit the controller's output is ``tau_cmd`` and the
``actuators`` block (a saturation) makes ``tau`` of it; an integrator with
anti-windup also reads ``tau_cmd`` and ``tau``.

Every block reads its numbers from python-control's ``params`` (the values
it was built with are the defaults), so one diagram serves a sweep or a
linearisation at other values::

    ct.input_output_response(tc.closed_loop("pid"), T, 0, X0, params={"ki": 100})

Parameter names: the arm ``m1, m2, a1, a2, g``; the controller ``kp, kv,
ki``, the law's own parameters (:attr:`~twolink_ctl.Law.params`, by their
names) and the arm it believes in as ``model_m1, ..., model_g`` (without
those, it believes in ``m1, ..., g``: exact model knowledge); the
trajectory block ``trajectory`` (a trajectory object); the actuators
``tau_max``; an integrator with back-calculation ``backcalc_gain``.  The
arm's payload and friction are arm parameters too: ``payload``,
``viscous``, ``coulomb`` (and ``model_payload``, ...).
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import control as ct
import numpy as np

from .compiled import declare_block, once_per_run
from .dynamics import ArmParams, forward_dynamics_entries
from .errors import ParameterError
from .scenario import UNKNOWN_TO_THE_CONTROLLER
from .laws import Gains, commanded_torque, get_law, state_derivative, written_on_entries
from .signals import JOINTS, indexed
from .trajectories import Sinusoid, reference_entries

__all__ = ["arm_system", "trajectory_system", "controller_system",
           "integrator_system", "saturation_system", "ARM_PARAMETERS", "MODEL_PREFIX", "arm_params",
           "model_params"]

#: The arm parameters a block reads from ``params`` (fields of ArmParams).
ARM_PARAMETERS = tuple(f.name for f in dataclasses.fields(ArmParams))

_UNKNOWN = UNKNOWN_TO_THE_CONTROLLER

#: Prefix of the controller's own model of the arm in ``params``.
MODEL_PREFIX = "model_"

_GAINS = ("kp", "kv", "ki")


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


def _arm_from(params):
    """The real arm's ArmParams from `params`."""
    return _arm(tuple(_hashable(params[name]) for name in ARM_PARAMETERS))


def _model_from(params):
    """The arm the controller believes in: ``model_`` + field, else the field.

    What the controller is not told of (:data:`UNKNOWN_TO_THE_CONTROLLER`:
    a payload, friction) it believes absent, whatever the plant has.
    """
    return _arm(tuple(_hashable(
        params[MODEL_PREFIX + name] if MODEL_PREFIX + name in params
        else _UNKNOWN.get(name, params.get(name))) for name in ARM_PARAMETERS))


def _gains_from(params):
    return _gains(tuple(params[name] for name in _GAINS))


def _gains_of(law):
    """``gains_from(params)``: the law's :class:`Gains`, its own parameters included."""
    if not law.params:
        return _gains_from
    names = tuple(law.params)

    def gains_from(params):
        return _gains(tuple(params[name] for name in _GAINS)
                      + (tuple((name, params[name]) for name in names),))
    return gains_from


def _hashable(value):
    return tuple(value) if isinstance(value, (list, np.ndarray)) else value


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

    signals = indexed("q") + indexed("dq")
    # No output function: python-control's own way of saying that the
    # outputs are the states (no direct feed-through).
    return declare_block(ct.nlsys(_arm_update, None, inputs=indexed("tau"), outputs=signals,
                                  states=signals, name=name, params=arm_params(arm)),
                         feedthrough=False, update_entries=_arm_update_entries)


def _arm_update_entries(t, x, u, params):
    """The arm's ``d(q, dq)/dt`` on floats: a tenth of the cost of NumPy on 2-vectors."""
    q1, q2, dq1, dq2 = x
    tau1, tau2 = u
    return (dq1, dq2, *forward_dynamics_entries(q1, q2, dq1, dq2, tau1, tau2,
                                                once_per_run(params, _arm_from)))


def _arm_update(t, x, u, params):
    return _arm_update_entries(t, np.asarray(x).tolist(), np.asarray(u).tolist(), params)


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

    # desired(t) takes an array of times too: all samples in one call.
    return declare_block(ct.nlsys(
        None, _reference, inputs=0, name=name, params={"trajectory": trajectory},
        outputs=indexed("q_d") + indexed("dq_d") + indexed("ddq_d")),
        feedthrough=False, vectorized=True, output_entries=_reference_entries)


def _reference(t, x, u, params):
    return np.concatenate(params["trajectory"].desired(t))


def _reference_entries(t, x, u, params):
    """The six reference values at one time, as floats
    (:func:`~twolink_ctl.trajectories.reference_entries`)."""
    return once_per_run(params, _reference_of)(t)


def _reference_of(params):
    return reference_entries(params["trajectory"])


def controller_system(law, model=None, gains=None, name="controller", output="tau"):
    """The controller of `law`: a block generic over laws.

    States
    ------
    the law's own (:attr:`~twolink_ctl.Law.states`), ``NAME[0], NAME[1],
    ...`` in declaration order; none for the built-in laws (a law's
    integral is the separate ``integrator`` block)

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
        ``params`` ``model_m1 ... model_g`` (``model_payload``, ...);
        omitted, the controller reads ``m1 ... g``, the same as the arm
        block in a diagram (exact knowledge of the arm), and believes in no
        payload and no friction.
    gains : Gains, optional
        The ``params`` ``kp, kv, ki`` and the law's own parameters (by
        name); Lewis's 100, 20, 500 and the law's defaults if omitted.
    name : str
        Block name, ``"controller"``.
    output : str
        The output signal's name: ``"tau"``, or ``"tau_cmd"`` where a torque
        limit stands between controller and arm.

    Examples
    --------
    >>> controller_system("pd-gravity").input_labels
    ['q[0]', 'q[1]', 'e[0]', 'e[1]', 'de[0]', 'de[1]']
    """
    law = get_law(law)
    gains = law.gains() if gains is None else gains
    params = {name_: getattr(gains, name_) for name_ in _GAINS}
    params |= law.param_values(dict(gains.params))
    params |= arm_params(ArmParams()) if model is None else model_params(model)
    reads = law.reads
    slices = [slice(JOINTS * i, JOINTS * (i + 1)) for i in range(len(reads))]
    gains_from = _gains_of(law)
    inputs = [label for signal in reads for label in indexed(signal)]
    if law.states:
        return _stateful_controller(law, inputs, slices, gains_from, name, output, params)

    entrywise = written_on_entries(law)

    def torque(t, x, u, params):
        model = once_per_run(params, _model_from)
        gains = once_per_run(params, gains_from)
        signals = {signal: u[where] for signal, where in zip(reads, slices)}
        return commanded_torque(law, model, gains, signals)

    def torque_entries(t, x, u, params):
        # The built-in laws take the pairs of floats as they are; a law of
        # one's own gets its 2-vectors, and its result is checked.
        model = once_per_run(params, _model_from)
        gains = once_per_run(params, gains_from)
        if entrywise:
            return law.torque({signal: u[where] for signal, where in zip(reads, slices)},
                              model, gains)
        signals = {signal: np.array(u[where]) for signal, where in zip(reads, slices)}
        return commanded_torque(law, model, gains, signals).tolist()

    # The built-in laws are written on entries: all samples in one call.
    return declare_block(ct.nlsys(None, torque, inputs=inputs, outputs=indexed(output),
                                  name=name, params=params),
                         feedthrough=True, vectorized=entrywise, output_entries=torque_entries)


def _stateful_controller(law, inputs, slices, gains_from, name, output, params):
    """The controller of a law with states: an ``nlsys`` with the law's states.

    Its update is the law's ``derivative``, its output the law's ``torque``,
    both on the signals it reads and its state as ``{name: entries}``.
    """
    reads = law.reads
    cuts = np.cumsum([0] + list(law.states.values()))
    where = {state: slice(cuts[i], cuts[i + 1]) for i, state in enumerate(law.states)}

    def arguments(x, u, params):
        signals = {signal: np.asarray(u[part], dtype=float)
                   for signal, part in zip(reads, slices)}
        state = {state: np.asarray(x[part], dtype=float) for state, part in where.items()}
        return (once_per_run(params, _model_from), once_per_run(params, gains_from),
                signals, state)

    def update(t, x, u, params):
        return state_derivative(law, *arguments(x, u, params))

    def torque(t, x, u, params):
        return commanded_torque(law, *arguments(x, u, params))

    return declare_block(ct.nlsys(update, torque, inputs=inputs, outputs=indexed(output),
                                  states=law.state_labels, name=name, params=params),
                         feedthrough=True)


def integrator_system(name="integrator", anti_windup=None, backcalc_gain=None):
    """The integral of the tracking error, ``d eps/dt = e``, with optional anti-windup.

    States
    ------
    eps[0], eps[1] : integral of the tracking error [rad s]

    Inputs
    ------
    e[0], e[1] : tracking error [rad]
    tau_cmd[0], tau_cmd[1], tau[0], tau[1] : commanded and applied torque
        [N m], with anti-windup only

    Outputs
    -------
    eps[0], eps[1] : the states

    Parameters
    ----------
    anti_windup : {None, "clamp", "backcalc"}
        ``None``: a plain linear integrator (a ``control.ss`` block).
        ``"clamp"`` (conditional integration): a joint's integral stops
        while its torque is saturated and its error would drive it further
        into the limit; the stop fades in as the command passes the limit
        by 0 to :data:`CLAMP_BAND` of it (1 %), which keeps the equations
        continuous.  ``"backcalc"`` (back-calculation): ``d eps/dt = e
        + Kb (tau - tau_cmd)``, which bleeds the integral off while the
        torque is limited, with ``params["backcalc_gain"]`` = ``Kb``
        [rad/(N m)].
    backcalc_gain : float, optional
        The default of ``params["backcalc_gain"]``.

    It starts from ``eps = 0``; only diagrams of laws with integral action
    contain it.
    """
    zeros, eye = np.zeros((JOINTS, JOINTS)), np.eye(JOINTS)
    if anti_windup is None:
        return ct.ss(zeros, eye, eye, zeros, inputs=indexed("e"),
                     outputs=indexed("eps"), states=indexed("eps"), name=name)
    inputs = indexed("e") + indexed("tau_cmd") + indexed("tau")
    if anti_windup == "clamp":
        def update(t, x, u, params):
            e, excess = u[0:2], u[2:4] - u[4:6]
            # Integrating on while the command is cut would wind the
            # integral up: stop where the error pushes further out.  The
            # stop fades in over CLAMP_BAND of the limit, so the right-hand
            # side stays continuous and the solver does not chatter on the
            # edge (at e = 0 both branches give 0).
            band = CLAMP_BAND * np.asarray(params["tau_max"], dtype=float)
            hold = np.minimum(np.abs(excess) / band, 1.0)
            return np.where(e * excess > 0.0, e * (1.0 - hold), e)
    elif anti_windup == "backcalc":
        def update(t, x, u, params):
            return u[0:2] + params["backcalc_gain"] * (u[4:6] - u[2:4])
    else:
        raise ParameterError(f"unknown anti-windup mode {anti_windup!r}",
                             field="anti_windup", value=anti_windup,
                             allowed="clamp, backcalc")
    # No output function: the outputs are the states (no direct feed-through).
    return ct.nlsys(update, None, inputs=inputs,
                    outputs=indexed("eps"), states=indexed("eps"), name=name,
                    params={"backcalc_gain": 0.1 if backcalc_gain is None else backcalc_gain})


#: Fraction of the torque limit over which the clamp's stop fades in.
CLAMP_BAND = 0.01


@lru_cache(maxsize=64)
def _limits(tau_max):
    return [ct.saturation_nonlinearity(ub=limit) for limit in tau_max]


def saturation_system(tau_max, name="actuators"):
    """The motors' torque limit: ``tau = clip(tau_cmd, -tau_max, tau_max)``.

    States
    ------
    none

    Inputs
    ------
    tau_cmd[0], tau_cmd[1] : the torque the controller commands [N m]

    Outputs
    -------
    tau[0], tau[1] : the torque the arm receives [N m]

    Parameters
    ----------
    tau_max : tuple of 2 floats
        Each joint's limit [N m], > 0: the default of ``params["tau_max"]``.
        Each joint is one :func:`control.saturation_nonlinearity`.
    """
    def output(t, x, u, params):
        return np.array([limit(value) for limit, value
                         in zip(_limits(_hashable(params["tau_max"])), u)], dtype=float)

    return declare_block(
        ct.nlsys(None, output, inputs=indexed("tau_cmd"), outputs=indexed("tau"),
                 name=name, params={"tau_max": tuple(tau_max)}), feedthrough=True)
