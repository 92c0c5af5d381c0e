"""Where a command talks: :class:`Console`, :class:`Table`, :class:`ProgressBar`.

Results go to standard output, everything else (warnings, errors, the
progress bar) to standard error, so that ``> file`` keeps only the results.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass
from typing import Callable

# One way of writing a number, for the terminal, the Markdown report and
# the docs alike.
from ..report.text import format_number

__all__ = ["Console", "Column", "Table", "ProgressBar", "format_number", "laws_progress",
           "silence_stdout"]


@dataclass(frozen=True)
class Column:
    """One column of a :class:`Table`: its two heading lines (``"|tau1|"``,
    ``"[N m]"``), the room for a typical cell (a wider one pushes the rest of
    its line to the right, never into the next column), ``cell(row) -> str``,
    and whether it is left-aligned (text) rather than right-aligned (numbers).
    """

    heading: str
    unit: str
    width: int
    cell: Callable
    left: bool = False


class Table:
    """A terminal table printed row by row, as results come in.

    Cells are separated by at least one space at any magnitude
    (``1.11e-16`` never runs into ``2.898e+04``).

    Examples
    --------
    >>> table = Table([Column("law", "", 4, str, left=True),
    ...                Column("x", "[m]", 6, lambda r: format_number(len(r) * 1e-300))])
    >>> print(table.header()); print(table.row("ct")); print(table.row("pid"))
    law       x
             [m]
    ct    2e-300
    pid   3e-300
    """

    def __init__(self, columns):
        self.columns = list(columns)

    def _line(self, cells):
        return " ".join(f"{text:<{c.width}}" if c.left else f"{text:>{c.width}}"
                        for c, text in zip(self.columns, cells)).rstrip()

    def header(self):
        """The two heading lines."""
        return "\n".join((self._line([c.heading for c in self.columns]),
                          self._line([c.unit for c in self.columns])))

    def row(self, item):
        """One line for `item`."""
        return self._line([str(c.cell(item)) for c in self.columns])


class ProgressBar:
    """A one-line bar on a terminal: how far the simulated time has come.

    It stays invisible for the first `delay` seconds (default
    :attr:`DELAY`: a short run needs no bar), is drawn on `stream` (standard
    error) only when it is `enabled` (by default: when that is a terminal),
    and at most every `interval` seconds of `clock`.
    """

    #: Default `delay` [s]: a run shorter than this shows no bar.
    DELAY = 1.0

    def __init__(self, stream=None, delay=None, interval=0.1, clock=time.monotonic,
                 enabled=None):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = _is_terminal(self.stream) if enabled is None else enabled
        self.delay = self.DELAY if delay is None else delay
        self.interval, self.clock = interval, clock
        self.started, self._drawn_at, self.visible = clock(), None, False

    def restart(self):
        """Count the delay from now (the start of the long part of a command)."""
        self.started = self.clock()

    def update(self, fraction, label=""):
        """Show `fraction` (0 to 1) done, with `label` after the bar."""
        now = self.clock()
        if not self.enabled or now - self.started < self.delay or \
                (self._drawn_at is not None and now - self._drawn_at < self.interval):
            return
        self._drawn_at = now
        fraction = min(max(float(fraction), 0.0), 1.0) if math.isfinite(fraction) else 0.0
        columns = shutil.get_terminal_size((80, 24)).columns
        text = f" {100 * fraction:3.0f}%  {label}"
        width = max(10, min(40, columns - len(text) - 4))
        filled = int(round(width * fraction))
        line = f"[{'#' * filled}{'.' * (width - filled)}]{text}"[:max(columns - 1, 1)]
        self._write(f"\r{line}\x1b[K")
        self.visible = True

    def clear(self):
        """Erase the bar (before other text goes to the terminal)."""
        if self.visible:
            self._write("\r\x1b[K")
            self.visible = False
            self._drawn_at = None

    def _write(self, text):
        with contextlib.suppress(OSError, ValueError):
            self.stream.write(text)
            self.stream.flush()


def _is_terminal(stream):
    try:
        return stream.isatty()
    except (AttributeError, ValueError, OSError):
        return False


class Console:
    """A command's voice: results on stdout, the rest on stderr.

    `prog` (the command's name) begins its warnings and errors; `quiet`
    prints nothing but errors (no results, warnings or progress bar).  A
    closed standard output (``... | head``) silences the results but
    does not stop the run; a closed standard error (a terminal that hung
    up) silences everything.
    """

    def __init__(self, prog, quiet=False):
        self.prog, self.quiet = prog, quiet
        self.progress = ProgressBar(enabled=False if quiet else None)

    def say(self, text=""):
        """One result line on stdout."""
        if self.quiet:
            return
        self.progress.clear()
        try:
            print(text, flush=True)
        except BrokenPipeError:
            silence_stdout()
        except (OSError, ValueError):
            pass

    def wrote(self, writer, folder, started):
        """The closing line of a command: ``wrote N files to FOLDER/ in S s``.

        `writer` is the run's :class:`~twolink_ctl.cli.output.FileWriter`,
        `started` the :func:`time.perf_counter` at the start of the work.
        """
        count = len(writer.written)
        self.say(f"wrote {count} file{'s' if count != 1 else ''} to {folder}{os.sep} in "
                 f"{time.perf_counter() - started:.1f} s")

    def warn(self, *texts):
        """``prog: warning: text`` on stderr, one line per text."""
        for text in texts if not self.quiet else ():
            self.line(f"{self.prog}: warning: {text}")

    def error(self, *texts):
        """``prog: error: text`` on stderr (also when quiet), one line per text."""
        for text in texts:
            self.line(f"{self.prog}: error: {text}")

    def line(self, text):
        """`text` on stderr; nothing if stderr is gone (a terminal that hung up)."""
        self.progress.clear()
        with contextlib.suppress(OSError, ValueError):
            print(text, file=sys.stderr, flush=True)


def silence_stdout():
    """Point stdout at /dev/null: the reader went away, the run goes on."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def laws_progress(console, laws):
    """``show(fractions)`` for the progress bar of a command that runs `laws`.

    `fractions` are each law's share done (0 to 1): one law is named; of
    several, how many are done and which are running.
    """
    def show(fractions):
        done = sum(f >= 1.0 for f in fractions)
        if len(laws) == 1:
            label = f"law {laws[0].name}"
        else:
            running = [law.name for law, f in zip(laws, fractions) if 0 < f < 1]
            label = f"{done} of {len(laws)} laws done" + \
                (f"; running {', '.join(running)}" if running else "")
        console.progress.update(sum(fractions) / len(fractions), label)
    return show
