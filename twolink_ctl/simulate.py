"""Command line: ``python -m twolink_ctl.simulate --law LAW [options]``.

Simulates the closed loop of one law (or all four) on a scenario, prints a
summary table, and writes the results into a folder: per law the CSV of the
run, the seed's seven figures (corrected), a one-page summary and, with
``--animate``, a GIF of the arm; with ``--law all`` the laws' errors
compared, as a figure and a table; and ``run.json``, which reruns the lot.
Also installed as ``twolink-simulate``.  Run it with ``--help`` for the
options.

Exit status: 0 success, 1 a run that failed or diverged (whatever was
computed is still written), 2 a usage or input error (nothing is written),
130 interrupted.

The library function of the same name is
:func:`twolink_ctl.simulation.simulate`; see the note at the end of this
module.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
import types
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from . import cli, simulation
from .laws import get_law
from .errors import SimulationError
from .files import atomic_writer

FORMATS = ("png", "pdf", "svg")

#: Columns of ``comparison.csv``, one row per law (units in the names' docs:
#: errors [rad], torques [N m], wall time [s]).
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
      all four laws on Lewis Example 3.4-1; figures and CSV files in results/
  python -m twolink_ctl.simulate --law pid --ki 2500 --animate
      an integral gain above Kp*Kv = 2000: a warning, then the arm winds up
      until the run stops at t = 9.17 s (exit status 1), and a GIF of it
  python -m twolink_ctl.simulate --law ct --seed-solver --format pdf --out seed
      law 1 with the seed's ode23 settings, figures as PDF in seed/
  python -m twolink_ctl.simulate --model results/run.json --out rerun
      the run recorded in results/run.json again (same scenario and laws)

files written into DIR, for each law LAW (ct, ct-gravity, pd-gravity, pid):
  LAW.csv                 t, q1, q2, dq1, dq2, q1d, q2d, e1, e2, tau1, tau2
                          (pid adds eps1, eps2); SI units: s, rad, rad/s, N m
  LAW_angles, LAW_velocities, LAW_phase, LAW_tool_desired, LAW_tool_path,
  LAW_torques, LAW_errors
                          the seed's seven figures, in --format
  LAW_summary             one page: angles, error, torques, tool path
  LAW_arm.gif             the arm moving (with --animate)
with --law all also comparison_errors (figure) and comparison.csv (the
table), and always run.json (scenario, laws, versions, command line; give
it to --model to rerun).  Other files in DIR are left alone.

summary table, one row per law: the largest tracking error |e| [rad] over
the whole run and over its second half (the steady state), the RMS and the
final error [rad], the peak torque of each joint [N m], the solver, its
number of right-hand side evaluations and its wall time [s].

exit status: 0 success, 1 a run diverged or failed (what was computed is
still written), 2 bad usage or input (nothing written), 130 interrupted.
"""


def build_parser(prog=None):
    """The argument parser of the command line."""
    parser = argparse.ArgumentParser(
        prog=prog or cli.program_name("twolink-simulate", "twolink_ctl.simulate"),
        usage="%(prog)s [--law LAW] [options]",
        description=_DESCRIPTION,
        epilog=_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    cli.add_law_argument(parser)
    # None, not "all": a run.json given to --model then brings its own laws.
    parser.set_defaults(law=None)
    cli.add_scenario_arguments(parser)
    output = parser.add_argument_group("output")
    output.add_argument("--out", default="results", metavar="DIR",
                        help="folder for the results; created if needed, "
                             "other files in it are kept (default: results/)")
    output.add_argument("--format", default="png", choices=FORMATS,
                        help="file format of the figures (default: png)")
    output.add_argument("--no-plots", action="store_true",
                        help="no figures: only the CSV files, run.json and, with "
                             "--animate, the GIF")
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
    output.add_argument("--quiet", "-q", action="store_true",
                        help="print nothing but errors")
    output.add_argument("--jobs", "-j", type=cli.positive_whole_argument, metavar="N",
                        help="laws simulated at the same time, in N processes "
                             "(default: one per CPU; 1: one after another)")
    return parser


# -- the summary table ------------------------------------------------------------

_TABLE = (
    # two heading lines, width, how to show a row's value
    ("law", "", 10, lambda r, m: r.law.name),
    ("max |e|", "[rad]", 9, lambda r, m: f"{m['max_error']:.2e}"),
    ("max |e|", "2nd half", 9, lambda r, m: f"{m['max_error_last_half']:.2e}"),
    ("RMS e", "[rad]", 9, lambda r, m: f"{m['rms_error']:.2e}"),
    ("final|e|", "[rad]", 9, lambda r, m: f"{m['final_error']:.2e}"),
    ("|tau1|", "[N m]", 9, lambda r, m: _torque(m["peak_torque"][0])),
    ("|tau2|", "[N m]", 9, lambda r, m: _torque(m["peak_torque"][1])),
    ("solver", "", 7, lambda r, m: r.scenario.method),
    ("RHS", "calls", 7, lambda r, m: str(r.nfev)),
    ("wall", "[s]", 6, lambda r, m: f"{r.wall_time:.2f}"),
)


def _torque(value):
    return f"{value:.4g}" if value < 1e5 else f"{value:.2e}"


def table_header():
    """The two heading lines of the summary table."""
    return "\n".join("".join(_cell(column[line], column[2], i)
                             for i, column in enumerate(_TABLE)).rstrip()
                     for line in (0, 1))


def table_row(result):
    """One line of the summary table for `result`."""
    metrics = result.metrics()
    line = "".join(_cell(show(result, metrics), width, i)
                   for i, (_, _, width, show) in enumerate(_TABLE))
    if result.diverged:
        line += f"  diverged at t = {result.diverged_at:.3g} s"
    return line


def _cell(text, width, index):
    return f"{text:<{width}}" if index == 0 else f"{text:>{width}}"


def comparison_rows(results):
    """``comparison.csv`` as a list of dicts, one per law."""
    rows = []
    for result in results:
        m = result.metrics()
        rows.append({
            "law": result.law.name, "max_error": m["max_error"],
            "max_error_last_half": m["max_error_last_half"],
            "rms_error": m["rms_error"], "final_error": m["final_error"],
            "peak_torque1": m["peak_torque"][0], "peak_torque2": m["peak_torque"][1],
            "method": result.scenario.method, "rtol": result.scenario.rtol,
            "atol": result.scenario.atol, "nfev": result.nfev,
            "wall_time": round(result.wall_time, 4),
            "diverged_at": "" if result.diverged_at is None else result.diverged_at,
        })
    return rows


def write_comparison_csv(results, path):
    """Write the summary table of `results` to `path` (atomically)."""
    with atomic_writer(path, newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=COMPARISON_COLUMNS)
        writer.writeheader()
        writer.writerows(comparison_rows(results))
    return Path(path)


# -- one run -----------------------------------------------------------------------

class _Console:
    """Where the command line talks: stdout for results, stderr for the rest."""

    def __init__(self, prog, quiet):
        self.prog, self.quiet = prog, quiet

    def say(self, text=""):
        if not self.quiet:
            print(text, flush=True)

    def warn(self, text):
        if not self.quiet:
            print(f"{self.prog}: warning: {text}", file=sys.stderr, flush=True)

    def error(self, text):
        print(f"{self.prog}: error: {text}", file=sys.stderr, flush=True)


def _laws(args):
    """The laws to run: ``--law``, else those of a run.json given to --model."""
    if args.law is None:
        recorded = cli.recorded_laws(args.model) if args.model else None
        if recorded:
            return [get_law(name) for name in recorded]
        args.law = "all"
    return cli.laws_from_args(args)


def _check_options(args):
    if not str(args.out).strip():
        raise cli.UsageError("--out needs a folder name (it was empty)")
    if args.show and args.no_plots:
        raise cli.UsageError("--show needs the figures; do not combine it with --no-plots")


def _use_backend(show):
    """Choose the matplotlib backend before pyplot is imported.

    Headless (Agg) unless windows were asked for.  Returns True if figures
    cannot be shown in windows.
    """
    import matplotlib

    if not show:
        matplotlib.use("Agg")
        return True
    import matplotlib.pyplot as plt

    plt.rcParams["figure.max_open_warning"] = 0
    return plt.get_backend().lower() in _FILE_ONLY_BACKENDS


_FILE_ONLY_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


class _Writer:
    """Writes files one by one; a file that cannot be written is noted, not fatal.

    So a folder in the way of one figure (or a full disk) costs that file,
    and the message names it, while the others are still written.
    """

    def __init__(self):
        self.written, self.problems = [], []

    def __call__(self, path, write):
        try:
            write(path)
        except OSError as err:
            reason = err.strerror or str(err)
            self.problems.append(f"cannot write {path}: {reason}")
        else:
            self.written.append(path)

    def figure(self, fig, path, args):
        import matplotlib.pyplot as plt

        from .plots import save_figure

        self(path, lambda p: save_figure(fig, p, format=args.format))
        if not args.show:
            plt.close(fig)


def _write_law_files(result, out, args, writer):
    """Every file of one law's run, through `writer`."""
    name = result.law.name
    writer(out / f"{name}.csv", result.to_csv)
    if not args.no_plots:
        from . import plots

        for suffix, figure in plots.FIGURES.items():
            fig = figure(result, log=True) if suffix == "errors" and args.log_errors \
                else figure(result)
            writer.figure(fig, out / f"{name}_{suffix}.{args.format}", args)
    if args.animate:
        from .animation import save_arm_gif

        writer(out / f"{name}_arm.gif", lambda path: save_arm_gif(result, path))


def _write_comparison(results, out, args, writer):
    writer(out / "comparison.csv", lambda path: write_comparison_csv(results, path))
    if not args.no_plots:
        from . import plots

        fig = plots.comparison_errors_figure(results, log=args.log_errors)
        writer.figure(fig, out / f"comparison_errors.{args.format}", args)


def _describe(scenario, args, laws):
    """Two lines: what is simulated, and where the results go."""
    source = args.model or "built-in Lewis Example 3.4-1"
    names = ", ".join(law.name for law in laws)
    return (f"scenario: {source}; Kp = {scenario.kp:g}, Kv = {scenario.kv:g}, "
            f"Ki = {scenario.ki:g}; tf = {scenario.tf:g} s, {scenario.samples} samples\n"
            f"solver: {scenario.method}, rtol {scenario.rtol:g}, atol {scenario.atol:g}; "
            f"law{'s' if len(laws) > 1 else ''} {names}; results in "
            f"{os.path.join(str(args.out), '')}")


def _record(out, scenario, laws, command, results=None, failed=None, files=None):
    extra = {"status": "running"}
    if results is not None:
        extra = {
            "status": "ok" if not failed and not any(r.diverged for r in results)
            else "failed",
            "results": comparison_rows(results),
            "failed": failed or [],
            "files": sorted(str(p.name) for p in files or []),
        }
    return cli.write_run_record(out, scenario, laws, command, extra=extra)


@dataclass
class LawOutcome:
    """What the work on one law produced (picklable: it may come from a worker).

    Attributes
    ----------
    law : Law
    result : SimulationResult or None
        None if the simulation failed (see `error`).
    error : str or None
        One-line message of a failed simulation.
    files : list of Path
        Files written for this law.
    problems : list of str
        One line per file that could not be written.
    solver_notes : list of str
        The solver's warnings, one line each.
    interrupted : bool
        Ctrl-C arrived while a worker process was on this law.
    """

    law: object
    result: object = None
    error: str | None = None
    files: list = field(default_factory=list)
    problems: list = field(default_factory=list)
    solver_notes: list = field(default_factory=list)
    interrupted: bool = False


def run_law(law, scenario, out, args):
    """Simulate `law` on `scenario` and write its files into `out`.

    The work of one law, done in this process or in a worker; a failed
    simulation is reported in the outcome, not raised.
    """
    outcome = LawOutcome(law)
    with warnings.catch_warnings(record=True) as caught:
        # A student's terminal gets one-line messages, not Python warnings
        # with file names; the solver's own advice is kept.
        warnings.simplefilter("always")
        try:
            outcome.result = simulation.simulate(law, scenario)
        except SimulationError as err:
            outcome.error = str(err)
        except (ArithmeticError, ValueError) as err:
            # Numbers the solver cannot take (e.g. an initial state near
            # overflow) end the run of this law, not the program.
            outcome.error = f"law {law.name}: the simulation failed: {err}"
        else:
            if len(outcome.result.t) == 0:
                outcome.error = (f"law {law.name} diverged at t = 0 s, before the "
                                 "first sample: nothing to write")
                outcome.result = None
            else:
                writer = _Writer()
                _write_law_files(outcome.result, out, args, writer)
                outcome.files = writer.written
                outcome.problems = writer.problems
    outcome.solver_notes = solver_notes(caught)
    return outcome


def _run_law_in_worker(law, scenario, out, args):
    try:
        return run_law(law, scenario, out, args)
    except KeyboardInterrupt:
        # A worker that dies leaves its pool waiting for ever; say it instead.
        return LawOutcome(law, interrupted=True)


def _start_worker(draws):
    import signal

    # Ctrl-C is the main process's to handle: it stops the pool (SIGTERM,
    # whose default action ends a worker at once; law_outcomes then removes
    # any temporary file the worker left).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if draws:
        import matplotlib

        matplotlib.use("Agg")


def law_outcomes(laws, scenario, out, args, jobs=1):
    """Each law's :class:`LawOutcome`, in the order of `laws`.

    With ``jobs > 1`` and several laws, the laws run at the same time in
    that many worker processes; the outcomes still come in order.
    """
    if jobs <= 1 or len(laws) <= 1:
        for law in laws:
            yield run_law(law, scenario, out, args)
        return
    pool = _pool(min(jobs, len(laws)), draws=not args.no_plots or args.animate)
    try:
        pending = [pool.apply_async(_run_law_in_worker, (law, scenario, out, args))
                   for law in laws]
        for job in pending:
            outcome = job.get()
            if outcome.interrupted:
                raise KeyboardInterrupt
            yield outcome
        pool.close()
        pool.join()
    except BaseException:
        pool.terminate()
        pool.join()
        _remove_temporaries(out, laws)
        raise


def _remove_temporaries(out, laws):
    """Delete the temporary files (``.NAME.XXXX.part``) of stopped workers."""
    for law in laws:
        for path in Path(out).glob(f".{law.name}[._]*.part"):
            path.unlink(missing_ok=True)


def _pool(processes, draws):
    """A pool of worker processes, started with Ctrl-C held back.

    A Ctrl-C that arrives while a worker is being forked would be raised
    inside the fork handlers, where Python ignores it; blocked during the
    start, it is delivered right after, where it stops the run.
    """
    import multiprocessing
    import signal

    block = getattr(signal, "pthread_sigmask", None)
    if block is not None:
        block(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        return multiprocessing.get_context().Pool(processes, _start_worker, (draws,))
    finally:
        if block is not None:
            block(signal.SIG_UNBLOCK, {signal.SIGINT})


def default_jobs():
    """Worker processes to use: one per available CPU."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_command(args, parser, argv):
    """The body of the command: validate, simulate, print, write.

    Every check of the input happens before the output folder is created,
    so a usage error writes nothing.
    """
    console = _Console(parser.prog, args.quiet)
    laws = _laws(args)
    scenario = cli.scenario_from_args(args)
    _check_options(args)
    for law in laws:
        for note in cli.stability_warnings(law, scenario):
            console.warn(note)
    out = cli.prepare_output_dir(args.out)
    command = parser.prog.split() + list(sys.argv[1:] if argv is None else argv)
    _record(out, scenario, laws, command)
    headless = _use_backend(args.show) if not args.no_plots or args.animate else True
    # Windows (--show) belong to this process: then one law after another.
    jobs = 1 if args.show else (args.jobs or default_jobs())

    started = time.perf_counter()
    console.say(_describe(scenario, args, laws))
    console.say(table_header())
    results, failed, files = [], [], []
    for outcome in law_outcomes(laws, scenario, out, args, jobs):
        law, result = outcome.law, outcome.result
        for note in outcome.solver_notes:
            console.warn(f"law {law.name}: solver: {note}")
        if result is None:
            console.error(outcome.error)
            failed.append(law.name)
            continue
        results.append(result)
        files += outcome.files
        console.say(table_row(result))
        for problem in outcome.problems:
            console.error(f"law {law.name}: {problem}")
            failed.append(law.name)
        if result.diverged:
            console.error(
                f"law {law.name} diverged at t = {result.diverged_at:.4g} s "
                f"({result.divergence_reason}); "
                f"the run up to then is in {out}{os.sep}")
    writer = _Writer()
    if len(laws) > 1 and results:
        _write_comparison(results, out, args, writer)
    writer(out / "run.json", lambda path: _record(
        out, scenario, laws, command, results, sorted(set(failed)), files + writer.written))
    files += writer.written
    for problem in writer.problems:
        console.error(problem)
    console.say(f"wrote {len(files)} file{'s' if len(files) != 1 else ''} to {out}{os.sep} in "
                f"{time.perf_counter() - started:.1f} s")
    if args.show and not args.no_plots:
        if headless:
            console.warn("--show: no interactive display here; the figures are "
                         "only written")
        else:
            import matplotlib.pyplot as plt

            plt.show()
    diverged = any(r.diverged for r in results)
    return cli.EXIT_FAILED if failed or diverged or writer.problems else cli.EXIT_OK


def main(argv=None):
    """Run the command line with `argv` (default ``sys.argv[1:]``).

    Returns the exit status (0, 1, 2 or 130) instead of raising
    :class:`SystemExit`, so it can be called from Python and tests.
    """
    parser = build_parser()
    with warnings.catch_warnings():
        # NumPy's and matplotlib's warnings are not for a student's
        # terminal; the solver's advice is reported by run_law.
        warnings.simplefilter("ignore")
        return cli.run(parser, lambda args: run_command(args, parser, argv), argv)


def solver_notes(caught):
    """scipy's warnings among `caught` (e.g. a tolerance raised), one line each."""
    notes = []
    for warning in caught:
        text = str(warning.message).strip().splitlines()
        if text and "scipy" in str(warning.filename) and text[0] not in notes:
            notes.append(text[0])
    return notes


class _CallableModule(types.ModuleType):
    """This module, callable as :func:`twolink_ctl.simulation.simulate`.

    ``twolink_ctl.simulate`` is both the library function (``tc.simulate``)
    and, as a module, the command line (``python -m twolink_ctl.simulate``).
    Importing the module rebinds the package attribute to it; making the
    module callable keeps ``tc.simulate(...)`` working after that import.
    """

    def __call__(self, *args, **kwargs):
        return simulation.simulate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule


if __name__ == "__main__":
    sys.exit(main())
