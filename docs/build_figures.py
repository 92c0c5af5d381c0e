"""Make everything the docs show that comes from running the code.

Run ``python docs/build_figures.py`` (``mkdocs build`` and ``mkdocs serve``
run it through ``docs/hooks.py``).  It writes, into ``docs/generated/``
(not under version control):

- ``results/examples/NAME/`` and ``NAME.txt`` for each lesson
  ``examples/NAME.py``: its figures, and what it printed, which the
  lesson's page includes.  The lesson runs exactly as its page tells a
  reader to run it (``python examples/NAME.py``, from the folder
  ``generated/``), so the folder it prints is the one the page names;
- ``diagrams/LAW.svg`` and ``diagrams/LAW.dot``: the closed loop of each law,
  drawn by :func:`twolink_ctl.diagram_dot` from the diagram's own wiring
  (needs Graphviz's ``dot``: a missing ``dot`` fails the build);
- ``laws.md``: the table of laws, from :data:`twolink_ctl.LAWS`;
- ``landing/``: the figure of the home page;
- ``analysis.md`` and ``analysis/``: the linearised analysis of Example
  3.4-1's laws as tables (made by :mod:`twolink_ctl.report`, as the
  command's reports are), and the figures of two of them;
- ``numbers.json``: every number the prose quotes, by name (``{{ name }}``
  in a page, filled in by ``docs/hooks.py``): the scenario's values, the
  numbers each lesson recorded (``LESSON.NAME``, from the lesson's own
  ``numbers.json``), and those of the home and analysis pages.

Any failure stops with a message, so ``mkdocs build --strict`` never
publishes a page whose figures or numbers are missing or stale.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "docs" / "generated"
NUMBERS = GENERATED / "numbers.json"
EXAMPLES = ROOT / "examples"
#: Where a lesson writes when run as its page shows (``_common.arguments``).
LESSON_OUTPUT = Path("results", "examples")


#: Lessons that run longest (robustness: about 1,300 simulations), started
#: first so that the others run beside them instead of after them.
LONGEST_LESSONS = ("robustness",)


def lessons():
    """The lesson scripts: ``examples/*.py`` but ``_common.py``, the longest first."""
    names = sorted(p.stem for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))
    return sorted(names, key=lambda name: name not in LONGEST_LESSONS)


def run_lesson(name):
    """Run ``examples/NAME.py`` in GENERATED as a reader would; keep its stdout."""
    env = dict(os.environ, MPLBACKEND="Agg")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py")],
                          cwd=GENERATED, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise SystemExit(f"examples/{name}.py failed (exit {done.returncode}):\n"
                         f"{done.stderr}")
    (GENERATED / f"{name}.txt").write_text(done.stdout)
    return name, time.perf_counter() - start


#: The command-line run lesson 5's page shows, with its law file.
LAW_FILE_COMMAND = ["-m", "twolink_ctl.simulate", "--law", "examples/my_law.py:pd_feedforward",
                    "--no-plots"]


def law_file_run():
    """``my_law_cli.txt``: lesson 5's law file run by the simulate command.

    Run in GENERATED, where a copy of ``examples/my_law.py`` stands at the
    same relative path as in the source folder, so the command and the
    folders it prints are those on the page.
    """
    (GENERATED / "examples").mkdir(exist_ok=True)
    shutil.copy(EXAMPLES / "my_law.py", GENERATED / "examples" / "my_law.py")
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, *LAW_FILE_COMMAND], cwd=GENERATED,
                          capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise SystemExit(f"python {' '.join(LAW_FILE_COMMAND)} failed "
                         f"(exit {done.returncode}):\n{done.stderr}")
    (GENERATED / "my_law_cli.txt").write_text(done.stdout)


def lesson_numbers(name):
    """``{"NAME.key": text}`` from the lesson's ``numbers.json``, if it wrote one."""
    path = GENERATED / LESSON_OUTPUT / name / "numbers.json"
    if not path.is_file():
        return {}
    return {f"{name}.{key}": entry["text"]
            for key, entry in json.loads(path.read_text()).items()}


def diagrams():
    import twolink_ctl as tc
    from twolink_ctl.graph import render_dot

    if shutil.which("dot") is None:
        raise SystemExit("Graphviz 'dot' is needed to draw the block diagrams "
                         "(Debian/Ubuntu: apt-get install graphviz)")
    folder = GENERATED / "diagrams"
    folder.mkdir(exist_ok=True)
    for law in tc.LAWS:
        dot = tc.diagram_dot(law)
        (folder / f"{law}.dot").write_text(dot)
        render_dot(dot, folder / f"{law}.svg")
    dot = tc.diagram_dot("pid", reference="input")
    (folder / "pid_input.dot").write_text(dot)
    render_dot(dot, folder / "pid_input.svg")


def law_table():
    import twolink_ctl as tc

    rows = ["| # | name | law | reads | feed-forward $\\ddot q_d$ | integral |",
            "|---|---|---|---|---|---|"]
    for law in tc.LAWS.values():
        yes = lambda flag: "yes" if flag else "no"  # noqa: E731
        reads = ", ".join(f"`{signal}`" for signal in law.reads)
        rows.append(f"| {law.number if law.number is not None else ''} | `{law.name}` | "
                    f"`{law.formula}` | {reads} | {yes(law.feeds_forward)} | "
                    f"{yes(law.integral_action)} |")
    (GENERATED / "laws.md").write_text("\n".join(rows) + "\n")


def scenario_numbers():
    """Example 3.4-1's values, as the pages quote them (``scenario.kp`` ...)."""
    import twolink_ctl as tc

    s = tc.Scenario()
    trajectory = s.trajectory
    values = {"kp": s.kp, "kv": s.kv, "ki": s.ki, "m1": s.arm.m1, "m2": s.arm.m2,
              "a1": s.arm.a1, "a2": s.arm.a2, "g": s.arm.g, "tf": s.tf,
              "samples": s.samples, "rtol": s.rtol, "atol": s.atol,
              "A1": trajectory.amplitude[0], "A2": trajectory.amplitude[1],
              "P": trajectory.period, "cycle": trajectory.cycle_time,
              "q1_0": s.x0[0], "q2_0": s.x0[1],
              "kpkv": s.kp * s.kv, "double_root": -s.kv / 2,
              "time_constant": 2 / s.kv}
    numbers = {f"scenario.{key}": f"{value:g}" for key, value in values.items()}
    numbers["scenario.method"] = s.method
    numbers["scenario.omega"] = f"{np.pi / trajectory.period:.4g}"
    matlab = tc.MATLAB_ODE23
    numbers.update({"matlab.method": matlab["method"], "matlab.rtol": f"{matlab['rtol']:g}",
                    "matlab.atol": f"{matlab['atol']:g}"})
    return numbers


def landing():
    """The home page's figure, and the steady errors its caption quotes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import twolink_ctl as tc
    from twolink_ctl import plotting

    folder = GENERATED / "landing"
    folder.mkdir(exist_ok=True)
    laws = [name for name, law in tc.LAWS.items() if law.number is not None]
    results = [tc.simulate(law) for law in laws]
    fig = plotting.comparison_errors_figure(results, log=True)
    plotting.save_figure(fig, folder / "comparison_errors.png")
    plt.close(fig)
    return {f"landing.{r.law.name}": f"{r.metrics()['max_error_last_half']:.1e}"
            for r in results}


def analysis_report():
    """``analysis.txt``, the analysis page's figures, and its numbers."""
    import twolink_ctl as tc
    from twolink_ctl import analysis

    scenario = tc.Scenario()
    laws = [name for name, law in tc.LAWS.items() if law.number is not None]
    results = {law: analysis.analyze(law, scenario) for law in laws}
    (GENERATED / "analysis.md").write_text(analysis_tables(scenario, results))
    analysis_figures(results)
    return analysis_numbers(scenario, results)


def analysis_tables(scenario, results):
    """The poles and margins of each law as Markdown tables, by :mod:`twolink_ctl.report`."""
    from twolink_ctl import report
    from twolink_ctl.analysis.ki_limit import KI_LIMIT_METHOD

    poles = report.table(
        ["law", "poles at rest, q = (0, 0) [1/s]", "worst Re along the reference [1/s]",
         "least damping", "verdict"],
        [[f"`{law}`", report.format_poles(r.rest.poles[0]),
          report.format_number(r.trajectory.max_real_part),
          report.format_number(r.trajectory.min_damping), r.trajectory.verdict]
         for law, r in results.items()])
    margins = report.margin_table([r.margins for r in results.values()], "markdown",
                                  labels=[f"`{law}`" for law in results], disk=True)
    parts = ["**Closed-loop poles**", "", poles, "",
             "**Loop margins at the joint torques**, at rest $q = (0, 0)$, one loop at a time",
             "", margins]
    for law, r in results.items():
        if r.law.integral_action:
            parts += ["", f"**The $K_i$ limit of `{law}`**: Routh–Hurwitz "
                      f"$K_p K_v$ = {report.format_number(r.ki_limit_routh_hurwitz)}, "
                      f"the linearised diagram ({KI_LIMIT_METHOD}) "
                      f"{report.format_number(r.ki_limit_linearized, 10)} (relative difference "
                      f"{report.format_relative_difference(r.ki_limit_linearized / r.ki_limit_routh_hurwitz - 1)}); "
                      f"the lower gain margin at rest is "
                      f"$K_i/(K_p K_v)$ = {report.format_number(scenario.ki / r.ki_limit_routh_hurwitz)}."]
    return "\n".join(parts) + "\n"


def analysis_numbers(scenario, results):
    """The numbers the analysis page's prose quotes."""
    import twolink_ctl as tc
    from twolink_ctl import analysis, report
    from twolink_ctl.analysis.ki_limit import KI_LIMIT_METHOD

    numbers = {}
    ct_joint = results["ct"].margins.joints[0]
    numbers["analysis.ct_crossover"] = f"{ct_joint.gain_crossover_rad_s:.2f}"
    numbers["analysis.ct_phase_margin"] = f"{ct_joint.phase_margin_deg:.2f}"
    pid = results["pid"]
    joint = pid.margins.joints[0]
    numbers["analysis.pid_gain_margin"] = f"{joint.gain_margin:.3g}"
    numbers["analysis.pid_gain_margin_db"] = f"{-20 * np.log10(joint.gain_margin):.3g}"
    numbers["analysis.pid_inverse_gain_margin"] = f"{1 / joint.gain_margin:.3g}"
    numbers["analysis.pid_phase_crossover"] = f"{joint.phase_crossover_rad_s:.3g}"
    numbers["analysis.pid_crossover"] = f"{joint.gain_crossover_rad_s:.2f}"
    numbers["analysis.pid_phase_margin"] = f"{joint.phase_margin_deg:.1f}"
    worst = pid.trajectory.max_real_parts
    numbers["analysis.pid_frozen_worst_min"] = f"{worst.min():.3f}"
    numbers["analysis.pid_frozen_worst_max"] = f"{worst.max():.3f}"
    numbers["analysis.pid_rest_worst"] = f"{pid.rest.poles[0].real.max():.3f}"
    numbers["analysis.frozen_times"] = f"{pid.trajectory.times.size:d}"
    along = pid.margins_along_trajectory
    phase = np.concatenate([along.values(j, "phase_margin_deg") for j in range(2)])
    gain = np.concatenate([along.values(j, "gain_margin") for j in range(2)])
    numbers["analysis.pid_phase_margin_min"] = f"{phase.min():.1f}"
    numbers["analysis.pid_phase_margin_max"] = f"{phase.max():.1f}"
    numbers["analysis.pid_gain_margin_min"] = f"{gain.min():.2f}"
    numbers["analysis.pid_gain_margin_max"] = f"{gain.max():.2f}"
    slowest = {law: -r.trajectory.max_real_part for law, r in results.items()}
    numbers["analysis.pid_slowest"] = f"{slowest['pid']:.2g}"
    numbers["analysis.others_slowest"] = f"{min(v for k, v in slowest.items() if k != 'pid'):.2g}"
    ct_poles = results["ct"].trajectory
    numbers["analysis.ct_frozen_spread"] = \
        f"{np.abs(np.concatenate(ct_poles.poles) + scenario.kv / 2).max():.0e}"
    numbers["analysis.ki_limit"] = report.format_number(pid.ki_limit_linearized, 10)
    numbers["analysis.ki_limit_method"] = KI_LIMIT_METHOD
    numbers["analysis.cancellation_tolerance"] = f"{analysis.margins.CANCELLATION_TOLERANCE:.0e}"
    # Above the horizontal, gravity's stiffness dG/dq is negative: the arm
    # alone, M s^2 + dG/dq, has real poles in the right half-plane.
    tilted_q = np.array([0.3, 0.0])
    tilted = analysis.loop_margins("pd-gravity", scenario, at=tuple(tilted_q))
    numbers["analysis.tilted_q1"] = f"{tilted_q[0]:g}"
    numbers["analysis.tilted_gain_margin"] = f"{tilted.joints[0].gain_margin:.2g}"
    step = 1e-6
    stiffness = np.column_stack([(tc.gravity_torque(tilted_q + step * d, scenario.arm)
                                  - tc.gravity_torque(tilted_q - step * d, scenario.arm))
                                 / (2 * step) for d in np.eye(2)])
    squares = np.linalg.eigvals(-np.linalg.solve(tc.mass_matrix(tilted_q, scenario.arm),
                                                 stiffness)).real
    unstable = np.sort(np.sqrt(squares[squares > 0]))
    numbers["analysis.tilted_plant_poles"] = " and ".join(f"+{p:.2f}" for p in unstable)
    return numbers


def analysis_figures(results):
    """Pole map, Bode, Nyquist and margin figures of ct and pid (the analysis page)."""
    import matplotlib
    matplotlib.use("Agg")

    from twolink_ctl import plotting

    folder = GENERATED / "analysis"
    folder.mkdir(exist_ok=True)
    for law in ("ct", "pid"):
        plotting.save_analysis_figures(results[law], folder)


def main():
    start = time.perf_counter()
    if GENERATED.exists():
        shutil.rmtree(GENERATED)
    GENERATED.mkdir(parents=True)
    numbers = {}
    # The lessons are separate processes: run two at a time while this one
    # draws the diagrams and the landing figure.
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = [pool.submit(run_lesson, name) for name in lessons()]
        law_file = pool.submit(law_file_run)
        diagrams()
        law_table()
        numbers.update(scenario_numbers())
        numbers.update(landing())
        numbers.update(analysis_report())
        timings = [job.result() for job in jobs]
        law_file.result()
    for name, seconds in timings:
        numbers.update(lesson_numbers(name))
        print(f"docs: examples/{name}.py ran in {seconds:.1f} s")
    NUMBERS.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n")
    print(f"docs: generated/ built in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
