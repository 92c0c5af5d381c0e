"""What every lesson script shares: its command line, where figures go, its numbers.

Not a lesson itself (the test suite runs every ``examples/*.py`` whose name
does not start with ``_``).  Each lesson calls :func:`arguments` first, so
that matplotlib is headless unless ``--show`` is given, writes figures with
:func:`save`, keeps the numbers its page quotes with :func:`record`, and
ends with :func:`finish`, which writes them to ``DIR/numbers.json`` and
lists every file written.
"""

from __future__ import annotations

import argparse
import json
import math
import textwrap
from pathlib import Path

import matplotlib


def arguments(doc, name, tf=10.0, extra=None):
    """Parse ``--out DIR --tf SECONDS --format EXT --show`` for one lesson.

    Parameters
    ----------
    doc : str
        The lesson's docstring; its first line is the ``--help`` text.
    name : str
        The lesson's name; figures go to ``results/examples/NAME`` by default.
    tf : float
        Default final time [s] (the lesson's own; a test may shorten it).
    extra : callable, optional
        ``extra(parser)`` adds the lesson's own options.
    """
    parser = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results", "examples", name),
                        metavar="DIR", help="folder for the figures "
                        f"(default: results/examples/{name})")
    parser.add_argument("--tf", type=float, default=tf, metavar="SECONDS",
                        help=f"final time of the simulations [s] (default {tf:g})")
    parser.add_argument("--format", default="png", choices=("png", "svg", "pdf"),
                        help="figure file format (default png)")
    parser.add_argument("--show", action="store_true",
                        help="also open the figures in windows")
    if extra is not None:
        extra(parser)
    args = parser.parse_args()
    if args.tf <= 0:
        parser.error(f"--tf must be > 0, got {args.tf:g}")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} exists and is not a folder")
    if not args.show:
        matplotlib.use("Agg")      # headless: no window, no display needed
    args.out.mkdir(parents=True, exist_ok=True)
    args.written = []
    args.numbers = {}
    return args


def record(args, name, value, fmt=".2e"):
    """Keep `value` under `name` for the lesson's page; return it formatted.

    The page quotes it as ``{{ LESSON.NAME }}`` (see ``docs/hooks.py``), so the
    prose shows the number this run computed, formatted as printed.
    """
    text = format(value, fmt) if isinstance(value, (int, float)) or hasattr(value, "__float__") \
        else str(value)
    number = float(value) if hasattr(value, "__float__") else None
    args.numbers[name] = {"text": text,
                          "value": number if number is None or math.isfinite(number) else str(number)}
    return text


def save(fig, args, stem):
    """Write `fig` as ``DIR/STEM.FORMAT``; close it unless windows are wanted."""
    import matplotlib.pyplot as plt

    from twolink_ctl.plotting import save_figure

    path = save_figure(fig, args.out / f"{stem}.{args.format}")
    args.written.append(path.name)
    if not args.show:
        plt.close(fig)
    return path


def save_run_figures(result, args, names=None):
    """The original's seven figures of one run (and its summary page)."""
    import contextlib

    from twolink_ctl import plotting

    # With --show they are pyplot's figures, so that plt.show() opens them.
    with plotting.pyplot_figures() if args.show else contextlib.nullcontext():
        for suffix, make in plotting.FIGURES.items():
            if names is None or suffix in names:
                save(make(result), args, f"{result.law.name}_{suffix}")


def finish(args):
    """Write ``numbers.json``, list what was written, open the windows if ``--show``."""
    if args.numbers:
        (args.out / "numbers.json").write_text(json.dumps(args.numbers, indent=1) + "\n")
        args.written.append("numbers.json")
    print(f"\nfiles written to {args.out}/:")
    print(textwrap.fill(", ".join(args.written), width=78, initial_indent="  ",
                        subsequent_indent="  ", break_on_hyphens=False))
    if args.show:
        import matplotlib.pyplot as plt
        plt.show()


def pair(values, unit, fmt=".3e"):
    """``"1.234e-04, 5.678e-04 unit"``: one number per joint, joint 1 first."""
    return (", ".join(format(float(v), fmt) for v in values) + f" {unit}").rstrip()
