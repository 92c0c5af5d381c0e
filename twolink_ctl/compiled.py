r"""The block diagram at the cost of its equations: a compiled evaluation.

The blocks stay separate IO systems wired by :func:`control.interconnect`,
the single source of truth.  :func:`compile_system` reads a diagram once
(its blocks, connection map and which blocks have direct feed-through) and
derives an evaluation of the same equations:

* the blocks in a **sorted execution order**, as Simulink sorts a model: a
  block without direct feed-through (the arm, an ``ss`` with ``D = 0``, an
  integrator, a source) gives its outputs from its state first, every
  other block follows the blocks it reads; each is evaluated **once per
  call** (python-control's ``_compute_static_io`` re-evaluates all of them
  until the signals stop changing);
* **linear blocks** (``ss``, ``summing_junction``) folded into rows over
  one vector ``z`` (states, inputs, outputs of the blocks it calls)
  wherever the fold rounds as python-control's own products do: results
  are python-control's to the last bit, so a solver takes the same steps;
* **parameters resolved once per run**, in python-control's order (the
  block's ``params``, the diagram's, the call's), and what a block makes of
  them kept for the run (:func:`once_per_run`);
* the outputs at the sample times in **one vectorised pass** where the
  blocks allow it (``ss`` always; ``nlsys`` declared ``vectorized``).

:func:`control.input_output_response` stays the simulator of record: it
integrates :meth:`CompiledSystem.nlsys`, an ``nlsys`` with the diagram's
states whose right-hand side is the compiled one.

Direct feed-through: an ``ss`` has it where ``D != 0``; an ``nlsys``
without inputs or with ``outfcn=None`` (its output is its state) has none;
a static ``nlsys`` has it.  A block with states and an output function
declares it (:func:`declare_block`, checked once against the output
function with perturbed inputs) or is taken to have it, which orders every
diagram correctly unless it closes a loop.  What cannot be ordered (an
algebraic loop, a loop through a block of unknown feed-through) is left
to python-control's own evaluation, with an
:class:`EvaluationFallbackWarning` that says why.

Examples
--------
>>> import control as ct
>>> plant = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0,
...               inputs="u", outputs="y", name="plant")
>>> gain = ct.nlsys(None, lambda t, x, u, params: -params["k"] * u,
...                 inputs="e", outputs="u", params={"k": 2.0}, name="gain")
>>> error = ct.summing_junction(["r", "-y"], "e", name="error")
>>> loop = ct.interconnect([plant, gain, error], inplist="r", outlist="y")
>>> compiled = compile_system(loop)
>>> compiled.order
('plant', 'error', 'gain')
>>> compiled.dynamics(0.0, [1.0, 0.0], [0.0]).tolist()
[0.0, 2.0]
>>> compiled.dynamics(0.0, [1.0, 0.0], [0.0], params={"k": 3.0}).tolist()
[0.0, 3.0]
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control as ct
import numpy as np

from .declarations import (TRAITS_ATTRIBUTE, BlockTraits, CallCounter,
                           EvaluationFallbackWarning, RunParams, declare_block,
                           once_per_run)

__all__ = ["compile_system", "CompiledSystem", "declare_block", "BlockTraits",
           "CallCounter", "EvaluationFallbackWarning", "RunParams", "once_per_run"]


def compile_system(system):
    """Derive the fast evaluation of `system` (see the module docstring).

    Parameters
    ----------
    system : control.InterconnectedSystem
        Any diagram of ``nlsys``, ``ss`` and ``summing_junction`` blocks
        (nested diagrams are blocks of their own).

    Returns
    -------
    CompiledSystem
        Compiled as the diagram is now (compile again after changing its
        connections).  Where it cannot be ordered, an
        :class:`EvaluationFallbackWarning` says why and the result
        evaluates through python-control.

    Raises
    ------
    TypeError
        If `system` is not a :class:`control.InterconnectedSystem`.
    """
    if not isinstance(system, ct.InterconnectedSystem):
        raise TypeError(f"compile_system needs a control.InterconnectedSystem, "
                        f"got {type(system).__name__}")
    compiled = CompiledSystem(system)
    for note in compiled.notes:
        warnings.warn(note, EvaluationFallbackWarning, stacklevel=2)
    return compiled


# -- What each block is, and their order ----------------------------------------

@dataclass(frozen=True)
class _Block:
    name: str
    system: object
    states: slice           # in the diagram's states
    inputs: slice           # in the stacked inputs of all blocks
    outputs: slice          # in the stacked outputs of all blocks
    kind: str               # "linear" (ss), "state-output" (outfcn None), "nonlinear"
    feedthrough: object     # True, False, or None: cannot tell (ordered as True)
    vectorized: bool


def _blocks(system, notes):
    found, x, u, y = [], 0, 0, 0
    names = {index: name for name, index in system.syslist_index.items()}
    for index, sub in enumerate(system.syslist):
        traits = _traits(sub, {**sub.params, **system.params}, notes)
        found.append(_Block(names[index], sub, slice(x, x + sub.nstates),
                            slice(u, u + sub.ninputs), slice(y, y + sub.noutputs), *traits))
        x, u, y = x + sub.nstates, u + sub.ninputs, y + sub.noutputs
    return found


def _traits(sub, params, notes):
    """``(kind, feedthrough, vectorized)`` of one block."""
    if isinstance(sub, ct.StateSpace):      # ss, summing_junction, linear diagrams
        return "linear", bool(np.any(sub.D != 0)), True
    if sub.outfcn is None:                  # python-control's "the output is the state"
        return "state-output", False, True
    declared = getattr(sub, TRAITS_ATTRIBUTE, None)
    vectorized = bool(declared and declared.vectorized)
    if sub.ninputs == 0:
        return "nonlinear", False, vectorized
    if declared is not None and not declared.feedthrough:
        if not _output_moves_with_input(sub, params):
            return "nonlinear", False, vectorized
        notes.append(f"block {sub.name!r} is declared without direct feed-through, but its "
                     "output changes with its input: treated as feed-through")
        return "nonlinear", True, vectorized
    known = declared is not None or sub.nstates == 0 or _output_moves_with_input(sub, params)
    return "nonlinear", True if known else None, vectorized


def _output_moves_with_input(sub, params):
    """True if the output function is seen to change when only the input does.

    An output that moves proves feed-through; one that does not proves
    nothing (it may move elsewhere).  A probe that raises counts as not moving.
    """
    x, u = np.linspace(0.1, 0.7, sub.nstates), np.linspace(-0.6, 0.9, sub.ninputs)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            for t, state in ((0.0, 0 * x), (0.3, x)):
                before = np.asarray(sub.outfcn(t, state, 0 * u, params), float)
                if not np.array_equal(before, np.asarray(sub.outfcn(t, state, u, params), float),
                                      equal_nan=True):
                    return True
    except Exception:   # noqa: BLE001 -- any failure means "cannot tell"
        return False
    return False


def _sorted_order(blocks, connect_map):
    """``(block indices in execution order, None)``, or ``(None, a cycle)``.

    Block ``b`` comes after ``c`` when ``b`` has (or may have) direct
    feed-through and reads an output of ``c`` on an input its outputs
    depend on.  Ties keep the order of ``syslist``.
    """
    after = {b: set() for b in range(len(blocks))}
    for b, block in enumerate(blocks):
        if block.feedthrough is False:
            continue
        rows = connect_map[block.inputs]
        if block.kind == "linear":      # only the inputs that reach an output
            rows = rows[np.any(block.system.D != 0, axis=0)]
        after[b] = {c for c, source in enumerate(blocks) if np.any(rows[:, source.outputs])}
    order = []
    while len(order) < len(blocks):
        ready = [b for b in after if b not in order and after[b] <= set(order)]
        if not ready:
            left = {b: after[b] - set(order) for b in after if b not in order}
            node, path = next(iter(left)), []
            while node not in path:
                path.append(node)
                node = min(left[node])
            return None, path[path.index(node):] + [node]
        order.append(ready[0])
    return order, None


def _fallback_reason(system, blocks, cycle):
    names = " -> ".join(blocks[b].name for b in reversed(cycle))
    unknown = [blocks[b].name for b in cycle[:-1] if blocks[b].feedthrough is None]
    if unknown:
        return (f"{system.name}: cannot tell whether block {unknown[0]!r} has direct "
                f"feed-through, and the diagram closes a loop through it ({names}); "
                "declare it with twolink_ctl.compiled.declare_block")
    return f"{system.name}: algebraic loop {names}"


# -- The evaluation ---------------------------------------------------------------

@dataclass(frozen=True)
class _Step:
    """One call of a block: where its inputs come from, where its result goes."""

    block: _Block
    reads: np.ndarray       # its inputs as rows over z
    writes: slice           # into z (outputs) or into dx/dt (updates)
    gather: object          # z -> its inputs, without allocating


@dataclass(frozen=True)
class _Run:
    """The steps of one run, each with its block's function and parameters."""

    params: object
    rhs_steps: list
    update_steps: list
    output_steps: list


class CompiledSystem:
    """The compiled evaluation of one diagram (made by :func:`compile_system`).

    Attributes: ``system`` (the diagram, unchanged), ``order`` (block names
    in execution order, empty when it cannot be ordered), ``fallback_reason``
    (why python-control evaluates it, or None), ``notes`` (what
    :func:`compile_system` warned about).  As a python-control system holds
    its current parameters, a compiled system holds its work vector: one
    run at a time (a thread each).
    """

    def __init__(self, system):
        self.system, self.notes, self._run = system, [], None
        blocks = _blocks(system, self.notes)
        order, cycle = _sorted_order(blocks, system.connect_map)
        self.fallback_reason = _fallback_reason(system, blocks, cycle) if cycle else \
            None if system.isctime() else f"{system.name}: a discrete-time diagram"
        if self.fallback_reason is not None:
            self.order = ()
            self.notes.append(f"{self.fallback_reason}: evaluated by python-control")
            return
        self.order = tuple(blocks[b].name for b in order)
        self._compose([blocks[b] for b in order])

    def _compose(self, ordered):
        """Every signal as a row over z, found once (see _Signal)."""
        system = self.system
        cm, im = system.connect_map, system.input_map
        nx, nu = self._nx, self._nu = system.nstates, system.ninputs
        outs, called = [None] * cm.shape[1], []
        slots = iter(range(nx + nu, nx + nu + cm.shape[1]))

        def feeding(i):
            return _combine([(cm[i, j], outs[j]) for j in np.flatnonzero(cm[i])]
                            + [(im[i, k], _pick(nx + k)) for k in np.flatnonzero(im[i])])

        for block in ordered:
            sub = block.system
            if block.kind == "state-output":
                outs[block.outputs] = [_pick(k) for k in range(nx)[block.states][:sub.noutputs]]
                continue
            if block.kind == "linear":  # its D reads only blocks ordered before it
                read = {l: feeding(block.inputs.start + l)
                        for l in np.flatnonzero(np.any(sub.D != 0, axis=0))}
                rows = [_linear_row(sub.C[i], block.states, sub.D[i], read)
                        for i in range(sub.noutputs)]
                if all(row.kind != "X" for row in rows):
                    outs[block.outputs] = rows
                    continue
            called.append(block)        # its own function computes its outputs
            outs[block.outputs] = [_pick(next(slots)) for _ in range(sub.noutputs)]
        ins = [feeding(i) for i in range(cm.shape[0])]
        nz = 1 + max([nx + nu - 1] + [c for b in called for row in outs[b.outputs]
                                      for c in row.terms])

        def dense(signals):
            rows = np.zeros((len(signals), nz))
            for i, signal in enumerate(signals):
                for column, gain in signal.terms.items():
                    rows[i, column] = gain
            return rows

        self._z, derivatives, self._update_steps = np.zeros(nz), [], []
        for block in (b for b in ordered if b.system.nstates):
            sub, reads = block.system, dense(ins[block.inputs])
            if block.kind == "linear":
                read = dict(enumerate(ins[block.inputs]))
                rows = [_linear_row(sub.A[i], block.states, sub.B[i], read)
                        for i in range(sub.nstates)]
                if all(row.kind != "X" for row in rows):
                    derivatives.append((np.arange(nx)[block.states], dense(rows)))
                    continue
            self._update_steps.append(_Step(block, reads, block.states, _gather(reads)))
        self._outputs_rows = dense([_combine(
            [(gain, (outs + ins)[j]) for j, gain in zip(np.flatnonzero(row), row[row != 0])])
            for row in system.output_map])
        steps = []
        for block in (b for b in called if b.system.noutputs):
            reads, first = dense(ins[block.inputs]), next(iter(outs[block.outputs][0].terms))
            steps.append(_Step(block, reads, slice(first, first + block.system.noutputs),
                               _gather(reads) if block.feedthrough is not False
                               else _zeros(block.system.ninputs)))
        needs = [rows for _, rows in derivatives] + [step.reads for step in self._update_steps]
        self._rhs_steps = _needed(steps, needs, nz)
        self._output_steps = _needed(steps, [self._outputs_rows], nz)
        self._linear_rows = np.vstack([rows for _, rows in derivatives] or [np.zeros((0, nz))])
        self._linear_states = _as_slice(np.concatenate(
            [states for states, _ in derivatives] or [np.zeros(0, int)]))

    def _bind(self, params):
        """The steps of a run, each block's parameters resolved as python-control
        resolves them: the block's own, then the diagram's, then `params`."""
        shared, resolved = {**self.system.params, **(params or {})}, {}

        def bound(steps, function):
            return [(step.writes, getattr(step.block.system, function), step.block.states,
                     step.gather, resolved.setdefault(
                         step.block.name, RunParams({**step.block.system.params, **shared})))
                    for step in steps]

        return _Run(params, bound(self._rhs_steps, "outfcn"),
                    bound(self._update_steps, "updfcn"), bound(self._output_steps, "outfcn"))

    def _run_for(self, params):
        # python-control hands a new dict to every run (_update_params copies),
        # so the same object means the same run.
        run = self._run
        if run is None or run.params is not params:
            run = self._run = self._bind(params)
        return run

    # The hot path.
    def _start(self, x, u):
        """z with this call's states and inputs, the blocks' entries zero.

        Zero, not the last call's values: a row meets every entry of z, most
        with gain 0, and 0 * inf (from a trial step gone wild) is NaN.
        """
        z, nx, nu = self._z, self._nx, self._nu
        z[:nx] = x
        if nu:
            z[nx:nx + nu] = u
        z[nx + nu:] = 0.0
        return z

    def _rhs(self, t, x, u, run):
        z = self._start(x, u)
        for writes, outfcn, states, gather, params in run.rhs_steps:
            z[writes] = outfcn(t, x[states], gather(z), params)
        xdot = np.empty(self._nx)
        for writes, updfcn, states, gather, params in run.update_steps:
            xdot[writes] = updfcn(t, x[states], gather(z), params)
        if len(self._linear_rows):
            xdot[self._linear_states] = self._linear_rows @ z
        return xdot

    def _out(self, t, x, u, run):
        z = self._start(x, u)
        for writes, outfcn, states, gather, params in run.output_steps:
            z[writes] = outfcn(t, x[states], gather(z), params)
        return self._outputs_rows @ z

    def _outputs(self, t, x, u, run):
        """All samples at once: ``t`` (N,), ``x`` (nstates, N), ``u`` (ninputs, N)."""
        nx, nu = self._nx, self._nu
        z = np.zeros((len(self._z), len(t)))
        z[:nx], z[nx:nx + nu] = x, u
        for (writes, outfcn, states, _, params), step in zip(run.output_steps,
                                                             self._output_steps):
            block = step.block
            inputs = step.reads @ z if block.feedthrough is not False else \
                np.zeros((block.system.ninputs, len(t)))
            z[writes] = _evaluate_samples(block, outfcn, t, x[states], inputs, params)
        return self._outputs_rows @ z

    # The public evaluation.
    def dynamics(self, t, x, u=None, params=None):
        """``dx/dt`` as ``system.dynamics(t, x, u, params)`` computes it (u = 0 if omitted)."""
        if self.fallback_reason is not None:
            return self.system.dynamics(t, *self._vectors(x, u), params)
        return self._rhs(t, *self._vectors(x, u), self._bind(params))

    def output(self, t, x, u=None, params=None):
        """The outputs as ``system.output(t, x, u, params)`` computes them."""
        if self.fallback_reason is not None:
            return self.system.output(t, *self._vectors(x, u), params)
        return self._out(t, *self._vectors(x, u), self._bind(params))

    def _vectors(self, x, u):
        u = np.zeros(self.system.ninputs) if u is None else u
        return np.asarray(x, dtype=float).reshape(-1), np.asarray(u, dtype=float).reshape(-1)

    def outputs(self, t, x, u=None, params=None):
        """The outputs at many samples: `t` (N,), `x` (nstates, N), `u` (ninputs, N).

        Returns shape ``(noutputs, N)``, the blocks that allow it evaluated
        for all samples in one call.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.asarray(x, dtype=float).reshape(self.system.nstates, len(t))
        u = np.zeros((self.system.ninputs, len(t))) if u is None else \
            np.asarray(u, dtype=float).reshape(self.system.ninputs, len(t))
        if self.fallback_reason is not None:
            return np.array([self.system.output(t[k], x[:, k], u[:, k], params)
                             for k in range(len(t))]).reshape(len(t), -1).T
        return self._outputs(t, x, u, self._bind(params))

    def nlsys(self, rhs_counter=None):
        """The diagram as one ``nlsys`` whose evaluation is the compiled one.

        For :func:`control.input_output_response`, :func:`control.linearize`,
        :func:`control.find_operating_point`, or its own ``dynamics(t, x, u,
        params)`` and ``output(...)``: the diagram's states, inputs, outputs
        and name, its parameters taken as the diagram takes them, each new
        ``params`` dict resolved once (python-control makes one per run).
        `rhs_counter`, a :class:`CallCounter`, counts the right-hand side calls.
        """
        return self._nlsys(rhs_counter, states_out=False)

    def _nlsys(self, rhs_counter, states_out):
        system = self.system
        if self.fallback_reason is not None:
            update, output, states_out = system.updfcn, system.outfcn, False
        else:
            def update(t, x, u, params):
                run = self._run
                if run is None or run.params is not params:
                    run = self._run_for(params)
                return self._rhs(t, x, u, run)

            def output(t, x, u, params):
                return self._out(t, x, u, self._run_for(params))
        if rhs_counter is not None:
            update = rhs_counter.wrap(update)
        return ct.nlsys(update, None if states_out else output,
                        inputs=system.input_labels, states=system.state_labels,
                        outputs=system.state_labels if states_out else system.output_labels,
                        name=system.name, dt=system.dt)

    def input_output_response(self, timepts, inputs=0.0, initial_state=0.0,
                              params=None, *, rhs_counter=None, **kwargs):
        """:func:`control.input_output_response` of the diagram, compiled.

        python-control integrates :meth:`nlsys`; the outputs at the sample
        times come afterwards, in one pass.  Arguments are python-control's,
        plus `rhs_counter` (a :class:`CallCounter`).

        Returns
        -------
        control.TimeResponseData
            As python-control returns it for the diagram (its labels, its name).
        """
        system = self.system
        # With states, the integrated system's outputs are its states (no
        # output evaluation per sample); the diagram's come after, at once.
        states_out = system.nstates > 0
        raw = ct.input_output_response(self._nlsys(rhs_counter, states_out), timepts,
                                       inputs, initial_state, params, **kwargs)
        if self.fallback_reason is not None or not states_out:
            return raw
        return ct.TimeResponseData(
            raw.t, self._outputs(raw.t, raw.x, raw.u, self._bind(params)), raw.x, raw.u,
            params=raw.params, issiso=system.issiso(), output_labels=system.output_labels,
            input_labels=system.input_labels, state_labels=system.state_labels,
            sysname=system.name, title="Input/output response for " + system.name,
            transpose=raw.transpose, return_x=raw.return_x, squeeze=raw.squeeze,
            success=raw.success, message=raw.message)


def _evaluate_samples(block, outfcn, t, x, u, params):
    """A block's outputs at every sample: in one call where it allows it."""
    p = block.system.noutputs
    if block.vectorized:
        try:
            y = np.asarray(outfcn(t, x, u, params), dtype=float)
            if y.shape == (p, len(t)):
                return y
        except (ValueError, TypeError, IndexError):
            pass
        warnings.warn(f"block {block.name!r} is declared vectorized, but its output "
                      "function does not take many samples at once: evaluated one by one",
                      EvaluationFallbackWarning, stacklevel=2)
    y = np.empty((p, len(t)))
    for k in range(len(t)):
        y[:, k] = np.reshape(outfcn(t[k], x[:, k], u[:, k], params), -1)
    return y


def _needed(steps, rows_list, nz):
    """The steps whose outputs `rows_list` read, directly or through others."""
    read = np.zeros(nz, bool)
    for rows in rows_list:
        read |= np.any(rows != 0, axis=0)
    kept = []
    for step in reversed(steps):
        if np.any(read[step.writes]):
            kept.append(step)
            if step.block.feedthrough is not False:
                read |= np.any(step.reads != 0, axis=0)
    return kept[::-1]


def _gather(rows):
    """z -> ``rows @ z`` without allocating: a view where the rows pick z[a:b]."""
    m = rows.shape[0]
    if m == 0:
        return _zeros(0)
    first = int(np.argmax(rows[0] != 0))
    if first + m <= rows.shape[1] and np.count_nonzero(rows) == m \
            and np.array_equal(rows[:, first:first + m], np.eye(m)):
        where = slice(first, first + m)
        return lambda z: z[where]
    buffer, rows = np.empty(m), np.ascontiguousarray(rows)
    return lambda z: np.dot(rows, z, out=buffer)


def _zeros(m):
    zeros = np.zeros(m)
    return lambda z: zeros


def _as_slice(indices):
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


# -- Linear combinations that keep python-control's bits ---------------------------
#
# A signal of a linear block is folded into a row over z only where the
# row's product with z rounds as python-control's own arithmetic does (its
# C x + D u and connect_map @ y): a single term c z (one rounding, wherever
# the zeros fall) or two terms +-a +-b (one rounding in any order).  Other
# signals ("X") are computed by calling the block's own functions, which
# give the same bits.  Only a connection that itself sums three or more
# signals, or two with gains other than +-1, is folded regardless (and may
# differ from python-control in the last bit).

@dataclass(frozen=True)
class _Signal:
    terms: dict         # z index -> gain
    kind: str           # "Z" zero, "S" one term, "U2" two terms of gain +-1, "X" other


def _pick(column):
    return _Signal({column: 1.0}, "S")


def _unit(signal):
    return signal.kind == "S" and abs(next(iter(signal.terms.values()))) == 1.0


def _combine(parts):
    """The signal sum(gain * signal) over (gain, signal) in `parts`."""
    parts = [(float(gain), signal) for gain, signal in parts
             if gain != 0 and signal.kind != "Z"]
    terms = {}
    for gain, signal in parts:
        for column, coefficient in signal.terms.items():
            terms[column] = terms.get(column, 0.0) + gain * coefficient
    terms = {column: gain for column, gain in terms.items() if gain != 0}
    if not parts:
        kind = "Z"
    elif len(parts) == 1:       # g (c z) = (g c) z exactly when g or c is +-1
        gain, signal = parts[0]
        kind = signal.kind if abs(gain) == 1.0 or _unit(signal) else "X"
    elif len(parts) == 2 and all(abs(gain) == 1.0 and _unit(signal) for gain, signal in parts):
        kind = ("Z", "S", "U2")[len(terms)]
    else:
        kind = "X"
    return _Signal(terms, kind)


def _linear_row(state_gains, states, input_gains, inputs):
    """One row of an ss block: ``state_gains @ x + input_gains @ u``."""
    return _combine([(g, _pick(states.start + k)) for k, g in enumerate(state_gains) if g]
                    + [(g, inputs[l]) for l, g in enumerate(input_gains) if g])
