"""MkDocs hook: make the generated figures and outputs before each build.

``mkdocs build`` regenerates everything (about a minute on two cores);
``mkdocs serve`` does it once when it starts, not on every reload.  While
editing the pages only, ``TWOLINK_DOCS_REUSE=1 mkdocs serve`` keeps an
existing ``docs/generated/``.
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import build_figures  # noqa: E402

_built = False


def on_pre_build(config):
    global _built
    reuse = os.environ.get("TWOLINK_DOCS_REUSE") == "1" and build_figures.GENERATED.is_dir()
    if not _built and not reuse:
        build_figures.main()
    _built = True
