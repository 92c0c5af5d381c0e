r"""Where a law's diagram is linearised: operating points along the reference and at rest.

**Along the reference**, at a frozen time ``t``: the arm at the desired
state (``q = q_d(t)``, ``dq = dq_d(t)``, ``eps = 0``), the reference held at
its value at ``t``.  The times sample the trajectory's ``horizon``: one
cycle of a periodic reference, the move of a point-to-point one.

**At rest** at a configuration ``q*``: the reference held at ``q_d = q*``,
``dq_d = ddq_d = 0``, and the arm (and the integral) where the law holds it
still there: the closed loop's equilibrium.  A law that compensates gravity
exactly holds the arm at ``q = q*`` with ``eps = 0``; one that does not
holds it elsewhere (PD without gravity sags, an integral winds up to carry
the load), and :meth:`~twolink_ctl.analysis.Linearizer.rest_point` finds
that point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..scenario import Scenario
from ..validation import whole_number

__all__ = ["DEFAULT_TIMES", "REST_CONFIGURATION", "LinearizationPoint", "trajectory_point",
           "frozen_times", "resolve_times", "HeldReference"]

#: Number of frozen times ``t_k`` over the reference's horizon.
DEFAULT_TIMES = 50

#: The rest configuration of the margins and the Ki limit: arm horizontal,
#: where gravity's stiffness dG/dq vanishes [rad].
REST_CONFIGURATION = (0.0, 0.0)


def _pair(values):
    return tuple(float(v) for v in values)


def angles_text(q):
    """Two joint angles for a label, e.g. ``"(0.5, 0) rad"``."""
    return f"({q[0]:.4g}, {q[1]:.4g}) rad"


@dataclass(frozen=True)
class LinearizationPoint:
    """Where the diagram is linearised: the arm's state and the reference.

    Attributes
    ----------
    q, dq : tuple of 2 floats
        The arm's joint angles [rad] and rates [rad/s].
    ddq_d : tuple of 2 floats
        Desired acceleration [rad/s^2] (an input for laws with feed-forward).
    t : float or None
        Time on the reference [s], or None at rest.
    q_d, dq_d : tuple of 2 floats, optional
        The reference [rad, rad/s]; the arm's own ``q``, ``dq`` by default
        (zero tracking error).
    eps : tuple of 2 floats
        The integral of the error [rad s] (laws with integral action).
    """

    q: tuple
    dq: tuple = (0.0, 0.0)
    ddq_d: tuple = (0.0, 0.0)
    t: float | None = None
    q_d: tuple | None = None
    dq_d: tuple | None = None
    eps: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ("q", "dq", "ddq_d", "eps"):
            object.__setattr__(self, name, _pair(getattr(self, name)))
        object.__setattr__(self, "q_d", self.q if self.q_d is None else _pair(self.q_d))
        object.__setattr__(self, "dq_d", self.dq if self.dq_d is None else _pair(self.dq_d))

    @property
    def on_reference(self):
        """True if the arm is where the reference is (zero tracking error)."""
        return self.q == self.q_d and self.dq == self.dq_d

    @property
    def label(self):
        """A few words for tables, e.g. ``"rest at q = (0, 0) rad"``."""
        if self.t is not None:
            return f"t = {self.t:.4g} s, q_d = {angles_text(self.q_d)}"
        if np.allclose(self.q, self.q_d, rtol=0, atol=5e-5):
            return f"rest at q = {angles_text(self.q_d)}"
        return (f"rest at q = {angles_text(self.q)}, where q_d = {angles_text(self.q_d)} "
                "holds the arm")


def trajectory_point(scenario, t):
    """The desired state of `scenario`'s reference at time `t` [s]."""
    q_d, dq_d, ddq_d = scenario.trajectory.desired(float(t))
    return LinearizationPoint(q=q_d, dq=dq_d, ddq_d=ddq_d, t=float(t))


def frozen_times(scenario=None, count=DEFAULT_TIMES):
    """`count` evenly spaced times [s] over the reference's horizon.

    A periodic reference is sampled over one cycle ``[0, horizon)`` (its end
    is its start); any other over ``[0, horizon]``, its end included.  Each
    time is the 12-digit decimal nearest the even spacing, so that the
    35th of 50 over 2 s is 1.4 and not ``1.4000000000000001``.

    Examples
    --------
    >>> frozen_times(count=4).tolist()
    [0.0, 0.5, 1.0, 1.5]
    >>> frozen_times(count=50).tolist()[35]
    1.4
    """
    scenario = Scenario() if scenario is None else scenario
    count = whole_number("times", count, 1)
    trajectory = scenario.trajectory
    spaced = np.linspace(0.0, trajectory.horizon, count,
                         endpoint=trajectory.cycle_time is None and count > 1)
    return np.array([float(f"{t:.12g}") for t in spaced])


def resolve_times(scenario, times):
    """`times` as an array [s]: None or a count mean :func:`frozen_times`."""
    if times is None:
        return frozen_times(scenario)
    if np.isscalar(times) and not isinstance(times, str):
        return frozen_times(scenario, times)
    values = np.atleast_1d(np.asarray(times, dtype=float))
    if values.size == 0 or not np.all(np.isfinite(values)):
        raise ParameterError(f"times must be finite and not empty, got {times!r}",
                             field="times", value=times)
    return values


@dataclass(frozen=True)
class HeldReference:
    """The reference of a linearisation point, held: ``desired(t)`` is the same at every t.

    Given to the trajectory block as its ``params["trajectory"]``, it makes
    the diagram with its own trajectory block the frozen-time (or rest)
    diagram of the point, with no reference inputs to differentiate.

    Examples
    --------
    >>> HeldReference.of(LinearizationPoint(q=(0.5, 0.0))).desired(3.0)[0].tolist()
    [0.5, 0.0]
    """

    q_d: tuple
    dq_d: tuple = (0.0, 0.0)
    ddq_d: tuple = (0.0, 0.0)

    def __post_init__(self):
        # The block asks thousands of times per linearisation: the arrays once.
        values = tuple(np.array(v, dtype=float) for v in (self.q_d, self.dq_d, self.ddq_d))
        object.__setattr__(self, "_values", values)

    @classmethod
    def of(cls, point):
        return cls(point.q_d, point.dq_d, point.ddq_d)

    def desired(self, t):
        """``(q_d, dq_d, ddq_d)``, each ``(2,)`` for a scalar `t`, ``(2, N)`` for an array."""
        if np.ndim(t) == 0:
            return tuple(v.copy() for v in self._values)
        ones = np.ones(np.shape(t))
        return tuple(np.multiply.outer(v, ones) for v in self._values)
