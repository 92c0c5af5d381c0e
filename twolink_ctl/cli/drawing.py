"""The figures the commands write, one file at a time, as tasks for their workers.

Each ``draw_*`` function writes one part of a run's figures and returns the
:class:`~twolink_ctl.cli.output.FileWriter` that says what it wrote and
what it could not (a figure that cannot be written costs that file, and
the others are still tried); :func:`drawing_tasks` lists the parts of one
law's simulation.  A worker gets a result without its law and the law's
:func:`~twolink_ctl.cli.common.law_spec`, and finds the law again
(:func:`~twolink_ctl.cli.common.with_law`).  ``options`` is the simulate
command's :class:`~twolink_ctl.cli.simulate.FileOptions`.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from .common import with_law
from .output import FileWriter

__all__ = ["save_figure", "draw_figures", "draw_gif", "draw_comparison",
           "draw_analysis_figures", "drawing_tasks"]


def save_figure(writer, make, path, fmt):
    """Draw ``make()`` and write it to `path` through `writer` (a failure is noted)."""
    from .. import plotting

    return writer(path, lambda target: plotting.save_figure(make(), target, format=fmt))


def draw_figures(law, result, out, options, names=None):
    """Write figures `names` (default: all) of one law's run; returns their FileWriter."""
    from .. import plotting

    result = with_law(law, result)
    writer = FileWriter()
    with _figures_for(options):
        for suffix in plotting.figures_of(result, names):
            figure = plotting.figure_function(suffix)
            log = {"log": True} if suffix == "errors" and options.log_errors else {}
            save_figure(writer, lambda figure=figure, log=log: figure(result, **log),
                        Path(out) / f"{result.law.name}_{suffix}.{options.format}",
                        options.format)
    return writer


def draw_gif(law, result, out):
    """Write ``LAW_arm.gif`` of one law's run; returns its FileWriter."""
    from ..plotting import save_arm_gif

    result = with_law(law, result)
    writer = FileWriter()
    writer(Path(out) / f"{result.law.name}_arm.gif", lambda path: save_arm_gif(result, path))
    return writer


def draw_comparison(laws, results, out, options):
    """Write ``comparison_errors.FMT`` of several runs (`laws`: theirs, or how to find
    them, in order); returns its FileWriter."""
    from .. import plotting

    results = [with_law(law, result) for law, result in zip(laws, results, strict=True)]
    writer = FileWriter()
    with _figures_for(options):
        save_figure(writer, lambda: plotting.comparison_errors_figure(
            results, log=options.log_errors or None),
            Path(out) / f"comparison_errors.{options.format}", options.format)
    return writer


def draw_analysis_figures(law, result, out, fmt, names=None):
    """Write analysis figures `names` (default: all) of `result`; returns their FileWriter."""
    from .. import plotting

    result = with_law(law, result)
    writer = FileWriter()
    for name in plotting.analysis_figure_names(result) if names is None else names:
        writer(Path(out) / f"{result.law.name}_{name}.{fmt}",
               lambda path, name=name: plotting.save_analysis_figures(
                   result, path.parent, fmt=fmt, names=[name]))
    return writer


def drawing_tasks(law, result, out, options, groups=1):
    """The files still to draw for one law's run: ``[(callable, args), ...]``.

    The GIF first (it takes longest), then the figures in `groups` parts
    of about equal cost (:func:`~twolink_ctl.plotting.figure_groups`).
    """
    tasks = [(draw_gif, (law, result, out))] if options.animate else []
    if options.plots:
        from .. import plotting

        parts = plotting.figure_groups(groups) if groups > 1 else [None]
        if groups > 1 and result.states:   # the controller's own states, with the first part
            parts[0] = list(parts[0]) + ["states"]
        tasks += [(draw_figures, (law, result, out, options, part)) for part in parts]
    return tasks


def _figures_for(options):
    """pyplot's figures for ``--show`` (``plt.show()`` opens them), else plain ones."""
    from .. import plotting

    return plotting.pyplot_figures() if options.keep_open else contextlib.nullcontext()
