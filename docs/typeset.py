"""Typeset the site's math when it is built, so that pages need no script.

The pages (and the docstrings in the API reference) write math in LaTeX,
``$...$`` inline and ``$$...$$`` for a display.  ``pymdownx.arithmatex`` in
its generic mode marks each formula as
``<span class="arithmatex">\\(...\\)</span>`` or
``<div class="arithmatex">\\[...\\]</div>``.  :func:`typeset_html` replaces
the LaTeX inside by MathJax's SVG rendering of it, made at build time by
the MathJax that the ``quickjax`` package bundles (run in-process by
QuickJS).  Each SVG carries its own glyphs: the site shows its math
offline, with JavaScript off, and loads nothing from anywhere.

A formula MathJax cannot read (an unknown macro, unbalanced braces) stops
the build with the formula and the page, rather than show red text.
"""

from __future__ import annotations

import html
import re

#: A formula marked by arithmatex (generic mode): inline or display.
_FORMULA = re.compile(
    r'<(?P<tag>span|div) class="arithmatex">'
    r'(?:\\\((?P<inline>.*?)\\\)|\\\[(?P<display>.*?)\\\])'
    r"</(?P=tag)>", re.DOTALL)

#: What the site's stylesheet and the site test look for.
TYPESET_CLASS = "math-typeset"

_renderer = None


class MathError(ValueError):
    """A formula that MathJax could not typeset."""


def _mathjax():
    global _renderer
    if _renderer is None:
        from quickjax import MathJaxRenderer
        _renderer = MathJaxRenderer()
    return _renderer


def to_svg(latex, display):
    """MathJax's SVG of `latex`, labelled with its source for screen readers."""
    svg = _mathjax().render(latex, display=display)
    if "data-mjx-error" in svg or 'fill="red"' in svg:
        raise MathError(f"MathJax cannot typeset {latex!r}")
    label = html.escape(latex, quote=True)
    return svg.replace("<svg ", f'<svg aria-label="{label}" ', 1)


def typeset_html(text, where="page"):
    """`text` (HTML) with every arithmatex formula replaced by its SVG."""

    def replace(match):
        display = match.group("display") is not None
        latex = html.unescape(match.group("display") if display else match.group("inline"))
        try:
            svg = to_svg(latex.strip(), display)
        except MathError as error:
            raise MathError(f"{where}: {error}") from None
        tag = match.group("tag")
        kind = "math-display" if display else "math-inline"
        return f'<{tag} class="arithmatex {TYPESET_CLASS} {kind}">{svg}</{tag}>'

    return _FORMULA.sub(replace, text)
