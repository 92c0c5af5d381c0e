"""``python -m twolink_ctl.simulate``: simulate laws, print a table, write files.

Simulates the closed loop of each law asked for (by default every
registered law) on a scenario, prints a summary table, and writes into a
folder: per law the CSV of the run, the original MATLAB solution's seven
figures (corrected), a one-page summary and, with ``--animate``, a GIF of
the arm; with several laws their errors compared, as a figure and a table;
and ``run.json``, which reruns the lot.  Also installed as
``twolink-simulate``.  Run it with ``--help`` for the options; exit
statuses are those of :mod:`twolink_ctl.cli.stop`.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import report, simulation
from ..errors import SimulationError
from ..files import write_csv
from ..laws import get_law
from ..sweeps import metric_columns
from . import common
from .console import Column, Console, Table, format_number, laws_progress
from .drawing import draw_comparison, drawing_tasks
from .output import FileWriter
from .stop import UsageError, stops_at_once
from .workers import default_jobs, figure_count, pool_size, results_in_stages

__all__ = ["build_parser", "main", "COMPARISON_COLUMNS", "comparison_rows",
           "write_comparison_csv", "summary_table", "simulate_law", "LawOutcome"]

#: Columns of ``comparison.csv``, one row per law (errors [rad], torques
#: [N m], wall time [s]).
COMPARISON_COLUMNS = (
    "law", "max_error", "max_error_last_half", "rms_error", "final_error",
    "peak_torque1", "peak_torque2", "method", "rtol", "atol", "nfev",
    "wall_time", "diverged_at",
)

_DESCRIPTION = """\
Simulate the two-link planar elbow arm under computed-torque control
(Lewis, Abdallah & Dawson, Control of Robot Manipulators, Example 3.4-1):
print a summary table, and write CSV files and figures into a folder.
A run.json in that folder records the run, so that it can be repeated."""

_EXAMPLES = """\
examples:
  python -m twolink_ctl.simulate
      every law on Lewis Example 3.4-1; figures and CSV files in results/
  python -m twolink_ctl.simulate --law pid --ki 2500 --animate
      an integral gain above Kp*Kv = 2000: a warning, then the arm winds up
      until the run stops (exit status 1), and a GIF of it
  python -m twolink_ctl.simulate --law ct --matlab-ode23 --format pdf --out ode23
      law 1 with the original MATLAB solution's ode23 settings, figures as PDF
  python -m twolink_ctl.simulate --law my_law.py:law --trajectory circle
      a law of your own (a twolink_ctl.Law named law in my_law.py), the tool
      running round a circle
  python -m twolink_ctl.simulate --model results/run.json --out rerun
      the run recorded in results/run.json again (same scenario and laws)

files written into DIR, for each law LAW (ct, ct-gravity, pd-gravity, pid, pd, ...):
  LAW.csv                 t, q1, q2, dq1, dq2, q1d, q2d, e1, e2, tau1, tau2
                          (pid adds eps1, eps2); SI units: s, rad, rad/s, N m
  LAW_angles, LAW_velocities, LAW_phase, LAW_tool_desired, LAW_tool_path,
  LAW_torques, LAW_errors
                          the original MATLAB solution's seven figures, in --format
  LAW_summary             one page: angles, error, torques, tool path
  LAW_arm.gif             the arm moving (with --animate)
with several laws also comparison_errors (figure) and comparison.csv (the
table), and always run.json (scenario, laws, versions, command line, and
status: ok, diverged, failed or interrupted; give it to --model to rerun).
Other files in DIR are left alone; one run at a time may write into DIR.

summary table, one row per law: the largest tracking error |e| [rad] after
the transient (over the second half of the run), the RMS and the final
error [rad], the peak torque of each joint [N m], the solver, its number of
right-hand side evaluations and its wall time [s].  A run that takes longer
than a second shows a progress bar on the terminal.

exit status: 0 success; 1 a run diverged, failed or used up --max-steps
(what was computed is still written); 2 bad usage or input (nothing
written); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM), 129 hung up
(SIGHUP): workers stopped, temporary files removed, run.json says so.
"""


def build_parser(prog=None):
    """The argument parser of the command line."""
    parser = argparse.ArgumentParser(
        prog=prog or common.program_name("twolink-simulate", "twolink_ctl.simulate"),
        usage="%(prog)s [--law LAW] [options]",
        description=_DESCRIPTION,
        epilog=_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    common.add_law_argument(parser)
    common.add_scenario_arguments(parser)
    output = common.add_output_arguments(
        parser, "results", figures_help="no figures: only the CSV files, run.json "
                                        "and, with --animate, the GIF")
    output.add_argument("--log-errors", action="store_true",
                        help="tracking errors as |e| [rad] on a log scale, in "
                             "LAW_errors and comparison_errors")
    output.add_argument("--animate", action="store_true",
                        help="also write LAW_arm.gif, the arm moving "
                             "(10 frames per simulated second, about 3 s of "
                             "rendering per 10 s run)")
    output.add_argument("--show", action="store_true",
                        help="open the figures in windows at the end "
                             "(default: only write them)")
    output.add_argument("--jobs", "-j", type=common.bounded_whole_argument(1, 256),
                        metavar="N",
                        help="laws simulated and figures drawn at the same time, in "
                             "N processes, also for one law (default: one per CPU; "
                             "1: one after another, in this process)")
    return parser


# -- the summary table ------------------------------------------------------------

def _metric(key, index=None, form=report.format_scientific):
    def cell(result):
        value = result.metrics()[key]
        return form(value if index is None else value[index])
    return cell


#: The summary table: what a student reads first is the error after the
#: transient; the whole run's max |e| is the initial error, and is left
#: to comparison.csv.
_COLUMNS = (
    Column("law", "", 10, lambda r: r.law.name, left=True),
    Column("max |e|", "2nd half", 9, _metric("max_error_last_half")),
    Column("RMS e", "[rad]", 9, _metric("rms_error")),
    Column("final|e|", "[rad]", 9, _metric("final_error")),
    Column("|tau1|", "[N m]", 9, _metric("peak_torque", 0, report.format_fixed)),
    Column("|tau2|", "[N m]", 9, _metric("peak_torque", 1, report.format_fixed)),
    Column("solver", "", 6, lambda r: r.scenario.method),
    Column("RHS", "calls", 7, lambda r: str(r.nfev)),
    Column("wall", "[s]", 6, lambda r: f"{r.wall_time:.2f}"),
)


def summary_table(laws=()):
    """The summary :class:`~twolink_ctl.cli.console.Table`, one row per result.

    The first column is as wide as the longest name among `laws`.
    """
    width = max([_COLUMNS[0].width] + [len(law.name) for law in laws])
    return Table([dataclasses.replace(_COLUMNS[0], width=width), *_COLUMNS[1:]])


def _row(table, result):
    line = table.row(result)
    if result.status == "diverged":
        line += f"  diverged at t = {result.diverged_at:.3g} s"
    elif result.status == "stopped":
        line += f"  stopped at t = {_stopped_at(result):.3g} s (--max-steps)"
    elif result.status == "unstable":
        line += "  unstable: its error grows"
    return line


def _stopped_at(result):
    """Where the solver stopped, which may be before the first sample after t = 0."""
    return result.t[-1] if result.stopped_at is None else result.stopped_at


def torque_limit_line(result):
    """How hard the torque limit bit, in one line (None without a limit).

    The table's torques are the applied ones; this adds the commanded peak
    and the share of the run each joint spent at its limit.
    """
    if result.tau_cmd is None:
        return None
    limits = result.scenario.tau_max
    cut = np.abs(result.tau_cmd) > np.asarray(limits)[:, None]
    peaks = np.abs(result.tau_cmd).max(axis=1)
    joints = "; ".join(
        f"joint {j + 1}: limit {format_number(limits[j])} N m, commanded up to "
        f"{format_number(peaks[j])}, limited {100 * cut[j].mean():.0f} % of the time"
        for j in range(2))
    return f"  {result.law.name} torque limit ({joints})"


def comparison_rows(results):
    """``comparison.csv`` as a list of dicts, one per law (:data:`COMPARISON_COLUMNS`)."""
    return [{"law": r.law.name, **metric_columns(r), "method": r.scenario.method,
             "rtol": r.scenario.rtol, "atol": r.scenario.atol, "nfev": r.nfev,
             "wall_time": round(r.wall_time, 4),
             "diverged_at": "" if r.diverged_at is None else r.diverged_at} for r in results]


def write_comparison_csv(results, path):
    """Write the summary of `results` to `path` (atomically)."""
    write_csv(path, COMPARISON_COLUMNS,
              ([row[name] for name in COMPARISON_COLUMNS] for row in comparison_rows(results)))
    return Path(path)


# -- one law ------------------------------------------------------------------------

@dataclass(frozen=True)
class FileOptions:
    """What to write for each law (picklable, for the workers)."""

    format: str = "png"
    plots: bool = True
    log_errors: bool = False
    animate: bool = False
    keep_open: bool = False   # --show: figures stay open in this process

    @classmethod
    def from_args(cls, args):
        return cls(args.format, not args.no_plots, args.log_errors, args.animate,
                   args.show)


@dataclass
class LawOutcome:
    """What the work on one law produced (picklable: it may come from a worker):
    its result, or None and the `error` in one line; the files written for it
    and those that could not be; the solver's warnings, one line each."""

    result: object = None
    error: str | None = None
    writer: FileWriter = field(default_factory=FileWriter)
    solver_notes: list = field(default_factory=list)


def simulate_law(law, scenario, out, options, progress=None):
    """Simulate `law` on `scenario` and write its CSV file into `out`: a :class:`LawOutcome`.

    The first part of the work on one law, in this process or in a worker
    (:mod:`twolink_ctl.cli.drawing` does the rest), where `law` is how to
    find it (:func:`~twolink_ctl.cli.common.law_spec`) and the result comes
    back without it.  A failed simulation is reported, not raised.
    """
    outcome = LawOutcome()
    law_object = get_law(law)
    # A student's terminal gets one-line messages, not Python warnings with
    # file names; the solver's own advice is kept.
    with common.warnings_for_users() as caught:
        try:
            result = simulation.simulate(law_object, scenario, progress=progress)
        except SimulationError as err:
            outcome.error = str(err)
        except Exception as err:  # noqa: BLE001 - e.g. a bug in a law of one's own
            outcome.error = common.failure(law_object, "simulation", err)
        else:
            if len(result.t) == 0:
                outcome.error = (f"law {law_object.name} diverged at t = 0 s, before "
                                 "the first sample: nothing to write")
            else:
                outcome.writer(Path(out) / f"{law_object.name}.csv", result.to_csv)
                outcome.result = common.without_law(law, result)
    outcome.solver_notes = common.warning_lines(caught, "scipy")   # e.g. a tolerance raised
    return outcome


# -- the command ----------------------------------------------------------------------

def _use_backend(show):
    """Choose the matplotlib backend before pyplot is imported: headless (Agg)
    unless windows were asked for.  True if figures cannot be shown in windows."""
    import matplotlib

    if not show:
        matplotlib.use("Agg")
        return True
    import matplotlib.pyplot as plt

    plt.rcParams["figure.max_open_warning"] = 0
    return plt.get_backend().lower() in _FILE_ONLY_BACKENDS


_FILE_ONLY_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _gains_text(scenario, laws):
    """``Kp = 100, Kv = 20, Ki = 500 (pid)``: the gains the laws use, only those,
    and the laws' own parameters (``lam = 5 (robust)``)."""
    values = {law.name: {**{g: getattr(scenario, g) for g in law.gain_names},
                         **law.param_values(common.scenario_for(law, scenario).law_params)}
              for law in laws}
    parts = []
    for name in dict.fromkeys(key for own in values.values() for key in own):
        users = [law.name for law in laws if name in values[law.name]]
        shown = name.capitalize() if name in ("kp", "kv", "ki") else name
        part = f"{shown} = {format_number(values[users[0]][name])}"
        parts.append(part if len(users) == len(laws) else f"{part} ({', '.join(users)})")
    return ", ".join(parts)


def _describe(scenario, args, laws):
    """Two lines: what is simulated, and where the results go."""
    source = report.scenario_text(scenario, laws, args.model)
    names = ", ".join(law.name for law in laws)
    return (f"scenario: {source}; {_gains_text(scenario, laws)}; "
            f"tf = {format_number(scenario.tf)} s, {scenario.samples} samples; "
            f"reference: {scenario.trajectory.description}\n"
            f"solver: {scenario.method}, rtol {scenario.rtol:g}, atol {scenario.atol:g}; "
            f"law{'s' if len(laws) > 1 else ''} {names}; results in "
            f"{os.path.join(str(args.out), '')}")


def _report(console, out, table, law, outcome):
    """Print one law's outcome and note it in the run; return its result or None."""
    console.warn(*(f"law {law.name}: solver: {note}" for note in outcome.solver_notes))
    out.writer.extend(outcome.writer)
    if outcome.result is None:
        console.error(outcome.error)
        out.outcome(law.name, "failed", outcome.error)
        return None
    result = common.with_law(law, outcome.result)
    console.say(_row(table, result))
    limit = torque_limit_line(result)
    if limit:
        console.say(limit)
    console.error(*(f"law {law.name}: {problem}" for problem in outcome.writer.problems))
    if result.status == "diverged":
        console.error(f"law {law.name} diverged at t = {result.diverged_at:.4g} s "
                      f"({result.divergence_reason}); the run up to then is in "
                      f"{out.path}{os.sep}")
    elif result.status == "stopped":
        console.error(f"law {law.name} stopped at t = {_stopped_at(result):.4g} s: "
                      f"{result.stop_reason}; the run up to then is in {out.path}{os.sep}")
    elif result.status == "unstable":
        console.error(f"law {law.name} is unstable: {result.reason}; the run is in "
                      f"{out.path}{os.sep}")
    status = "failed" if outcome.writer.problems else result.status
    out.outcome(law.name, status, result.stop_reason)
    return result


#: The share of one law's work that is its simulation, when its figures are
#: drawn too (for the progress bar).
_SIMULATION_SHARE = 0.15


def run_command(args, parser, argv):
    """The body of the command: check, simulate, print, write.

    Every check of the input happens before the output folder is taken,
    so a usage error writes nothing.
    """
    console = Console(parser.prog, args.quiet)
    if args.show and args.no_plots:
        common.check_output_arguments(args)
        raise UsageError("--show needs the figures; do not combine it with --no-plots")
    scenario, laws, notes = common.checked_input(args)
    console.warn(*notes)
    for law in laws:
        console.warn(*common.stability_warnings(law, scenario))
    options = FileOptions.from_args(args)
    results = []

    def details(names, status):
        return {"results": comparison_rows(results),
                "failed": sorted(name for name, entry in out.outcomes.items()
                                 if entry["status"] in ("failed", "stopped")),
                "files": names}

    with common.output_run(console, parser, argv, args, scenario, laws, details) as out:
        draws = options.plots or options.animate
        headless = _use_backend(args.show) if draws else True
        # Windows (--show) belong to this process: one law after another, here.
        # At least three parts a law where there are several: the last part to
        # end is then short, and so is the other worker's wait.
        jobs, groups = pool_size(1 if args.show else (args.jobs or default_jobs()), len(laws),
                                 figure_count(options.plots, "FIGURES"),
                                 2 if len(laws) == 1 else 3, options.animate)
        parallel = jobs > 1
        tasks = [(common.law_spec(law) if parallel else law, common.scenario_for(law, scenario),
                  out.path, options) for law in laws]

        arrived, comparison = {}, {}

        def follow_up(index, outcome):
            later = [] if outcome.result is None else \
                drawing_tasks(tasks[index][0], outcome.result, out.path, options, groups)
            arrived[index] = outcome.result
            if parallel and options.plots and len(laws) > 1 and len(arrived) == len(laws):
                # Every run is in: the comparison is drawn in the pool too,
                # beside the figures still being drawn, after this law's.
                drawn = [i for i in range(len(laws)) if arrived[i] is not None]
                if drawn:
                    comparison["after"] = index
                    later.append((draw_comparison, ([tasks[i][0] for i in drawn],
                                                    [arrived[i] for i in drawn],
                                                    out.path, options)))
            return later

        started = time.perf_counter()
        console.say(_describe(scenario, args, laws))
        table = summary_table(laws)
        console.say(table.header())
        console.progress.restart()
        with results_in_stages(simulate_law, tasks, follow_up, jobs, draws=draws,
                               progress=laws_progress(console, laws),
                               first_share=_SIMULATION_SHARE if draws else 1.0) as outcomes:
            for index, (law, (outcome, writers)) in enumerate(zip(laws, outcomes)):
                if comparison.get("after") == index:
                    comparison["writer"] = writers.pop()
                for writer in writers:
                    outcome.writer.extend(writer)
                result = _report(console, out, table, law, outcome)
                if result is not None:
                    results.append(result)
        console.progress.clear()
        before = len(out.writer.problems)
        if "writer" in comparison:
            out.writer.extend(comparison["writer"])
        if len(laws) > 1 and results:
            _write_comparison(results, out, options, figure="writer" not in comparison)
        status = common.finish(console, out, before)
    console.wrote(out.writer, out.path, started)
    if args.show and not args.no_plots:
        if headless:
            console.warn("--show: no interactive display here; the figures are "
                         "only written")
        else:
            import matplotlib.pyplot as plt

            with stops_at_once():   # the windows' own loop has no steps of ours
                plt.show()
    return common.exit_status(status)


def _write_comparison(results, out, options, figure=True):
    """``comparison.csv`` and, with `figure` (unless drawn in the pool), its figure."""
    out.writer(out.path / "comparison.csv", lambda path: write_comparison_csv(results, path))
    if options.plots and figure:
        out.writer.extend(draw_comparison([result.law for result in results], results,
                                          out.path, options))


def main(argv=None):
    """Run the command line with `argv` (default ``sys.argv[1:]``); its exit status."""
    return common.command_main(build_parser, run_command, argv)


if __name__ == "__main__":
    sys.exit(main())
