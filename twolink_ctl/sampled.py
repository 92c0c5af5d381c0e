r"""Digital control: any law run by a computer, sampled, with a zero-order hold.

:func:`simulate_sampled` runs the diagram of a law as a digital controller
drives a continuous arm:

* at each sample instant ``t_k = k T`` the controller reads the arm's state
  at ``t_k`` (and the reference at ``t_k``) and computes a torque;
* a **zero-order hold** keeps that torque constant until ``t_{k+1}``; with
  ``compute_delay = 1`` the torque computed at ``t_k`` is applied one
  sample later, on ``[t_{k+1}, t_{k+2})``, and zero torque before the first
  result (on ``[0, T)``), as a controller that spends a whole period
  computing;
* the controller's own states step by **forward Euler**: the integral of
  the error as a digital PID keeps it, ``eps_{k+1} = eps_k + T e_k``, and a
  law's states (:attr:`~twolink_ctl.Law.states`) as ``x_{k+1} = x_k + T
  derivative(signals_k, x_k)``;
* between instants the arm moves on under the held torque, integrated
  accurately (Dormand-Prince 5(4) with error control at the scenario's
  ``rtol`` and ``atol``, restarted at every instant, where the torque
  jumps).

The diagram is the law's own (:func:`~twolink_ctl.blocks`), cut in two: the
**continuous part** (``trajectory``, ``tracking_error``, ``rate_error``,
``arm``), whose input is the held torque ``tau``, and the **sampled part**
(``controller``, the ``integrator`` of a law with integral action, the
``actuators`` of a torque limit, any blocks a law brings), whose inputs are
the signals the continuous part gives out.  Each is wired by
:func:`control.interconnect` and evaluated by its compiled evaluation
(:mod:`twolink_ctl.compiled`): the equations are the ones a continuous run
integrates.

The result is the :class:`~twolink_ctl.SimulationResult` of
:func:`~twolink_ctl.simulate`, on the same output times ``linspace(0, tf,
samples)``: ``tau`` (and ``tau_cmd``, ``eps``) are the held values, constant
from one instant to the next (draw them with ``drawstyle="steps-post"``); at
an instant, the value that starts there.

Examples
--------
>>> r = simulate_sampled("ct", Scenario(tf=0.5, samples=51), 0.01)
>>> r.status, r.q.shape
('ok', (2, 51))
>>> bool(r.tau[0, 3] == r.tau[0, 4])   # t = 0.03 and 0.04: one held value each
False
"""

from __future__ import annotations

import math
import time

import control as ct
import numpy as np

from .compiled import compile_system
from .diagram import blocks, closed_loop, scenario_params
from .errors import ParameterError, SimulationError
from .laws import get_law
from .scenario import Scenario
from .signals import indexed
from .simulation import (DIVERGENCE_ERROR_GROWTH, _Progress, _result, stopped_reason,
                         divergence_bounds, initial_state)
from .parameters import PARAMETERS
from .scenario import COMPUTE_DELAYS

__all__ = ["simulate_sampled", "CONTINUOUS_BLOCKS", "COMPUTE_DELAYS", "check_sample_period",
           "check_compute_delay", "instants"]

#: The blocks of a law's diagram that run in continuous time; every other
#: block (controller, integrator, actuators, a law's own) is sampled.
CONTINUOUS_BLOCKS = ("trajectory", "tracking_error", "rate_error", "arm")

#: The signals the continuous part gives the sampled part [rad, rad/s, rad/s^2].
MEASURED = ("q", "dq", "q_d", "dq_d", "ddq_d", "e", "de")

_ARM_STATES = ("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]")

#: Where the tracking error sits among the continuous part's outputs.
_E_ROWS = (2 * MEASURED.index("e"), 2 * MEASURED.index("e") + 1)

#: Two times closer than this share of the period are one instant: the
#: output times of ``linspace`` and the instants ``k T`` differ by roundings.
_SAME_INSTANT = 1e-9

# Dormand-Prince 5(4), as scipy's RK45 (Dormand and Prince 1980): nodes,
# stage weights, the fifth-order weights and the error weights.
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
_A = tuple(np.array(row) for row in (
      (),
      (1 / 5,),
      (3 / 40, 9 / 40),
      (44 / 45, -56 / 15, 32 / 9),
      (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
      (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
      (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)))
_E = np.array((-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40))
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0


def check_sample_period(sample_period, tf=None):
    """`sample_period` [s] as a float: in its declared range and not longer than `tf`."""
    return PARAMETERS["sample_period"].check(sample_period, high=tf)


def check_compute_delay(compute_delay):
    """`compute_delay` as an int, 0 or 1 [samples]."""
    return PARAMETERS["compute_delay"].check(compute_delay)


def instants(tf, sample_period):
    """The sample instants ``k T`` [s] up to and including `tf`."""
    count = int(math.floor(tf / sample_period * (1 + _SAME_INSTANT))) + 1
    return np.arange(count) * sample_period


def simulate_sampled(law, scenario, sample_period, compute_delay=0, progress=None):
    """Simulate `law` run as a digital controller with period `sample_period`.

    Parameters
    ----------
    law : str, int or Law
        A registered name, a number 1-4, ``"FILE.py:NAME"`` or a
        :class:`~twolink_ctl.Law`.
    scenario : Scenario or None
        None for Lewis Example 3.4-1.  Its ``rtol``, ``atol`` hold the
        integration between instants; its ``method`` is not used (the
        integration restarts at every instant, which only a one-step method
        does at no cost).
    sample_period : float
        ``T`` [s], > 0, at most ``scenario.tf``.
    compute_delay : {0, 1}
        Samples between reading the state and applying the torque.
    progress : callable, optional
        ``progress(t, tf)``, called at most ten times a second.

    Returns
    -------
    SimulationResult
        As :func:`~twolink_ctl.simulate` gives it; ``nfev`` counts the
        arm's right-hand-side calls, ``status`` is ``"diverged"`` when a
        state, an error or a value crossed the bounds of
        :func:`~twolink_ctl.simulation.divergence_bounds` at an instant,
        ``"stopped"`` when the calls used up ``scenario.max_steps``.

    Raises
    ------
    ParameterError
        For a bad period or delay, or a law or scenario the continuous run
        would refuse.
    SimulationError
        If a block's computation fails.
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario, got {type(scenario).__name__}",
                             field="scenario", value=scenario)
    period = check_sample_period(sample_period, scenario.tf)
    delay = check_compute_delay(compute_delay)
    if progress is not None and not callable(progress):
        raise ParameterError("progress must be a function progress(t, tf)",
                             field="progress", value=progress)
    loop = _SampledLoop(law, scenario)
    start = time.perf_counter()
    with np.errstate(all="ignore"):
        try:
            run = loop.run(period, delay, progress)
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as err:
            raise SimulationError(f"law {law.name} (sampled, T = {period:g} s): the "
                                  f"computation failed: {type(err).__name__}: {err}") from None
    wall_time = time.perf_counter() - start
    response = loop.response(run)
    keep = len(run.times)
    stop = ("ok", None, None, keep) if run.status == "ok" else \
        (run.status, run.stopped_at, run.reason, keep)
    return _result(law, scenario, response, stop, run.calls, wall_time, loop.loop)


class _Run:
    """What one sampled run recorded, at the output times it reached."""

    def __init__(self):
        self.times, self.plant, self.held, self.discrete = [], [], [], []
        self.status, self.stopped_at, self.reason, self.calls = "ok", None, None, 0


class _SampledLoop:
    """A law's diagram cut into its continuous and its sampled part, compiled.

    Continuous part (``continuous``): the blocks of :data:`CONTINUOUS_BLOCKS`.

    * states: ``arm_q[0..1]`` [rad], ``arm_dq[0..1]`` [rad/s];
    * inputs: ``tau[0..1]``, the held torque [N m];
    * outputs: :data:`MEASURED`, two channels each (``q, dq, q_d, dq_d,
      ddq_d, e, de`` [rad, rad/s, rad/s^2]).

    Sampled part (``sampled``): every other block of the law's diagram.

    * states: ``integrator_eps[0..1]`` [rad s] with integral action, a
      law's ``controller_NAME[i]`` and its blocks' states; stepped by
      forward Euler of the part's ``dynamics``;
    * inputs: the measured signals its blocks read, by name;
    * outputs: every output of its blocks: ``tau[0..1]`` [N m] (and
      ``tau_cmd``, ``eps``, ...).

    Both take the scenario's :func:`~twolink_ctl.diagram.scenario_params`.
    A block of a law's own that reads a signal outside :data:`MEASURED`
    and not given by the sampled part is left unconnected.
    """

    def __init__(self, law, scenario):
        self.law, self.scenario = law, scenario
        parts = blocks(law, scenario)
        continuous = [part for part in parts if part.name in CONTINUOUS_BLOCKS]
        sampled = [part for part in parts if part.name not in CONTINUOUS_BLOCKS]
        self.params = scenario_params(scenario)
        self.loop = closed_loop(law, scenario)
        measured = [label for signal in MEASURED for label in indexed(signal)]
        # The continuous part: the held torque in, every measured signal out.
        self.plant = compile_system(ct.interconnect(
            continuous, inplist=indexed("tau"), inputs=indexed("tau"), outlist=measured,
            outputs=measured, name="continuous", params=self.params))
        read = {label for part in sampled for label in part.input_labels}
        given = {label for part in sampled for label in part.output_labels}
        inputs = [label for label in measured if label in read and label not in given]
        outputs = [label for part in sampled for label in part.output_labels]
        self.sampled = compile_system(ct.interconnect(
            sampled, inplist=inputs, inputs=inputs, outlist=outputs, outputs=outputs,
            name="sampled", params=self.params))
        if "tau[0]" not in outputs:
            raise SimulationError(f"law {law.name}: the sampled part gives no torque 'tau'")
        self.reads = [measured.index(label) for label in inputs]
        self.outputs = outputs
        self.tau_rows = [outputs.index(label) for label in indexed("tau")]

    def initial_states(self):
        """``(arm's x0, sampled part's x0)``: the continuous run's start
        (:func:`~twolink_ctl.simulation.initial_state`), the integral at zero,
        a law's states where its ``initial`` puts them."""
        loop = self.loop
        x_loop = initial_state(loop, self.scenario, self.law)
        x_plant = x_loop[[loop.state_labels.index(label) for label in _ARM_STATES]]
        x_sampled = np.array([x_loop[loop.state_labels.index(label)]
                              for label in self.sampled.system.state_labels], dtype=float)
        return x_plant, x_sampled

    def run(self, period, delay, progress):
        """Step the loop from instant to instant; the record of what it reached.

        The arm's state travels as a tuple of floats (what the compiled
        evaluation makes of it), the sampled part's as an array.
        """
        scenario, params = self.scenario, self.params
        plant, sampled = self.plant.nlsys(), self.sampled.nlsys()
        measure, f_sampled, out_sampled = plant.outfcn, sampled.updfcn, sampled.outfcn
        reads, tau_rows, e_rows = self.reads, self.tau_rows, _E_ROWS
        tf = scenario.tf
        timepts = np.linspace(0.0, tf, scenario.samples).tolist()
        ticks = instants(tf, period).tolist()
        state_limit, error_limit = divergence_bounds(scenario, np.asarray(timepts))
        report = (lambda t: None) if progress is None else _Progress(progress, tf)
        x, xd = self.initial_states()
        x, stateful = tuple(x.tolist()), xd.size > 0
        run = _Run()
        counter = _Counter(plant.updfcn, params, scenario.max_steps)
        integrate = _Integrator(counter, scenario.rtol, scenario.atol)
        pending = [0.0] * len(self.outputs)     # a delayed result: zero before the first
        i, tolerance, no_torque = 0, _SAME_INSTANT * period, np.zeros(2)
        try:
            for k, t_k in enumerate(ticks):
                measured = measure(t_k, np.array(x), no_torque, params).tolist()
                cause = _out_of_bounds(x, xd, measured, e_rows, state_limit, error_limit)
                if cause is not None:
                    run.status, run.stopped_at, run.reason = "diverged", t_k, cause
                    break
                u_d = np.array([measured[j] for j in reads])
                result = out_sampled(t_k, xd, u_d, params).tolist()
                applied, pending = (result, pending) if delay == 0 else (pending, result)
                held = np.array([applied[j] for j in tau_rows])
                last = k + 1 == len(ticks)
                t_next = tf if last else ticks[k + 1]
                # The output times of [t_k, t_next) (of [t_k, tf] last): at the
                # instant itself the held values that start there; after it the
                # state the integration passes through.
                inside = []
                while i < len(timepts) and (last or timepts[i] < t_next - tolerance):
                    t_out = timepts[i]
                    if t_out > t_k + tolerance:
                        inside.append(t_out)
                    else:
                        run.plant.append(x)
                    run.times.append(t_out)
                    run.held.append(applied)
                    run.discrete.append(xd)
                    i += 1
                if stateful:     # forward Euler of the sampled part's states
                    xd = xd + period * np.asarray(f_sampled(t_k, xd, u_d, params), dtype=float)
                if t_next > t_k:
                    x, passed = integrate(t_k, t_next, x, held, inside)
                    run.plant += passed
                report(t_next)
            else:
                cause = _out_of_bounds(x, xd, None, e_rows, state_limit, error_limit)
                if cause is not None:
                    run.status, run.stopped_at, run.reason = "diverged", tf, cause
        except _BudgetUsed as used:
            run.status, run.stopped_at = "stopped", used.t
            run.reason = stopped_reason(scenario.max_steps, used.t, scenario.method)
        except _NonFinite as blown:
            run.status, run.stopped_at = "diverged", blown.t
            run.reason = "a value became infinite or NaN"
        run.calls = counter.calls
        # A run stopped inside an interval keeps the output times it reached.
        del run.times[len(run.plant):], run.held[len(run.plant):], \
            run.discrete[len(run.plant):]
        return run

    def response(self, run):
        """The run as the closed loop's :class:`control.TimeResponseData`:
        its labels, the continuous part's signals and the held ones."""
        loop = self.loop
        t = np.asarray(run.times, dtype=float)
        n = len(t)
        x_plant = np.reshape(run.plant, (n, 4)).T if n else np.zeros((4, 0))
        held = np.reshape(run.held, (n, len(self.outputs))).T if n else \
            np.zeros((len(self.outputs), 0))
        labels = self.sampled.system.state_labels
        discrete = np.reshape(run.discrete, (n, len(labels))).T if n else \
            np.zeros((len(labels), 0))
        u = held[self.tau_rows]
        measured_labels = [label for signal in MEASURED for label in indexed(signal)]
        measured = self.plant.outputs(t, x_plant, u, self.params) if n else \
            np.zeros((len(measured_labels), 0))
        rows = []
        for label in loop.output_labels:
            if label in self.outputs:
                rows.append(held[self.outputs.index(label)])
            elif label in measured_labels:
                rows.append(measured[measured_labels.index(label)])
            else:
                rows.append(np.full(n, np.nan))
        states = []
        for label in loop.state_labels:
            if label in _ARM_STATES:
                states.append(x_plant[_ARM_STATES.index(label)])
            elif label in labels:
                states.append(discrete[labels.index(label)])
            else:
                states.append(np.full(n, np.nan))
        return ct.TimeResponseData(
            t, np.array(rows).reshape(len(rows), n), np.array(states).reshape(len(states), n),
            np.zeros((0, n)), output_labels=loop.output_labels, input_labels=[],
            state_labels=loop.state_labels, sysname=loop.name,
            title=f"Sampled response for {loop.name}", issiso=False)


def _out_of_bounds(x, xd, measured, e_rows, state_limit, error_limit):
    """Why the run must stop at an instant (as :func:`~twolink_ctl.simulate`'s
    watch says it), or None.  `x` the arm's state (floats), `xd` the sampled
    part's, `measured` the continuous part's outputs (None: not checked)."""
    values = x + tuple(xd.tolist()) if xd.size else x
    # A finite sum means finite values (a NaN or an inf makes it so).
    if not math.isfinite(sum(values)):
        return "a value became infinite or NaN"
    if max(values) >= state_limit or -min(values) >= state_limit:
        return f"a state passed {state_limit:.4g} rad, rad/s or rad s"
    if measured is not None and max(abs(measured[j]) for j in e_rows) >= error_limit:
        return (f"a tracking error grew half a turn ({DIVERGENCE_ERROR_GROWTH:.4g} rad) "
                "beyond what the run explains")
    return None


class _NonFinite(Exception):
    """A value became infinite or NaN inside the interval from time ``t``."""

    def __init__(self, t):
        super().__init__(t)
        self.t = float(t)


class _BudgetUsed(Exception):
    """The run used up its budget of right-hand-side calls at time ``t``."""

    def __init__(self, t):
        super().__init__(t)
        self.t = float(t)


class _Counter:
    """The continuous part's ``dx/dt = f(t, x, tau)``, counted against the budget."""

    def __init__(self, update, params, budget):
        self.update, self.params, self.budget, self.calls = update, params, budget, 0

    def __call__(self, t, x, u):
        """``dx/dt`` as a tuple of floats, for `x` a tuple of floats."""
        self.calls += 1
        if self.calls > self.budget:
            raise _BudgetUsed(t)
        return self.update(t, np.array(x), u, self.params).tolist()


class _Integrator:
    """Dormand-Prince 5(4) with error control from one instant to the next, the input held.

    Restarted at each call (the input may have jumped), with the step size
    the last call ended with; the steps of a call are equal, so that the
    last ends on the next instant without a sliver of a step.  The error
    norm, the step-size rule and the interpolant at times inside a step
    are scipy's RK45's: the RMS over states of ``err / (atol + rtol
    max(|x|, |x_new|))`` at most 1; the next step ``0.9 norm^(-1/5)`` times
    this one, within 0.2 to 10; the fourth-order continuous extension.
    Values are Python floats, as the compiled evaluation passes them.
    """

    def __init__(self, f, rtol, atol):
        self.f, self.rtol, self.atol, self.h = f, rtol, atol, None

    def __call__(self, t0, t1, x, u, inside=()):
        """``(x(t1), [x(t) for t in inside])``, tuples of floats; `x` a tuple,
        `u` an array; `inside` ascending, within (t0, t1]."""
        f, rtol, atol = self.f, self.rtol, self.atol
        t, h = t0, self.h or (t1 - t0)
        k1 = f(t, x, u)
        passed, pending = [], list(inside)
        while t1 - t > 1e-14 * max(1.0, abs(t1)):
            remaining = t1 - t
            step = remaining / math.ceil(remaining / h * (1.0 - 1e-12))
            k, x_new = _dp5_step(f, t, x, u, k1, step)
            err = [step * (_E0 * a + _E2 * c + _E3 * d + _E4 * e + _E5 * g + _E6 * j)
                   for a, c, d, e, g, j in zip(k[0], k[2], k[3], k[4], k[5], k[6])]
            norm = math.sqrt(sum((e / (atol + rtol * max(abs(v), abs(w)))) ** 2
                                 for e, v, w in zip(err, x, x_new)) / len(x))
            if not math.isfinite(norm):
                raise _NonFinite(t)
            if norm <= 1.0:
                end = t1 if step == remaining else t + step
                while pending and pending[0] <= end:
                    passed.append(_interpolate(x, k, step, (pending.pop(0) - t) / step))
                t, x, k1 = end, x_new, k[6]
                h = step * (_MAX_FACTOR if norm == 0.0 else
                            min(_MAX_FACTOR, _SAFETY * norm ** -0.2))
            else:
                h = step * max(_MIN_FACTOR, _SAFETY * norm ** -0.2)
        passed += [x] * len(pending)   # at t1 within the rounding of an instant
        self.h = h
        return x, passed


_E0, _, _E2, _E3, _E4, _E5, _E6 = _E.tolist()
_A_ROWS = tuple(tuple(row.tolist()) for row in _A)


def _dp5_step(f, t, x, u, k1, h):
    """The seven stages of one Dormand-Prince step and the fifth-order solution."""
    (a21,), (a31, a32), (a41, a42, a43), (a51, a52, a53, a54), \
        (a61, a62, a63, a64, a65), (a71, _, a73, a74, a75, a76) = _A_ROWS[1:]
    c2, c3, c4, c5 = _C[1:5]
    k2 = f(t + c2 * h, tuple(v + h * a21 * p for v, p in zip(x, k1)), u)
    k3 = f(t + c3 * h, tuple(v + h * (a31 * p + a32 * q) for v, p, q in zip(x, k1, k2)), u)
    k4 = f(t + c4 * h, tuple(v + h * (a41 * p + a42 * q + a43 * r)
                             for v, p, q, r in zip(x, k1, k2, k3)), u)
    k5 = f(t + c5 * h, tuple(v + h * (a51 * p + a52 * q + a53 * r + a54 * s)
                             for v, p, q, r, s in zip(x, k1, k2, k3, k4)), u)
    k6 = f(t + h, tuple(v + h * (a61 * p + a62 * q + a63 * r + a64 * s + a65 * w)
                        for v, p, q, r, s, w in zip(x, k1, k2, k3, k4, k5)), u)
    x_new = tuple(v + h * (a71 * p + a73 * r + a74 * s + a75 * w + a76 * y)
                  for v, p, r, s, w, y in zip(x, k1, k3, k4, k5, k6))
    k7 = f(t + h, x_new, u)
    return (k1, k2, k3, k4, k5, k6, k7), x_new


#: scipy's RK45 continuous extension: ``x(t + sigma h) = x + h sum_j k_j
#: (P[j] . (sigma, sigma^2, sigma^3, sigma^4))``.
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933,
     87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])


def _interpolate(x, k, h, sigma):
    """The state at ``t + sigma h`` inside the step from ``(t, x)`` of stages `k`."""
    weights = _P @ (sigma, sigma**2, sigma**3, sigma**4)
    return tuple((np.asarray(x) + h * (weights @ np.asarray(k))).tolist())
