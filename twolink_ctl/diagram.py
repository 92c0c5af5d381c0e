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

The ``ddq_d`` wire exists only for the laws with acceleration feed-forward
(``ct``, ``ct-gravity``), and the ``integrator`` block only for ``pid``.

With ``reference="input"`` the trajectory block is left out and ``q_d``,
``dq_d`` (and ``ddq_d``) become inputs of the closed loop: the form used to
linearise about a trajectory with the reference as an exogenous signal.
"""

from __future__ import annotations

import control as ct

from .arm import arm_system
from .controllers import controller_system, get_law
from .integrator import integrator_system
from .scenario import Scenario
from .signals import JOINTS, indexed
from .trajectory import trajectory_system

__all__ = ["closed_loop", "blocks", "CLOSED_LOOP_OUTPUTS"]

#: Outputs of the closed loop, in order; ``q_d``, ``dq_d`` only when the
#: trajectory block is in the diagram, ``eps`` only for ``pid``.
CLOSED_LOOP_OUTPUTS = ("q", "dq", "q_d", "dq_d", "e", "de", "tau", "eps")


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
    scenario = Scenario() if scenario is None else scenario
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
    if law.integral_action:
        parts.append(integrator_system())
    parts += [
        controller_system(law, scenario.controller_model, scenario.gains),
        arm_system(scenario.arm),
    ]
    return parts


def closed_loop(law, scenario=None, reference="trajectory"):
    """The closed loop of `law` as a :class:`control.InterconnectedSystem`.

    Parameters
    ----------
    law : str, int or Law
        ``"ct"``, ``"ct-gravity"``, ``"pd-gravity"``, ``"pid"`` or 1-4.
    scenario : Scenario, optional
        Arm, controller model, trajectory and gains; Lewis Example 3.4-1 by
        default.
    reference : {"trajectory", "input"}
        ``"trajectory"`` (default): the reference generator is a block of
        the diagram, which has no inputs.  ``"input"``: the desired signals
        ``q_d``, ``dq_d`` (and ``ddq_d`` where the law uses it) are inputs.

    Returns
    -------
    control.InterconnectedSystem
        Named ``closed_loop[LAW]``.  States: the arm's ``q``, ``dq`` (and
        the integrator's ``eps`` for ``pid``), prefixed by block name.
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
    parts = blocks(law, scenario, reference)
    absent = ({"q_d", "dq_d"} if reference == "input" else set()) | \
        (set() if law.integral_action else {"eps"})
    outputs = [name for name in CLOSED_LOOP_OUTPUTS if name not in absent]
    outlist = [name for base in outputs for name in indexed(base)]
    inplist = []
    if reference == "input":
        desired = ["q_d", "dq_d"] + (["ddq_d"] if law.acceleration_feedforward else [])
        inplist = [name for base in desired for name in indexed(base)]
    # A law without feed-forward leaves the generator's ddq_d unconnected
    # on purpose; say so, rather than silence the check for every signal.
    unused = []
    if reference == "trajectory" and not law.acceleration_feedforward:
        unused = [f"trajectory.{name}" for name in indexed("ddq_d")]
    # Names are the wiring: with no explicit connection list, interconnect
    # joins every input to the output of the same name.
    return ct.interconnect(
        parts, inplist=inplist, outlist=outlist, inputs=inplist,
        outputs=outlist, name=f"closed_loop[{law.name}]",
        check_unused=True, ignore_outputs=unused)
