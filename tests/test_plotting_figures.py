"""What a student sees in the figures of a run, checked on the artists (never on pixels).

Each test is one of the blemishes a reader met (issue 12): tick labels that
run into each other, comparison curves that look alike, titles that hide a
changed parameter, an error figure whose linear axis hides the steady
error, a 3-D axis autoscaled to a 12 mm band; and the torque figure of a
run with a torque limit (issue 13).
"""

import dataclasses
import itertools

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl import plotting  # noqa: E402
from twolink_ctl.plotting import compare, run  # noqa: E402

TF, SAMPLES = 2.0, 201


@pytest.fixture(scope="module")
def runs():
    """ct and ct-gravity, whose phase-plane ticks overlapped, and pid."""
    return {law: tc.simulate(law, tf=TF, samples=SAMPLES) for law in ("ct", "ct-gravity", "pid")}


def _titles(fig):
    texts = [ax.get_title() for ax in fig.axes]
    if fig._suptitle is not None:
        texts.append(fig._suptitle.get_text())
    return " ".join(texts)


def _overlaps(boxes, horizontal):
    """Pairs of neighbouring boxes (sorted along the axis) that overlap."""
    key = (lambda b: b.x0) if horizontal else (lambda b: b.y0)
    boxes = sorted(boxes, key=key)
    return [(a, b) for a, b in zip(boxes, boxes[1:])
            if (a.x1 > b.x0 if horizontal else a.y1 > b.y0)]


def _tick_label_boxes(ax, axis, renderer):
    """Window extents of the visible tick labels of `axis` ("x" or "y") inside `ax`."""
    labels = ax.get_xticklabels() if axis == "x" else ax.get_yticklabels()
    frame = ax.get_window_extent(renderer)
    boxes = []
    for label in labels:
        if not label.get_visible() or not label.get_text():
            continue
        box = label.get_window_extent(renderer)
        middle = (box.x0 + box.x1) / 2 if axis == "x" else (box.y0 + box.y1) / 2
        low, high = (frame.x0, frame.x1) if axis == "x" else (frame.y0, frame.y1)
        if low - 1 <= middle <= high + 1:
            boxes.append(box)
    return boxes


# -- tick labels ------------------------------------------------------------------

#: The figures with 2-D axes (the tool paths are 3-D).
PLANE_FIGURES = [name for name in run.FIGURES if not name.startswith("tool")]


def _check_tick_labels(fig, what):
    """No two tick labels of an axis overlap, and none leaves the page."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    for ax in fig.axes:
        for axis in ("x", "y"):
            boxes = _tick_label_boxes(ax, axis, renderer)
            assert not _overlaps(boxes, horizontal=axis == "x"), \
                f"{what}: {axis} tick labels overlap in {ax.get_title()!r}"
            for box in boxes:
                assert page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1, (what, axis, box)
                assert page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1, (what, axis, box)


@pytest.mark.parametrize("law,name", list(itertools.product(("ct", "ct-gravity"),
                                                             PLANE_FIGURES)))
def test_no_two_tick_labels_overlap(runs, law, name):
    """Issue 12: the phase planes of ct and ct-gravity printed "-0.100-0.075-0.050"."""
    _check_tick_labels(run.FIGURES[name](runs[law]), name)


@pytest.mark.parametrize("log", [False, True])
def test_no_two_tick_labels_overlap_in_the_comparison(runs, log):
    fig = plotting.comparison_errors_figure([runs["ct"], runs["ct-gravity"]], log=log)
    _check_tick_labels(fig, "comparison")


def test_the_phase_plane_has_few_enough_ticks_for_its_labels(runs):
    fig = run.phase_figure(runs["ct"])
    fig.canvas.draw()
    for ax in fig.axes:
        shown = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert 3 <= len(shown) <= 6


# -- comparison figures -------------------------------------------------------------

@pytest.fixture(scope="module")
def same_law_twice():
    """The first thing a student tries: one law with two sets of gains."""
    return [tc.simulate("pd-gravity", tf=TF, samples=SAMPLES),
            tc.simulate("pd-gravity", tf=TF, samples=SAMPLES, kp=400, kv=40)]


def _curves(ax):
    return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


def test_runs_of_one_law_are_labelled_and_styled_by_what_differs(same_law_twice):
    fig = plotting.comparison_errors_figure(same_law_twice)
    for ax in fig.axes:
        first, second = _curves(ax)
        assert first.get_label() == "pd-gravity: PD + gravity, no feed-forward, Kp = 100, Kv = 20"
        assert second.get_label() == "pd-gravity: PD + gravity, no feed-forward, Kp = 400, Kv = 40"
        assert first.get_color() != second.get_color()
    first, second = compare.run_styles(same_law_twice)
    assert str(first["linestyle"]) != str(second["linestyle"])
    legend = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert len(set(legend)) == 2


def test_comparison_labels_can_be_set(same_law_twice):
    fig = plotting.comparison_errors_figure(same_law_twice, labels=["soft", "stiff"])
    assert [line.get_label() for line in _curves(fig.axes[0])] == ["soft", "stiff"]
    with pytest.raises(ValueError, match="labels: 1 given for 2 runs"):
        plotting.comparison_errors_figure(same_law_twice, labels=["one"])


def test_what_every_run_shares_goes_into_the_title_not_the_labels():
    heavy = [tc.simulate(law, tf=0.5, samples=51, m2=1.5) for law in ("ct", "pid")]
    fig = plotting.comparison_errors_figure(heavy)
    assert "every run, not Example 3.4-1: m2 = 1.5 kg" in fig._suptitle.get_text()
    assert [line.get_label() for line in _curves(fig.axes[0])] == \
        ["ct: computed torque", "pid: PID + gravity"]


def test_a_law_that_ignores_a_gain_is_not_labelled_with_it():
    """ct does not use Ki: Ki differing between runs says nothing about ct's curve."""
    results = [tc.simulate("ct", tf=0.5, samples=51),
               tc.simulate("pid", tf=0.5, samples=51),
               tc.simulate("pid", tf=0.5, samples=51, ki=1000)]
    assert compare.run_labels(results) == [
        "ct: computed torque", "pid: PID + gravity, Ki = 500", "pid: PID + gravity, Ki = 1000"]
    styles = compare.run_styles(results)
    assert len({(s["color"], str(s["linestyle"])) for s in styles}) == 3
    assert styles[0] == plotting.law_style("ct")


def test_a_mismatched_model_labels_the_belief_not_the_arm():
    results = [tc.simulate("ct", tf=0.5, samples=51),
               tc.simulate("ct", tf=0.5, samples=51, model_m2=1.5)]
    assert compare.run_labels(results) == [
        "ct: computed torque, model m2 = 1 kg", "ct: computed torque, model m2 = 1.5 kg"]
    heavier_arm = [tc.simulate("ct", tf=0.5, samples=51),
                   tc.simulate("ct", tf=0.5, samples=51, m2=1.5)]
    # The controller then knows the heavier arm: the arm's key says it once.
    assert compare.run_labels(heavier_arm) == [
        "ct: computed torque, m2 = 1 kg", "ct: computed torque, m2 = 1.5 kg"]


def test_the_comparison_chooses_a_log_axis_where_the_errors_span_decades(runs):
    # ct's steady error is ~1e-5 rad at 2 s, its start 0.1 rad.
    assert plotting.comparison_errors_figure([runs["ct"], runs["pid"]]).axes[0] \
        .get_yscale() == "log"
    # pd-gravity with two gain sets: 0.1 rad down to ~2e-3 rad, under two decades.
    soft = tc.simulate("pd-gravity", tf=TF, samples=SAMPLES)
    assert plotting.comparison_errors_figure([soft]).axes[0].get_yscale() == "linear"


# -- titles say what is not Example 3.4-1 ---------------------------------------------

@pytest.mark.parametrize("name", list(run.FIGURES))
def test_every_title_states_a_changed_gain_and_a_mismatched_model(name):
    result = tc.simulate("pid", tf=0.5, samples=51, ki=2000, model_m2=1.5)
    text = _titles(run.FIGURES[name](result))
    assert "not Example 3.4-1:" in text
    assert "Ki = 2000" in text and "model m2 = 1.5 kg" in text


def test_a_gain_the_law_does_not_use_is_not_announced():
    result = tc.simulate("ct", tf=0.5, samples=51, ki=2000)
    assert "Example 3.4-1" not in _titles(run.angles_figure(result))


def test_lewis_own_scenario_gets_no_note(runs):
    assert "Example 3.4-1" not in _titles(run.angles_figure(runs["pid"]))


# -- the errors figure ------------------------------------------------------------------

def test_errors_get_a_log_panel_where_they_span_decades(runs):
    """ct-gravity's 4e-4 rad is invisible on the linear axis that its 0.1 rad start sets."""
    gravity = runs["ct-gravity"]
    e = gravity.e
    second_half = gravity.t >= gravity.t[-1] / 2
    assert np.abs(e).max() / np.abs(e[:, second_half]).max() > 100  # the premise
    linear, log = run.errors_figure(gravity).axes
    assert linear.get_yscale() == "linear" and log.get_yscale() == "log"
    assert log.get_shared_x_axes().joined(linear, log)
    np.testing.assert_array_equal(np.ma.getdata(log.get_lines()[0].get_ydata()),
                                  np.abs(e[0]))
    assert "log scale" in log.get_title()


def test_errors_stay_on_one_linear_axis_where_they_do_not(runs):
    pid = runs["pid"]
    e = pid.e
    assert np.abs(e).max() / np.abs(e[:, pid.t >= pid.t[-1] / 2]).max() < 100
    assert [ax.get_yscale() for ax in run.errors_figure(pid).axes] == ["linear"]
    assert [ax.get_yscale() for ax in run.errors_figure(runs["ct-gravity"], log=False).axes] \
        == ["linear"]
    assert [ax.get_yscale() for ax in run.errors_figure(runs["ct-gravity"], log=True).axes] \
        == ["log"]


# -- the 3-D tool figures ---------------------------------------------------------------

@pytest.mark.parametrize("name", ["tool_desired", "tool_path"])
def test_tool_x_is_drawn_to_the_scale_of_y_and_says_so(runs, name):
    result = runs["ct"]
    fig = run.FIGURES[name](result)
    (ax,) = fig.axes
    x, y = result.tool_desired
    assert np.ptp(x) < 0.02 and np.ptp(y) > 0.3          # the 12 mm band of issue 12
    low, high = ax.get_xlim()
    assert high - low >= np.ptp(y)
    assert low <= x.min() and x.max() <= high
    assert any("same scale" in text.get_text() for text in fig.texts)


@pytest.mark.parametrize("name", ["tool_desired", "tool_path"])
@pytest.mark.parametrize("change", [{}, {"trajectory": tc.Circle()}, {"payload": 0.5}])
def test_the_3d_title_legend_and_note_stand_apart(name, change):
    """A title of one line or four never runs into the legend or the scale note,
    and no x tick label sits on the time axis' "0" at the corner."""
    result = tc.simulate("pd" if change else "ct", tf=TF, samples=SAMPLES,
                         **change)
    fig = run.FIGURES[name](result)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    legend = fig.legends[0].get_window_extent(renderer)
    note = [t for t in fig.texts if "same scale" in t.get_text()][0].get_window_extent(renderer)
    for a, b in ((title, legend), (title, note), (legend, note)):
        assert not a.overlaps(b), (a, b)
    (ax,) = fig.axes
    page = fig.bbox

    def shown(axis):
        # The labels as drawn (get_ticklabels would move them back to 2-D);
        # 3-D axes keep labels of ticks outside the view, off the page.
        boxes = [t.label1.get_window_extent(renderer) for t in axis.majorTicks
                 if t.label1.get_visible() and t.label1.get_text()]
        return [b for b in boxes if page.x0 <= b.x0 and b.x1 <= page.x1
                and page.y0 <= b.y0 and b.y1 <= page.y1]

    ticks = shown(ax.xaxis) + shown(ax.yaxis)
    assert len(shown(ax.xaxis)) >= 2
    assert not [(a, b) for a, b in itertools.combinations(ticks, 2) if a.overlaps(b)]

    def gap(a, b):
        return np.hypot(max(b.x0 - a.x1, a.x0 - b.x1, 0), max(b.y0 - a.y1, a.y0 - b.y1, 0))

    # An x label beside the time axis' first one reads as one label (the
    # jammed "2.25 0" was 22 px away at 100 dpi).
    nearest = min(gap(a, b) for a in shown(ax.xaxis) for b in shown(ax.yaxis))
    assert nearest > 0.4 * fig.dpi, nearest


# -- a trajectory without a cycle -----------------------------------------------------------

def test_a_move_without_a_cycle_is_shown_whole_in_the_phase_plane():
    move = tc.Quintic(start=(0.0, 0.0), end=(0.3, -0.2), duration=1.0)
    result = tc.simulate("ct", tf=1.5, samples=151, trajectory=move, x0=(0.0, 0.0, 0.0, 0.0))
    assert move.cycle_time is None
    fig = run.phase_figure(result)
    desired = [line for line in fig.axes[0].get_lines() if line.get_label() == "desired"][0]
    np.testing.assert_array_equal(desired.get_xdata(), result.q_desired[0])
    summary = run.summary_figure(result)
    path = [line for line in summary.axes[3].get_lines() if line.get_label() == "desired"][0]
    assert len(path.get_xdata()) == len(result.t)


# -- torques with a limit ----------------------------------------------------------------

class _Limited:
    """A scenario with a torque limit: the real scenario plus ``tau_max``."""

    def __init__(self, scenario, tau_max):
        self._scenario, self.tau_max = scenario, tau_max

    def __getattr__(self, name):
        return getattr(self._scenario, name)


@pytest.fixture(scope="module")
def limited(runs):
    """pid's run with its torque cut at 30 and 12 N m, made by hand."""
    result = runs["pid"]
    tau_max = (30.0, 12.0)
    commanded = result.tau
    applied = np.clip(commanded, -np.array(tau_max)[:, None], np.array(tau_max)[:, None])
    return dataclasses.replace(result, scenario=_Limited(result.scenario, tau_max),
                               tau=applied, tau_cmd=commanded)


def _spans(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)
            and c.get_label().startswith("limit")]


def test_torques_show_applied_and_commanded_and_where_the_limit_cuts(limited):
    (ax,) = run.torques_figure(limited).axes
    for joint in range(2):
        n = joint + 1
        applied = [l for l in ax.get_lines() if l.get_label() == rf"applied $\tau_{n}$"][0]
        commanded = [l for l in ax.get_lines()
                     if l.get_label() == rf"commanded $\tau_{{cmd,{n}}}$"][0]
        np.testing.assert_array_equal(applied.get_ydata(), limited.tau[joint])
        np.testing.assert_array_equal(commanded.get_ydata(), limited.tau_cmd[joint])
        assert applied.get_color() == commanded.get_color()
        assert applied.get_linestyle() == "-" and commanded.get_linestyle() != "-"
    spans = _spans(ax)
    assert [s.get_label() for s in spans] == ["limit active, joint 1 (strip)",
                                              "limit active, joint 2 (strip)"]
    # Independently: where the commanded torque exceeds the limit.
    expect = np.abs(limited.tau_cmd) > np.array([[30.0], [12.0]])
    assert expect[0].any() and expect[1].any() and not expect.all()
    np.testing.assert_array_equal(run.limit_active(limited), expect)
    for joint, span in enumerate(spans):
        # Each shaded polygon covers only times where the limit is active.
        for path in span.get_paths():
            t_inside = path.vertices[:, 0]
            covered = limited.t[(limited.t >= t_inside.min()) & (limited.t <= t_inside.max())]
            k = np.searchsorted(limited.t, covered)
            assert expect[joint, k[1:-1]].all()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "limit active, joint 1 (strip)" in labels


def test_the_limits_are_in_the_legend_and_their_strips_never_overlap(limited):
    """The ±limit lines are named and drawn unlike the commanded torques; where each
    joint's limit is active is a strip of its own colour, the two strips apart."""
    fig = run.torques_figure(limited)
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "limit ±30 N m, joint 1" in labels and "limit ±12 N m, joint 2" in labels
    commanded = [l for l in ax.get_lines() if l.get_label().startswith("commanded")]
    limits = [l for l in ax.get_lines() if l.get_label().startswith("limit ±")]
    dashes = lambda lines: {str(l._unscaled_dash_pattern) for l in lines}  # noqa: E731
    assert dashes(limits).isdisjoint(dashes(commanded))
    fig.canvas.draw()
    bands = []
    for span in _spans(ax):
        to_axes = span.get_transform() - ax.transAxes
        ys = np.concatenate([to_axes.transform(p.vertices)[:, 1] for p in span.get_paths()])
        bands.append((ys.min(), ys.max()))
    (low1, high1), (low2, high2) = bands
    assert high1 <= low2 + 1e-9 or high2 <= low1 + 1e-9, bands
    assert max(high1, high2) <= 0.1          # along the foot, not over the curves


def test_torques_mark_the_limit_from_the_applied_torque_without_tau_cmd(limited):
    no_command = dataclasses.replace(limited, tau_cmd=None)
    np.testing.assert_array_equal(run.limit_active(no_command),
                                  np.abs(limited.tau_cmd) > np.array([[30.0], [12.0]]))
    (ax,) = run.torques_figure(no_command).axes
    assert len(_spans(ax)) == 2
    assert not [l for l in ax.get_lines() if "commanded" in l.get_label()]


def test_torques_without_a_limit_show_only_the_applied_torque(runs):
    (ax,) = run.torques_figure(runs["pid"]).axes
    assert run.limit_active(runs["pid"]) is None
    assert not _spans(ax)
    assert not [l for l in ax.get_lines() if "commanded" in l.get_label()]


def test_the_summary_marks_the_limit_too(limited):
    torques = run.summary_figure(limited).axes[2]
    assert len(_spans(torques)) == 2


# -- drawing and writing --------------------------------------------------------------------

def test_figures_are_plain_figures_not_pyplot_ones(runs):
    before = plt.get_fignums()
    fig = run.angles_figure(runs["pid"])
    assert type(fig) is Figure and plt.get_fignums() == before
    with plotting.pyplot_figures():
        shown = run.angles_figure(runs["pid"])
    assert shown.number in plt.get_fignums()
    plt.close(shown)


def test_save_run_figures_writes_the_names_asked_for(runs, tmp_path):
    paths = plotting.save_run_figures(runs["pid"], tmp_path, "png", names=["errors", "angles"])
    assert [p.name for p in paths] == ["pid_errors.png", "pid_angles.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pid_angles.png", "pid_errors.png"]
    from PIL import Image

    with Image.open(paths[1]) as image:   # 8 x 4.4 inches at the one DPI
        assert image.size == (8 * plotting.DPI, round(4.4 * plotting.DPI))
    with pytest.raises(ValueError, match="unknown figure 'angle'; the figures are angles"):
        plotting.save_run_figures(runs["pid"], tmp_path, names=["angle"])


def test_save_run_figures_goes_on_past_a_file_it_cannot_write(runs, tmp_path):
    (tmp_path / "pid_angles.png").mkdir()      # a folder in the way of one file
    problems = []
    paths = plotting.save_run_figures(runs["pid"], tmp_path, names=["angles", "errors"],
                                      on_error=lambda path, err: problems.append(path.name))
    assert [p.name for p in paths] == ["pid_errors.png"] and problems == ["pid_angles.png"]
    with pytest.raises(OSError):
        plotting.save_run_figures(runs["pid"], tmp_path, names=["angles"])
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_save_run_figures_default_is_every_figure_in_order(runs, tmp_path):
    paths = plotting.save_run_figures(runs["ct"], tmp_path)
    assert [p.name for p in paths] == [f"ct_{name}.png" for name in run.FIGURES]


def test_a_wound_up_command_is_drawn_off_the_scale_with_its_peak(limited):
    """A commanded torque 30 times the limit would flatten the applied torque to a line."""
    wound_up = dataclasses.replace(limited, tau_cmd=limited.tau_cmd * 30.0)
    (ax,) = run.torques_figure(wound_up).axes
    low, high = ax.get_ylim()
    applied = np.abs(wound_up.tau).max()
    assert high <= 1.25 * max(30.0, applied) + 1e-9 and low >= -1.25 * max(30.0, applied) - 1e-9
    labels = [line.get_label() for line in ax.get_lines() if "commanded" in line.get_label()]
    peak = np.abs(wound_up.tau_cmd[0]).max()
    assert labels[0] == "commanded $\\tau_{cmd,1}$" + f"\n(up to {peak:.3g} N m)"
    np.testing.assert_array_equal(
        [line for line in ax.get_lines() if line.get_label() == labels[0]][0].get_ydata(),
        wound_up.tau_cmd[0])


def test_torques_of_a_real_limited_run(runs):
    """With the torque limit of the model (issue 13), where it exists."""
    if "tau_max" not in {f.name for f in dataclasses.fields(tc.Scenario)}:
        pytest.skip("Scenario has no tau_max yet")
    result = tc.simulate("pid", tf=TF, samples=SAMPLES, tau_max=(30.0, 10.0))
    assert np.all(np.abs(result.tau) <= np.array([[30.0], [10.0]]) * (1 + 1e-12))
    (ax,) = run.torques_figure(result).axes
    assert [s.get_label() for s in _spans(ax)] == ["limit active, joint 1 (strip)",
                                                   "limit active, joint 2 (strip)"]
    assert "not Example 3.4-1: tau_max = (30, 10) N m" in ax.get_title()
