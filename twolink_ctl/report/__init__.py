"""The text of the analysis reports: numbers, pole lists, tables, prose.

=================  ==========================================================
module             job
=================  ==========================================================
``text``           :func:`format_number`, :func:`format_poles`,
                   :func:`table` and :func:`margin_table` in a terminal and a
                   Markdown flavour: the one place that formats a figure
``terminal``       :func:`terminal_report`, what ``twolink-analyze`` prints
``markdown``       :func:`markdown_report`, ``LAW_analysis.md``, its prose
                   chosen by what holds for the law analysed
=================  ==========================================================

Examples
--------
>>> from twolink_ctl import analysis, report
>>> print(report.terminal_report(analysis.analyze("ct", times=4)).splitlines()[0])
law ct (computed torque): Kp = 100, Kv = 20
"""

from __future__ import annotations

from .text import (FLAVOURS, disk_margin_text, format_matrix, format_number, format_poles,
                   format_fixed, format_range, format_relative_difference, format_scientific, scenario_text, static_margin_note,
                   gain_margin_range_text, gain_margin_text, gains_text, margin_range_table,
                   margin_table, pole_groups, pole_text, table)
from .terminal import terminal_report
from .markdown import FIGURE_CAPTIONS, markdown_report

__all__ = ["FLAVOURS", "FIGURE_CAPTIONS", "format_number", "format_scientific", "format_fixed", "format_range",
           "format_relative_difference", "format_poles",
           "format_matrix",
           "pole_groups", "pole_text", "gain_margin_text", "gain_margin_range_text",
           "table", "margin_table", "margin_range_table", "disk_margin_text", "gains_text",
           "scenario_text", "static_margin_note",
           "terminal_report", "markdown_report"]
