"""Figures of one simulation run: one small function per figure.

Each function takes a :class:`~twolink_ctl.SimulationResult` and returns a
:class:`matplotlib.figure.Figure` (see :mod:`.style` for how figures are
made).  The first seven are the original MATLAB solution's figures,
corrected:

=========================  ===================================================
function                   what it shows
=========================  ===================================================
:func:`angles_figure`      ``q1, q2`` against the desired ``q_d`` vs time
:func:`velocities_figure`  ``dq1``, ``dq2`` against ``dq_d`` (two panels)
:func:`phase_figure`       phase planes ``q1-dq1``, ``q2-dq2`` with the desired
                           orbit
:func:`tool_desired_figure`  the desired tool path in 3-D, axes (x, time, y)
:func:`tool_path_figure`   the real tool path against the desired one, 3-D
:func:`torques_figure`     joint torques (applied, and commanded where a torque
                           limit cuts them), with the inverse-dynamics torque
                           of the desired motion for reference
:func:`errors_figure`      tracking errors ``e = q_d - q``, and ``|e|`` on a
                           log scale where the errors span decades
=========================  ===================================================

plus :func:`summary_figure` (a one-page dashboard of one run).
:data:`FIGURES` maps the file-name suffix the command line uses to each
function, and :func:`save_run_figures` draws and writes any of them.

Every title names the law, says what differs from Example 3.4-1 and where
a run stopped early (:func:`~.style.figure_title`).

Examples
--------
>>> import twolink_ctl as tc
>>> from twolink_ctl.plotting import run
>>> result = tc.simulate("pid", tf=2.0, samples=201)
>>> fig = run.angles_figure(result)
>>> fig.axes[0].get_title()
'Joint angles, law pid (PID + gravity)'
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..dynamics import mass_matrix, nonlinear_torque
from .states import has_law_states, law_states_figure
from .style import (DESIRED_STYLE, JOINT_STYLES, TIME_LABEL, TOOL_STYLE, checked_figure_names,
                    end_time, figure_title, legend_outside, log_axis, new_figure, new_figure_3d,
                    save_figure, sparse_ticks, styled)

__all__ = [
    "FIGURES", "angles_figure", "velocities_figure", "phase_figure",
    "tool_desired_figure", "tool_path_figure", "torques_figure", "errors_figure",
    "summary_figure", "save_run_figures", "figures_of", "figure_function",
    "OPTIONAL_FIGURES", "nominal_torque", "error_norm",
    "spans_decades", "limit_active", "one_cycle", "figure_groups", "RELATIVE_COST",
]

#: Markers per joint curve: enough to tell the joints apart, few enough
#: not to hide the line.
_MARKERS_PER_LINE = 12

#: The errors figure adds a log-scale panel when the error falls by more
#: than this factor from its largest value to its largest over the second
#: half of the run (two decades).
DECADES_FACTOR = 100.0


# -- shared pieces -------------------------------------------------------------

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
    """Time on x: the scenario's horizon, or up to where the run stopped.

    At most six intervals on a linear y axis: enough to read a value off,
    few enough to draw cheaply.
    """
    ax.set_xlim(0.0, end_time(result))
    ax.set_xlabel(TIME_LABEL)
    if ax.get_yscale() == "linear":
        sparse_ticks(ax.yaxis, 6)


def _start_marker(ax, x, y, label="start $x_0$"):
    return ax.plot(x, y, linestyle="none", marker="o", markersize=7,
                   markerfacecolor="white", markeredgecolor="black",
                   label=label, zorder=4)[0]


def one_cycle(result):
    """Samples of the first cycle of a periodic reference, as a boolean mask.

    A reference without a cycle (``trajectory.cycle_time`` is None, e.g. a
    point-to-point move) is shown over the whole run.
    """
    cycle = getattr(result.scenario.trajectory, "cycle_time", None)
    if cycle is None or not len(result.t):
        return np.ones(len(result.t), dtype=bool)
    return result.t <= result.t[0] + cycle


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


def error_norm(result):
    """``||e|| = sqrt(e1^2 + e2^2)`` [rad] per sample, shape ``(N,)``."""
    return np.hypot(result.e[0], result.e[1])


def _magnitude(signal):
    # Exact zeros have no place on a log axis; mask them instead of
    # inventing a floor.
    return np.ma.masked_equal(np.abs(signal), 0.0)


def spans_decades(result, factor=DECADES_FACTOR):
    """Whether ``max |e|`` exceeds ``factor`` times ``max |e|`` over the second half.

    Then a linear axis shows the start and hides the steady error: ``ct``
    and ``ct-gravity`` look the same on it, though their steady errors
    differ by several decades.
    """
    if not len(result.t):
        return False
    magnitude = np.abs(result.e)
    late = magnitude[:, result.t >= result.t[-1] / 2]
    largest = float(magnitude.max())
    return largest > 0 and largest > factor * float(late.max())


def limit_active(result):
    """Where the torque limit cuts the torque: boolean ``(2, N)``, or None.

    None without a limit (``scenario.tau_max`` absent or None).  With the
    commanded torque ``result.tau_cmd`` known, the limit is active where
    ``|tau_cmd| > tau_max``; otherwise where the applied torque sits at the
    limit.
    """
    tau_max = getattr(result.scenario, "tau_max", None)
    if tau_max is None:
        return None
    limit = np.asarray(tau_max, dtype=float).reshape(2, 1)
    commanded = getattr(result, "tau_cmd", None)
    if commanded is not None:
        return np.abs(np.asarray(commanded)) > limit
    return np.abs(result.tau) >= limit * (1 - 1e-9)


#: The strips that mark where each joint's limit is active [axes fraction],
#: and the dash-dot of the limits (the commanded torques are dotted).
_LIMIT_STRIPS = ((0.0, 0.035), (0.035, 0.07))
_LIMIT_LINE = (0, (7, 2, 1.5, 2))

#: A commanded torque more than this many times the limit is drawn off the
#: scale: the axis keeps to the applied torque, which a wound-up integrator
#: would otherwise flatten to a line.
OFF_SCALE = 3.0


def _draw_torques(ax, result):
    """Applied torque, and where a limit is set, commanded torque and the limit."""
    commanded = getattr(result, "tau_cmd", None)
    active = limit_active(result)
    tau_max = getattr(result.scenario, "tau_max", None)
    # A digital controller's torque is held between its samples: steps.
    period = getattr(result.scenario, "sample_period", None)
    held = {} if period is None else {"drawstyle": "steps-post"}
    for joint in range(2):
        n = joint + 1
        label = rf"applied $\tau_{n}$" if tau_max is not None else rf"$\tau_{n}$"
        if period is not None:
            label += f" (held, T = {period:g} s)"
        _joint_line(ax, result.t, result.tau[joint], joint, label, **held)
    if tau_max is None:
        return
    limit = max(float(v) for v in tau_max)
    if commanded is not None:
        commanded = np.asarray(commanded)
        peak = float(np.max(np.abs(commanded))) if commanded.size else 0.0
        off_scale = peak > OFF_SCALE * limit
        for joint in range(2):
            n = joint + 1
            label = rf"commanded $\tau_{{cmd,{n}}}$"
            if off_scale:
                label += f"\n(up to {np.max(np.abs(commanded[joint])):.3g} N m)"
            ax.plot(result.t, commanded[joint], color=JOINT_STYLES[joint]["color"],
                    linewidth=1.0, linestyle=(0, (1, 1.2)), label=label, zorder=2)
        if off_scale:
            applied = float(np.max(np.abs(result.tau))) if result.tau.size else limit
            ax.set_ylim(-1.25 * max(limit, applied), 1.25 * max(limit, applied))
    for joint in range(2):
        color = JOINT_STYLES[joint]["color"]
        # Where the limit is active: a strip of the joint's own along the
        # foot of the axes (joint 1 lowest), so the two never overlap.
        low, high = _LIMIT_STRIPS[joint]
        ax.fill_between(result.t, low, high, where=active[joint], step="mid",
                        transform=ax.get_xaxis_transform(), color=color, alpha=0.55,
                        linewidth=0, label=f"limit active, joint {joint + 1} (strip)")
        for sign in (1, -1):
            ax.axhline(sign * tau_max[joint], color=color, linewidth=1.0,
                       linestyle=_LIMIT_LINE, zorder=1,
                       label=f"limit ±{tau_max[joint]:g} N m, joint {joint + 1}"
                       if sign > 0 else "_nolegend_")


# -- the original's seven figures --------------------------------------------------

@styled
def angles_figure(result):
    """Joint angles ``q1, q2`` [rad] and the desired ``q_d`` vs time [s].

    One axes (as the original's figure 1); the desired angles are the black
    dashed lines drawn over the real ones.
    """
    fig, (ax,) = new_figure()
    for joint in range(2):
        _joint_line(ax, result.t, result.q[joint], joint, f"$q_{joint + 1}$")
    for joint in range(2):
        _desired_line(ax, result.t, result.q_desired[joint],
                      "desired $q_d$" if joint == 0 else "_nolegend_")
    ax.set_ylabel("joint angle $q$ [rad]")
    _time_axis(ax, result)
    ax.set_title(figure_title("Joint angles", result))
    legend_outside(ax)
    return fig


@styled
def velocities_figure(result):
    """Joint rates ``dq1``, ``dq2`` [rad/s] against ``dq_d``, one panel each."""
    fig, axes = new_figure(2, 1, size=(8.0, 5.6), sharex=True)
    for joint, ax in enumerate(axes):
        n = joint + 1
        _joint_line(ax, result.t, result.dq[joint], joint, rf"$\dot q_{n}$")
        _desired_line(ax, result.t, result.dq_desired[joint],
                      rf"desired $\dot q_{{d{n}}}$")
        ax.set_ylabel(rf"$\dot q_{n}$ [rad/s]")
        _time_axis(ax, result)
        legend_outside(ax)
    axes[0].set_xlabel("")
    fig.suptitle(figure_title("Joint velocities", result))
    return fig


@styled
def phase_figure(result):
    """Phase planes ``q1-dq1`` and ``q2-dq2`` with the desired orbit.

    The real trajectory starts at the open circle (``x0``) and approaches
    the desired orbit (dashed: one cycle of a periodic reference, the
    whole run otherwise).
    """
    fig, axes = new_figure(1, 2, size=(9.0, 4.8))
    cycle = one_cycle(result)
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
        # Half a figure wide: labels such as "-0.075" need room.
        sparse_ticks(ax.xaxis, 5)
        sparse_ticks(ax.yaxis, 6)
        legend_outside(ax, "below")
    fig.suptitle(figure_title("Phase planes", result))
    return fig


def _same_scale_x(x, y):
    """Limits for tool x that give it the scale of tool y, centred on the data.

    The arm of Example 3.4-1 is nearly straight, so the tool moves 12 mm in
    x and 0.45 m in y; autoscaled, x would be a 12 mm band that looks as
    wide as y's.  To scale, the path is what it is: mostly up and down.
    """
    span = max(float(np.ptp(x)), float(np.ptp(y)), 1e-3) * 1.1
    middle = (float(np.max(x)) + float(np.min(x))) / 2
    return middle - span / 2, middle + span / 2


def _tool_axes(ax, result, x, y):
    from matplotlib.ticker import MaxNLocator

    # The original's axes: x [m] across, time [s] into the page, y [m] up;
    # its view([2, -0.8, 1]) is azimuth -22 deg, elevation 25 deg here.
    ax.set_xlabel("tool $x$ [m]", labelpad=10)
    ax.set_ylabel(TIME_LABEL, labelpad=8)
    ax.set_zlabel("tool $y$ [m]", labelpad=8)
    ax.set_ylim(0.0, end_time(result))
    low, high = _same_scale_x(x, y)
    ax.set_xlim(low, high)
    ax.set_box_aspect((1.0, 1.9, 1.0), zoom=1.0)
    ax.view_init(elev=25, azim=-22)
    ax.tick_params(labelsize=8, pad=2)
    # The far end of x meets the time axis' start at the front corner: no x
    # tick in the last 30 % of the axis, whose label would sit on the "0".
    ticks = MaxNLocator(5).tick_values(low, high)
    ax.set_xticks(ticks[(ticks >= low) & (ticks <= high - 0.3 * (high - low))])


#: The title, the legend and the note of a 3-D figure: space between them,
#: and from the figure's edges [figure fraction].
_FRAME_GAP = 0.012


def _frame_3d(fig, ax, title):
    """Title on top, then the legend (left) and the scale note (right), the 3-D axes below.

    Each piece is measured and the next placed under it, so that a title of
    one line or four never runs into the legend or the note; the 3-D axes
    (which keep a margin of their own) take the rest of the figure.
    """
    heading = fig.suptitle(title, y=1 - _FRAME_GAP, va="top")
    height = fig.bbox.height
    # Agg canvases (and pyplot's interactive ones built on Agg) measure text;
    # any other canvas gets matplotlib's own renderer for the figure.
    measure = getattr(fig.canvas, "get_renderer", None)
    renderer = measure() if measure is not None else fig._get_renderer()

    def bottom(artist):
        return artist.get_window_extent(renderer).y0 / height

    top = bottom(heading) - _FRAME_GAP
    legend = fig.legend(*ax.get_legend_handles_labels(), loc="upper left",
                        bbox_to_anchor=(_FRAME_GAP, top), borderaxespad=0.0)
    note = fig.text(1 - 2 * _FRAME_GAP, top - _FRAME_GAP, "x and y to the same scale",
                    ha="right", va="top", fontsize=9, color="0.3")
    below = min(bottom(legend), bottom(note)) - _FRAME_GAP
    ax.set_position((-0.02, -0.03, 0.95, below + 0.03))
    return legend


@styled
def tool_desired_figure(result):
    """The desired tool path in 3-D: axes ``(x [m], time [s], y [m])``."""
    fig, ax = new_figure_3d()
    x_d, y_d = result.tool_desired
    ax.plot(x_d, result.t, y_d, label="desired tool path", **DESIRED_STYLE)
    _tool_axes(ax, result, x_d, y_d)
    _frame_3d(fig, ax, figure_title("Desired tool path", result))
    return fig


@styled
def tool_path_figure(result):
    """The real tool path against the desired one, 3-D ``(x, time, y)``."""
    fig, ax = new_figure_3d()
    x, y = result.tool
    x_d, y_d = result.tool_desired
    ax.plot(x, result.t, y, label="real tool path", **TOOL_STYLE)
    ax.plot(x_d, result.t, y_d, label="desired", **DESIRED_STYLE)
    _tool_axes(ax, result, np.concatenate([x, x_d]), np.concatenate([y, y_d]))
    _frame_3d(fig, ax, figure_title("Real tool path against the desired one", result))
    return fig


@styled
def torques_figure(result):
    """Joint torques ``tau1, tau2`` [N m] vs time.

    The torque the arm receives (``result.tau``); with a torque limit
    (``scenario.tau_max``), also the commanded torque ``result.tau_cmd``
    (dotted) where the result has it, the limits (dash-dot, in the legend)
    and, along the foot of the axes, one strip per joint where its limit is
    active.  A commanded torque far beyond the
    limit (a wound-up integral) is drawn off the scale, its peak given in
    the legend, so the applied torque stays readable.  The black dashed lines are the
    inverse-dynamics torque of the desired motion (:func:`nominal_torque`),
    what a perfect tracker would apply.
    """
    fig, (ax,) = new_figure()
    _draw_torques(ax, result)
    nominal = nominal_torque(result)
    for joint in range(2):
        _desired_line(ax, result.t, nominal[joint],
                      "inverse dynamics\nalong $q_d$" if joint == 0 else "_nolegend_")
    ax.set_ylabel(r"joint torque $\tau$ [N m]")
    _time_axis(ax, result)
    ax.set_title(figure_title("Joint torques", result))
    legend_outside(ax)
    return fig


def _linear_errors(ax, result):
    for joint in range(2):
        n = joint + 1
        _joint_line(ax, result.t, result.e[joint], joint, f"$e_{n} = q_{{d{n}}} - q_{n}$")
    ax.axhline(0.0, color="black", linewidth=0.8, zorder=1)
    ax.set_ylabel("tracking error $e = q_d - q$ [rad]")


def _log_errors(ax, result):
    for joint in range(2):
        _joint_line(ax, result.t, _magnitude(result.e[joint]), joint, f"$|e_{joint + 1}|$")
    log_axis(ax.yaxis)
    ax.set_ylabel("tracking error $|e|$ [rad]")


@styled
def errors_figure(result, log=None):
    """Tracking errors ``e = q_d - q`` [rad] vs time.

    Parameters
    ----------
    result : SimulationResult
    log : bool or None
        ``None`` (default): ``e`` on a linear axis, and below it ``|e|`` on
        a logarithmic one when the errors span decades
        (:func:`spans_decades`), where the linear axis shows only the start.
        ``True``: ``|e|`` on a logarithmic axis only; ``False``: linear only.
    """
    views = [_log_errors] if log else [_linear_errors]
    if log is None and spans_decades(result):
        views.append(_log_errors)
    fig, axes = new_figure(len(views), 1, size=(8.0, 4.4 if len(views) == 1 else 6.6),
                           sharex=True)
    for ax, view in zip(axes, views):
        view(ax, result)
        _time_axis(ax, result)
        legend_outside(ax)
    for ax in axes[:-1]:
        ax.set_xlabel("")
    axes[0].set_title(figure_title("Tracking errors", result))
    if len(axes) > 1:
        axes[1].set_title("the same on a log scale: the steady error", fontsize=10)
    return fig


# -- one page per run --------------------------------------------------------------

def _metrics_text(result):
    """The headline numbers, the steady error first (the start is the same for every law)."""
    m = result.metrics()
    return (f"second half: max |e| = {m['max_error_last_half']:.3g} rad;  whole run: "
            f"max |e| = {m['max_error']:.3g} rad, RMS e = {m['rms_error']:.3g} rad;  "
            f"peak |tau| = {m['peak_torque'][0]:.3g}, {m['peak_torque'][1]:.3g} N m")


@styled
def summary_figure(result):
    """One page of a run: angles, error norm (log), torques, tool path.

    The title gives the law's formula and the headline numbers of
    :meth:`SimulationResult.metrics`.
    """
    fig, axes = new_figure(2, 2, size=(11.0, 7.6))
    angles, errors, torques, path = axes
    for joint in range(2):
        _joint_line(angles, result.t, result.q[joint], joint, f"$q_{joint + 1}$")
    for joint in range(2):
        _desired_line(angles, result.t, result.q_desired[joint],
                      "desired" if joint == 0 else "_nolegend_")
    angles.set_ylabel("joint angle $q$ [rad]")
    _time_axis(angles, result)
    angles.set_title("joint angles")
    legend_outside(angles)

    errors.plot(result.t, np.ma.masked_equal(error_norm(result), 0.0),
                color="black", linewidth=1.3, label=r"$\|e\|$")
    log_axis(errors.yaxis)
    errors.set_ylabel(r"error norm $\|e\| = \sqrt{e_1^2 + e_2^2}$ [rad]")
    _time_axis(errors, result)
    errors.set_title("tracking error (log scale)")

    _draw_torques(torques, result)
    torques.set_ylabel(r"joint torque $\tau$ [N m]")
    _time_axis(torques, result)
    torques.set_title("joint torques")
    legend_outside(torques)

    x, y = result.tool
    x_d, y_d = result.tool_desired[:, one_cycle(result)]
    path.plot(x, y, label="real", **TOOL_STYLE)
    path.plot(x_d, y_d, label="desired", **DESIRED_STYLE)
    _start_marker(path, x[:1], y[:1], "start")
    path.set_xlabel("tool $x$ [m]")
    path.set_ylabel("tool $y$ [m]")
    spans = np.ptp(np.hstack([result.tool, result.tool_desired]), axis=1)
    if spans.min() > 0 and spans.max() / spans.min() < 4:
        # Comparable extents (a circle, say): draw the path to scale.
        path.set_aspect("equal", adjustable="datalim")
        path.set_title("tool path in the plane")
    else:
        path.set_title("tool path in the plane (axes not to scale)")
    sparse_ticks(path.xaxis, 4)
    legend_outside(path, "center left")

    fig.suptitle(f"{figure_title('Summary', result)}\n"
                 f"{result.law.formula}\n{_metrics_text(result)}")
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

#: Figures only some runs have: the controller's own states, for a law
#: with states of its own.
OPTIONAL_FIGURES = {"states": law_states_figure}


def figures_of(result, names=None):
    """The figures of `result` to draw: `names`, or every figure it has
    (:data:`FIGURES`, and ``"states"`` for a law with states of its own)."""
    if names is not None:
        return list(names)
    return list(FIGURES) + (["states"] if has_law_states(result) else [])


def figure_function(name):
    """The function that draws figure `name` (:data:`FIGURES`, :data:`OPTIONAL_FIGURES`)."""
    return FIGURES.get(name) or OPTIONAL_FIGURES[name]


#: What each figure costs to draw and write, relative to the joint angles
#: (measured on this project's machine): for splitting them between workers.
RELATIVE_COST = {"angles": 1.0, "velocities": 1.3, "phase": 1.6, "tool_desired": 1.1,
                 "tool_path": 1.1, "torques": 0.9, "errors": 0.9, "summary": 2.9}


def figure_groups(count, names=None):
    """`names` (default: every figure) in `count` groups of about equal cost.

    For drawing a run's figures in `count` worker processes, one
    :func:`save_run_figures` call per group.  Largest first, each to the
    group with the least so far.

    >>> for group in figure_groups(2):
    ...     print(group)
    ['summary', 'tool_desired', 'angles']
    ['phase', 'velocities', 'tool_path', 'torques', 'errors']
    """
    names = list(FIGURES) if names is None else list(names)
    groups, totals = [[] for _ in range(max(1, count))], [0.0] * max(1, count)
    for name in sorted(names, key=lambda n: -RELATIVE_COST.get(n, 1.0)):
        k = totals.index(min(totals))
        groups[k].append(name)
        totals[k] += RELATIVE_COST.get(name, 1.0)
    return [group for group in groups if group]


def save_run_figures(result, out_dir, fmt="png", names=None, log_errors=None,
                     on_error=None):
    """Draw and write figures of one run as ``OUT_DIR/LAW_NAME.FMT``.

    A pure function of its arguments, so that several calls (say, with the
    names split in two) can run in parallel worker processes.

    Parameters
    ----------
    result : SimulationResult
    out_dir : str or Path
        An existing folder.
    fmt : str
        ``"png"``, ``"pdf"``, ``"svg"``, ...
    names : iterable of str, optional
        Keys of :data:`FIGURES`, in the order to draw; all by default.
    log_errors : bool or None
        The ``log`` argument of :func:`errors_figure`.
    on_error : callable, optional
        ``on_error(path, err)`` is called for a file that cannot be written
        (an :class:`OSError`), and the other figures are still written;
        without it the error is raised.

    Returns
    -------
    list of Path
        The files written, in order.

    Examples
    --------
    >>> import tempfile, twolink_ctl as tc
    >>> result = tc.simulate("ct", tf=0.5, samples=51)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     [p.name for p in save_run_figures(result, folder, names=["angles", "errors"])]
    ['ct_angles.png', 'ct_errors.png']
    """
    names = figures_of(result, None if names is None else
                       checked_figure_names(names, {**FIGURES, **OPTIONAL_FIGURES}))
    written = []
    for name in names:
        fig = (FIGURES[name](result, log=log_errors) if name == "errors"
               else figure_function(name)(result))
        path = Path(out_dir) / f"{result.law.name}_{name}.{fmt}"
        try:
            save_figure(fig, path, format=fmt)
        except OSError as err:
            if on_error is None:
                raise
            on_error(path, err)
        else:
            written.append(path)
    return written
