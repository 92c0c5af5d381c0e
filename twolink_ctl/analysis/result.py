"""One law, everything: :class:`LawAnalysis`, :func:`analyze` and the JSON report.

:func:`analyze` runs every analysis of the package for one law on one
:class:`Linearizer`, so that the diagrams are built once and every
linearisation (frozen times, rest, margins, the Ki sweep and its limit)
reuses them through ``params``.  The facts the report's prose depends on
(do the poles move along the reference, is the rest loop the textbook one,
does the law have integral action) are properties here, computed for the
law analysed.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace

import numpy as np

from ..laws import Law
from ..report.text import format_number, format_poles
from ..scenario import Scenario
from ..signals import JOINTS
from .ki_limit import (KiSweep, ki_limit_linearized, ki_sweep, routh_hurwitz_limit,
                       simulation_check)
from .linearize import Linearizer, joint_loop
from .points import resolve_times
from .margins import (LoopMargins, MarginRange, json_number, loop_margins, loop_matches,
                      margins_along_trajectory, margins_of)
from .poles import (PoleAnalysis, RestDynamics, frozen_time_analysis, relative_difference,
                    rest_dynamics, sorted_poles)

__all__ = ["LawAnalysis", "analyze", "with_simulation_checks", "verdict_lines",
           "SWEEP_POINTS"]

#: Gains in the Ki sweep of :func:`analyze` (a smooth curve for the figure).
SWEEP_POINTS = 51


@dataclass(frozen=True, eq=False)
class LawAnalysis:
    """The full linearised analysis of one law (what ``twolink-analyze`` reports).

    Attributes
    ----------
    law : Law
    scenario : Scenario
    trajectory : PoleAnalysis
        Frozen-time poles at the ``t_k``.
    rest : PoleAnalysis
        Poles at the rest point at :data:`REST_CONFIGURATION`.
    margins : LoopMargins
        At the rest point.
    margins_along_trajectory : MarginRange
        At the ``t_k``.
    margins_at : tuple of LoopMargins
        At extra rest configurations the user asked for.
    ki_limit_routh_hurwitz : float or None
        Laws with integral action: the Routh-Hurwitz limit of the law's own
        rest dynamics (:func:`routh_hurwitz_limit`; NaN where they are not
        one cubic per joint).
    ki_limit_linearized : float or None
        Laws with integral action: the limit found on the linearised diagram.
    ki_sweep : KiSweep or None
        Laws with integral action.
    simulation_checks : tuple of SimulationCheck
        Laws with integral action, when asked for.
    rest_dynamics : RestDynamics or None
        The rest point read as ``M d'' + D d' + K d (+ K_I eps) = 0``.
    wall_time : float
        Seconds the analysis took.
    """

    law: Law
    scenario: Scenario
    trajectory: PoleAnalysis
    rest: PoleAnalysis
    margins: LoopMargins
    margins_along_trajectory: MarginRange
    margins_at: tuple = ()
    ki_limit_routh_hurwitz: float | None = None
    ki_limit_linearized: float | None = None
    ki_sweep: KiSweep | None = None
    simulation_checks: tuple = ()
    rest_dynamics: RestDynamics | None = None
    wall_time: float = 0.0

    @property
    def stable(self):
        """Every frozen-time linearisation and the rest point are stable."""
        return self.trajectory.stable and self.rest.stable

    @property
    def verdict(self):
        """One line: the law, stable or not, the worst pole, the Ki condition."""
        return verdict_lines(self)[0]

    @property
    def verdict_details(self):
        """The evidence for :attr:`verdict`, in a sentence."""
        return verdict_lines(self)[1]

    @property
    def ki_limit(self):
        """The Ki limit the report leads with: Routh-Hurwitz where it applies, else linearised."""
        if self.ki_limit_routh_hurwitz is not None and math.isfinite(self.ki_limit_routh_hurwitz):
            return self.ki_limit_routh_hurwitz
        return self.ki_limit_linearized

    @property
    def exact_model(self):
        """True if the controller's model of the arm is the arm."""
        s = self.scenario
        return s.model is None or s.model == s.arm

    def textbook_polynomial(self):
        """The per-joint polynomial of the rest point, where the law has one.

        Returns ``(coefficients, gains)`` with ``gains`` the names the
        coefficients are (``("Kv", "Kp")`` or ``("Kv", "Kp", "Ki")``) when the
        law scales its damping, stiffness (and integral) by the inertia with
        exactly the scenario's gains, as the computed-torque family does;
        None otherwise.
        """
        if self.rest_dynamics is None:
            return None
        reading = self.rest_dynamics.per_unit_inertia()
        if reading is None:
            return None
        s = self.scenario
        gains = (s.kv, s.kp) + ((s.ki,) if self.law.integral_action else ())
        found = [value for value in reading if value is not None]
        if len(found) != len(gains) or not np.allclose(found, gains, rtol=1e-6, atol=1e-9):
            return None
        if len(self.rest.poles[0]) != JOINTS * len(gains):  # states the textbook does not have
            return None
        names = ("Kv", "Kp", "Ki")[:len(gains)]
        return np.array((1.0,) + gains), names

    def textbook_agreement(self):
        """How closely the rest poles are the textbook polynomial's: ``(polynomial, poles)``.

        The largest relative difference of the coefficients of the
        linearisation's characteristic polynomial from the textbook
        polynomial's (one per joint), and of each pole from the nearest
        textbook root.  None where :meth:`textbook_polynomial` is None.
        """
        textbook = self.textbook_polynomial()
        if textbook is None:
            return None
        roots = np.tile(np.roots(textbook[0]), JOINTS)
        poles = self.rest.poles[0]
        polynomial = relative_difference(np.poly(poles), np.poly(roots))
        nearest = max(float(np.min(np.abs(p - roots)) / max(abs(p), 1e-300)) for p in poles)
        return polynomial, nearest

    def rest_loop_is_textbook(self):
        """True if each joint's loop at rest is the textbook loop.

        ``(Kv s + Kp)/s^2``, or ``(Kv s^2 + Kp s + Ki)/s^3`` with integral action.

        It is, with exact computed torque, where gravity's stiffness vanishes
        (the arm horizontal).
        """
        s = self.scenario
        if self.law.integral_action:
            numerator, denominator = [s.kv, s.kp, s.ki], [1.0, 0.0, 0.0, 0.0]
        else:
            numerator, denominator = [s.kv, s.kp], [1.0, 0.0, 0.0]
        return all(loop_matches(loop, numerator, denominator)
                   for loop in _joint_loops(self.margins))

    def to_json_dict(self):
        """The machine-readable report; no bare Infinity or NaN anywhere."""
        data = {
            "law": self.law.name,
            "gains": {"kp": self.scenario.kp, "kv": self.scenario.kv,
                      "ki": self.scenario.ki},
            "times": [float(t) for t in self.trajectory.times],
            "poles": [[[json_number(p.real), json_number(p.imag)] for p in poles]
                      for poles in self.trajectory.poles],
            "max_real_part": json_number(self.trajectory.max_real_part),
            "min_damping": json_number(self.trajectory.min_damping),
            "stable": bool(self.trajectory.stable),
            "margins": self.margins.to_json_dict(),
            "margins_along_trajectory": self.margins_along_trajectory.to_json_dict(),
        }
        if self.law.integral_action:
            data["ki_limit_routh_hurwitz"] = json_number(self.ki_limit_routh_hurwitz)
            data["ki_limit_linearized"] = json_number(self.ki_limit_linearized)
        if self.margins_at:
            data["margins_at"] = [{"q": list(m.point.q_d), **m.to_json_dict()}
                                  for m in self.margins_at]
        return data

    def to_markdown(self, figures=()):
        """The report as Markdown (:func:`twolink_ctl.report.markdown_report`).

        `figures` are file names (relative to the report) shown at the end.
        """
        from ..report.markdown import markdown_report  # the report reads this module

        return markdown_report(self, figures=figures)


def _joint_loops(margins):
    return [joint_loop(margins.loop, j) for j in range(JOINTS)]



def analyze(law, scenario=None, times=None, at=(), simulation=False, simulation_tf=10.0):
    """Run every analysis of this package for one law.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
    times : array_like or int, optional
        Frozen times, or their number over the reference's horizon (default 50).
    at : sequence of (q1, q2)
        Extra rest configurations [rad] for the loop margins.
    simulation : bool
        For a law with integral action: also run :func:`simulation_check`
        (two short runs of that law).
    simulation_tf : float
        Horizon of those runs [s].

    Returns
    -------
    LawAnalysis
    """
    start = _time.perf_counter()
    linearizer = Linearizer(law, scenario)
    law, scenario = linearizer.law, linearizer.scenario
    times = resolve_times(scenario, times)
    point = linearizer.rest_point()
    rest_A = linearizer.state_matrix(point)
    rest = PoleAnalysis(law, (point,), [sorted_poles(np.linalg.eigvals(rest_A))])
    extra = _integral_action(linearizer) if law.integral_action else {}
    result = LawAnalysis(
        law=law, scenario=scenario,
        trajectory=frozen_time_analysis(linearizer, times=times),
        rest=rest,
        margins=margins_of(linearizer.loop_at(point), point),
        margins_along_trajectory=margins_along_trajectory(linearizer, times=times),
        margins_at=tuple(loop_margins(linearizer, at=q) for q in at),
        rest_dynamics=rest_dynamics(rest_A, linearizer.state_labels, point, scenario.arm),
        **extra)
    object.__setattr__(result, "wall_time", _time.perf_counter() - start)
    return with_simulation_checks(result, simulation_tf) if simulation else result


def with_simulation_checks(analysis, tf=10.0):
    """`analysis` with the third way to its Ki limit: :func:`simulation_check`.

    Two runs of its law, just below and just above its limit, over `tf`
    [s]; their time is added to :attr:`LawAnalysis.wall_time`.  A law
    without integral action, or without a finite limit, has no check:
    `analysis` is returned as it is.  Apart, so that the runs can be made
    beside the analysis' other work (the command line does, in a worker of
    its own).
    """
    limit = analysis.ki_limit
    if not analysis.law.integral_action or limit is None or not math.isfinite(limit):
        return analysis
    start = _time.perf_counter()
    checks = tuple(simulation_check(analysis.scenario, limit, tf=tf, law=analysis.law))
    return replace(analysis, simulation_checks=checks,
                   wall_time=analysis.wall_time + _time.perf_counter() - start)


def _integral_action(linearizer):
    """The Ki limit two ways on the linearisation, for the law of `linearizer`."""
    scenario = linearizer.scenario
    rh = routh_hurwitz_limit(linearizer)
    # The sweep (for the figure) spans twice the limit expected; its sign
    # change brackets the limit found on the linearisation.
    expected = rh if math.isfinite(rh) else scenario.kp * scenario.kv
    top = 2 * max(expected, scenario.ki)
    sweep = ki_sweep(law=linearizer, ki_values=np.linspace(0.0, top, SWEEP_POINTS))
    linearized = ki_limit_linearized(law=linearizer, bracket=sweep.stability_bracket())
    return {"ki_limit_routh_hurwitz": rh, "ki_limit_linearized": linearized,
            "ki_sweep": sweep}


def verdict_lines(analysis):
    """``(headline, details)``: one short line, and the evidence in a sentence."""
    law, rest, along = analysis.law.name, analysis.rest, analysis.trajectory
    condition = ""
    if analysis.law.integral_action and analysis.ki_limit is not None \
            and math.isfinite(analysis.ki_limit):
        limit = analysis.ki_limit
        which = "Kp Kv" if analysis.textbook_polynomial() is not None else "the limit"
        sign = "<" if analysis.scenario.ki < limit else ">="
        condition = f"; Ki = {format_number(analysis.scenario.ki)} {sign} {which} = " \
                    f"{format_number(limit)}"
    if analysis.stable:
        headline = (f"law {law}: stable (worst real part {format_number(along.max_real_part)} "
                    f"1/s, smallest damping ratio {format_number(along.min_damping)}"
                    f"{condition})")
        details = (f"The linearisation at rest and all {along.times.size} frozen-time "
                   "linearisations along the reference have every pole in the open "
                   "left half-plane.")
        return headline, details
    word = "UNSTABLE" if "unstable" in (rest.verdict, along.verdict) else "MARGINALLY STABLE"
    where = []
    rest_bad = rest.offending_poles()
    if rest_bad:
        on_axis = " on the imaginary axis" if rest.verdict == "marginally stable" else ""
        where.append(f"at rest, poles{on_axis} {format_poles(rest_bad[0][1])}")
    along_bad = along.offending_poles()
    if along_bad:
        k = along.worst_index
        poles = along.poles[k]
        where.append(f"along the reference at {len(along_bad)} of {along.times.size} "
                     f"times (worst t = {format_number(along.points[k].t)} s: poles "
                     f"{format_poles(poles[poles.real >= -along.axis_tolerance])})")
    headline = f"law {law}: {word} ({'; '.join(where)}{condition})"
    details = ("A pole with a real part >= 0 (within the linearisation's accuracy) "
               "is listed above; an unstable gain set is a result of the analysis, "
               "not an error.")
    return headline, details
