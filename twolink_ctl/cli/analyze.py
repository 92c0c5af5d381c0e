"""``python -m twolink_ctl.analyze``: linearise laws, print a report, write files.

Linearises the closed loop of each law asked for (by default every
registered law) with :mod:`twolink_ctl.analysis`, prints a report (poles,
margins, the Ki limit where a law has integral action, a verdict line per
law) and writes, per law, ``LAW_analysis.json``, ``LAW_analysis.md`` and
the analysis figures, plus ``run.json``.  Also installed as
``twolink-analyze``.  Exit statuses are those of
:mod:`twolink_ctl.cli.stop`; an unstable gain set is a result, not an
error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

from .. import analysis, report
from ..files import write_text
from ..laws import get_law
from . import common
from .console import Console, laws_progress
from .drawing import draw_analysis_figures
from .output import FileWriter
from .stop import UsageError
from .workers import default_jobs, figure_count, pool_size, results_in_stages

__all__ = ["build_parser", "main", "write_reports", "MAX_TIMES", "MAX_POINTS"]

#: Upper bound on ``--times``: each frozen time is one linearisation and
#: one margin computation, about 10 ms for pid (measured: 50 to 400 times
#: added 3.1 s); 2000 take some 20 s, beyond that a run only grows longer.
MAX_TIMES = 2000

#: Upper bound on how many ``--at`` rest points one run analyses.
MAX_POINTS = 50

_EXAMPLES = """\
examples:
  python -m twolink_ctl.analyze
      every law on Lewis Example 3.4-1; reports and figures in results/analysis/
  python -m twolink_ctl.analyze --law pid --ki 2500
      an integral gain above Kp*Kv = 2000: reported as unstable, with its poles
  python -m twolink_ctl.analyze --law ct --at 0.5 1.0 --out ct-analysis
      law 1, with the loop margins also at rest at q = (0.5, 1.0) rad

files written into DIR, for each law LAW (ct, ct-gravity, pd-gravity, pid, pd, ...):
  LAW_analysis.json   law, gains, times, poles (per time, [re, im] pairs),
                      max_real_part, min_damping, stable, margins (rest point),
                      margins_along_trajectory (min, max), and for laws with
                      integral action ki_limit_routh_hurwitz,
                      ki_limit_linearized; infinite values are the string
                      "inf", missing ones "nan"
  LAW_analysis.md     the same as a report with tables and a verdict
  LAW_poles, LAW_bode, LAW_nyquist, LAW_margins, pid_ki_sweep  figures
and run.json (scenario, laws, versions, command line, status).  Other files
in DIR are left alone; one run at a time may write into DIR.

exit status: 0 success (also for an unstable gain set: that is the
result); 1 a file that could not be written or an analysis that failed;
2 bad usage or input (nothing written); 130 interrupted (Ctrl-C),
143 terminated (SIGTERM), 129 hung up (SIGHUP).
"""


def build_parser(prog=None):
    """The argument parser of the command line."""
    parser = argparse.ArgumentParser(
        prog=prog or common.program_name("twolink-analyze", "twolink_ctl.analyze"),
        usage="%(prog)s [--law LAW] [options]",
        description="Linearise the two-link arm's closed loop under a "
                    "computed-torque law (Lewis, Abdallah & Dawson, Example "
                    "3.4-1): closed-loop poles along the reference and at "
                    "rest, gain, phase and disk margins at the joint "
                    "torques, and for laws with integral action the limit "
                    "Ki < Kp*Kv three ways.",
        epilog=_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_law_argument(parser)
    common.add_scenario_arguments(parser)
    group = parser.add_argument_group("analysis")
    group.add_argument("--times", type=common.bounded_whole_argument(1, MAX_TIMES),
                       default=analysis.DEFAULT_TIMES, metavar="N",
                       help="frozen times along the reference (one cycle, or "
                            f"its horizon), from 1 to {MAX_TIMES} "
                            f"(default {analysis.DEFAULT_TIMES})")
    group.add_argument("--at", type=common.number_argument, nargs=2, action="append",
                       metavar=("Q1", "Q2"),
                       help="also give the loop margins at rest at q = (Q1, Q2) "
                            f"[rad]; may be repeated, up to {MAX_POINTS} times")
    group.add_argument("--simulation-check", action=argparse.BooleanOptionalAction,
                       default=True,
                       help="for laws with integral action: simulate the "
                            "nonlinear arm at 0.8 and 1.25 x Kp*Kv over --tf "
                            "seconds (default: on; a few seconds)")
    output = common.add_output_arguments(parser, os.path.join("results", "analysis"),
                                         figures_help="write the JSON and Markdown "
                                                      "reports only, no figures")
    output.add_argument("--jobs", "-j", type=common.bounded_whole_argument(1, 256),
                        metavar="N",
                        help="laws analysed and figures drawn at the same time, in N "
                             "processes (default: one per CPU; 1: one after another)")
    return parser


# -- what is written -------------------------------------------------------------

def write_reports(result, out, figures=(), write=None):
    """``LAW_analysis.json`` and ``LAW_analysis.md``, each written atomically.

    `figures` (paths in `out`) are shown at the end of the Markdown report.
    `write` is a :class:`~twolink_ctl.cli.output.FileWriter` (by default
    one of its own); returns the paths written.
    """
    write = write or FileWriter()
    name = result.law.name
    json_path, md_path = Path(out) / f"{name}_analysis.json", Path(out) / f"{name}_analysis.md"
    # allow_nan=False: a NaN or infinity that escaped json_number is a bug
    # to raise here, not an invalid file to hand over.
    text = json.dumps(result.to_json_dict(), indent=2, allow_nan=False)
    markdown = result.to_markdown(figures=[Path(f).name for f in figures])
    written = []
    for path, content in ((json_path, text + "\n"), (md_path, markdown)):
        if write(path, lambda target, content=content: write_text(target, content)):
            written.append(path)
    return written


def analyse_law(law, scenario, times, at, simulation_check, progress=None):
    """The analysis of one law: ``(result, error, notes)``, in this process or a worker.

    With `simulation_check`, a law with integral action is also simulated
    at its Ki limit (else :func:`check_law` can do it afterwards).
    `result` is None if the analysis failed, and `error` then says why in
    one line; `notes` are the first lines of the warnings it gave.  In a
    worker `law` is how to find the law (:func:`~twolink_ctl.cli.common.law_spec`)
    and the result comes back without it, for the caller to attach its own.
    """
    law_object = get_law(law)
    return _attempted(law, law_object, lambda: analysis.analyze(
        law_object, scenario, times=times, at=at,
        simulation=simulation_check and law_object.integral_action, simulation_tf=scenario.tf))


def check_law(law, result, out, fmt, figure):
    """The simulation check of one law's analysis, and the figure that shows it.

    Two runs of the law at its Ki limit times 0.8 and 1.25
    (:func:`~twolink_ctl.analysis.with_simulation_checks`), made beside the
    other figures of the law.  Returns ``(result, error, notes, writer)``:
    the first three as :func:`analyse_law` gives them, the result now with
    its checks; `writer` says what was written of the ``ki_sweep`` figure
    (with `figure`), which marks them.
    """
    law_object = get_law(law)
    checked = common.with_law(law, result)
    checked, error, notes = _attempted(law, law_object, lambda: analysis.with_simulation_checks(
        checked, checked.scenario.tf))
    writer = FileWriter()
    if checked is not None and figure:
        writer = draw_analysis_figures(law, checked, out, fmt, ["ki_sweep"])
    return checked, error, notes, writer


def _attempted(law, law_object, analyse):
    """``(result, error, notes)`` of ``analyse()``: a failure in one line, warnings as notes."""
    result = error = None
    with common.warnings_for_users() as caught:
        try:
            result = common.without_law(law, analyse())
        except Exception as err:  # noqa: BLE001 - numerical failures, a law's own bug
            error = common.failure(law_object, "analysis", err)
    return result, error, common.warning_lines(caught)


#: The share of one law's work that is its analysis, when its figures are
#: drawn too (for the progress bar).
_ANALYSIS_SHARE = 0.35


def run_command(args, parser, argv):
    """The body of the command: check, analyse, print, write."""
    console = Console(parser.prog, args.quiet)
    scenario, laws, notes = common.checked_input(args)
    at = [tuple(q) for q in (args.at or [])]
    if len(at) > MAX_POINTS:
        raise UsageError(f"--at is given {len(at)} times; at most {MAX_POINTS} rest points "
                         "per run")
    console.warn(*notes)
    verdicts, digital = {}, {}

    def details(names, status):
        found = {"times": args.times, "at": [list(q) for q in at],
                 "simulation_check": bool(args.simulation_check),
                 "verdicts": verdicts, "files": names}
        return {"analysis": found | ({"digital": digital} if digital else {})}

    with common.output_run(console, parser, argv, args, scenario, laws, details) as out:
        if not args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
        jobs, groups = pool_size(args.jobs or default_jobs(), len(laws),
                                 figure_count(not args.no_plots, "FIGURE_NAMES"))
        parallel = jobs > 1
        # With fewer laws than workers, a worker would wait while a law's
        # simulation check runs: it is made beside the figures instead.
        apart = parallel and len(laws) < jobs and args.simulation_check
        tasks = [(common.law_spec(law) if parallel else law, common.scenario_for(law, scenario),
                  args.times, at, args.simulation_check and not apart) for law in laws]
        checked = [apart and law.integral_action for law in laws]

        def follow_up(index, outcome):
            result, spec = outcome[0], tasks[index][0]
            if result is None:
                return []
            # The simulation check first: it takes longest, and its figure
            # (ki_sweep, which marks the runs) is drawn after it.
            later = [(check_law, (spec, result, out.path, args.format, not args.no_plots))
                     ] if checked[index] else []
            if args.no_plots:
                return later
            from .. import plotting

            names = [name for name in plotting.analysis_figure_names(result)
                     if not (checked[index] and name == "ki_sweep")]
            parts = plotting.analysis_figure_groups(result, groups, names) if groups > 1 \
                else [names]
            return later + [(draw_analysis_figures, (spec, result, out.path, args.format, part))
                            for part in parts]

        started = time.perf_counter()
        console.progress.restart()
        with results_in_stages(analyse_law, tasks, follow_up, jobs, draws=not args.no_plots,
                               progress=laws_progress(console, laws),
                               first_share=1.0 if args.no_plots else _ANALYSIS_SHARE,
                               reducers=_state_space_reducer()) as outcomes:
            for law, is_checked, ((result, error, law_notes), writers) in zip(laws, checked,
                                                                                outcomes):
                if is_checked and result is not None:   # check_law's value comes first
                    (result, error, check_notes, writer), *writers = writers
                    law_notes, writers = law_notes + check_notes, [writer, *writers]
                _report_law(console, out, law, result, error, law_notes, writers, verdicts)
        console.progress.clear()
        if scenario.sample_period is not None:
            for law in laws:
                digital[law.name] = _digital_report(console, law,
                                                    common.scenario_for(law, scenario),
                                                    args.simulation_check)
        status = common.finish(console, out, len(out.writer.problems))
    console.wrote(out.writer, out.path, started)
    return common.exit_status(status)


def _digital_report(console, law, scenario, simulate):
    """The sampled loop at rest and the largest stable period, printed; its record."""
    from ..analysis.sampling import linearize_sampled, sample_period_limits

    period, delay = scenario.sample_period, scenario.compute_delay
    linear = linearize_sampled(law, scenario, period, delay)
    limits = sample_period_limits(law, scenario, delay, simulate=simulate)
    shown = ", ".join(f"{how.replace('_', ' ')} {report.format_number(value)} s"
                      for how, value in limits.items() if value is not None)
    largest = report.format_number(linear.magnitudes[0])
    console.say(f"law {law.name}, digital (T = {report.format_number(period)} s, delay "
                f"{delay}): discrete poles at rest up to |z| = {largest} "
                f"({'stable' if linear.stable else 'UNSTABLE'}); largest stable T: {shown}")
    return {"sample_period": period, "compute_delay": delay, "stable": linear.stable,
            "pole_magnitudes": [float(m) for m in linear.magnitudes],
            "largest_stable_period": limits}


def _report_law(console, out, law, result, error, notes, writers, verdicts):
    """Print one law's report, write its reports, and note its outcome in the run."""
    for note in notes:
        # Warnings of a worker come back as text: say them as this process' own.
        warnings.warn(note, stacklevel=1)
    problems = len(out.writer.problems)
    figures = []
    for writer in writers:   # also of a law whose simulation check then failed
        out.writer.extend(writer)
        figures += writer.written
    if result is None:
        console.error(error)
    else:
        result = common.with_law(law, result)
        write_reports(result, out.path, _in_order(figures, law), out.writer)
        verdicts[law.name] = {"stable": bool(result.stable), "verdict": result.verdict}
        console.say(report.terminal_report(result))
        console.say()
    console.error(*out.writer.problems[problems:])
    failed = result is None or out.writer.problems[problems:]
    out.outcome(law.name, "failed" if failed else "ok", error)


def _in_order(figures, law):
    """Figure paths of `law` in the order of :data:`~twolink_ctl.plotting.FIGURE_NAMES`."""
    from ..plotting import FIGURE_NAMES

    order = {name: k for k, name in enumerate(FIGURE_NAMES)}
    return sorted(figures, key=lambda path: order.get(Path(path).stem[len(law.name) + 1:],
                                                      len(order)))


def _state_space_reducer():
    """How state-space systems travel between this command's processes.

    python-control's :class:`~control.StateSpace` holds functions made on
    the fly, which cannot be pickled; an analysis holds several.  Each
    travels as its matrices and signal names instead, rebuilt on arrival.
    """
    import control

    return {control.StateSpace: _reduce_state_space}


def _reduce_state_space(system):
    return _state_space, (system.A, system.B, system.C, system.D, system.dt,
                          system.input_labels, system.output_labels, system.state_labels,
                          system.name)


def _state_space(a, b, c, d, dt, inputs, outputs, states, name):
    import control

    return control.ss(a, b, c, d, dt, inputs=inputs, outputs=outputs, states=states,
                      name=name)


def main(argv=None):
    """Run the command line with `argv` (default ``sys.argv[1:]``); its exit status.

    The warnings of the analysis (python-control's, say) are said at the
    end, one line each.
    """
    return common.command_main(build_parser, run_command, argv, report_warnings=True)


if __name__ == "__main__":
    sys.exit(main())
