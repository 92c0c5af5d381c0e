"""The report text: numbers one way, tables in two flavours, prose chosen by what holds."""

import json

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl import analysis, report
from conftest import LAW_NAMES

JSON_KEYS = ["law", "gains", "times", "poles", "max_real_part", "min_damping", "stable",
             "margins", "margins_along_trajectory"]


@pytest.fixture(scope="module")
def results():
    """Every built-in law analysed at 6 frozen times."""
    return {law: analysis.analyze(law, times=6) for law in LAW_NAMES}


# -- numbers, poles, tables --------------------------------------------------------

def test_numbers_are_formatted_one_way():
    assert report.format_number(82.3) == "82.3" and report.format_number(82.31) == "82.31"
    assert report.format_number(76.34541525) == "76.35"
    assert report.format_number(2.4766e-05) == "2.477e-05"
    assert report.format_number(float("inf")) == "inf"
    assert report.format_number(float("-inf")) == "-inf"
    assert report.format_number(float("nan")) == "none"
    assert report.format_number(1999.9999999952, 10) == "2000"


def test_poles_are_grouped_into_pairs_and_repeats():
    assert report.format_poles([-10, -10 + 2e-5j, -10 - 2e-5j, -10]) == "-10 (×4)"
    poles = np.tile(np.roots([1, 20, 100, 500]), 2)
    assert report.format_poles(poles) == "-15.65 (×2), -2.174 ± 5.217j (×2)"


def test_the_old_names_still_import_from_analysis():
    assert analysis.format_number is report.format_number
    assert analysis.format_poles is report.format_poles


def test_tables_in_both_flavours():
    rows = [["joint 1", "0.25 (lower)"], ["joint 2", "inf"]]
    terminal = report.table(["loop", "gain margin"], rows, "terminal").splitlines()
    assert terminal == ["loop        gain margin", "joint 1    0.25 (lower)",
                        "joint 2             inf"]
    markdown = report.table(["loop", "gain margin"], rows, "markdown").splitlines()
    assert markdown == ["| loop | gain margin |", "|---|---:|", "| joint 1 | 0.25 (lower) |",
                        "| joint 2 | inf |"]
    with pytest.raises(ValueError, match="flavour"):
        report.table(["a"], [], "html")


def test_one_margin_table_for_the_terminal_the_report_and_the_docs(results):
    pid = results["pid"].margins
    terminal = report.margin_table(pid, "terminal")
    markdown = report.margin_table(pid, "markdown")
    assert "joint 1    0.25 (lower)" in terminal
    assert "| joint 1 | 0.25 (lower) | -12.04 |" in markdown
    docs = report.margin_table([results[law].margins for law in ("ct", "pid")], "markdown",
                               labels=["ct", "pid"], disk=True)
    lines = docs.splitlines()
    assert lines[0].startswith("| law | loop | gain margin |")
    assert lines[0].endswith("disk margin |")
    assert lines[2].startswith("| ct | joint 1 | inf |") and lines[2].endswith("| 1.414 |")
    assert lines[3].startswith("|  | joint 2 |") and lines[3].endswith("|  |")
    assert lines[4].startswith("| pid | joint 1 | 0.25 (lower) |")


def test_a_gain_margin_range_says_lower_and_upper(results):
    along = results["ct"].margins_along_trajectory
    low, high = along.extremes("gain_margin")
    assert low.gain_margin < 1 and np.isinf(high.gain_margin)
    text = report.gain_margin_range_text(low, high)
    assert text.endswith("(lower) to inf")
    assert "(lower) to inf" in report.terminal_report(results["ct"])


# -- the terminal report -------------------------------------------------------------

def test_terminal_report_prints_only_the_gains_a_law_uses(results):
    for law, result in results.items():
        first = report.terminal_report(result).splitlines()[0]
        assert ("Ki = 500" in first) == tc.LAWS[law].integral_action, first
        assert ("Kp = 100, Kv = 20" in first) == ("kp" in tc.LAWS[law].gain_names), first
        for name, param in tc.LAWS[law].params.items():   # and the law's own
            assert f"{name} = {param.default:g}" in first, first


def test_terminal_report_of_pid(results):
    text = report.terminal_report(results["pid"])
    assert "joint 1    0.25 (lower)" in text
    assert ("Routh-Hurwitz Kp Kv = 2000; linearised diagram (Brent's method) 2000 "
            "(relative difference below 1e-1") in text
    assert text.splitlines()[-1].startswith("  verdict: law pid: stable")


def test_the_ki_limit_is_one_number_found_one_way_everywhere(results):
    """The terminal, the Markdown report and the figure name one method and one
    figure for the limit, and a round-off difference as the bound it shares."""
    from twolink_ctl.analysis.ki_limit import KI_LIMIT_METHOD
    from twolink_ctl.plotting.analysis import ki_sweep_figure

    assert report.format_relative_difference(6.4e-12) == "below 1e-11"
    assert report.format_relative_difference(6.6e-12) == "below 1e-11"
    pid = results["pid"]
    markdown = pid.to_markdown()
    assert KI_LIMIT_METHOD in markdown and "bisection" not in markdown
    assert "| 2000 | below 1e-1" in markdown and "2000.0000" not in markdown
    fig = ki_sweep_figure(pid)
    labels = [line.get_label() for ax in fig.axes for line in ax.get_lines()]
    assert f"{KI_LIMIT_METHOD} on the linearisation: Ki = 2000" in labels


def test_a_phase_crossover_at_zero_frequency_is_explained():
    law = tc.laws.load_law("examples/my_law.py:pd_feedforward")
    text = report.terminal_report(analysis.analyze(law, times=6))
    assert "0 to 0" in text
    assert "wpc = 0:" in text and "static and lower" in text
    assert "wpc = 0:" not in report.terminal_report(analysis.analyze("pid", times=6))


# -- JSON ----------------------------------------------------------------------------------

def test_json_keys_are_those_of_every_earlier_report(results):
    for law, result in results.items():
        data = json.loads(json.dumps(result.to_json_dict(), allow_nan=False))
        extra = ["ki_limit_routh_hurwitz", "ki_limit_linearized"] \
            if tc.LAWS[law].integral_action else []
        assert list(data) == JSON_KEYS + extra, law
        assert data["gains"] == {"kp": 100.0, "kv": 20.0, "ki": 500.0}


# -- prose chosen by what holds -------------------------------------------------------------

OLD_PARAGRAPH = "Why they move although the closed-loop poles of exact computed torque do not"


def test_no_paragraph_is_written_for_another_law(results):
    texts = {law: result.to_markdown() for law, result in results.items()}
    for law, text in texts.items():
        assert OLD_PARAGRAPH not in text
        moves = results[law].trajectory.moves
        assert ("The closed-loop poles are the same at every frozen time" in text) == (not moves)
        assert ("The closed-loop poles move along the reference" in text) == moves
        integral = tc.LAWS[law].integral_action
        assert ("three ways" in text) == integral
        assert ("This law has no integral action" in text) == (not integral)
        assert ("Here each joint's loop is (Kv s^2 + Kp s + Ki) / s^3" in text) == integral
    assert not results["ct"].trajectory.moves
    assert results["pid"].trajectory.moves and results["pd-gravity"].trajectory.moves


def test_textbook_prose_only_where_the_law_scales_by_the_inertia(results):
    for law, result in results.items():
        text = result.to_markdown()
        textbook = result.textbook_polynomial() is not None
        assert ("The law scales its damping and stiffness by the arm's inertia" in text) \
            == textbook, law
        # A law that scales by the inertia with gains of its own (robust
        # computed torque inside its layer) is said to do just that.
        other = ("not multiples of the inertia" in text
                 or "multiples of the inertia, but not with the scenario's gains" in text)
        assert other == (not textbook), law
    assert results["pd"].textbook_polynomial() is None
    assert not results["pd"].rest_loop_is_textbook()
    assert results["ct"].rest_loop_is_textbook() and results["pid"].rest_loop_is_textbook()


def test_a_mismatched_model_is_not_called_textbook():
    scenario = tc.Scenario(model=tc.ArmParams(m2=1.5))
    result = analysis.analyze("pd-gravity", scenario, times=3)
    assert result.textbook_polynomial() is None
    text = result.to_markdown()
    assert "The controller's model differs from the arm" in text
    assert "mismatched" in text


def test_figures_are_listed_with_captions(results):
    text = report.markdown_report(results["ct"], explain=False, figures=["ct_bode.png"])
    assert "![Bode plot of each joint's loop at the rest point, margins marked.](ct_bode.png)" \
        in text
    assert "What this analysis shows" not in text


@pytest.mark.parametrize("change,said", [
    ({"trajectory": tc.Circle()}, "trajectory circle"),
    ({"trajectory": tc.Quintic()}, "trajectory quintic"),
    ({"payload": 0.5}, "payload = 0.5 kg"),
    ({"tau_max": (30.0, 10.0)}, "tau_max = (30, 10) N m"),
    ({"viscous": (0.5, 0.2)}, "viscous = (0.5, 0.2) N m s/rad"),
    ({"coulomb": (0.1, 0.1)}, "coulomb = (0.1, 0.1) N m"),
    ({"tau_max": (30.0, 10.0), "anti_windup": "clamp"}, "anti_windup = clamp"),
])
def test_the_scenario_line_says_what_was_run(change, said):
    """A circle, a quintic, a payload, friction, a torque limit, anti-windup: named."""
    scenario = tc.Scenario().replace(**change)
    text = report.scenario_text(scenario, ["pid"])
    assert text.startswith("Lewis Example 3.4-1 with ") and said in text, text
    assert report.scenario_text(scenario, model="arm.toml").startswith("model file arm.toml: ")
    assert report.scenario_text(tc.Scenario(ki=30.0, tf=2.0)) == "built-in Lewis Example 3.4-1"


def test_a_column_of_errors_reads_one_way():
    """One format per column, the same significant digits in every row."""
    cells = [report.format_scientific(v) for v in (1.856e-11, 0.0004467, 0.013)]
    assert cells == ["1.86e-11", "4.47e-04", "1.30e-02"]
    assert {len(cell) for cell in cells} == {8}
    assert [report.format_fixed(v) for v in (35.14, 1222.0)] == ["35.1", "1222.0"]


def test_a_range_reads_low_to_high_with_a_true_minus():
    assert report.format_range(-0.482, 0.404) == "\u22120.48 to 0.40"
    assert report.format_range(float("-inf"), 2.0, 1) == "\u2212inf to 2.0"
