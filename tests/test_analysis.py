"""The linearised analysis against hand-derived theory and an independent model.

Hand results used here (exact model knowledge):

* law ct, any configuration: each joint's error obeys e'' + Kv e' + Kp e = 0,
  so the closed-loop state matrix is [[0, I], [-Kp I, -Kv I]] and the
  characteristic polynomial (s^2 + Kv s + Kp)^2;
* at rest at q = (0, 0), where dG/dq = 0, each joint's loop broken at the
  torque is (Kv s + Kp)/s^2: no phase crossover, |L(jw)| = 1 at
  w^2 = (Kv^2 + sqrt(Kv^4 + 4 Kp^2))/2, phase margin atan(Kv w / Kp);
* law pid at rest: poles are the roots of s^3 + Kv s^2 + Kp s + Ki (twice),
  the loop is (Kv s^2 + Kp s + Ki)/s^3 with phase crossover sqrt(Ki/Kv) and
  lower gain margin Ki/(Kp Kv); the poles cross the axis at Ki = Kp Kv.
"""

import json
import math

import numpy as np
import pytest

import control as ct
import twolink_ctl as tc
from twolink_ctl import analysis
from twolink_ctl.analysis.linearize import joint_loop_matrices
from twolink_ctl.analysis.margins import _structured_singular_value
from reference import LAW_NUMBER, flat_rhs

# A double pole of a matrix known to ~1e-11 relative moves by about
# sqrt(1e-11) * |p| ~ 3e-5 |p|: the tolerance for the repeated poles of ct.
DOUBLE_POLE_RTOL = 3e-4

GAIN_PAIRS = [(100.0, 20.0), (25.0, 6.0), (400.0, 30.0), (50.0, 3.0)]

FLAT_STATE_ORDER = ["arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]",
                    "integrator_eps[0]", "integrator_eps[1]"]


@pytest.fixture(scope="module")
def pid_report():
    """The full analysis of pid on Lewis's scenario (8 frozen times, no simulation)."""
    return analysis.analyze("pid", times=8)


def assert_same_poles(actual, expected, rtol):
    """Each pole matches a distinct expected one to `rtol` (order-free)."""
    remaining = list(np.asarray(expected, dtype=complex))
    assert len(actual) == len(remaining)
    for p in actual:
        k = int(np.argmin([abs(p - q) for q in remaining]))
        assert abs(p - remaining[k]) <= rtol * abs(remaining[k]), (p, remaining[k])
        remaining.pop(k)


def flat_jacobian(law, t, x, scenario):
    """d f / d x of the independent flat model, Richardson-extrapolated differences."""
    rhs, _ = flat_rhs(LAW_NUMBER[law], kp=scenario.kp, kv=scenario.kv, ki=scenario.ki)

    def central(h):
        jac = np.zeros((6, 6))
        for i in range(6):
            step = np.zeros(6)
            step[i] = h
            jac[:, i] = (np.array(rhs(t, x + step)) - np.array(rhs(t, x - step))) / (2 * h)
        return jac

    return (4 * central(5e-4) - central(1e-3)) / 3


# -- closed-loop linearisation ---------------------------------------------------

@pytest.mark.parametrize("law", ["ct", "ct-gravity", "pd-gravity", "pid"])
@pytest.mark.parametrize("t", [0.0, 0.37, 1.21])
def test_linearisation_matches_an_independent_flat_model(law, t):
    """Central differences of the diagram agree with the flat model's Jacobian.

    Forward differences at control.linearize's default step (1e-6) are off
    by up to 5e-7 here; the central ones by ~1e-9 on entries of size 100-500.
    """
    scenario = tc.Scenario()
    point = analysis.trajectory_point(scenario, t)
    linear = analysis.linearize_closed_loop(law, scenario, point)
    x = np.array(list(point.q) + list(point.dq) + [0.0, 0.0])
    order = [FLAT_STATE_ORDER.index(name) for name in linear.state_labels]
    expected = flat_jacobian(law, t, x, scenario)[np.ix_(order, order)]
    np.testing.assert_allclose(linear.A, expected, rtol=0, atol=1e-8)


@pytest.mark.parametrize("t", [0.0, 0.55, 1.3])
def test_computed_torque_state_matrix_is_the_error_equation_at_every_time(t):
    """Law ct: ddq = ddq_d + Kv de + Kp e exactly, so A = [[0, I], [-Kp I, -Kv I]]."""
    scenario = tc.Scenario()
    linear = analysis.linearize_closed_loop("ct", scenario,
                                            analysis.trajectory_point(scenario, t))
    labels = linear.state_labels
    q = [labels.index(f"arm_q[{j}]") for j in range(2)]
    dq = [labels.index(f"arm_dq[{j}]") for j in range(2)]
    A = linear.A
    np.testing.assert_allclose(A[np.ix_(q, dq)], np.eye(2), atol=1e-9)
    np.testing.assert_allclose(A[np.ix_(dq, q)], -100 * np.eye(2), atol=1e-8)
    np.testing.assert_allclose(A[np.ix_(dq, dq)], -20 * np.eye(2), atol=1e-8)
    np.testing.assert_allclose(A[np.ix_(q, q)], 0, atol=1e-9)


@pytest.mark.parametrize("kp,kv", GAIN_PAIRS)
def test_computed_torque_poles_are_minus_kv_over_2_plus_minus_root(kp, kv):
    scenario = tc.Scenario(kp=kp, kv=kv)
    poles = analysis.rest_analysis("ct", scenario).poles[0]
    theory = np.roots([1.0, kv, kp])            # -Kv/2 ± sqrt(Kv^2/4 - Kp)
    # The characteristic polynomial is well conditioned even for repeated roots.
    np.testing.assert_allclose(np.poly(poles).real, np.poly(np.tile(theory, 2)).real,
                               rtol=1e-9)
    repeated = abs(theory[0] - theory[1]) < 1e-9 * abs(theory[0])
    assert_same_poles(poles, np.tile(theory, 2), DOUBLE_POLE_RTOL if repeated else 1e-9)


def test_computed_torque_default_poles_are_all_at_minus_ten_along_the_reference():
    result = analysis.frozen_time_analysis("ct", times=6)
    for poles in result.poles:
        np.testing.assert_allclose(np.poly(poles).real, [1, 40, 600, 4000, 10000], rtol=1e-9)
        assert np.all(np.abs(poles + 10) < DOUBLE_POLE_RTOL * 10)
    assert result.stable and result.verdict == "stable"
    assert result.max_real_part == pytest.approx(-10, rel=DOUBLE_POLE_RTOL)
    assert result.min_damping == pytest.approx(1.0, abs=1e-6)
    assert result.times.tolist() == pytest.approx(np.arange(6) * 2 / 6)


@pytest.mark.parametrize("kp,kv,ki", [(100.0, 20.0, 500.0), (25.0, 6.0, 40.0),
                                      (400.0, 30.0, 11000.0)])
def test_pid_poles_at_rest_are_the_roots_of_the_cubic(kp, kv, ki):
    scenario = tc.Scenario(kp=kp, kv=kv, ki=ki)
    poles = analysis.rest_analysis("pid", scenario).poles[0]
    theory = np.tile(np.roots([1.0, kv, kp, ki]), 2)
    # Repeated across the two joints but decoupled (not a Jordan block):
    # these poles are as accurate as the matrix.
    assert_same_poles(poles, theory, rtol=1e-9)


def test_an_unstable_gain_set_is_a_result_with_its_offending_poles():
    scenario = tc.Scenario(ki=2500.0)
    rest = analysis.rest_analysis("pid", scenario)
    assert not rest.stable and rest.verdict == "unstable"
    (point, bad), = rest.offending_poles()
    expected = [r for r in np.roots([1, 20, 100, 2500]) if r.real > 0]
    for p in bad:
        assert np.min(np.abs(p - np.array(expected))) < 1e-8 * abs(p)
    assert rest.max_real_part == pytest.approx(max(r.real for r in expected), rel=1e-9)


def test_pid_without_integral_gain_is_marginally_stable():
    rest = analysis.rest_analysis("pid", tc.Scenario(ki=0.0))
    assert rest.verdict == "marginally stable"
    assert not rest.stable


def test_damping_ratio_of_the_pid_pair_is_textbook():
    p = np.roots([1, 20, 100, 500])
    p = p[p.imag > 0][0]
    rest = analysis.rest_analysis("pid")
    assert rest.min_damping == pytest.approx(-p.real / abs(p), rel=1e-9)


# -- loop margins ----------------------------------------------------------------

def crossover_by_hand(kp, kv):
    w = math.sqrt((kv**2 + math.sqrt(kv**4 + 4 * kp**2)) / 2)
    return w, math.degrees(math.atan(kv * w / kp))


@pytest.mark.parametrize("kp,kv", GAIN_PAIRS[:3])
def test_computed_torque_margins_at_rest_from_the_hand_loop(kp, kv):
    margins = analysis.loop_margins("ct", tc.Scenario(kp=kp, kv=kv))
    w, pm = crossover_by_hand(kp, kv)
    for joint in margins.joints:
        assert math.isinf(joint.gain_margin)
        assert math.isnan(joint.phase_crossover_rad_s)
        assert joint.gain_crossover_rad_s == pytest.approx(w, rel=1e-8)
        assert joint.phase_margin_deg == pytest.approx(pm, rel=1e-8)


def test_the_loop_at_rest_is_kv_s_plus_kp_over_s_squared_per_joint():
    loop = analysis.linearize_loop_at_torque("ct")
    w = np.logspace(-1, 3, 9)
    response = np.moveaxis(loop(1j * w, squeeze=False), -1, 0)
    hand = (20 * 1j * w + 100) / (1j * w)**2
    np.testing.assert_allclose(response[:, 0, 0], hand, rtol=1e-8)
    np.testing.assert_allclose(response[:, 1, 1], hand, rtol=1e-8)
    np.testing.assert_allclose(response[:, 0, 1], 0, atol=1e-8 * np.abs(hand).max())


@pytest.mark.parametrize("kp,kv,ki", [(100.0, 20.0, 500.0), (25.0, 6.0, 40.0),
                                      (400.0, 30.0, 3000.0)])
def test_pid_lower_gain_margin_is_ki_over_kp_kv(kp, kv, ki):
    margins = analysis.loop_margins("pid", tc.Scenario(kp=kp, kv=kv, ki=ki))
    # |L(jw)| = 1 for L = (Kv s^2 + Kp s + Ki)/s^3, in x = w^2:
    # x^3 - Kv^2 x^2 - (Kp^2 - 2 Ki Kv) x - Ki^2 = 0.
    x = [r.real for r in np.roots([1, -kv**2, -(kp**2 - 2 * ki * kv), -ki**2])
         if abs(r.imag) < 1e-9 and r.real > 0]
    wc = math.sqrt(max(x))
    s = 1j * wc
    pm = 180 + math.degrees(np.angle((kv * s**2 + kp * s + ki) / s**3))
    for joint in margins.joints:
        assert joint.gain_margin == pytest.approx(ki / (kp * kv), rel=1e-8)
        assert joint.gain_margin < 1            # a lower margin
        assert joint.phase_crossover_rad_s == pytest.approx(math.sqrt(ki / kv), rel=1e-8)
        assert joint.gain_crossover_rad_s == pytest.approx(wc, rel=1e-8)
        assert joint.phase_margin_deg == pytest.approx(pm, rel=1e-8)


@pytest.mark.parametrize("law,t", [("pid", None), ("ct", 0.3), ("pd-gravity", 1.1)])
def test_gain_margin_is_where_the_scaled_loop_goes_unstable(law, t):
    """Independent of stability_margins: close k L for k just inside and outside."""
    scenario = tc.Scenario()
    margins = analysis.loop_margins(law, scenario, t=t)
    for j, joint in enumerate(margins.joints):
        if not math.isfinite(joint.gain_margin):
            continue
        single = analysis.joint_loop(margins.loop, j)

        def worst(k):
            closed = ct.feedback(k * single, 1, sign=-1)
            return np.linalg.eigvals(closed.A).real.max()

        inside = 1.01 if joint.gain_margin < 1 else 0.99
        assert worst(inside * joint.gain_margin) < 0 < worst(joint.gain_margin / inside)


def _state_space_margins(a, b, c, d):
    """Phase margin [deg] and gain margin of one SISO loop, from its state space.

    No transfer function and nothing cancelled: ``L(jw) = c (jwI - a)^-1 b + d``
    on a fine grid, each crossing bracketed and found by Brent's method.  As
    control.stability_margins, w = 0 counts as a phase crossover, and the
    figures are the smallest phase margin and the gain margin nearest 1
    (smallest ``|log gm|``).
    """
    from scipy.optimize import brentq

    def response(w):
        return complex(c @ np.linalg.solve(1j * w * np.eye(len(a)) - a, b) + d)

    omega = np.logspace(-3, 4, 20001)
    # response(w) at every w of the grid, in one batched solve.
    shifted = 1j * omega[:, None, None] * np.eye(len(a)) - a
    values = np.linalg.solve(shifted, np.broadcast_to(b, (len(omega), len(b)))[..., None])
    values = values[..., 0] @ c + d
    phase_margins, gain_margins = [], []
    magnitude = np.abs(values) - 1
    for k in np.flatnonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:])):
        w = brentq(lambda w: abs(response(w)) - 1, omega[k], omega[k + 1], xtol=1e-14)
        phase_margins.append(math.degrees(np.angle(-response(w), deg=False)) % 360)
    try:                    # the phase crossover at w = 0 (L(0) real and negative)
        static = complex(c @ np.linalg.solve(-a, b) + d)
        if static.real < 0:
            gain_margins.append(-1 / static.real)
    except np.linalg.LinAlgError:
        pass                # an integrator: L(0) is infinite
    imag = values.imag
    for k in np.flatnonzero(np.sign(imag[:-1]) != np.sign(imag[1:])):
        if values[k].real >= 0:
            continue
        w = brentq(lambda w: response(w).imag, omega[k], omega[k + 1], xtol=1e-14)
        gain_margins.append(-1 / response(w).real)
    phase_margins = [pm - 360 if pm > 180 else pm for pm in phase_margins]
    pm = min(phase_margins, key=abs) if phase_margins else math.inf
    gm = min(gain_margins, key=lambda g: abs(math.log(g))) if gain_margins else math.inf
    return pm, gm


@pytest.mark.parametrize("law", ["pid", "ct-gravity"])
def test_margins_along_the_reference_match_the_uncancelled_state_space(law):
    """Nothing the linearisation resolves is cancelled: at 10 frozen times
    (t = 0.25 s among them, where pid's loop has a pole at -15.56047 and a
    zero at -15.56069) the margins equal the ones computed on the state
    space, which cancels nothing, to 1e-7 (minreal at python-control's
    default tolerance was 3.5e-4 deg and 3e-5 off)."""
    scenario = tc.Scenario()
    for t in np.linspace(0.05, 1.85, 10).round(2).tolist() + [0.25]:
        margins = analysis.loop_margins(law, scenario, t=t)
        for j, joint in enumerate(margins.joints):
            a, b, c, d = joint_loop_matrices(margins.loop, j)
            pm, gm = _state_space_margins(a, b, c, d)
            assert joint.phase_margin_deg == pytest.approx(pm, rel=1e-7, abs=1e-7), (t, j)
            assert joint.gain_margin == pytest.approx(gm, rel=1e-7), (t, j)


def test_pid_phase_margin_at_a_quarter_second_keeps_its_near_pole_zero_pair():
    margins = analysis.loop_margins("pid", t=0.25)
    assert margins.joints[0].phase_margin_deg == pytest.approx(74.625920, abs=2e-6)
    assert len(margins.joint_loops()[0].poles()) == 6


def test_closing_the_broken_loop_gives_the_closed_loop_linearisation():
    scenario = tc.Scenario()
    point = analysis.trajectory_point(scenario, 0.7)
    loop = analysis.linearize_loop_at_torque("pd-gravity", scenario, point)
    closed = ct.feedback(loop, np.eye(2), sign=-1)
    direct = analysis.linearize_closed_loop("pd-gravity", scenario, point)
    np.testing.assert_allclose(np.poly(closed.A).real, np.poly(direct.A).real, rtol=1e-8)


def test_disk_margin_at_rest_matches_the_siso_formula():
    """At rest the loop is diagonal, so the MIMO disk margin is each joint's:
    alpha = 1 / max_w |S(jw) - 1/2|, S = s^2 / (s^2 + Kv s + Kp)."""
    w = np.logspace(-2, 3, 200001)
    s = 1j * w
    for kp, kv in [(100.0, 20.0), (25.0, 6.0)]:
        margins = analysis.loop_margins("ct", tc.Scenario(kp=kp, kv=kv))
        expected = 1 / np.max(np.abs(s**2 / (s**2 + kv * s + kp) - 0.5))
        assert margins.disk_margin == pytest.approx(expected, rel=1e-7)
    assert analysis.loop_margins("ct").disk_margin == pytest.approx(math.sqrt(2), rel=1e-8)


def test_structured_singular_value_equals_the_scaled_singular_value(rng):
    matrices = rng.normal(size=(8, 2, 2)) + 1j * rng.normal(size=(8, 2, 2))
    d = np.exp(np.linspace(-6, 6, 4001))
    for matrix, mu in zip(matrices, _structured_singular_value(matrices)):
        scaling = np.stack([np.ones_like(d), d, 1 / d, np.ones_like(d)], axis=-1)
        scaled = np.linalg.norm(matrix * scaling.reshape(-1, 2, 2), 2, axis=(1, 2))
        assert mu == pytest.approx(min(scaled), rel=1e-5)
        assert mu <= min(scaled) * (1 + 1e-12)


def test_margins_move_with_configuration_but_not_at_rest():
    """Away from q = 0 gravity's stiffness gives the loop a small lower margin."""
    level = analysis.loop_margins("ct", at=(0.0, 0.0))
    tilted = analysis.loop_margins("ct", at=(0.5, 0.0))
    assert all(math.isinf(j.gain_margin) for j in level.joints)
    assert any(j.gain_margin < 0.1 for j in tilted.joints)
    assert tilted.joints[0].phase_margin_deg != pytest.approx(
        level.joints[0].phase_margin_deg, rel=1e-6)


# -- the stability condition Ki < Kp Kv ----------------------------------------------

@pytest.mark.parametrize("kp,kv", GAIN_PAIRS)
def test_linearised_ki_limit_is_kp_kv(kp, kv):
    scenario = tc.Scenario(kp=kp, kv=kv)
    found = analysis.ki_limit_linearized(scenario)
    assert found == pytest.approx(kp * kv, rel=1e-3)       # the requirement
    assert found == pytest.approx(analysis.ki_limit_routh_hurwitz(kp, kv), rel=1e-7)


def test_routh_hurwitz_limit_rejects_nonpositive_gains():
    with pytest.raises(tc.ParameterError, match="kp"):
        analysis.ki_limit_routh_hurwitz(0.0, 20.0)


def test_ki_sweep_changes_sign_at_kp_kv():
    sweep = analysis.ki_sweep(ki_values=[500, 1900, 1990, 2010, 2100, 3000])
    assert list(sweep.max_real_part < 0) == [True, True, True, False, False, False]
    cubic = [np.roots([1, 20, 100, k]).real.max() for k in sweep.ki]
    np.testing.assert_allclose(sweep.max_real_part, cubic, rtol=1e-8)


def test_simulation_just_below_and_above_the_limit():
    below, above = analysis.simulation_check(factors=(0.8, 1.25), tf=6.0, samples=301)
    assert below.converging and below.growth < 0.5
    assert not above.converging and (above.diverged or above.growth > 2)


def test_the_simulation_check_made_apart_is_the_one_made_inside():
    inside = analysis.analyze("pid", times=3, simulation=True, simulation_tf=3.0)
    without = analysis.analyze("pid", times=3)
    apart = analysis.with_simulation_checks(without, 3.0)
    assert without.simulation_checks == () and len(apart.simulation_checks) == 2
    assert [vars(check) for check in apart.simulation_checks] == \
        [vars(check) for check in inside.simulation_checks]          # eq=False: by fields
    assert [check.ki for check in apart.simulation_checks] == pytest.approx(
        [0.8 * inside.ki_limit, 1.25 * inside.ki_limit], rel=1e-12)
    assert apart.wall_time > without.wall_time
    no_integral = analysis.analyze("ct", times=3)
    assert analysis.with_simulation_checks(no_integral, 3.0) is no_integral


# -- the report -----------------------------------------------------------------------

EXPECTED_KEYS = ["law", "gains", "times", "poles", "max_real_part", "min_damping",
                 "stable", "margins", "margins_along_trajectory"]
FIGURES = ["gain_margin", "phase_margin_deg", "gain_crossover_rad_s",
           "phase_crossover_rad_s"]


def _strict_loads(text):
    def refuse(name):
        raise AssertionError(f"bare {name} in JSON")
    return json.loads(text, parse_constant=refuse)


def test_json_has_exactly_the_keys_and_no_bare_infinity(pid_report):
    data = _strict_loads(json.dumps(pid_report.to_json_dict(), allow_nan=False))
    assert list(data) == EXPECTED_KEYS + ["ki_limit_routh_hurwitz", "ki_limit_linearized"]
    assert data["law"] == "pid"
    assert data["gains"] == {"kp": 100.0, "kv": 20.0, "ki": 500.0}
    assert len(data["times"]) == len(data["poles"]) == 8
    assert all(len(pole) == 2 for poles in data["poles"] for pole in poles)
    assert len(data["poles"][0]) == 6
    assert set(data["margins"]) == {"joint1", "joint2", "disk_margin"}
    assert set(data["margins"]["joint1"]) == set(FIGURES)
    along = data["margins_along_trajectory"]
    assert set(along) == {"joint1", "joint2", "disk_margin"}
    assert set(along["joint2"]) == set(FIGURES)
    assert set(along["joint2"]["gain_margin"]) == {"min", "max"}
    assert data["stable"] is True
    assert data["max_real_part"] == pytest.approx(pid_report.trajectory.max_real_part)
    assert data["margins"]["joint1"]["gain_margin"] == pytest.approx(0.25, rel=1e-8)
    assert data["ki_limit_routh_hurwitz"] == 2000.0
    assert data["ki_limit_linearized"] == pytest.approx(2000.0, rel=1e-7)


def test_frozen_times_are_written_without_float_noise():
    """1.4, not 1.4000000000000001: the times are the decimals the spacing means."""
    for count in (8, 50, 51, 101):
        times = analysis.frozen_times(count=count)
        text = json.dumps(times.tolist())
        assert "00000000" not in text and "99999999" not in text, text
        np.testing.assert_allclose(times, np.arange(count) * times[1], atol=1e-11)


def test_json_writes_infinite_margins_as_the_string_inf():
    result = analysis.analyze("ct", times=3)
    text = json.dumps(result.to_json_dict(), allow_nan=False)
    data = _strict_loads(text)
    assert "ki_limit_linearized" not in data
    assert data["margins"]["joint1"]["gain_margin"] == "inf"
    assert data["margins"]["joint1"]["phase_crossover_rad_s"] == "nan"
    assert data["margins_along_trajectory"]["joint1"]["gain_margin"]["max"] == "inf"
    assert "Infinity" not in text and "NaN" not in text


def test_markdown_report_reads_like_a_report(pid_report):
    text = pid_report.to_markdown()
    assert text.startswith("# Linearised analysis of law `pid`")
    assert "**Verdict: law pid: stable" in text
    assert "| joint 1 | 0.25 (lower) |" in text
    assert "Kp Kv = 2000" in text
    assert "does not" in text           # what frozen-time analysis does not prove
    assert "dG/dq" in text              # why margins move with configuration


def test_verdict_of_an_unstable_gain_set_names_its_poles():
    result = analysis.analyze("pid", tc.Scenario(ki=2500.0), times=3)
    assert result.verdict.startswith("law pid: UNSTABLE")
    assert "0.4647 ± 10.92j" in result.verdict
    data = result.to_json_dict()
    assert data["stable"] is False and data["max_real_part"] > 0


def test_bad_times_are_parameter_errors():
    with pytest.raises(tc.ParameterError, match="times"):
        analysis.frozen_time_analysis("ct", times=0)
    with pytest.raises(tc.ParameterError, match="times"):
        analysis.frozen_time_analysis("ct", times=[0.1, float("nan")])


def test_figures_have_the_expected_structure(pid_report, tmp_path):
    import matplotlib.pyplot as plt

    from twolink_ctl.plotting import analysis as analysis_plots

    fig = analysis_plots.pole_map(pid_report)
    ax = fig.axes[0]
    offsets = ax.collections[0].get_offsets()
    assert len(offsets) == 8 * 6                     # every pole of every t_k
    assert ax.get_xlabel() == "real part [1/s]"
    plt.close(fig)
    fig = analysis_plots.ki_sweep_figure(pid_report)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    rh = [line for label, line in lines.items() if label.startswith("Routh-Hurwitz")][0]
    assert rh.get_xdata()[0] == pytest.approx(2000.0)
    plt.close(fig)
    paths = analysis_plots.save_figures(pid_report, tmp_path, fmt="png")
    assert sorted(p.name for p in paths) == sorted(
        f"pid_{name}.png" for name in analysis_plots.FIGURE_NAMES)
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert not list(tmp_path.glob(".*part"))


def test_pole_map_zoom_is_a_real_window_when_the_dominant_pole_is_at_the_origin():
    from twolink_ctl.plotting.analysis import _zoom_window

    (x0, x1), (y0, y1) = _zoom_window(np.array([0.0, -2 + 1j, -2 - 1j]), 0.0)
    assert x1 > x0 and y1 > y0
