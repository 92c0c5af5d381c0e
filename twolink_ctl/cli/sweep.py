"""``python -m twolink_ctl.sweep``: one law over a grid of parameters.

Runs :func:`twolink_ctl.sweep` over the values given on the command line
(``--ki 0:2500:26``: 26 values from 0 to 2500; ``--m2 1,1.5,2``: a list)
and writes into a folder ``sweep.csv`` (one row per point), a figure of a
metric against the swept parameter, and ``run.json``.  The points run in
worker processes on this machine, or on a Dask cluster (``--dask
ADDRESS``).  Also installed as ``twolink-sweep``; ``--help`` for the
options; exit statuses are those of :mod:`twolink_ctl.cli.stop`.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import threading
import time

import numpy as np

from .. import sweeps
from ..errors import SimulationError, first_line
from ..laws import get_law
from ..parameters import Parameter, parameter_table
from ..sweep_result import DEFAULT_METRIC, METRICS
from ..validation import suggest
from . import common
from .console import Column, Console, Table, format_number
from .drawing import save_figure
from .stop import UsageError, signals_deferred, stops_at_once
from .workers import default_jobs

__all__ = ["build_parser", "main", "parse_values", "DEFAULT_METRIC", "METRICS"]

_NEEDS_ANALYSIS = ("max_real_part", "min_damping", "ki_limit")

#: Rows printed as a table; a longer sweep prints its summary only.
_TABLE_ROWS = 40


_DESCRIPTION = """\
Sweep one control law of the two-link arm (Lewis, Abdallah & Dawson,
Example 3.4-1) over a grid of gains and arm parameters: every combination
of the values given is simulated, in parallel, and the results are written
into a folder as a table (sweep.csv) and a figure."""

_EXAMPLES = """\
values of a swept parameter:
  START:STOP:COUNT     COUNT values from START to STOP, both included (like
                       numpy.linspace): --ki 0:2500:26 is 0, 100, ..., 2500
  A,B,C                a list: --m2 1,1.5,2
  A                    one value
several parameters sweep every combination (the first given is the figure's
x axis, each combination of the others a line of its own).

examples:
  python -m twolink_ctl.sweep --law pid --ki 0:2500:26 --out results/sweep
      the steady error of PID against Ki; past Ki = Kp*Kv = 2000 the loop is
      unstable: its error grows, and the largest gains diverge (both marked)
  python -m twolink_ctl.sweep --law ct --model-m2 0.5:1.5:11 --tf 5
      computed torque with a wrong belief about the second mass
  python -m twolink_ctl.sweep --law pid --ki 0:1500:16 --kp 100,200 --analyze
      also the poles at rest and the Ki limit of each point
  python -m twolink_ctl.sweep --law pid --ki 0:2500:26 --dask tcp://HOST:8786
      the same sweep on the workers of a Dask scheduler

files written into DIR:
  sweep.csv     one row per point: the swept parameters, max_error,
                max_error_last_half, rms_error, final_error [rad],
                peak_torque1, peak_torque2 [N m], diverged, status (ok,
                unstable, diverged, stopped, failed), diverged_at [s], nfev, (with
                --analyze max_real_part [1/s], min_damping, ki_limit
                [1/s^3]), wall_time [s], reason
  sweep.FORMAT  --metric against the swept parameter, unstable and diverged
                points marked
  run.json      the scenario, the law, the grid, versions, the command, status
Other files in DIR are left alone; one run at a time may write into DIR.

exit status: 0 the sweep ran (points that are unstable or diverged are
results: marked in the table and the figure); 1 a point failed or used up --max-steps, or a
file could not be written; 2 bad usage or input (nothing written); 130
interrupted (Ctrl-C), 143 terminated (SIGTERM), 129 hung up (SIGHUP):
workers stopped, temporary files removed, run.json says so.
"""


# -- the values of a parameter -----------------------------------------------------

def parse_values(text):
    """The values of one swept parameter: ``START:STOP:COUNT``, ``A,B,C`` or ``A``.

    Raises :class:`argparse.ArgumentTypeError` (one line) for anything else,
    an empty range or list included.

    Examples
    --------
    >>> parse_values("0:2500:6")
    (0.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0)
    >>> parse_values("100,200,500")
    (100.0, 200.0, 500.0)
    """
    text = str(text).strip()
    if not text:
        raise argparse.ArgumentTypeError("no values (an empty range): give START:STOP:COUNT, "
                                         "a list A,B,C or one value")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(f"a range is START:STOP:COUNT, got {text!r}")
        start, stop = (_number(part, text) for part in parts[:2])
        try:
            count = int(parts[2])
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"the COUNT of START:STOP:COUNT is a whole number, got {parts[2]!r}") from None
        if count < 1:
            raise argparse.ArgumentTypeError(
                f"{text!r} is an empty range: COUNT must be at least 1")
        if count > sweeps.MAX_POINTS:
            raise argparse.ArgumentTypeError(
                f"{text!r}: COUNT must be at most {sweeps.MAX_POINTS:,}".replace(",", " "))
        return tuple(float(v) for v in np.linspace(start, stop, count))
    items = text.split(",")
    if any(not item.strip() for item in items):
        raise argparse.ArgumentTypeError(f"an empty entry in the list {text!r}")
    return tuple(_number(item, text) for item in items)


def _number(part, text):
    try:
        return common.number_argument(part.strip())
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(f"{err} in {text!r}") from None


def _flag(name):
    return "--" + name.replace("_", "-")


class _GridValues(argparse.Action):
    """Collects each swept parameter into ``args.grid``, in command-line order."""

    def __call__(self, parser, namespace, values, option_string=None):
        grid = dict(getattr(namespace, "grid", None) or {})
        if self.dest in grid:
            raise argparse.ArgumentError(self, "given twice; give all its values at once")
        name, values = values if self.dest == "param" else (self.dest, values)
        if name in grid:
            raise argparse.ArgumentError(self, f"{name} given twice; give all its values at once")
        grid[name] = values
        namespace.grid = grid


def _entry(name, law=None):
    """The declaration of a swept parameter (a law's own included)."""
    return parameter_table(law).get(name) or Parameter(name, f"gains.{name}", name)


def _help(name):
    entry = _entry(name)
    return f"{entry.help} [{entry.unit}]" if entry.unit else entry.help


def _hyphenated(word):
    flag, equals, value = str(word).partition("=")
    return flag.replace("_", "-") + equals + value if flag.startswith("--model_") else str(word)


class _Parser(argparse.ArgumentParser):
    """An argument parser that answers an unknown option with a suggestion.

    The suggestions are the options this command adds itself (every swept
    parameter among them), recorded as they are added.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.own_options = []

    def parse_args(self, args=None, namespace=None):
        # --model_m2 (the CSV's column name) is --model-m2.
        args = [_hyphenated(word) for word in (sys.argv[1:] if args is None else args)]
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            word = extra[0].split("=")[0]
            if word.startswith("-"):
                self.error(f"unknown option {word}{suggest(word, self.own_options)}")
            self.error(f"unexpected argument {extra[0]!r}")
        return parsed


# -- the parser ------------------------------------------------------------------------

def build_parser(prog=None):
    """The argument parser of the command line."""
    parser = _Parser(
        prog=prog or common.program_name("twolink-sweep", "twolink_ctl.sweep"),
        usage="%(prog)s [--law LAW] --PARAMETER VALUES [...] [options]",
        description=_DESCRIPTION, epilog=_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        # The scenario options' single --kp, --kv, --ki give way to the
        # swept ones below, which take lists and ranges.
        conflict_handler="resolve")
    options = []

    def own(group, *flags, **settings):
        options.append(group.add_argument(*flags, **settings))

    own(parser, "--law", default="pid", metavar="LAW",
        help="the control law: a registered name or number, or FILE.py:NAME "
             "(default: pid)")
    common.add_scenario_arguments(parser, law_params=False)
    swept = parser.add_argument_group(
        "swept parameters (at least one; VALUES: START:STOP:COUNT, A,B,C or A)")
    for name in sweeps.SWEEPABLE:
        own(swept, _flag(name), dest=name, type=parse_values, action=_GridValues,
            metavar="VALUES", default=argparse.SUPPRESS, help=_help(name))
    own(swept, "--param", dest="param", type=common.name_value_argument(parse_values, "VALUES"),
        action=_GridValues, metavar="NAME=VALUES", default=argparse.SUPPRESS,
        help="a parameter of the law's own (see the law's params), e.g. --param "
             "gamma=0.5:8:6; may be given more than once")
    runs = parser.add_argument_group("running")
    own(runs, "--analyze", action="store_true",
        help="also linearise each point at rest: the worst real part of the "
             "poles, the smallest damping, and the Ki limit")
    own(runs, "--batch", action=argparse.BooleanOptionalAction, default=True,
        help="integrate the points together, each to its own tolerance (default, where "
             "the law takes rows of members and there are 20 points or more: about 80 "
             "times faster for a thousand, the Performance page says); --no-batch: one run per point, with its "
             "own solver steps")
    own(runs, "--jobs", "-j", type=common.bounded_whole_argument(1, 1024), metavar="N",
        help="points run at the same time, in N processes (default: one per CPU; "
             "1: one after another; with --dask: every worker)")
    own(runs, "--dask", metavar="ADDRESS",
        help="hand the sweep to the Dask scheduler at ADDRESS (e.g. "
             "tcp://HOST:8786; needs pip install 'twolink_ctl[dask]')")
    own(runs, "--dask-timeout", type=common.number_argument, default=10.0,
        metavar="SECONDS", help="how long to try to reach the scheduler (default: 10 s)")
    output = common.add_output_arguments(parser, os.path.join("results", "sweep"),
                                         figures_help="no figure: only sweep.csv and run.json")
    own(output, "--metric", default=DEFAULT_METRIC, metavar="NAME",
        help=f"what the figure shows: {', '.join(METRICS)} (the last three need "
             f"--analyze; default: {DEFAULT_METRIC})")
    parser.own_options = [flag for action in options for flag in action.option_strings]
    return parser


# -- checks before anything is written ---------------------------------------------------

def _grid(args):
    grid = getattr(args, "grid", None)
    if not grid:
        raise UsageError(
            "give at least one parameter to sweep, e.g. --ki 0:2500:26 (sweepable: "
            + ", ".join(_flag(name) for name in sweeps.SWEEPABLE) + ")")
    return grid


def _check_options(args):
    """The metric and the Dask options, before anything is read or written."""
    if args.metric not in METRICS:
        raise UsageError(f"--metric: unknown metric {args.metric!r}"
                         f"{suggest(args.metric, METRICS)} (allowed: {', '.join(METRICS)})")
    if args.metric in _NEEDS_ANALYSIS and not args.analyze:
        raise UsageError(f"--metric {args.metric} needs --analyze")
    if args.dask is not None and not str(args.dask).strip():
        raise UsageError("--dask needs the address of a scheduler (it was empty)")
    if args.dask is not None and not args.dask_timeout > 0:
        raise UsageError(f"--dask-timeout must be positive, got {args.dask_timeout:g}")


def _dask_client(address, timeout):
    """A client of the scheduler at `address`, with a worker, or a one-line usage error.

    Made in a thread given `timeout` for each of the two steps: distributed's
    own timeout does not bound its handshake (a peer that accepts and never
    answers held it for ever); a thread still waiting ends with this process.
    """
    try:
        import distributed
    except ImportError:
        raise UsageError("--dask needs dask.distributed, which is not installed: "
                         "pip install 'twolink_ctl[dask]'") from None
    # The cluster's own log lines (a lost connection, retries) are not for
    # the terminal: what matters comes back as one line.  These are the
    # loggers distributed gives levels and handlers of their own, and those
    # of the event loop it runs on.
    for name in ("distributed", "distributed.client", "distributed.gc", "tornado",
                 "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    made = {}

    def connect():
        try:
            made["client"] = client = distributed.Client(address, timeout=timeout)
            client.wait_for_workers(1, timeout=timeout)
        except Exception as err:  # noqa: BLE001 - whatever the peer sent: one line
            made["error"] = err

    thread = threading.Thread(target=connect, name="dask connect", daemon=True)
    with stops_at_once():
        thread.start()
        thread.join(2 * timeout)
    if "error" in made or thread.is_alive():
        if "client" in made:
            with contextlib.suppress(Exception):
                made["client"].close(timeout=timeout)
        why = first_line(made["error"]) if "error" in made else \
            f"no answer in {format_number(timeout)} s"
        raise UsageError(f"--dask {address}: no Dask scheduler answers there, or it has no "
                         f"worker ({why})")
    return made["client"]


# -- reporting ------------------------------------------------------------------------------

def _summary(result, metric):
    counts = result.status_counts()
    words = ", ".join(f"{n} {status}" for status, n in counts.items())
    line = f"{len(result)} point{'s' if len(result) != 1 else ''}: {words}"
    values = _values(result, metric)
    usable = np.isfinite(values) & (result.column("status") == "ok")
    if usable.any() and metric != "wall_time":
        best = int(np.nanargmin(np.where(usable, values, np.nan)))
        at = ", ".join(f"{name} = {format_number(result.rows[best][name])}"
                       for name in result.parameters)
        line += f"; smallest {metric} {format_number(values[best])} at {at}"
    return line


def _values(result, metric):
    """The column `metric`; NaN where no point has it (every point failed)."""
    return result.column(metric) if metric in result.columns else \
        np.full(len(result), math.nan)


def _table(result, metric):
    units = {name: _entry(name, result.law).unit for name in result.parameters}
    columns = [Column(name, f"[{units[name]}]" if units[name] else "", 10,
                      lambda row, n=name: format_number(row[n])) for name in result.parameters]
    unit = METRICS[metric].rpartition(" [")[2].rstrip("]") if "[" in METRICS[metric] else ""
    columns += [Column(metric, f"[{unit}]" if unit else "", 12,
                       lambda row: format_number(row.get(metric, math.nan))),
                Column("status", "", 9, lambda row: row["status"], left=True)]
    return Table(columns)


def _record(args, grid, where):
    """``details`` for :class:`~twolink_ctl.cli.output.OutputRun`: the sweep's keys.

    `where` is a dict the command fills in as it goes (``result``).
    """
    def details(names, status):
        result = where.get("result")
        sweep = {"law": args.law, "grid": {name: list(values) for name, values in grid.items()},
                 "points": math.prod(len(values) for values in grid.values()),
                 "metric": args.metric, "analyze": bool(args.analyze),
                 "backend": result.backend if result is not None else sweeps.backend_for(
                     "dask" if args.dask else None, where["jobs"]),
                 "dask": args.dask, "jobs": where["jobs"]}
        if result is not None:
            sweep.update(statuses=result.status_counts(), wall_time=round(result.wall_time, 3))
        return {"sweep": sweep, "files": names}
    return details


# -- the command -------------------------------------------------------------------------------

def run_command(args, parser, argv):
    """The body of the command: check, sweep, print, write.

    Every check of the input happens before the output folder is taken,
    so a usage error writes nothing.
    """
    console = Console(parser.prog, args.quiet)
    common.check_output_arguments(args)
    grid = _grid(args)
    _check_options(args)
    scenario = common.scenario_from_args(args)
    law = get_law(args.law)
    if args.metric == "ki_limit" and not law.integral_action:
        raise UsageError(f"--metric ki_limit: law {law.name} has no integral action, so no "
                         "Ki limit (choose a law that reads eps, or another metric)")
    common.check_laws_fit([law], scenario)
    sweeps.sweep_points(grid, scenario, law)   # every point checked before any runs
    client = _dask_client(args.dask, args.dask_timeout) if args.dask else None
    where = {"jobs": args.jobs or (-1 if client is not None else default_jobs())}
    try:
        with common.output_run(console, parser, argv, args, scenario, [law],
                               _record(args, grid, where)) as out:
            started = time.perf_counter()
            console.say(_describe(law, grid, scenario, args, where["jobs"], out.path))
            try:
                result = _sweep(console, law, grid, scenario, args, where["jobs"], client)
            except SimulationError as err:   # a lost worker or cluster: say so in the record
                out.outcome(law.name, "failed", str(err))
                raise
            where["result"] = result
            _report(console, result, args.metric)
            _write_files(out, result, args)
            bad = [row for row in result.rows if row["status"] in ("failed", "stopped")]
            out.outcome(law.name, "failed" if bad else "ok",
                        f"{len(bad)} of {len(result)} points {bad[0]['status']}; first: "
                        f"{bad[0]['reason']}" if bad else None)
            status = common.finish(console, out)
    finally:
        if client is not None:
            with signals_deferred(), \
                    contextlib.suppress(OSError, TimeoutError, RuntimeError):
                client.close(timeout=args.dask_timeout)
    console.wrote(out.writer, out.path, started)
    return common.exit_status(status)


def _sweep(console, law, grid, scenario, args, jobs, client):
    """The sweep itself, with a progress bar; its workers stopped when it is done."""
    console.progress.restart()

    def progress(done, total):
        console.progress.update(done / total, f"{done} of {total} points")

    try:
        with stops_at_once():   # this process only waits: a signal may raise at once
            result = sweeps.sweep(law, grid, scenario, n_jobs=jobs,
                                  backend="dask" if client is not None else None,
                                  analyze=args.analyze, progress=progress,
                                  batch=None if args.batch else False)
    finally:
        console.progress.clear()
    if result.backend == "loky":   # joblib keeps loky's workers for the next sweep
        with signals_deferred():
            sweeps.stop_workers()
    return result


def _describe(law, grid, scenario, args, jobs, path):
    """One line: what is swept, where it runs, where the results go."""
    count = math.prod(len(values) for values in grid.values())
    where = (f"on the Dask scheduler at {args.dask}" if args.dask else
             f"in {jobs} processes" if jobs > 1 else "one after another")
    values = ", ".join(_range_text(name, values) for name, values in grid.items())
    return (f"sweep: law {law.name}, {count} point{'s' if count != 1 else ''} ({values}), "
            f"{where}; tf = {format_number(scenario.tf)} s, {scenario.samples} samples; "
            f"results in {os.path.join(str(path), '')}")


def _range_text(name, values):
    if len(values) == 1:
        return f"{name} = {format_number(values[0])}"
    return f"{name} {format_number(min(values))} to {format_number(max(values))}, " \
           f"{len(values)} values"


def _report(console, result, metric):
    if len(result) <= _TABLE_ROWS:
        table = _table(result, metric)
        console.say(table.header())
        for row in result.rows:
            console.say(table.row(row))
    console.say(_summary(result, metric))
    for row in result.rows:
        if row["status"] in ("failed", "stopped"):
            point = ", ".join(f"{n} = {format_number(row[n])}" for n in result.parameters)
            console.error(f"point {point}: {row['status']}: {row['reason']}")


def _write_files(out, result, args):
    out.writer(out.path / "sweep.csv", result.to_csv)
    if not args.no_plots:
        from ..plotting.sweep import sweep_figure

        fig = sweep_figure(result, args.metric)   # drawn before the file is begun
        save_figure(out.writer, lambda: fig, out.path / f"sweep.{args.format}", args.format)


def main(argv=None):
    """Run the command line with `argv` (default ``sys.argv[1:]``); its exit status."""
    return common.command_main(build_parser, run_command, argv)


if __name__ == "__main__":
    sys.exit(main())
