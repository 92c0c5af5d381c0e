"""An independent, flat implementation of Lewis Example 3.4-1.

Written from SPEC.md's equations without any of twolink_ctl's code, as one
right-hand side per law in the style of the original MATLAB solution, and integrated at tight
tolerance.  The tests compare the block-diagram model against it.
"""

from math import cos, pi, sin

import numpy as np
from scipy.integrate import solve_ivp

LAW_NUMBER = {"ct": 1, "ct-gravity": 2, "pd-gravity": 3, "pid": 4, "pd": 5,
              "robust": 6, "adaptive": 7}

#: The textbook laws' own parameters at their defaults.
ROBUST = {"lam": 5.0, "rho": 50.0, "phi": 0.1}
ADAPTIVE = {"lam": 5.0, "kd": 20.0, "gamma": 5.0}


def desired(t, amp1=0.1, amp2=0.1, per=1.0):
    fact = pi / per
    qd = (amp1 * sin(fact * t), amp2 * cos(fact * t))
    qdp = (amp1 * fact * cos(fact * t), -amp2 * fact * sin(fact * t))
    qdpp = (-amp1 * fact**2 * sin(fact * t), -amp2 * fact**2 * cos(fact * t))
    return qd, qdp, qdpp


def terms(p, x):
    """``(M11, M12, M22, V1, V2, G1, G2)`` of arm ``p = (m1, m2, a1, a2, g)`` at state `x`."""
    m1, m2, a1, a2, g = p
    m11 = (m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * cos(x[1])
    m12 = m2 * a2**2 + m2 * a1 * a2 * cos(x[1])
    m22 = m2 * a2**2
    v1 = -m2 * a1 * a2 * (2 * x[2] * x[3] + x[3]**2) * sin(x[1])
    v2 = m2 * a1 * a2 * x[2]**2 * sin(x[1])
    g1 = (m1 + m2) * g * a1 * cos(x[0]) + m2 * g * a2 * cos(x[0] + x[1])
    g2 = m2 * g * a2 * cos(x[0] + x[1])
    return m11, m12, m22, v1, v2, g1, g2


def flat_rhs(option, kp=100.0, kv=20.0, ki=500.0, plant=(1.0, 1.0, 1.0, 1.0, 9.8),
             model=None, amp=(0.1, 0.1), per=1.0):
    """The closed loop's xdot(t, x) for state (q1, q2, dq1, dq2, eps1, eps2)."""
    model = plant if model is None else model

    def torque(t, x):
        qd, qdp, qdpp = desired(t, amp[0], amp[1], per)
        e = (qd[0] - x[0], qd[1] - x[1])
        ep = (qdp[0] - x[2], qdp[1] - x[3])
        m11, m12, m22, v1, v2, g1, g2 = terms(model, x)
        if option == 5:  # PD + gravity, no inertia matrix (Takegaki-Arimoto)
            return (kp * e[0] + kv * ep[0] + g1, kp * e[1] + kv * ep[1] + g2), e
        if option == 7:  # Slotine-Li: Y(q, dq, v, a) theta_hat + kd s
            return adaptive_torque(model, x, qdp, qdpp, e, ep), e
        if option in (1, 2):
            s1 = qdpp[0] + kv * ep[0] + kp * e[0]
            s2 = qdpp[1] + kv * ep[1] + kp * e[1]
        elif option == 3:
            s1 = kv * ep[0] + kp * e[0]
            s2 = kv * ep[1] + kp * e[1]
        elif option == 6:  # robust: a term w = rho s / max(|s|, phi) on top of ct
            lam, rho, phi = ROBUST["lam"], ROBUST["rho"], ROBUST["phi"]
            sl = (ep[0] + lam * e[0], ep[1] + lam * e[1])
            scale = rho / max((sl[0] ** 2 + sl[1] ** 2) ** 0.5, phi)
            s1 = qdpp[0] + kv * ep[0] + kp * e[0] + scale * sl[0]
            s2 = qdpp[1] + kv * ep[1] + kp * e[1] + scale * sl[1]
        else:
            s1 = kv * ep[0] + kp * e[0] + ki * x[4]
            s2 = kv * ep[1] + kp * e[1] + ki * x[5]
        f1 = m11 * s1 + m12 * s2 + g1 + (v1 if option in (1, 6) else 0.0)
        f2 = m12 * s1 + m22 * s2 + g2 + (v2 if option in (1, 6) else 0.0)
        return (f1, f2), e

    def adaptive_torque(model, x, qdp, qdpp, e, ep):
        lam, kd = ADAPTIVE["lam"], ADAPTIVE["kd"]
        v = (qdp[0] + lam * e[0], qdp[1] + lam * e[1])
        a = (qdpp[0] + lam * ep[0], qdpp[1] + lam * ep[1])
        y = regressor(model, x, v, a)
        return tuple(y[i][0] * x[6] + y[i][1] * x[7] + kd * (ep[i] + lam * e[i])
                     for i in range(2))

    def rhs(t, x):
        (f1, f2), e = torque(t, x)
        m11, m12, m22, v1, v2, g1, g2 = terms(plant, x)
        det = m11 * m22 - m12 * m12
        r1, r2 = f1 - v1 - g1, f2 - v2 - g2
        xdot = [x[2], x[3], (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det,
                e[0], e[1]]
        if option == 7:  # d theta_hat/dt = gamma Y^T s
            qd, qdp, qdpp = desired(t, amp[0], amp[1], per)
            lam = ADAPTIVE["lam"]
            ep = (qdp[0] - x[2], qdp[1] - x[3])
            sl = (ep[0] + lam * e[0], ep[1] + lam * e[1])
            v = (qdp[0] + lam * e[0], qdp[1] + lam * e[1])
            a = (qdpp[0] + lam * ep[0], qdpp[1] + lam * ep[1])
            y = regressor(model, x, v, a)
            xdot += [ADAPTIVE["gamma"] * (y[0][j] * sl[0] + y[1][j] * sl[1]) for j in range(2)]
        return xdot

    return rhs, torque


def regressor(model, x, v, a):
    """``Y`` with ``Y (m1, m2) = M(q) a + C(q, dq) v + G(q)``, C the Christoffel form.

    Each column is the arm's terms with one unit mass and the other zero:
    they are linear in the masses.
    """
    _, _, a1, a2, g = model
    columns = []
    for masses in ((1.0, 0.0), (0.0, 1.0)):
        m11, m12, m22, _, _, g1, g2 = terms((*masses, a1, a2, g), x)
        h = masses[1] * a1 * a2 * sin(x[1])
        cv1 = -h * x[3] * v[0] - h * (x[2] + x[3]) * v[1]
        cv2 = h * x[2] * v[0]
        columns.append((m11 * a[0] + m12 * a[1] + cv1 + g1, m12 * a[0] + m22 * a[1] + cv2 + g2))
    return [[columns[0][0], columns[1][0]], [columns[0][1], columns[1][1]]]


def reference_run(law, t, x0=(0.1, 0.0, 0.0, 0.0), rtol=1e-13, atol=1e-13, **kw):
    """Integrate the flat model; return (q, dq, e, tau, eps), each (2, N)."""
    option = LAW_NUMBER[law]
    rhs, torque = flat_rhs(option, **kw)
    model = kw.get("model") or kw.get("plant") or (1.0, 1.0, 1.0, 1.0, 9.8)
    # The adaptive law's estimates start at the masses its model believes in.
    start = list(x0) + [0.0, 0.0] + (list(model[:2]) if option == 7 else [])
    sol = solve_ivp(rhs, (t[0], t[-1]), start, method="DOP853",
                    t_eval=t, rtol=rtol, atol=atol)
    assert sol.success, sol.message
    x = sol.y
    tau = np.empty((2, len(t)))
    e = np.empty((2, len(t)))
    for i, ti in enumerate(t):
        f, ei = torque(ti, x[:, i])
        tau[:, i], e[:, i] = f, ei
    return {"q": x[0:2], "dq": x[2:4], "e": e, "tau": tau, "eps": x[4:6], "theta_hat": x[6:8]}
