"""One batched integration: the members' tolerances, bounds and freezing.

:func:`integrate_batch` integrates the members of a batch as one
:func:`control.input_output_response` of the rows of their diagram
(:class:`~twolink_ctl.batch_members.RowsDiagram`).  An explicit method's
error norm is taken member by member; an implicit method gets ``1/sqrt(N)``
of the tolerances and a block-diagonal ``jac_sparsity``
(:func:`member_tolerances`); a member that crosses its bounds or budget is
frozen where it crossed (:class:`_Watch`).  :mod:`twolink_ctl.batch` explains
why, and runs chunks of members in workers.
"""

from __future__ import annotations

import dataclasses
import math
import time

import control as ct
import numpy as np
import scipy.integrate
import scipy.sparse

from .batch_members import (Members, RowsDiagram, initial_rows, member_trajectories,
                            sample_signals, takes_rows)
from .compiled import compile_system
from .diagram import closed_loop
from .errors import ParameterError, SimulationError
from .laws import get_law
from .scenario import Scenario
from .simulation import (DIVERGENCE_ERROR_GROWTH, DIVERGENCE_LIMIT, PROGRESS_INTERVAL,
                         STOPPED_REASON)
from .validation import suggest

__all__ = ["integrate_batch", "BatchResponse", "BATCH_METHODS", "member_tolerances"]

#: Methods a batch integrates with, and what a scenario's method becomes.
BATCH_METHODS = {"RK23": "RK23", "RK45": "RK45", "DOP853": "DOP853", "LSODA": "DOP853",
                 "Radau": "Radau", "BDF": "BDF"}
_EXPLICIT = ("RK23", "RK45", "DOP853")

def member_tolerances(method, rtol, atol, members):
    """``(rtol, atol)`` a batch of `members` passes to SciPy for `method`.

    The explicit methods take the member's own (their error norm is taken
    member by member); the implicit ones ``1/sqrt(N)`` of them, which bounds
    every member's RMS norm by the stack's (:mod:`twolink_ctl.batch`).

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


def checked_batch(law, points, scenario):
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


class NotOnRows(Exception):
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
    law, points, scenario = checked_batch(law, points, scenario)
    members = Members(law, scenario, points)
    method = BATCH_METHODS[scenario.method] if method is None else method
    if method not in BATCH_METHODS.values():
        raise ParameterError(f"unknown batch method {method!r}"
                             f"{suggest(str(method), sorted(set(BATCH_METHODS.values())))}",
                             field="method", value=method,
                             allowed=", ".join(sorted(set(BATCH_METHODS.values()))))
    rtol = scenario.rtol if rtol is None else rtol
    atol = scenario.atol if atol is None else atol
    started = time.perf_counter()
    trajectories, group = member_trajectories(members)
    compiled = compile_system(closed_loop(law, scenario))
    apart = not takes_rows(law, scenario, points, compiled)
    if apart and _apart == "runs":
        raise NotOnRows
    plan = RowsDiagram(law, scenario, members, trajectories, group, apart, compiled)
    n, nx = members.n, plan.nx
    timepts = np.linspace(0.0, scenario.tf, scenario.samples)
    X0 = initial_rows(plan, members, scenario)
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
        q, dq, e, tau, eps = sample_signals(plan, timepts, X)
    wall_time = time.perf_counter() - started
    states = np.moveaxis(X, 1, 0)
    return BatchResponse(
        t=timepts, q=q, dq=dq, e=e, tau=tau, eps=eps, states=states,
        state_labels=tuple(plan.state_labels), status=watch.status, reason=watch.reason,
        stop_time=watch.stop_time, kept=kept, nfev=watch.nfev, method=method,
        rtol=given_rtol, atol=given_atol, wall_time=wall_time,
        per_member_law=plan.per_member_law, response=response)


