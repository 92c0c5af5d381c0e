"""The code on the documentation pages runs, and prints what the pages say.

Conventions of the pages in ``docs/`` (the site itself is built by
``mkdocs build --strict`` in ``.ci/run``, not here):

- a ```` ```pycon ```` block is a doctest: every ``>>>`` line runs and its
  output must match;
- a ```` ```python ```` block runs; if the next block on the page is a
  ```` ```text ```` block, what the code printed must equal it;
- the blocks of one page share one namespace and run in page order, as a
  reader pasting them into one Python session would;
- blocks that only include a file (``--8<--``) are not run here: the
  included scripts are the examples, which ``tests/test_examples.py`` runs.
"""

import contextlib
import doctest
import io
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"

_FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```[ \t]*$",
                    re.MULTILINE | re.DOTALL)


def pages():
    return sorted(p for p in DOCS.rglob("*.md") if "generated" not in p.parts)


def blocks(page):
    """``[(language, code, line)]`` of the fenced blocks of `page`, in order."""
    text = page.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        indent = match.group("indent")
        body = "".join(line[len(indent):] if line.startswith(indent) else line
                       for line in match.group("body").splitlines(keepends=True))
        found.append((match.group("lang"), body, text.count("\n", 0, match.start()) + 1))
    return found


def runnable_pages():
    return [p for p in pages()
            if any(lang in ("python", "pycon") and "--8<--" not in code
                   for lang, code, _ in blocks(p))]


def test_the_pages_have_code_to_run():
    names = {p.relative_to(DOCS).as_posix() for p in runnable_pages()}
    assert {"tutorial.md", "analysis.md", "matlab.md", "examples/block_diagram.md"} <= names


@pytest.mark.parametrize("page", runnable_pages(), ids=lambda p: p.relative_to(DOCS).as_posix())
def test_page_code_runs_as_shown(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)          # pages may write files
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace = {"__name__": "__docs__"}
    found = blocks(page)
    where = page.relative_to(DOCS).as_posix()
    for index, (lang, code, line) in enumerate(found):
        if "--8<--" in code:
            continue
        if lang == "pycon":
            run_doctest(code, namespace, f"{where}:{line}")
        elif lang == "python":
            printed = io.StringIO()
            with contextlib.redirect_stdout(printed):
                exec(compile(code, f"{where}:{line}", "exec"), namespace)
            following = found[index + 1] if index + 1 < len(found) else None
            if following and following[0] == "text" and _adjacent(page, line, following[2]):
                assert printed.getvalue().strip() == following[1].strip(), \
                    f"{where}:{line}: the output shown at line {following[2]} differs"
    import matplotlib.pyplot as plt
    plt.close("all")


def _adjacent(page, line, next_line):
    """True if only blank lines separate the block at `line` from the next."""
    lines = page.read_text(encoding="utf-8").splitlines()
    end = line
    while not lines[end].strip().startswith("```"):
        end += 1
    return all(not text.strip() for text in lines[end + 1:next_line - 1])


def run_doctest(code, namespace, name):
    parser = doctest.DocTestParser()
    test = parser.get_doctest(code, namespace, name, name, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    report = io.StringIO()
    runner.run(test, out=report.write, clear_globs=False)
    namespace.update(test.globs)     # DocTest works on a copy; later blocks need the names
    assert runner.failures == 0, report.getvalue()
