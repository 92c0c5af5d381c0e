"""Beyond Example 3.4-1: a payload, motors with a torque limit, joint friction."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from reference import reference_run


def test_nothing_added_changes_nothing(default_results):
    """Zero payload, no friction, no limit: today's runs, bit for bit."""
    for law in ("ct", "pid"):
        again = tc.simulate(law, tc.Scenario(arm=tc.ArmParams(payload=0.0,
                                                              viscous=(0.0, 0.0))))
        np.testing.assert_array_equal(again.q, default_results[law].q)
        np.testing.assert_array_equal(again.tau, default_results[law].tau)
        assert again.tau_cmd is None


def test_a_payload_is_mass_at_the_tool():
    arm = tc.ArmParams(m2=0.7, payload=0.5)
    q = np.array([0.3, 0.9])
    np.testing.assert_allclose(tc.mass_matrix(q, arm), tc.mass_matrix(q, tc.ArmParams(m2=1.2)))
    np.testing.assert_allclose(tc.gravity_torque(q, arm),
                               tc.gravity_torque(q, tc.ArmParams(m2=1.2)))


def test_an_unknown_payload_breaks_computed_torque_and_a_known_one_does_not():
    unknown = tc.simulate("ct", payload=0.5, tf=6.0, samples=601)
    known = tc.simulate("ct", payload=0.5, model_payload=0.5, tf=6.0, samples=601)
    # e(0) = q_d(0) - q(0), de(0) = dq_d(0): the closed form of e'' + 20 e' + 100 e = 0.
    t, e0, de0 = known.t, np.array([-0.1, 0.1]), np.array([0.1 * np.pi, 0.0])
    closed = (e0[:, None] + (de0[:, None] + 10 * e0[:, None]) * t) * np.exp(-10 * t)
    assert np.abs(known.e - closed).max() < 1e-9
    assert unknown.metrics()["max_error_last_half"] > 1e-4
    # An independent flat integration: the plant's m2 grows by the payload,
    # the controller's does not.
    flat = reference_run("ct", t, plant=(1.0, 1.5, 1.0, 1.0, 9.8),
                         model=(1.0, 1.0, 1.0, 1.0, 9.8))
    assert np.abs(unknown.q - flat["q"]).max() < 1e-9


def test_model_error_scales_what_the_controller_believes():
    s = tc.Scenario(model=tc.ArmParams(payload=0.5)).with_model_error(0.2)
    m = s.controller_model
    assert (m.m1, m.m2, m.a1, m.a2, m.payload) == pytest.approx((1.2, 1.2, 1.2, 1.2, 0.6))
    assert s.arm == tc.ArmParams() and m.g == 9.8
    # A payload the controller is not told of stays unknown under model error.
    untold = tc.Scenario(arm=tc.ArmParams(payload=0.5)).with_model_error(0.2)
    assert untold.controller_model.payload == 0.0 and untold.arm.payload == 0.5


def peak(result):
    return np.abs(result.tau).max(axis=1)


def test_the_applied_torque_never_exceeds_the_limit():
    limit = (32.0, 11.0)
    r = tc.simulate("pid", tau_max=limit, anti_windup="backcalc", tf=4.0, samples=2001)
    assert r.status == "ok"
    assert np.all(np.abs(r.tau[0]) <= limit[0]) and np.all(np.abs(r.tau[1]) <= limit[1])
    assert np.abs(r.tau_cmd[0]).max() > 32.0        # the controller asked for more
    for joint in range(2):
        inside = np.abs(r.tau_cmd[joint]) <= limit[joint]
        assert not inside.all()                     # the limit was active...
        np.testing.assert_array_equal(r.tau[joint, inside], r.tau_cmd[joint, inside])
        np.testing.assert_array_equal(np.abs(r.tau[joint, ~inside]), limit[joint])


def test_a_limit_above_the_peak_torque_changes_nothing(default_results):
    free = default_results["pid"]
    above = tuple(1.01 * peak(free))
    r = tc.simulate("pid", tau_max=above)
    np.testing.assert_allclose(r.q, free.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.tau, free.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.tau_cmd, r.tau, rtol=0, atol=0)


def test_the_csv_keeps_applied_torque_and_adds_the_commanded(tmp_path):
    r = tc.simulate("pid", tau_max=(30.0, 10.0), tf=1.0, samples=11)
    path = tmp_path / "pid.csv"
    r.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == "t,q1,q2,dq1,dq2,q1d,q2d,e1,e2,tau1,tau2,tau1_cmd,tau2_cmd,eps1,eps2"


def test_anti_windup_keeps_a_tightly_limited_pid_loop():
    """pid with tau_max = (32, 11) N m, below the free run's peaks (35.1, 12.3).

    Checked by hand (DOP853, defaults): without anti-windup the integral
    winds up while the torque is cut, the commands grow past 700 N m and the
    arm is lost (diverged, second-half error 3.35 rad); clamping the
    integral keeps it at 0.30 rad, back-calculation (Kb = 0.1 rad/(N m)) at
    0.23 rad.
    """
    limit = {"tau_max": (32.0, 11.0)}
    none = tc.simulate("pid", **limit)
    clamp = tc.simulate("pid", anti_windup="clamp", **limit)
    backcalc = tc.simulate("pid", anti_windup="backcalc", **limit)
    assert none.diverged and np.abs(none.tau_cmd).max() > 500
    assert clamp.status == backcalc.status == "ok"
    assert 0.25 < clamp.metrics()["max_error_last_half"] < 0.35
    assert 0.2 < backcalc.metrics()["max_error_last_half"] < 0.27
    assert np.abs(backcalc.tau_cmd).max() < 40


def test_anti_windup_needs_integral_action_and_a_limit():
    with pytest.raises(tc.ParameterError, match="needs a law with integral action; ct has none"):
        tc.closed_loop("ct", tc.Scenario(tau_max=(30.0, 10.0), anti_windup="clamp"))
    with pytest.raises(tc.ParameterError, match="needs a torque limit"):
        tc.Scenario(anti_windup="clamp")
    with pytest.raises(tc.ParameterError, match="did you mean 'backcalc'"):
        tc.Scenario(tau_max=(30.0, 10.0), anti_windup="backcalk")


def unforced_energy(arm, x0, tf=6.0):
    """Integrate the arm alone with zero torque: (t, energy, final state)."""
    system = tc.arm_system(arm)

    def rhs(t, x):
        return system.dynamics(t, x, [0.0, 0.0])

    sol = solve_ivp(rhs, (0, tf), x0, method="DOP853", rtol=1e-11, atol=1e-11,
                    dense_output=True, t_eval=np.linspace(0, tf, 3001))
    return sol.t, tc.total_energy(sol.y[:2], sol.y[2:], arm), sol.y[:, -1]


def test_friction_dissipates_and_the_arm_comes_to_rest_hanging_down():
    arm = tc.ArmParams(viscous=(2.0, 1.0), coulomb=(0.5, 0.3))
    t, energy, final = unforced_energy(arm, [0.3, 0.5, 0.0, 0.0], tf=40.0)
    assert np.all(np.diff(energy) <= 1e-9)                 # non-increasing
    assert energy[-1] < energy[0] - 10.0
    # At rest at a gravity equilibrium: hanging straight down, q = (-pi/2, 0).
    np.testing.assert_allclose(final[2:], 0.0, atol=1e-3)
    np.testing.assert_allclose(np.cos(final[0]), 0.0, atol=2e-2)
    assert np.sin(final[0]) < 0 and abs(final[1]) < 2e-2


def test_without_friction_the_energy_is_conserved():
    t, energy, _ = unforced_energy(tc.ArmParams(), [0.3, 0.5, 0.0, 0.0], tf=5.0)
    assert np.ptp(energy) < 1e-8


def test_friction_is_compensated_only_where_the_controller_is_told_of_it():
    """ct is the inverse dynamics of the arm the controller believes in.

    Told of the friction ([model] with it), ct cancels it and tracks with the
    closed-form error again; untold (the default) it does not.  Another law
    opts in by adding ``friction_torque(dq, model)`` itself.
    """
    arm = tc.ArmParams(viscous=(1.0, 0.5), coulomb=(0.4, 0.2))
    run = {"arm": arm, "tf": 4.0, "samples": 401}
    told = tc.simulate("ct", model=arm, **run)
    untold = tc.simulate("ct", **run)
    assert told.metrics()["max_error_last_half"] < 1e-8
    assert untold.metrics()["max_error_last_half"] > 1e-4

    def gravity_and_friction(signals, model, gains):
        return (tc.LAWS["ct-gravity"].torque(signals, model, gains)
                + tc.friction_torque(signals["dq"], model))

    law = tc.Law("ct-gravity-friction-test", gravity_and_friction,
                 ("q", "dq", "ddq_d", "e", "de"))
    compensated = tc.simulate(law, model=arm, **run).metrics()["max_error_last_half"]
    plain = tc.simulate("ct-gravity", model=arm, **run).metrics()["max_error_last_half"]
    assert compensated < plain / 5


@pytest.mark.parametrize("kwargs,message", [
    ({"arm": {"payload": -1.0}}, r"payload = -1.0 is outside the range 0 to 1000"),
    ({"arm": {"viscous": (-0.1, 0.0)}}, r"viscous\[0\] = -0.1 is outside the range 0 to 1000"),
    ({"arm": {"coulomb": (0.0,)}}, r"coulomb must have 2 entries"),
    ({"tau_max": (0.0, 5.0)}, r"tau_max\[0\] must be positive"),
    ({"tau_max": (-3.0, 5.0)}, r"tau_max\[0\] must be positive"),
    ({"tau_max": 5.0}, r"tau_max must be a list of 2 numbers"),
])
def test_bad_values_are_one_line_errors(kwargs, message):
    with pytest.raises(tc.ParameterError, match=message) as err:
        if "arm" in kwargs:
            tc.ArmParams(**kwargs["arm"])
        else:
            tc.Scenario(**kwargs)
    assert "\n" not in str(err.value)


def test_new_model_file_sections_and_keys(tmp_path):
    s = tc.Scenario(arm=tc.ArmParams(payload=0.4, viscous=(0.5, 0.2)),
                    model=tc.ArmParams(payload=0.1), tau_max=(40.0, 15.0),
                    anti_windup="backcalc", backcalc_gain=0.2)
    path = tmp_path / "limits.toml"
    path.write_text(s.to_toml())
    assert "[actuators]" in path.read_text()
    assert tc.Scenario.from_toml(path) == s
    path.write_text(s.to_toml().replace("anti_windup", "antiwindup"))
    with pytest.raises(tc.ParameterError,
                       match=r"unknown key actuators.antiwindup \(did you mean 'anti_windup'\?\)"):
        tc.Scenario.from_toml(path)
    path.write_text(s.to_toml().replace("payload = 0.4", "payloud = 0.4"))
    with pytest.raises(tc.ParameterError, match=r"unknown key arm.payloud \(did you mean 'payload'"):
        tc.Scenario.from_toml(path)


def test_the_new_blocks_are_in_the_drawn_diagram():
    s = tc.Scenario(tau_max=(40.0, 15.0), anti_windup="clamp")
    dot = tc.diagram_dot(tc.closed_loop("pid", s), s)
    assert "actuators" in dot and "tau_cmd" in dot
