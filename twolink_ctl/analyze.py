"""Command line: ``python -m twolink_ctl.analyze --law LAW [options]``.

Linearises the closed loop of one law (or all four) with
:mod:`twolink_ctl.analysis`, prints a report (poles, margins, the Ki limit
from each method, a verdict line per law) and writes, per law,
``LAW_analysis.json``, ``LAW_analysis.md`` and the figures of
:mod:`twolink_ctl.analysis_plots`, plus ``run.json``.  Also installed as
``twolink-analyze``.

Exit status: 0 success (an unstable gain set is a result, not an error),
2 a usage or input error (nothing is written), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

from . import analysis, cli
from .files import atomic_writer

FORMATS = ("png", "pdf", "svg")

_EXAMPLES = """\
examples:
  python -m twolink_ctl.analyze
      all four laws on Lewis Example 3.4-1; reports and figures in results/analysis/
  python -m twolink_ctl.analyze --law pid --ki 2500
      an integral gain above Kp*Kv = 2000: reported as unstable, with its poles
  python -m twolink_ctl.analyze --law ct --at 0.5 1.0 --out ct-analysis
      law 1, with the loop margins also at rest at q = (0.5, 1.0) rad

files written into DIR, for each law LAW (ct, ct-gravity, pd-gravity, pid):
  LAW_analysis.json   law, gains, times, poles (per time, [re, im] pairs),
                      max_real_part, min_damping, stable, margins (rest point),
                      margins_along_trajectory (min, max), and for pid
                      ki_limit_routh_hurwitz, ki_limit_linearized; infinite
                      values are the string "inf", missing ones "nan"
  LAW_analysis.md     the same as a report with tables and a verdict
  LAW_poles, LAW_bode, LAW_nyquist, LAW_margins, pid_ki_sweep  figures
and run.json (scenario, laws, versions, command line).  Other files in DIR
are left alone.

exit status: 0 success (also for an unstable gain set: that is the
result), 2 bad usage or input (nothing written), 130 interrupted.
"""


def build_parser(prog=None):
    """The argument parser of the command line."""
    parser = argparse.ArgumentParser(
        prog=prog or cli.program_name("twolink-analyze", "twolink_ctl.analyze"),
        usage="%(prog)s [--law LAW] [options]",
        description="Linearise the two-link arm's closed loop under a "
                    "computed-torque law (Lewis, Abdallah & Dawson, Example "
                    "3.4-1): closed-loop poles along the reference and at "
                    "rest, gain, phase and disk margins at the joint "
                    "torques, and for pid the limit Ki < Kp*Kv three ways.",
        epilog=_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    cli.add_law_argument(parser)
    cli.add_scenario_arguments(parser)
    group = parser.add_argument_group("analysis")
    group.add_argument("--times", type=cli.positive_whole_argument, default=analysis.DEFAULT_TIMES, metavar="N",
                       help="frozen times over one cycle of the reference, >= 1 "
                            f"(default {analysis.DEFAULT_TIMES})")
    group.add_argument("--at", type=cli.number_argument, nargs=2, action="append", metavar=("Q1", "Q2"),
                       help="also give the loop margins at rest at q = (Q1, Q2) [rad]; "
                            "may be repeated")
    group.add_argument("--simulation-check", action=argparse.BooleanOptionalAction,
                       default=True,
                       help="for pid: simulate the nonlinear arm at 0.8 and 1.25 x "
                            "Kp*Kv over --tf seconds (default: on; a few seconds)")
    output = parser.add_argument_group("output")
    output.add_argument("--out", default=os.path.join("results", "analysis"), metavar="DIR",
                        help="folder for the results; created if needed, other "
                             "files in it are kept (default: results/analysis/)")
    output.add_argument("--format", default="png", choices=FORMATS,
                        help="file format of the figures (default: png)")
    output.add_argument("--no-plots", action="store_true",
                        help="write the JSON and Markdown reports only, no figures")
    output.add_argument("--quiet", "-q", action="store_true",
                        help="print nothing but errors")
    return parser


# -- what is printed -------------------------------------------------------------

def _margin_line(name, m):
    gm = m.gain_margin
    kind = " (lower)" if m.gain_margin_kind == "lower" else ""
    db = f"{m.gain_margin_db:7.2f}" if math.isfinite(gm) and gm > 0 else "    inf"
    return (f"    {name:<9}{analysis.format_number(gm) + kind:>14}{db:>9}"
            f"{analysis.format_number(m.phase_margin_deg):>11}"
            f"{analysis.format_number(m.gain_crossover_rad_s):>12}"
            f"{analysis.format_number(m.phase_crossover_rad_s):>12}")


def report_text(result):
    """The terminal report of one law: a few tables and the verdict."""
    s, law = result.scenario, result.law
    gains = f"Kp = {s.kp:g}, Kv = {s.kv:g}" + (f", Ki = {s.ki:g}" if law.integral_action else "")
    along = result.trajectory
    lines = [
        f"law {law.name} ({law.title}): {gains}",
        f"  poles at rest [1/s]:  {analysis.format_poles(result.rest.poles[0])}",
        f"  along the reference ({along.times.size} frozen times): worst real part "
        f"{along.max_real_part:.5g} 1/s at t = {along.points[along.worst_index].t:.3g} s, "
        f"smallest damping ratio {along.min_damping:.4g}",
        f"  margins at the torques, {result.margins.point.label} "
        "(loop-at-a-time, the other loop closed):",
        f"    {'loop':<9}{'gain margin':>14}{'[dB]':>9}{'PM [deg]':>11}"
        f"{'wgc [rad/s]':>12}{'wpc [rad/s]':>12}",
    ]
    lines += [_margin_line(f"joint {j + 1}", m) for j, m in enumerate(result.margins.joints)]
    low, high = result.margins.disk_gain_range()
    lines.append(f"    disk margin alpha = {result.margins.disk_margin:.4g} (both joints at "
                 f"once: gain x{low:.3g} to x{analysis.format_number(high, 3)}, or phase "
                 f"±{result.margins.disk_phase_margin_deg():.3g} deg)")
    for extra in result.margins_at:
        lines.append(f"  margins at {extra.point.label}:")
        lines += [_margin_line(f"joint {j + 1}", m) for j, m in enumerate(extra.joints)]
        lines.append(f"    disk margin alpha = {extra.disk_margin:.4g}")
    ranges = result.margins_along_trajectory
    pm = [ranges.range(j, "phase_margin_deg") for j in range(2)]
    gm = [ranges.range(j, "gain_margin") for j in range(2)]
    dm = ranges._range(ranges.disk_margins())
    lines.append(
        "  margins along the reference: phase margin "
        f"{min(p[0] for p in pm):.4g} to {max(p[1] for p in pm):.4g} deg, gain margin "
        f"{analysis.format_number(min(g[0] for g in gm))} to {analysis.format_number(max(g[1] for g in gm))}, "
        f"disk margin {dm[0]:.4g} to {dm[1]:.4g}")
    if law.integral_action:
        rh, lin = result.ki_limit_routh_hurwitz, result.ki_limit_linearized
        lines.append(f"  Ki limit: Routh-Hurwitz Kp Kv = {rh:.6g}; linearised diagram "
                     f"{lin:.10g} (relative difference {abs(lin - rh) / rh:.1e})")
        for check in result.simulation_checks:
            lines.append(f"            simulation at Ki = {check.ki:.6g} ({check.factor:g} x "
                         f"Kp Kv, {check.tf:g} s): {check.verdict}, error growth "
                         f"x{check.growth:.3g}")
    lines.append(f"  verdict: {result.verdict}")
    return "\n".join(lines)


# -- what is written -------------------------------------------------------------

def write_reports(result, out, figures=()):
    """``LAW_analysis.json`` and ``LAW_analysis.md``, each written atomically.

    `figures` (paths in `out`) are shown at the end of the Markdown report.
    """
    name = result.law.name
    json_path, md_path = out / f"{name}_analysis.json", out / f"{name}_analysis.md"
    # allow_nan=False: a NaN or infinity that escaped json_number is a bug
    # to raise here, not an invalid file to hand over.
    text = json.dumps(result.to_json_dict(), indent=2, allow_nan=False)
    with atomic_writer(json_path) as stream:
        stream.write(text + "\n")
    with atomic_writer(md_path) as stream:
        stream.write(result.to_markdown(figures=[Path(f).name for f in figures]))
    return [json_path, md_path]


def _check_before_writing(args):
    """Everything about the input that can be wrong, before a file is written."""
    scenario = cli.scenario_from_args(args)
    laws = cli.laws_from_args(args)
    at = [tuple(q) for q in (args.at or [])]
    return scenario, laws, at


def run_command(args, parser, argv):
    """The body of the command: validate, analyse, print, write."""
    scenario, laws, at = _check_before_writing(args)
    out = cli.prepare_output_dir(args.out)
    command = parser.prog.split() + list(sys.argv[1:] if argv is None else argv)
    say = (lambda text="": None) if args.quiet else (lambda text="": print(text, flush=True))
    if not args.no_plots:
        import matplotlib

        matplotlib.use("Agg")
        from . import analysis_plots

    started = time.perf_counter()
    files, verdicts = [], {}
    for law in laws:
        result = analysis.analyze(law, scenario, times=args.times, at=at,
                                  simulation=args.simulation_check and law.integral_action,
                                  simulation_tf=scenario.tf)
        figures = [] if args.no_plots else \
            analysis_plots.save_figures(result, out, fmt=args.format)
        files += write_reports(result, out, figures) + figures
        verdicts[law.name] = {"stable": bool(result.stable), "verdict": result.verdict}
        say(report_text(result))
        say()
    files.append(cli.write_run_record(
        out, scenario, laws, command,
        extra={"analysis": {"times": args.times, "at": [list(q) for q in at],
                            "simulation_check": bool(args.simulation_check),
                            "verdicts": verdicts,
                            "files": sorted(p.name for p in files)}}))
    say(f"wrote {len(files)} files to {out}{os.sep} in {time.perf_counter() - started:.1f} s")
    return cli.EXIT_OK


def main(argv=None):
    """Run the command line with `argv` (default ``sys.argv[1:]``).

    Returns the exit status (0, 2 or 130) instead of raising
    :class:`SystemExit`, so it can be called from Python and tests.
    """
    parser = build_parser()
    with warnings.catch_warnings(record=True) as caught:
        # A terminal gets one-line messages, not Python warnings with
        # file names and source lines.
        warnings.simplefilter("always")
        status = cli.run(parser, lambda args: run_command(args, parser, argv), argv)
    _report_warnings(parser.prog, caught)
    return status


def _report_warnings(prog, caught):
    """Print each distinct warning once, on one line."""
    seen = set()
    for warning in caught:
        lines = str(warning.message).strip().splitlines()
        if lines and lines[0] not in seen:
            seen.add(lines[0])
            print(f"{prog}: warning: {lines[0]}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
