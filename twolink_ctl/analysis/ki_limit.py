r"""How large the integral gain may be: ``Ki < Kp Kv``, three ways, for any law.

For a law with integral action the limit is found

* by **Routh-Hurwitz** where the law's rest dynamics are one cubic per
  joint, ``s^3 + d s^2 + k s + c Ki``, as for ``pid`` (``d = Kv``,
  ``k = Kp``, ``c = 1``): stable iff ``Ki < d k / c``
  (:func:`ki_limit_routh_hurwitz`, :func:`routh_hurwitz_limit`);
* on the **linearised diagram**: the Ki where the worst real part of its
  poles at rest crosses zero (:func:`ki_limit_linearized`), and the worst
  real part against Ki (:func:`ki_sweep`);
* by **simulating** the nonlinear diagram just below and just above the
  limit (:func:`simulation_check`).

Each takes the law it is about (``pid``, Example 3.4-1's law 4, by
default); :func:`~twolink_ctl.analysis.analyze` passes the law analysed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..diagram import closed_loop
from ..errors import ParameterError
from ..laws import get_law
from ..scenario import Scenario
from ..validation import nonnegative_number, positive_number
from .linearize import as_linearizer
from .points import REST_CONFIGURATION
from .poles import rest_dynamics

__all__ = ["KI_LIMIT_METHOD", "ki_limit_routh_hurwitz", "routh_hurwitz_limit", "ki_limit_linearized",
           "KiSweep", "ki_sweep", "SimulationCheck", "simulation_check"]


#: How :func:`ki_limit_linearized` finds the limit, as the reports, the
#: figures and the docs name it.
KI_LIMIT_METHOD = "Brent's method"


def ki_limit_routh_hurwitz(kp, kv):
    """The largest stable Ki by Routh-Hurwitz: ``Kp Kv`` [1/s^3].

    ``s^3 + Kv s^2 + Kp s + Ki`` has all roots in the left half-plane iff
    ``Kv > 0``, ``Ki > 0`` and ``Kv Kp > Ki`` (the first column of the Routh
    array is ``1, Kv, (Kv Kp - Ki)/Kv, Ki``).

    Examples
    --------
    >>> ki_limit_routh_hurwitz(100, 20)
    2000.0
    """
    return positive_number("kp", kp) * positive_number("kv", kv)


def _integral_linearizer(law, scenario):
    """A :class:`Linearizer` of `law`, which must have integral action."""
    linearizer = as_linearizer(law, scenario)
    if not linearizer.law.integral_action:
        raise ParameterError(f"law {linearizer.law.name} has no integral action: "
                             "it has no Ki limit", field="law", value=linearizer.law.name,
                             allowed="a law with integral_action")
    return linearizer


def routh_hurwitz_limit(law="pid", scenario=None, at=REST_CONFIGURATION):
    """The Routh-Hurwitz Ki limit of `law`, where its rest dynamics allow one.

    The law's closed loop at rest is read as
    ``M d''' + D d'' + K d' + K_I d = 0``
    (:func:`~twolink_ctl.analysis.rest_dynamics`).  If the law scales all
    three by the inertia (``D = d M``, ``K = k M``, ``K_I = c Ki M``), each
    joint obeys ``s^3 + d s^2 + k s + c Ki``, stable iff ``Ki < d k / c``.
    For ``pid``: ``Kp Kv``.

    Returns
    -------
    float
        The limit [1/s^3], or NaN where the rest dynamics are not one cubic
        per joint (the root finding of :func:`ki_limit_linearized` still applies).

    Examples
    --------
    >>> round(routh_hurwitz_limit("pid"), 6)
    2000.0
    """
    linearizer = _integral_linearizer(law, scenario)
    # At Ki = 1 the integral stiffness per unit inertia is c itself.
    point = linearizer.rest_point(at, ki=1.0)
    reading = rest_dynamics(linearizer.state_matrix(point, ki=1.0), linearizer.state_labels,
                            point, linearizer.scenario.arm).per_unit_inertia()
    if reading is None:
        return math.nan
    s = linearizer.scenario
    # Coefficients that are the gains to the linearisation's accuracy are the gains.
    d, k, c = (exact if math.isclose(value, exact, rel_tol=1e-7) else value
               for value, exact in zip(reading, (s.kv, s.kp, 1.0)))
    if not (d > 0 and k > 0 and c > 0):
        return math.nan
    return ki_limit_routh_hurwitz(k, d) / c


def _worst_real_part(linearizer, ki, at):
    point = linearizer.rest_point(at, ki=ki)
    return float(np.linalg.eigvals(linearizer.state_matrix(point, ki=ki)).real.max())


def ki_limit_linearized(scenario=None, at=REST_CONFIGURATION, rtol=1e-9, law="pid",
                        bracket=None):
    """The Ki [1/s^3] where the linearised loop's poles at rest cross the axis.

    Brent's method on the worst real part of the poles of the diagram
    linearised at rest (:func:`~twolink_ctl.analysis.rest_analysis`),
    bracketed by doubling from ``Ki = 1`` without using the Routh-Hurwitz
    answer.

    Parameters
    ----------
    scenario : Scenario, optional
        Supplies Kp, Kv and the arm; its own Ki is ignored.
    at : tuple of 2 floats
        Rest configuration [rad].
    rtol : float
        Relative width of the final bracket.
    law : str, int, Law or Linearizer
        A law with integral action; ``"pid"`` by default.
    bracket : (float, float), optional
        Gains known to be stable and unstable (e.g. from :func:`ki_sweep`),
        instead of doubling.

    Returns
    -------
    float
        ``inf`` if no Ki up to 1e15 destabilises the loop.

    Examples
    --------
    >>> round(ki_limit_linearized(), 3)
    2000.0
    """
    linearizer = _integral_linearizer(law, scenario)

    def worst(ki):
        return _worst_real_part(linearizer, ki, at)

    if bracket is not None:
        low, high = (float(b) for b in bracket)
    else:
        # The integrator pole sits at -Ki/Kp for small Ki: start from a small
        # Ki that is surely stable and double until the worst real part is > 0.
        low, high = 1.0, 2.0
        while worst(low) >= 0:
            low /= 2
            if low < 1e-9:
                raise ParameterError("no stable Ki found for these Kp, Kv",
                                     field="ki", value=low)
        while worst(high) < 0:
            low, high = high, 2 * high
            if high > 1e15:
                return math.inf
    # The worst real part is continuous in Ki and changes sign once in the
    # bracket; Brent's method needs ~10 linearisations where bisection needs 30.
    return float(optimize.brentq(worst, low, high, xtol=rtol * high * 1e-3, rtol=1e-15))


@dataclass(frozen=True, eq=False)
class KiSweep:
    """Worst real part of the linearised loop's poles at rest against Ki.

    Attributes
    ----------
    ki : ndarray
        Integral gains [1/s^3].
    max_real_part : ndarray
        Worst real part [1/s] at each.
    kp, kv : float
        The other gains.
    law : str or None
        The name of the law swept.
    """

    ki: np.ndarray
    max_real_part: np.ndarray
    kp: float
    kv: float
    law: str | None = None

    def stability_bracket(self):
        """``(last stable Ki, first unstable Ki)`` of the sweep, or None if it never turns."""
        stable = self.max_real_part < 0
        for k in range(1, len(self.ki)):
            if stable[k - 1] and not stable[k] and self.ki[k - 1] > 0:
                return float(self.ki[k - 1]), float(self.ki[k])
        return None


def ki_sweep(scenario=None, ki_values=None, at=REST_CONFIGURATION, law="pid"):
    """Worst real part of the poles at rest for a range of Ki (for a figure).

    Parameters
    ----------
    scenario : Scenario, optional
    ki_values : array_like, optional
        By default 101 values from 0 to twice the larger of ``Kp Kv`` and
        the scenario's Ki.
    at : tuple of 2 floats
    law : str, int, Law or Linearizer
        A law with integral action; ``"pid"`` by default.

    Returns
    -------
    KiSweep
    """
    linearizer = _integral_linearizer(law, scenario)
    scenario = linearizer.scenario
    if ki_values is None:
        top = 2 * max(scenario.kp * scenario.kv, scenario.ki)
        ki_values = np.linspace(0.0, top, 101)
    ki_values = np.array([nonnegative_number("ki", float(k)) for k in ki_values])
    worst = np.array([_worst_real_part(linearizer, k, at) for k in ki_values])
    return KiSweep(ki_values, worst, scenario.kp, scenario.kv, linearizer.law.name)


@dataclass(frozen=True, eq=False)
class SimulationCheck:
    """One nonlinear simulation of a law at a chosen Ki.

    Attributes
    ----------
    ki : float
    factor : float
        ``ki`` divided by the limit it was chosen from.
    diverged : bool
        The simulation was stopped as diverged
        (:attr:`twolink_ctl.SimulationResult.divergence_reason` says why).
    diverged_at : float or None
    growth : float
        max |e| over the last quarter of the run divided by max |e| over
        its first quarter: below 1 the error dies out, above 1 it grows.
    tf : float
        Horizon [s].
    law : str or None
        The name of the law simulated.
    """

    ki: float
    factor: float
    diverged: bool
    diverged_at: float | None
    growth: float
    tf: float
    law: str | None = None

    @property
    def converging(self):
        return not self.diverged and self.growth < 1.0

    @property
    def verdict(self):
        if self.diverged:
            return f"diverged at t = {self.diverged_at:.3g} s"
        return "error decays" if self.growth < 1.0 else "error grows"


#: Solver settings of the checks: whether an error dies out or grows does
#: not need the default 1e-10.  Measured on pid at 0.8 and 1.25 Kp Kv: the
#: error growth agrees with the default's to 1e-5 relative and the time of
#: divergence to 1e-5 s (both are reported to 3 digits), for 30 % of the
#: right-hand-side calls.
CHECK_SOLVER = {"method": "DOP853", "rtol": 1e-5, "atol": 1e-7}


def simulation_check(scenario=None, ki_limit=None, factors=(0.8, 1.25), tf=10.0,
                     samples=501, law="pid"):
    """Simulate `law` just below and just above its Ki limit.

    The runs use the scenario with Ki replaced, on one diagram, with the
    solver settings :data:`CHECK_SOLVER`.

    Parameters
    ----------
    scenario : Scenario, optional
    ki_limit : float, optional
        Defaults to the law's own limit: :func:`routh_hurwitz_limit` where
        its rest dynamics have one (``Kp Kv`` for ``pid``), else
        :func:`ki_limit_linearized`.
    factors : sequence of float
        Multiples of the limit to try.
    tf : float
        Horizon [s] (short: the unstable run stops when it diverges).
    samples : int
    law : str, int or Law
        A law with integral action; ``"pid"`` by default.

    Returns
    -------
    list of SimulationCheck
    """
    from ..simulation import simulate  # the simulation needs the solver; import late

    law = get_law(law)
    if not law.integral_action:
        raise ParameterError(f"law {law.name} has no integral action: there is no Ki "
                             "limit to check", field="law", value=law.name)
    scenario = Scenario() if scenario is None else scenario
    if ki_limit is None:
        ki_limit = routh_hurwitz_limit(law, scenario)
        if not math.isfinite(ki_limit):
            ki_limit = ki_limit_linearized(scenario, law=law)
    system = closed_loop(law, scenario)      # one diagram for every run, Ki as a parameter
    checks = []
    for factor in factors:
        ki = factor * ki_limit
        result = simulate(law, scenario, system=system, ki=ki, tf=tf, samples=samples,
                          **CHECK_SOLVER)
        error = np.abs(result.e).max(axis=0)
        quarter = max(len(error) // 4, 1)
        first = error[:quarter].max()
        growth = float(error[-quarter:].max() / first) if first > 0 else math.inf
        checks.append(SimulationCheck(float(ki), float(factor), bool(result.diverged),
                                      result.diverged_at, growth, float(tf), law.name))
    return checks
