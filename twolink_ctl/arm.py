"""The two-link arm as a python-control nonlinear IO system (the plant)."""

from __future__ import annotations

import control as ct
import numpy as np

from .dynamics import ArmParams, forward_dynamics
from .signals import indexed

__all__ = ["arm_system"]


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
        The real arm's masses, lengths and gravity; Lewis Example 3.4-1's by
        default.
    name : str
        Block name, ``"arm"``.

    Examples
    --------
    >>> sys = arm_system()
    >>> sys.state_labels
    ['q[0]', 'q[1]', 'dq[0]', 'dq[1]']
    """
    arm = ArmParams() if arm is None else arm

    def update(t, x, u, params):
        return np.concatenate((x[2:], forward_dynamics(x[:2], x[2:], u, arm)))

    def output(t, x, u, params):
        return x

    signals = indexed("q") + indexed("dq")
    return ct.nlsys(update, output, inputs=indexed("tau"), outputs=signals,
                    states=signals, name=name)
