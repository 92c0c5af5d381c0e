"""The analysis is about the law analysed: built-in, registered here, or without M(q).

Hand results used here (the arm of SPEC.md, exact model knowledge):

* law ``pd`` (tau = Kp e + Kv de + G(q)) at rest at q*: gravity is cancelled
  and the Coriolis term vanishes with dq, so a small displacement d obeys
  M(q*) d'' + Kv d' + Kp d = 0: the poles are the roots of
  det(M(q*) s^2 + Kv s + Kp I), and they change with q* through M(q*);
* a PID law without M(q) (tau = Kp e + Kv de + Ki eps + G(q)) at rest:
  det(M s^3 + Kv s^2 + Kp s + Ki I); with D, K, K_I multiples of I the modes
  are M's eigenvectors, lambda s^3 + Kv s^2 + Kp s + Ki each, stable iff
  Ki < Kp Kv / lambda_max;
* PD without gravity compensation (tau = Kp e + Kv de) holds the arm where
  Kp (q* - q) = G(q), and there d obeys M d'' + Kv d' + (Kp I + dG/dq) d = 0.

The determinants are expanded here with numpy's polynomial products, from
the SPEC's M(q) and G(q) written out below, not from the package.
"""

import math

import numpy as np
import pytest
from scipy import optimize

import twolink_ctl as tc
from twolink_ctl import analysis, report
from conftest import LAW_NAMES
from reference import LAW_NUMBER, flat_rhs

KP, KV, KI = 100.0, 20.0, 500.0
REST_POINTS = [(0.0, 0.0), (0.5, 0.0), (0.3, 1.2), (-0.7, 2.0), (1.4, -0.9)]
STATE_ORDER = ["arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]",
               "integrator_eps[0]", "integrator_eps[1]",
               "controller_theta_hat[0]", "controller_theta_hat[1]"]


# -- the arm of SPEC.md, written out (m1 = m2 = a1 = a2 = 1, g = 9.8) -------------

def inertia(q):
    c2 = math.cos(q[1])
    return np.array([[3.0 + 2.0 * c2, 1.0 + c2], [1.0 + c2, 1.0]])


def gravity(q):
    g = 9.8
    return np.array([2 * g * math.cos(q[0]) + g * math.cos(q[0] + q[1]),
                     g * math.cos(q[0] + q[1])])


def gravity_stiffness(q, h=1e-6):
    return np.column_stack([(gravity(q + h * e) - gravity(q - h * e)) / (2 * h)
                            for e in np.eye(2)])


def determinant_roots(rows):
    """Roots of det of a 2x2 matrix of polynomials (coefficient lists)."""
    (a, b), (c, d) = rows
    return np.roots(np.polysub(np.polymul(a, d), np.polymul(b, c)))


def matrix_polynomial(*terms):
    """The 2x2 matrix of polynomials sum_k terms[k] s^(n-k)."""
    return [[[float(t[i][j]) for t in terms] for j in range(2)] for i in range(2)]


def assert_same_poles(actual, expected, rtol):
    remaining = list(np.asarray(expected, dtype=complex))
    assert len(actual) == len(remaining)
    for p in actual:
        k = int(np.argmin([abs(p - r) for r in remaining]))
        assert abs(p - remaining[k]) <= rtol * abs(remaining[k]), (p, remaining[k])
        remaining.pop(k)


# -- laws of one's own, registered in the tests ------------------------------------

def _half_coriolis(signals, model, gains):
    q, dq = signals["q"], signals["dq"]
    a = signals["ddq_d"] + gains.kv * signals["de"] + gains.kp * signals["e"]
    return (tc.mass_matrix(q, model) @ a + 0.5 * tc.coriolis_vector(q, dq, model)
            + tc.gravity_torque(q, model))


def _pid_without_inertia(signals, model, gains):
    return (gains.kp * signals["e"] + gains.kv * signals["de"] + gains.ki * signals["eps"]
            + tc.gravity_torque(signals["q"], model))


def _pid_double_integral(signals, model, gains):
    a = gains.kv * signals["de"] + gains.kp * signals["e"] + 2.0 * gains.ki * signals["eps"]
    return tc.mass_matrix(signals["q"], model) @ a + tc.gravity_torque(signals["q"], model)


def _pd_without_gravity(signals, model, gains):
    return gains.kp * signals["e"] + gains.kv * signals["de"]


def _pid_without_gravity(signals, model, gains):
    a = gains.kv * signals["de"] + gains.kp * signals["e"] + gains.ki * signals["eps"]
    return tc.mass_matrix(signals["q"], model) @ a


OWN_LAWS = {
    "half-coriolis": (_half_coriolis, ("q", "dq", "ddq_d", "e", "de"), False),
    "pid-no-inertia": (_pid_without_inertia, ("q", "e", "de", "eps"), True),
    "pid-2ki": (_pid_double_integral, ("q", "e", "de", "eps"), True),
    "pd-no-gravity": (_pd_without_gravity, ("e", "de"), False),
    "pid-no-gravity": (_pid_without_gravity, ("q", "e", "de", "eps"), True),
}


@pytest.fixture(scope="module")
def own():
    """The laws above, registered for this module and removed afterwards."""
    laws = {name: tc.register_law(tc.Law(f"test-{name}", torque, reads,
                                         formula=f"(a test law: {name})",
                                         integral_action=integral))
            for name, (torque, reads, integral) in OWN_LAWS.items()}
    yield laws
    for law in laws.values():
        del tc.LAWS[law.name]


# -- pd at rest: det(M(q*) s^2 + Kv s + Kp I) ----------------------------------------

@pytest.mark.parametrize("q_star", REST_POINTS)
def test_pd_rest_poles_are_the_roots_of_its_mass_spring_damper(q_star):
    rest = analysis.rest_analysis("pd", at=q_star)
    (point,) = rest.points
    assert point.q == pytest.approx(q_star, abs=1e-12)     # gravity compensated: no sag
    M = inertia(np.array(q_star))
    expected = determinant_roots(matrix_polynomial(M, KV * np.eye(2), KP * np.eye(2)))
    assert_same_poles(rest.poles[0], expected, rtol=1e-8)


def test_pd_rest_poles_move_with_the_configuration_and_ct_poles_do_not():
    pd = [np.sort_complex(analysis.rest_analysis("pd", at=q).poles[0]) for q in REST_POINTS]
    ct = [np.poly(analysis.rest_analysis("ct", at=q).poles[0]) for q in REST_POINTS]
    # M(q) depends on the elbow angle q2 only.
    for q, poles in zip(REST_POINTS[1:], pd[1:]):
        moved = np.abs(pd[0] - poles).max()
        assert moved < 1e-8 if q[1] == REST_POINTS[0][1] else moved > 0.1, (q, moved)
    for poly in ct:
        np.testing.assert_allclose(poly.real, [1, 40, 600, 4000, 10000], rtol=1e-9)


def test_pd_rest_dynamics_are_its_own_gains_not_scaled_by_the_inertia():
    result = analysis.analyze("pd", times=3)
    dynamics = result.rest_dynamics
    np.testing.assert_allclose(dynamics.damping, KV * np.eye(2), atol=1e-6)
    np.testing.assert_allclose(dynamics.stiffness, KP * np.eye(2), atol=1e-5)
    np.testing.assert_allclose(dynamics.inertia, inertia(np.zeros(2)), atol=1e-12)
    assert dynamics.per_unit_inertia() is None and result.textbook_polynomial() is None
    text = result.to_markdown()
    assert "not multiples of the inertia" in text and "det(M(q*) s^2 + D s + K)" in text
    assert "N m s/rad" in text                  # pd's gains act as torques


@pytest.mark.parametrize("law", [name for name in LAW_NAMES if name in LAW_NUMBER])
@pytest.mark.parametrize("t", [0.0, 0.83])
def test_every_builtin_law_linearises_like_the_flat_model(law, t):
    scenario = tc.Scenario()
    point = analysis.trajectory_point(scenario, t)
    linear = analysis.linearize_closed_loop(law, scenario, point)
    rhs, _ = flat_rhs(LAW_NUMBER[law])
    # The adaptive law's estimates where its initial() puts them: the model's masses.
    x = np.array(list(point.q) + list(point.dq) + [0.0, 0.0, 1.0, 1.0])

    def central(h):
        return np.column_stack([(np.array(rhs(t, x + h * e)) - np.array(rhs(t, x - h * e)))
                                / (2 * h) for e in np.eye(8)])

    flat = (4 * central(5e-4) - central(1e-3)) / 3
    order = [STATE_ORDER.index(name) for name in linear.state_labels]
    # pd's entries reach 500 (Kp M^-1): central differences at 1e-5 are good
    # to ~1e-10 of that.
    np.testing.assert_allclose(linear.A, flat[np.ix_(order, order)], rtol=1e-9, atol=1e-8)


# -- a law of one's own gets its own numbers ---------------------------------------------

def test_half_coriolis_law_is_analysed_as_itself(own):
    law = own["half-coriolis"]
    result = analysis.analyze(law, times=6)
    assert result.law is law and result.to_json_dict()["law"] == law.name
    # At rest V and its derivative vanish: the textbook (s^2 + Kv s + Kp)^2.
    np.testing.assert_allclose(np.poly(result.rest.poles[0]).real,
                               [1, 40, 600, 4000, 10000], rtol=1e-9)
    # Moving, half the Coriolis torque is not cancelled: the poles move,
    # unlike exact computed torque's.
    assert result.trajectory.moves
    assert not analysis.frozen_time_analysis("ct", times=6).moves
    assert result.ki_limit_linearized is None and result.ki_sweep is None
    assert "ki_limit_linearized" not in result.to_json_dict()


@pytest.mark.parametrize("t", [0.0, 0.41, 1.37])
def test_half_coriolis_linearisation_matches_its_flat_equations(own, t):
    """d/dx of M ddq = tau - V - G with tau = M(ddq_d + Kv de + Kp e) + V/2 + G."""
    scenario = tc.Scenario()
    point = analysis.trajectory_point(scenario, t)
    linear = analysis.linearize_closed_loop(own["half-coriolis"], scenario, point)
    q_d, dq_d, ddq_d = (np.array(v) for v in scenario.trajectory.desired(t))

    def coriolis(q, dq):
        s2 = math.sin(q[1])
        return np.array([-s2 * (2 * dq[0] * dq[1] + dq[1]**2), s2 * dq[0]**2])

    def rhs(x):
        q, dq = x[:2], x[2:]
        a = ddq_d + KV * (dq_d - dq) + KP * (q_d - q)
        tau = inertia(q) @ a + 0.5 * coriolis(q, dq) + gravity(q)
        return np.concatenate([dq, np.linalg.solve(inertia(q), tau - coriolis(q, dq)
                                                   - gravity(q))])

    x = np.concatenate([q_d, dq_d])
    flat = np.column_stack([(rhs(x + 1e-5 * e) - rhs(x - 1e-5 * e)) / 2e-5 for e in np.eye(4)])
    order = [STATE_ORDER.index(name) for name in linear.state_labels]
    np.testing.assert_allclose(linear.A, flat[np.ix_(order, order)], rtol=0, atol=1e-7)


def _independent_ki_limit(q_star=(0.0, 0.0)):
    """Brent's method on the roots of det(M s^3 + Kv s^2 + Kp s + Ki I)."""
    M = inertia(np.array(q_star))

    def worst(ki):
        rows = matrix_polynomial(M, KV * np.eye(2), KP * np.eye(2), ki * np.eye(2))
        return determinant_roots(rows).real.max()

    return optimize.brentq(worst, 1.0, 2000.0, xtol=1e-10)


def test_pid_without_inertia_gets_its_own_ki_limit(own):
    law = own["pid-no-inertia"]
    result = analysis.analyze(law, times=4, simulation=True, simulation_tf=4.0)
    expected = _independent_ki_limit()
    # The modal form: Kp Kv / lambda_max(M(0)), lambda_max = 3 + sqrt(8).
    assert expected == pytest.approx(KP * KV / (3 + math.sqrt(8)), rel=1e-9)
    assert result.ki_limit_linearized == pytest.approx(expected, rel=1e-7)
    assert math.isnan(result.ki_limit_routh_hurwitz)     # not one cubic per joint
    assert result.ki_sweep.law == law.name
    assert [check.law for check in result.simulation_checks] == [law.name] * 2
    assert [check.ki for check in result.simulation_checks] == pytest.approx(
        [0.8 * expected, 1.25 * expected], rel=1e-7)
    data = result.to_json_dict()
    assert data["ki_limit_routh_hurwitz"] == "nan"
    assert data["ki_limit_linearized"] == pytest.approx(expected, rel=1e-7)
    text = result.to_markdown()
    assert "does not apply" in text and "Kp Kv = 2000" not in text
    assert "Ki < Kp Kv" not in text
    terminal = report.terminal_report(result)
    assert "Routh-Hurwitz does not apply" in terminal and "Ki = 500" in terminal


def test_a_scaled_integral_law_has_its_own_routh_hurwitz_limit(own):
    """tau = M (Kv de + Kp e + 2 Ki eps) + G: s^3 + Kv s^2 + Kp s + 2 Ki, Ki < Kp Kv / 2."""
    law = own["pid-2ki"]
    assert analysis.routh_hurwitz_limit(law) == pytest.approx(KP * KV / 2, rel=1e-9)
    assert analysis.ki_limit_linearized(law=law) == pytest.approx(KP * KV / 2, rel=1e-7)
    sweep = analysis.ki_sweep(law=law, ki_values=[900.0, 1100.0])
    assert list(sweep.max_real_part < 0) == [True, False]
    cubic = [np.roots([1, KV, KP, 2 * k]).real.max() for k in sweep.ki]
    np.testing.assert_allclose(sweep.max_real_part, cubic, rtol=1e-7)


def test_ki_functions_refuse_a_law_without_integral_action():
    with pytest.raises(tc.ParameterError, match="no integral action"):
        analysis.ki_limit_linearized(law="pd-gravity")
    with pytest.raises(tc.ParameterError, match="no integral action"):
        analysis.simulation_check(law="ct", tf=1.0)


# -- rest is where the law holds the arm ---------------------------------------------

@pytest.mark.parametrize("q_star", [(0.0, 0.0), (0.4, 0.8)])
def test_pd_without_gravity_rests_where_its_spring_carries_the_arm(own, q_star):
    law = own["pd-no-gravity"]
    rest = analysis.rest_analysis(law, at=q_star)
    (point,) = rest.points
    q = np.array(point.q)
    np.testing.assert_allclose(KP * (np.array(q_star) - q), gravity(q), atol=1e-9)
    assert np.abs(q - q_star).max() > 0.05                 # it sags
    assert point.q_d == pytest.approx(q_star) and point.dq == pytest.approx((0, 0), abs=1e-12)
    assert "holds the arm" in point.label
    expected = determinant_roots(matrix_polynomial(
        inertia(q), KV * np.eye(2), KP * np.eye(2) + gravity_stiffness(q)))
    assert_same_poles(rest.poles[0], expected, rtol=1e-7)


def test_an_integral_without_gravity_compensation_winds_up_to_carry_the_arm(own):
    law = own["pid-no-gravity"]
    q_star = np.array([0.3, 0.5])
    point = analysis.rest_point(q_star, law)
    assert point.q == pytest.approx(tuple(q_star), abs=1e-10)
    # M(q*) Ki eps = G(q*): the integral carries the weight.
    np.testing.assert_allclose(inertia(q_star) @ (KI * np.array(point.eps)), gravity(q_star),
                               rtol=1e-9)


# -- the trajectory's horizon -----------------------------------------------------

def test_frozen_times_span_the_horizon_of_the_trajectory():
    periodic = tc.Scenario(trajectory=tc.Sinusoid(period=1.5))
    assert analysis.frozen_times(periodic, 4).tolist() == pytest.approx([0, 0.75, 1.5, 2.25])
    move = tc.Scenario(trajectory=tc.Quintic(start=(0.0, 0.0), end=(0.5, -0.5), duration=2.0))
    assert move.trajectory.horizon == 2.0
    times = analysis.frozen_times(move, 5)
    assert times.tolist() == pytest.approx([0, 0.5, 1.0, 1.5, 2.0])   # its end included


def test_analysis_along_a_quintic_move(own):
    scenario = tc.Scenario(trajectory=tc.Quintic(start=(0.0, 0.0), end=(0.5, -0.5),
                                                 duration=2.0))
    result = analysis.analyze("ct", scenario, times=5)
    assert result.trajectory.times.tolist() == pytest.approx([0, 0.5, 1.0, 1.5, 2.0])
    assert result.trajectory.points[-1].q_d == pytest.approx((0.5, -0.5))
    text = result.to_markdown()
    assert "the move of the reference (0 <= t <= 2 s)" in text
    assert scenario.trajectory.description in text


# -- one diagram, many points and gains ----------------------------------------------

def test_one_diagram_serves_every_linearisation_of_an_analysis(monkeypatch):
    """Two diagrams (closed, and broken at the torques), built once for ~170 linearisations."""
    import control as ct

    built, linearised = [], []
    interconnect, linearize = ct.interconnect, ct.linearize

    def counting_interconnect(*args, **kwargs):
        built.append(kwargs.get("name"))
        return interconnect(*args, **kwargs)

    def counting_linearize(*args, **kwargs):
        linearised.append(args[0].name)
        return linearize(*args, **kwargs)

    monkeypatch.setattr(ct, "interconnect", counting_interconnect)
    monkeypatch.setattr(ct, "linearize", counting_linearize)
    result = analysis.analyze("pid", times=5, at=[(0.5, 1.0)])
    assert len(built) == 2, built
    assert len(linearised) > 100 and set(linearised) <= set(built)
    assert result.ki_sweep.ki.size > 20


@pytest.mark.parametrize("override", [{"ki": 1300.0}, {"kp": 60.0, "kv": 11.0}, {"m2": 1.5}])
def test_params_on_one_diagram_equal_a_rebuilt_diagram(override):
    lin = analysis.Linearizer("pid")
    rebuilt = analysis.Linearizer("pid", tc.Scenario().replace(**override))
    for point in (analysis.rest_point((0.2, 0.4)), analysis.trajectory_point(lin.scenario, 0.7)):
        np.testing.assert_allclose(lin.state_matrix(point, **override),
                                   rebuilt.state_matrix(point), rtol=1e-12, atol=1e-12)
        a, b = lin.loop_at(point, **override), rebuilt.loop_at(point)
        for m in "ABCD":
            np.testing.assert_allclose(getattr(a, m), getattr(b, m), rtol=1e-12, atol=1e-12)


def test_ki_sweep_on_one_diagram_equals_the_cubic_at_every_gain():
    values = np.linspace(0.0, 4100.0, 11)
    sweep = analysis.ki_sweep(ki_values=values)
    cubic = [np.roots([1, KV, KP, k]).real.max() for k in values]
    np.testing.assert_allclose(sweep.max_real_part, cubic, rtol=1e-8, atol=1e-9)
    assert sweep.stability_bracket() == (1640.0, 2050.0)


def test_a_linearizer_keeps_its_own_scenario():
    lin = analysis.Linearizer("ct")
    assert analysis.frozen_time_analysis(lin, tc.Scenario(), times=2).stable
    with pytest.raises(tc.ParameterError, match="its own scenario"):
        analysis.loop_margins(lin, tc.Scenario(kp=50.0))


def test_pid_with_a_heavier_model_rests_with_the_integral_carrying_the_difference():
    """Model m2 = 1.5, arm m2 = 1: M^(q*) Ki eps + G^(q*) = G(q*) at q = q*."""
    scenario = tc.Scenario(model=tc.ArmParams(m2=1.5))
    point = analysis.rest_point((0.0, 0.0), "pid", scenario)
    g = 9.8
    model_inertia = np.array([[2.5 + 1.5 + 3.0, 1.5 + 1.5], [1.5 + 1.5, 1.5]])
    difference = np.array([3 * g, g]) - np.array([2.5 * g + 1.5 * g, 1.5 * g])
    assert point.q == pytest.approx((0.0, 0.0), abs=1e-12)
    np.testing.assert_allclose(KI * model_inertia @ np.array(point.eps), difference,
                               rtol=1e-9, atol=1e-12)
    # Without an integral nothing carries it: no rest point, and the analysis says so.
    with pytest.warns(RuntimeWarning, match="ki = 0: no rest point"):
        analysis.Linearizer("pid", scenario).rest_point((0.0, 0.0), ki=0.0)


def _damped_pd(signals, model, gains):
    """Kp e - Kv dq + G(q): damping on the joint rates, no rate error read."""
    return (gains.kp * signals["e"] - gains.kv * signals["dq"]
            + tc.gravity_torque(signals["q"], model))


def test_a_law_that_reads_no_rate_error_is_analysed_without_warnings():
    """The rate error is unread on purpose: no "unused output" warning (the
    suite turns every warning into an error)."""
    law = tc.Law("damped-pd", _damped_pd, reads=("q", "dq", "e"))
    result = analysis.analyze(law, tc.Scenario(kp=400.0, kv=40.0), times=5)
    assert result.stable
    closed = tc.closed_loop(law)
    assert "de[0]" in closed.output_labels     # still shown by the closed loop
