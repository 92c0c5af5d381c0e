"""One mathtext parse per formula for every figure of a process.

matplotlib gives each renderer (so each figure) a mathtext parser of its
own, and its cache holds 50 formulas among all of them: the same
``$\\dot q_1$`` was parsed again in each of a run's figures, a seventh of
their cost.  A parse depends only on the string, the resolution, the font
and the antialiasing, so one is good for every figure:
:func:`share_mathtext` gives a figure's raster renderer a parser that
remembers what every renderer of its kind parsed, and
:func:`~.style.save_figure` calls it before drawing.
"""

from __future__ import annotations

import os

import matplotlib
from matplotlib.mathtext import MathTextParser

__all__ = ["share_mathtext"]


class _SharedMathText:
    """A renderer's own mathtext parser, keeping every formula it parsed.

    It keeps up to :data:`_MATHTEXT_CACHE` of them.  What a parse returns
    depends on the renderer: matplotlib's Agg parses to paths from 3.11
    and to images before, so each kind of renderer has a parser of its own.
    """

    def __init__(self, parser):
        self._parser = parser
        self._parsed = {}

    def parse(self, s, dpi=72, prop=None, **options):
        key = (s, dpi, None if prop is None else prop.copy(), tuple(sorted(options.items())),
               matplotlib.rcParams["text.hinting"], matplotlib.rcParams["mathtext.fontset"])
        found = self._parsed.get(key)
        if found is None:
            if len(self._parsed) >= _MATHTEXT_CACHE:
                self._parsed.clear()
            found = self._parsed[key] = self._parser.parse(s, dpi, prop, **options)
        return found


#: Formulas a shared parser keeps: all those of a run's and an
#: analysis' figures, at every size they are drawn in.
_MATHTEXT_CACHE = 512

#: The shared parser of each kind of renderer.
_MATHTEXT = {}


def _forget_mathtext():
    # What was parsed holds open fonts; a forked worker reading them through
    # the file offsets it shares with its parent would garble the glyphs
    # (matplotlib empties its own font cache on a fork for the same reason).
    _MATHTEXT.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_mathtext)


def share_mathtext(fig):
    """Let the raster renderer of `fig` use the shared parser of its kind.

    The renderer is the one ``savefig`` draws with at the figure's own
    resolution (:data:`~.style.DPI`); other canvases are left as they are.
    """
    get_renderer = getattr(fig.canvas, "get_renderer", None)
    if get_renderer is None:
        return
    renderer = get_renderer()
    parser = getattr(renderer, "mathtext_parser", None)
    if isinstance(parser, MathTextParser):
        shared = _MATHTEXT.get(type(renderer))
        if shared is None:
            shared = _MATHTEXT[type(renderer)] = _SharedMathText(parser)
        renderer.mathtext_parser = shared
