"""One palette, one way to title, make and save a figure (twolink_ctl.plotting.style)."""

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
from PIL import Image  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl.plotting import style  # noqa: E402


def _key(s):
    return s["color"], str(s["linestyle"])


def test_every_built_in_law_has_its_own_fixed_style():
    styles = [style.law_style(name) for name in tc.LAWS]
    assert len({_key(s) for s in styles}) == len(tc.LAWS)
    assert set(tc.LAWS) <= set(style.LAW_STYLES)
    assert style.law_style(tc.LAWS["ct"]) == style.LAW_STYLES["ct"]


@pytest.fixture
def registered():
    """Two laws a student registers after import, removed afterwards."""
    base = tc.LAWS["pd"]
    laws = [tc.register_law(tc.Law(f"student-{k}", base.torque, base.reads)) for k in (1, 2)]
    yield laws
    for law in laws:
        del tc.LAWS[law.name]


def test_a_law_registered_later_gets_a_style_no_built_in_law_has(registered):
    built_in = {_key(style.law_style(name)) for name in style.LAW_STYLES}
    first, second = (style.law_style(law) for law in registered)
    assert _key(first) not in built_in and _key(second) not in built_in
    assert _key(first) != _key(second)
    assert style.law_style(registered[0].name) == first          # by name too, stable


def test_an_unregistered_law_gets_the_same_style_every_time():
    base = tc.LAWS["pd"]
    loose = tc.Law("from-a-file", base.torque, base.reads)
    assert style.law_style(loose) == style.law_style(tc.Law("from-a-file", base.torque,
                                                             base.reads))
    assert _key(style.law_style(loose)) not in {_key(s) for s in style.LAW_STYLES.values()}


def test_distinct_styles_never_repeat_within_one_figure():
    names = ["pid"] * 4 + ["ct", "ct", "pd"] + ["x", "y", "z"]
    styles = style.distinct_styles(names)
    assert len({_key(s) for s in styles}) == len(names) == len(style.PALETTE)
    assert styles[0] == style.LAW_STYLES["pid"] and styles[4] == style.LAW_STYLES["ct"]


def test_relevant_changes_leave_out_solver_settings_and_unused_gains():
    scenario = tc.Scenario(ki=2000.0, kp=400.0, tf=3.0, samples=50, method="RK45")
    assert style.relevant_changes(scenario, "pid") == {"gains.kp": 400.0, "gains.ki": 2000.0}
    assert style.relevant_changes(scenario, "ct") == {"gains.kp": 400.0}


@pytest.mark.parametrize("changes,text", [
    ({"gains.kv": 40.0}, "Kv = 40"),
    ({"model.m2": 1.5, "arm.a1": 1.2}, "model m2 = 1.5 kg, a1 = 1.2 m"),
    ({"initial_state.q": [0.2, 0.0]}, "q(0) = (0.2, 0) rad"),
    ({"trajectory.kind": "quintic", "trajectory.duration": 2.0},
     "trajectory quintic, duration = 2 s"),
    ({"actuators.tau_max": [30.0, 10.0]}, "tau_max = (30, 10) N m"),
    ({"control.mode": "x"}, "control.mode = x"),
])
def test_changes_read_as_words_with_units(changes, text):
    assert style.describe_changes(changes) == text


def test_a_title_names_the_law_the_changes_and_where_the_run_stopped():
    result = tc.simulate("pid", ki=1e6, tf=2.0, samples=201)
    title = style.figure_title("Joint angles", result)
    first, note, stop = title.split("\n")
    assert first == "Joint angles, law pid (PID + gravity)"
    assert note == "not Example 3.4-1: Ki = 1e+06"
    assert stop == f"diverged at t = {result.diverged_at:.3g} s: run stopped there"
    assert style.end_time(result) == result.diverged_at


def test_a_long_note_is_wrapped():
    scenario = tc.Scenario(kp=400.0, kv=40.0, ki=3000.0, x0=(0.2, 0.1, 0.0, 0.0),
                           arm=tc.ArmParams(m1=1.5, m2=2.5, a1=1.2, a2=0.8))
    note = style.scenario_note(scenario, "pid")
    result = tc.simulate("pid", scenario, tf=0.2, samples=3)
    lines = style.figure_title("Phase planes", result).split("\n")
    assert "\n".join(lines[1:]).replace("\n", " ") == note
    assert max(len(line) for line in lines) <= 72


def test_save_figure_writes_at_the_one_dpi(tmp_path):
    fig, (ax,) = style.new_figure(size=(3.0, 2.0))
    ax.plot([0, 1], [0, 1])
    path = style.save_figure(fig, tmp_path / "a.png", metadata={"Source": "test"})
    with Image.open(path) as image:
        assert image.size == (3 * style.DPI, 2 * style.DPI)
        assert image.info["Source"] == "test"
    with pytest.raises(ValueError, match="dpi must be a positive number"):
        style.save_figure(fig, tmp_path / "b.png", dpi=0)
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_log_axis_labels_few_decades_and_no_minor_ticks_between():
    fig, (ax,) = style.new_figure()
    ax.plot(np.linspace(0, 1, 50), np.logspace(-16, -1, 50))
    style.log_axis(ax.yaxis)
    fig.canvas.draw()
    low, high = ax.get_ylim()
    majors = [t for t in ax.get_yticks() if low <= t <= high]
    assert ax.get_yscale() == "log" and 3 <= len(majors) <= 9
    minors = [t for t in ax.yaxis.get_minorticklocs() if low <= t <= high]
    mantissas = {round(t / 10 ** np.floor(np.log10(t)), 6) for t in minors}
    assert mantissas <= {2.0, 5.0}


def _inside(box, page):
    return (page.x0 - 1 <= box.x0 and box.x1 <= page.x1 + 1
            and page.y0 - 1 <= box.y0 and box.y1 <= page.y1 + 1)


def test_the_layout_keeps_every_label_legend_and_title_on_the_page(tmp_path):
    """A 2 x 2 grid with wide tick labels, legends beside and below, a long title."""
    fig, axes = style.new_figure(2, 2, size=(9.0, 6.0))
    for k, ax in enumerate(axes):
        ax.plot(np.linspace(0, 10, 50), np.linspace(-0.123456, 123456.0 * k, 50),
                label="a rather long legend label")
        ax.set_xlabel("time $t$ [s]")
        ax.set_ylabel("a value $v$ [units]")
        ax.set_title(f"panel {k}\nin two lines")
    style.legend_outside(axes[1])
    style.legend_outside(axes[2], "below")
    fig.suptitle("A figure title\nof two lines\nand a third")
    style.save_figure(fig, tmp_path / "grid.png")
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    frames = [ax.get_window_extent(renderer) for ax in axes]
    for ax, frame in zip(axes, frames):
        assert _inside(ax.get_tightbbox(renderer), page), ax.get_title()
    # No axes' labels run into a neighbour's frame.
    for k, ax in enumerate(axes):
        box = ax.get_tightbbox(renderer)
        for j, other in enumerate(frames):
            if j != k:
                overlap_x = min(box.x1, other.x1) - max(box.x0, other.x0)
                overlap_y = min(box.y1, other.y1) - max(box.y0, other.y0)
                assert overlap_x <= 1 or overlap_y <= 1, (k, j)
    top_of_axes = max(frame.y1 for frame in frames)
    assert fig.get_suptitle() and fig._suptitle.get_window_extent(renderer).y0 >= top_of_axes
    # The layout engine is back after saving, for a later draw or save.
    assert isinstance(fig.get_layout_engine(), matplotlib.layout_engine.ConstrainedLayoutEngine)


def test_a_run_stopped_by_its_budget_says_so_and_ends_its_time_axis_there():
    result = tc.simulate("pid", max_steps=300)
    assert result.status == "stopped" and not result.diverged
    title = style.figure_title("Joint angles", result)
    assert f"stopped at t = {result.t[-1]:.3g} s: the solver is taking very small steps" \
        in title.replace("\n", " ")
    assert style.end_time(result) == result.t[-1] < result.scenario.tf


@pytest.mark.parametrize("output", ["path", "agg"])
def test_the_shared_mathtext_parser_parses_as_the_renderers_own_does(output):
    # matplotlib's Agg renderer parses formulas to paths from 3.11 and to
    # images before: the shared parser must give what the renderer expects.
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    from twolink_ctl.plotting import formulas

    class Renderer(RendererAgg):
        pass

    fig = style.new_figure()[0]
    renderer = Renderer(100, 100, 100)
    own = renderer.mathtext_parser = MathTextParser(output)
    fig.canvas.get_renderer = lambda: renderer
    formulas.share_mathtext(fig)
    shared = renderer.mathtext_parser
    assert shared is not own
    prop = FontProperties(size=10)
    first = shared.parse(r"$\dot q_1$", 100, prop)
    expected = own.parse(r"$\dot q_1$", 100, prop)
    assert type(first) is type(expected)
    assert (first.width, first.height, first.depth) == (expected.width, expected.height,
                                                        expected.depth)
    assert shared.parse(r"$\dot q_1$", 100, prop) is first         # parsed once
    other = Renderer(100, 100, 100)
    other.mathtext_parser = MathTextParser(output)
    fig.canvas.get_renderer = lambda: other
    formulas.share_mathtext(fig)
    assert other.mathtext_parser is shared                          # one per kind
