"""MkDocs hooks: generated figures and numbers, then math typeset at build time.

- ``on_pre_build``: ``docs/build_figures.py`` makes the figures and outputs
  (about a minute on two cores) and ``generated/numbers.json``.
  ``mkdocs serve`` does it once when it starts, not on every reload; while
  editing the pages only, ``TWOLINK_DOCS_REUSE=1 mkdocs serve`` keeps an
  existing ``docs/generated/``.
- ``on_page_markdown``: every ``{{ name }}`` in a page becomes the number
  the build computed under that name (``numbers.json``), so no number in
  the prose is typed by hand; an unknown name stops the build.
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

    return MACRO.sub(fill, markdown)


def on_page_content(html, page, config, files):
    try:
        return typeset.typeset_html(html, where=page.file.src_uri)
    except typeset.MathError as error:
        raise PluginError(str(error)) from None
