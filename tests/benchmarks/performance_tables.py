"""The tables of a benchmark run (run.py's JSON) as Markdown.

One rendering for the terminal and for docs/performance.md, which holds
the output of ``python tests/benchmarks/run.py --markdown FILE.json``
between its ``<!-- tables -->`` markers (tests/test_compiled.py checks that
the page and the committed JSON agree).
"""

from __future__ import annotations

from pathlib import Path

#: Issue 10's targets, shown beside the measured figures.
TARGETS = {
    "simulate": "<= 3x (stretch 1.5x)",
    "simulate --law pid": "<= +1.2 s",
    "simulate (all laws)": "<= +2.5 s",
    "simulate --law 1 --law 2 --law 3 --law 4": "<= +2.5 s",
    "simulate --law pid --no-plots": "<= +0.4 s",
    "analyze --law pid": "<= +1.5 s",
    "analyze (all laws)": "<= +3 s",
    "sweep": ">= 1.7x",
}


def seconds(value, unit="s"):
    scale = {"s": 1.0, "ms": 1e3}[unit]
    return f"{value * scale:.3g} {unit}"


def spread(figure, unit="s", suffix=None):
    """``median (min to max)`` of a spread dict, for prose: one range, written with "to"."""
    scale = 1.0 if suffix is not None else {"s": 1.0, "ms": 1e3}[unit]
    after = suffix if suffix is not None else f" {unit}"
    return (f"{number(figure['median'] * scale)}{after} "
            f"({number(figure['min'] * scale)} to {number(figure['max'] * scale)}{after})")


def median(figure, scale=1.0):
    """A table cell: the median of a spread dict, one number."""
    return number(figure["median"] * scale)


def interval(figure, scale=1.0):
    """A table cell for a range: ``min to max``."""
    return f"{number(figure['min'] * scale)} to {number(figure['max'] * scale)}"


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def machine_line(results):
    m = results["machine"]
    busy = "busy (other work was running: rerun when quiet)" if results.get("busy") \
        else "quiet"
    return (f"Measured {results['date']} on {m['platform']}, {m['cores']} cores; Python "
            f"{m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}, python-control "
            f"{m['control']}, twolink_ctl {m['twolink_ctl']}.  Load average "
            f"{results['load_before']} before, {results['load_after']} after: {busy}."
            + ("  `--quick`: a smoke run, not figures to quote." if results["quick"] else "")
            + "\n")


def simulate_table(section):
    solver = section["solver"]
    rows = []
    for law, case in section["laws"].items():
        plain = case.get("python_control_s")
        rows.append([
            f"`{law}`", median(case["simulate_s"], 1e3), median(case["flat_solve_ivp_s"], 1e3),
            median(case["ratio"]), interval(case["ratio"]), median(case["cpu_ratio"]),
            case["rhs_calls"], case["flat_rhs_calls"], median(case["floor_ratio"]),
            "" if plain is None else number(plain),
            "" if plain is None else number(case["python_control_over_compiled"], 2),
            "" if plain is None else number(case["compiled_minus_python_control"], 1)])
    caption = (f"{solver['method']}, rtol {solver['rtol']:.0e}, atol {solver['atol']:.0e}; "
               f"target {TARGETS['simulate']} the flat `solve_ivp`.  Times and ratios are "
               "medians over the repeats; the ratio's range is their smallest to largest.\n")
    return caption + "\n" + table(
        ["law", "`tc.simulate` [ms]", "flat `solve_ivp` [ms]", "ratio", "ratio, range",
         "ratio of CPU times", "RHS calls, diagram", "RHS calls, flat",
         "flat RHS through `input_output_response`, ratio",
         "python-control's own evaluation [s]", "its time over the compiled one",
         "max abs difference, compiled vs python-control"], rows)


def tolerance(row):
    return f"{row['rtol']:.0e}" if row["rtol"] == row["atol"] else \
        f"{row['rtol']:.0e} / {row['atol']:.0e}"


def error(value):
    return "did not finish" if value is None else f"{value:.1e}"


def work_precision_table(table_by_law):
    """Three tables, one figure per cell: the error, the RHS calls, the time."""
    laws = list(table_by_law)
    first = table_by_law[laws[0]]
    parts = []
    for title, cell in (
            ("Largest error in q [rad]", lambda e: error(e["max_error_rad"])),
            ("Right-hand-side calls", lambda e: e["rhs_calls"]),
            ("Wall time [ms], median", lambda e: number(e["wall_s"]["median"] * 1e3))):
        rows = []
        for index, row in enumerate(first):
            rows.append([row["method"], tolerance(row)]
                        + [cell(table_by_law[law][index]) for law in laws])
        parts.append(f"{title}:\n\n" + table(["method", "rtol (/ atol)"]
                                              + [f"`{law}`" for law in laws], rows))
    return "\n".join(parts)


def _setting(choice):
    """``**method, rtol, atol** (worst error, calls, time per run``, unclosed."""
    return (f"**{choice['method']}, rtol {choice['rtol']:.0e}, atol {choice['atol']:.0e}** "
            f"(worst error {choice['worst_error_rad']:.1e} rad, "
            f"{choice['rhs_calls_per_run']:.0f} RHS calls and "
            f"{seconds(choice['wall_s_per_run'], 'ms')} per run")


def default_line(choice):
    if choice is None:
        return "No candidate kept every law within the goal.\n"
    return (f"Cheapest setting within {choice['goal_rad']:.0e} rad on every sample of every "
            f"law: {_setting(choice)}).\n")


def accurate_line(choice):
    if choice is None:
        return "No candidate kept every law within 1e-8 rad.\n"
    goal = choice.get("goal_rad", 1e-8)
    line = f"Cheapest setting within {goal:.0e} rad on every law: {_setting(choice)})."
    floors = choice.get("floors")
    if floors:
        line += (f"  At that setting the same equations as one flat function take "
                 f"{seconds(floors['flat_solve_ivp_s'], 'ms')} in `solve_ivp`, and "
                 f"{seconds(floors['flat_through_input_output_response_s'], 'ms')} through "
                 f"`control.input_output_response` (medians over the laws).")
    return line + "  Drake at equal error: the ensemble section.\n"


def cli_table(cli):
    rows = [["`python -c \"import control\"`", median(cli["import_control_s"]), "", "", "",
             ""]]
    for name, case in cli.items():
        if name == "import_control_s":
            continue
        rows.append([f"`python -m twolink_ctl.{name}`", median(case["s"]),
                     median(case["minus_import_s"]), interval(case["minus_import_s"]),
                     TARGETS.get(name, ""), case["exit"]])
    return table(["command", "time [s]", "more than the import [s]",
                  "more than the import, range [s]", "target", "exit status"], rows)


def sweep_line(sweep):
    if "skipped" in sweep:
        return f"Sweep: skipped ({sweep['skipped']}).\n"
    others = ""
    if "loky_fresh_speedup" in sweep:
        others = (f"; on joblib's loky workers started for it (their start imports "
                  f"python-control) {spread(sweep['loky_fresh_workers_s'])}, speed-up "
                  f"{spread(sweep['loky_fresh_speedup'], suffix='x')}, and on loky workers "
                  f"kept from the sweep before {spread(sweep['loky_kept_workers_s'])}, "
                  f"speed-up {spread(sweep['loky_kept_speedup'], suffix='x')}")
    elif "fresh_workers_speedup" in sweep:
        others = (f"; with workers started for it (their start imports python-control) "
                  f"{spread(sweep['two_fresh_workers_s'])}, speed-up "
                  f"{spread(sweep['fresh_workers_speedup'], suffix='x')}")
    where = f" ({sweep['backend']})" if "backend" in sweep else ""
    return (f"Sweep of `{sweep['law']}` over {sweep['points']} values of Ki: serial "
            f"{spread(sweep['serial_s'])}, 2 workers{where} {spread(sweep['two_workers_s'])}, "
            f"speed-up {spread(sweep['speedup'], suffix='x')} (target "
            f"{TARGETS['sweep']}){others}.\n")


def markdown(results):
    """Every table of `results` (run.py's JSON), in Markdown."""
    parts = [machine_line(results),
             "### A simulation against its flat equations\n",
             *(simulate_table(section) for section in results["simulate"]),
             "### Work and precision (defaults' time grid, error in q against rtol = "
             "atol = 1e-13)\n", work_precision_table(results["work_precision"]),
             default_line(results["default"]),
             *([accurate_line(results["accurate"])] if "accurate" in results else []),
             "### The command line\n", cli_table(results["cli"]),
             "### Sweeps\n", sweep_line(results["sweep"])]
    if "ensemble" in results:
        parts += ["### Ensembles\n", ensemble_markdown(results["ensemble"])]
    return "\n".join(parts)


# -- ensembles ----------------------------------------------------------------

def number(value, digits=3):
    """A number for a table cell: `digits` significant figures, a true minus sign."""
    text = f"{value:,.0f}" if abs(value) >= 10 ** digits else f"{value:.{digits}g}"
    return text.replace("-", "\u2212")


def span(figure, scale=1.0, digits=3):
    """``min to max`` of a spread, for the prose beside a table."""
    return f"{number(figure['min'] * scale, digits)} to {number(figure['max'] * scale, digits)}"


def ensemble_machine_line(section):
    m = section["machine"]
    cores = m["cores"] or 1
    loaded = section["load_before"] is not None and section["load_before"] > 0.5 * cores
    state = ("loaded: other work was running, so the absolute times are high; the ratios "
             "are formed within this run" if loaded else "quiet")
    return (f"Measured {section['date']} {section.get('time', '')} on {m['platform']}, "
            f"{m['cores']} cores; Python {m['python']}, NumPy {m['numpy']}, SciPy "
            f"{m['scipy']}, python-control {m['control']}, twolink_ctl {m['twolink_ctl']}"
            + (f", Drake {section['drake']['version']}" if "version" in section["drake"]
               else "")
            + f".  Load average {section['load_before']} before, {section['load_after']} "
              f"after ({cores} cores): {state}."
            + ("  `--quick`: a smoke run, not figures to quote." if section["quick"] else "")
            + "\n")


def ensemble_markdown(section):
    """The ensemble section (run.py --ensemble) in Markdown."""
    mc, sweep = section["monte_carlo"], section["sweep"]
    parts = [ensemble_machine_line(section)]
    parts.append("#### The Monte Carlo study\n")
    parts.append(
        f"{mc['members']:,} arms of `pid` (m1, m2, a1, a2 each within \u00b120 % of Lewis's, "
        f"the controller believing Lewis's arm), 10 s each, as one batch on one core: "
        f"**{number(mc['batch_s'])} s**, every checked member within "
        f"{mc['max_error_vs_own_runs_rad']:.1e} rad of its own `tc.simulate` (DOP853, rtol = "
        f"atol = {mc['tol']:.0e} per member).  Today's per-run sweep (`tc.sweep`, one worker) "
        f"took {number(sweep['timed_s'])} s for the first {sweep['timed_points']} of them, "
        f"{number(sweep['per_point_s'] * 1e3)} ms a run: {number(sweep['all_points_s'])} s "
        f"for all at that rate, **{number(mc['speedup_over_sweep'])}\u00d7** the batch's "
        "time.\n")
    drake = section["drake"]
    loop = drake.get("loop")
    if loop:
        parts.append(
            f"Drake's loop at equal error: {drake['version']}'s {loop['integrator']} at "
            f"accuracy {loop['accuracy']:.0e} ({loop['mode']}), the cheapest Drake setting "
            f"whose error against the closed form ({loop['drake_error_rad']:.1e} rad) is no "
            f"larger than the batch's ({loop['batch_error_rad']:.1e} rad), took "
            f"{number(loop['wall_s'])} s for {loop['runs']} runs: "
            f"{number(loop['loop_s'])} s for {loop['members']:,}, against "
            f"{number(loop['batch_s'])} s for the batch of {loop['members']:,} "
            f"(**{number(loop['speedup'])}\u00d7**).\n")
    elif "missing" in drake:
        parts.append(f"Drake: {drake['missing']}.\n")
    parts.append("#### Cost against the number of members\n")
    rows = [[f"{row['members']:,}", number(row["wall_s"]["median"]),
             number(row["per_member_ms"]), f"{row['max_error_vs_own_runs_rad']:.1e}",
             row["checked_members"]] for row in section["scaling"]]
    parts.append(table(["members", "wall time [s]", "per member [ms]",
                        "max error vs own runs [rad]", "members checked"], rows))
    parts.append("Chunks of one batch of "
                 f"{section['chunks'][0]['members']:,} members:\n")
    parts.append(table(["chunk [members]", "wall time [s]", "per member [ms]"],
                       [[f"{row['chunk']:,}", number(row["wall_s"]),
                         number(row["per_member_ms"])] for row in section["chunks"]]))
    parts.append("The batch's own tolerance, 1,000 members of the Monte Carlo study:\n")
    parts.append(table(["method", "rtol = atol", "wall time [s]", "RHS calls",
                        "max error vs own runs [rad]"],
                       [[row["method"], f"{row['rtol']:.0e}", number(row["wall_s"]["median"]),
                         row["rhs_calls"], f"{row['max_error_vs_own_runs_rad']:.1e}"]
                        for row in section["precision"]]))
    same = section["same_law"]
    parts.append("#### Against Drake, the same law at the same error\n")
    parts.append("Full computed torque with PID (`M(q)(ddq_d + Kv de + Kp e + Ki eps) + "
                 "V + G`, Drake's `InverseDynamicsController`), exact model; error in q "
                 "against the closed form of the error's linear dynamics, 1,000 samples "
                 "over 10 s.\n")
    rows = [["`tc.simulate`", row["method"], f"{row['tol']:.0e}",
             number(row["wall_s"]["median"] * 1e3), row["rhs_calls"],
             f"{row['max_error_rad']:.1e}"] for row in same["tc_simulate"]]
    rows += [[f"batch of {row['members']:,}, per member", row["method"], f"{row['tol']:.0e}",
              number(row["wall_s"] / row["members"] * 1e3), row["rhs_calls"],
              f"{row['max_error_rad']:.1e}"] for row in same["batch"]]
    for row in drake.get("table", []):
        rows.append([f"Drake, {row['mode']}", row["integrator"], f"{row['accuracy']:.0e}",
                     number(row["wall_s"]["median"] * 1e3), row["derivative_evaluations"],
                     f"{row['max_error_rad']:.1e}"])
    parts.append(table(["run", "integrator", "accuracy (rtol = atol)", "wall time [ms]",
                        "derivative evaluations", "max error [rad]"], rows))
    if drake.get("table"):
        parts.append("Drake's *samples* runs stop the simulator at every sample (what a "
                     "logger publishing at the sample period does); its *dense* runs "
                     "advance once and read the samples from the integrator's dense output. "
                     "A batch's derivative evaluations are calls of the whole batch.\n")
    return "\n".join(parts)


def ensemble_plot(section, path):
    """Wall time and time per member against N, log-log (docs/images)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = section["scaling"]
    members = [row["members"] for row in rows]
    wall = [row["wall_s"]["median"] for row in rows]
    per = [row["per_member_ms"] for row in rows]
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    axes[0].loglog(members, wall, "o-", label="batch")
    sweep = section["sweep"]["per_point_s"]
    axes[0].loglog(members, [sweep * n for n in members], "--", color="0.5",
                   label="per-run sweep, pid (its rate)")
    loop = section["drake"].get("loop")
    if loop:
        axes[0].loglog(members, [loop["wall_s"] / loop["runs"] * n for n in members], ":",
                       color="C3", label="Drake loop, computed torque + PID, equal error (its rate)")
    axes[0].set(xlabel="members N", ylabel="wall time [s]", title="cost of N runs")
    axes[0].legend(frameon=False)
    axes[1].loglog(members, per, "o-")
    axes[1].set(xlabel="members N", ylabel="time per member [ms]", title="cost per member")
    for axis in axes:
        axis.grid(True, which="both", alpha=0.3)
    figure.suptitle(f"pid, 10 s runs, one core ({section['date']}, load "
                    f"{section['load_before']})", fontsize=9)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
