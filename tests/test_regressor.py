"""The regressor ``Y(q, dq, v, a)``: ``Y (m1, m2 + payload) = M a + C v + G``.

Checked against the package's own ``M``, ``C``, ``G`` and against the
equations written out here from Lewis Example 3.2-2, for random arguments
and arms, with and without a payload.
"""

from math import cos, sin

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.dynamics import regressor, regressor_entries

RNG = np.random.default_rng(22)


def random_arm():
    m1, m2, a1, a2 = RNG.uniform(0.2, 3.0, 4)
    return tc.ArmParams(m1=m1, m2=m2, a1=a1, a2=a2, g=RNG.uniform(1.0, 10.0),
                        payload=RNG.choice([0.0, RNG.uniform(0.1, 2.0)]))


def by_hand(q, dq, v, a, arm):
    """``M a + C v + G`` written out, the tip mass m2 + payload."""
    m1, m2, a1, a2, g = arm.m1, arm.m2 + arm.payload, arm.a1, arm.a2, arm.g
    m11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * cos(q[1])
    m12 = m2 * a2**2 + m2 * a1 * a2 * cos(q[1])
    m22 = m2 * a2**2
    h = m2 * a1 * a2 * sin(q[1])
    c = ((-h * dq[1], -h * (dq[0] + dq[1])), (h * dq[0], 0.0))
    g1 = (m1 + m2) * g * a1 * cos(q[0]) + m2 * g * a2 * cos(q[0] + q[1])
    g2 = m2 * g * a2 * cos(q[0] + q[1])
    return np.array([m11 * a[0] + m12 * a[1] + c[0][0] * v[0] + c[0][1] * v[1] + g1,
                     m12 * a[0] + m22 * a[1] + c[1][0] * v[0] + c[1][1] * v[1] + g2])


@pytest.mark.parametrize("trial", range(40))
def test_regressor_times_masses_is_m_a_plus_c_v_plus_g(trial):
    arm = random_arm()
    q, dq, v, a = RNG.uniform(-3.0, 3.0, (4, 2))
    theta = np.array([arm.m1, arm.tip_mass])
    Y = regressor(q, dq, v, a, arm)
    package = (tc.mass_matrix(q, arm) @ a + tc.coriolis_matrix(q, dq, arm) @ v
               + tc.gravity_torque(q, arm))
    assert Y.shape == (2, 2) and Y[1, 0] == 0.0
    np.testing.assert_allclose(Y @ theta, package, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Y @ theta, by_hand(q, dq, v, a, arm), rtol=1e-12, atol=1e-12)


def test_regressor_does_not_read_the_masses():
    q, dq, v, a = RNG.uniform(-1.0, 1.0, (4, 2))
    heavy = tc.ArmParams(m1=7.0, m2=3.0, payload=2.0)
    np.testing.assert_array_equal(regressor(q, dq, v, a, heavy),
                                  regressor(q, dq, v, a, tc.ArmParams()))


def test_with_v_dq_it_is_the_inverse_dynamics():
    arm = tc.ArmParams(m2=1.3, payload=0.7)
    q, dq, ddq = RNG.uniform(-2.0, 2.0, (3, 2))
    np.testing.assert_allclose(regressor(q, dq, dq, ddq, arm) @ (arm.m1, arm.tip_mass),
                               tc.inverse_dynamics(q, dq, ddq, arm), rtol=1e-12)


def test_columns_of_samples_and_entries_on_floats_agree():
    arm = random_arm()
    q, dq, v, a = RNG.uniform(-2.0, 2.0, (4, 2, 5))
    many = regressor(q, dq, v, a, arm)
    assert many.shape == (2, 2, 5)
    for k in range(5):
        np.testing.assert_allclose(many[:, :, k], regressor(q[:, k], dq[:, k], v[:, k],
                                                            a[:, k], arm), rtol=1e-14)
        entries = regressor_entries(*(float(w[i, k]) for w in (q, dq, v, a) for i in (0, 1)),
                                    arm)
        assert all(isinstance(y, float) for y in entries)
        np.testing.assert_allclose(np.reshape(entries, (2, 2)), many[:, :, k], rtol=1e-14)


def test_a_wrong_shape_is_named():
    with pytest.raises(tc.ParameterError, match="v must have shape"):
        regressor([0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0], tc.ArmParams())
