"""The integrator block of the PID law: ``eps = integral of e dt``."""

from __future__ import annotations

import control as ct
import numpy as np

from .signals import JOINTS, indexed

__all__ = ["integrator_system"]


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

    It starts from ``eps = 0``.  Only the ``pid`` diagram contains it, so the
    other laws have no integrator poles at the origin.
    """
    zeros, eye = np.zeros((JOINTS, JOINTS)), np.eye(JOINTS)
    return ct.ss(zeros, eye, eye, zeros, inputs=indexed("e"),
                 outputs=indexed("eps"), states=indexed("eps"), name=name)
