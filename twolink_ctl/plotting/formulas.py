"""One mathtext parser for every figure of a process, remembering what it parsed.

matplotlib gives each renderer (so each figure) a mathtext parser of its
own, and its cache holds 50 formulas among all of them: the same
``$\\dot q_1$`` was parsed again in each of a run's figures, a seventh of
their cost.  A parse depends only on the string, the resolution, the font
and the antialiasing, so one is good for every figure:
:func:`share_mathtext` gives a figure's raster renderer the shared parser,
and :func:`~.style.save_figure` calls it before drawing.
"""

from __future__ import annotations

import os

import matplotlib
from matplotlib.mathtext import MathTextParser

__all__ = ["share_mathtext"]


class _SharedMathText(MathTextParser):
    """A mathtext parser that keeps every formula it parsed (up to :data:`_MATHTEXT_CACHE`)."""

    def __init__(self):
        super().__init__("path")
        self._parsed = {}

    def parse(self, s, dpi=72, prop=None, *, antialiased=None):
        key = (s, dpi, None if prop is None else prop.copy(), antialiased,
               matplotlib.rcParams["text.hinting"], matplotlib.rcParams["mathtext.fontset"])
        found = self._parsed.get(key)
        if found is None:
            if len(self._parsed) >= _MATHTEXT_CACHE:
                self._parsed.clear()
            found = self._parsed[key] = super().parse(s, dpi, prop, antialiased=antialiased)
        return found


#: Formulas the shared parser keeps: all those of a run's and an
#: analysis' figures, at every size they are drawn in.
_MATHTEXT_CACHE = 512

_MATHTEXT = None


def _forget_mathtext():
    # What was parsed holds open fonts; a forked worker reading them through
    # the file offsets it shares with its parent would garble the glyphs
    # (matplotlib empties its own font cache on a fork for the same reason).
    global _MATHTEXT
    _MATHTEXT = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_mathtext)


def share_mathtext(fig):
    """Let the raster renderer of `fig` use the one shared mathtext parser.

    The renderer is the one ``savefig`` draws with at the figure's own
    resolution (:data:`DPI`); other canvases are left as they are.
    """
    global _MATHTEXT
    get_renderer = getattr(fig.canvas, "get_renderer", None)
    if get_renderer is None:
        return
    renderer = get_renderer()
    if isinstance(getattr(renderer, "mathtext_parser", None), MathTextParser):
        if _MATHTEXT is None:
            _MATHTEXT = _SharedMathText()
        renderer.mathtext_parser = _MATHTEXT
