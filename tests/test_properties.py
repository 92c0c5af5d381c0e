"""The arm's mechanics as properties over random parameters and states."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import twolink_ctl as tc

positive = st.floats(min_value=0.05, max_value=20.0)
angle = st.floats(min_value=-2 * np.pi, max_value=2 * np.pi)
rate = st.floats(min_value=-10.0, max_value=10.0)
torque = st.floats(min_value=-200.0, max_value=200.0)

arms = st.builds(tc.ArmParams, m1=positive, m2=positive, a1=positive, a2=positive,
                 g=st.floats(min_value=0.1, max_value=30.0))
pairs = lambda s: st.tuples(s, s).map(np.array)  # noqa: E731

SETTINGS = settings(max_examples=150, deadline=None)


@SETTINGS
@given(arms, pairs(angle))
def test_mass_matrix_symmetric_positive_definite(arm, q):
    m = tc.mass_matrix(q, arm)
    assert m[0, 1] == m[1, 0]
    eig = np.linalg.eigvalsh(m)
    # det M = m2 a1^2 a2^2 (m1 + m2 sin^2 q2) > 0: bounded away from zero.
    assert eig.min() > 0
    det = np.linalg.det(m)
    expected = arm.m2 * arm.a1**2 * arm.a2**2 * (arm.m1 + arm.m2 * np.sin(q[1])**2)
    # det is a difference of two products of up to m11 m22: compare on that scale.
    np.testing.assert_allclose(det, expected, rtol=0, atol=1e-13 * m[0, 0] * m[1, 1])


@SETTINGS
@given(arms, pairs(angle), pairs(rate))
def test_mdot_minus_2c_skew_symmetric(arm, q, dq):
    h = 1e-5
    # dM/dt = sum_k dM/dq_k dq_k, each partial by a central difference.
    mdot = sum((tc.mass_matrix(q + h * d, arm) - tc.mass_matrix(q - h * d, arm)) / (2 * h) * rate
               for d, rate in zip(np.eye(2), dq))
    n = mdot - 2 * tc.coriolis_matrix(q, dq, arm)
    scale = np.abs(tc.mass_matrix(q, arm)).max() * (1 + np.abs(dq).max())
    np.testing.assert_allclose(n + n.T, 0, atol=1e-8 * scale)


@SETTINGS
@given(arms, pairs(angle), pairs(rate), pairs(torque))
def test_power_balance(arm, q, dq, tau):
    """dE/dt = dq . tau: the only power into the arm is the joint torques'."""
    ddq = tc.forward_dynamics(q, dq, tau, arm)
    h = 1e-6
    de_dt = (tc.total_energy(q + h * dq, dq + h * ddq, arm)
             - tc.total_energy(q - h * dq, dq - h * ddq, arm)) / (2 * h)
    power = dq @ tau
    scale = 1 + np.abs(dq) @ (np.abs(tau) + np.abs(tc.gravity_torque(q, arm)))
    np.testing.assert_allclose(de_dt, power, atol=1e-5 * scale)


@SETTINGS
@given(arms, pairs(angle), pairs(rate))
def test_tool_velocity_is_jacobian_times_rates(arm, q, dq):
    h = 1e-6
    fd = (tc.tool_position(q + h * dq, arm) - tc.tool_position(q - h * dq, arm)) / (2 * h)
    scale = (arm.a1 + arm.a2) * (1 + np.abs(dq).sum())
    np.testing.assert_allclose(tc.tool_jacobian(q, arm) @ dq, fd, atol=1e-7 * scale)


@SETTINGS
@given(arms, pairs(angle))
def test_tool_stays_within_reach(arm, q):
    r = np.hypot(*tc.tool_position(q, arm))
    assert abs(arm.a1 - arm.a2) - 1e-9 <= r <= arm.a1 + arm.a2 + 1e-9


@SETTINGS
@given(arms, pairs(angle), pairs(rate), pairs(torque))
def test_inverse_dynamics_inverts_forward_dynamics(arm, q, dq, tau):
    ddq = tc.forward_dynamics(q, dq, tau, arm)
    scale = 1 + np.abs(tau).max() + np.abs(tc.nonlinear_torque(q, dq, arm)).max()
    np.testing.assert_allclose(tc.inverse_dynamics(q, dq, ddq, arm), tau, rtol=0,
                               atol=1e-11 * scale * np.linalg.cond(tc.mass_matrix(q, arm)))
