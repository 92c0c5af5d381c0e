"""Griffe extension: the reStructuredText in numpydoc docstrings, as Markdown.

The package's docstrings follow numpydoc, written for Sphinx and for
``help()``.  MkDocs reads them as Markdown, which would print the Sphinx
markup literally.  Before griffe parses a docstring, this extension rewrites

- cross-reference roles (``:func:`simulate` ``, ``:class:`~twolink_ctl.Scenario` ``)
  as inline code, keeping only the last component of a name written with
  ``~`` (as Sphinx does);
- ``:math:`x` `` as inline math ``$x$`` and a ``.. math::`` directive as a
  display block ``$$ ... $$`` (typeset by the site, see ``docs/typeset.py``);
- a paragraph ending in ``::`` (a literal block follows) as one ending in
  ``:`` (``::`` after a space, or alone, disappears, as in reST), and the
  indented block after it as a fenced code block (TOML for a model-file
  excerpt, Python where it parses as Python, plain text otherwise);
- a simple table (columns framed by ``====  ====`` rules) as a Markdown
  table;
- a section numpydoc does not define, such as a block's ``States``,
  ``Inputs`` and ``Outputs`` (python-control's convention), as a bold label
  and a list of its entries (``name : meaning``), instead of a heading;
- a doctest outside an ``Examples`` section as a ``pycon`` code block;
- a paragraph of prose after the entries of a ``Parameters``-like section
  (numpydoc would read it as one more entry) under a ``Notes`` header.

Anything else passes through unchanged.
"""

from __future__ import annotations

import ast
import re
import textwrap

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")
_MATH_ROLE = re.compile(r":math:`([^`]+)`")
_RULE = re.compile(r"^ *=+( +=+)+ *$")
_UNDERLINE = re.compile(r"^ *-{3,} *$")
#: The section headers griffe's numpydoc parser knows (left as they are).
_NUMPYDOC_SECTIONS = {
    "parameters", "other parameters", "returns", "yields", "receives", "raises",
    "warns", "warnings", "see also", "notes", "references", "examples", "attributes",
    "functions", "methods", "classes", "modules", "type aliases", "type parameters"}


def _as_code(match):
    tilde, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


def _indent_of(line):
    return len(line) - len(line.lstrip(" "))


def _indented_block(lines, start, base):
    """The lines from `start` indented deeper than `base` (blank lines inside kept)."""
    end = start
    while end < len(lines) and (not lines[end].strip() or _indent_of(lines[end]) > base):
        end += 1
    while end > start and not lines[end - 1].strip():
        end -= 1
    return end


def _fenced(body_lines, indent, language):
    body = textwrap.dedent("\n".join(body_lines))
    pad = " " * indent
    return [f"{pad}```{language}", *(pad + line if line else "" for line in body.splitlines()),
            f"{pad}```"]


def _language(code):
    """``toml`` for a model-file excerpt, ``python`` where it parses, else ``text``."""
    if re.search(r"^\s*\[[\w.]+\]\s*(#.*)?$", code, re.MULTILINE):
        return "toml"
    try:
        ast.parse(code)
    except SyntaxError:
        return "text"
    return "python"


def _math_directive(lines, i, out):
    """``.. math::`` and its indented body -> a ``$$`` block."""
    base = _indent_of(lines[i])
    start = i + 1
    while start < len(lines) and lines[start].strip().startswith(":"):   # directive options
        start += 1
    end = _indented_block(lines, start, base)
    inline = lines[i].strip()[len(".. math::"):].strip()
    body = "\n".join(filter(None, [inline, textwrap.dedent("\n".join(lines[start:end])).strip()]))
    pad = " " * base
    out += [f"{pad}$$", *(pad + line for line in body.splitlines()), f"{pad}$$"]
    return end


def _literal_block(lines, i, out):
    """A paragraph ending in ``::``: its text, then the indented block fenced."""
    line = lines[i]
    base = _indent_of(line)
    text = line.rstrip()
    if text.strip() == "::":
        text = ""
    elif text.endswith(" ::"):
        text = text[:-3].rstrip()
    else:
        text = text[:-1]
    if text:
        out.append(text)
    start = i + 1
    while start < len(lines) and not lines[start].strip():
        start += 1
    if start >= len(lines) or _indent_of(lines[start]) <= base:
        return i + 1                      # no literal block after all
    end = _indented_block(lines, start, base)
    body = lines[start:end]
    out.append("")
    out += _fenced(body, base, _language(textwrap.dedent("\n".join(body))))
    return end


def _inline(text):
    """Roles and ``:math:`` in a piece of text, as Markdown."""
    return _ROLE.sub(_as_code, _MATH_ROLE.sub(lambda m: f"${m.group(1)}$", text))


def _open_code(cell):
    """Whether `cell` opens a ````code```` span that it does not close."""
    return cell.count("``") % 2 == 1


def _simple_table(lines, i, out):
    """A reST simple table starting at the rule on line `i` -> a Markdown table."""
    rule = lines[i]
    columns = [(m.start(), m.end()) for m in re.finditer(r"=+", rule)]
    rows, j, rules_seen = [], i + 1, 1
    while j < len(lines):
        if _RULE.match(lines[j]):
            rules_seen += 1
            j += 1
            # A table is rule, header, rule, rows, rule; stop after the last.
            if rules_seen == 3 or (j < len(lines) and not lines[j].strip()):
                break
            continue
        if not lines[j].strip():
            break
        cells = []
        for k, (begin, _) in enumerate(columns):
            stop = columns[k + 1][0] if k + 1 < len(columns) else None
            cells.append(lines[j][begin:stop].strip())
        # The markup of a cell is rewritten once the cell is cut out: roles
        # rewritten first would shorten a line and shift its later columns.
        cells = [_inline(cell) for cell in cells]
        if rows and _open_code(rows[-1][0]):
            # ``desired_entries`` / ``(t)``: a name too long for its column,
            # its code span closed on the next line, continues without a space.
            rows[-1] = [rows[-1][0] + cells[0]] + [
                f"{a} {b}".strip() for a, b in zip(rows[-1][1:], cells[1:])]
        elif rows and not cells[0]:      # a blank first column continues the row above
            rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], cells)]
        else:
            rows.append(cells)
        j += 1
    if not rows:
        out.append(rule)
        return i + 1
    pad = " " * _indent_of(rule)
    escape = lambda cell: cell.replace("|", "\\|")  # noqa: E731
    out.append(pad + "| " + " | ".join(escape(c) for c in rows[0]) + " |")
    out.append(pad + "|" + "|".join("---" for _ in columns) + "|")
    out += [pad + "| " + " | ".join(escape(c) for c in row) + " |" for row in rows[1:]]
    return j


#: Sections whose unindented lines are entries (``name : type``).
_ENTRY_SECTIONS = {"parameters", "other parameters", "returns", "yields", "receives",
                   "raises", "warns", "attributes"}


def _is_prose(lines, i):
    """Whether the paragraph at line `i` is sentences, not an entry such as ``x : float``.

    An entry's first line names it (``x : float``, ``x``) and its
    description is indented below; a sentence runs on at the same indent
    and ends with a full stop.
    """
    base = _indent_of(lines[i])
    end = i
    while end < len(lines) and lines[end].strip():
        if end > i and _indent_of(lines[end]) != base:
            return False
        end += 1
    text = " ".join(line.strip() for line in lines[i:end])
    return " : " not in lines[i] and text.endswith((".", ":")) and len(text.split()) >= 3


def _is_header(lines, i):
    return (i + 1 < len(lines) and lines[i].strip() and _UNDERLINE.match(lines[i + 1])
            and len(lines[i + 1].strip()) >= len(lines[i].strip()) - 1)


def _signal_section(lines, i, out):
    """``Inputs`` / ``-----`` and its ``name : meaning`` lines -> a label and a list."""
    base = _indent_of(lines[i])
    out += [" " * base + f"**{lines[i].strip()}**", ""]
    j = i + 2
    while j < len(lines) and not _is_header(lines, j):
        line = lines[j]
        if not line.strip():
            if j + 1 < len(lines) and lines[j + 1].strip() and _indent_of(lines[j + 1]) <= base \
                    and " : " not in lines[j + 1]:
                break                      # a paragraph after the list ends the section
            j += 1
            continue
        if _indent_of(line) <= base and " : " in line:
            name, _, meaning = line.strip().partition(" : ")
            out.append(" " * base + f"- `{name}`: {meaning}")
        else:
            out[-1] += " " + line.strip()  # a continuation of the entry above
        j += 1
    out.append("")
    return j


def _doctest(lines, i, out):
    """A ``>>>`` paragraph outside ``Examples`` -> a fenced ``pycon`` block."""
    base = _indent_of(lines[i])
    end = i
    while end < len(lines) and lines[end].strip():
        end += 1
    out += _fenced(lines[i:end], base, "pycon")
    return end


def rest_to_markdown(text):
    """Rewrite the reST constructs listed in the module docstring as Markdown."""
    lines = text.splitlines()
    out, i, in_fence, section, section_indent = [], 0, False, None, 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        if in_fence:
            out.append(line)
            i += 1
        elif _is_header(lines, i):
            section, section_indent = line.strip().lower(), _indent_of(line)
            if section in _NUMPYDOC_SECTIONS:
                out += lines[i:i + 2]
                i += 2
            else:
                i = _signal_section(lines, i, out)
        elif section in _ENTRY_SECTIONS and not lines[i - 1].strip() \
                and _indent_of(line) == section_indent and _is_prose(lines, i):
            pad = " " * section_indent
            out += [pad + "Notes", pad + "-----"]
            section = "notes"
        elif line.lstrip().startswith(">>>") and section != "examples" and \
                (i == 0 or not lines[i - 1].strip()):
            i = _doctest(lines, i, out)
        elif line.strip().startswith(".. math::"):
            i = _math_directive(lines, i, out)
        elif _RULE.match(line):
            i = _simple_table(lines, i, out)
        elif line.rstrip().endswith("::") and not line.lstrip().startswith(">>>"):
            i = _literal_block(lines, i, out)
        else:
            out.append(line)
            i += 1
    # Roles last, outside the tables (whose cells are rewritten as they are cut).
    return _inline("\n".join(out))


class SphinxRoles(griffe.Extension):
    """Rewrite every docstring griffe loads from reST/Sphinx markup to Markdown."""

    def on_instance(self, *, obj, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = rest_to_markdown(obj.docstring.value)
