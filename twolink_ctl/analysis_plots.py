"""Figures of the linearised analysis (:mod:`twolink_ctl.analysis`).

Each function takes a :class:`~twolink_ctl.analysis.LawAnalysis` and returns
a :class:`matplotlib.figure.Figure`; :func:`save_figures` writes them all.
matplotlib is imported here only, so the analysis itself runs without it.

==========================  =================================================
file                        figure
==========================  =================================================
``LAW_poles``               frozen-time closed-loop poles, coloured by time
``LAW_bode``                Bode plot of each joint's loop, margins marked
``LAW_nyquist``             Nyquist plot of each joint's loop, and a zoom
``LAW_margins``             margins against time along the reference
``pid_ki_sweep``            worst real part against Ki, Routh-Hurwitz limit
==========================  =================================================
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from .files import atomic_path

__all__ = ["pole_map", "bode_figure", "nyquist_figure", "margins_figure",
           "ki_sweep_figure", "save_figures", "FIGURE_NAMES"]

#: Figure names (without the law prefix and extension) that
#: :func:`save_figures` writes; ``ki_sweep`` for ``pid`` only.
FIGURE_NAMES = ("poles", "bode", "nyquist", "margins", "ki_sweep")

_JOINT_STYLE = ({"color": "#1f77b4", "linestyle": "-"},
                {"color": "#d62728", "linestyle": (0, (5, 3))})


def _title(analysis, what):
    return f"Law {analysis.law.name} ({analysis.law.title}): {what}"


def _zoom_window(poles, centre, fraction=0.25):
    """Limits of a square window round `centre` holding the poles near it."""
    scale = max(abs(centre), 1e-3 * float(np.abs(poles).max()), 1e-9)
    near = poles[np.abs(poles - centre) <= fraction * scale]
    half = max(float(np.ptp(near.real)), float(np.ptp(near.imag)), 2e-3 * scale) * 0.6
    mid = complex(float(near.real.mean()), float(near.imag.mean()))
    return (mid.real - half, mid.real + half), (mid.imag - half, mid.imag + half)


def pole_map(analysis):
    """Closed-loop poles at every frozen time, coloured by time, and at rest.

    Left: all poles.  Right: a zoom on the dominant pole (the one with the
    worst real part), where the motion of the poles along the reference
    shows.
    """
    along, rest = analysis.trajectory, analysis.rest
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(12, 5.2), layout="constrained",
                                      width_ratios=(1.25, 1))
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
        ax.grid(True, alpha=0.3)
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
    whole.legend(loc="best", fontsize="small")
    whole.set_title("all poles")
    (x0, x1), (y0, y1) = _zoom_window(np.concatenate([poles, rest_poles]), dominant)
    zoom.set_xlim(x0, x1)
    zoom.set_ylim(y0, y1)
    shown = f"{dominant.real:.4g}"
    if abs(dominant.imag) > 1e-4 * abs(dominant):
        shown += f" {'+' if dominant.imag > 0 else '-'} {abs(dominant.imag):.4g}j"
    zoom.set_title(f"zoom on the dominant pole near {shown}")
    fig.colorbar(cloud, ax=zoom, label="time $t_k$ [s]")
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


def bode_figure(analysis):
    """Bode plot of each joint's loop at the rest point, margins marked.

    Drawn by :func:`control.bode_plot`, which marks the gain crossover
    (phase margin) and phase crossover (gain margin) of each loop.
    """
    margins = analysis.margins
    loops = margins.joint_loops()
    fig = plt.figure(figsize=(8, 6.5))
    with np.errstate(all="ignore"):
        ct.bode_plot(loops, omega_limits=_frequency_limits(loops, margins), dB=True,
                     display_margins=True, label=[f"joint {j + 1}" for j in range(2)],
                     title=_title(analysis, f"loop at the torques, {margins.point.label}"))
    magnitude, phase = fig.axes[:2]
    # At rest the two joints' loops coincide: joint 2 dashed over joint 1.
    for ax in (magnitude, phase):
        for line in ax.get_lines():
            if line.get_label() in ("joint 1", "joint 2"):
                line.set(**_JOINT_STYLE[int(line.get_label()[-1]) - 1])
    magnitude.legend(loc="upper right")
    phase.set_ylabel("phase [deg]")
    magnitude.set_ylabel("|L(jw)| [dB]")
    phase.set_xlabel("frequency w [rad/s]")
    return fig


def nyquist_figure(analysis):
    """Nyquist plot of each joint's loop at rest: the whole curve and a zoom near -1.

    Drawn by :func:`control.nyquist_plot`; the poles of ``L`` on the
    imaginary axis (the integrators) are passed round on a small
    semicircle, and the large arcs are drawn scaled (dashed).
    """
    margins = analysis.margins
    loops = margins.joint_loops()
    fig, (whole, near) = plt.subplots(1, 2, figsize=(11, 5), layout="constrained")
    # The zoom holds the unit circle and every phase crossover, -1/gm.
    crossings = [1 / m.gain_margin for m in margins.joints
                 if math.isfinite(m.gain_margin) and m.gain_margin > 0]
    zoom = min(max([3.0] + [1.25 * c for c in crossings]), 12.0)
    for ax, limit in ((whole, None), (near, zoom)):
        with np.errstate(all="ignore"), warnings.catch_warnings():
            # python-control warns when it indents the contour round the
            # integrators of L; those poles are known and expected here.
            warnings.simplefilter("ignore")
            ct.nyquist_plot(loops[:1], ax=ax, label="joint 1",
                            title="", color=_JOINT_STYLE[0]["color"])
            ct.nyquist_plot(loops[1:], ax=ax, label="joint 2",
                            title="", color=_JOINT_STYLE[1]["color"],
                            primary_style=["--", ":"], mirror_style=False)
        ax.plot([-1], [0], marker="+", markersize=14, color="black", mew=2)
        ax.set_xlabel("Re L(jw)")
        ax.set_ylabel("Im L(jw)")
        ax.grid(True, alpha=0.3)
        if limit:
            ax.set_xlim(-limit, limit)
            ax.set_ylim(-limit, limit)
            ax.set_aspect("equal")
            ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, color="0.6", linestyle=":"))
            for j, m in enumerate(margins.joints):
                if math.isfinite(m.gain_margin) and 0 < 1 / m.gain_margin < limit:
                    ax.plot([-1 / m.gain_margin], [0], marker="o", color=_JOINT_STYLE[j]["color"],
                            markersize=7 - 2 * j, linestyle="none",
                            label=f"joint {j + 1} crosses at -1/gm = {-1 / m.gain_margin:.3g}")
            ax.legend(loc="upper right", fontsize="small")
            ax.set_title("zoom: the critical point -1, the unit circle, the crossings")
        else:
            ax.set_title("whole contour (joint 1 dashed: w < 0; outer arcs scaled down)")
    fig.suptitle(_title(analysis, f"Nyquist plot of each joint's loop, {margins.point.label}"))
    return fig


def margins_figure(analysis):
    """Phase margin, gain margin and disk margin at each frozen time."""
    along = analysis.margins_along_trajectory
    t = along.times
    fig, (pm_ax, gm_ax, dm_ax) = plt.subplots(3, 1, figsize=(8, 8), sharex=True,
                                              layout="constrained")
    for j in range(2):
        pm_ax.plot(t, along.values(j, "phase_margin_deg"), marker="o", markersize=3,
                   label=f"joint {j + 1}", **_JOINT_STYLE[j])
        gm = along.values(j, "gain_margin")
        finite = np.isfinite(gm) & (gm > 0)
        gm_ax.semilogy(t[finite], gm[finite], marker="o", markersize=3,
                       label=f"joint {j + 1}", **_JOINT_STYLE[j])
        if (~finite).any():
            gm_ax.plot([], [], " ", label=f"joint {j + 1}: infinite at {int((~finite).sum())} times")
    dm_ax.plot(t, along.disk_margins(), color="black", marker="o", markersize=3,
               label="MIMO disk margin")
    pm_ax.set_ylabel("phase margin [deg]")
    gm_ax.set_ylabel("gain margin (factor)")
    gm_ax.axhline(1.0, color="0.5", linewidth=0.8)
    dm_ax.set_ylabel("disk margin alpha")
    dm_ax.set_xlabel("time t_k on the reference [s]")
    for ax in (pm_ax, gm_ax, dm_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    pm_ax.set_title(_title(analysis, "loop margins at the torques along the reference"))
    return fig


def ki_sweep_figure(analysis):
    """Worst real part of the linearised PID poles against Ki, with Kp Kv drawn."""
    sweep = analysis.ki_sweep
    fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
    ax.plot(sweep.ki, sweep.max_real_part, color="#7b3294", marker="o", markersize=3,
            label="worst real part, linearised diagram at rest")
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.axvline(analysis.ki_limit_routh_hurwitz, color="#c0392b", linestyle=(0, (5, 3)),
               label=f"Routh-Hurwitz limit Kp Kv = {analysis.ki_limit_routh_hurwitz:g}")
    ax.plot([analysis.ki_limit_linearized], [0.0], marker="D", color="#c0392b",
            linestyle="none",
            label=f"bisection on the linearisation: Ki = {analysis.ki_limit_linearized:.6g}")
    ax.axvline(analysis.scenario.ki, color="0.4", linestyle=":",
               label=f"this scenario's Ki = {analysis.scenario.ki:g}")
    for check in analysis.simulation_checks:
        ax.plot([check.ki], [0.0], marker="v" if check.converging else "^",
                markersize=9, linestyle="none",
                color="#1a9850" if check.converging else "#d73027",
                label=f"simulation at Ki = {check.ki:g}: {check.verdict}")
    ax.set_xlabel("integral gain Ki [1/s^3]")
    ax.set_ylabel("largest real part of the poles [1/s]")
    ax.set_title(_title(analysis, f"stability against Ki (Kp = {sweep.kp:g}, Kv = {sweep.kv:g})"))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def save_figures(analysis, out_dir, fmt="png"):
    """Write every figure of `analysis` into `out_dir` as ``LAW_NAME.fmt``.

    Each file is written under a temporary name and renamed into place.
    Returns the list of paths written.
    """
    out_dir = Path(out_dir)
    makers = [("poles", pole_map), ("bode", bode_figure), ("nyquist", nyquist_figure),
              ("margins", margins_figure)]
    if analysis.ki_sweep is not None:
        makers.append(("ki_sweep", ki_sweep_figure))
    written = []
    for name, make in makers:
        fig = make(analysis)
        try:
            path = out_dir / f"{analysis.law.name}_{name}.{fmt}"
            with atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt, dpi=120)
            written.append(path)
        finally:
            plt.close(fig)
    return written
