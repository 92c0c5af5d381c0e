"""Robust and adaptive computed torque against flat models written here.

Each flat model is the arm's equations and the law written out from Lewis,
Abdallah & Dawson (robust computed torque with a boundary layer; Slotine and
Li's adaptive law), integrated by ``solve_ivp`` at rtol = atol = 1e-12,
with a payload the controller is not told of and masses it misjudges.
"""

from math import cos, pi, sin

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from twolink_ctl.dynamics import regressor
from twolink_ctl.laws_textbook import (ADAPTIVE, ROBUST, adaptive_derivative,
                                       adaptive_torque, robust_torque, robustifying_term)

PLANT = (1.1, 0.9 + 0.6, 1.0, 1.0, 9.8)      # m1, m2 + payload, a1, a2, g
MODEL = (1.0, 1.1, 1.0, 1.0, 9.8)            # what the controller believes
ARM = tc.ArmParams(m1=1.1, m2=0.9, payload=0.6)
BELIEVED = tc.ArmParams(m1=1.0, m2=1.1)
GAINS = {"kp": 64.0, "kv": 16.0}


def reference(t, amp=0.1, per=1.0):
    w = pi / per
    return ((amp * sin(w * t), amp * cos(w * t)), (amp * w * cos(w * t), -amp * w * sin(w * t)),
            (-amp * w * w * sin(w * t), -amp * w * w * cos(w * t)))


def terms(p, x):
    m1, m2, a1, a2, g = p
    m11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * cos(x[1])
    m12 = m2 * a2**2 + m2 * a1 * a2 * cos(x[1])
    m22 = m2 * a2**2
    h = m2 * a1 * a2 * sin(x[1])
    v1, v2 = -h * (2 * x[2] * x[3] + x[3]**2), h * x[2]**2
    g1 = (m1 + m2) * g * a1 * cos(x[0]) + m2 * g * a2 * cos(x[0] + x[1])
    g2 = m2 * g * a2 * cos(x[0] + x[1])
    return m11, m12, m22, v1, v2, g1, g2


def accelerations(p, x, tau):
    m11, m12, m22, v1, v2, g1, g2 = terms(p, x)
    r1, r2 = tau[0] - v1 - g1, tau[1] - v2 - g2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def errors(t, x):
    qd, dqd, ddqd = reference(t)
    return (qd[0] - x[0], qd[1] - x[1]), (dqd[0] - x[2], dqd[1] - x[3]), dqd, ddqd


def flat_robust(kp, kv, lam, rho, phi):
    def rhs(t, x):
        e, de, _, ddqd = errors(t, x)
        s = (de[0] + lam * e[0], de[1] + lam * e[1])
        norm = (s[0]**2 + s[1]**2) ** 0.5
        w = [rho * sj / norm if norm > phi else rho * sj / phi for sj in s]
        a = [ddqd[j] + kv * de[j] + kp * e[j] + w[j] for j in (0, 1)]
        m11, m12, m22, v1, v2, g1, g2 = terms(MODEL, x)
        tau = (m11 * a[0] + m12 * a[1] + v1 + g1, m12 * a[0] + m22 * a[1] + v2 + g2)
        return [x[2], x[3], *accelerations(PLANT, x, tau)]
    return rhs


def flat_adaptive(lam, kd, gamma):
    def rhs(t, x):
        e, de, dqd, ddqd = errors(t, x)
        v = [dqd[j] + lam * e[j] for j in (0, 1)]
        a = [ddqd[j] + lam * de[j] for j in (0, 1)]
        s = [de[j] + lam * e[j] for j in (0, 1)]
        _, _, a1, a2, g = MODEL
        c1, c2, s2, c12 = cos(x[0]), cos(x[1]), sin(x[1]), cos(x[0] + x[1])
        y11 = a1**2 * a[0] + g * a1 * c1
        y12 = ((a1**2 + a2**2 + 2 * a1 * a2 * c2) * a[0] + (a2**2 + a1 * a2 * c2) * a[1]
               - a1 * a2 * s2 * (x[3] * v[0] + (x[2] + x[3]) * v[1]) + g * a1 * c1
               + g * a2 * c12)
        y22 = (a2**2 + a1 * a2 * c2) * a[0] + a2**2 * a[1] + a1 * a2 * s2 * x[2] * v[0] \
            + g * a2 * c12
        tau = (y11 * x[4] + y12 * x[5] + kd * s[0], y22 * x[5] + kd * s[1])
        return [x[2], x[3], *accelerations(PLANT, x, tau),
                gamma * y11 * s[0], gamma * (y12 * s[0] + y22 * s[1])]
    return rhs


def flat_run(rhs, x0, t):
    solution = solve_ivp(rhs, (t[0], t[-1]), x0, method="DOP853", t_eval=t,
                         rtol=1e-12, atol=1e-12)
    assert solution.success
    return solution.y


def scenario(**extra):
    return tc.Scenario(arm=ARM, model=BELIEVED, tf=3.0, samples=61, rtol=1e-12, atol=1e-12,
                       **GAINS, **extra)


def test_robust_law_matches_the_flat_model_with_payload_and_model_error():
    params = {"lam": 4.0, "rho": 30.0, "phi": 0.05}
    result = tc.simulate(ROBUST, scenario(law_params=params))
    x = flat_run(flat_robust(GAINS["kp"], GAINS["kv"], **params), [0.1, 0.0, 0.0, 0.0],
                 result.t)
    assert result.status == "ok"
    assert np.max(np.abs(result.q - x[:2])) <= 1e-8


def test_adaptive_law_matches_the_flat_model_with_payload_and_model_error():
    params = {"lam": 4.0, "kd": 15.0, "gamma": 3.0}
    result = tc.simulate(ADAPTIVE, scenario(law_params=params))
    x = flat_run(flat_adaptive(**params), [0.1, 0.0, 0.0, 0.0, MODEL[0], MODEL[1]], result.t)
    assert result.status == "ok"
    assert np.max(np.abs(result.q - x[:2])) <= 1e-8
    assert np.max(np.abs(result.states["theta_hat"] - x[4:])) <= 1e-8
    np.testing.assert_array_equal(result.states["theta_hat"][:, 0], (1.0, 1.1))


def test_lyapunov_function_of_the_adaptive_law_never_increases():
    gamma, kd, lam = 3.0, 15.0, 4.0
    result = tc.simulate(ADAPTIVE, scenario(law_params={"lam": lam, "kd": kd, "gamma": gamma}),
                         samples=6001)
    s = result.de + lam * result.e
    m = tc.mass_matrix(result.q, ARM)
    error = result.states["theta_hat"] - np.array([[ARM.m1], [ARM.tip_mass]])
    lyapunov = 0.5 * np.einsum("in,ijn,jn->n", s, m, s) + 0.5 * np.sum(error**2, 0) / gamma
    assert np.all(np.diff(lyapunov) <= 1e-10 * lyapunov[0])
    # dV/dt = -kd |s|^2: the decrease is the integral of kd |s|^2 (trapezoids).
    decrease = kd * np.trapezoid(np.sum(s**2, 0), result.t)
    assert lyapunov[0] - lyapunov[-1] == pytest.approx(decrease, rel=2e-2)


def test_boundary_layer_is_continuous_and_bounded_by_rho():
    for scale in (0.5, 0.999999, 1.0, 1.000001, 3.0):
        s = (0.6 * 0.1 * scale, 0.8 * 0.1 * scale)
        w = np.array(robustifying_term(s, 50.0, 0.1))
        assert np.linalg.norm(w) == pytest.approx(50.0 * min(scale, 1.0), rel=1e-5)


def test_laws_on_entries_agree_with_vectors():
    rng = np.random.default_rng(3)
    signals = {name: rng.uniform(-1, 1, 2) for name in ("q", "dq", "dq_d", "ddq_d", "e", "de")}
    gains = ADAPTIVE.gains(params={"gamma": 2.0})
    state = {"theta_hat": np.array([1.2, 0.8])}
    floats = {name: tuple(value.tolist()) for name, value in signals.items()}
    np.testing.assert_allclose(adaptive_torque(signals, BELIEVED, gains, state),
                               adaptive_torque(floats, BELIEVED, gains,
                                               {"theta_hat": (1.2, 0.8)}), rtol=1e-14)
    y = regressor(signals["q"], signals["dq"], signals["dq_d"] + 5.0 * signals["e"],
                     signals["ddq_d"] + 5.0 * signals["de"], BELIEVED)
    s = signals["de"] + 5.0 * signals["e"]
    np.testing.assert_allclose(adaptive_derivative(signals, state, BELIEVED, gains)["theta_hat"],
                               2.0 * y.T @ s, rtol=1e-13)
    robust = ROBUST.gains()
    np.testing.assert_allclose(robust_torque(signals, BELIEVED, robust),
                               robust_torque(floats, BELIEVED, robust), rtol=1e-14)


def test_the_defaults_figures_of_the_docstrings():
    """The figures RHO, PHI and GAMMA's comments give, on Example 3.4-1 with 1 kg unknown."""
    arm = tc.ArmParams(payload=1.0)
    ct, robust = tc.simulate("ct", arm=arm), tc.simulate(ROBUST, arm=arm)
    assert ct.metrics()["max_error_last_half"] == pytest.approx(0.11, abs=0.005)
    assert robust.metrics()["max_error_last_half"] == pytest.approx(4.4e-3, abs=1e-4)
    assert max(robust.metrics()["peak_torque"]) == pytest.approx(97.0, abs=0.5)
    assert max(ct.metrics()["peak_torque"]) == pytest.approx(59.0, abs=0.5)
    for result, peak in ((ct, 11.0), (robust, 24.0)):
        model = tc.ArmParams()
        rest = result.tau - tc.nonlinear_torque(result.q, result.dq, model)
        u = np.linalg.solve(np.moveaxis(tc.mass_matrix(result.q, model), -1, 0),
                            rest.T[..., None])[..., 0]
        eta = tc.forward_dynamics(result.q, result.dq, result.tau, arm) - u.T
        assert np.max(np.linalg.norm(eta, axis=0)) == pytest.approx(peak, abs=0.6)
    for gamma, error, kg in ((5.0, 1e-6, 3e-5), (1.0, 8e-6, 8e-5)):
        adaptive = tc.simulate(ADAPTIVE, arm=arm, gamma=gamma)
        last = adaptive.t >= 9.0
        assert np.max(np.abs(adaptive.e[:, last])) < error
        assert np.max(np.abs(adaptive.states["theta_hat"][:, -1] - (1.0, 2.0))) < kg
