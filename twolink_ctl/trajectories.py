r"""Reference trajectories as plug-ins: the protocol, three kinds, a registry.

A trajectory is a frozen dataclass that gives the desired joint motion:

=================  ===========================================================
member             meaning
=================  ===========================================================
``kind``           class attribute: its name in the registry and model files
``desired(t)``     ``(q_d, dq_d, ddq_d)`` [rad, rad/s, rad/s^2] at time(s)
                   `t` [s]: each ``(2,)`` for a scalar, ``(2, N)`` for an array
``cycle_time``     time after which it repeats [s], or ``None``
``horizon``        the stretch of time that characterises it [s]: one cycle
                   of a periodic one, the move of a point-to-point one; the
                   analysis along a trajectory covers ``[0, horizon]``
``description``    one line for titles and reports
``to_dict()``      its model-file table, ``kind`` included
``for_arm(arm)``   optional: a copy bound to the arm's link lengths, for a
                   trajectory defined in the tool's workspace
``desired_entries  optional: ``desired(t)`` at one float time as six floats,
(t)``              the same values; the simulation calls it at every step
=================  ===========================================================

The kinds here:

=============  =========================================================  ==================
kind           desired motion                                             model-file keys
=============  =========================================================  ==================
``sinusoid``   ``q_d = (A1 sin(pi t/P), A2 cos(pi t/P))``, Example 3.4-1  amplitude, period
``quintic``    rest-to-rest move from `start` to `end` in `duration`,     start, end, duration
               then holding `end`
``circle``     the tool runs round a circle in the plane, by closed-form  center, radius,
               inverse kinematics                                         period, elbow
=============  =========================================================  ==================

A kind of one's own is a dataclass with these members, registered with
:func:`register_trajectory`; model files then accept
``[trajectory] kind = "..."`` with its fields as keys.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .validation import bounded_number, finite_vector, positive_number, suggest

__all__ = ["Sinusoid", "Quintic", "Circle", "TRAJECTORIES",
           "reference_entries",
           "register_trajectory", "trajectory_from_dict", "file_keys",
           "is_trajectory"]

#: Accepted joint angles of a reference [rad], and times [s]: wide enough for
#: any study, narrow enough that the signals stay far from overflow.
ANGLE_RANGE = (-1e4, 1e4)
TIME_RANGE = (1e-3, 1e5)


def _angles(field, value):
    pair = finite_vector(field, value, 2)
    return tuple(bounded_number(f"{field}[{i}]", v, *ANGLE_RANGE, "rad")
                 for i, v in enumerate(pair))


def _duration(field, value):
    return bounded_number(field, value, *TIME_RANGE, "s")


#: The members every trajectory has (see the module docstring).
PROTOCOL = ("kind", "desired", "cycle_time", "horizon", "description", "to_dict")


@dataclass(frozen=True)
class Sinusoid:
    """Lewis Example 3.4-1's reference, the default.

    ``q_d[0](t) = A1 sin(pi t/P)``, ``q_d[1](t) = A2 cos(pi t/P)``.

    Parameters
    ----------
    amplitude : tuple of 2 floats
        ``(A1, A2)`` [rad]; any finite value (zero gives a constant reference).
    period : float
        ``P`` [s], > 0, as the original MATLAB solution names it: the angular
        frequency is ``pi / P`` [rad/s], so the signals repeat every ``2 P``
        seconds (:attr:`cycle_time`).

    Examples
    --------
    >>> q_d, dq_d, ddq_d = Sinusoid().desired(0.0)
    >>> q_d.tolist()
    [0.0, 0.1]
    >>> Sinusoid().cycle_time
    2.0
    """

    kind = "sinusoid"
    amplitude: tuple = (0.1, 0.1)
    period: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _angles("trajectory.amplitude", self.amplitude))
        object.__setattr__(self, "period", _duration("trajectory.period", self.period))

    @property
    def frequency(self):
        """Angular frequency ``pi / P`` [rad/s]."""
        return math.pi / self.period

    @property
    def cycle_time(self):
        """Time after which the reference repeats, ``2 P`` [s]."""
        return 2.0 * self.period

    @property
    def horizon(self):
        """One cycle, ``2 P`` [s]."""
        return self.cycle_time

    @property
    def description(self):
        a1, a2 = self.amplitude
        return f"sinusoid, amplitudes {a1:g}, {a2:g} rad, P = {self.period:g} s"

    def desired(self, t):
        """Return ``(q_d, dq_d, ddq_d)`` [rad, rad/s, rad/s^2] at time(s) `t` [s]."""
        # One time (the simulation's hot path): math, a tenth of NumPy's cost.
        one = isinstance(t, float)
        q1, q2, v1, v2, a1, a2 = self._entries(t if one else np.asarray(t, dtype=float),
                                               math if one else np)
        return np.array([q1, q2]), np.array([v1, v2]), np.array([a1, a2])

    def desired_entries(self, t):
        """``desired(t)`` at one time as six floats ``(q_d, dq_d, ddq_d)``,
        the same bits, without building arrays (the simulation's hot path)."""
        return self._entries(t, math)

    def _entries(self, t, trig):
        """The six entries at `t`: floats with ``trig = math``, arrays with numpy."""
        w = self.frequency
        a1, a2 = self.amplitude
        s, c = trig.sin(w * t), trig.cos(w * t)
        q1, q2, curvature = a1 * s, a2 * c, -w**2
        return q1, q2, a1 * w * c, -a2 * w * s, curvature * q1, curvature * q2

    def to_dict(self):
        return {"kind": self.kind, "amplitude": list(self.amplitude),
                "period": self.period}


@dataclass(frozen=True)
class Quintic:
    """A rest-to-rest move in joint space, then holding the end.

    ``q_d = start + (end - start) s(t/T)`` with the quintic
    ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` on ``0 <= u <= 1``: velocity and
    acceleration are zero at both ends.  After ``T`` the reference holds
    `end`.

    Parameters
    ----------
    start, end : tuple of 2 floats
        Joint angles [rad] at ``t = 0`` and ``t = duration``.
    duration : float
        ``T`` [s], > 0.

    Examples
    --------
    >>> move = Quintic(start=(0.0, 0.0), end=(1.0, -0.5), duration=2.0)
    >>> q_d, dq_d, ddq_d = move.desired(2.0)
    >>> q_d.tolist(), bool(abs(dq_d).max() == abs(ddq_d).max() == 0.0)
    ([1.0, -0.5], True)
    """

    kind = "quintic"
    start: tuple = (0.0, 0.0)
    end: tuple = (0.5, -0.5)
    duration: float = 2.0

    def __post_init__(self):
        object.__setattr__(self, "start", _angles("trajectory.start", self.start))
        object.__setattr__(self, "end", _angles("trajectory.end", self.end))
        object.__setattr__(self, "duration", _duration("trajectory.duration", self.duration))

    cycle_time = None

    @property
    def horizon(self):
        """The move, ``duration`` [s]."""
        return self.duration

    @property
    def description(self):
        start = ", ".join(f"{v:g}" for v in self.start)
        end = ", ".join(f"{v:g}" for v in self.end)
        return f"quintic move ({start}) to ({end}) rad in {self.duration:g} s"

    def desired(self, t):
        """Return ``(q_d, dq_d, ddq_d)`` [rad, rad/s, rad/s^2] at time(s) `t` [s]."""
        T = self.duration
        u = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
        shape = u**3 * (10 - 15 * u + 6 * u**2)
        rate = 30 * u**2 * (1 - u)**2 / T
        curvature = 60 * u * (1 - u) * (1 - 2 * u) / T**2
        start, span = np.array(self.start), np.subtract(self.end, self.start)
        q_d = start[:, None] + span[:, None] * np.atleast_1d(shape)
        dq_d = span[:, None] * np.atleast_1d(rate)
        ddq_d = span[:, None] * np.atleast_1d(curvature)
        if np.ndim(u) == 0:
            return q_d[:, 0], dq_d[:, 0], ddq_d[:, 0]
        return q_d, dq_d, ddq_d

    def to_dict(self):
        return {"kind": self.kind, "start": list(self.start), "end": list(self.end),
                "duration": self.duration}


@dataclass(frozen=True)
class Circle:
    """The tool runs round a circle in the plane of the arm.

    The tool position is ``center + radius (cos w t, sin w t)`` with
    ``w = 2 pi / period``; the joint angles come from closed-form inverse
    kinematics, ``dq_d = J^-1 dp/dt`` and ``ddq_d = J^-1 (d2p/dt2 - dJ/dt
    dq_d)`` from the Jacobian, not from finite differences.

    Parameters
    ----------
    center : tuple of 2 floats
        Centre ``(x, y)`` [m] in the base frame.
    radius : float
        [m], > 0.
    period : float
        Time for one turn [s], > 0.
    elbow : {"up", "down"}
        Which of the two arm poses reaches each point: ``"up"`` keeps the
        elbow on the left of the line from base to tool (``q[1] < 0``),
        ``"down"`` on the right (``q[1] > 0``).
    a1, a2 : float
        The arm's link lengths [m]; a scenario binds them to its real arm
        (:meth:`for_arm`), so model files do not give them.

    Raises
    ------
    ParameterError
        If a point of the circle is out of the arm's reach (distance from
        the base at least ``a1 + a2``, or at most ``|a1 - a2|``, where the
        arm is stretched or folded and the inverse kinematics is singular).

    Examples
    --------
    >>> circle = Circle(center=(1.2, 0.3), radius=0.2, period=4.0)
    >>> import twolink_ctl as tc
    >>> q_d = circle.desired(0.0)[0]
    >>> tc.tool_position(q_d, tc.ArmParams()).round(12).tolist()
    [1.4, 0.3]
    """

    kind = "circle"
    center: tuple = (1.2, 0.3)
    radius: float = 0.2
    period: float = 4.0
    elbow: str = "up"
    a1: float = 1.0
    a2: float = 1.0

    #: Fields taken from the arm, not from the model file.
    arm_fields = ("a1", "a2")

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("center", finite_vector("trajectory.center", self.center, 2))
        set_("radius", positive_number("trajectory.radius", self.radius))
        set_("period", _duration("trajectory.period", self.period))
        set_("a1", positive_number("trajectory.a1", self.a1))
        set_("a2", positive_number("trajectory.a2", self.a2))
        if self.elbow not in ("up", "down"):
            raise ParameterError(
                f"trajectory.elbow must be 'up' or 'down', got {self.elbow!r}"
                f"{suggest(str(self.elbow), ('up', 'down'))}",
                field="trajectory.elbow", value=self.elbow, allowed="up, down")
        distance = math.hypot(*self.center)
        nearest, farthest = abs(distance - self.radius), distance + self.radius
        reach, fold = self.a1 + self.a2, abs(self.a1 - self.a2)
        if farthest >= reach:
            raise ParameterError(
                f"the circle reaches {farthest:.6g} m from the base, beyond the arm's "
                f"reach a1 + a2 = {reach:g} m", field="trajectory.radius",
                value=self.radius, allowed=f"every point closer than a1 + a2 = {reach:g} m")
        if nearest <= fold:
            raise ParameterError(
                f"the circle comes within {nearest:.6g} m of the base, where the arm "
                f"folds (|a1 - a2| = {fold:g} m)", field="trajectory.radius",
                value=self.radius,
                allowed=f"every point farther than |a1 - a2| = {fold:g} m "
                        f"and closer than a1 + a2 = {reach:g} m")

    def for_arm(self, arm):
        """This circle for an arm with link lengths ``arm.a1``, ``arm.a2``."""
        return dataclasses.replace(self, a1=arm.a1, a2=arm.a2)

    @property
    def cycle_time(self):
        return self.period

    @property
    def horizon(self):
        """One turn [s]."""
        return self.period

    @property
    def description(self):
        x, y = self.center
        return (f"circle of radius {self.radius:g} m round ({x:g}, {y:g}) m, "
                f"{self.period:g} s a turn, elbow {self.elbow}")

    def desired(self, t):
        """Return ``(q_d, dq_d, ddq_d)`` [rad, rad/s, rad/s^2] at time(s) `t` [s]."""
        a1, a2 = self.a1, self.a2
        w = 2 * math.pi / self.period
        wt = w * np.asarray(t, dtype=float)
        cos_wt, sin_wt = np.cos(wt), np.sin(wt)
        x = self.center[0] + self.radius * cos_wt
        y = self.center[1] + self.radius * sin_wt
        dx, dy = -self.radius * w * sin_wt, self.radius * w * cos_wt
        ddx, ddy = -w**2 * (x - self.center[0]), -w**2 * (y - self.center[1])
        cos_q2 = (x * x + y * y - a1 * a1 - a2 * a2) / (2 * a1 * a2)
        sign = -1.0 if self.elbow == "up" else 1.0
        q2 = sign * np.arccos(np.clip(cos_q2, -1.0, 1.0))
        s2, c2 = np.sin(q2), np.cos(q2)
        q1 = np.arctan2(y, x) - np.arctan2(a2 * s2, a1 + a2 * c2)
        s1, c1 = np.sin(q1), np.cos(q1)
        s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
        # J = [[-a1 s1 - a2 s12, -a2 s12], [a1 c1 + a2 c12, a2 c12]],
        # det J = a1 a2 sin q2 (nonzero inside the reachable annulus).
        det = a1 * a2 * s2

        def solve(bx, by):
            return ((a2 * c12 * bx + a2 * s12 * by) / det,
                    (-(a1 * c1 + a2 * c12) * bx - (a1 * s1 + a2 * s12) * by) / det)

        dq1, dq2 = solve(dx, dy)
        dq12 = dq1 + dq2
        # d2p/dt2 = J ddq + dJ/dt dq, and -dJ/dt dq is the centripetal term:
        ddq1, ddq2 = solve(ddx + a1 * c1 * dq1**2 + a2 * c12 * dq12**2,
                           ddy + a1 * s1 * dq1**2 + a2 * s12 * dq12**2)
        return (np.array([q1, q2]), np.array([dq1, dq2]), np.array([ddq1, ddq2]))

    def to_dict(self):
        return {"kind": self.kind, "center": list(self.center), "radius": self.radius,
                "period": self.period, "elbow": self.elbow}


TRAJECTORIES = {cls.kind: cls for cls in (Sinusoid, Quintic, Circle)}


def reference_entries(trajectory):
    """``t -> (q_d1, q_d2, dq_d1, dq_d2, ddq_d1, ddq_d2)`` of `trajectory`, as floats.

    Its ``desired_entries`` where it has one of its own, else its
    ``desired`` turned into floats.  A subclass that changes ``desired``
    and not ``desired_entries`` gets its ``desired``: an inherited
    ``desired_entries`` would compute the parent's reference.
    """
    def owner(name):
        return next((k for k in type(trajectory).__mro__ if name in vars(k)), None)

    entries, desired = owner("desired_entries"), owner("desired")
    if entries is not None and (desired is None or issubclass(entries, desired)):
        return trajectory.desired_entries
    return lambda t: np.concatenate(trajectory.desired(t)).tolist()


def is_trajectory(value):
    """Whether `value` has every member of the trajectory protocol."""
    return all(hasattr(value, name) for name in PROTOCOL)


def register_trajectory(cls, replace=False):
    """Add a trajectory class to :data:`TRAJECTORIES` under ``cls.kind``; return it.

    Usable as a class decorator.
    """
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not kind:
        raise ParameterError("a trajectory class needs a class attribute kind = '...'",
                             field="trajectory.kind", value=kind)
    missing = [name for name in PROTOCOL if not hasattr(cls, name)
               and name not in {f.name for f in dataclasses.fields(cls)}]
    if missing:
        raise ParameterError(f"trajectory {kind!r} lacks {', '.join(missing)}",
                             field="trajectory", value=cls)
    if kind in TRAJECTORIES and not replace and TRAJECTORIES[kind] is not cls:
        raise ParameterError(f"a trajectory kind {kind!r} is already registered "
                             "(pass replace=True to replace it)",
                             field="trajectory.kind", value=kind)
    TRAJECTORIES[kind] = cls
    return cls


def file_keys(cls):
    """The model-file keys of a trajectory class (``kind`` plus its fields)."""
    arm_fields = getattr(cls, "arm_fields", ())
    return ("kind",) + tuple(f.name for f in dataclasses.fields(cls)
                             if f.name not in arm_fields)


def trajectory_class(kind):
    """The registered class of `kind`, or a ParameterError with a suggestion."""
    if not isinstance(kind, str) or kind not in TRAJECTORIES:
        raise ParameterError(
            f"unknown trajectory kind {kind!r}{suggest(str(kind), TRAJECTORIES)}",
            field="trajectory.kind", value=kind, allowed=", ".join(TRAJECTORIES))
    return TRAJECTORIES[kind]


def trajectory_from_dict(table):
    """Build a trajectory from its model-file table (``kind`` defaults to sinusoid)."""
    table = dict(table)
    cls = trajectory_class(table.pop("kind", "sinusoid"))
    return cls(**table)
