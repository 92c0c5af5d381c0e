"""MkDocs hooks: generated figures and numbers, then math typeset at build time.

- ``on_pre_build``: ``docs/build_figures.py`` makes the figures and outputs
  and ``generated/numbers.json``.  Measured on 2026-12-21 on a two-core
  machine in a fresh environment (load average about 1): 89 s, nearly all
  of it the lessons' simulations, the robustness study's 1,000-arm batches
  among them; a whole ``mkdocs build --strict`` took 96 s, the pages alone
  13 s (``TWOLINK_DOCS_REUSE=1``).
  ``mkdocs serve`` does it once when it starts, not on every reload; while
  editing the pages only, ``TWOLINK_DOCS_REUSE=1 mkdocs serve`` keeps an
  existing ``docs/generated/``.
- ``on_page_markdown``: every ``{{ name }}`` in a page becomes the number
  the build computed under that name (``numbers.json``), so no number in
  the prose is typed by hand; an unknown name stops the build.  Inside a
  formula a power of ten is written as LaTeX (``1e-11`` as
  ``1 \times 10^{-11}``: math would typeset ``1e-11`` as a subtraction);
  outside, it is kept on one line.
- ``on_page_content``: the LaTeX of every page, docstrings included, is
  typeset into SVG (``docs/typeset.py``).
"""

import difflib
import json
import os
import re
import sys
from pathlib import Path

from mkdocs.exceptions import PluginError

sys.path.insert(0, str(Path(__file__).resolve().parent))

import build_figures  # noqa: E402
import typeset  # noqa: E402

_built = False
_numbers = None

#: ``{{ name }}`` or ``{{ lesson.name }}``: a number the build computed.
MACRO = re.compile(r"\{\{\s*([A-Za-z_][\w.-]*)\s*\}\}")

#: A formula of a page: ``$$...$$`` or ``$...$`` (as arithmatex reads them).
FORMULA = re.compile(r"\$\$.+?\$\$|(?<![\\$])\$(?!\s)[^$\n]+?(?<!\s)\$", re.DOTALL)

#: Code (a fenced block, a code span) or a formula, in the order a page has them.
_CODE_OR_FORMULA = re.compile(
    r"(?P<fence>^[ \t]*(?P<ticks>```+|~~~+).*?^[ \t]*(?P=ticks)[ \t]*$)"
    r"|(?P<span>`[^`\n]+`)"
    rf"|(?P<formula>{FORMULA.pattern})", re.DOTALL | re.MULTILINE)

#: A number written with a power of ten: ``8.983e-03``, ``1e-11``.
POWER_OF_TEN = re.compile(r"(?<![\w.])([-+]?\d+(?:\.\d+)?)e([-+]?\d+)(?![\w.])")


def latex_number(text):
    """``8.983e-03`` as ``8.983 \\times 10^{-3}``, for a number inside a formula.

    >>> latex_number("rtol 1e-11"), latex_number("-2.5e+04")
    ('rtol 1 \\times 10^{-11}', '-2.5 \\times 10^{4}')
    """
    return POWER_OF_TEN.sub(
        lambda m: f"{m.group(1)} \\times 10^{{{int(m.group(2))}}}", text)


def unbroken_number(text):
    """A power of ten outside a formula, kept on one line (never "3.8e-" / "43")."""
    return POWER_OF_TEN.sub(
        lambda m: f'<span class="number">{m.group(0)}</span>', text)


def on_pre_build(config):
    global _built, _numbers
    reuse = os.environ.get("TWOLINK_DOCS_REUSE") == "1" and build_figures.NUMBERS.is_file()
    if not _built and not reuse:
        build_figures.main()
    _built = True
    _numbers = json.loads(build_figures.NUMBERS.read_text(encoding="utf-8"))


def on_page_markdown(markdown, page, config, files):
    def fill(match):
        name = match.group(1)
        if name not in _numbers:
            near = difflib.get_close_matches(name, list(_numbers), n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else ""
            raise PluginError(f"{page.file.src_uri}: no number named {name!r} in "
                              f"generated/numbers.json{hint}")
        return _numbers[name]

    def prose(text):
        return MACRO.sub(lambda m: unbroken_number(fill(m)), text)

    # Code as it is, formulas with their numbers in LaTeX, the prose around them.
    pieces, end = [], 0
    for piece in _CODE_OR_FORMULA.finditer(markdown):
        pieces.append(prose(markdown[end:piece.start()]))
        if piece.group("formula"):
            pieces.append(MACRO.sub(lambda m: latex_number(fill(m)), piece.group(0)))
        else:
            pieces.append(MACRO.sub(fill, piece.group(0)))
        end = piece.end()
    pieces.append(prose(markdown[end:]))
    return "".join(pieces)


def on_page_content(html, page, config, files):
    try:
        return typeset.typeset_html(html, where=page.file.src_uri)
    except typeset.MathError as error:
        raise PluginError(str(error)) from None
