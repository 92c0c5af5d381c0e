"""A batch's members as rows, and the diagram evaluated on them.

:class:`Members` holds the numbers each member of a batch changes (gains,
the real arm's and the controller's arm, a law's own parameters) as floats
shared by all or arrays of shape ``(N,)``, checked as a scenario checks
them; :class:`RowsDiagram` is the compiled diagram
(:meth:`~twolink_ctl.compiled.CompiledSystem.rows_evaluation`) with each
block's function on those rows.  A law of one's own is tried on rows
first (:func:`takes_rows`); one that does not take them is called member
by member.  :mod:`twolink_ctl.batch` says what a batch is for.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import control as ct
import numpy as np

from .compiled import compile_system
from .compiled_source import stacked_rows
from .diagram import closed_loop
from .dynamics import ARM_RANGES, ArmParams, arm_constants, forward_dynamics_entries
from .errors import ParameterError
from .laws import Gains, written_on_entries
from .scenario import GAIN_RANGES, Scenario
from .trajectories import reference_entries
from .validation import finite_number, suggest

__all__ = ["Members", "RowsDiagram", "MEMBER_NUMBERS", "takes_rows"]

ARM_SCALARS = ("m1", "m2", "a1", "a2", "g", "payload")

#: Numbers a point may give each member: the gains, the real arm's and the
#: controller's scalar arm numbers, the back-calculation gain, the budget,
#: and (by name) a law's own parameters.
MEMBER_NUMBERS = (("kp", "kv", "ki") + ARM_SCALARS + tuple("model_" + n for n in ARM_SCALARS)
                  + ("backcalc_gain", "max_steps"))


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


def law_params(law):
    return dict(getattr(law, "params", None) or {})


def law_states(law):
    return dict(getattr(law, "states", None) or {})


class Members:
    """The members of one batch: their numbers as rows, checked."""

    def __init__(self, law, scenario, points):
        self.law, self.scenario, self.n = law, scenario, len(points)
        own = law_params(law)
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
        real = {name: self.value(name, getattr(arm, name)) for name in ARM_SCALARS}
        believed = {}
        for name in ARM_SCALARS:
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
        own = law_params(law)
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
        own = {name: point.pop(name) for name in list(point) if name in law_params(self.law)}
        if own:
            point["law_params"] = {**self.scenario.law_params, **own}
        return self.scenario.replace(**point)

    def member_model(self, i):
        return ArmParams(**{name: _entry(getattr(self.model, name), i)
                            for name in ARM_SCALARS},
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

class RowsDiagram:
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
        self.trajectories = trajectories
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
        not take rows (:func:`takes_rows`)."""
        law, members, n = self.law, self.members, self.n
        states = law_states(law)
        cuts = np.cumsum([0] + list(states.values()))
        parts = {state: slice(cuts[i], cuts[i + 1]) for i, state in enumerate(states)}
        reads = list(enumerate(law.reads))

        if written_on_entries(law) and not self.per_member_law:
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


def takes_rows(law, scenario, points, compiled=None):
    """Whether `law`'s functions take rows of members.

    Tried before a run on three members made of the first points, all at
    once against member by member, at their start and at two states near
    it that differ member by member (a law that mixes members, as a norm
    over the whole array does, can agree where they are equal).  A law that
    does not (a matrix product on 2-vectors) is called member by member,
    correct at a member's cost.
    """
    if written_on_entries(law):
        return True
    probe = [points[i % len(points)] for i in range(3)]
    members = Members(law, scenario, probe)
    trajectories, group = member_trajectories(members)
    compiled = compile_system(closed_loop(law, scenario)) if compiled is None else compiled
    rows, each = (RowsDiagram(law, scenario, members, trajectories, group, apart, compiled)
                  for apart in (False, True))
    X0 = initial_rows(each, members, scenario)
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
    """The six reference values: floats for one reference, else rows by
    member; for an array of times (samples by rows, ``(T, N)``), columns."""
    if np.ndim(t):
        found = np.array([np.concatenate(trajectory.desired(t))
                          for trajectory in plan.trajectories])      # (G, 6, T)
        found = found[0][:, :, None] if len(found) == 1 else \
            np.moveaxis(found[plan.group], 0, -1)                   # (6, T, N)
        return tuple(found)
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
    for name, count in law_states(law).items():
        value = np.asarray(derivative[name], dtype=float)
        parts.append(np.broadcast_to(value, (count, n)) if value.ndim else
                     np.full((count, n), float(value)))
    return np.concatenate(parts)


def _linear_rows(sub, kind, n):
    """An ``ss`` block on rows where its rows are not folded into the signals."""
    state_gains, input_gains = (sub.C, sub.D) if kind == "output" else (sub.A, sub.B)
    gains = np.hstack([np.asarray(state_gains, dtype=float),
                       np.asarray(input_gains, dtype=float)])
    def rows(t, x, u, params):
        values = tuple(x) + tuple(u)
        shape = np.broadcast_shapes((n,), *(np.shape(value) for value in values))
        return np.tensordot(gains, stacked_rows(values, shape), axes=1)
    return rows


def _nonlinear_rows(sub, n):
    """An ``nlsys`` written on NumPy arrays (the anti-windup integrators):
    its own update on rows."""
    return lambda t, x, u, params: sub.updfcn(t, stacked_rows(x, n), stacked_rows(u, n),
                                              params)


def member_trajectories(members):
    """``(trajectories, group)``: the distinct references and each member's."""
    scenario = members.scenario
    trajectory = scenario.trajectory
    varied = [name for name in ("a1", "a2") if name in members.values]
    if not hasattr(trajectory, "for_arm") or not varied:
        return [trajectory], np.zeros(members.n, dtype=int)
    keys = np.stack([members.member_arm_values[name] for name in ARM_SCALARS], axis=1)
    unique, group = np.unique(keys, axis=0, return_inverse=True)
    trajectories = [scenario.replace(**dict(zip(ARM_SCALARS, map(float, key)))).trajectory
                    for key in unique]
    return trajectories, np.asarray(group).reshape(-1)



def initial_rows(plan, members, scenario):
    """The stacked initial state: the arm at ``x0``, integrators at zero, a
    law's own states from its ``initial`` (member by member)."""
    X0 = np.zeros((plan.nx, members.n))
    for name, value in zip(("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]"), scenario.x0):
        X0[plan.rows[name]] = value
    law = members.law
    states = law_states(law)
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


#: Samples evaluated at once for a built-in law's outputs (rows of shape
#: ``(SAMPLE_BLOCK, N)``): large enough to spread NumPy's cost per call, small
#: enough that a block's arrays stay some megabytes.
SAMPLE_BLOCK = 50


def sample_signals(plan, timepts, X):
    """``(q, dq, e, tau, eps)``, each (N, 2, T), from the states at the samples."""
    by_sample = np.moveaxis(X, 2, 1)                    # (nx, T, N)
    outputs = np.empty((len(plan.outputs), len(timepts), plan.n))
    if written_on_entries(plan.law) and not plan.per_member_law:
        # The built-in laws take rows of any shape: a block of samples at once.
        for start in range(0, len(timepts), SAMPLE_BLOCK):
            part = slice(start, start + SAMPLE_BLOCK)
            outputs[:, part] = plan.out(timepts[part], by_sample[:, part])
    else:
        for k, moment in enumerate(timepts):
            outputs[:, k] = plan.out(float(moment), X[:, :, k])
    names = ("q", "dq", "e", "tau") + (("eps",) if "integrator_eps[0]" in plan.rows else ())
    found = {name: np.ascontiguousarray(np.transpose(
        outputs[[plan.outputs[f"{name}[{j}]"] for j in range(2)]], (2, 0, 1)))
        for name in names}
    return found["q"], found["dq"], found["e"], found["tau"], found.get("eps")
