r"""The compiled evaluation written out: one Python function per diagram.

:mod:`twolink_ctl.compiled` sorts a diagram's blocks and finds every
signal as a linear combination of a few values; this module writes the
right-hand side (and the outputs) as the source of one function, the way a
student would write the loop by hand::

    def rhs(t, x, u, call_0, params_0, call_1, params_1, update_2, params_2):
        z0, z1, z2, z3, z4, z5 = x.tolist()
        z6, z7, z8, z9, z10, z11 = call_0(t, (), (), params_0)                 # block 'trajectory'
        z12, z13 = call_1(t, (), (z0, z1, z6 - z0, ...), params_1)             # block 'controller'
        d0, d1, d2, d3 = update_2(t, (z0, z1, z2, z3), (z12, z13), params_2)   # block 'arm'
        return array((d0, d1, d2, d3, z6 - z0, z7 - z1))

Values travel as Python floats, not NumPy 2-vectors, because that is the
cost of the equations: a block declared with ``entries`` functions
(:func:`~twolink_ctl.compiled.declare_block`) is called on tuples of
floats; any other block through :func:`array_call`, on the arrays
python-control would hand it.  :attr:`CompiledSystem.source
<twolink_ctl.compiled.CompiledSystem.source>` shows the text.

A signal of a linear block (``ss``, ``summing_junction``) is written as an
expression wherever that expression rounds as python-control's own
products do (its ``C x + D u`` and ``connect_map @ y``): a single term
``c z`` (one rounding, wherever the zeros fall) or two terms ``+-a +-b``
(one rounding in any order).  Other signals ("X") are computed by calling
the block's own functions, which give the same bits.  Only a connection
that itself sums three or more signals, or two with gains other than +-1,
is written out regardless (and may differ from python-control in the last
bit).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Signal", "pick", "combine", "linear_row", "expression", "write_function",
           "array_call", "compile_function", "stacked_rows"]


# -- Signals as linear combinations of the values z --------------------------------

@dataclass(frozen=True)
class Signal:
    """A signal as ``sum(gain * z[index])``, and how it rounds (see the module)."""

    terms: dict         # z index -> gain
    kind: str           # "Z" zero, "S" one term, "U2" two terms of gain +-1, "X" other


def pick(column):
    """The signal that is ``z[column]`` itself."""
    return Signal({column: 1.0}, "S")


def _unit(signal):
    return signal.kind == "S" and abs(next(iter(signal.terms.values()))) == 1.0


def combine(parts):
    """The signal ``sum(gain * signal)`` over (gain, signal) in `parts`."""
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
    return Signal(terms, kind)


def linear_row(state_gains, states, input_gains, inputs):
    """One row of an ss block: ``state_gains @ x + input_gains @ u``.

    `states` is the block's slice of z; `inputs` maps an input's index to
    its signal.
    """
    return combine([(g, pick(states.start + k)) for k, g in enumerate(state_gains) if g]
                   + [(g, inputs[l]) for l, g in enumerate(input_gains) if g])


def expression(signal):
    """`signal` as Python source over the names ``z0, z1, ...``."""
    text = ""
    # One or two terms round once in any order: the positive first, to
    # read as written by hand.  More are summed in column order, as a
    # product with a row of zeros around them sums them.
    exact = signal.kind in ("S", "U2")
    for column in sorted(signal.terms, key=lambda c: (exact and signal.terms[c] < 0, c)):
        gain = signal.terms[column]
        term = f"z{column}" if abs(gain) == 1.0 else f"{abs(gain)!r} * z{column}"
        text += (" - " if gain < 0 else " + ") + term if text else ("-" if gain < 0 else "") + term
    return text or "0.0"


def _tuple(texts):
    return "(" + ", ".join(texts) + ("," if len(texts) == 1 else "") + ")"


def _targets(names):
    return ", ".join(names) + ("," if len(names) == 1 else "")


# -- One function of the whole diagram -----------------------------------------------

@dataclass(frozen=True)
class Call:
    """One block call in the written function.

    `kind` is ``"call"`` (its outputs into ``z``) or ``"update"`` (its
    derivatives into ``d``); `first` is the first z (or d) index it writes,
    `count` how many; `states` the block's slice of the diagram's states;
    `inputs` the signals of its inputs (None: zeros, the block has no
    direct feed-through and its outputs do not need them).
    """

    kind: str
    name: str
    first: int
    count: int
    states: slice
    inputs: object
    ninputs: int


def write_function(name, nstates, ninputs, calls, results, rows=False):
    """The source of ``def NAME(t, x, u, <callable, params per call>)``.

    `results` are the signals it returns, as one array; a derivative
    written by an update call is named ``d<index>``.  With `rows`, the
    values are rows of many members (``x`` of shape ``(nstates, N)``, a
    batch), not floats: the same text, unpacked by rows and returned as a
    ``(len(results), N)`` array.
    """
    arguments = ["t", "x", "u"] + [f"{call.kind}_{i}, params_{i}" for i, call in enumerate(calls)]
    lines = [f"def {name}({', '.join(arguments)}):"]
    unpack = "" if rows else ".tolist()"
    if nstates:
        lines.append(f"    {_targets([f'z{k}' for k in range(nstates)])} = x{unpack}")
    if ninputs:
        lines.append(f"    {_targets([f'z{nstates + k}' for k in range(ninputs)])} = u{unpack}")
    for i, call in enumerate(calls):
        prefix = "z" if call.kind == "call" else "d"
        targets = _targets([f"{prefix}{call.first + k}" for k in range(call.count)])
        states = _tuple([f"z{k}" for k in range(call.states.start, call.states.stop)])
        inputs = _tuple(["0.0"] * call.ninputs) if call.inputs is None else \
            _tuple([expression(signal) for signal in call.inputs])
        lines.append(f"    {targets} = {call.kind}_{i}(t, {states}, {inputs}, params_{i})"
                     f"  # block {call.name!r}")
    lines.append(f"    return stacked({_tuple(results)}, x)" if rows else
                 f"    return array({_tuple(results)})")
    return "\n".join(lines) + "\n"


def compile_function(source, name):
    """The function `name` defined by `source` (made by :func:`write_function`)."""
    return _functions(source)[name]


@lru_cache(maxsize=256)
def _functions(source):
    # Every run of a law writes the same text: compile it once.
    namespace = {"array": np.array, "stacked": _stacked}
    exec(compile(source, "<compiled diagram>", "exec"), namespace)   # noqa: S102 -- our own text
    return {name: value for name, value in namespace.items() if callable(value)}


def stacked_rows(values, shape):
    """Rows of a batch as one ``(len(values), *shape)`` array; a float (a
    value all members share) fills its row."""
    found = np.empty((len(values),) + tuple(np.atleast_1d(shape)))
    for row, value in zip(found, values):
        row[...] = value
    return found


def _stacked(values, x):
    return stacked_rows(values, x.shape[1:])


def array_call(function, block_name, count):
    """A block's own ``outfcn`` or ``updfcn`` called as python-control calls it.

    The written function hands every block tuples of floats; a block that
    declares no ``entries`` functions gets NumPy arrays, as from
    python-control, and its result back as floats, checked for size.
    """
    def call(t, x, u, params):
        result = np.asarray(function(t, np.array(x, dtype=float), np.array(u, dtype=float),
                                     params), dtype=float).reshape(-1)
        if result.size != count:
            raise ValueError(f"block {block_name!r} returned {result.size} values, "
                             f"expected {count}")
        return result.tolist()
    return call
