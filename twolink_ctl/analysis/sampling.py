r"""The sampled loop linearised, and the largest stable sample period, three ways.

A digital controller (:func:`~twolink_ctl.sampled.simulate_sampled`) reads
the arm at ``t_k = k T`` and holds its torque until ``t_{k+1}``.  About a
point (at rest, or frozen on the reference) the loop is linear and
discrete: the arm's linearisation discretised with a zero-order hold
(:func:`control.sample_system`, ``"zoh"``), the controller's linearisation
as the digital controller runs it (its gains at the instant, its states by
forward Euler), and with a compute delay one sample of torque in between.
Its poles ``z`` are stable inside the unit circle, ``|z| < 1``.

The **largest stable sample period** is found

* in **closed form** for the computed-torque laws at rest (``ct``,
  ``ct-gravity``, ``pd-gravity``; ``robust`` inside its boundary layer,
  where it is a PD of larger gains): each joint's error is a double
  integrator under a held PD (:func:`t_max_closed_form`);
* on the **discrete linearisation**, by bisection on its largest pole
  magnitude (:func:`t_max_linearized`), for any law;
* by **simulating** the nonlinear sampled loop from a small error at rest,
  by bisection on whether the error grows (:func:`t_max_simulated`).

**The closed form.**  With the model exact and the arm at rest where
gravity's stiffness vanishes (horizontal, ``q = (0, 0)``), the computed
torque makes ``ddot e = -u`` with ``u = Kp e + Kv de`` held over a period.
Over one period, exactly,

.. math::

    e_{k+1} = e_k + T \dot e_k - \tfrac{T^2}{2} u_k, \qquad
    \dot e_{k+1} = \dot e_k - T u_k .

With ``b = Kp T^2 / 2`` and ``c = Kv T`` the characteristic polynomial is

.. math::

    \text{no delay:}\quad z^2 - (2 - b - c)\,z + (1 + b - c), \qquad
    \text{one sample late:}\quad z^3 - 2 z^2 + (1 + b + c)\,z + (b - c).

Jury's test on the quadratic: ``p(1) = Kp T^2 > 0`` always; ``p(-1) = 4 -
2 Kv T > 0`` needs ``T < 2 / Kv`` (a real pole leaves through -1); ``|1 +
b - c| < 1`` needs ``T < 2 Kv / Kp`` (a complex pair leaves the circle);
``1 + b - c > -1`` holds wherever the other two do.  Hence

.. math::

    T_{max} = \min(2 K_v / K_p,\; 2 / K_v).

On the cubic: ``p(1) = 2b > 0`` and ``-p(-1) = 4 + 2c > 0`` always; the
others are ``|b - c| < 1`` and ``|a_0^2 - 1| > |a_0 a_2 - a_1|`` with ``a_2 =
-2``, ``a_1 = 1 + b + c``, ``a_0 = b - c``, i.e. ``1 - (b - c)^2 > |c - 3b -
1|``.  Its lower branch, ``(c - b)^2 < c - 3b``, is the one that binds (on
each of 1,600 gain pairs, Kp from 1e-2 to 1e5 and Kv from 1e-2 to 1e4, with
the other conditions checked too): divided by ``T`` it is the cubic

.. math::

    \frac{K_p^2}{4} T^3 - K_v K_p T^2 + \Big(\frac{3}{2} K_p + K_v^2\Big) T - K_v = 0,

whose smallest positive root is ``T_max`` with one sample of delay (a
complex pair leaves the circle).  :func:`t_max_closed_form` solves it and
checks every condition at the root.  At Lewis's gains (100, 20) that is
0.1 s without delay and 0.0427 s with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy import linalg

from ..errors import ParameterError
from ..laws import get_law
from ..sampled import _SampledLoop, check_compute_delay, check_sample_period, simulate_sampled
from ..scenario import Scenario
from ..trajectories import Sinusoid
from ..validation import positive_number
from .linearize import FINITE_DIFFERENCE_STEP, Linearizer, _central_differences
from .points import HeldReference

__all__ = ["CLOSED_FORM_LAWS", "t_max_closed_form", "characteristic_polynomial",
           "zero_order_hold",
           "effective_gains", "SampledLinearization", "SampledLinearizer",
           "linearize_sampled", "t_max_linearized", "t_max_simulated", "SampledLimit",
           "sample_period_limits", "STABLE_MAGNITUDE"]

#: The laws whose error at rest is a double integrator under a held PD.
CLOSED_FORM_LAWS = ("ct", "ct-gravity", "pd-gravity", "robust")

#: A discrete pole counts as unstable beyond this magnitude: a direction in
#: which a state has no dynamics at the point has a pole at exactly 1, which
#: is not a loss of stability (the adaptive law's estimates at rest with
#: link 2 upright, where gravity's torque shows only ``m1 + m2``).
STABLE_MAGNITUDE = 1.0 + 1e-9


# -- the closed form ------------------------------------------------------------------

def characteristic_polynomial(kp, kv, sample_period, compute_delay=0):
    """Coefficients (highest first) of a joint's sampled error dynamics under a held PD.

    ``z^2 - (2 - b - c) z + (1 + b - c)`` without delay, ``z^3 - 2 z^2 + (1 +
    b + c) z + (b - c)`` with one sample, ``b = Kp T^2 / 2``, ``c = Kv T``.

    Examples
    --------
    >>> characteristic_polynomial(100.0, 20.0, 0.05).tolist()
    [1.0, -0.875, 0.125]
    """
    b = 0.5 * kp * sample_period**2
    c = kv * sample_period
    if check_compute_delay(compute_delay) == 0:
        return np.array([1.0, -(2.0 - b - c), 1.0 + b - c])
    return np.array([1.0, -2.0, 1.0 + b + c, b - c])


def _jury_stable(kp, kv, T, delay):
    """Jury's conditions on :func:`characteristic_polynomial`."""
    b, c = 0.5 * kp * T**2, kv * T
    if delay == 0:
        return 4.0 - 2.0 * c > 0.0 and abs(1.0 + b - c) < 1.0
    a0 = b - c
    return abs(a0) < 1.0 and 1.0 - a0**2 > abs(c - 3.0 * b - 1.0)


def t_max_closed_form(kp, kv, compute_delay=0):
    """The largest stable sample period [s] of a held PD on a double integrator.

    ``min(2 Kv / Kp, 2 / Kv)`` without delay; with one sample of delay the
    smallest positive root of ``Kp^2/4 T^3 - Kv Kp T^2 + (3 Kp/2 + Kv^2) T -
    Kv`` (derived in the module docstring), checked against Jury's
    conditions on both sides of it.

    Parameters
    ----------
    kp : float
        Kp [1/s^2], > 0.
    kv : float
        Kv [1/s], > 0.
    compute_delay : {0, 1}
        Samples between reading the state and applying the torque.

    Examples
    --------
    >>> t_max_closed_form(100.0, 20.0)
    0.1
    >>> round(t_max_closed_form(100.0, 20.0, compute_delay=1), 6)
    0.042616
    """
    kp, kv = positive_number("kp", kp), positive_number("kv", kv)
    if check_compute_delay(compute_delay) == 0:
        return min(2.0 * kv / kp, 2.0 / kv)
    roots = np.roots([kp**2 / 4.0, -kv * kp, 1.5 * kp + kv**2, -kv])
    real = sorted(r.real for r in roots if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0)
    # Every boundary of the cubic's Jury conditions, the binding one first.
    difference = [kp / 2.0, -kv, 0.0]                          # b - c, in powers of T
    edges = [np.polyadd(difference, [-1.0]), np.polyadd(difference, [1.0]),   # |b - c| = 1
             np.polyadd(np.polymul(difference, difference),                # (b - c)^2 + c
                        np.polyadd([-1.5 * kp, kv, 0.0], [-2.0]))]          # - 3b - 2 = 0
    candidates = set(real)
    for polynomial in edges:
        candidates |= {r.real for r in np.roots(np.trim_zeros(polynomial, "f"))
                       if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0}
    for T in sorted(candidates):
        if not _jury_stable(kp, kv, T * (1.0 + 1e-9), 1):
            return float(T)
    raise ParameterError(f"no stability limit found for kp = {kp}, kv = {kv}",
                         field="kp", value=kp)


def effective_gains(law, scenario):
    """``(Kp, Kv)`` of the held PD the law is at rest, or None where it is none.

    ``ct``, ``ct-gravity`` and ``pd-gravity`` at rest (``dq = ddq_d = 0``,
    the model exact) are the PD itself; ``robust`` inside its boundary layer
    adds ``w = (rho / phi) (de + lam e)``: ``Kp + rho lam / phi``, ``Kv +
    rho / phi``.
    """
    law = get_law(law)
    if law.name not in CLOSED_FORM_LAWS:
        return None
    kp, kv = scenario.kp, scenario.kv
    if law.name == "robust":
        gains = law.gains(kp, kv, scenario.ki, scenario.law_params)
        gain = gains.rho / gains.phi
        return kp + gain * gains.lam, kv + gain
    return kp, kv


# -- the discrete linearisation ------------------------------------------------------

@dataclass(frozen=True)
class SampledLinearization:
    """The sampled closed loop linearised about one point, at one period.

    Attributes
    ----------
    system : control.StateSpace
        ``x_{k+1} = A x_k``, ``dt = T``; states the arm's ``arm_q[0..1]``,
        ``arm_dq[0..1]``, the sampled part's (``integrator_eps[j]``,
        ``controller_NAME[i]``) and, with a delay, ``tau_held[0..1]`` (the
        torque waiting to be applied) [N m].
    poles : ndarray
        Its eigenvalues, largest magnitude first.
    magnitudes : ndarray
        ``|poles|``.
    sample_period : float
        ``T`` [s].
    compute_delay : int
    """

    system: object
    poles: np.ndarray
    magnitudes: np.ndarray
    sample_period: float
    compute_delay: int

    @property
    def stable(self):
        """Whether every pole lies inside the unit circle (within :data:`STABLE_MAGNITUDE`)."""
        return bool(self.magnitudes[0] < STABLE_MAGNITUDE)


class SampledLinearizer:
    """One law's sampled loop linearised about one point, at any period.

    The arm's and the controller's continuous linearisations are made once
    (central differences of the compiled parts of
    :func:`~twolink_ctl.sampled.simulate_sampled`'s cut diagram, the
    reference held at the point's); each period then costs one matrix
    exponential and one eigenvalue problem.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
    point : LinearizationPoint, optional
        The law's rest point at ``q_d = (0, 0)`` by default.

    Examples
    --------
    >>> lin = SampledLinearizer("ct")
    >>> [round(float(m), 6) for m in lin.at(0.05).magnitudes]   # roots of z^2 - 0.875 z + 0.125
    [0.695194, 0.695194, 0.179806, 0.179806]
    """

    def __init__(self, law, scenario=None, point=None, step=FINITE_DIFFERENCE_STEP):
        self.law = get_law(law)
        self.scenario = Scenario() if scenario is None else scenario
        linearizer = Linearizer(self.law, self.scenario)
        self.point = linearizer.rest_point() if point is None else point
        loop = _SampledLoop(self.law, self.scenario)
        params = {**loop.params, "trajectory": HeldReference.of(self.point)}
        plant, sampled = loop.plant.nlsys(), loop.sampled.nlsys()
        x_arm = np.array(self.point.q + self.point.dq)
        x_sampled = self._sampled_state(loop, linearizer)
        measured = np.asarray(plant.outfcn(0.0, x_arm, np.zeros(2), params), dtype=float)
        u_sampled = measured[loop.reads]
        tau = np.asarray(sampled.outfcn(0.0, x_sampled, u_sampled, params))[loop.tau_rows]
        a_p, b_p, c_p, _ = _central_differences(plant, x_arm, tau, step, params)
        a_c, b_c, c_c, d_c = _central_differences(sampled, x_sampled, u_sampled, step, params)
        sensed = c_p[loop.reads]                     # the sampled part's inputs from the arm's
        self.arm = (a_p, b_p)
        self.controller = (a_c, b_c @ sensed, c_c[loop.tau_rows], d_c[loop.tau_rows] @ sensed)
        self.state_labels = list(loop.plant.system.state_labels) + \
            list(loop.sampled.system.state_labels)

    def _sampled_state(self, loop, linearizer):
        labels = loop.sampled.system.state_labels
        x = np.zeros(len(labels))
        for j, label in enumerate(labels):
            if label.startswith("integrator_eps["):
                x[j] = self.point.eps[int(label[-2])]
        for rows, values in linearizer.own_state(self.point, labels):
            x[rows] = values
        return x

    def matrix(self, sample_period, compute_delay=0):
        """The discrete closed loop's ``A`` at period `sample_period` [s]."""
        T = positive_number("sample_period", sample_period)
        delay = check_compute_delay(compute_delay)
        a_p, b_p = self.arm
        a_c, b_c, c_c, d_c = self.controller
        n, m = a_p.shape[0], a_c.shape[0]
        phi, gamma = zero_order_hold(a_p, b_p, T)
        euler = np.eye(m) + T * a_c
        if delay == 0:
            return np.block([[phi + gamma @ d_c, gamma @ c_c],
                             [T * b_c, euler]])
        return np.block([[phi, np.zeros((n, m)), gamma],
                         [T * b_c, euler, np.zeros((m, 2))],
                         [d_c, c_c, np.zeros((2, 2))]])

    def at(self, sample_period, compute_delay=0):
        """The :class:`SampledLinearization` at `sample_period` [s]."""
        A = self.matrix(sample_period, compute_delay)
        labels = self.state_labels + (["tau_held[0]", "tau_held[1]"] if compute_delay else [])
        poles = linalg.eigvals(A)
        order = np.argsort(-np.abs(poles), kind="stable")
        system = ct.ss(A, np.zeros((len(A), 0)), np.eye(len(A)), np.zeros((len(A), 0)),
                       dt=float(sample_period), states=labels, outputs=labels,
                       name=f"sampled[{self.law.name}]")
        return SampledLinearization(system, poles[order], np.abs(poles[order]),
                                    float(sample_period), int(compute_delay))

    def largest_magnitude(self, sample_period, compute_delay=0):
        """``max |z|`` at `sample_period` [s]."""
        return float(np.max(np.abs(linalg.eigvals(self.matrix(sample_period, compute_delay)))))


def zero_order_hold(a, b, sample_period):
    """``(Phi, Gamma)`` of ``dx/dt = a x + b u`` with `u` held over `sample_period` [s].

    ``expm([[a, b], [0, 0]] T) = [[Phi, Gamma], [0, I]]``, as
    :func:`control.sample_system` with ``method="zoh"`` computes it (the
    tests compare the two).
    """
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    exponential = _expm(block * sample_period)
    return exponential[:n, :n], exponential[:n, n:]


def _expm(matrix):
    """``exp(matrix)`` by scaling and squaring a Taylor series, on NumPy's products.

    Scaled to a norm below 1/2, 18 terms leave a remainder below 1e-21 of
    it.  scipy's expm calls a compiled Pade routine whose BLAS threads, on
    matrices of this size, cost some 15 ms a call on a busy machine
    (measured on 2 shared cores) against 0.1 ms for this.
    """
    norm = np.max(np.sum(np.abs(matrix), axis=1))
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    scaled = matrix / 2.0**squarings
    term = result = np.eye(len(matrix))
    for k in range(1, 19):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def linearize_sampled(law, scenario=None, sample_period=0.01, compute_delay=0, point=None):
    """The sampled loop of `law` linearised about `point` (rest by default)."""
    return SampledLinearizer(law, scenario, point).at(sample_period, compute_delay)


def t_max_linearized(law, scenario=None, compute_delay=0, point=None, longest=None,
                     rtol=1e-9):
    """The largest stable sample period [s] of the discrete linearisation.

    Scans periods from 1e-5 s up to `longest` (the run's ``tf`` by
    default) on a geometric grid (steps of 25 %) for the first one with a
    pole outside the unit circle, then bisects on ``max |z| - 1`` to `rtol`.  Returns
    ``inf`` where no period up to `longest` is unstable.
    """
    lin = law if isinstance(law, SampledLinearizer) else \
        SampledLinearizer(law, scenario, point)
    longest = lin.scenario.tf if longest is None else positive_number("longest", longest)
    steps = math.ceil(math.log(max(longest, 2e-5) / 1e-5) / math.log(1.25))
    grid = np.geomspace(1e-5, longest, steps + 1)
    previous = None
    for T in grid:
        if lin.largest_magnitude(T, compute_delay) >= STABLE_MAGNITUDE:
            break
        previous = T
    else:
        return math.inf
    if previous is None:
        return 0.0
    low, high = float(previous), float(T)
    while high - low > rtol * high:
        middle = 0.5 * (low + high)
        if lin.largest_magnitude(middle, compute_delay) >= STABLE_MAGNITUDE:
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


# -- from simulation ---------------------------------------------------------------------

@dataclass(frozen=True)
class SampledLimit:
    """The largest stable sample period by simulation, and the runs it rests on.

    Attributes
    ----------
    t_max : float
        Midpoint of the last bracket [s].
    bracket : tuple of 2 floats
        ``(stable, unstable)``: the longest period seen to converge and the
        shortest seen to grow [s].
    growth : dict
        ``{T: g}`` of every run: ``g`` the ratio of the error's size over the
        run's last quarter to its size over the second (< 1 converging).
    """

    t_max: float
    bracket: tuple
    growth: dict


def _rest_scenario(scenario, offset):
    """The scenario held at rest at ``q_d = (0, 0)``, started `offset` [rad] away."""
    return scenario.replace(trajectory=Sinusoid(amplitude=(0.0, 0.0)),
                            x0=(offset, -offset, 0.0, 0.0))


def _growth(law, scenario, T, delay, offset):
    result = simulate_sampled(law, scenario, T, delay)
    if result.status != "ok":
        return math.inf
    # Over the second and the last quarter: the fast modes have died, the
    # slowest one (the one that decides) is all that is left.
    size = np.max(np.abs(result.e), axis=0)
    quarter = max(1, len(size) // 4)
    middle = np.max(size[quarter:2 * quarter])
    # Gone to round-off by then: converged (a ratio of round-offs says nothing).
    if middle <= 1e-8 * offset:
        return 0.0
    return float(np.max(size[-quarter:]) / middle)


def t_max_simulated(law, scenario=None, compute_delay=0, guess=None, offset=1e-3, tf=None,
                    rtol=2e-3):
    """The largest stable sample period [s] by simulating the sampled loop at rest.

    From an error of `offset` [rad] on each joint at rest (reference held at
    ``q = (0, 0)``), a period is stable if the error over the run's last
    quarter is smaller than over its second, once the fast modes have died;
    bisection between ``guess / 2`` and ``2 guess`` (`guess` defaults to the
    discrete linearisation's limit) to `rtol`.  `tf` defaults to 400
    periods of `guess`: a pole at ``|z| = 1.001`` grows the error by 10 %
    over the last half.
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    guess = t_max_linearized(law, scenario, compute_delay) if guess is None else guess
    guess = positive_number("guess", guess)
    tf = 400.0 * guess if tf is None else tf
    rest = _rest_scenario(scenario, offset).replace(tf=tf, samples=max(400, int(4 * tf / guess)))
    growth = {}

    def grows(T):
        growth[T] = _growth(law, rest, check_sample_period(T, tf), compute_delay, offset)
        return growth[T] >= 1.0

    low, high = 0.5 * guess, 2.0 * guess
    if grows(low) or not grows(high):
        raise ParameterError(f"law {law.name}: the simulated limit is not within a factor 2 "
                             f"of {guess:.4g} s", field="guess", value=guess)
    while high - low > rtol * high:
        middle = 0.5 * (low + high)
        if grows(middle):
            high = middle
        else:
            low = middle
    return SampledLimit(0.5 * (low + high), (low, high), growth)


def sample_period_limits(law, scenario=None, compute_delay=0, simulate=True):
    """The largest stable sample period three ways: ``{"closed_form", "linearized",
    "simulated"}`` [s]; ``closed_form`` is None for a law it does not cover
    (:data:`CLOSED_FORM_LAWS`), ``simulated`` None unless `simulate`."""
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    gains = effective_gains(law, scenario)
    closed = None if gains is None else t_max_closed_form(*gains, compute_delay)
    linear = t_max_linearized(law, scenario, compute_delay)
    simulated = t_max_simulated(law, scenario, compute_delay, guess=linear).t_max \
        if simulate and math.isfinite(linear) else None
    return {"closed_form": closed, "linearized": linear, "simulated": simulated}
