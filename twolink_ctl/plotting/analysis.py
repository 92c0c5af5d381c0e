"""Figures of the linearised analysis (:mod:`twolink_ctl.analysis`).

Each function takes a law's analysis (:func:`twolink_ctl.analysis.analyze`)
and returns a :class:`matplotlib.figure.Figure`;
:func:`save_analysis_figures` writes them all.

==========================  =================================================
file                        figure
==========================  =================================================
``LAW_poles``               frozen-time closed-loop poles, coloured by time
``LAW_bode``                Bode plot of each joint's loop, margins marked
``LAW_nyquist``             Nyquist plot of each joint's loop, and a zoom
``LAW_margins``             margins against time along the reference
``LAW_ki_sweep``            worst real part against Ki, Routh-Hurwitz limit
                            (laws with integral action)
==========================  =================================================

The joints keep the colours of every other figure (:data:`~.style.JOINT_STYLES`);
titles say what differs from Example 3.4-1 (:func:`~.style.scenario_note`).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import control as ct
import numpy as np

from ..analysis.ki_limit import KI_LIMIT_METHOD
from ..report.text import format_number
from .style import (JOINT_STYLES, checked_figure_names, log_axis, new_figure, save_figure,
                    scenario_note, styled, wrap_list)

__all__ = ["pole_map", "bode_figure", "nyquist_figure", "margins_figure",
           "ki_sweep_figure", "save_analysis_figures", "save_figures", "FIGURE_NAMES",
           "margin_text", "analysis_figure_names", "analysis_figure_groups", "ANALYSIS_COST"]

#: Figure names (without the law prefix and extension) that
#: :func:`save_analysis_figures` writes; ``ki_sweep`` for laws with integral action.
FIGURE_NAMES = ("poles", "bode", "nyquist", "margins", "ki_sweep")

#: At rest the two joints' loops coincide: joint 1 wide underneath,
#: joint 2 narrow on top, so both stay visible where they overlap.
_LOOP_WIDTHS = (3.2, 1.3)

#: Nyquist line styles, the same for both joints: (unscaled, scaled-down arcs).
_POSITIVE_FREQUENCIES = ["-", ":"]
_NEGATIVE_FREQUENCIES = ["--", ":"]

#: Dash patterns in points, not scaled by the line width: joint 2's narrow
#: dashes then fall exactly on joint 1's wide ones.
_NYQUIST_DASHES = {"lines.scale_dashes": False, "lines.dashed_pattern": (6.0, 3.5),
                   "lines.dotted_pattern": (1.2, 3.0)}


#: Width of the pole map's colorbar, relative to the zoom panel beside it.
_COLORBAR_WIDTH = 0.05


def _frozen(analysis):
    """The frozen-time pole analysis along the reference, whatever its attribute."""
    frozen = getattr(analysis, "frozen", None)
    return frozen if frozen is not None else analysis.trajectory


def _title(analysis, what):
    title = f"Law {analysis.law.name} ({analysis.law.title}): {what}"
    note = scenario_note(analysis.scenario, analysis.law)
    return "\n".join([title, *wrap_list(note, 90)]) if note else title


def _zoom_window(poles, centre, fraction=0.25):
    """Limits of a square window round `centre` holding the poles near it."""
    scale = max(abs(centre), 1e-3 * float(np.abs(poles).max()), 1e-9)
    near = poles[np.abs(poles - centre) <= fraction * scale]
    half = max(float(np.ptp(near.real)), float(np.ptp(near.imag)), 2e-3 * scale) * 0.6
    mid = complex(float(near.real.mean()), float(near.imag.mean()))
    return (mid.real - half, mid.real + half), (mid.imag - half, mid.imag + half)


@styled
def pole_map(analysis):
    """Closed-loop poles at every frozen time, coloured by time, and at rest.

    Left: all poles.  Right: a zoom on the dominant pole (the one with the
    worst real part), where the motion of the poles along the reference
    shows.
    """
    along, rest = _frozen(analysis), analysis.rest
    # The colorbar in a narrow column of the grid, laid out with the other axes.
    fig, (whole, zoom, bar) = new_figure(1, 3, size=(12, 5.2),
                                         width_ratios=(1.25, 1, _COLORBAR_WIDTH))
    times = np.concatenate([np.full(len(p), point.t)
                            for p, point in zip(along.poles, along.points)])
    poles = np.concatenate(along.poles)
    rest_poles = rest.poles[0]
    worst_poles = along.poles[along.worst_index]
    dominant = worst_poles[np.argmax(worst_poles.real + 1e-12 * worst_poles.imag)]
    for ax in (whole, zoom):
        cloud = ax.scatter(poles.real, poles.imag, c=times, cmap="viridis", s=20,
                           marker="o", label="frozen time $t_k$ along the reference",
                           zorder=3)
        ax.scatter(rest_poles.real, rest_poles.imag, s=120, marker="o",
                   facecolors="none", edgecolors="black", linewidths=1.3,
                   label=rest.points[0].label, zorder=4)
        ax.axvline(0.0, color="0.3", linewidth=1.0)
        ax.axhline(0.0, color="0.7", linewidth=0.6)
        ax.axvline(along.max_real_part, color="#c0392b", linestyle=":", linewidth=1.2,
                   label=f"worst real part {along.max_real_part:.4g} 1/s")
        ax.set_xlabel("real part [1/s]")
        ax.set_ylabel("imaginary part [rad/s]")
    lo = min(float(poles.real.min()), float(rest_poles.real.min()))
    hi = max(float(poles.real.max()), float(rest_poles.real.max()), 0.0)
    pad = 0.08 * (hi - lo if hi > lo else 1.0)
    whole.set_xlim(lo - pad, hi + pad)
    # Symmetric, and never so tight that round-off in the imaginary parts
    # of a repeated real pole (~1e-5) looks like structure.
    height = max(1.15 * float(np.abs(np.concatenate([poles, rest_poles]).imag).max()),
                 0.3 * (hi - lo + 2 * pad))
    whole.set_ylim(-height, height)
    zoom.ticklabel_format(useOffset=False)
    whole.legend(loc="upper left", fontsize="small")
    whole.set_title("all poles")
    (x0, x1), (y0, y1) = _zoom_window(np.concatenate([poles, rest_poles]), dominant)
    zoom.set_xlim(x0, x1)
    zoom.set_ylim(y0, y1)
    zoom.xaxis.get_major_locator().set_params(nbins=4)
    shown = f"{dominant.real:.4g}"
    if abs(dominant.imag) > 1e-4 * abs(dominant):
        shown += f" {'+' if dominant.imag > 0 else '-'} {abs(dominant.imag):.4g}j"
    zoom.set_title(f"zoom on the dominant pole near {shown}")
    fig.colorbar(cloud, cax=bar, label="time $t_k$ [s]")
    fig.suptitle(_title(analysis, f"closed-loop poles, frozen time and at rest "
                                  f"({along.verdict})"))
    return fig


def _frequency_limits(loops, margins):
    marks = [f for m in margins.joints
             for f in (m.gain_crossover_rad_s, m.phase_crossover_rad_s)
             if math.isfinite(f) and f > 0]
    for loop in loops:
        marks += [abs(p) for p in np.concatenate([loop.poles(), loop.zeros()])
                  if abs(p) > 1e-9]
    marks = marks or [1.0]
    return 10 ** math.floor(math.log10(min(marks)) - 1), \
        10 ** math.ceil(math.log10(max(marks)) + 1)


def margin_text(margins):
    """One joint's margins in words, never "nan": what a Bode subtitle says.

    >>> from twolink_ctl.analysis import JointMargins
    >>> margin_text(JointMargins(math.inf, 76.35, 20.58, math.nan))
    'infinite gain margin (the phase never reaches -180°); Pm = 76.35° at ω = 20.58 rad/s'
    >>> margin_text(JointMargins(0.25, 75.1, 21.0, 10.0))
    'lower gain margin 0.25 (-12.04 dB) at ω = 10 rad/s; Pm = 75.1° at ω = 21 rad/s'
    """
    gm, pm = margins.gain_margin, margins.phase_margin_deg
    wg, wp = margins.phase_crossover_rad_s, margins.gain_crossover_rad_s
    if math.isfinite(gm) and gm > 0:
        kind = "lower " if gm < 1 else ""
        gain = f"{kind}gain margin {gm:.4g} ({20 * math.log10(gm):.2f} dB)"
        if math.isfinite(wg):
            gain += f" at ω = {wg:.4g} rad/s"
    else:
        gain = "infinite gain margin (the phase never reaches -180°)"
    if math.isfinite(pm) and math.isfinite(wp):
        phase = f"Pm = {pm:.4g}° at ω = {wp:.4g} rad/s"
    else:
        phase = "infinite phase margin (|L| never crosses 1)"
    return f"{gain}; {phase}"


def _mark_margins(magnitude, phase, joint_margins, phase_lines):
    """The margins on a Bode plot, drawn as :func:`control.bode_plot` draws them.

    Dotted lines at 0 dB, at the phase limit and at each crossover; a solid
    segment from the limit to the curve for each margin.  From the margins
    the analysis computed on the loops themselves, where ``bode_plot``
    would compute them again from the sampled response (a spline fit, most
    of the figure's cost).  `phase_lines` are each joint's phase curve, for
    the sign of the phase limit (+-180 deg), as ``bode_plot`` chooses it.
    """
    black = {"color": "k", "zorder": -20}
    dotted = {"color": "k", "linestyle": ":", "zorder": -30}
    magnitude.axhline(0.0, color="k", linestyle=":", zorder=-20)
    for margins, line in zip(joint_margins, phase_lines):
        gm, pm = margins.gain_margin, margins.phase_margin_deg
        w_pm, w_gm = margins.gain_crossover_rad_s, margins.phase_crossover_rad_s
        omega, degrees = line.get_data()
        at = np.argmin(np.abs(omega - w_pm)) if math.isfinite(w_pm) else 0
        limit = 180.0 if degrees[at] >= 0.0 else -180.0
        phase.axhline(limit, color="k", linestyle=":", zorder=-20)
        if math.isfinite(pm) and math.isfinite(w_pm):
            for ax in (magnitude, phase):
                ax.axvline(w_pm, **dotted)
            phase.plot([w_pm, w_pm], [limit + pm, limit], **black)
        if math.isfinite(gm) and gm > 0 and math.isfinite(w_gm):
            for ax in (magnitude, phase):
                ax.axvline(w_gm, **dotted)
            magnitude.plot([w_gm, w_gm], [0.0, -20.0 * math.log10(gm)], **black)


@styled
def bode_figure(analysis):
    """Bode plot of each joint's loop at the rest point, margins marked.

    Drawn by :func:`control.bode_plot`; the gain crossover (phase margin)
    and phase crossover (gain margin) of each loop are marked as
    ``bode_plot`` marks them (:func:`_mark_margins`), and the subtitle
    gives the margins in words (:func:`margin_text`).
    """
    margins = analysis.margins
    loops = margins.joint_loops()
    fig, axes = new_figure(2, 1, size=(8, 6.5), sharex=True)
    with np.errstate(all="ignore"):
        ct.bode_plot(loops, omega_limits=_frequency_limits(loops, margins), dB=True,
                     grid=False, ax=np.array(axes).reshape(2, 1),
                     label=[f"joint {j + 1}" for j in range(2)], title="")
    magnitude, phase = axes
    log_axis(phase.xaxis)     # shared with the magnitude's: both axes
    curves = {}
    for ax in (magnitude, phase):
        for line in ax.get_lines():
            if line.get_label() in ("joint 1", "joint 2"):
                joint = int(line.get_label()[-1]) - 1
                line.set(color=JOINT_STYLES[joint]["color"], linestyle="-",
                         linewidth=_LOOP_WIDTHS[joint], zorder=3 + joint)
                curves[ax, joint] = line
    _mark_margins(magnitude, phase, margins.joints, [curves[phase, j] for j in range(2)])
    texts = [margin_text(m) for m in margins.joints]
    subtitle = (f"joints 1 and 2: {texts[0]}" if texts[0] == texts[1] else
                "\n".join(f"joint {j + 1}: {t}" for j, t in enumerate(texts)))
    magnitude.set_title(subtitle, fontsize=9)
    fig.suptitle(_title(analysis, f"loop at the torques, {margins.point.label}"))
    magnitude.legend(loc="upper right")
    phase.set_ylabel("phase [deg]")
    magnitude.set_ylabel("|L(jω)| [dB]")
    magnitude.set_xlabel("")
    phase.set_xlabel("frequency ω [rad/s]")
    return fig


def _nyquist_legend(fig):
    """One legend for both panels, below them: the joints and the line styles."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=JOINT_STYLES[j]["color"], linewidth=_LOOP_WIDTHS[j],
                      label=f"joint {j + 1}" + (" (wide)" if j == 0 else " (narrow, on top)"))
               for j in range(2)]
    handles += [Line2D([], [], color="0.25", linestyle=_POSITIVE_FREQUENCIES[0],
                       label="ω > 0"),
                Line2D([], [], color="0.25", linestyle=_NEGATIVE_FREQUENCIES[0],
                       label="ω < 0 (mirror image)"),
                Line2D([], [], color="0.25", linestyle=_POSITIVE_FREQUENCIES[1],
                       label="large arcs, scaled down")]
    return fig.legend(handles=handles, ncols=5, loc="outside lower center")


@styled
def nyquist_figure(analysis):
    """Nyquist plot of each joint's loop at rest: the whole curve and a zoom near -1.

    Drawn by :func:`control.nyquist_plot`; the poles of ``L`` on the
    imaginary axis (the integrators) are passed round on a small
    semicircle.  Both joints use one convention: solid for ω > 0, dashed
    for ω < 0, dotted for the large arcs drawn scaled down.
    """
    import matplotlib

    with matplotlib.rc_context(_NYQUIST_DASHES):
        return _nyquist_figure(analysis)


def _nyquist_figure(analysis):
    margins = analysis.margins
    loops = margins.joint_loops()
    fig, (whole, near) = new_figure(1, 2, size=(11, 5.4))
    # The zoom holds the unit circle and every phase crossover, -1/gm.
    crossings = [1 / m.gain_margin for m in margins.joints
                 if math.isfinite(m.gain_margin) and m.gain_margin > 0]
    zoom = min(max([3.0] + [1.25 * c for c in crossings]), 12.0)
    for ax, limit in ((whole, None), (near, zoom)):
        for joint, loop in enumerate(loops):
            with np.errstate(all="ignore"), warnings.catch_warnings():
                # python-control warns when it indents the contour round the
                # integrators of L; those poles are known and expected here.
                warnings.simplefilter("ignore")
                ct.nyquist_plot(loop, ax=ax, title="", label=f"joint {joint + 1}",
                                color=JOINT_STYLES[joint]["color"],
                                linewidth=_LOOP_WIDTHS[joint],
                                primary_style=_POSITIVE_FREQUENCIES,
                                mirror_style=_NEGATIVE_FREQUENCIES)
        ax.plot([-1], [0], marker="+", markersize=14, color="black", mew=2)
        ax.set_xlabel("Re L(jω)")
        ax.set_ylabel("Im L(jω)")
        if ax.get_legend() is not None:  # python-control's own: replaced below
            ax.get_legend().remove()
        if limit:
            from matplotlib.patches import Circle

            ax.set_xlim(-limit, limit)
            ax.set_ylim(-limit, limit)
            ax.set_aspect("equal")
            ax.add_patch(Circle((0, 0), 1.0, fill=False, color="0.6", linestyle=":"))
            marks = []
            for j, m in enumerate(margins.joints):
                if math.isfinite(m.gain_margin) and 0 < 1 / m.gain_margin < limit:
                    marks += ax.plot([-1 / m.gain_margin], [0], marker="o",
                                     color=JOINT_STYLES[j]["color"],
                                     markersize=8 - 3 * j, linestyle="none",
                                     label=f"joint {j + 1} crosses at -1/gm = "
                                           f"{-1 / m.gain_margin:.3g}")
            ax.set_title("zoom: the critical point -1, the unit circle, the crossings")
            if marks:
                ax.legend(handles=marks, loc="upper right", fontsize="small")
        else:
            ax.set_title("whole contour: solid ω > 0, dashed ω < 0, dotted arcs scaled")
    _nyquist_legend(fig)
    fig.suptitle(_title(analysis,
                        f"Nyquist plot of each joint's loop, {margins.point.label}"))
    return fig


def _gain_margins_db(along, joint):
    gm = along.values(joint, "gain_margin")
    finite = np.isfinite(gm) & (gm > 0)
    db = np.full(gm.shape, np.nan)
    db[finite] = 20 * np.log10(gm[finite])
    return db, finite


@styled
def margins_figure(analysis):
    """Phase margin, gain margin [dB] and disk margin at each frozen time.

    The gain margin is drawn in dB on a linear axis fitted to its values,
    so its ticks fall inside the band the values occupy; a negative value
    is a lower gain margin (reducing the gain by that much destabilises).
    Times where it is infinite are counted in the legend, and the line
    breaks there.
    """
    along = analysis.margins_along_trajectory
    t = along.times
    fig, (pm_ax, gm_ax, dm_ax) = new_figure(3, 1, size=(8, 8.4), sharex=True)
    finite_anywhere = False
    for j in range(2):
        style = {"color": JOINT_STYLES[j]["color"], "marker": JOINT_STYLES[j]["marker"],
                 "markersize": 3, "linestyle": "-" if j == 0 else (0, (5, 3))}
        pm_ax.plot(t, along.values(j, "phase_margin_deg"), label=f"joint {j + 1}", **style)
        db, finite = _gain_margins_db(along, j)
        if finite.any():
            finite_anywhere = True
            # NaN where the margin is infinite: the line breaks there
            # instead of bridging the times it has no value.
            gm_ax.plot(t, np.where(finite, db, np.nan), label=f"joint {j + 1}", **style)
        if (~finite).any():
            gm_ax.plot([], [], " ", label=f"joint {j + 1}: infinite at "
                                          f"{int((~finite).sum())} of {len(t)} times")
        static = (along.values(j, "phase_crossover_rad_s") == 0) & finite & (db < 0)
        if static.any():
            # L(0) real and negative: gravity pulls the arm away from the
            # point and only the controller's static gain holds it.
            gm_ax.plot([], [], " ", label=f"joint {j + 1}: static (at 0 rad/s) at "
                                          f"{int(static.sum())} of {len(t)} times")
    if finite_anywhere:
        values = np.concatenate([_gain_margins_db(along, j)[0] for j in range(2)])
        low, high = np.nanmin(values), np.nanmax(values)
        pad = max(0.08 * (high - low), 0.05)
        gm_ax.set_ylim(low - pad, high + pad)
        if low - pad < 0 < high + pad:
            gm_ax.axhline(0.0, color="0.5", linewidth=0.8)
    else:
        gm_ax.set_yticks([])
        gm_ax.text(0.5, 0.5, "infinite gain margin at every time\n"
                   "(the phase never reaches -180°)", transform=gm_ax.transAxes,
                   ha="center", va="center")
    dm_ax.plot(t, along.disk_margins(), color="black", marker="o", markersize=3,
               label="MIMO disk margin")
    pm_ax.set_ylabel("phase margin [deg]")
    gm_ax.set_ylabel("gain margin [dB]\n(below 0: a lower margin)")
    dm_ax.set_ylabel("disk margin α [1]")
    dm_ax.set_xlabel("frozen time $t_k$ on the reference [s]")
    for ax in (pm_ax, gm_ax, dm_ax):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                      fontsize="small")
    pm_ax.set_title(_title(analysis, "loop margins at the torques along the reference"))
    return fig


@styled
def ki_sweep_figure(analysis):
    """Worst real part of the linearised poles against Ki, with Kp Kv drawn."""
    sweep = analysis.ki_sweep
    fig, (ax,) = new_figure(size=(8, 5))
    ax.plot(sweep.ki, sweep.max_real_part, color="#7b3294", marker="o", markersize=3,
            label="worst real part, linearised diagram at rest")
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.axvline(analysis.ki_limit_routh_hurwitz, color="#c0392b", linestyle=(0, (5, 3)),
               label=f"Routh-Hurwitz limit Kp Kv = {analysis.ki_limit_routh_hurwitz:g}")
    ax.plot([analysis.ki_limit_linearized], [0.0], marker="D", color="#c0392b",
            linestyle="none",
            label=f"{KI_LIMIT_METHOD} on the linearisation: "
                  f"Ki = {format_number(analysis.ki_limit_linearized, 10)}")
    ax.axvline(analysis.scenario.ki, color="0.4", linestyle=":",
               label=f"this scenario's Ki = {analysis.scenario.ki:g}")
    for check in analysis.simulation_checks:
        ax.plot([check.ki], [0.0], marker="v" if check.converging else "^",
                markersize=9, linestyle="none",
                color="#1a9850" if check.converging else "#d73027",
                label=f"simulation at Ki = {check.ki:g}: {check.verdict}")
    ax.set_xlabel("integral gain Ki [1/s³]")
    ax.set_ylabel("largest real part of the poles [1/s]")
    ax.set_title(_title(analysis, f"stability against Ki (Kp = {sweep.kp:g}, Kv = {sweep.kv:g})"))
    ax.legend(loc="best", fontsize="small")
    return fig


#: Each figure of an analysis, by name.
_MAKERS = {"poles": pole_map, "bode": bode_figure, "nyquist": nyquist_figure,
           "margins": margins_figure, "ki_sweep": ki_sweep_figure}

#: What each figure costs to draw and write, relative to the pole map
#: (measured on this project's machine): for splitting them between workers.
ANALYSIS_COST = {"poles": 1.0, "bode": 1.0, "nyquist": 1.2, "margins": 0.7,
                 "ki_sweep": 0.6}


def analysis_figure_names(analysis):
    """The figures `analysis` has, in order: ``ki_sweep`` only with integral action."""
    return [name for name in FIGURE_NAMES
            if name != "ki_sweep" or getattr(analysis, "ki_sweep", None) is not None]


def analysis_figure_groups(analysis, count, names=None):
    """The figures of `analysis` (or `names` of them) in `count` groups of about equal cost.

    For drawing them in `count` worker processes, one
    :func:`save_analysis_figures` call per group; largest first, each to
    the group with the least so far.
    """
    names = analysis_figure_names(analysis) if names is None else names
    groups, totals = [[] for _ in range(max(1, count))], [0.0] * max(1, count)
    for name in sorted(names, key=lambda n: -ANALYSIS_COST[n]):
        k = totals.index(min(totals))
        groups[k].append(name)
        totals[k] += ANALYSIS_COST[name]
    return [group for group in groups if group]


def save_analysis_figures(analysis, out_dir, fmt="png", names=None):
    """Write the figures of `analysis` into `out_dir` as ``LAW_NAME.fmt``.

    Each file is written under a temporary name and renamed into place
    (:func:`~.style.save_figure`).  `names` (default: every figure the
    analysis has, :func:`analysis_figure_names`) picks some, so that
    several calls can share them out between worker processes.  Returns
    the list of paths written.
    """
    out_dir = Path(out_dir)
    names = checked_figure_names(analysis_figure_names(analysis) if names is None else names,
                                 _MAKERS)
    written = []
    for name in names:
        path = out_dir / f"{analysis.law.name}_{name}.{fmt}"
        written.append(save_figure(_MAKERS[name](analysis), path, format=fmt))
    return written


#: The name the command line used before :func:`save_analysis_figures`.
save_figures = save_analysis_figures
