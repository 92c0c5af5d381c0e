"""Make everything the docs show that comes from running the code.

Run ``python docs/build_figures.py`` (``mkdocs build`` and ``mkdocs serve``
run it through ``docs/hooks.py``).  It writes, into ``docs/generated/``
(not under version control):

- ``NAME/`` and ``NAME.txt`` for each lesson ``examples/NAME.py``: its
  figures, and what it printed, which the lesson's page includes;
- ``diagrams/LAW.svg`` and ``diagrams/LAW.dot``: the closed loop of each law,
  drawn by :func:`twolink_ctl.diagram_dot` from the diagram's own wiring
  (needs Graphviz's ``dot``: a missing ``dot`` fails the build);
- ``laws.md``: the table of laws, from :data:`twolink_ctl.LAWS`;
- ``landing/``: the figures of the home page;
- ``analysis.txt`` and ``analysis/``: the linearised analysis of the four
  laws, and the figures of two of them.

Any failure stops with a message, so ``mkdocs build --strict`` never
publishes a page whose figures or numbers are missing or stale.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "docs" / "generated"
EXAMPLES = ROOT / "examples"


def lessons():
    return sorted(p.stem for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))


def run_lesson(name):
    """Run ``examples/NAME.py --out NAME`` in GENERATED; keep its stdout."""
    env = dict(os.environ, MPLBACKEND="Agg")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--out", name],
                          cwd=GENERATED, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise SystemExit(f"examples/{name}.py failed (exit {done.returncode}):\n"
                         f"{done.stderr}")
    (GENERATED / f"{name}.txt").write_text(done.stdout)
    return name, time.perf_counter() - start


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

    rows = ["| # | name | law | feed-forward `ddq_d` | cancels `V(q, dq)` | integral |",
            "|---|---|---|---|---|---|"]
    for law in tc.LAWS.values():
        yes = lambda flag: "yes" if flag else "no"  # noqa: E731
        rows.append(f"| {law.number} | `{law.name}` | `{law.formula}` | "
                    f"{yes(law.acceleration_feedforward)} | "
                    f"{yes(law.coriolis_compensation)} | {yes(law.integral_action)} |")
    (GENERATED / "laws.md").write_text("\n".join(rows) + "\n")


def landing():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import twolink_ctl as tc
    from twolink_ctl import plots

    folder = GENERATED / "landing"
    folder.mkdir(exist_ok=True)
    results = [tc.simulate(law) for law in tc.LAWS]
    fig = plots.comparison_errors_figure(results, log=True)
    plots.save_figure(fig, folder / "comparison_errors.png")
    plt.close(fig)


def analysis_report():
    import numpy as np

    import twolink_ctl as tc
    from twolink_ctl import analysis

    lines = ["Closed-loop poles, Lewis Example 3.4-1 (Kp = 100, Kv = 20, Ki = 500)",
             "",
             f"{'':<11}{'at rest, q = (0, 0)':<39}{'frozen along the trajectory'}",
             f"{'law':<11}{'poles [1/s]':<39}{'worst Re':>9}{'damping':>9}  verdict"]
    for law in tc.LAWS:
        rest = analysis.rest_analysis(law)
        along = analysis.frozen_time_analysis(law)
        lines.append(f"{law:<11}{analysis.format_poles(rest.poles[0]):<39}{along.max_real_part:>9.4f}"
                     f"{along.min_damping:>9.4f}  {along.verdict}")
    lines += ["", "Loop margins at the joint torques, at rest q = (0, 0), one loop at a time",
              "", f"{'law':<11}{'joint':>5}{'gain m.':>9}{'phase m.':>11}"
              f"{'w_gc':>8}{'w_pc':>8}{'disk m.':>9}",
              f"{'':<11}{'':>5}{'':>9}{'[deg]':>11}{'[rad/s]':>8}{'[rad/s]':>8}"]
    for law in tc.LAWS:
        margins = analysis.loop_margins(law)
        for j, m in enumerate(margins.joints):
            disk = f"{margins.disk_margin:>9.4f}" if j == 0 else ""
            crossover = "none" if np.isnan(m.phase_crossover_rad_s) else \
                f"{m.phase_crossover_rad_s:.4g}"
            lines.append(f"{law if j == 0 else '':<11}{j + 1:>5}{m.gain_margin:>9.4g}"
                         f"{m.phase_margin_deg:>11.2f}{m.gain_crossover_rad_s:>8.4g}"
                         f"{crossover:>8}{disk}")
    limit = analysis.ki_limit_routh_hurwitz(100, 20)
    lines += ["", "PID, the Ki limit:",
              f"  Routh-Hurwitz, Kp Kv          {limit:g}",
              f"  linearised diagram, bisection {analysis.ki_limit_linearized():.6f}",
              f"  lower gain margin at rest, Ki / (Kp Kv) = {500 / limit:g}"]
    (GENERATED / "analysis.txt").write_text("\n".join(lines) + "\n")
    analysis_figures()


def analysis_figures():
    """Pole map, Bode, Nyquist and margin figures of ct and pid (the analysis page)."""
    import matplotlib
    matplotlib.use("Agg")

    from twolink_ctl import analysis, analysis_plots

    folder = GENERATED / "analysis"
    folder.mkdir(exist_ok=True)
    for law in ("ct", "pid"):
        analysis_plots.save_figures(analysis.analyze(law), folder)


def main():
    start = time.perf_counter()
    if GENERATED.exists():
        shutil.rmtree(GENERATED)
    GENERATED.mkdir(parents=True)
    # The lessons are separate processes: run two at a time while this one
    # draws the diagrams and the landing figure.
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = [pool.submit(run_lesson, name) for name in lessons()]
        diagrams()
        law_table()
        landing()
        analysis_report()
        timings = [job.result() for job in jobs]
    for name, seconds in timings:
        print(f"docs: examples/{name}.py ran in {seconds:.1f} s")
    print(f"docs: generated/ built in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
