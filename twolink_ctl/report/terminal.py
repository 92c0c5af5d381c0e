"""The terminal report of one law's analysis: a few tables and the verdict.

What ``python -m twolink_ctl.analyze`` prints, law by law.  Numbers, pole
lists and tables come from :mod:`twolink_ctl.report.text`, as in the
Markdown report.
"""

from __future__ import annotations

import math
import textwrap

from ..analysis.ki_limit import KI_LIMIT_METHOD
from .text import (disk_margin_text, format_number, format_poles, format_relative_difference,
                   gains_text, margin_range_table, margin_table, static_margin_note)

__all__ = ["terminal_report"]

def _indented(text, spaces=4):
    return "\n".join(" " * spaces + line for line in text.splitlines())


def _ki_lines(analysis):
    """The Ki limit, each way it was found, for a law with integral action."""
    rh, lin = analysis.ki_limit_routh_hurwitz, analysis.ki_limit_linearized
    textbook = analysis.textbook_polynomial() is not None
    if math.isfinite(rh):
        name = "Kp Kv" if textbook else "d k / c"
        first = (f"Routh-Hurwitz {name} = {format_number(rh)}; linearised diagram "
                 f"({KI_LIMIT_METHOD}) {format_number(lin, 10)} (relative difference "
                 f"{format_relative_difference((lin - rh) / rh)})")
    else:
        first = (f"linearised diagram ({KI_LIMIT_METHOD}) {format_number(lin, 10)} "
                 "(Routh-Hurwitz does not "
                 "apply: the rest dynamics are not one cubic per joint)")
    lines = [f"  Ki limit: {first}"]
    limit_name = "Kp Kv" if textbook else "the limit"
    for check in analysis.simulation_checks:
        lines.append(f"            simulation at Ki = {format_number(check.ki)} "
                     f"({format_number(check.factor)} x {limit_name}, "
                     f"{format_number(check.tf)} s): {check.verdict}, error growth "
                     f"x{format_number(check.growth, 3)}")
    return lines


def _range(along, figure):
    low, high = along.overall_range(figure)
    return f"{format_number(low)} to {format_number(high)}"


def terminal_report(analysis):
    """The terminal report of one :class:`~twolink_ctl.analysis.LawAnalysis`.

    Leads with the law and the gains it uses; then the poles at rest and
    along the reference, the margins at the torques (a table at the rest
    point, ranges along the reference, lower and upper gain margins named),
    the Ki limit for a law with integral action, and the verdict.
    """
    s, law = analysis.scenario, analysis.law
    along = analysis.trajectory
    ranges = analysis.margins_along_trajectory
    horizon = s.trajectory.horizon
    lines = [
        f"law {law.name} ({law.title}): {gains_text(law, s)}",
        f"  poles at rest [1/s]:  {format_poles(analysis.rest.poles[0])}",
        f"  along the reference ({along.times.size} frozen times over 0 to "
        f"{format_number(horizon)} s): worst real part {format_number(along.max_real_part)} "
        f"1/s at t = {format_number(along.points[along.worst_index].t)} s, smallest "
        f"damping ratio {format_number(along.min_damping)}",
        f"  margins at the torques, {analysis.margins.point.label} "
        "(loop-at-a-time, the other loop closed):",
        _indented(margin_table(analysis.margins, "terminal")),
        f"    {disk_margin_text(analysis.margins, short=True)}",
    ]
    for extra in analysis.margins_at:
        lines += [f"  margins at {extra.point.label}:",
                  _indented(margin_table(extra, "terminal")),
                  f"    {disk_margin_text(extra, short=True)}"]
    lines += [f"  margins along the reference (min to max over the {along.times.size} "
              "frozen times):",
              _indented(margin_range_table(ranges, "terminal")),
              f"    disk margin alpha {_range(ranges, 'disk_margin')}"]
    note = static_margin_note(ranges)
    if note:
        lines.append(_indented(textwrap.fill(note, 92)))
    if law.integral_action:
        lines += _ki_lines(analysis)
    lines.append(f"  verdict: {analysis.verdict}")
    return "\n".join(lines)
