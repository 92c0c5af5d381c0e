"""The desired joint trajectory and the block that produces it.

Lewis Example 3.4-1 asks the arm to follow

    q_d[0](t) = A1 sin(pi t / P),    q_d[1](t) = A2 cos(pi t / P)

with A1 = A2 = 0.1 rad and P = 1 s (so one full cycle takes 2 P seconds).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .validation import finite_vector, positive_number
from .signals import indexed

__all__ = ["SinusoidTrajectory", "trajectory_system"]


@dataclass(frozen=True)
class SinusoidTrajectory:
    """The seed's sinusoidal reference for the two joints.

    Parameters
    ----------
    amplitude : tuple of 2 floats
        ``(A1, A2)`` [rad]: joint 1 follows ``A1 sin(pi t/P)``, joint 2
        ``A2 cos(pi t/P)``.  Any finite value (zero gives a constant reference).
    period : float
        ``P`` [s], > 0.  The angular frequency is ``pi / P`` [rad/s]; the
        signals repeat every ``2 P`` seconds.

    Examples
    --------
    >>> q_d, dq_d, ddq_d = SinusoidTrajectory().desired(0.0)
    >>> q_d.tolist()
    [0.0, 0.1]
    """

    amplitude: tuple = (0.1, 0.1)
    period: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "amplitude",
                           finite_vector("trajectory.amplitude", self.amplitude, 2))
        object.__setattr__(self, "period",
                           positive_number("trajectory.period", self.period))

    @property
    def frequency(self):
        """Angular frequency ``pi / P`` [rad/s]."""
        return np.pi / self.period

    @property
    def cycle_time(self):
        """Time after which the reference repeats, ``2 P`` [s]."""
        return 2.0 * self.period

    def desired(self, t):
        """Return ``(q_d, dq_d, ddq_d)`` at time(s) `t` [s].

        Each is shape ``(2,)`` for scalar `t`, ``(2, N)`` for an array.
        Units rad, rad/s, rad/s^2.
        """
        w = self.frequency
        a1, a2 = self.amplitude
        s, c = np.sin(w * np.asarray(t, dtype=float)), np.cos(w * np.asarray(t, dtype=float))
        q_d = np.array([a1 * s, a2 * c])
        dq_d = np.array([a1 * w * c, -a2 * w * s])
        ddq_d = -w**2 * q_d
        return q_d, dq_d, ddq_d

    def to_dict(self):
        return {"amplitude": list(self.amplitude), "period": self.period}


def trajectory_system(trajectory=None, name="trajectory"):
    """The reference generator as a python-control IO system.

    A source block: no states, no inputs.

    Outputs
    -------
    q_d[0], q_d[1] : desired joint angles [rad]
    dq_d[0], dq_d[1] : desired joint rates [rad/s]
    ddq_d[0], ddq_d[1] : desired joint accelerations [rad/s^2]

    Parameters
    ----------
    trajectory : SinusoidTrajectory, optional
        Amplitudes and period; the seed's by default.
    name : str
        Block name, ``"trajectory"``.
    """
    trajectory = SinusoidTrajectory() if trajectory is None else trajectory

    def output(t, x, u, params):
        return np.concatenate(trajectory.desired(t))

    return ct.nlsys(
        None, output, inputs=0, name=name,
        outputs=indexed("q_d") + indexed("dq_d") + indexed("ddq_d"))
