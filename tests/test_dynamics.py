"""The arm's equations, checked against mechanics rather than against themselves."""

import numpy as np
import pytest

import twolink_ctl as tc

ARMS = [tc.ArmParams(), tc.ArmParams(m1=2.3, m2=0.7, a1=0.8, a2=1.4, g=9.81)]


def random_states(rng, n=20):
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-3, 3, (n, 2))


@pytest.mark.parametrize("arm", ARMS)
def test_mass_matrix_is_symmetric_positive_definite(arm, rng):
    for q, _ in zip(*random_states(rng)):
        m = tc.mass_matrix(q, arm)
        np.testing.assert_allclose(m, m.T, rtol=0, atol=0)
        assert np.all(np.linalg.eigvalsh(m) > 0)


def test_mass_matrix_matches_textbook_entries():
    arm = tc.ArmParams(m1=2.0, m2=3.0, a1=0.5, a2=0.7)
    q = np.array([0.3, 1.1])
    c2 = np.cos(1.1)
    expected = np.array([
        [5 * 0.25 + 3 * 0.49 + 2 * 3 * 0.5 * 0.7 * c2, 3 * 0.49 + 3 * 0.5 * 0.7 * c2],
        [3 * 0.49 + 3 * 0.5 * 0.7 * c2, 3 * 0.49]])
    np.testing.assert_allclose(tc.mass_matrix(q, arm), expected, rtol=1e-15)


@pytest.mark.parametrize("arm", ARMS)
def test_coriolis_vector_is_c_times_dq(arm, rng):
    for q, dq in zip(*random_states(rng)):
        np.testing.assert_allclose(tc.coriolis_matrix(q, dq, arm) @ dq,
                                   tc.coriolis_vector(q, dq, arm), atol=1e-13)


@pytest.mark.parametrize("arm", ARMS)
def test_mdot_minus_2c_is_skew_symmetric(arm, rng):
    h = 1e-6
    for q, dq in zip(*random_states(rng)):
        mdot = (tc.mass_matrix(q + h * dq, arm) - tc.mass_matrix(q - h * dq, arm)) / (2 * h)
        n = mdot - 2 * tc.coriolis_matrix(q, dq, arm)
        np.testing.assert_allclose(n, -n.T, atol=1e-8)
        assert abs(n[0, 1]) > 1e-3 or abs(np.sin(q[1])) < 1e-2  # not trivially zero


@pytest.mark.parametrize("arm", ARMS)
def test_gravity_is_gradient_of_potential_energy(arm, rng):
    h = 1e-6
    for q, _ in zip(*random_states(rng)):
        grad = [(tc.potential_energy(q + h * d, arm) - tc.potential_energy(q - h * d, arm)) / (2 * h)
                for d in np.eye(2)]
        np.testing.assert_allclose(tc.gravity_torque(q, arm), grad, atol=1e-7)


@pytest.mark.parametrize("arm", ARMS)
def test_equations_match_lagrange_from_energies(arm, rng):
    """d/dt(dL/d dq) - dL/dq = tau, evaluated by finite differences of T and U."""
    h = 1e-5
    for q, dq in zip(*random_states(rng, 5)):
        ddq = rng.uniform(-2, 2, 2)
        tau = tc.inverse_dynamics(q, dq, ddq, arm)

        def lagrangian(qq, dqq):
            return tc.kinetic_energy(qq, dqq, arm) - tc.potential_energy(qq, arm)

        def dl_ddq(qq, dqq):
            return np.array([(lagrangian(qq, dqq + h * d) - lagrangian(qq, dqq - h * d)) / (2 * h)
                             for d in np.eye(2)])

        dt = 1e-5
        ddt = (dl_ddq(q + dt * dq, dq + dt * ddq) - dl_ddq(q - dt * dq, dq - dt * ddq)) / (2 * dt)
        dl_dq = np.array([(lagrangian(q + h * d, dq) - lagrangian(q - h * d, dq)) / (2 * h)
                          for d in np.eye(2)])
        np.testing.assert_allclose(ddt - dl_dq, tau, atol=2e-4)


@pytest.mark.parametrize("arm", ARMS)
def test_forward_dynamics_inverts_inverse_dynamics(arm, rng):
    for q, dq in zip(*random_states(rng)):
        ddq = rng.uniform(-5, 5, 2)
        tau = tc.inverse_dynamics(q, dq, ddq, arm)
        np.testing.assert_allclose(tc.forward_dynamics(q, dq, tau, arm), ddq, atol=1e-11)


def test_tool_position_known_configurations():
    arm = tc.ArmParams(a1=1.0, a2=0.5)
    np.testing.assert_allclose(tc.tool_position([0, 0], arm), [1.5, 0], atol=1e-15)
    np.testing.assert_allclose(tc.tool_position([np.pi / 2, 0], arm), [0, 1.5], atol=1e-15)
    np.testing.assert_allclose(tc.tool_position([0, np.pi / 2], arm), [1, 0.5], atol=1e-15)
    np.testing.assert_allclose(tc.elbow_position([np.pi, 0.3], arm), [-1, 0], atol=1e-15)


def test_tool_jacobian_matches_finite_differences(rng):
    arm = ARMS[1]
    h = 1e-7
    for q, _ in zip(*random_states(rng)):
        fd = np.column_stack([(tc.tool_position(q + h * d, arm) - tc.tool_position(q - h * d, arm)) / (2 * h)
                              for d in np.eye(2)])
        np.testing.assert_allclose(tc.tool_jacobian(q, arm), fd, atol=1e-8)


def test_vectorised_forms_match_single_samples(rng):
    arm = ARMS[1]
    q, dq = (a.T for a in random_states(rng, 7))
    for i in range(7):
        np.testing.assert_allclose(tc.tool_position(q, arm)[:, i], tc.tool_position(q[:, i], arm))
        np.testing.assert_allclose(tc.gravity_torque(q, arm)[:, i], tc.gravity_torque(q[:, i], arm))
        np.testing.assert_allclose(tc.mass_matrix(q, arm)[:, :, i], tc.mass_matrix(q[:, i], arm))
        np.testing.assert_allclose(tc.kinetic_energy(q, dq, arm)[i],
                                   tc.kinetic_energy(q[:, i], dq[:, i], arm))


def test_unforced_arm_conserves_energy():
    import control as ct

    arm = tc.ArmParams()
    sys = tc.arm_system(arm)
    t = np.linspace(0, 10, 501)
    x0 = [0.4, -0.9, 1.0, -0.5]
    resp = ct.input_output_response(sys, t, np.zeros((2, t.size)), x0,
                                    solve_ivp_method="DOP853",
                                    solve_ivp_kwargs={"rtol": 1e-12, "atol": 1e-12})
    q, dq = resp.states[:2], resp.states[2:]
    energy = tc.total_energy(q, dq, arm)
    assert np.ptp(q[1]) > 1.0  # it really swings
    scale = np.ptp(tc.potential_energy(q, arm))
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * scale


@pytest.mark.parametrize("bad", [{"m1": 0}, {"m2": -1}, {"a1": float("nan")},
                                 {"a2": float("inf")}, {"g": "9.8"}, {"m1": True}])
def test_arm_params_reject_non_physical_values(bad):
    with pytest.raises(tc.ParameterError, match=next(iter(bad))):
        tc.ArmParams(**bad)
