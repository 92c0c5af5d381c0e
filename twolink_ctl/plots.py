"""Figures of a simulation run: one small function per figure.

Each function takes a :class:`~twolink_ctl.SimulationResult` and returns a
:class:`matplotlib.figure.Figure` (made with :mod:`matplotlib.pyplot`, so it
shows in a notebook or with ``plt.show()``; close it when done).  The first
seven are the seed's figures, corrected:

=========================  ===================================================
function                   what it shows
=========================  ===================================================
:func:`angles_figure`      ``q1, q2`` against the desired ``q_d`` vs time
:func:`velocities_figure`  ``dq1``, ``dq2`` against ``dq_d`` (two panels)
:func:`phase_figure`       phase planes ``q1-dq1``, ``q2-dq2`` with the desired
                           orbit
:func:`tool_desired_figure`  the desired tool path in 3-D, axes (x, time, y)
:func:`tool_path_figure`   the real tool path against the desired one, 3-D
:func:`torques_figure`     joint torques, with the inverse-dynamics torque of
                           the desired motion for reference
:func:`errors_figure`      tracking errors ``e = q_d - q`` (``log=True``: |e|
                           on a log scale)
=========================  ===================================================

plus :func:`summary_figure` (a one-page dashboard of one run) and
:func:`comparison_errors_figure` (the laws' errors on shared axes).
:data:`FIGURES` maps the file-name suffix the command line uses to each
per-run function, and :func:`save_figure` writes a figure atomically.

Joint 1 is always blue with round markers, joint 2 red with square markers;
the desired signal is a black dashed line; so no figure relies on colour
alone.  A run that diverged says so in every title ("diverged at t = ... s").

Examples
--------
>>> import twolink_ctl as tc
>>> from twolink_ctl import plots
>>> result = tc.simulate("pid", tf=2.0, samples=201)
>>> fig = plots.angles_figure(result)
>>> fig.axes[0].get_title()
'Joint angles, law pid (PID + gravity)'
>>> import matplotlib.pyplot as plt; plt.close(fig)
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .dynamics import mass_matrix, nonlinear_torque
from .files import atomic_path

__all__ = [
    "JOINT_STYLES", "DESIRED_STYLE", "LAW_STYLES", "FIGURES",
    "angles_figure", "velocities_figure", "phase_figure",
    "tool_desired_figure", "tool_path_figure", "torques_figure",
    "errors_figure", "summary_figure", "comparison_errors_figure",
    "figure_title", "save_figure", "nominal_torque", "error_norm",
]

#: Line style of each joint's signal: colour plus marker, never colour alone.
JOINT_STYLES = (
    {"color": "#1f5fa8", "linestyle": "-", "marker": "o"},
    {"color": "#c0392b", "linestyle": "-", "marker": "s"},
)

#: Markers per joint curve: enough to tell the joints apart, few enough
#: not to hide the line.
_MARKERS_PER_LINE = 12

#: The desired (reference) signal: black, dashed, drawn over the actual one.
DESIRED_STYLE = {"color": "black", "linestyle": (0, (5, 3)), "linewidth": 1.1}

#: The real tool path, in the 3-D and x-y figures.
TOOL_STYLE = {"color": "#00798c", "linestyle": "-", "linewidth": 1.6}

#: One style per law for the comparison figure (colour and dash pattern).
LAW_STYLES = {
    "ct": {"color": "#1f5fa8", "linestyle": "-"},
    "ct-gravity": {"color": "#e07b00", "linestyle": (0, (6, 2))},
    "pd-gravity": {"color": "#2e8b3a", "linestyle": (0, (6, 2, 1, 2))},
    "pid": {"color": "#7b3294", "linestyle": (0, (1, 1.5))},
}

_MARKER_SIZE = 4.5
_LINE_WIDTH = 1.5
_TIME_LABEL = "time $t$ [s]"
_TITLE_WIDTH = 56  # characters


# -- shared pieces -------------------------------------------------------------

def _pyplot():
    # pyplot is imported only when a figure is made, so that importing
    # twolink_ctl stays light and the command line can choose a backend.
    import matplotlib.pyplot as plt
    return plt


def _rc():
    """Settings of every figure here: grid, font sizes, line and marker sizes."""
    return {
        "axes.grid": True, "grid.alpha": 0.35, "grid.linewidth": 0.6,
        "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
        "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 12,
        "legend.framealpha": 0.9, "lines.linewidth": _LINE_WIDTH,
        "lines.markersize": _MARKER_SIZE, "axes.formatter.useoffset": False,
        "axes.formatter.limits": (-3, 4),
    }


def _styled(make_figure):
    """Run a figure function under :func:`_rc`'s settings.

    Titles, legends and lines read the settings when they are made, so the
    whole function runs inside the settings, not only the figure's creation.
    """
    @functools.wraps(make_figure)
    def styled(*args, **kwargs):
        with _pyplot().rc_context(_rc()):
            return make_figure(*args, **kwargs)
    return styled


def _figure(nrows=1, ncols=1, size=(8.0, 4.4), **kwargs):
    fig, axes = _pyplot().subplots(nrows, ncols, figsize=size, layout="constrained",
                                   squeeze=False, **kwargs)
    return fig, list(axes.flat)


def _figure_3d(size=(7.0, 5.6)):
    fig = _pyplot().figure(figsize=size)
    return fig, fig.add_subplot(projection="3d")


def figure_title(what, result):
    """``"<what>, law <name> (<title>)"``, plus the divergence note if any.

    >>> import twolink_ctl as tc
    >>> figure_title("Joint angles", tc.simulate("ct", tf=0.1, samples=2))
    'Joint angles, law ct (computed torque)'
    """
    law = f"law {result.law.name} ({result.law.title})"
    # One line while it fits the narrowest figure here, else two.
    text = f"{what}, {law}" if len(what) + len(law) <= _TITLE_WIDTH else f"{what}\n{law}"
    if result.diverged:
        text += f"\ndiverged at t = {result.diverged_at:.3g} s: run stopped there"
    return text


def _joint_line(ax, x, y, joint, label, **extra):
    style = dict(JOINT_STYLES[joint])
    step = max(1, len(x) // _MARKERS_PER_LINE)
    # Joint 2's markers sit half a step later, so the two never coincide.
    style["markevery"] = (joint * step // 2, step)
    style.update(extra)
    return ax.plot(x, y, label=label, **style)[0]


def _desired_line(ax, x, y, label="desired"):
    return ax.plot(x, y, label=label, zorder=3, **DESIRED_STYLE)[0]


def _time_axis(ax, result):
    """Time on x: the scenario's horizon, or up to where a diverged run stopped."""
    ax.set_xlim(0.0, _end_time(result))
    ax.set_xlabel(_TIME_LABEL)


def _end_time(result):
    if result.diverged and result.diverged_at:
        return result.diverged_at
    return result.scenario.tf


def _legend(ax, where="right", **kwargs):
    """A legend outside the data: to the right of `ax`, or below it.

    Inside the axes it would cover the curves (they oscillate over the
    whole time range); "best" placement is slow with a thousand samples.
    """
    if where == "right":
        kwargs.update(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    elif where == "below":
        from matplotlib.transforms import offset_copy

        # Below the tick labels and the x label, whatever the axes' height.
        below = offset_copy(ax.transAxes, fig=ax.figure, y=-38, units="points")
        kwargs.update(loc="upper center", bbox_to_anchor=(0.5, 0.0),
                      bbox_transform=below, borderaxespad=0.0)
        kwargs.setdefault("ncols", 3)
    else:
        kwargs["loc"] = where
    return ax.legend(**kwargs)


def nominal_torque(result):
    """The torque [N m] that holds the real arm exactly on the reference.

    Inverse dynamics ``M(q_d) ddq_d + V(q_d, dq_d) + G(q_d)`` on the real arm,
    shape ``(2, N)``: the torque every law should approach once the error
    has died out.
    """
    q_d, dq_d, ddq_d = result.scenario.trajectory.desired(result.t)
    arm = result.scenario.arm
    inertial = np.einsum("ijn,jn->in", mass_matrix(q_d, arm).reshape(2, 2, -1),
                         ddq_d.reshape(2, -1))
    return inertial + nonlinear_torque(q_d, dq_d, arm).reshape(2, -1)


# -- the seed's seven figures ----------------------------------------------------

def _one_cycle(result):
    """Samples of the first cycle of the periodic reference (all, if shorter)."""
    return result.t <= result.t[0] + result.scenario.trajectory.cycle_time


@_styled
def angles_figure(result):
    """Joint angles ``q1, q2`` [rad] and the desired ``q_d`` vs time [s].

    One axes (as the seed's figure 1); the desired angles are the black
    dashed lines drawn over the real ones.
    """
    fig, (ax,) = _figure()
    for joint in range(2):
        _joint_line(ax, result.t, result.q[joint], joint, f"$q_{joint + 1}$")
    for joint in range(2):
        _desired_line(ax, result.t, result.q_desired[joint],
                      "desired $q_d$" if joint == 0 else "_nolegend_")
    ax.set_ylabel("joint angle $q$ [rad]")
    _time_axis(ax, result)
    ax.set_title(figure_title("Joint angles", result))
    _legend(ax)
    return fig


@_styled
def velocities_figure(result):
    """Joint rates ``dq1``, ``dq2`` [rad/s] against ``dq_d``, one panel each."""
    fig, axes = _figure(2, 1, size=(8.0, 5.6), sharex=True)
    for joint, ax in enumerate(axes):
        n = joint + 1
        _joint_line(ax, result.t, result.dq[joint], joint, rf"$\dot q_{n}$")
        _desired_line(ax, result.t, result.dq_desired[joint],
                      rf"desired $\dot q_{{d{n}}}$")
        ax.set_ylabel(rf"$\dot q_{n}$ [rad/s]")
        _time_axis(ax, result)
        _legend(ax)
    axes[0].set_xlabel("")
    fig.suptitle(figure_title("Joint velocities", result))
    return fig


@_styled
def phase_figure(result):
    """Phase planes ``q1-dq1`` and ``q2-dq2`` with the desired orbit.

    The real trajectory starts at the open circle (``x0``) and spirals onto
    the desired ellipse (dashed, one cycle of the reference).
    """
    fig, axes = _figure(1, 2, size=(9.0, 4.8))
    cycle = _one_cycle(result)
    for joint, ax in enumerate(axes):
        n = joint + 1
        _joint_line(ax, result.q[joint], result.dq[joint], joint,
                    rf"real $(q_{n}, \dot q_{n})$")
        _desired_line(ax, result.q_desired[joint, cycle],
                      result.dq_desired[joint, cycle], "desired")
        _start_marker(ax, result.q[joint, :1], result.dq[joint, :1])
        ax.set_xlabel(f"$q_{n}$ [rad]")
        ax.set_ylabel(rf"$\dot q_{n}$ [rad/s]")
        ax.set_title(f"joint {n}")
        _legend(ax, "below")
    fig.suptitle(figure_title("Phase planes", result))
    return fig


def _start_marker(ax, x, y, label="start $x_0$"):
    return ax.plot(x, y, linestyle="none", marker="o", markersize=7,
                   markerfacecolor="white", markeredgecolor="black",
                   label=label, zorder=4)[0]


def _tool_axes(ax, result):
    from matplotlib.ticker import MaxNLocator

    # The seed's axes: x [m] across, time [s] into the page, y [m] up; its
    # view([2, -0.8, 1]) is azimuth -22 deg, elevation 25 deg here.
    ax.set_xlabel("tool $x$ [m]", labelpad=10)
    ax.set_ylabel(_TIME_LABEL, labelpad=8)
    ax.set_zlabel("tool $y$ [m]", labelpad=8)
    ax.set_ylim(0.0, _end_time(result))
    ax.set_box_aspect((1.0, 1.9, 1.0), zoom=1.0)
    ax.view_init(elev=25, azim=-22)
    ax.tick_params(labelsize=8, pad=2)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    # 3-D axes keep a margin of their own; use the whole figure below the title.
    ax.set_position((-0.02, -0.03, 0.95, 0.97))


@_styled
def tool_desired_figure(result):
    """The desired tool path in 3-D: axes ``(x [m], time [s], y [m])``."""
    fig, ax = _figure_3d()
    x_d, y_d = result.tool_desired
    ax.plot(x_d, result.t, y_d, label="desired tool path", **DESIRED_STYLE)
    _tool_axes(ax, result)
    fig.suptitle(figure_title("Desired tool path", result))
    ax.legend(loc="upper left", bbox_to_anchor=(0.02, 0.93))
    return fig


@_styled
def tool_path_figure(result):
    """The real tool path against the desired one, 3-D ``(x, time, y)``."""
    fig, ax = _figure_3d()
    x, y = result.tool
    x_d, y_d = result.tool_desired
    ax.plot(x, result.t, y, label="real tool path", **TOOL_STYLE)
    ax.plot(x_d, result.t, y_d, label="desired", **DESIRED_STYLE)
    _tool_axes(ax, result)
    fig.suptitle(figure_title("Real tool path against the desired one", result))
    ax.legend(loc="upper left", bbox_to_anchor=(0.02, 0.93))
    return fig


@_styled
def torques_figure(result):
    """Joint torques ``tau1, tau2`` [N m] vs time.

    The dashed lines are the inverse-dynamics torque of the desired motion
    (:func:`nominal_torque`), what a perfect tracker would apply.
    """
    fig, (ax,) = _figure()
    for joint in range(2):
        _joint_line(ax, result.t, result.tau[joint], joint, rf"$\tau_{joint + 1}$")
    nominal = nominal_torque(result)
    for joint in range(2):
        _desired_line(ax, result.t, nominal[joint],
                      "inverse dynamics\nalong $q_d$" if joint == 0 else "_nolegend_")
    ax.set_ylabel(r"joint torque $\tau$ [N m]")
    _time_axis(ax, result)
    ax.set_title(figure_title("Joint torques", result))
    _legend(ax)
    return fig


def _magnitude(signal):
    # Exact zeros have no place on a log axis; mask them instead of
    # inventing a floor.
    return np.ma.masked_equal(np.abs(signal), 0.0)


@_styled
def errors_figure(result, log=False):
    """Tracking errors ``e = q_d - q`` [rad] vs time.

    Parameters
    ----------
    result : SimulationResult
    log : bool
        Plot ``|e|`` on a logarithmic axis (shows the steady-state level,
        which the initial error of 0.1 rad hides on a linear axis).
    """
    fig, (ax,) = _figure()
    for joint in range(2):
        n = joint + 1
        if log:
            _joint_line(ax, result.t, _magnitude(result.e[joint]), joint, f"$|e_{n}|$")
        else:
            _joint_line(ax, result.t, result.e[joint], joint,
                        f"$e_{n} = q_{{d{n}}} - q_{n}$")
    if log:
        ax.set_yscale("log")
        ax.set_ylabel("tracking error $|e|$ [rad]")
    else:
        ax.axhline(0.0, color="black", linewidth=0.8, zorder=1)
        ax.set_ylabel("tracking error $e = q_d - q$ [rad]")
    _time_axis(ax, result)
    ax.set_title(figure_title("Tracking errors", result))
    _legend(ax)
    return fig


# -- one page per run, and the comparison ----------------------------------------

def error_norm(result):
    """``||e|| = sqrt(e1^2 + e2^2)`` [rad] per sample, shape ``(N,)``."""
    return np.hypot(result.e[0], result.e[1])


def _metrics_text(result):
    m = result.metrics()
    return (f"max |e| = {m['max_error']:.3g} rad (second half: "
            f"{m['max_error_last_half']:.3g} rad),  RMS e = {m['rms_error']:.3g} rad,  "
            f"peak |tau| = {m['peak_torque'][0]:.3g}, {m['peak_torque'][1]:.3g} N m")


@_styled
def summary_figure(result):
    """One page of a run: angles, error norm (log), torques, tool path.

    The title gives the law's formula and the headline numbers of
    :meth:`SimulationResult.metrics`.
    """
    fig, axes = _figure(2, 2, size=(11.0, 7.6))
    angles, errors, torques, path = axes
    for joint in range(2):
        _joint_line(angles, result.t, result.q[joint], joint, f"$q_{joint + 1}$")
    for joint in range(2):
        _desired_line(angles, result.t, result.q_desired[joint],
                      "desired" if joint == 0 else "_nolegend_")
    angles.set_ylabel("joint angle $q$ [rad]")
    _time_axis(angles, result)
    angles.set_title("joint angles")
    _legend(angles)

    errors.plot(result.t, np.ma.masked_equal(error_norm(result), 0.0),
                color="black", linewidth=1.3, label=r"$\|e\|$")
    errors.set_yscale("log")
    errors.set_ylabel(r"error norm $\|e\| = \sqrt{e_1^2 + e_2^2}$ [rad]")
    _time_axis(errors, result)
    errors.set_title("tracking error (log scale)")

    for joint in range(2):
        _joint_line(torques, result.t, result.tau[joint], joint, rf"$\tau_{joint + 1}$")
    torques.set_ylabel(r"joint torque $\tau$ [N m]")
    _time_axis(torques, result)
    torques.set_title("joint torques")
    _legend(torques)

    x, y = result.tool
    cycle = _one_cycle(result)
    x_d, y_d = result.tool_desired[:, cycle]
    path.plot(x, y, label="real", **TOOL_STYLE)
    path.plot(x_d, y_d, label="desired", **DESIRED_STYLE)
    _start_marker(path, x[:1], y[:1], "start")
    path.set_xlabel("tool $x$ [m]")
    path.set_ylabel("tool $y$ [m]")
    path.set_title("tool path in the plane (axes not to scale)")
    _legend(path, "center left")

    fig.suptitle(f"{figure_title('Summary', result)}\n"
                 f"{result.law.formula}\n{_metrics_text(result)}")
    return fig


@_styled
def comparison_errors_figure(results, log=False):
    """The laws' tracking errors on shared axes, one panel per joint.

    Parameters
    ----------
    results : iterable of SimulationResult
        Typically the four laws on one scenario.
    log : bool
        Plot ``|e|`` on a logarithmic axis.
    """
    results = list(results)
    fig, axes = _figure(2, 1, size=(8.0, 7.0), sharex=True, sharey=True)
    for joint, ax in enumerate(axes):
        n = joint + 1
        for result in results:
            law = result.law
            label = f"{law.name}: {law.title}"
            if result.diverged:
                label += f", diverged at t = {result.diverged_at:.3g} s"
            signal = _magnitude(result.e[joint]) if log else result.e[joint]
            ax.plot(result.t, signal, label=label, **LAW_STYLES.get(law.name, {}))
        if log:
            ax.set_yscale("log")
        else:
            ax.axhline(0.0, color="black", linewidth=0.8, zorder=1)
        ax.set_ylabel(f"$|e_{n}|$ [rad]" if log else
                      f"$e_{n} = q_{{d{n}}} - q_{n}$ [rad]")
        ax.set_title(f"joint {n}")
        ax.set_xlim(0.0, max((_end_time(r) for r in results), default=1.0))
    axes[-1].set_xlabel(_TIME_LABEL)
    _legend(axes[-1], "below", ncols=2)
    scale = "log scale" if log else "linear scale"
    fig.suptitle(f"Tracking error by control law ({scale})")
    return fig


#: File-name suffix used by the command line -> figure function, in order.
FIGURES = {
    "angles": angles_figure,
    "velocities": velocities_figure,
    "phase": phase_figure,
    "tool_desired": tool_desired_figure,
    "tool_path": tool_path_figure,
    "torques": torques_figure,
    "errors": errors_figure,
    "summary": summary_figure,
}


def save_figure(fig, path, format=None, dpi=150):
    """Write `fig` to `path` atomically (temporary name, then rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    format : str, optional
        ``"png"``, ``"pdf"``, ``"svg"``, ...; default: the suffix of `path`.
        Passed to ``savefig`` explicitly, because the temporary name's
        suffix says nothing about the format.
    dpi : float
        Resolution of raster formats [dots per inch].
    """
    path = Path(path)
    format = format or path.suffix.lstrip(".") or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=format, dpi=dpi)
    return path
