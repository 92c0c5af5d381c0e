"""What a block declares to the compiled evaluation, and what it keeps for a run.

A block tells :func:`~twolink_ctl.compiled.compile_system` whether it has
direct feed-through (:func:`declare_block`), and keeps what it derives from
its parameters for a whole run (:func:`once_per_run`); a run counts its
right-hand-side calls with a wrapper (:class:`CallCounter`).  These are
apart from :mod:`twolink_ctl.compiled` so that a block needs none of the
compiler to declare itself.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BlockTraits", "TRAITS_ATTRIBUTE", "declare_block", "RunParams",
           "once_per_run", "CallCounter", "EvaluationFallbackWarning"]


class EvaluationFallbackWarning(UserWarning):
    """A diagram is evaluated by python-control itself (the message says why)."""


# -- What blocks declare, and what they keep for a run -------------------------

@dataclass(frozen=True)
class BlockTraits:
    """What a block declares to :func:`compile_system` (see :func:`declare_block`)."""

    feedthrough: bool
    vectorized: bool = False
    output_entries: object = None
    update_entries: object = None


#: The attribute of a block that holds its :class:`BlockTraits`.
TRAITS_ATTRIBUTE = "evaluation_traits"


def declare_block(system, *, feedthrough, vectorized=False, output_entries=None,
                  update_entries=None):
    """Declare what `system` is to the compiled evaluation; return `system`.

    Parameters
    ----------
    system : control.NonlinearIOSystem
    feedthrough : bool
        Whether an output depends on an input at the same instant.
    vectorized : bool
        Whether the output function takes ``t`` (N,), ``x`` (nstates, N),
        ``u`` (ninputs, N) and returns (noutputs, N), a column per sample.
    output_entries, update_entries : callable, optional
        The block's output and update functions on floats:
        ``f(t, x, u, params)`` with `x` and `u` tuples of floats, returning
        a sequence of floats (its outputs, its state derivatives).  They
        must compute what ``outfcn`` and ``updfcn`` compute; the compiled
        evaluation calls them instead, without NumPy's cost on 2-vectors.

    The declaration is an attribute of the block, so it travels into every
    diagram (and into the copies python-control makes of duplicates).

    Examples
    --------
    >>> import control as ct
    >>> block = ct.nlsys(lambda t, x, u, params: u, lambda t, x, u, params: 2 * x,
    ...                  states=1, inputs=1, outputs=1, name="doubler")
    >>> doubled = lambda t, x, u, params: (2 * x[0],)
    >>> traits = declare_block(block, feedthrough=False, output_entries=doubled).evaluation_traits
    >>> traits.feedthrough, traits.output_entries is doubled
    (False, True)
    """
    setattr(system, TRAITS_ATTRIBUTE, BlockTraits(bool(feedthrough), bool(vectorized),
                                                  output_entries, update_entries))
    return system


class RunParams(dict):
    """The parameters of one block through one compiled run: a ``dict``, plus
    ``derived``, where :func:`once_per_run` keeps what the block makes of them."""

    __slots__ = ("derived",)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.derived = {}


def once_per_run(params, build):
    """``build(params)``, computed once per run of the compiled evaluation.

    A block calls it for what it makes of its parameters (an
    :class:`~twolink_ctl.ArmParams`, its gains), so that the thousands of
    calls of one run share one.  Given a plain ``dict`` (python-control's own
    evaluation, a direct call) it returns ``build(params)``.

    Examples
    --------
    >>> params = RunParams(k=2.0)
    >>> double = lambda p: 2 * p["k"]
    >>> once_per_run(params, double), once_per_run(params, double), len(params.derived)
    (4.0, 4.0, 1)
    >>> once_per_run({"k": 3.0}, double)
    6.0
    """
    derived = getattr(params, "derived", None)
    if derived is None:
        return build(params)
    value = derived.get(build)
    if value is None:
        value = derived[build] = build(params)
    return value


class CallCounter:
    """Counts the calls of the functions it wraps (a wrapper, not a patch).

    Examples
    --------
    >>> counter = CallCounter()
    >>> counted_abs = counter.wrap(abs)
    >>> counted_abs(-2), counted_abs(3), counter.calls
    (2, 3, 2)
    """

    def __init__(self):
        self.calls = 0

    def wrap(self, function):
        """Return `function`, counting each call in :attr:`calls`."""
        def counted(*args):
            self.calls += 1
            return function(*args)
        return counted
