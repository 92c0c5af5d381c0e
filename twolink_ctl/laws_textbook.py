r"""Robust and adaptive computed torque: the textbook's next laws on the same arm.

Lewis, Abdallah & Dawson follow Example 3.4-1's computed-torque controller
with two answers to a controller that gets the arm wrong (a payload it is
not told of, masses it misjudges):

=============  ============================================================  ===================
name           law                                                           own
=============  ============================================================  ===================
``robust``     ``M0 (ddq_d + Kv de + Kp e + w) + V0 + G0``, ``w`` from ``s``  ``lam, rho, phi``
``adaptive``   ``Y(q, dq, v, a) theta_hat + kd s`` (Slotine and Li)          ``lam, kd, gamma``;
                                                                             state ``theta_hat``
=============  ============================================================  ===================

Both use the sliding variable ``s = de + lam e`` [rad/s] (``e = q_d - q``,
``de = dq_d - dq``), and both are written on the controller's model of the
arm (``model``, the ``[model]`` of a scenario): ``M0, V0, G0`` are its
inertia, Coriolis and gravity terms; the adaptive law reads only its link
lengths and ``g``, and starts its mass estimates at its masses.

**Robust computed torque.**  With a model error the computed-torque loop's
error obeys ``ddot e + Kv de + Kp e = -w + eta``, ``eta`` [rad/s^2] the
acceleration the model fails to explain.  The robustifying term

.. math::

    w = \rho\,\frac{s}{\lVert s\rVert}\quad(\lVert s\rVert > \phi), \qquad
    w = \rho\,\frac{s}{\phi}\quad(\lVert s\rVert \le \phi)

pushes against any ``eta`` of norm below ``rho``; inside the boundary
layer ``||s|| <= phi`` it is a linear high gain ``rho / phi`` instead of a
switch, which keeps the torque continuous (no chattering) at the price of
an error that does not reach zero but stays in the layer.

**Adaptive computed torque (Slotine and Li).**  With ``v = dq_d + lam e``
and ``a = ddq_d + lam de``,

.. math::

    \tau = Y(q, \dot q, v, a)\,\hat\theta + k_d\,s, \qquad
    \dot{\hat\theta} = \gamma\,Y^T s,

where ``Y theta = M(q) a + C(q, dq) v + G(q)`` (:func:`~twolink_ctl.regressor`)
is linear in ``theta = (m1, m2 + payload)``.  ``V = 1/2 s^T M s + 1/2
theta_err^T theta_err / gamma`` (``theta_err = theta_hat - theta``) then has
``dV/dt = -kd s^T s <= 0`` (``dM/dt - 2C`` is skew): ``s`` and with it the
tracking error go to zero for any masses; ``theta_hat`` goes to the true
masses only if the reference excites them (persistent excitation).

The functions take and return entries: floats one sample at a time, rows of
arrays with one column per sample (as :mod:`twolink_ctl.laws`' built-in
laws).  The :class:`~twolink_ctl.Law` objects are :data:`ROBUST` and
:data:`ADAPTIVE`.
"""

from __future__ import annotations

import numpy as np

from .dynamics import inverse_dynamics_entries, regressor_entries
from .law import Law, Param, entries, outer_loop, torque_as

__all__ = ["ROBUST", "ADAPTIVE", "TEXTBOOK_LAWS", "robust_torque", "robustifying_term",
           "sliding_variable", "adaptive_torque", "adaptive_derivative", "adaptive_initial",
           "adaptive_references"]


# -- shared ---------------------------------------------------------------------

def sliding_variable(signals, lam):
    """``s = de + lam e`` [rad/s], as two entries."""
    (e1, e2), (de1, de2) = entries(signals["e"]), entries(signals["de"])
    return de1 + lam * e1, de2 + lam * e2


# -- robust computed torque --------------------------------------------------------

def robustifying_term(s, rho, phi):
    """``w`` [rad/s^2]: ``rho s / ||s||`` outside the boundary layer, ``rho s / phi`` in it.

    Both branches are ``rho s / max(||s||, phi)``: continuous at
    ``||s|| = phi``, where they agree.

    Parameters
    ----------
    s : pair of floats (or of arrays)
        The sliding variable [rad/s].
    rho : float
        The term's largest size [rad/s^2].
    phi : float
        The boundary layer's width [rad/s], > 0.

    Examples
    --------
    >>> robustifying_term((3.0, 4.0), 10.0, 0.1)
    (6.0, 8.0)
    >>> robustifying_term((0.03, 0.04), 10.0, 0.1)
    (3.0, 4.0)
    """
    s1, s2 = s
    norm = (s1 * s1 + s2 * s2) ** 0.5
    # max() for a float, numpy's for rows of samples.
    scale = rho / (max(norm, phi) if isinstance(norm, float) else np.maximum(norm, phi))
    return scale * s1, scale * s2


def robust_torque(signals, model, gains):
    """``M0(q)(ddq_d + Kv de + Kp e + w) + V0(q, dq) + G0(q)`` [N m] on the model.

    Reads ``q, dq, ddq_d, e, de``; ``gains.lam`` [1/s], ``gains.rho``
    [rad/s^2], ``gains.phi`` [rad/s].  Friction the model is told of is
    cancelled too, as law ``ct`` cancels it.
    """
    (f1, f2), (p1, p2) = entries(signals["ddq_d"]), outer_loop(signals, gains)
    w1, w2 = robustifying_term(sliding_variable(signals, gains.lam), gains.rho, gains.phi)
    (q1, q2), (dq1, dq2) = entries(signals["q"]), entries(signals["dq"])
    return torque_as(signals, *inverse_dynamics_entries(
        q1, q2, dq1, dq2, f1 + p1 + w1, f2 + p2 + w2, model))


# -- adaptive computed torque ------------------------------------------------------

def adaptive_references(signals, lam):
    """``(v, a)``: ``v = dq_d + lam e`` [rad/s], ``a = ddq_d + lam de`` [rad/s^2]."""
    (e1, e2), (de1, de2) = entries(signals["e"]), entries(signals["de"])
    (w1, w2), (f1, f2) = entries(signals["dq_d"]), entries(signals["ddq_d"])
    return (w1 + lam * e1, w2 + lam * e2), (f1 + lam * de1, f2 + lam * de2)


def _regressor(signals, model, lam):
    """``Y(q, dq, v, a)`` as four entries, on the model's lengths and ``g``."""
    (q1, q2), (dq1, dq2) = entries(signals["q"]), entries(signals["dq"])
    (v1, v2), (acc1, acc2) = adaptive_references(signals, lam)
    return regressor_entries(q1, q2, dq1, dq2, v1, v2, acc1, acc2, model)


def adaptive_torque(signals, model, gains, state):
    """``Y(q, dq, v, a) theta_hat + kd s`` [N m].

    Reads ``q, dq, dq_d, ddq_d, e, de``; ``state["theta_hat"]`` holds the
    mass estimates ``(m1, m2 + payload)`` [kg]; ``gains.lam`` [1/s],
    ``gains.kd`` [N m s/rad].
    """
    y11, y12, y21, y22 = _regressor(signals, model, gains.lam)
    m1, m2 = entries(state["theta_hat"])
    s1, s2 = sliding_variable(signals, gains.lam)
    return torque_as(signals, y11 * m1 + y12 * m2 + gains.kd * s1,
                   y21 * m1 + y22 * m2 + gains.kd * s2)


def adaptive_derivative(signals, state, model, gains):
    """``{"theta_hat": gamma Y^T s}`` [kg/s], the update law."""
    y11, y12, y21, y22 = _regressor(signals, model, gains.lam)
    s1, s2 = sliding_variable(signals, gains.lam)
    gamma = gains.gamma
    return {"theta_hat": torque_as(signals, gamma * (y11 * s1 + y21 * s2),
                                 gamma * (y12 * s1 + y22 * s2))}


def adaptive_initial(signals, model, gains):
    """``{"theta_hat": (m1, m2 + payload)}`` of the controller's model [kg]:
    the estimates start at what the controller believes."""
    return {"theta_hat": torque_as(signals, float(model.m1), float(model.tip_mass))}


# -- the laws ----------------------------------------------------------------------

#: The sliding variable's slope ``lam`` [1/s] of both laws.  5 1/s is
#: ``Kp / Kv`` at Lewis's gains (100, 20): ``Kv s = Kv de + Kp e``, the
#: outer loop's own PD correction, so the robust term pushes where the PD
#: does; for the adaptive law it is the rate at which ``e`` follows ``s``
#: to zero, half the computed-torque loop's double pole at 10 1/s.
LAM = Param(5.0, unit="1/s", low=0.0, high=1e4, symbol=r"\lambda",
            help="slope of the sliding variable s = de + lam e")

#: ``rho`` [rad/s^2]: the robust term must outweigh the acceleration the
#: model cannot explain, ``||eta||``.  On Example 3.4-1's run with a 1 kg
#: payload the controller is not told of, ``||eta||`` peaks at 11 rad/s^2
#: under law ``ct`` and at 24 rad/s^2 under this law (its larger commands
#: meet the misjudged inertia); 50 rad/s^2 covers that twice, and the peak
#: torque stays within twice that of ``ct`` (97 against 59 N m).  The test
#: suite checks these figures (tests/test_textbook_laws.py).
RHO = Param(50.0, unit="rad/s^2", low=0.0, high=1e6, symbol=r"\rho",
            help="size of the robustifying term w")

#: ``phi`` [rad/s]: the boundary layer.  The error ends in or near the
#: layer ``||s|| <= phi``, where ``|e|`` is at most about ``phi / lam``
#: (0.02 rad); on the run above the error over the second half of the
#: run stays within 4.4e-3 rad, against 0.11 rad for ``ct``.  Inside,
#: ``w`` is the gain ``rho / phi`` (500 1/s) on ``s``: smooth, and at
#: a 1 ms sample period 0.5 per period, inside the 2 a sampled loop's
#: first-order gain may reach.
PHI = Param(0.1, unit="rad/s", low=1e-9, high=1e3, symbol=r"\phi",
            help="width of the boundary layer of w")

#: ``kd`` [N m s/rad]: the damping on ``s``.  With exact estimates the
#: loop is ``M ds/dt + C s + kd s = 0``, so ``s`` decays at ``kd / M``:
#: 20 N m s/rad gives 3.4 1/s along the arm's heaviest direction
#: (largest eigenvalue of ``M``, 5.8 kg m^2 at ``q2 = 0``) and over 100
#: 1/s along its lightest, the rates of Lewis's ``Kv = 20``.
KD = Param(20.0, unit="N m s/rad", low=0.0, high=1e6, symbol="k_d",
           help="damping on the sliding variable s")

#: ``gamma`` [kg s^2/(m^2 rad)]: the adaptation gain.  On Example 3.4-1's
#: run with an unknown 1 kg payload, ``gamma = 5`` ends the 10 s run with
#: a tracking error below 1e-6 rad over its last second and the estimates
#: within 3e-5 kg of the true masses (``gamma = 1``: 8e-6 rad, 8e-5 kg).
#: Larger values learn faster but make the estimates follow every
#: transient of the error.
GAMMA = Param(5.0, unit="kg s^2/(m^2 rad)", low=0.0, high=1e6, symbol=r"\gamma",
              help="adaptation gain of theta_hat")

ROBUST = Law(
    "robust", robust_torque, ("q", "dq", "ddq_d", "e", "de"),
    title="robust computed torque",
    formula="tau = M0(q)(ddq_d + Kv de + Kp e + w) + V0 + G0, w = rho s/max(|s|, phi)",
    params={"lam": LAM, "rho": RHO, "phi": PHI})

ADAPTIVE = Law(
    "adaptive", adaptive_torque, ("q", "dq", "dq_d", "ddq_d", "e", "de"),
    title="adaptive computed torque (Slotine-Li)",
    formula="tau = Y(q,dq,v,a) theta_hat + kd s, d theta_hat/dt = gamma Y^T s",
    params={"lam": LAM, "kd": KD, "gamma": GAMMA}, gains_used=(),
    states={"theta_hat": 2}, initial=adaptive_initial, derivative=adaptive_derivative)

#: Both laws, to be registered in :data:`~twolink_ctl.LAWS`.
TEXTBOOK_LAWS = (ROBUST, ADAPTIVE)
