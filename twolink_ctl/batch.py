r"""Ensembles: many runs of one diagram as one integration.

:func:`simulate_batch` runs N *members* (the points of a parameter grid or
of a Monte Carlo draw) of one law as one
:func:`control.input_output_response` of one system whose right-hand side
evaluates the diagram's blocks for all members at once: the members' states
are stacked (state ``k`` of member ``i`` at ``k N + i``), the numbers a
point changes (gains, the real arm's and the controller's arm, a law's own
parameters) are arrays of shape ``(N,)``, and each block is evaluated once
per call on rows of ``N`` values, in the execution order of the compiled
diagram (:mod:`twolink_ctl.compiled`).  The equations are the package's own
(:mod:`twolink_ctl.dynamics`' ``*_entries`` functions and the laws' torque
functions, which take rows of arrays as they take floats).  NumPy then does
N arms per call for little more than the price of one.

The rows returned are those of :func:`twolink_ctl.sweep` (a
:class:`~twolink_ctl.SweepResult`), with two differences a batch implies:
``nfev`` is the number of right-hand-side calls of the batch while the
member ran (each call evaluates every member once), and ``wall_time`` is
the member's share of its chunk's time.

Tolerances are the member's, not the stack's
--------------------------------------------

SciPy's step-size control accepts a step when the *RMS* over all components
of ``error / (atol + rtol |y|)`` is below one.  Over a stack of N members
that RMS is ``sqrt(mean_i r_i^2)`` of the members' own norms ``r_i``: one
member may make ``sqrt(N)`` times the error its tolerance allows while the
others make none, and a batch of 1,000 would then be some 30 times less
accurate than each of its runs alone.  The rule here:

* explicit Runge-Kutta methods (``RK23``, ``RK45``, ``DOP853``; the
  default) take the error norm **member by member** and accept a step when
  the worst member's norm is below one: every member meets, on every step,
  the criterion it meets when run alone, and the step is the one its
  hardest member needs;
* implicit methods (``Radau``, ``BDF``), whose norm is not exposed, get
  ``rtol / sqrt(N)`` and ``atol / sqrt(N)``, which bounds every member's
  norm by one as well; their Jacobian is block-diagonal
  (``jac_sparsity``): one ``6 x 6`` block per member, so that a stiff batch
  costs linear in N, not a dense ``6N x 6N`` factorisation.

``LSODA``, the scenarios' default, switches to a dense Jacobian when it
meets stiffness; a batch of a scenario that names it runs ``DOP853`` at
the scenario's tolerances instead (every member within 1e-8 rad of its own
run; the tests and the benchmark measure it).

A member that diverges or uses up its budget
--------------------------------------------

After every accepted step each running member is checked against the
bounds of its own run (:func:`~twolink_ctl.simulation.divergence_bounds`:
a state, a tracking error, a non-finite value) and its budget of
right-hand-side calls (``max_steps``).  A member that crossed is *frozen*:
the time it crossed is found on the step's interpolant (bisection), its
samples end there, its derivative is zero from then on and its error
takes no part in the step-size control, so that the others go on as if it
had never been there.  Its row says ``diverged`` or ``stopped`` with the
time and reason its own run gives.

Chunks and workers
------------------

Members run in chunks (:data:`CHUNK` by default: arrays of a few thousand
values stay in the processor's cache, and a chunk's hardest member sets
the steps of that chunk only); chunks go to joblib's workers or a Dask
cluster as a sweep's points do.  A chunk's members are always the same for
the same points and ``chunk``, so a batch gives the same numbers wherever
its chunks run.

Laws that take one member at a time
-----------------------------------

The built-in laws of Example 3.4-1 are written on entries and take rows of
members as they take floats.  A law of one's own is tried once on the
batch's first call, all members at once against member by member; one that
does not take rows (a matrix product on 2-vectors, ``M(q) @ a``) is called
member by member by :func:`integrate_batch` (correct, at a member's cost
per call), and :func:`simulate_batch` runs its members one run each, as a
sweep does, which is then faster.

Stiff members
-------------

An explicit method pays for a stiff member with small steps for its whole
chunk.  A stiff study asks for ``method="Radau"`` or ``"BDF"``: their
Jacobian is block-diagonal, one block per member (``jac_sparsity``), so
the cost stays linear in N.  A right-hand side with kinks (a torque limit)
can defeat any step's error estimate at loose tolerances: 1e-9 or tighter
keeps such members within 1e-8 rad.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import control as ct
import numpy as np
import scipy.integrate
import scipy.sparse

from .compiled import compile_system
from .compiled_source import stacked_rows
from .diagram import closed_loop
from .dynamics import ARM_RANGES, ArmParams, arm_constants, forward_dynamics_entries
from .errors import ParameterError, SimulationError
from .laws import LAWS, Gains, get_law
from .scenario import GAIN_RANGES, Scenario
from .simulation import (DIVERGENCE_ERROR_GROWTH, DIVERGENCE_LIMIT, PROGRESS_INTERVAL,
                         STOPPED_REASON, growth_reason)
from .sweep_result import SweepResult
from .sweeps import shipped_law
from .trajectories import reference_entries
from .validation import finite_number, suggest

__all__ = ["simulate_batch", "integrate_batch", "sweep_batch", "run_batches", "can_batch", "BatchResponse",
           "BATCH_METHODS", "CHUNK", "MEMBER_NUMBERS", "MINIMUM_MEMBERS", "member_tolerances"]

#: Members per chunk by default: large enough that NumPy's per-call cost is
#: spread over many members, small enough that a chunk's arrays stay in cache
#: (the benchmark's ensemble table, Performance page).
CHUNK = 1000

#: Methods a batch integrates with, and what a scenario's method becomes.
BATCH_METHODS = {"RK23": "RK23", "RK45": "RK45", "DOP853": "DOP853", "LSODA": "DOP853",
                 "Radau": "Radau", "BDF": "BDF"}
_EXPLICIT = ("RK23", "RK45", "DOP853")

_ARM_SCALARS = ("m1", "m2", "a1", "a2", "g", "payload")

#: Numbers a point may give each member: the gains, the real arm's and the
#: controller's scalar arm numbers, the back-calculation gain, the budget,
#: and (by name) a law's own parameters.
MEMBER_NUMBERS = (("kp", "kv", "ki") + _ARM_SCALARS + tuple("model_" + n for n in _ARM_SCALARS)
                  + ("backcalc_gain", "max_steps"))


def member_tolerances(method, rtol, atol, members):
    """``(rtol, atol)`` a batch of `members` passes to SciPy for `method`.

    The explicit methods take the member's own (their error norm is taken
    member by member); the implicit ones ``1/sqrt(N)`` of them, which bounds
    every member's RMS norm by the stack's (module docstring).

    Examples
    --------
    >>> member_tolerances("DOP853", 1e-10, 1e-10, 100)
    (1e-10, 1e-10)
    >>> [float(f"{tol:.3g}") for tol in member_tolerances("Radau", 1e-10, 1e-10, 100)]
    [1e-11, 1e-11]
    """
    if method in _EXPLICIT:
        return rtol, atol
    scale = 1.0 / math.sqrt(members)
    return rtol * scale, atol * scale


# -- the members -------------------------------------------------------------------

class _Rows:
    """Attributes that are floats (shared by all members) or arrays of shape (N,)."""

    def __init__(self, **values):
        self.__dict__.update(values)

    def __repr__(self):
        return f"_Rows({', '.join(sorted(self.__dict__))})"


def _column(values):
    """A float where every member has the same value, else an array (N,)."""
    array = np.asarray(values, dtype=float)
    return float(array[0]) if np.all(array == array[0]) else array


def _law_params(law):
    return dict(getattr(law, "params", None) or {})


def _law_states(law):
    return dict(getattr(law, "states", None) or {})


class _Members:
    """The members of one batch: their numbers as rows, checked."""

    def __init__(self, law, scenario, points):
        self.law, self.scenario, self.n = law, scenario, len(points)
        own = _law_params(law)
        allowed = MEMBER_NUMBERS + tuple(own)
        names = tuple(points[0])
        for name in names:
            if name not in allowed:
                structural = name in {f.name for f in dataclasses.fields(Scenario)}
                why = ("it changes the diagram or the time grid, which all members share"
                       if structural else f"unknown{suggest(name, allowed)}")
                raise ParameterError(f"a batch member cannot set {name!r}: {why}",
                                     field=f"points.{name}", value=name,
                                     allowed=", ".join(allowed))
        values = {}
        for name in names:
            column = []
            for i, point in enumerate(points):
                if set(point) != set(names):
                    raise ParameterError(f"point {i} does not give the same parameters as "
                                         f"the first ({', '.join(names)}): {point!r}",
                                         field=f"points[{i}]", value=point)
                column.append(finite_number(f"points[{i}].{name}", point[name]))
            values[name] = np.array(column, dtype=float)
        self.names, self.values = names, values
        self._check_ranges(points, own)
        self._rows()

    def _check_ranges(self, points, own):
        """Every member a valid scenario: vectorised, with the scenario's own
        one-line error for the first member that is not."""
        bad = np.zeros(self.n, bool)
        for name, column in self.values.items():
            base = name[len("model_"):] if name.startswith("model_") else name
            if base in ARM_RANGES:
                low, high = ARM_RANGES[base]
            elif base in GAIN_RANGES:
                low, high = GAIN_RANGES[base]
                if base in ("kp", "kv"):
                    bad |= column <= 0
            elif name == "backcalc_gain":
                low, high = 1e-6, 1e3
            elif name == "max_steps":
                low, high = 100, math.inf
                bad |= column != np.round(column)
            else:
                param = own[name]
                low, high = getattr(param, "low", -math.inf), getattr(param, "high", math.inf)
            bad |= (column < low) | (column > high)
        if bad.any():
            i = int(np.argmax(bad))
            self.member_scenario(i)   # raises the scenario's own error
            raise ParameterError(f"point {i} is out of range: {points[i]!r}",
                                 field=f"points[{i}]", value=points[i])

    def value(self, name, default):
        return self.values[name] if name in self.values else np.full(self.n, float(default))

    def _rows(self):
        scenario, law = self.scenario, self.law
        arm = scenario.arm
        model = scenario.model
        real = {name: self.value(name, getattr(arm, name)) for name in _ARM_SCALARS}
        believed = {}
        for name in _ARM_SCALARS:
            key = "model_" + name
            if key in self.values:
                believed[name] = self.values[key]
            elif model is not None:
                believed[name] = np.full(self.n, float(getattr(model, name)))
            elif name == "payload":      # not told of: none
                believed[name] = np.zeros(self.n)
            else:
                believed[name] = real[name]
        model_viscous = (0.0, 0.0) if model is None else model.viscous
        model_coulomb = (0.0, 0.0) if model is None else model.coulomb
        self.arm = _arm_rows(real, arm.viscous, arm.coulomb)
        self.model = _arm_rows(believed, model_viscous, model_coulomb)
        own = _law_params(law)
        defaults = law.param_values(scenario.law_params) if own else {}
        params = {name: _column(self.value(name, defaults[name])) for name in own}
        self.gains = _Rows(kp=_column(self.value("kp", scenario.kp)),
                           kv=_column(self.value("kv", scenario.kv)),
                           ki=_column(self.value("ki", scenario.ki)),
                           params=tuple(params.items()), **params)
        self.kp = self.value("kp", scenario.kp)
        self.backcalc_gain = _column(self.value("backcalc_gain", scenario.backcalc_gain))
        self.max_steps = self.value("max_steps", scenario.max_steps)
        self.law_param_rows = params
        self.member_arm_values = real

    def point(self, i):
        return {name: float(self.values[name][i]) for name in self.names}

    def member_scenario(self, i):
        """The scenario member `i` runs (as :func:`twolink_ctl.sweep` makes it)."""
        point = self.point(i)
        if "max_steps" in point:
            point["max_steps"] = int(point["max_steps"])
        own = {name: point.pop(name) for name in list(point) if name in _law_params(self.law)}
        if own:
            point["law_params"] = {**self.scenario.law_params, **own}
        return self.scenario.replace(**point)

    def member_model(self, i):
        return ArmParams(**{name: _entry(getattr(self.model, name), i)
                            for name in _ARM_SCALARS},
                         viscous=self.model.viscous, coulomb=self.model.coulomb)

    def member_gains(self, i):
        params = tuple((name, _entry(value, i)) for name, value in self.gains.params)
        return Gains(_entry(self.gains.kp, i), _entry(self.gains.kv, i),
                     _entry(self.gains.ki, i), params)


def _entry(value, i):
    return float(value) if np.ndim(value) == 0 else float(value[i])


def _arm_rows(values, viscous, coulomb):
    rows = {name: _column(column) for name, column in values.items()}
    tip = rows["m2"] + rows["payload"]
    constants = arm_constants(rows["m1"], tip, rows["a1"], rows["a2"], rows["g"])
    return _Rows(**rows, tip_mass=tip, constants=constants,
                 viscous=tuple(viscous), coulomb=tuple(coulomb),
                 has_friction=bool(any(viscous) or any(coulomb)))


# -- the batched blocks ------------------------------------------------------------

class _Plan:
    """A batch's diagram: its compiled evaluation on rows of members.

    :meth:`~twolink_ctl.compiled.CompiledSystem.rows_evaluation` writes the
    diagram's right-hand side once, blocks in execution order and linear
    blocks folded, as for one run; each block is given here its function
    on rows and the members' numbers (:meth:`_function_of`).
    """

    def __init__(self, law, scenario, members, trajectories, group, per_member_law=False,
                 compiled=None):
        compiled = compile_system(closed_loop(law, scenario)) if compiled is None else compiled
        if not compiled.order:
            raise ParameterError(f"law {law.name}: its diagram cannot be ordered "
                                 f"({compiled.fallback_reason}), so it has no batched "
                                 "evaluation", field="law", value=law.name)
        system = compiled.system
        self.compiled, self.law, self.scenario = compiled, law, scenario
        self.members, self.n = members, members.n
        self.state_labels = list(system.state_labels)
        self.nx = system.nstates
        self.rows = {label: k for k, label in enumerate(self.state_labels)}
        self.outputs = {label: k for k, label in enumerate(system.output_labels)}
        self.reference = [reference_entries(trajectory) for trajectory in trajectories]
        self.group = group
        self.per_member_law = per_member_law
        self.rhs, self.out = compiled.rows_evaluation(self._function_of)

    def _function_of(self, name, sub, kind):
        """``(function, params)`` of block `name` on rows (see rows_evaluation)."""
        if name == "trajectory":
            return _reference_rows, self
        if name == "arm":
            return _arm_update_rows, self.members.arm
        if name == "controller":
            return self._controller(kind), None
        if name == "actuators":
            return _saturation_rows, np.asarray(self.scenario.tau_max, dtype=float)
        if isinstance(sub, ct.StateSpace):
            return _linear_rows(sub, kind, self.n), None
        if name == "integrator":
            return _nonlinear_rows(sub, self.n), {
                **sub.params, "tau_max": np.asarray(self.scenario.tau_max, dtype=float)[:, None],
                "backcalc_gain": self.members.backcalc_gain}
        raise ParameterError(f"block {name!r} of law {self.law.name} has no batched "
                             "evaluation: run its points with tc.sweep",
                             field="law.blocks", value=name)

    def _controller(self, kind):
        """The law on rows: entries as they come for the built-in laws, (2, N)
        arrays for a law of one's own, or member by member for one that does
        not take rows (:func:`_takes_rows`)."""
        law, members, n = self.law, self.members, self.n
        states = _law_states(law)
        cuts = np.cumsum([0] + list(states.values()))
        parts = {state: slice(cuts[i], cuts[i + 1]) for i, state in enumerate(states)}
        reads = list(enumerate(law.reads))

        if _entrywise(law) and not self.per_member_law:
            def torque(t, x, u, params):
                found = {signal: u[2 * k:2 * k + 2] for k, signal in reads}
                return law.torque(found, members.model, members.gains)
            return torque

        def arguments(x, u):
            found = {signal: np.array([np.broadcast_to(u[2 * k], (n,)),
                                       np.broadcast_to(u[2 * k + 1], (n,))])
                     for k, signal in reads}
            return found, {state: np.array(x[part]) for state, part in parts.items()}

        def member(found, state, i):
            return ({name: value[:, i] for name, value in found.items()},
                    {name: value[:, i] for name, value in state.items()},
                    self._member_model(i), self._member_gains(i))

        if self.per_member_law:
            def torque(t, x, u, params):
                found, state = arguments(x, u)
                tau = np.empty((2, n))
                for i in range(n):
                    mine, own, model, gains = member(found, state, i)
                    tau[:, i] = np.reshape(law.torque(mine, model, gains, own) if states
                                           else law.torque(mine, model, gains), 2)
                return tau

            def derivative(t, x, u, params):
                found, state = arguments(x, u)
                rates = np.empty((int(cuts[-1]), n))
                for i in range(n):
                    mine, own, model, gains = member(found, state, i)
                    found_d = law.derivative(mine, own, model, gains)
                    rates[:, i] = np.concatenate([np.reshape(found_d[name], -1)
                                                  for name in states])
                return rates
        else:
            def torque(t, x, u, params):
                found, state = arguments(x, u)
                tau = law.torque(found, members.model, members.gains, state) if states \
                    else law.torque(found, members.model, members.gains)
                return np.broadcast_to(np.asarray(tau, dtype=float), (2, n))

            def derivative(t, x, u, params):
                found, state = arguments(x, u)
                return _stacked(law, law.derivative(found, state, members.model,
                                                    members.gains), n)
        return torque if kind == "output" else derivative

    def _member_model(self, i):
        cache = self.__dict__.setdefault("_models", {})
        if i not in cache:
            cache[i] = self.members.member_model(i)
        return cache[i]

    def _member_gains(self, i):
        cache = self.__dict__.setdefault("_gains", {})
        if i not in cache:
            cache[i] = self.members.member_gains(i)
        return cache[i]


def _entrywise(law):
    """Whether `law` is a built-in law written on entries (it takes rows as floats)."""
    return not _law_states(law) and any(
        law.torque is other.torque for other in LAWS.values()
        if getattr(other.torque, "__module__", "") == "twolink_ctl.laws")


def _takes_rows(law, scenario, points, compiled=None):
    """Whether `law`'s functions take rows of members.

    Tried before a run on three members made of the first points, all at
    once against member by member, at their start and at two states near
    it that differ member by member (a law that mixes members, as a norm
    over the whole array does, can agree where they are equal).  A law that
    does not (a matrix product on 2-vectors) is called member by member,
    correct at a member's cost.
    """
    if _entrywise(law):
        return True
    probe = [points[i % len(points)] for i in range(3)]
    members = _Members(law, scenario, probe)
    trajectories, group = _trajectories(members)
    compiled = compile_system(closed_loop(law, scenario)) if compiled is None else compiled
    rows, each = (_Plan(law, scenario, members, trajectories, group, apart, compiled)
                  for apart in (False, True))
    X0 = _initial_state(each, members, scenario)
    rng = np.random.default_rng(0)
    for X in [X0] + [X0 + scale * rng.standard_normal(X0.shape) for scale in (1e-3, 0.3)]:
        try:
            expected = each.rhs(0.0, X)
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                found = rows.rhs(0.0, X)
            if not np.allclose(found, expected, rtol=1e-12, atol=1e-12):
                return False
        except Exception:   # noqa: BLE001 -- any failure: member by member
            return False
    return True


def _reference_rows(t, x, u, plan):
    """The six reference values: floats for one reference, else rows by member."""
    if len(plan.reference) == 1:
        return plan.reference[0](t)
    ref = np.array([entries(t) for entries in plan.reference], dtype=float).T
    return tuple(ref[:, plan.group])


def _arm_update_rows(t, x, u, arm):
    """The arm's ``d(q, dq)/dt``, the block's own equations on rows."""
    q1, q2, dq1, dq2 = x
    return (dq1, dq2, *forward_dynamics_entries(q1, q2, dq1, dq2, u[0], u[1], arm))


def _saturation_rows(t, x, u, limits):
    # np.clip's own checks cost three times these two ufuncs on a small batch.
    return (np.minimum(np.maximum(u[0], -limits[0]), limits[0]),
            np.minimum(np.maximum(u[1], -limits[1]), limits[1]))


def _stacked(law, derivative, n):
    parts = []
    for name, count in _law_states(law).items():
        value = np.asarray(derivative[name], dtype=float)
        parts.append(np.broadcast_to(value, (count, n)) if value.ndim else
                     np.full((count, n), float(value)))
    return np.concatenate(parts)


def _linear_rows(sub, kind, n):
    """An ``ss`` block on rows where its rows are not folded into the signals."""
    state_gains, input_gains = (sub.C, sub.D) if kind == "output" else (sub.A, sub.B)
    gains = np.hstack([np.asarray(state_gains, dtype=float),
                       np.asarray(input_gains, dtype=float)])
    return lambda t, x, u, params: gains @ stacked_rows(tuple(x) + tuple(u), n)


def _nonlinear_rows(sub, n):
    """An ``nlsys`` written on NumPy arrays (the anti-windup integrators):
    its own update on rows."""
    return lambda t, x, u, params: sub.updfcn(t, stacked_rows(x, n), stacked_rows(u, n),
                                              params)


# -- the bounds of each member ----------------------------------------------------

def _bounds(members, trajectories, group, timepts):
    """``(state_limit, error_limit)``, arrays (N,), as divergence_bounds gives each member."""
    scenario = members.scenario
    x0 = np.asarray(scenario.x0)
    root_kp = np.sqrt(members.kp)
    state_limit, error_limit = np.empty(members.n), np.empty(members.n)
    for g, trajectory in enumerate(trajectories):
        mine = group == g
        q_d, dq_d, ddq_d = trajectory.desired(np.asarray(timepts, dtype=float))
        q_d0, dq_d0, _ = trajectory.desired(0.0)
        e0, de0 = np.abs(q_d0 - x0[:2]), np.abs(dq_d0 - x0[2:])
        kp = members.kp[mine]
        size = (np.max(np.abs(x0)) + np.max(np.abs(q_d)) + np.max(np.abs(dq_d))
                + root_kp[mine] * np.max(e0) + np.max(de0))
        state_limit[mine] = DIVERGENCE_LIMIT + 10.0 * size
        error_limit[mine] = (DIVERGENCE_ERROR_GROWTH
                             + np.max(e0[:, None] + de0[:, None] / root_kp[mine], axis=0)
                             + 10.0 * np.max(np.abs(ddq_d)) / kp)
    return state_limit, error_limit


def _trajectories(members):
    """``(trajectories, group)``: the distinct references and each member's."""
    scenario = members.scenario
    trajectory = scenario.trajectory
    varied = [name for name in ("a1", "a2") if name in members.values]
    if not hasattr(trajectory, "for_arm") or not varied:
        return [trajectory], np.zeros(members.n, dtype=int)
    keys = np.stack([members.member_arm_values[name] for name in _ARM_SCALARS], axis=1)
    unique, group = np.unique(keys, axis=0, return_inverse=True)
    trajectories = [scenario.replace(**dict(zip(_ARM_SCALARS, map(float, key)))).trajectory
                    for key in unique]
    return trajectories, np.asarray(group).reshape(-1)


# -- the solver ----------------------------------------------------------------------

STATUS_OK, STATUS_DIVERGED, STATUS_STOPPED = "ok", "diverged", "stopped"

_REASONS = {
    "non-finite": "a value became infinite or NaN",
    "state": "a state passed {limit:.4g} rad, rad/s or rad s",
    "error": (f"a tracking error grew half a turn ({DIVERGENCE_ERROR_GROWTH:.4g} rad) "
              "beyond what the run explains"),
}


class _Watch:
    """What each member must stay within, checked after every accepted step."""

    def __init__(self, plan, state_limit, error_limit, budget, progress):
        self.plan, self.n, self.nx = plan, plan.n, plan.nx
        self.state_limit, self.error_limit, self.budget = state_limit, error_limit, budget
        self.q_rows = [plan.rows["arm_q[0]"], plan.rows["arm_q[1]"]]
        self.active = np.ones(self.n, bool)
        self.any_frozen = False
        self.calls = 0
        self.stop_time = np.full(self.n, np.inf)
        self.status = np.array([STATUS_OK] * self.n, dtype=object)
        self.reason = np.array([""] * self.n, dtype=object)
        self.nfev = np.zeros(self.n, dtype=np.int64)
        self.patches = []
        self.progress = progress
        self.next_report = time.monotonic() + PROGRESS_INTERVAL

    def reference_q(self, t):
        plan = self.plan
        if len(plan.reference) == 1:
            values = np.asarray(plan.reference[0](t), dtype=float)[:2, None]
            return values
        values = np.array([entries(t)[:2] for entries in plan.reference], dtype=float).T
        return values[:, plan.group]

    def margins(self, t, X):
        """(N,) margins, positive while a member may go on, and the cause of each."""
        with np.errstate(all="ignore"):
            size = np.max(np.abs(X), axis=0)
            qd = self.reference_q(t)
            error = np.max(np.abs(qd - X[self.q_rows]), axis=0)
            state_margin = self.state_limit - size
            error_margin = self.error_limit - error
        finite = np.isfinite(X).all(axis=0)
        margin = np.where(finite, np.minimum(state_margin, error_margin), -1.0)
        cause = np.where(~finite, "non-finite",
                         np.where(state_margin <= error_margin, "state", "error"))
        return margin, cause

    def after_step(self, solver):
        t = solver.t
        if self.progress is not None and time.monotonic() >= self.next_report:
            self.progress(min(t, solver.t_bound))
            self.next_report = time.monotonic() + PROGRESS_INTERVAL
        X = solver.y.reshape(self.nx, self.n)
        margin, _ = self.margins(t, X)
        crossed = self.active & ~(margin > 0)
        used_up = self.active & ~crossed & (self.calls >= self.budget)
        if not (crossed.any() or used_up.any()):
            return
        frozen = np.zeros(self.n, bool)
        if crossed.any():
            members = np.flatnonzero(crossed)
            interpolant = solver.dense_output()
            when, cause = self._crossing(solver.t_old, t, interpolant, members)
            for i, moment, why in zip(members, when, cause):
                self.status[i] = STATUS_DIVERGED
                self.stop_time[i] = moment
                self.reason[i] = _REASONS[why].format(limit=self.state_limit[i])
            self.patches.append((solver.t_old, members, when, interpolant))
            frozen |= crossed
        for i in np.flatnonzero(used_up):
            self.status[i] = STATUS_STOPPED
            self.stop_time[i] = t
            self.reason[i] = STOPPED_REASON.format(budget=int(self.budget[i]), t=t)
        frozen |= used_up
        self.nfev[frozen] = self.calls
        self.active &= ~frozen
        self.any_frozen = True
        # Frozen where it stands: its derivative is zero from now on (and its
        # error none of the step-size control's business).
        if isinstance(solver, scipy.integrate.OdeSolver) and hasattr(solver, "K"):
            y, f = solver.y.copy(), solver.f.copy()
            Y, F = y.reshape(self.nx, self.n), f.reshape(self.nx, self.n)
            Y[:, frozen] = solver.y_old.reshape(self.nx, self.n)[:, frozen]
            F[:, frozen] = 0.0
            solver.y, solver.f = y, f

    def _crossing(self, t_old, t_new, interpolant, members):
        """When each member crossed its bound in the last step: bisection on
        the step's interpolant (the margin is positive at ``t_old``)."""
        low = np.full(len(members), float(t_old))
        high = np.full(len(members), float(t_new))
        rows = (np.arange(self.nx)[:, None] * self.n + members[None, :])
        for _ in range(60):
            if np.all(high - low <= 4 * np.finfo(float).eps * np.maximum(1.0, np.abs(high))):
                break
            middle = 0.5 * (low + high)
            margin = np.empty(len(members))
            for k, moment in enumerate(middle):
                X = interpolant(moment)[rows[:, k]][:, None]
                margin[k] = self._one_margin(moment, X, members[k])
            low = np.where(margin > 0, middle, low)
            high = np.where(margin > 0, high, middle)
        causes = []
        for k, moment in enumerate(high):
            X = interpolant(moment)[rows[:, k]][:, None]
            causes.append(self._one_cause(moment, X, members[k]))
        return high, causes

    def _one_margin(self, t, X, i):
        if not np.isfinite(X).all():
            return -1.0
        qd = self._reference_member(t, i)
        return min(self.state_limit[i] - np.max(np.abs(X)),
                   self.error_limit[i] - np.max(np.abs(qd - X[self.q_rows, 0])))

    def _one_cause(self, t, X, i):
        if not np.isfinite(X).all():
            return "non-finite"
        qd = self._reference_member(t, i)
        state = self.state_limit[i] - np.max(np.abs(X))
        error = self.error_limit[i] - np.max(np.abs(qd - X[self.q_rows, 0]))
        return "state" if state <= error else "error"

    def _reference_member(self, t, i):
        plan = self.plan
        entries = plan.reference[0 if len(plan.reference) == 1 else plan.group[i]]
        return np.asarray(entries(t)[:2], dtype=float)


def _solver_class(method, watch, per_member_norm):
    """The SciPy solver of `method`, checking the members after every step
    and, for the explicit methods, taking the error norm member by member."""
    base = getattr(scipy.integrate, method)
    nx, n = watch.nx, watch.n

    class BatchSolver(base):
        def step(self):
            message = super().step()
            if self.status != "failed":
                watch.after_step(self)
            return message

    if method in _EXPLICIT and per_member_norm:
        if method == "DOP853":
            def _estimate_error_norm(self, K, h, scale):
                err5 = (np.dot(K.T, self.E5) / scale).reshape(nx, n)
                err3 = (np.dot(K.T, self.E3) / scale).reshape(nx, n)
                e5, e3 = np.sum(err5**2, axis=0), np.sum(err3**2, axis=0)
                denom = e5 + 0.01 * e3
                with np.errstate(invalid="ignore", divide="ignore"):
                    norms = np.where(denom > 0, np.abs(h) * e5 / np.sqrt(denom * nx), 0.0)
                return _worst(norms)
        else:
            def _estimate_error_norm(self, K, h, scale):
                error = (np.dot(K.T, self.E) * h / scale).reshape(nx, n)
                return _worst(np.sqrt(np.mean(error**2, axis=0)))
        BatchSolver._estimate_error_norm = _estimate_error_norm
    BatchSolver.__name__ = BatchSolver.__qualname__ = f"Batch{method}"
    return BatchSolver


def _worst(norms):
    """The largest member norm; NaN if any member's is (the step is then rejected)."""
    worst = float(np.max(norms))
    return worst


# -- one integration -------------------------------------------------------------------

@dataclasses.dataclass(frozen=True, eq=False)
class BatchResponse:
    """What one batched integration produced, member by member.

    Attributes
    ----------
    t : ndarray (T,)
        The sample times, ``linspace(0, tf, samples)``.
    q, dq, e, tau : ndarray (N, 2, T)
        Each member's joint angles, rates, tracking error and applied torque
        at every sample; past a member's ``stop_time`` they mean nothing
        (:attr:`kept` says how many samples are its own).
    eps : ndarray (N, 2, T) or None
        The integral of the error, for laws with integral action.
    states : ndarray (N, nx, T)
        Every state of each member, in the diagram's state order (:attr:`state_labels`).
    status, reason : arrays (N,) of str
    stop_time : ndarray (N,)
        When a member diverged or was stopped [s]; inf for a complete run.
    kept : ndarray (N,) of int
        Samples of each member up to its stop (all of them for a complete run).
    nfev : ndarray (N,)
        Right-hand-side calls of the batch while the member ran.
    method, rtol, atol : what SciPy was given.
    wall_time : float
        Seconds of the integration and the outputs.
    response : control.TimeResponseData
        python-control's response of the stacked system.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    e: np.ndarray
    tau: np.ndarray
    eps: np.ndarray | None
    states: np.ndarray
    state_labels: tuple
    status: np.ndarray
    reason: np.ndarray
    stop_time: np.ndarray
    kept: np.ndarray
    nfev: np.ndarray
    method: str
    rtol: float
    atol: float
    wall_time: float
    per_member_law: bool
    response: object = dataclasses.field(repr=False)

    def __len__(self):
        return len(self.status)

    def member(self, i):
        """``{signal: (2, kept) array}`` of member `i`, cut at its stop."""
        keep = int(self.kept[i])
        found = {"t": self.t[:keep], "q": self.q[i, :, :keep], "dq": self.dq[i, :, :keep],
                 "e": self.e[i, :, :keep], "tau": self.tau[i, :, :keep]}
        if self.eps is not None:
            found["eps"] = self.eps[i, :, :keep]
        return found


def _checked(law, points, scenario):
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario must be a Scenario or None, got "
                             f"{type(scenario).__name__}", field="scenario", value=scenario)
    if hasattr(points, "items") or isinstance(points, (str, bytes)) or \
            not hasattr(points, "__iter__"):
        raise ParameterError("a batch takes a list of points, [{'m2': 1.1}, ...], got "
                             f"{type(points).__name__}", field="points", value=points)
    points = list(points)
    if not points:
        raise ParameterError("a batch needs at least one member (an empty list of points)",
                             field="points", value=points, allowed="one point or more")
    for i, point in enumerate(points):
        if not hasattr(point, "keys"):
            raise ParameterError(f"point {i} is not a mapping of parameter names to "
                                 f"numbers: {point!r}", field=f"points[{i}]", value=point)
        if "law" in point:
            raise ParameterError("the members of a batch share one law: give it once, "
                                 f"not in point {i}", field=f"points[{i}].law",
                                 value=point["law"])
    return law, points, scenario


class _NotOnRows(Exception):
    """The law's functions do not take rows of members (raised for `apart="runs"`)."""


def integrate_batch(law, points, scenario=None, *, method=None, rtol=None, atol=None,
                    progress=None, per_member_norm=True, _apart="calls"):
    """Integrate the members of `points` as one run: a :class:`BatchResponse`.

    Parameters
    ----------
    law : str, int or Law
        One law for every member.
    points : sequence of dict
        ``[{"m2": 1.1, "kp": 120.0}, ...]``: the numbers each member changes
        in `scenario` (:data:`MEMBER_NUMBERS` and the law's own parameters),
        every point with the same names.  ``[{}]`` is the scenario itself.
    scenario : Scenario, optional
        What the members share: Lewis Example 3.4-1 by default.
    method : str, optional
        The SciPy method; by default the scenario's, as :data:`BATCH_METHODS`
        maps it.
    rtol, atol : float, optional
        Each member's tolerances (default the scenario's); see
        :func:`member_tolerances` for what SciPy receives.
    progress : callable, optional
        ``progress(t, tf)`` at most ten times a second.
    per_member_norm : bool
        Take an explicit method's error norm member by member (True), or
        over the stack as SciPy does (False: for showing why not).

    Raises
    ------
    ParameterError
        For no points, points with different names, a number out of range,
        a name no member may set (one that changes the diagram or the time
        grid), or a law whose diagram has a block without batched evaluation.
    """
    law, points, scenario = _checked(law, points, scenario)
    members = _Members(law, scenario, points)
    method = BATCH_METHODS[scenario.method] if method is None else method
    if method not in BATCH_METHODS.values():
        raise ParameterError(f"unknown batch method {method!r}"
                             f"{suggest(str(method), sorted(set(BATCH_METHODS.values())))}",
                             field="method", value=method,
                             allowed=", ".join(sorted(set(BATCH_METHODS.values()))))
    rtol = scenario.rtol if rtol is None else rtol
    atol = scenario.atol if atol is None else atol
    started = time.perf_counter()
    trajectories, group = _trajectories(members)
    compiled = compile_system(closed_loop(law, scenario))
    apart = not _takes_rows(law, scenario, points, compiled)
    if apart and _apart == "runs":
        raise _NotOnRows
    plan = _Plan(law, scenario, members, trajectories, group, apart, compiled)
    n, nx = members.n, plan.nx
    timepts = np.linspace(0.0, scenario.tf, scenario.samples)
    X0 = _initial_state(plan, members, scenario)
    state_limit, error_limit = _bounds(members, trajectories, group, timepts)
    report = None if progress is None else (lambda t: progress(t, scenario.tf))
    watch = _Watch(plan, state_limit, error_limit, members.max_steps, report)

    def rhs(t, x, u, params):
        watch.calls += 1
        dX = plan.rhs(t, x.reshape(nx, n))
        if watch.any_frozen:
            dX[:, ~watch.active] = 0.0
        return dX.reshape(-1)

    system = ct.nlsys(rhs, None, inputs=0, states=nx * n, outputs=nx * n,
                      name=f"batch[{law.name}]")
    solver = _solver_class(method, watch, per_member_norm)
    given_rtol, given_atol = member_tolerances(method, rtol, atol, n)
    kwargs = {"rtol": given_rtol, "atol": given_atol}
    if method in ("Radau", "BDF"):
        kwargs["jac_sparsity"] = scipy.sparse.kron(np.ones((nx, nx)), scipy.sparse.eye(n),
                                                   format="csc")
    with np.errstate(all="ignore"):
        try:
            response = ct.input_output_response(
                system, timepts, 0.0, X0.reshape(-1), solve_ivp_method=solver,
                solve_ivp_kwargs=kwargs, ignore_errors=True)
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as err:
            raise SimulationError(f"law {law.name}: the batch failed: "
                                  f"{type(err).__name__}: {err}") from None
        X = np.asarray(response.states).reshape(nx, n, -1)
        t = np.asarray(response.time)
        if len(t) < len(timepts):    # the solver gave up: those still running failed
            failed = watch.active.copy()
            watch.status[failed] = "failed"
            watch.reason[failed] = (f"law {law.name}: the solver ({method}) failed at t = "
                                    f"{t[-1] if len(t) else 0.0:.6g} s: {response.message}")
            watch.stop_time[failed] = t[-1] if len(t) else 0.0
            full = np.full((nx, n, len(timepts)), np.nan)
            full[:, :, :len(t)] = X
            X, t = full, timepts
        watch.nfev[watch.active] = watch.calls
        for t_old, frozen, when, interpolant in watch.patches:
            samples = np.flatnonzero((timepts > t_old) & (timepts <= when.max()))
            if len(samples):
                values = interpolant(timepts[samples]).reshape(nx, n, -1)
                for k, i in enumerate(frozen):
                    mine = samples[timepts[samples] <= when[k]]
                    X[:, i, mine] = values[:, i, np.searchsorted(samples, mine)]
        kept = np.searchsorted(timepts, watch.stop_time, side="right")
        if any(watch.status == "failed"):
            kept[watch.status == "failed"] = np.searchsorted(
                timepts, watch.stop_time[watch.status == "failed"], side="right")
        # Past a blow-up nothing is physical: only the finite samples are kept.
        finite = np.isfinite(X).all(axis=0)                  # (n, T)
        first_bad = np.where(finite.all(axis=1), len(timepts), np.argmin(finite, axis=1))
        kept = np.minimum(kept, first_bad)
        q, dq, e, tau, eps = _signals(plan, timepts, X)
    wall_time = time.perf_counter() - started
    states = np.moveaxis(X, 1, 0)
    return BatchResponse(
        t=timepts, q=q, dq=dq, e=e, tau=tau, eps=eps, states=states,
        state_labels=tuple(plan.state_labels), status=watch.status, reason=watch.reason,
        stop_time=watch.stop_time, kept=kept, nfev=watch.nfev, method=method,
        rtol=given_rtol, atol=given_atol, wall_time=wall_time,
        per_member_law=plan.per_member_law, response=response)


def _initial_state(plan, members, scenario):
    """The stacked initial state: the arm at ``x0``, integrators at zero, a
    law's own states from its ``initial`` (member by member)."""
    X0 = np.zeros((plan.nx, members.n))
    for name, value in zip(("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]"), scenario.x0):
        X0[plan.rows[name]] = value
    law = members.law
    states = _law_states(law)
    if states and getattr(law, "initial", None) is not None:
        from .laws import initial_law_state

        reference = plan.reference
        labels = [f"controller_{label}" for label in law.state_labels]
        rows = [plan.rows[label] for label in labels]
        for i in range(members.n):
            values = reference[0 if len(reference) == 1 else plan.group[i]](0.0)
            q, dq = np.asarray(scenario.x0[:2]), np.asarray(scenario.x0[2:])
            q_d, dq_d, ddq_d = (np.asarray(values[k:k + 2], dtype=float) for k in (0, 2, 4))
            signals = {"q": q, "dq": dq, "q_d": q_d, "dq_d": dq_d, "ddq_d": ddq_d,
                       "e": q_d - q, "de": dq_d - dq, "eps": np.zeros(2)}
            signals = {name: signals[name] for name in law.reads if name in signals}
            found = initial_law_state(law, members.member_model(i), members.member_gains(i),
                                      signals)
            X0[rows, i] = np.concatenate([np.reshape(found[name], -1) for name in states])
    return X0


def _signals(plan, timepts, X):
    """``(q, dq, e, tau, eps)``, each (N, 2, T), from the states at the samples."""
    n, samples = plan.n, len(timepts)
    q, dq, e, tau = (np.empty((n, 2, samples)) for _ in range(4))
    integral = "integrator_eps[0]" in plan.rows
    eps = np.empty((n, 2, samples)) if integral else None
    where = {name: [plan.outputs[f"{name}[{j}]"] for j in range(2)]
             for name in ("q", "dq", "e", "tau") + (("eps",) if integral else ())}
    for k, moment in enumerate(timepts):
        signals = plan.out(float(moment), X[:, :, k])
        for name, found in zip(("q", "dq", "e", "tau", "eps"), (q, dq, e, tau, eps)):
            if name in where:
                found[:, :, k] = signals[where[name]].T
    return q, dq, e, tau, eps


# -- rows --------------------------------------------------------------------------------

def _metric_rows(batch):
    """The columns of :meth:`SimulationResult.metrics`, flattened, per member."""
    n, samples = len(batch), len(batch.t)
    index = np.arange(samples)
    kept = batch.kept[:, None]
    mask = index[None, :] < kept                              # (N, T)
    last_t = batch.t[np.maximum(batch.kept - 1, 0)]
    half = mask & (batch.t[None, :] >= last_t[:, None] / 2)
    abs_e = np.abs(batch.e)
    with np.errstate(all="ignore"):
        masked = np.where(mask[:, None, :], abs_e, -np.inf)
        max_error = masked.max(axis=(1, 2))
        last_half = np.where(half[:, None, :], abs_e, -np.inf).max(axis=(1, 2))
        squares = np.where(mask[:, None, :], batch.e**2, 0.0).sum(axis=(1, 2))
        rms = np.sqrt(squares / (2 * np.maximum(batch.kept, 1)))
        final = abs_e[np.arange(n), :, np.maximum(batch.kept - 1, 0)].max(axis=1)
        peak = np.where(mask[:, None, :], np.abs(batch.tau), -np.inf).max(axis=2)
    rows = []
    for i in range(n):
        if batch.kept[i] == 0:
            rows.append({})
            continue
        rows.append({"max_error": float(max_error[i]), "max_error_last_half": float(last_half[i]),
                     "rms_error": float(rms[i]), "final_error": float(final[i]),
                     "peak_torque1": float(peak[i, 0]), "peak_torque2": float(peak[i, 1])})
    return rows


def _run_chunk(law, scenario, points, options, analyze):
    """The rows of one chunk (in a worker, or here)."""
    started = time.perf_counter()
    try:
        batch = integrate_batch(law, points, scenario, **options, _apart="runs")
    except _NotOnRows:
        # A law whose functions take one member at a time gains nothing from a
        # batch: its members run as a sweep's points do, one run each.
        import uuid

        from .sweeps import run_point

        token = uuid.uuid4().hex
        return [run_point(law, scenario, point, analyze, token) for point in points]
    except SimulationError as err:
        share = (time.perf_counter() - started) / len(points)
        return [{**point, "diverged": False, "status": "failed", "diverged_at": math.nan,
                 "nfev": 0, "wall_time": share, "reason": str(err)} for point in points]
    metrics = _metric_rows(batch)
    share = (time.perf_counter() - started) / len(points)
    rows = []
    for i, point in enumerate(points):
        row = dict(point)
        row.update(metrics[i])
        status = str(batch.status[i])
        if status == STATUS_OK:     # a growing error's envelope: "unstable", as alone
            growing = growth_reason(batch.t, batch.e[i], scenario.trajectory)
            if growing is not None:
                status, batch.reason[i] = "unstable", growing
        diverged = status == STATUS_DIVERGED
        row.update(diverged=diverged, status=status,
                   diverged_at=float(batch.stop_time[i]) if diverged else math.nan,
                   nfev=int(batch.nfev[i]))
        if analyze:
            from .sweeps import _analysis_columns

            row.update(_analysis_columns(law, _Members(law, scenario, [point])
                                         .member_scenario(0)))
        row["wall_time"] = share
        row["reason"] = str(batch.reason[i])
        rows.append(row)
    return rows


# -- workers ----------------------------------------------------------------------------

def _run_shipped_chunk(shipped, scenario, points, options, analyze):
    import cloudpickle

    return _run_chunk(cloudpickle.loads(shipped), scenario, points, options, analyze)


def _workers(backend, n_jobs):
    """``(context, name)``: joblib's configuration for chunks on `backend`, as a
    sweep chooses it (:func:`twolink_ctl.sweeps.backend_for`)."""
    import contextlib

    import joblib

    from .sweeps import backend_for

    name = backend_for(backend, n_jobs)
    if name == "dask":
        try:
            import distributed
            distributed.get_client()
        except (ImportError, ValueError):
            raise ParameterError("backend='dask' needs dask.distributed and a running "
                                 "distributed.Client", field="backend", value="dask") from None
    if name == "fork":
        try:
            from .forked import ForkedBackend
        except ImportError:
            name = "loky"
        else:
            return joblib.parallel_config(backend=ForkedBackend()), name
    if backend is None and name != "loky":
        return contextlib.nullcontext(), name
    return joblib.parallel_config(backend=name), name


def _in_workers(tasks, n_jobs, backend):
    """The rows of each task ``(law, scenario, points, options)``, in order, as they come."""
    import joblib

    context, name = _workers(backend, n_jobs)
    shipped = {}
    with context:
        outputs = joblib.Parallel(n_jobs=n_jobs, return_as="generator")(
            joblib.delayed(_run_shipped_chunk)(
                shipped.setdefault(id(law), shipped_law(law)), scenario, points, options, False)
            for law, scenario, points, options in tasks)
        try:
            yield from outputs
        finally:
            outputs.close()
    _in_workers.name = name


def simulate_batch(law, points, scenario=None, *, chunk=CHUNK, n_jobs=1, backend=None,
                   analyze=False, progress=None, method=None, rtol=None, atol=None):
    """Simulate every member of `points` in batched integrations: a SweepResult.

    Parameters
    ----------
    law : str, int or Law
        One law for all members.
    points : sequence of dict
        The members, ``[{"m1": 1.1, "m2": 0.93}, ...]``, each with the same
        names (:data:`MEMBER_NUMBERS` and the law's own parameters).
    scenario : Scenario, optional
        What the members share (Lewis Example 3.4-1 by default).
    chunk : int
        Members per integration (:data:`CHUNK`).
    n_jobs, backend :
        Where chunks run, as :func:`twolink_ctl.sweep`'s points do: one
        worker (this process) by default; ``backend="dask"`` for the workers
        of a running ``distributed.Client``.
    analyze : bool
        Add the linearised columns of each member.
    progress : callable, optional
        ``progress(done, total)`` in members, after each chunk.
    method, rtol, atol : optional
        The solver and each member's tolerances (:func:`integrate_batch`).

    Returns
    -------
    SweepResult
        One row per point, in order, as :func:`twolink_ctl.sweep` gives them;
        its ``backend`` is ``"batch"`` (or ``"batch+NAME"`` for chunks on workers).

    Examples
    --------
    >>> short = Scenario().replace(tf=1.0, samples=51)
    >>> r = simulate_batch("pid", [{"m2": 0.9}, {"m2": 1.1}], short)
    >>> r.column("status").tolist()
    ['ok', 'ok']
    """
    law, points, scenario = _checked(law, points, scenario)
    members = _Members(law, scenario, points)      # every point checked before any runs
    _check_chunk(chunk)
    options = {"method": method, "rtol": rtol, "atol": atol}
    if analyze:
        # The linearised columns are made in this process, member by member.
        result = run_batches([(law, points, scenario, options)], chunk=chunk, n_jobs=n_jobs,
                             backend=backend, progress=progress)[0]
        from .sweeps import _analysis_columns

        for i, row in enumerate(result.rows):
            reason = row.pop("reason")
            wall = row.pop("wall_time")
            row.update(_analysis_columns(law, members.member_scenario(i)))
            row["wall_time"], row["reason"] = wall, reason
        return dataclasses.replace(result, rows=result.rows)
    return run_batches([(law, points, scenario, options)], chunk=chunk, n_jobs=n_jobs,
                       backend=backend, progress=progress)[0]


def run_batches(batches, *, chunk=CHUNK, n_jobs=1, backend=None, progress=None):
    """Several batches at once: every chunk of every batch on the same workers.

    Parameters
    ----------
    batches : sequence of tuples
        ``(law, points, scenario)`` or ``(law, points, scenario, options)``,
        `options` a dict of :func:`integrate_batch`'s ``method``, ``rtol``,
        ``atol``.  Batches of different diagrams (laws, torque limits) run
        side by side, which a single batch cannot.
    chunk, n_jobs, backend :
        As for :func:`simulate_batch`; the chunks of all batches are one
        list of tasks, so that small batches fill the workers too.
    progress : callable, optional
        ``progress(done, total)`` in members, after each chunk.

    Returns
    -------
    list of SweepResult
        One per batch, in order.
    """
    _check_chunk(chunk)
    tasks, shapes, total = [], [], 0
    for batch in batches:
        law, points, scenario = _checked(*batch[:3])
        options = dict(batch[3]) if len(batch) > 3 else {}
        _Members(law, scenario, points)             # every point checked before any runs
        pieces = [points[start:start + chunk] for start in range(0, len(points), chunk)]
        shapes.append((law, scenario, tuple(points[0]), len(pieces)))
        tasks += [(law, scenario, piece, {"method": None, "rtol": None, "atol": None,
                                          **options}) for piece in pieces]
        total += len(points)
    started = time.perf_counter()
    done, outputs = 0, []
    # One chunk runs here: workers would only add their start.
    if backend in (None, "sequential") and (n_jobs == 1 or len(tasks) == 1):
        used = "batch"
        results = (_run_chunk(law, scenario, piece, options, False)
                   for law, scenario, piece, options in tasks)
        for rows in results:
            outputs.append(rows)
            done += len(rows)
            if progress is not None:
                progress(done, total)
    else:
        outputs_of = _in_workers(tasks, n_jobs, backend)
        for rows in outputs_of:
            outputs.append(rows)
            done += len(rows)
            if progress is not None:
                progress(done, total)
        used = f"batch+{_in_workers.name}"
    elapsed = time.perf_counter() - started
    found, at = [], 0
    for law, scenario, parameters, count in shapes:
        rows = [row for piece in outputs[at:at + count] for row in piece]
        at += count
        found.append(SweepResult(law, scenario, parameters, rows, None, elapsed, used))
    return found


#: Fewer members than this run faster one run each: a batch's call costs
#: some ten times a single run's, which N members share (the benchmark's
#: ensemble table: a batch of 10 took as long as 10 runs).
MINIMUM_MEMBERS = 20


def can_batch(law, parameters, scenario=None, count=None):
    """Whether a sweep of `law` over `parameters` (`count` points) gains from a batch.

    True when there are at least :data:`MINIMUM_MEMBERS` points (if `count`
    is given), every swept name is a number a member may set
    (:data:`MEMBER_NUMBERS`, the law's own parameters) and the law's
    functions take rows of members (tried on two members of `scenario`);
    False for a name that changes the diagram or the time grid, or a law
    written on 2-vectors, whose points are better run one by one.

    Examples
    --------
    >>> can_batch("pid", ("ki", "m2")), can_batch("pid", ("tf",))
    (True, False)
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    if count is not None and count < MINIMUM_MEMBERS:
        return False
    allowed = set(MEMBER_NUMBERS) | set(_law_params(law))
    if not parameters or not set(parameters) <= allowed:
        return False
    def base(name):
        if name in ("kp", "kv", "ki", "backcalc_gain", "max_steps"):
            return float(getattr(scenario, name))
        if name.startswith("model_"):
            return float(getattr(scenario.controller_model, name[len("model_"):]))
        if name in _ARM_SCALARS:
            return float(getattr(scenario.arm, name))
        return float(law.param_values(scenario.law_params)[name])

    def near(name, k):
        value = base(name)
        if name == "max_steps":
            return value
        return value * (1.0 + 0.02 * k) if value else 0.02 * k

    # Three members that differ in what is swept: a law that mixes them
    # (a product over the whole array) shows it.
    points = [{name: near(name, k) for name in parameters} for k in range(3)]
    try:
        return _takes_rows(law, scenario, points)
    except (ParameterError, SimulationError):
        return False


def _check_chunk(chunk):
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ParameterError(f"chunk must be a positive whole number of members, got "
                             f"{chunk!r}", field="chunk", value=chunk)


def sweep_batch(law, grid, scenario=None, n_jobs=1, backend=None, analyze=False,
                progress=None, chunk=CHUNK):
    """:func:`twolink_ctl.sweep`'s arguments, run as a batch: the same SweepResult.

    `grid` is a sweep's (``{name: values}`` or a list of points); the result
    keeps the grid of a product sweep.
    """
    from .sweeps import _checked_grid, sweep_points

    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    # A sweep's checks of the grid, a law's own parameters among them.
    parameters, points = sweep_points(grid, scenario, law)
    result = simulate_batch(law, points, scenario, chunk=chunk, n_jobs=n_jobs,
                            backend=backend, analyze=analyze, progress=progress)
    return dataclasses.replace(
        result, parameters=parameters,
        grid=_checked_grid(grid, law) if hasattr(grid, "items") else None)
