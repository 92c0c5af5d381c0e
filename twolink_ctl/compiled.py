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
* **linear blocks** (``ss``, ``summing_junction``) folded into the
  signals they feed, wherever the fold rounds as python-control's own
  products do: results are python-control's to the last bit, so a solver
  takes the same steps;
* **one Python function** for the whole right-hand side, written from the
  sorted blocks (:mod:`twolink_ctl.compiled_source`; read it as
  :attr:`CompiledSystem.source`), in which values travel as floats and a
  block declared with functions on floats (``output_entries``,
  ``update_entries`` of :func:`declare_block`) is called on them: the
  package's blocks are, so a call costs what the equations cost;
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

from .compiled_source import (Call, array_call, combine, compile_function, expression,
                              linear_row, pick, write_function)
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
    signals: list           # its inputs as signals (for the written function)


@dataclass(frozen=True)
class _Run:
    """One run: the written functions' arguments, each block's parameters resolved."""

    params: object
    rhs_arguments: tuple
    out_arguments: tuple
    output_params: tuple    # of each output step, for the samples pass


class CompiledSystem:
    """The compiled evaluation of one diagram (made by :func:`compile_system`).

    Attributes: ``system`` (the diagram, unchanged), ``order`` (block names
    in execution order, empty when it cannot be ordered), ``source`` (the
    right-hand side and the outputs written as Python functions, for
    reading; empty when it cannot be ordered), ``fallback_reason`` (why
    python-control evaluates it, or None), ``notes`` (what
    :func:`compile_system` warned about).  A compiled system keeps the
    parameters of its last run: one run at a time (a thread each).
    """

    def __init__(self, system):
        self.system, self.notes, self._run, self.source = system, [], None, ""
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
        """Every signal as a combination of the values z, found once (see
        :mod:`twolink_ctl.compiled_source`), then the functions written."""
        system = self.system
        cm, im = system.connect_map, system.input_map
        nx, nu = self._nx, self._nu = system.nstates, system.ninputs
        outs, called = [None] * cm.shape[1], []
        slots = iter(range(nx + nu, nx + nu + cm.shape[1]))

        def feeding(i):
            return combine([(cm[i, j], outs[j]) for j in np.flatnonzero(cm[i])]
                           + [(im[i, k], pick(nx + k)) for k in np.flatnonzero(im[i])])

        for block in ordered:
            sub = block.system
            if block.kind == "state-output":
                outs[block.outputs] = [pick(k) for k in range(nx)[block.states][:sub.noutputs]]
                continue
            if block.kind == "linear":  # its D reads only blocks ordered before it
                read = {l: feeding(block.inputs.start + l)
                        for l in np.flatnonzero(np.any(sub.D != 0, axis=0))}
                rows = [linear_row(sub.C[i], block.states, sub.D[i], read)
                        for i in range(sub.noutputs)]
                if all(row.kind != "X" for row in rows):
                    outs[block.outputs] = rows
                    continue
            called.append(block)        # its own function computes its outputs
            outs[block.outputs] = [pick(next(slots)) for _ in range(sub.noutputs)]
        ins = [feeding(i) for i in range(cm.shape[0])]
        nz = 1 + max([nx + nu - 1] + [c for b in called for row in outs[b.outputs]
                                      for c in row.terms])

        def dense(signals):
            rows = np.zeros((len(signals), nz))
            for i, signal in enumerate(signals):
                for column, gain in signal.terms.items():
                    rows[i, column] = gain
            return rows

        derivatives, update_steps = [None] * nx, []
        for block in (b for b in ordered if b.system.nstates):
            sub, signals = block.system, ins[block.inputs]
            if block.kind == "linear":
                read = dict(enumerate(signals))
                rows = [linear_row(sub.A[i], block.states, sub.B[i], read)
                        for i in range(sub.nstates)]
                if all(row.kind != "X" for row in rows):
                    derivatives[block.states] = rows
                    continue
            update_steps.append(_Step(block, dense(signals), block.states, signals))
        outputs = [combine([(gain, (outs + ins)[j])
                            for j, gain in zip(np.flatnonzero(row), row[row != 0])])
                   for row in system.output_map]
        self._outputs_rows = dense(outputs)
        steps = []
        for block in (b for b in called if b.system.noutputs):
            signals, first = ins[block.inputs], next(iter(outs[block.outputs][0].terms))
            steps.append(_Step(block, dense(signals),
                               slice(first, first + block.system.noutputs), signals))
        needs = [dense([row for row in derivatives if row is not None])] + \
            [step.reads for step in update_steps]
        self._rhs_steps = _needed(steps, needs, nz)
        self._update_steps = update_steps
        self._output_steps = _needed(steps, [self._outputs_rows], nz)
        self._write(derivatives, outputs)

    def _write(self, derivatives, outputs):
        """The right-hand side and the outputs as two Python functions."""
        def calls(steps, kind):
            return [Call(kind, step.block.name, step.writes.start, step.block.system.noutputs
                         if kind == "call" else step.block.system.nstates, step.block.states,
                         step.signals if step.block.feedthrough is not False or kind == "update"
                         else None, step.block.system.ninputs) for step in steps]

        rhs_calls = calls(self._rhs_steps, "call") + calls(self._update_steps, "update")
        results = [f"d{k}" if row is None else expression(row)
                   for k, row in enumerate(derivatives)]
        out_calls, out_results = calls(self._output_steps, "call"), \
            [expression(signal) for signal in outputs]

        def source(rows):
            return (write_function("rhs", self._nx, self._nu, rhs_calls, results, rows)
                    + "\n" + write_function("out", self._nx, self._nu, out_calls,
                                             out_results, rows))
        self.source, self._rows_source = source(False), source(True)
        self._rhs_function = compile_function(self.source, "rhs")
        self._out_function = compile_function(self.source, "out")

    def rows_evaluation(self, function_of):
        """The right-hand side and the outputs of many members at once (a batch).

        ``function_of(name, system, kind)`` gives, for each block called
        (`kind` ``"output"`` or ``"update"``), ``(function, params)``: a
        function ``f(t, x, u, params)`` on rows (`x`, `u` tuples of arrays
        of shape ``(N,)``, or floats that all members share) returning its
        outputs or derivatives as rows.  Returns ``(rhs, out)``:
        ``rhs(t, X)`` is ``dX/dt`` and ``out(t, X)`` the diagram's outputs,
        ``(nstates, N)`` and ``(noutputs, N)``, for ``X`` of shape
        ``(nstates, N)``; linear blocks are folded into the signals as in
        :attr:`source`.
        """
        def arguments(steps, kind):
            return tuple(value for step in steps
                         for value in function_of(step.block.name, step.block.system, kind))

        rhs_arguments = (arguments(self._rhs_steps, "output")
                         + arguments(self._update_steps, "update"))
        out_arguments = arguments(self._output_steps, "output")
        rhs = compile_function(self._rows_source, "rhs")
        out = compile_function(self._rows_source, "out")
        return (lambda t, X: rhs(t, X, (), *rhs_arguments),
                lambda t, X: out(t, X, (), *out_arguments))

    def _bind(self, params):
        """The arguments of a run, each block's parameters resolved as
        python-control resolves them: the block's own, then the diagram's,
        then `params`."""
        shared, resolved = {**self.system.params, **(params or {})}, {}

        def params_of(block):
            return resolved.setdefault(block.name, RunParams({**block.system.params, **shared}))

        def arguments(steps, kind):
            found = []
            for step in steps:
                block = step.block
                found += [_entries_function(block, kind), params_of(block)]
            return found

        return _Run(params,
                    tuple(arguments(self._rhs_steps, "output")
                          + arguments(self._update_steps, "update")),
                    tuple(arguments(self._output_steps, "output")),
                    tuple(params_of(step.block) for step in self._output_steps))

    def _run_for(self, params):
        # python-control hands a new dict to every run (_update_params copies),
        # so the same object means the same run.
        run = self._run
        if run is None or run.params is not params:
            run = self._run = self._bind(params)
        return run

    # The hot path.
    def _rhs(self, t, x, u, run):
        return self._rhs_function(t, x, u, *run.rhs_arguments)

    def _out(self, t, x, u, run):
        return self._out_function(t, x, u, *run.out_arguments)

    def _outputs(self, t, x, u, run):
        """All samples at once: ``t`` (N,), ``x`` (nstates, N), ``u`` (ninputs, N)."""
        nx, nu = self._nx, self._nu
        z = np.zeros((self._outputs_rows.shape[1], len(t)))
        z[:nx], z[nx:nx + nu] = x, u
        for step, params in zip(self._output_steps, run.output_params):
            block = step.block
            inputs = step.reads @ z if block.feedthrough is not False else \
                np.zeros((block.system.ninputs, len(t)))
            z[step.writes] = _evaluate_samples(block, t, x[block.states], inputs, params)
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
                return self._rhs(t, x, u, self._run_for(params))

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


def _evaluate_samples(block, t, x, u, params):
    """A block's outputs at every sample: in one call where it allows it."""
    outfcn = block.system.outfcn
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


def _entries_function(block, kind):
    """What the written function calls for `block`: its declared ``entries``
    function (on floats), else its own ``outfcn``/``updfcn`` on arrays."""
    declared = getattr(block.system, TRAITS_ATTRIBUTE, None)
    entries = getattr(declared, f"{kind}_entries", None)
    if entries is not None:
        return entries
    sub = block.system
    function = sub.outfcn if kind == "output" else sub.updfcn
    return array_call(function, block.name, sub.noutputs if kind == "output" else sub.nstates)
