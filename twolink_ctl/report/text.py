"""Numbers, pole lists and tables, rendered one way for the terminal, Markdown and the docs.

Every figure the analysis reports print goes through :func:`format_number`
(four significant digits unless a caller asks for more, ``inf``, ``none``
for a missing one); every pole list through :func:`format_poles`; every
table through :func:`table`, in one of two flavours:

``"terminal"``
    columns padded to their widest cell, the first left-aligned, the
    others right-aligned, four spaces apart;
``"markdown"``
    a pipe table, the first column left-aligned, the others right-aligned.

:func:`margin_table` is the table of loop margins that the terminal
report, the Markdown report and the docs share.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FLAVOURS", "format_number", "format_scientific", "format_fixed", "format_range",
           "format_relative_difference", "format_poles", "format_matrix", "gains_text",
           "pole_groups", "pole_text", "gain_margin_text", "gain_margin_range_text", "table",
           "margin_table", "margin_range_table", "static_margin_note", "scenario_text", "disk_margin_text"]

#: The flavours of :func:`table`.
FLAVOURS = ("terminal", "markdown")

# Columns of a terminal table are this many spaces apart.
_GAP = 4


def format_number(value, digits=4):
    """A figure for a table: 4 significant digits, "inf", or "none" for NaN.

    Examples
    --------
    >>> format_number(76.34541525), format_number(float("inf")), format_number(float("nan"))
    ('76.35', 'inf', 'none')
    >>> format_number(1999.9999995, 10)
    '2000'
    """
    value = float(value)
    if math.isnan(value):
        return "none"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}g}"


def format_scientific(value, digits=3):
    """A figure in one format for a whole column: `digits` significant digits, scientific.

    For a column whose entries span decades (tracking errors from 1e-11 to
    1e-2 rad), so that every row reads the same way.

    Examples
    --------
    >>> [format_scientific(v) for v in (1.856e-11, 0.0004467, 0.013)]
    ['1.86e-11', '4.47e-04', '1.30e-02']
    >>> format_scientific(float("inf")), format_scientific(float("nan"))
    ('inf', 'none')
    """
    value = float(value)
    if not math.isfinite(value):
        return format_number(value)
    return f"{value:.{digits - 1}e}"


def format_fixed(value, decimals=1):
    """A figure with a fixed number of decimals, for a column of one unit (torques [N m]).

    Examples
    --------
    >>> [format_fixed(v) for v in (35.14, 12.3, 1222.0)]
    ['35.1', '12.3', '1222.0']
    >>> format_fixed(2.5e9)   # past a million, what fits a column: scientific
    '2.50e+09'
    """
    value = float(value)
    if not math.isfinite(value):
        return format_number(value)
    return f"{value:.{decimals}f}" if abs(value) < 1e6 else format_scientific(value)


def format_range(low, high, decimals=2):
    """A range for prose or a table cell: ``"−0.48 to 0.40"``.

    Both ends with the same number of decimals and a true minus sign
    (U+2212), never a hyphen that reads as a dash between the two ends.

    Examples
    --------
    >>> format_range(-0.482, 0.404)
    '−0.48 to 0.40'
    >>> format_range(1.2, 3.456, 1)
    '1.2 to 3.5'
    """
    def end(value):
        value = float(value)
        if not math.isfinite(value):
            return format_number(value).replace("-", "\u2212")
        return f"{value:.{decimals}f}".replace("-", "\u2212")

    return f"{end(low)} to {end(high)}"


def format_relative_difference(value):
    """A relative difference at round-off level as the power of ten it stays below.

    Two computations of one number that agree to round-off differ in the
    digits round-off decides (6.4e-12 one way, 6.6e-12 another): what they
    share is the bound.  Above 1e-6 the difference is shown to 2 digits.

    Examples
    --------
    >>> format_relative_difference(6.4e-12), format_relative_difference(6.6e-12)
    ('below 1e-11', 'below 1e-11')
    >>> format_relative_difference(0.0), format_relative_difference(0.0123)
    ('0', '0.012')
    """
    value = abs(float(value))
    if math.isnan(value):
        return "none"
    if value == 0:
        return "0"
    if value >= 1e-6:
        return format_number(value, 2)
    return f"below 1e{math.floor(math.log10(value)) + 1:d}"


# Poles are shown to the accuracy a double pole has after linearisation
# (about 1e-5 relative): closer than this, two poles are one repeated pole.
_DISPLAY_TOLERANCE = 1e-4


def pole_groups(poles):
    """Distinct poles as ``[(pole with Im >= 0, multiplicity), ...]``.

    Poles closer than :data:`_DISPLAY_TOLERANCE` (relative) count as one
    repeated pole, and a conjugate pair as one entry; the multiplicity of a
    pair is the number of pairs.  A real double pole split by round-off into
    ``-10 ± 2e-5j`` is shown as ``-10`` twice.
    """
    poles = np.asarray(poles, dtype=complex)
    if not poles.size:
        return []
    tol = _DISPLAY_TOLERANCE * max(1.0, float(np.abs(poles).max()))
    groups = []                      # [representative (Im >= 0), count of poles]
    for p in sorted(poles, key=lambda z: (z.real, abs(z.imag))):
        folded = complex(p.real, abs(p.imag))
        for group in groups:
            if abs(group[0] - folded) < tol:
                group[1] += 1
                break
        else:
            groups.append([folded, 1])
    out = []
    for p, count in groups:
        if p.imag < tol:
            out.append((complex(p.real, 0.0), count))
        else:
            out.append((p, count // 2 or 1))
    return out


def pole_text(pole, digits=4):
    """One pole (or a pair, given the one with ``Im >= 0``) as ``a`` or ``a ± bj``."""
    if pole.imag == 0:
        return format_number(pole.real, digits)
    return f"{format_number(pole.real, digits)} ± {format_number(abs(pole.imag), digits)}j"


def format_poles(poles, digits=4):
    """Poles as text, conjugate pairs as ``a ± bj``, repeated ones counted.

    Examples
    --------
    >>> format_poles([-10, -10 + 2e-5j, -10 - 2e-5j, -10, -1 + 2j, -1 - 2j])
    '-10 (×4), -1 ± 2j'
    """
    parts = []
    for p, count in pole_groups(poles):
        parts.append(pole_text(p, digits) + (f" (×{count})" if count > 1 else ""))
    return ", ".join(parts)


def format_matrix(matrix, digits=4, noise=1e-9):
    """A small matrix as ``[[a, b], [c, d]]``; entries below `noise` of the largest are 0.

    Examples
    --------
    >>> format_matrix([[100.0, 3e-12], [-2e-12, 100.0]])
    '[[100, 0], [0, 100]]'
    """
    m = np.atleast_2d(np.asarray(matrix, dtype=float))
    scale = float(np.abs(m).max()) if m.size else 0.0
    m = np.where(np.abs(m) <= noise * scale, 0.0, m)
    return "[" + ", ".join("[" + ", ".join(format_number(v, digits) for v in row) + "]"
                           for row in m) + "]"


_GAIN_SYMBOLS = {"kp": "Kp", "kv": "Kv", "ki": "Ki"}


def gains_text(law, scenario, units=None):
    """The gains `law` uses, e.g. ``"Kp = 100, Kv = 20"`` (no Ki for a law without one),
    then its own parameters (``"lam = 5"``).

    `units` maps a gain name to its unit, shown after the value.
    """
    units = units or {}
    own = {name: value for name, value in scenario.law_params.items() if name in law.params}
    values = {**{name: getattr(scenario, name) for name in law.gain_names},
              **law.param_values(own)}
    return ", ".join(f"{_GAIN_SYMBOLS.get(name, name)} = {format_number(value)}"
                     + (f" {units[name]}" if units.get(name) else "")
                     for name, value in values.items())


def gain_margin_text(margins, value=None):
    """A gain margin with its kind, e.g. ``"0.25 (lower)"`` or ``"inf"``.

    Parameters
    ----------
    margins : JointMargins
        Says the kind (:attr:`~twolink_ctl.analysis.JointMargins.gain_margin_kind`).
    value : float, optional
        The figure to print, ``margins.gain_margin`` by default.
    """
    value = margins.gain_margin if value is None else value
    kind = margins.gain_margin_kind
    return format_number(value) + (f" ({kind})" if kind else "")


def gain_margin_range_text(low, high):
    """A range of gain margins from the :class:`JointMargins` at its two ends.

    The kind (lower, upper) is said once where both ends share it.

    Examples
    --------
    >>> from twolink_ctl.analysis import JointMargins
    >>> def gm(value):
    ...     return JointMargins(value, 60.0, 1.0, 1.0)
    >>> gain_margin_range_text(gm(2.477e-05), gm(float("inf")))
    '2.477e-05 (lower) to inf'
    >>> gain_margin_range_text(gm(0.2189), gm(0.28))
    '0.2189 to 0.28 (lower)'
    """
    if low is None:
        return "none"
    if low.gain_margin_kind == high.gain_margin_kind:
        kind = low.gain_margin_kind
        text = f"{format_number(low.gain_margin)} to {format_number(high.gain_margin)}"
        return text + (f" ({kind})" if kind else "")
    return f"{gain_margin_text(low)} to {gain_margin_text(high)}"


def table(header, rows, flavour="markdown"):
    """`rows` under `header` as text in `flavour` (see the module docstring).

    Examples
    --------
    >>> print(table(["loop", "gain"], [["joint 1", "0.25"], ["joint 2", "inf"]], "terminal"))
    loop       gain
    joint 1    0.25
    joint 2     inf
    >>> print(table(["loop", "gain"], [["joint 1", "0.25"]]))
    | loop | gain |
    |---|---:|
    | joint 1 | 0.25 |
    """
    rows = [[str(cell) for cell in row] for row in rows]
    if flavour == "markdown":
        lines = ["| " + " | ".join(header) + " |",
                 "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
        return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])
    if flavour != "terminal":
        raise ValueError(f"flavour must be one of {FLAVOURS}, got {flavour!r}")
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]

    def line(cells):
        first = str(cells[0]).ljust(widths[0])
        rest = [str(cell).rjust(width) for cell, width in zip(cells[1:], widths[1:])]
        return (" " * _GAP).join([first] + rest).rstrip()

    return "\n".join(line(cells) for cells in [header] + rows)


_MARGIN_HEADERS = {
    "markdown": ["loop", "gain margin", "gain margin [dB]", "phase margin [deg]",
                 "gain crossover [rad/s]", "phase crossover [rad/s]"],
    "terminal": ["loop", "gain margin", "[dB]", "PM [deg]", "wgc [rad/s]", "wpc [rad/s]"],
}


def margin_table(margins, flavour="terminal", labels=None, label="law", disk=False):
    """The per-joint loop margins of one or more points, as a table.

    Parameters
    ----------
    margins : LoopMargins or sequence of LoopMargins
    flavour : {"terminal", "markdown"}
    labels : sequence of str, optional
        One per :class:`~twolink_ctl.analysis.LoopMargins`, shown in a first
        column headed `label` (e.g. the law's name, for a table of laws).
    label : str
        Header of that column.
    disk : bool
        Add a column with the MIMO disk margin (on each point's first row).

    Examples
    --------
    >>> from twolink_ctl.analysis import loop_margins
    >>> print(margin_table(loop_margins("pid")))      # doctest: +NORMALIZE_WHITESPACE
    loop       gain margin      [dB]    PM [deg]    wgc [rad/s]    wpc [rad/s]
    joint 1    0.25 (lower)    -12.04       74.54          19.37              5
    joint 2    0.25 (lower)    -12.04       74.54          19.37              5
    """
    entries = [margins] if hasattr(margins, "joints") else list(margins)
    header = list(_MARGIN_HEADERS[flavour])
    if labels is not None:
        header = [label] + header
    if disk:
        header.append("disk margin")
    rows = []
    for k, entry in enumerate(entries):
        for j, m in enumerate(entry.joints):
            finite = math.isfinite(m.gain_margin) and m.gain_margin > 0
            row = [f"joint {j + 1}", gain_margin_text(m),
                   format_number(m.gain_margin_db) if finite else "inf",
                   format_number(m.phase_margin_deg), format_number(m.gain_crossover_rad_s),
                   format_number(m.phase_crossover_rad_s)]
            if labels is not None:
                row = [labels[k] if j == 0 else ""] + row
            if disk:
                row.append(format_number(entry.disk_margin) if j == 0 else "")
            rows.append(row)
    return table(header, rows, flavour)


_RANGE_HEADERS = {
    "markdown": ["loop", "gain margin", "phase margin [deg]", "gain crossover [rad/s]",
                 "phase crossover [rad/s]"],
    "terminal": ["loop", "gain margin", "PM [deg]", "wgc [rad/s]", "wpc [rad/s]"],
}


def margin_range_table(ranges, flavour="terminal"):
    """Each joint's margins along the reference, ``min to max``, as a table.

    Parameters
    ----------
    ranges : MarginRange
    flavour : {"terminal", "markdown"}

    Examples
    --------
    >>> from twolink_ctl.analysis import margins_along_trajectory
    >>> print(margin_range_table(margins_along_trajectory("pid", times=4)))
    loop                    gain margin          PM [deg]       wgc [rad/s]    wpc [rad/s]
    joint 1    0.2363 to 0.2553 (lower)    74.37 to 75.08    19.33 to 19.42     4.935 to 5
    joint 2    0.2274 to 0.2721 (lower)    73.67 to 75.07    19.25 to 19.51     5 to 5.071
    """
    rows = []
    for j in range(2):
        row = [f"joint {j + 1}",
               gain_margin_range_text(*ranges.extremes("gain_margin", joints=(j,)))]
        for figure in ("phase_margin_deg", "gain_crossover_rad_s", "phase_crossover_rad_s"):
            low, high = ranges.range(j, figure)
            row.append(f"{format_number(low)} to {format_number(high)}")
        rows.append(row)
    return table(_RANGE_HEADERS[flavour], rows, flavour)


def static_margin_note(ranges):
    """What a phase crossover at 0 rad/s means, if the margins along the reference have one.

    Where gravity's stiffness pulls the arm away from the point, the loop
    broken at the torque is real and negative at zero frequency: a phase
    crossover at 0 rad/s and a *static* lower gain margin ``1 / |L(0)|``.
    Returns ``""`` if no frozen time has one.

    Parameters
    ----------
    ranges : MarginRange
    """
    static = [joint for m in ranges.margins for joint in m.joints
              if joint.phase_crossover_rad_s == 0 and joint.gain_margin_kind == "lower"]
    if not static:
        return ""
    worst = min(static, key=lambda joint: joint.gain_margin)
    return (f"wpc = 0: at {len(static)} of the {2 * len(ranges.margins)} joint loops gravity "
            "pulls the arm away from the point and L(0) is real and negative, so the "
            "gain margin is static and lower: the loop gain may fall by that factor "
            f"(down to {format_number(worst.gain_margin)}, "
            f"{format_number(worst.gain_margin_db)} dB) before the controller no longer "
            "holds the arm up.")


def scenario_text(scenario, laws=(), model=None):
    """What was run, in a phrase: Example 3.4-1, or what differs from it.

    The gains, the solver settings and the reference's own parameters are
    left to the lines that show them; everything else that differs from
    Example 3.4-1 is named: the kind of reference (circle, quintic), the
    arm (a payload), its friction, a torque limit and anti-windup, the
    controller's model, the initial state.

    Parameters
    ----------
    scenario : Scenario
    laws : sequence of Law or str
        The laws run (their gains are not listed here).
    model : str, optional
        The model file the scenario came from.

    Examples
    --------
    >>> import twolink_ctl as tc
    >>> scenario_text(tc.Scenario())
    'built-in Lewis Example 3.4-1'
    >>> scenario_text(tc.Scenario(tau_max=(30.0, 10.0), anti_windup="clamp"))
    'Lewis Example 3.4-1 with tau_max = (30, 10) N m, anti_windup = clamp'
    """
    from ..plotting.style import describe_changes

    changes = {key: value for key, value in scenario.changes().items()
               if key.partition(".")[0] not in ("gains", "simulation")
               and (not key.startswith("trajectory.") or key == "trajectory.kind")}
    source = f"model file {model}" if model else None
    if not changes:
        return f"{source} (Lewis Example 3.4-1)" if source else "built-in Lewis Example 3.4-1"
    changed = describe_changes(changes)
    return f"{source}: {changed}" if source else f"Lewis Example 3.4-1 with {changed}"


def disk_margin_text(margins, short=False):
    """The disk margin of one point in a sentence (or, `short`, a phrase).

    Examples
    --------
    >>> from twolink_ctl.analysis import loop_margins
    >>> disk_margin_text(loop_margins("ct"), short=True)
    'disk margin alpha = 1.414 (both joints at once: gain x0.1716 to x5.828, or phase ±70.53 deg)'
    """
    low, high = margins.disk_gain_range()
    alpha = format_number(margins.disk_margin)
    phase = format_number(margins.disk_phase_margin_deg())
    if short:
        return (f"disk margin alpha = {alpha} (both joints at once: gain x{format_number(low)} "
                f"to x{format_number(high)}, or phase ±{phase} deg)")
    return (f"MIMO disk margin (balanced, both joints perturbed at once): "
            f"alpha = {alpha}. The loop stays stable for any simultaneous gain "
            f"factors in [{format_number(low)}, {format_number(high)}] or phase "
            f"changes up to ±{phase} deg in both joints.")
