"""Digital control: the sampled loop against a flat model written here, and its limit.

The flat model is the arm's equations written out (Lewis Example 3.2-2),
each law's torque written out, the torque held from one instant to the
next (``solve_ivp`` at rtol = atol = 1e-12 on each interval), the integral
and a law's states stepped by forward Euler, and a computed torque applied
one sample late with a delay.  None of twolink_ctl's code is in it.

The largest stable sample period in closed form (Jury's test on a double
integrator under a held PD) is checked against the discrete linearisation's
poles and against simulation.
"""

from math import cos, pi, sin

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from twolink_ctl.analysis.sampling import (SampledLinearizer, characteristic_polynomial,
                                           effective_gains, t_max_closed_form, t_max_linearized,
                                           t_max_simulated, zero_order_hold)
from twolink_ctl.laws_textbook import ADAPTIVE
from twolink_ctl.sampled import (check_compute_delay, check_sample_period, instants,
                                 simulate_sampled)

# -- the flat model -----------------------------------------------------------------


def reference(t, amp=0.1, per=1.0):
    w = pi / per
    return ((amp * sin(w * t), amp * cos(w * t)), (amp * w * cos(w * t), -amp * w * sin(w * t)),
            (-amp * w * w * sin(w * t), -amp * w * w * cos(w * t)))


def arm_terms(p, x):
    """``(M11, M12, M22, V1, V2, G1, G2)``, ``p = (m1, m2 + payload, a1, a2, g)``."""
    m1, m2, a1, a2, g = p
    m11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * cos(x[1])
    m12 = m2 * a2**2 + m2 * a1 * a2 * cos(x[1])
    m22 = m2 * a2**2
    h = m2 * a1 * a2 * sin(x[1])
    v1, v2 = -h * (2 * x[2] * x[3] + x[3]**2), h * x[2]**2
    g1 = (m1 + m2) * g * a1 * cos(x[0]) + m2 * g * a2 * cos(x[0] + x[1])
    g2 = m2 * g * a2 * cos(x[0] + x[1])
    return m11, m12, m22, v1, v2, g1, g2


def arm_rhs(plant, tau):
    def rhs(t, x):
        m11, m12, m22, v1, v2, g1, g2 = arm_terms(plant, x)
        r1, r2 = tau[0] - v1 - g1, tau[1] - v2 - g2
        det = m11 * m22 - m12 * m12
        return [x[2], x[3], (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det]
    return rhs


def flat_controller(law, model, kp, kv, ki, lam=5.0, kd=20.0, gamma=5.0):
    """``(torque(t, x, z), dz/dt(t, x, z), z0)``: z the integral or theta_hat."""
    def signals(t, x):
        qd, dqd, ddqd = reference(t)
        return (qd[0] - x[0], qd[1] - x[1]), (dqd[0] - x[2], dqd[1] - x[3]), dqd, ddqd

    def torque(t, x, z):
        e, de, dqd, ddqd = signals(t, x)
        m11, m12, m22, v1, v2, g1, g2 = arm_terms(model, x)
        if law == "ct":
            a = [ddqd[j] + kv * de[j] + kp * e[j] for j in (0, 1)]
            return (m11 * a[0] + m12 * a[1] + v1 + g1, m12 * a[0] + m22 * a[1] + v2 + g2)
        if law == "pid":
            a = [kv * de[j] + kp * e[j] + ki * z[j] for j in (0, 1)]
            return (m11 * a[0] + m12 * a[1] + g1, m12 * a[0] + m22 * a[1] + g2)
        y = regressor_by_hand(x, e, de, dqd, ddqd, model, lam)
        s = [de[j] + lam * e[j] for j in (0, 1)]
        return (y[0][0] * z[0] + y[0][1] * z[1] + kd * s[0],
                y[1][0] * z[0] + y[1][1] * z[1] + kd * s[1])

    def derivative(t, x, z):
        e, de, dqd, ddqd = signals(t, x)
        if law == "pid":
            return e
        if law == "adaptive":
            y = regressor_by_hand(x, e, de, dqd, ddqd, model, lam)
            s = [de[j] + lam * e[j] for j in (0, 1)]
            return (gamma * (y[0][0] * s[0] + y[1][0] * s[1]),
                    gamma * (y[0][1] * s[0] + y[1][1] * s[1]))
        return (0.0, 0.0)

    z0 = (model[0], model[1]) if law == "adaptive" else (0.0, 0.0)
    return torque, derivative, z0


def regressor_by_hand(x, e, de, dqd, ddqd, model, lam):
    _, _, a1, a2, g = model
    v = [dqd[j] + lam * e[j] for j in (0, 1)]
    a = [ddqd[j] + lam * de[j] for j in (0, 1)]
    c1, c2, s2, c12 = cos(x[0]), cos(x[1]), sin(x[1]), cos(x[0] + x[1])
    y11 = a1**2 * a[0] + g * a1 * c1
    y12 = ((a1**2 + a2**2 + 2 * a1 * a2 * c2) * a[0] + (a2**2 + a1 * a2 * c2) * a[1]
           - a1 * a2 * s2 * (x[3] * v[0] + (x[2] + x[3]) * v[1]) + g * a1 * c1 + g * a2 * c12)
    y22 = (a2**2 + a1 * a2 * c2) * a[0] + a2**2 * a[1] + a1 * a2 * s2 * x[2] * v[0] + g * a2 * c12
    return ((y11, y12), (0.0, y22))


def flat_sampled(law, period, delay, tf, samples, plant=(1.0, 1.0, 1.0, 1.0, 9.8), model=None,
                 x0=(0.1, 0.0, 0.0, 0.0), **gains):
    """``(t, q, tau)`` of the sampled loop, integrated interval by interval."""
    model = plant if model is None else model
    torque, derivative, z = flat_controller(law, model, **{"kp": 100.0, "kv": 20.0,
                                                         "ki": 500.0, **gains})
    t_out = np.linspace(0.0, tf, samples)
    count = int(np.floor(tf / period * (1 + 1e-9))) + 1
    x, queued = np.array(x0, float), (0.0, 0.0)
    q, tau = np.zeros((2, samples)), np.zeros((2, samples))
    for k in range(count):
        t_k = k * period
        t_next = tf if k == count - 1 else (k + 1) * period
        new = torque(t_k, x, z)
        held, queued = (new, queued) if delay == 0 else (queued, new)
        dz = derivative(t_k, x, z)
        z = (z[0] + period * dz[0], z[1] + period * dz[1])
        rows = (t_out >= t_k - 1e-9 * period) & ((t_out < t_next - 1e-9 * period)
                                                 | (k == count - 1))
        if t_next > t_k:
            sol = solve_ivp(arm_rhs(plant, held), (t_k, t_next), x, method="DOP853",
                            rtol=1e-12, atol=1e-12, dense_output=True)
            if rows.any():
                q[:, rows] = sol.sol(np.clip(t_out[rows], t_k, t_next))[:2]
            x = sol.y[:, -1]
        else:
            q[:, rows] = x[:2, None]
        tau[:, rows] = np.array(held)[:, None]
    return t_out, q, tau


# -- against the flat model --------------------------------------------------------

@pytest.mark.parametrize("law", ["ct", "pid"])
@pytest.mark.parametrize("period", [0.01, 0.037])
@pytest.mark.parametrize("delay", [0, 1])
def test_sampled_loop_matches_the_flat_model(law, period, delay):
    scenario = tc.Scenario(tf=1.5, samples=61, rtol=1e-12, atol=1e-12)
    result = simulate_sampled(law, scenario, period, delay)
    t, q, tau = flat_sampled(law, period, delay, 1.5, 61)
    assert result.status == "ok"
    np.testing.assert_allclose(result.t, t, rtol=0, atol=0)
    assert np.max(np.abs(result.q - q)) <= 1e-8
    np.testing.assert_allclose(result.tau, tau, rtol=1e-8, atol=1e-6)


def test_adaptive_law_sampled_with_payload_and_model_error():
    arm = tc.ArmParams(m2=1.2, payload=0.8)
    model = tc.ArmParams(m1=0.9)
    scenario = tc.Scenario(arm=arm, model=model, tf=1.2, samples=41, rtol=1e-12, atol=1e-12)
    for delay in (0, 1):
        result = simulate_sampled(ADAPTIVE, scenario, 0.005, delay)
        t, q, tau = flat_sampled("adaptive", 0.005, delay, 1.2, 41, plant=(1.0, 2.0, 1, 1, 9.8),
                                 model=(0.9, 1.0, 1.0, 1.0, 9.8))
        assert result.status == "ok"
        assert np.max(np.abs(result.q - q)) <= 1e-8


def test_the_gap_to_the_continuous_loop_is_proportional_to_the_period():
    scenario = tc.Scenario(tf=1.0, samples=101)
    continuous = tc.simulate("ct", scenario)
    gaps = [np.max(np.abs(simulate_sampled("ct", scenario, period).q - continuous.q))
            for period in (0.001, 0.004)]
    # Zero-order hold: an error of first order in T (measured 1.9e-4 and 7.7e-4 rad).
    assert gaps[0] < 3e-4 and 3.8 < gaps[1] / gaps[0] < 4.2


def test_held_torque_is_a_step_function_and_the_integral_is_forward_euler():
    scenario = tc.Scenario(tf=0.2, samples=201)     # outputs every 1 ms, instants every 10 ms
    result = simulate_sampled("pid", scenario, 0.01)
    for k in range(20):
        inside = (result.t >= k * 0.01 - 1e-12) & (result.t < (k + 1) * 0.01 - 1e-12)
        assert np.ptp(result.tau[:, inside], axis=1).max() == 0.0
        assert np.ptp(result.eps[:, inside], axis=1).max() == 0.0
    at = [int(round(k * 10)) for k in range(20)]
    eps = np.cumsum(0.01 * result.e[:, at], axis=1)
    np.testing.assert_allclose(result.eps[:, at[1:]], eps[:, :-1], rtol=1e-12, atol=1e-15)


def test_delay_one_applies_zero_then_the_previous_result():
    scenario = tc.Scenario(tf=0.1, samples=11)
    now = simulate_sampled("ct", scenario, 0.01)
    late = simulate_sampled("ct", scenario, 0.01, compute_delay=1)
    assert np.all(late.tau[:, 0] == 0.0)
    np.testing.assert_array_equal(late.tau[:, 1], now.tau[:, 0])


def test_an_instant_at_tf_and_one_before_it():
    assert instants(1.0, 0.1).size == 11 and instants(1.0, 0.03).size == 34
    result = simulate_sampled("ct", tc.Scenario(tf=1.0, samples=11), 0.03)
    assert result.status == "ok" and result.t[-1] == 1.0


def test_an_unstable_period_diverges_and_says_so():
    result = simulate_sampled("ct", tc.Scenario(tf=10.0), 0.2)
    assert result.status == "diverged" and result.stopped_at is not None
    assert result.t[-1] <= result.stopped_at


@pytest.mark.parametrize("bad", [0, -0.01, float("nan"), 11.0, "x"])
def test_bad_sample_periods_are_one_line_errors(bad):
    with pytest.raises(tc.ParameterError) as caught:
        check_sample_period(bad, 10.0)
    assert "\n" not in str(caught.value) and "sample_period" in str(caught.value)


@pytest.mark.parametrize("bad", [2, -1, 0.5, True, "1"])
def test_bad_compute_delays_are_one_line_errors(bad):
    with pytest.raises(tc.ParameterError, match="compute_delay must be"):
        check_compute_delay(bad)


# -- the largest stable sample period -----------------------------------------------

@pytest.mark.parametrize("kp, kv", [(100.0, 20.0), (64.0, 30.0), (400.0, 8.0)])
def test_closed_form_limit_is_the_discrete_linearisations(kp, kv):
    lin = SampledLinearizer("ct", tc.Scenario(kp=kp, kv=kv))
    for delay in (0, 1):
        closed = t_max_closed_form(kp, kv, delay)
        assert t_max_linearized(lin, compute_delay=delay) == pytest.approx(closed, rel=1e-7)
        # Just inside, every pole inside the circle; just outside, one not.
        assert lin.at(closed * 0.999, delay).stable and not lin.at(closed * 1.001, delay).stable
    assert t_max_closed_form(kp, kv) == min(2 * kv / kp, 2 / kv)


def test_discrete_poles_are_the_closed_forms_per_joint():
    lin = SampledLinearizer("ct", tc.Scenario(kp=64.0, kv=12.0))
    for delay in (0, 1):
        for period in (0.02, 0.07):
            joint = characteristic_polynomial(64.0, 12.0, period, delay)
            # The two joints' polynomials (the delayed loop's held torques are
            # the cubic's third state).
            expected = np.polymul(joint, joint)
            found = np.real(np.poly(lin.at(period, delay).poles))
            np.testing.assert_allclose(found, expected, atol=1e-7)


def test_robust_law_is_a_pd_of_larger_gains_in_its_boundary_layer():
    scenario = tc.Scenario(law_params={"rho": 10.0, "phi": 0.5, "lam": 3.0})
    kp, kv = effective_gains("robust", scenario)
    assert (kp, kv) == (100.0 + 20.0 * 3.0, 20.0 + 20.0)
    assert t_max_linearized("robust", scenario) == pytest.approx(t_max_closed_form(kp, kv),
                                                                 rel=1e-7)


@pytest.mark.parametrize("law, delay", [("ct", 0), ("pid", 1)])
def test_simulated_limit_agrees_with_the_linearisation(law, delay):
    scenario = tc.Scenario(kp=64.0, kv=12.0, ki=200.0)
    linear = t_max_linearized(law, scenario, delay)
    simulated = t_max_simulated(law, scenario, delay, guess=linear, rtol=1e-2, tf=200 * linear)
    low, high = simulated.bracket
    assert low <= linear * 1.002 and high >= linear * 0.998 and high - low <= 0.01 * high
    if law == "ct":
        assert linear == pytest.approx(t_max_closed_form(64.0, 12.0, delay), rel=1e-7)


def test_zero_order_hold_is_control_sample_systems():
    import control as ct

    a, b = SampledLinearizer("pid").arm
    for period in (1e-3, 0.1, 5.0):
        phi, gamma = zero_order_hold(a, b, period)
        held = ct.sample_system(ct.ss(a, b, np.eye(4), 0), period, method="zoh")
        np.testing.assert_allclose(phi, held.A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(gamma, held.B, rtol=1e-12, atol=1e-12)


def test_with_delay_the_cubics_smallest_root_binds_on_a_grid_of_gains():
    for kp in np.geomspace(1e-2, 1e5, 8):
        for kv in np.geomspace(1e-2, 1e4, 8):
            roots = np.roots([kp**2 / 4, -kv * kp, 1.5 * kp + kv**2, -kv])
            smallest = min(r.real for r in roots if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0)
            assert t_max_closed_form(kp, kv, 1) == pytest.approx(smallest, rel=1e-12)
            # Below the limit every root of the cubic is inside the circle, above one is not.
            for factor, inside in ((0.99, True), (1.01, False)):
                z = np.roots(characteristic_polynomial(kp, kv, factor * smallest, 1))
                assert (np.max(np.abs(z)) < 1) == inside


def test_linearised_along_the_reference_and_with_the_adaptive_laws_estimates():
    from twolink_ctl.analysis.linearize import rest_point
    from twolink_ctl.analysis.points import trajectory_point

    scenario = tc.Scenario()
    along = SampledLinearizer("ct", scenario, point=trajectory_point(scenario, 0.3))
    # Frozen on Lewis's slow reference the loop is nearly the rest loop.
    assert t_max_linearized(along) == pytest.approx(0.1, rel=2e-3)
    # At rest with link 2 upright gravity shows only m1 + m2: one direction
    # of the estimates has no dynamics, a pole at 1 that is no instability.
    upright = rest_point((0.0, np.pi / 2))
    adaptive = SampledLinearizer(ADAPTIVE, scenario, point=upright)
    assert adaptive.state_labels[-2:] == ["controller_theta_hat[0]", "controller_theta_hat[1]"]
    assert np.min(np.abs(adaptive.at(1e-3).poles - 1.0)) < 1e-12
    assert adaptive.at(1e-3).stable
    # Horizontal, gravity shows both masses: every pole inside the circle.
    assert SampledLinearizer(ADAPTIVE, scenario).at(1e-3).magnitudes[0] < 1.0 - 1e-4


def test_analyze_reports_the_digital_loop_and_its_largest_period(tmp_path):
    """``analyze --sample-period``: the discrete poles at rest and T_max, closed
    form (min(2 Kv/Kp, 2/Kv) = 0.1 s at Lewis's gains) beside the linearisation."""
    import json

    from conftest import run_command

    status, stdout, stderr = run_command("analyze", "--law", "ct", "--sample-period", "0.02",
                                         "--times", "3", "--no-plots", "--no-simulation-check",
                                         "--out", tmp_path)
    assert status == 0, stderr
    assert "law ct, digital (T = 0.02 s, delay 0)" in stdout
    record = json.loads((tmp_path / "run.json").read_text())["analysis"]["digital"]["ct"]
    assert record["stable"] and max(record["pole_magnitudes"]) < 1
    limits = record["largest_stable_period"]
    assert limits["closed_form"] == pytest.approx(0.1, rel=1e-12)
    assert limits["linearized"] == pytest.approx(0.1, rel=1e-6)
    assert limits["simulated"] is None
