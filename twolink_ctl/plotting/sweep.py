"""The figure of a parameter sweep: one metric against the swept parameter.

:func:`sweep_figure` draws a column of a :class:`~twolink_ctl.SweepResult`
(:func:`twolink_ctl.sweep`) against the first swept parameter that takes
more than one value; ``python -m twolink_ctl.sweep`` writes it as
``sweep.FORMAT``.  Each combination of the other swept parameters is a line
of its own, in the colours of :data:`~.style.PALETTE`; a diverged point is
marked with a cross, an unstable one with an open triangle, and the title
counts the points of each status.  The columns it can draw and their axis
labels are the command's :data:`~twolink_ctl.sweep_result.METRICS`.

Examples
--------
>>> import twolink_ctl as tc
>>> from twolink_ctl.plotting.sweep import sweep_figure
>>> short = tc.Scenario().replace(tf=1.0, samples=51)
>>> fig = sweep_figure(tc.sweep("pid", {"ki": [0, 500]}, short, n_jobs=1))
>>> fig.axes[0].get_xlabel()
'Ki [1/s$^{3}$]'
"""

from __future__ import annotations

import collections
import math
import re

import numpy as np

from ..sweep_result import DEFAULT_METRIC, METRICS
from ..parameters import label, parameter_table
from ..report.text import format_number
from .style import PALETTE, legend_outside, new_figure, scenario_note, styled

__all__ = ["sweep_figure"]


def _axis_label(name, law):
    entry = parameter_table(law).get(name)
    symbol = label(name, law=law)
    return f"{symbol} [{entry.unit}]" if entry is not None and entry.unit else symbol


def _typeset_powers(text):
    """``[1/s^3]`` as a figure shows units: the power raised (the terminal keeps ``^``)."""
    return re.sub(r"\^(\d+)", r"$^{\1}$", text)


@styled
def sweep_figure(result, metric=DEFAULT_METRIC):
    """`metric` against the first swept parameter; unstable and diverged points marked.

    The y axis is logarithmic where the values span two decades or more.
    For a Ki sweep of a law with integral action (Kp and Kv not swept), the
    Routh-Hurwitz limit ``Ki = Kp Kv`` of the exact-model loop is drawn as
    a vertical line.

    Parameters
    ----------
    result : SweepResult
        The sweep, of any number of parameters.  The x axis is the first
        one that takes more than one value (in its unit); each combination
        of the other ones that vary is a line of its own.
    metric : str
        A column of `result`, one of :data:`~twolink_ctl.sweep_result.METRICS`
        (whose label, with its unit, is the y axis): by default the steady
        error [rad], the largest ``|e|`` over the second half of each run.
        A point without it (a failed run) is a gap in its line.

    Returns
    -------
    matplotlib.figure.Figure
    """
    law = result.law
    x_name = next((n for n in result.parameters
                   if len(set(result.column(n).tolist())) > 1), result.parameters[0])
    others = [n for n in result.parameters
              if n != x_name and len(set(result.column(n).tolist())) > 1]
    groups = collections.defaultdict(list)
    for row in result.rows:
        groups[tuple(row[n] for n in others)].append(row)
    fig, (ax,) = new_figure(size=(8.0, 4.6))
    marked = ""
    for k, (key, rows) in enumerate(groups.items()):
        rows = sorted(rows, key=lambda row: row[x_name])
        x = np.array([row[x_name] for row in rows])
        y = np.array([row.get(metric, math.nan) for row in rows], dtype=float)
        legend = ", ".join(f"{label(n, law=law)} = {format_number(v)}"
                           for n, v in zip(others, key)) or None
        ax.plot(x, y, marker="o", label=legend, **PALETTE[k % len(PALETTE)])
        diverged = np.array([row["diverged"] for row in rows], dtype=bool)
        unstable = np.array([row["status"] == "unstable" for row in rows], dtype=bool)
        if diverged.any():
            ax.plot(x[diverged], y[diverged], linestyle="none", marker="X", markersize=9,
                    color="#c0392b",
                    label=None if "d" in marked else "diverged (value up to then)")
            marked += "d"
        if unstable.any():
            ax.plot(x[unstable], y[unstable], linestyle="none", marker="^", markersize=8,
                    markerfacecolor="none", color="#c0392b",
                    label=None if "u" in marked else "unstable (its error grows)")
            marked += "u"
    values = np.array([row.get(metric, math.nan) for row in result.rows], dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size and finite.min() > 0 and finite.max() >= 100 * finite.min():
        ax.set_yscale("log")
    if law.integral_action and x_name == "ki" and not {"kp", "kv"} & set(result.parameters):
        limit = result.scenario.kp * result.scenario.kv
        ax.axvline(limit, color="black", linestyle=":", linewidth=1.2,
                   label=f"Ki = Kp Kv = {format_number(limit)} (Routh-Hurwitz)")
    ax.set_xlabel(_typeset_powers(_axis_label(x_name, law)))
    counts = result.status_counts()
    # "Steady" only where every run settled: otherwise what was measured.
    settled = not set(counts) - {"ok"}
    ylabel = METRICS.get(metric, metric)
    ax.set_ylabel(_typeset_powers(ylabel if settled else ylabel.split(": ")[-1]))
    what = METRICS[metric].split(" [")[0]
    what = what.split(":")[0] if settled else what.split(": ")[-1]
    title = f"{what[0].upper() + what[1:]} against {label(x_name, law=law)}, " \
            f"law {law.name} ({law.title})"
    points = f"{len(result)} points: " + ", ".join(f"{n} {s}" for s, n in counts.items())
    note = scenario_note(result.scenario, law)
    ax.set_title("\n".join(filter(None, [title, note, points])))
    if ax.get_legend_handles_labels()[0]:
        legend_outside(ax, where="below")
    return fig
