"""The analysis figures, checked on their artists: words, styles, ticks (issue 12)."""

import math

import numpy as np
import pytest

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import twolink_ctl as tc  # noqa: E402
from twolink_ctl import analysis  # noqa: E402
from twolink_ctl.plotting import JOINT_STYLES  # noqa: E402
from twolink_ctl.plotting import analysis as figures  # noqa: E402

TIMES = 8   # frozen times: enough for the figures' structure


@pytest.fixture(scope="module")
def analysed():
    return {law: analysis.analyze(law, times=TIMES)
            for law in ("ct", "ct-gravity", "pd-gravity", "pid")}


def _texts(fig):
    """Every piece of text the figure shows."""
    texts = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    return [t for t in texts if t]


# -- Bode -------------------------------------------------------------------------

@pytest.mark.parametrize("law", ["ct", "ct-gravity", "pd-gravity"])
def test_bode_says_infinite_gain_margin_in_words_never_nan(analysed, law):
    assert all(math.isinf(m.gain_margin) for m in analysed[law].margins.joints)  # the premise
    fig = figures.bode_figure(analysed[law])
    texts = _texts(fig)
    assert not [t for t in texts if "nan" in t.lower() or "inf dB" in t]
    subtitle = fig.axes[0].get_title()
    assert "infinite gain margin" in subtitle
    pm = analysed[law].margins.joints[0]
    assert f"Pm = {pm.phase_margin_deg:.4g}° at ω = {pm.gain_crossover_rad_s:.4g} rad/s" \
        in subtitle


def test_bode_states_pids_lower_gain_margin(analysed):
    joint = analysed["pid"].margins.joints[0]
    fig = figures.bode_figure(analysed["pid"])
    subtitle = fig.axes[0].get_title()
    expect_db = 20 * math.log10(joint.gain_margin)
    assert expect_db < 0
    assert f"lower gain margin {joint.gain_margin:.4g} ({expect_db:.2f} dB)" in subtitle
    assert f"at ω = {joint.phase_crossover_rad_s:.4g} rad/s" in subtitle


def _segments(ax):
    """The solid black vertical segments of an axes: ``{x: (y0, y1)}``."""
    return {round(float(line.get_xdata()[0]), 9): tuple(map(float, line.get_ydata()))
            for line in ax.get_lines()
            if line.get_color() == "k" and line.get_linestyle() == "-"
            and len(line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]}


@pytest.mark.parametrize("law", ["pid", "ct"])
def test_bode_marks_the_margins_the_analysis_computed(analysed, law):
    """As control.bode_plot marks them: a segment from the limit to the curve at each
    crossover, and the curves pass through the segments' ends."""
    fig = figures.bode_figure(analysed[law])
    magnitude, phase = fig.axes[:2]
    joint = analysed[law].margins.joints[0]
    on_phase, on_magnitude = _segments(phase), _segments(magnitude)
    pm_at = round(joint.gain_crossover_rad_s, 9)
    assert on_phase[pm_at] == pytest.approx((-180.0 + joint.phase_margin_deg, -180.0))
    curve = [ln for ln in phase.get_lines() if ln.get_label() == "joint 1"][0]
    assert np.interp(joint.gain_crossover_rad_s, *curve.get_data()) == \
        pytest.approx(-180.0 + joint.phase_margin_deg, abs=0.05)
    if math.isfinite(joint.gain_margin):      # pid: a lower gain margin, above 0 dB
        gm_at = round(joint.phase_crossover_rad_s, 9)
        assert on_magnitude[gm_at] == pytest.approx((0.0, -20 * math.log10(joint.gain_margin)))
    else:                                     # ct: no gain margin to mark
        assert on_magnitude == {}


def test_bode_axes_say_omega_and_keep_the_joint_colours(analysed):
    fig = figures.bode_figure(analysed["pid"])
    magnitude, phase = fig.axes[:2]
    assert phase.get_xlabel() == "frequency ω [rad/s]"
    assert magnitude.get_ylabel() == "|L(jω)| [dB]"
    for text in _texts(fig):
        assert "jw" not in text and " w " not in f" {text} "
    for ax in (magnitude, phase):
        for joint in range(2):
            (line,) = [ln for ln in ax.get_lines() if ln.get_label() == f"joint {joint + 1}"]
            assert line.get_color() == JOINT_STYLES[joint]["color"]
    assert fig._suptitle.get_text().startswith("Law pid (PID + gravity)")


# -- Nyquist ------------------------------------------------------------------------

def _joint_lines(ax, joint):
    color = matplotlib.colors.to_rgba(JOINT_STYLES[joint]["color"])
    return [ln for ln in ax.get_lines()
            if matplotlib.colors.to_rgba(ln.get_color()) == color and len(ln.get_xdata()) > 5]


@pytest.mark.parametrize("law", ["ct", "pid"])
def test_nyquist_title_and_legend_agree_on_which_curves_are_dashed(analysed, law):
    fig = figures.nyquist_figure(analysed[law])
    whole = fig.axes[0]
    title = whole.get_title()
    assert "dashed ω < 0" in title and "joint 1 dashed" not in title
    for joint in range(2):
        lines = _joint_lines(whole, joint)
        styles = {ln.get_linestyle() for ln in lines}
        # Both joints follow the one convention: solid ω > 0, dashed ω < 0.
        assert {"-", "--"} <= styles, (joint, styles)
        assert "-." not in styles
        for ln in lines:
            if ln.get_linestyle() == "--":   # the mirror image: the conjugate of a solid one
                mirrored = [s for s in lines if s.get_linestyle() == "-"
                            and len(s.get_xdata()) == len(ln.get_xdata())]
                assert any(np.allclose(s.get_xdata(), ln.get_xdata())
                           and np.allclose(s.get_ydata(), -np.asarray(ln.get_ydata()))
                           for s in mirrored)
    (legend,) = fig.legends
    entries = dict(zip([t.get_text() for t in legend.get_texts()], legend.legend_handles))
    assert entries["ω < 0 (mirror image)"].get_linestyle() == "--"
    assert entries["ω > 0"].get_linestyle() == "-"
    assert {"joint 1 (wide)", "joint 2 (narrow, on top)"} <= set(entries)


def test_nyquist_marks_pids_crossing_at_minus_one_over_gm(analysed):
    fig = figures.nyquist_figure(analysed["pid"])
    near = fig.axes[1]
    gm = analysed["pid"].margins.joints[0].gain_margin
    marks = [ln for ln in near.get_lines() if ln.get_label().startswith("joint 1 crosses")]
    assert marks and marks[0].get_xdata()[0] == pytest.approx(-1 / gm)


# -- margins along the reference --------------------------------------------------------

def test_margins_gain_panel_has_ticks_inside_its_data_band(analysed):
    """The old log axis showed 0.22-0.28 with no tick inside it."""
    fig = figures.margins_figure(analysed["pid"])
    gain = fig.axes[1]
    fig.canvas.draw()
    values = np.concatenate([np.asarray(ln.get_ydata(), float) for ln in gain.get_lines()
                             if ln.get_label().startswith("joint") and len(ln.get_ydata())])
    along = analysed["pid"].margins_along_trajectory
    expect = 20 * np.log10(np.concatenate([along.values(j, "gain_margin") for j in range(2)]))
    np.testing.assert_allclose(np.sort(values), np.sort(expect), rtol=1e-12)
    low, high = values.min(), values.max()
    inside = [t for t in gain.get_yticks() if low <= t <= high]
    assert len(inside) >= 2, (low, high, gain.get_yticks())
    assert gain.get_yscale() == "linear" and "[dB]" in gain.get_ylabel()
    labels = [lb.get_text() for lb in gain.get_yticklabels() if lb.get_text()]
    assert len(labels) >= 2


class _InfiniteGainMargins:
    """Margins along a reference where the phase never reaches -180 degrees."""

    times = np.linspace(0.0, 2.0, 5)

    def values(self, joint, figure):
        return np.full(5, np.inf if figure == "gain_margin" else 70.0 + joint)

    def disk_margins(self):
        return np.full(5, 1.2)


def test_margins_gain_panel_says_when_the_margin_is_infinite(analysed):
    from types import SimpleNamespace

    ct_analysis = analysed["ct"]
    stub = SimpleNamespace(law=ct_analysis.law, scenario=ct_analysis.scenario,
                           margins_along_trajectory=_InfiniteGainMargins())
    fig = figures.margins_figure(stub)
    assert any("infinite gain margin at every time" in t for t in _texts(fig))
    gain = fig.axes[1]
    assert not [ln for ln in gain.get_lines() if len(ln.get_xdata())]
    legend = [t.get_text() for t in gain.get_legend().get_texts()]
    assert legend == ["joint 1: infinite at 5 of 5 times", "joint 2: infinite at 5 of 5 times"]


def test_the_gain_margin_line_breaks_where_the_margin_is_infinite(analysed):
    """ct's lower gain margin is finite at some frozen times and infinite at
    others: no line is drawn across the infinite stretches."""
    along = analysed["ct"].margins_along_trajectory
    fig = figures.margins_figure(analysed["ct"])
    gain = fig.axes[1]
    broken = False
    for j in range(2):
        finite = np.isfinite(along.values(j, "gain_margin"))
        lines = [ln for ln in gain.get_lines() if ln.get_label() == f"joint {j + 1}"]
        if not finite.any():
            assert not lines
            continue
        (line,) = lines
        y = np.asarray(line.get_ydata(), dtype=float)
        np.testing.assert_array_equal(np.isnan(y), ~finite)
        broken |= bool((~finite).any())
    assert broken


# -- every analysis figure ------------------------------------------------------------------

def test_analysis_titles_say_what_is_not_example_3_4_1():
    changed = analysis.analyze("pid", tc.Scenario(ki=1000.0), times=TIMES)
    for make in (figures.pole_map, figures.bode_figure, figures.nyquist_figure,
                 figures.margins_figure, figures.ki_sweep_figure):
        assert any("not Example 3.4-1: Ki = 1000" in t for t in _texts(make(changed)))


def test_analysis_figures_are_written_without_pyplot(analysed, tmp_path):
    before = plt.get_fignums()
    paths = figures.save_analysis_figures(analysed["ct"], tmp_path)
    # ct has no integral action: no Ki sweep.
    assert [p.name for p in paths] == [f"ct_{name}.png" for name in figures.FIGURE_NAMES[:4]]
    assert plt.get_fignums() == before
    assert figures.save_figures is figures.save_analysis_figures


def test_the_gain_panel_names_static_lower_margins():
    """A phase crossover at 0 rad/s (gravity pulling the arm away, only the
    controller's static gain holding it) is said in the legend, not left as a
    bare -54 dB."""
    law = tc.laws.load_law("examples/my_law.py:pd_feedforward")
    fig = figures.margins_figure(analysis.analyze(law, times=TIMES))
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert any("static (at 0 rad/s)" in text for text in legend), legend
