r"""The closed-loop block diagram, wired by signal name.

Every wire is a signal name (see :mod:`twolink_ctl.signals`); blocks that
share a name are connected, as in a Simulink diagram.  For law ``pid``::

                  q_d  +----------------+  e   +------------+ eps
          +----------->| tracking_error |--+-->| integrator |-----+
          |      +---->|   e = q_d - q  |  |   +------------+     |
          |      | q   +----------------+  | e                    |
    +------------+                         +------+               |
    |            | dq_d +-------------+  de       v               v
    | trajectory |----->| rate_error  |------> +------------+  tau  +-----+  q, dq
    |            |  +-->| de = dq_d-dq|        | controller |------>| arm |---+--->
    +------------+  |   +-------------+        +------------+       +-----+   |
          | ddq_d   | dq                         ^     ^   q, dq              |
          +---------|----------------------------+     +----------------------+
                    +-----------------------------------------------------------+

With a torque limit (``scenario.tau_max``) an ``actuators`` saturation
block stands between the controller's ``tau_cmd`` and the arm's ``tau``.

The controller reads the signals its law names (``law.reads``); the
``ddq_d`` wire ends at the controller only for laws that feed it forward
(``ct``, ``ct-gravity``), and the ``integrator`` block is there only for
laws with integral action (``pid``).

The diagram's ``params`` are the scenario's values (:func:`scenario_params`);
pass other ones to :func:`control.input_output_response` or
:func:`control.linearize` to run the same diagram at other gains or arms.

With ``reference="input"`` the trajectory block is left out and ``q_d``,
``dq_d`` (and ``ddq_d``) become inputs of the closed loop: the form used to
linearise about a trajectory with the reference as an exogenous signal.
"""

from __future__ import annotations

import control as ct

from .errors import ParameterError
from .validation import suggest

from .blocks import (arm_params, arm_system, controller_system, integrator_system,
                     model_params, saturation_system, trajectory_system)
from .laws import LAWS, get_law
from .scenario import Scenario
from .signals import JOINTS, indexed

__all__ = ["closed_loop", "blocks", "law_blocks", "scenario_params", "unread_outputs",
           "CLOSED_LOOP_OUTPUTS"]

#: Outputs of the closed loop, in order; ``q_d``, ``dq_d`` only when the
#: trajectory block is in the diagram, ``tau_cmd`` only with a torque limit
#: (``tau`` is then what the arm receives), ``eps`` only with integral action.
CLOSED_LOOP_OUTPUTS = ("q", "dq", "q_d", "dq_d", "e", "de", "tau", "tau_cmd", "eps")


def blocks(law, scenario=None, reference="trajectory"):
    """The blocks of the diagram for `law`, in signal-flow order.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
        Defaults to :class:`Scenario()` (Lewis Example 3.4-1).
    reference : {"trajectory", "input"}
        Whether the ``trajectory`` block is part of the diagram.

    Returns
    -------
    list of InputOutputSystem
    """
    law = get_law(law)
    scenario = _scenario(scenario)
    parts = []
    if reference == "trajectory":
        parts.append(trajectory_system(scenario.trajectory))
    elif reference != "input":
        raise ValueError(f"reference must be 'trajectory' or 'input', got {reference!r}")
    parts += [
        ct.summing_junction(["q_d", "-q"], "e", dimension=JOINTS,
                            name="tracking_error"),
        ct.summing_junction(["dq_d", "-dq"], "de", dimension=JOINTS,
                            name="rate_error"),
    ]
    limited = scenario.tau_max is not None
    if scenario.anti_windup is not None and not law.integral_action:
        raise ParameterError(
            f"anti-windup {scenario.anti_windup!r} needs a law with integral action; "
            f"{law.name} has none", field="anti_windup", value=scenario.anti_windup,
            allowed="laws " + ", ".join(name for name, other in LAWS.items()
                                        if other.integral_action))
    if law.integral_action:
        parts.append(integrator_system(anti_windup=scenario.anti_windup,
                                       backcalc_gain=scenario.backcalc_gain))
    parts += law_blocks(law, scenario)
    _check_reads(law, parts, reference)
    gains = law.gains(scenario.kp, scenario.kv, scenario.ki, scenario.law_params)
    parts.append(controller_system(law, scenario.model, gains,
                                   output="tau_cmd" if limited else "tau"))
    if limited:
        parts.append(saturation_system(scenario.tau_max))
    parts.append(arm_system(scenario.arm))
    return parts


def law_blocks(law, scenario):
    """The IO systems `law` brings (:attr:`~twolink_ctl.Law.blocks`), checked."""
    if law.blocks is None:
        return []
    found = list(law.blocks(scenario))
    for block in found:
        if not isinstance(block, ct.InputOutputSystem):
            raise ParameterError(f"law {law.name}: blocks() must return python-control "
                                 f"IO systems, got {type(block).__name__}",
                                 field="law.blocks", value=block)
    return found


def _check_reads(law, parts, reference):
    """A one-line error for a signal the law reads that no block gives."""
    given = {label.rpartition("[")[0] for part in parts for label in part.output_labels}
    given |= {"q", "dq"}  # the arm's, added after the controller
    if reference == "input":
        given |= {"q_d", "dq_d", "ddq_d"}
    for signal in law.reads:
        if signal not in given:
            raise ParameterError(
                f"law {law.name} reads {signal!r}, which no block of the diagram gives"
                f"{suggest(signal, sorted(given))}", field="law.reads", value=signal,
                allowed=", ".join(sorted(given)))


def scenario_params(scenario=None):
    """The diagram's ``params`` for `scenario`: every number its blocks read.

    Examples
    --------
    >>> p = scenario_params()
    >>> p["kp"], p["m2"], "model_m2" in p
    (100.0, 1.0, False)
    """
    scenario = _scenario(scenario)
    params = {"trajectory": scenario.trajectory, "kp": scenario.kp,
              "kv": scenario.kv, "ki": scenario.ki}
    params |= arm_params(scenario.arm)
    if scenario.model is not None:
        params |= model_params(scenario.model)
    if scenario.tau_max is not None:
        params["tau_max"] = scenario.tau_max
    if scenario.anti_windup == "backcalc":
        params["backcalc_gain"] = scenario.backcalc_gain
    return params | scenario.law_params


def _scenario(scenario):
    if scenario is None:
        return Scenario()
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario or None, got "
                             f"{type(scenario).__name__}", field="scenario", value=scenario)
    return scenario


def closed_loop(law, scenario=None, reference="trajectory"):
    """The closed loop of `law` as a :class:`control.InterconnectedSystem`.

    Parameters
    ----------
    law : str, int or Law
        A registered name (``"ct"``, ``"pid"``, ...), a number 1-4,
        ``"FILE.py:NAME"`` or a :class:`~twolink_ctl.Law`.
    scenario : Scenario, optional
        Arm, controller model, trajectory and gains; Lewis Example 3.4-1 by
        default.  They become the system's ``params`` (:func:`scenario_params`).
    reference : {"trajectory", "input"}
        ``"trajectory"`` (default): the reference generator is a block of
        the diagram, which has no inputs.  ``"input"``: the desired signals
        ``q_d``, ``dq_d`` (and ``ddq_d`` where the law uses it) are inputs.

    Returns
    -------
    control.InterconnectedSystem
        Named ``closed_loop[LAW]``.  States: the arm's ``q``, ``dq`` (and
        the integrator's ``eps`` with integral action, the law's own states
        ``controller_NAME[i]`` and those of its blocks), prefixed by block
        name.
        Outputs: ``q, dq, q_d, dq_d, e, de, tau`` (and ``eps``), two
        channels each, named ``q[0]``, ``q[1]``, ...; without ``q_d``,
        ``dq_d`` when ``reference="input"``.

    Examples
    --------
    >>> sys = closed_loop("pid")
    >>> sys.nstates, sys.ninputs
    (6, 0)
    >>> sorted(s.name for s in sys.syslist)
    ['arm', 'controller', 'integrator', 'rate_error', 'tracking_error', 'trajectory']
    """
    law = get_law(law)
    scenario = _scenario(scenario)
    parts = blocks(law, scenario, reference)
    absent = ({"q_d", "dq_d"} if reference == "input" else set()) | \
        (set() if law.integral_action else {"eps"}) | \
        (set() if scenario.tau_max is not None else {"tau_cmd"})
    outputs = [name for name in CLOSED_LOOP_OUTPUTS if name not in absent]
    outlist = [name for base in outputs for name in indexed(base)]
    inplist = []
    if reference == "input":
        desired = ["q_d", "dq_d"] + (["ddq_d"] if law.feeds_forward else [])
        inplist = [name for base in desired for name in indexed(base)]
    # Names are the wiring: with no explicit connection list, interconnect
    # joins every input to the output of the same name.
    return ct.interconnect(
        parts, inplist=inplist, outlist=outlist, inputs=inplist,
        outputs=outlist, name=f"closed_loop[{law.name}]",
        check_unused=True, ignore_outputs=unread_outputs(parts, outlist),
        params=scenario_params(scenario))


def unread_outputs(parts, outlist=()):
    """``"block.signal"`` of every output no block reads and the diagram does not give out.

    A law that does not feed forward leaves the generator's ``ddq_d``
    unread, one that reads no ``de`` the rate error's: on purpose.  Naming
    them to :func:`control.interconnect` (``ignore_outputs``) keeps its
    check for every other signal, instead of silencing it.
    """
    read = {name for part in parts for name in part.input_labels}
    given = set(outlist)
    return [f"{part.name}.{name}" for part in parts for name in part.output_labels
            if name not in read and name not in given and f"{part.name}.{name}" not in given]
