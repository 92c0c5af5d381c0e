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
import os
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
    assert {"tutorial.md", "analysis.md", "matlab.md", "examples/my_law.md"} <= names


@pytest.fixture
def registry():
    """Laws a page registers are gone after it, as for a reader's next session."""
    import twolink_ctl as tc
    before = dict(tc.LAWS)
    yield
    tc.LAWS.clear()
    tc.LAWS.update(before)


@pytest.mark.parametrize("page", runnable_pages(), ids=lambda p: p.relative_to(DOCS).as_posix())
def test_page_code_runs_as_shown(page, tmp_path, monkeypatch, registry):
    # Pages may write files, and run from the source folder: examples/ is there.
    (tmp_path / "examples").symlink_to(DOCS.parent / "examples")
    monkeypatch.chdir(tmp_path)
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


# --- The docstrings' reST, as the API pages show it ------------------------

def _docs_module(name):
    import importlib.util
    import sys
    pytest.importorskip("griffe")
    spec = importlib.util.spec_from_file_location(f"_docs_{name}", DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_a_simple_table_keeps_its_columns_whatever_its_markup():
    """Roles are rewritten cell by cell (rewritten first, they shifted the later
    columns), and a name whose code span closes on the next line is one cell."""
    roles = _docs_module("griffe_sphinx_roles")
    text = "\n".join([
        "=================  =================",
        "module             job",
        "=================  =================",
        ":mod:`.style`      the :func:`~.style.save_figure` palette",
        "``desired_entries  optional: six floats",
        "(t)``              at one time",
        "=================  ================="])
    rows = [line for line in roles.rest_to_markdown(text).splitlines() if line.startswith("|")]
    assert rows == ["| module | job |", "|---|---|",
                    "| `.style` | the `save_figure` palette |",
                    "| ``desired_entries(t)`` | optional: six floats at one time |"]


def test_the_stylesheet_neither_wraps_printed_output_nor_shrinks_a_formula():
    css = (DOCS / "stylesheets" / "extra.css").read_text(encoding="utf-8")
    assert "pre-wrap" not in css and "overflow-wrap: anywhere" not in css
    inline = re.search(r"span\.math-typeset svg \{(.*?)\}", css, re.DOTALL).group(1)
    assert "max-width: none" in inline


def test_numbers_in_formulas_are_latex_and_outside_them_unbroken():
    hooks = _docs_module("hooks")
    assert hooks.latex_number("1e-11") == "1 \\times 10^{-11}"
    assert hooks.latex_number("8.983e-03 rad") == "8.983 \\times 10^{-3} rad"
    assert hooks.unbroken_number("3.8e-43") == '<span class="number">3.8e-43</span>'


def test_docstring_rest_becomes_markdown():
    rest = _docs_module("griffe_sphinx_roles").rest_to_markdown
    text = rest("The dynamics are\n\n.. math::\n\n    M(q)\\,\\ddot q = \\tau\n\n"
                "Use :func:`~twolink_ctl.simulation.simulate` and :math:`K_p`.\n\n"
                "Written out::\n\n    [gains]\n    kp = 100.0\n\nA law::\n\n"
                "    law = tc.get_law('pd')\n\nA picture::\n\n    a --> b\n\n"
                "====  =====\nname  unit\n====  =====\n``m``   kg\n====  =====\n")
    assert ".. math::" not in text and "::" not in text
    assert "$$\nM(q)\\,\\ddot q = \\tau\n$$" in text
    assert "Use `simulate` and $K_p$." in text
    assert "Written out:\n\n```toml\n[gains]\nkp = 100.0\n```" in text
    assert "A law:\n\n```python\nlaw = tc.get_law('pd')\n```" in text
    assert "A picture:\n\n```text\na --> b\n```" in text
    assert "| name | unit |\n|---|---|\n| ``m`` | kg |" in text
    block = rest("Inputs\n------\ne[0], e[1] : tracking error\n    [rad]\n\n"
                 "Parameters\n----------\nx : float\n\nIt works:\n\n>>> f(1)\n[1]\n\n"
                 "Returns\n-------\nfloat\n    A number.\n\nThe rest is prose, not an entry.\n")
    assert "**Inputs**\n\n- `e[0], e[1]`: tracking error [rad]\n" in block
    assert "Parameters\n----------\nx : float" in block
    assert "```pycon\n>>> f(1)\n[1]\n```" in block
    assert "    A number.\n\nNotes\n-----\nThe rest is prose" in block


def test_math_is_typeset_into_svg_or_stops_the_build():
    pytest.importorskip("quickjax")
    typeset = _docs_module("typeset")
    html = typeset.typeset_html('<p>With <span class="arithmatex">\\(K_p &lt; 1\\)</span>:</p>'
                                '<div class="arithmatex">\\[\\ddot e + K_v \\dot e = 0\\]</div>')
    assert html.count("<svg") == 2 and "\\(" not in html and "\\[" not in html
    assert 'aria-label="K_p &lt; 1"' in html
    with pytest.raises(typeset.MathError, match="nosuchmacro"):
        typeset.typeset_html('<span class="arithmatex">\\(\\nosuchmacro x\\)</span>')


# --- The built site (``TWOLINK_SITE``: set by .ci/run after mkdocs build) --

SITE = os.environ.get("TWOLINK_SITE")
needs_site = pytest.mark.skipif(not SITE, reason="no built site: set TWOLINK_SITE to "
                                "the folder `mkdocs build` wrote (.ci/run does)")

_HIDDEN = re.compile(r"<(pre|code|svg|script|style)\b.*?</\1>", re.DOTALL)
_TYPESET = re.compile(r'class="arithmatex math-typeset math-(?:inline|display)"><svg\b')
_SOURCE_MATH = re.compile(r"\$\$.+?\$\$|(?<![\\$])\$(?!\s)[^$\n]+?(?<!\s)\$", re.DOTALL)
_EXTERNAL = re.compile(r"<script\b[^>]*\bsrc=\"(?:https?:)?//|"
                       r"<link\b[^>]*rel=\"stylesheet\"[^>]*href=\"(?:https?:)?//|"
                       r"@import\s+url\(\s*['\"]?(?:https?:)?//")


def site_pages():
    if not SITE:
        return []
    return sorted(p for p in Path(SITE).rglob("*.html") if p.name != "404.html")


def source_of(html_page):
    """The Markdown page a built page came from (``NAME.html`` from ``NAME.md``)."""
    candidate = DOCS / html_page.relative_to(SITE).with_suffix(".md")
    return candidate if candidate.is_file() else None


def source_formulas(page):
    """The LaTeX formulas of a page's Markdown, and of the docstrings it includes."""
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]*`", "", text)
    count = len(_SOURCE_MATH.findall(text))
    root = DOCS.parent
    for module in re.findall(r"^::: *([\w.]+)", text, re.MULTILINE):
        path = root / Path(*module.split("."))
        for source in (path.with_suffix(".py"), path / "__init__.py"):
            if source.is_file():
                code = source.read_text(encoding="utf-8")
                count += code.count(".. math::") + code.count(":math:`")
    return count


def visible_text(html):
    return _HIDDEN.sub("", html)


@needs_site
def test_the_site_was_built():
    assert (Path(SITE) / "index.html").is_file()
    assert len(site_pages()) >= 10


#: The word the original MATLAB solution is never called: only "random ..."
#: (of a random number generator) may use it.  Spelt in two pieces, so that
#: this file, which checks for it, does not hold it either.
_WORD = "se" "ed"


@needs_site
@pytest.mark.parametrize("page", site_pages(), ids=lambda p: p.relative_to(SITE).as_posix())
def test_built_page_shows_no_markup_leftovers(page):
    html = page.read_text(encoding="utf-8")
    text = visible_text(html)
    assert ".. math::" not in text
    ends = re.findall(r"[^\s<>]{0,40}::\s*</(?:p|li|dd|td|div)>", text)
    assert not ends, f"a reST literal-block marker left in the page: {ends}"
    assert "nan rad/s" not in text
    assert not _EXTERNAL.search(html), _EXTERNAL.search(html)
    assert 'class="arithmatex">' not in html, "a formula was not typeset"
    assert not re.search(r"\\\(|\\\[|\$\$", text), "raw LaTeX left in the page"
    words = re.findall(rf"\w*\s+{_WORD}s?\b|\b{_WORD}\w*", re.sub(r"<[^>]+>", " ", text),
                       re.I)
    assert all(w.strip().lower() == f"random {_WORD}" for w in words), words


_TABLE = re.compile(r"<table\b.*?</table>", re.DOTALL)
_ROW = re.compile(r"<tr\b.*?</tr>", re.DOTALL)
_CELL = re.compile(r"<t([hd])\b[^>]*>(.*?)</t\1>", re.DOTALL)
#: What a reST table or role leaves behind when it is not converted.
_REST_RESIDUE = re.compile(r"``|:(?:func|class|mod|meth|data|attr|math):|={3,}|(?<!:)::(?!:)")


@needs_site
@pytest.mark.parametrize("page", site_pages(), ids=lambda p: p.relative_to(SITE).as_posix())
def test_built_tables_have_whole_rows_of_clean_cells(page):
    """Every row as many cells as the header, no reST left in a cell, and no
    preformatted block inside a table (where the page's width would wrap it)."""
    html = page.read_text(encoding="utf-8")
    for table in _TABLE.findall(html):
        rows = [_CELL.findall(row) for row in _ROW.findall(table)]
        widths = {len(cells) for cells in rows}
        assert len(widths) == 1, f"rows of {sorted(widths)} cells in {table[:300]}"
        for cells in rows:
            for _, cell in cells:
                text = re.sub(r"<[^>]+>", "", _HIDDEN.sub("", cell))
                assert not _REST_RESIDUE.search(text), f"reST in a cell: {text!r}"
        assert "<pre" not in table


#: A power of ten as code writes it (1e-11), typeset as "1e − 11".
_E_NOTATION = re.compile(r"\d(?:\.\d+)?e[-+]?\d")


@needs_site
@pytest.mark.parametrize("page", site_pages(), ids=lambda p: p.relative_to(SITE).as_posix())
def test_built_formulas_write_powers_of_ten_as_latex(page):
    html = page.read_text(encoding="utf-8")
    labels = re.findall(r'<svg aria-label="([^"]*)"', html)
    bad = [label for label in labels if _E_NOTATION.search(label)]
    assert not bad, f"numbers in e-notation inside formulas: {bad}"


@needs_site
def test_the_site_works_opened_from_disk():
    """Every page loads through file://, and so does every link, script, style
    sheet and image it names: a file, never a folder (which a browser shows as
    a listing); search reads its index from a script."""
    import urllib.parse
    import urllib.request

    site = Path(SITE).resolve()
    assert (site / "search" / "search_index.js").is_file()
    references = re.compile(r'(?:href|src)="([^"]+)"')
    checked = 0
    for page in site_pages():
        url = page.resolve().as_uri()
        with urllib.request.urlopen(url) as response:
            html = response.read().decode("utf-8")
        for target in references.findall(html):
            if target.startswith(("http:", "https:", "mailto:", "#", "data:", "//")):
                continue
            resolved = urllib.parse.urljoin(url, target)
            path = Path(urllib.request.url2pathname(urllib.parse.urlsplit(resolved).path))
            assert path.is_file(), f"{page.relative_to(site)}: {target} -> {path}"
            checked += 1
        assert "iframe-worker.js" in html
    assert checked > 100


@needs_site
@pytest.mark.parametrize("page", site_pages(), ids=lambda p: p.relative_to(SITE).as_posix())
def test_built_page_typesets_the_math_its_source_has(page):
    source = source_of(page)
    if source is None:
        pytest.skip("no Markdown source (a page the theme makes)")
    expected = source_formulas(source)
    typeset = len(_TYPESET.findall(page.read_text(encoding="utf-8")))
    assert typeset >= expected, f"{source.name}: {expected} formulas in the source, " \
                                f"{typeset} typeset"


# --- The README's numbers ---------------------------------------------------

README = DOCS.parent / "README.md"


def test_readme_accuracy_claims_hold(default_results):
    """The README's solver claims, to the order of magnitude it states them."""
    import numpy as np

    import twolink_ctl as tc

    text = README.read_text(encoding="utf-8")
    default, = re.findall(r"closed-form error to about (\S+) rad", text)
    loose, = re.findall(r"are off by about (\S+) rad", text)
    crossing = re.search(r"once the first second has passed", text)
    exact = default_results["ct"]
    e0, de0, rate = exact.e[:, :1], exact.de[:, :1], exact.scenario.kv / 2
    closed_form = (e0 + (de0 + rate * e0) * exact.t) * np.exp(-rate * exact.t)
    original = tc.simulate("ct", **tc.MATLAB_ODE23)
    measured = {float(default): np.abs(exact.e - closed_form).max(),
                float(loose): np.abs(original.e - closed_form).max()}
    for claimed, value in measured.items():
        assert round(np.log10(value)) == round(np.log10(claimed)), (claimed, value)
    # "more than the true error once the first second has passed"
    assert crossing
    later = exact.t >= 1.0
    assert np.abs(closed_form[:, later]).max() < measured[float(loose)]


def prose(page):
    """A page's text without code, math, the build's numbers ``{{ }}`` and link targets."""
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    text = re.sub(r"\$\$.+?\$\$", " ", text, flags=re.DOTALL)
    # Line by line (with DOTALL, "^#.*$" took the rest of the page with it).
    for pattern in (r"`[^`\n]*`", r"\$[^$\n]+\$", r"\{\{[^}]*\}\}",
                    r"\]\([^)]*\)", r"^ *--8<--.*$", r"^[#!?].*$"):
        text = re.sub(pattern, " ", text, flags=re.MULTILINE)
    return text


#: Numbers that are names, not results: the book's example and section
#: numbers, and the oldest Python the package supports.
_NAMES = re.compile(r"Example 3\.[24]-[12]|Python 3\.10")


#: Pages whose tables still hold numbers typed from a benchmark or a study run
#: by hand, until they are generated like the others.
_TYPED_STILL = {"performance.md", "robustness.md"}


@pytest.mark.parametrize("page", [
    pytest.param(p, marks=pytest.mark.xfail(reason="its numbers are not generated yet",
                                            strict=False))
    if p.relative_to(DOCS).as_posix() in _TYPED_STILL else p
    for p in pages()], ids=lambda p: p.relative_to(DOCS).as_posix())
def test_no_number_in_the_prose_is_typed_by_hand(page):
    """Decimals and powers of ten in the prose come from the build (``{{ name }}``)."""
    typed = re.findall(r"(?<![\w.])[-+−]?\d+(?:\.\d+(?:e[-+]?\d+)?|e[-+]?\d+)(?![\w.])",
                       _NAMES.sub(" ", prose(page)))
    assert not typed, f"{page.name}: numbers typed by hand: {typed}"


@needs_site
@pytest.mark.parametrize("page", [p for p in site_pages() if "examples" in p.parts],
                         ids=lambda p: p.relative_to(SITE).as_posix())
def test_lesson_page_output_names_the_folder_its_command_writes(page):
    source = source_of(page)
    command = re.search(r"^python examples/(\w+)\.py(?: --out (\S+))?$",
                        source.read_text(encoding="utf-8"), re.MULTILINE)
    assert command, f"{source.name} shows no 'python examples/NAME.py' command"
    folder = command.group(2) or f"results/examples/{command.group(1)}"
    assert f"files written to {folder.rstrip('/')}/:" in page.read_text(encoding="utf-8")


#: The lesson pages (the robustness study is a page of its own, not a lesson).
LESSONS = sorted((DOCS / "examples").glob("*.md"))


@pytest.mark.parametrize("page", LESSONS, ids=lambda p: p.stem)
def test_a_lesson_opens_with_what_you_learn_and_ends_with_exercises(page):
    """What the student will learn first; then three or more exercises, each
    with a hint, as the page's last section."""
    text = page.read_text(encoding="utf-8")
    sections = re.findall(r"^## (.+)$", text, re.MULTILINE)
    assert sections[0] == "What you will learn", sections
    assert sections[-1] == "Exercises", sections
    exercises = text[text.index("\n## Exercises"):]
    parts = re.split(r"^### ", exercises, flags=re.MULTILINE)[1:]
    assert len(parts) >= 3, f"{page.name}: {len(parts)} exercises"
    for part in parts:
        assert '??? tip "Hint"' in part, f"{page.name}: no hint for {part.splitlines()[0]!r}"


def test_every_example_script_has_a_page_the_home_page_links():
    home = (DOCS / "index.md").read_text(encoding="utf-8")
    scripts = sorted(p.stem for p in (DOCS.parent / "examples").glob("*.py")
                     if not p.name.startswith("_"))
    for name in scripts:
        page = "robustness.md" if name == "robustness" else f"examples/{name}.md"
        assert (DOCS / page).is_file(), name
        assert f"]({page})" in home, f"the home page does not link {page}"
    assert "pip install -e '.[test]'" in home
