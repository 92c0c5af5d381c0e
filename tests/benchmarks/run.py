"""The benchmarks of issue 10, each measured beside its reference in one run.

    python tests/benchmarks/run.py [--quick] [--json FILE]
    python tests/benchmarks/run.py --markdown FILE.json     (the docs' tables)
    python tests/benchmarks/run.py --ensemble [--quick] [--json FILE]
    python tests/benchmarks/run.py --plot FILE.json         (docs/images/ensemble_cost.png)

What is measured (times are medians over repeats, with min and max; every
ratio is formed within one repeat, the case and its reference run back to
back, so that a machine's load drifts out of it):

``simulate``
    :func:`twolink_ctl.simulate` at the defaults against a flat
    single-function ``solve_ivp`` of the same equations (tests/reference.py)
    with the same method, tolerances and time grid, per law; right-hand
    side calls of both; the same flat function through
    ``control.input_output_response`` (the floor of any diagram simulated by
    python-control, whose input interpolation is paid on every call); and,
    once per law, python-control's own evaluation of the same diagram, with
    the largest difference from the compiled one.
``work_precision``
    Per law, solver methods x tolerances: the largest angle error over the
    samples against the flat model at rtol = atol = 1e-13, right-hand side
    calls and wall time; the default is the cheapest setting that keeps
    every law within 1e-9 rad.  Drake's figure is quoted from issue 10
    (Drake does not install here).
``cli``
    The command-line programs against ``python -c "import control"``.
``sweep``
    :func:`twolink_ctl.sweep` on 64 points, serial against 2 workers (forked
    for the sweep, the default; and joblib's loky workers, fresh and kept).

``ensemble`` (also alone: ``--ensemble``; its JSON goes to ``results/ensemble/``)
    :func:`twolink_ctl.batch.simulate_batch` on a Monte Carlo study of
    ``pid`` (arms within +-20 %): the batch's own work-precision (error of
    checked members against their own ``tc.simulate``), wall time and time
    per member for N = 1 ... 10,000, chunk sizes, today's per-run sweep on
    the first 100 members at its rate per point; and the law of Drake's
    ``InverseDynamicsController`` (computed torque + PID, exact model)
    against the closed form of its error: ``tc.simulate``, a batch of 1,000,
    and Drake 1.51's RK3/RK5/Radau3 at accuracies 1e-6 ... 1e-10
    (``drake_arm.py``, run by the Python that has pydrake,
    ``TWOLINK_DRAKE_PYTHON``), then Drake's loop at the cheapest setting
    whose error is no larger than the batch's, timed on 100 runs.  Without
    pydrake the section says so.

``--quick`` runs a few repeats of a few cases (well under a minute): a
smoke test of this script, not numbers to quote.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

import numpy as np  # noqa: E402

import performance_tables  # noqa: E402

#: Largest error [rad] the default solver setting may make on any sample.
ACCURACY_GOAL = 1e-9

#: Drake's figure for an accurate run (issue 10): Drake 1.51, MultibodyPlant
#: with its C++ RK5 integrator at 1e-6, error within 1e-8 rad.
DRAKE = {"wall_s": 0.020, "error_rad": 1e-8,
         "source": "issue 10 (Drake 1.51, MultibodyPlant + C++ RK5 at 1e-6); "
                   "Drake is not installable on this machine, so it is quoted, "
                   "not measured"}

#: (method, rtol, atol) candidates of the work-precision table.
CANDIDATES = [("DOP853", tol, tol) for tol in (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)] + \
    [("RK45", tol, tol) for tol in (1e-9, 1e-10, 1e-11)] + \
    [("LSODA", tol, tol) for tol in (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)] + \
    [("LSODA", 1e-8, 1e-9), ("DOP853", 1e-7, 1e-7)] + \
    [("Radau", 1e-10, 1e-10), ("RK23", 1e-3, 1e-6)]
QUICK_CANDIDATES = [("DOP853", 1e-10, 1e-10), ("LSODA", 1e-11, 1e-11), ("RK23", 1e-3, 1e-6)]


# -- measuring ----------------------------------------------------------------

def timed(call):
    """``(seconds, value)`` of one call."""
    start = time.perf_counter()
    value = call()
    return time.perf_counter() - start, value


def timed_both(call):
    """``(wall seconds, CPU seconds of this process, value)`` of one call.

    CPU time is the steadier figure on a machine shared with other work.
    """
    wall, cpu = time.perf_counter(), time.process_time()
    value = call()
    return time.perf_counter() - wall, time.process_time() - cpu, value


def spread(values):
    """Median, min and max of a list of numbers."""
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "n": len(values)}


def machine():
    import control
    import scipy

    import twolink_ctl
    cores = os.cpu_count()
    return {
        "platform": platform.platform(), "processor": platform.processor() or platform.machine(),
        "cores": cores, "python": platform.python_version(), "numpy": np.__version__,
        "scipy": scipy.__version__, "control": control.__version__,
        "twolink_ctl": twolink_ctl.__version__,
    }


def busy(results):
    """Whether other work was running: the load before the run above half the cores.

    The load after is reported, not judged: the run's last part, the sweep
    on two workers, raises it by itself.
    """
    cores = results["machine"]["cores"] or 1
    return results["load_before"] is not None and results["load_before"] > 0.5 * cores


def load():
    """The 1-minute load average, or None where the OS does not say."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


# -- simulate against a flat solve_ivp ----------------------------------------

def flat_function(law):
    """The flat right-hand side of `law` from tests/reference.py and its x0.

    Laws without integral action integrate four states, as the diagram
    does (the reference's two extra error integrals would change the step
    control).
    """
    from reference import LAW_NUMBER, flat_rhs
    import twolink_ctl as tc

    rhs, _ = flat_rhs(LAW_NUMBER[law])
    x0 = list(tc.Scenario().x0)
    if tc.get_law(law).integral_action:
        return rhs, x0 + [0.0, 0.0]
    return (lambda t, x: rhs(t, x)[:4]), x0


def simulate_cases(laws, repeats, plain, solver=None):
    """`tc.simulate` against the flat solve_ivp, per law, with `solver`
    (method, rtol, atol; the defaults if None) for both."""
    import control as ct
    from scipy.integrate import solve_ivp

    import twolink_ctl as tc
    from twolink_ctl.compiled import CallCounter, compile_system

    scenario = tc.Scenario() if solver is None else tc.Scenario().replace(**solver)
    grid = np.linspace(0.0, scenario.tf, scenario.samples)
    solver = {"method": scenario.method, "rtol": scenario.rtol, "atol": scenario.atol}
    kwargs = {"solve_ivp_method": solver["method"],
              "solve_ivp_kwargs": {"rtol": solver["rtol"], "atol": solver["atol"]}}
    cases = {}
    for law in laws:
        rhs, x0 = flat_function(law)
        floor_system = ct.nlsys(lambda t, x, u, params: rhs(t, x), None,
                                states=len(x0), inputs=0, outputs=len(x0))
        figures = {name: [] for name in ("flat_s", "simulate_s", "floor_s", "ratio",
                                         "cpu_ratio", "floor_ratio")}
        for _ in range(repeats):
            flat_s, flat_cpu, flat = timed_both(
                lambda: solve_ivp(rhs, (0.0, scenario.tf), x0, t_eval=grid, **solver))
            seconds, cpu, result = timed_both(lambda: tc.simulate(law, scenario))
            floor_s, _, _ = timed_both(lambda: ct.input_output_response(
                floor_system, grid, 0.0, x0, **kwargs))
            for name, value in (("flat_s", flat_s), ("simulate_s", seconds),
                                ("floor_s", floor_s), ("ratio", seconds / flat_s),
                                ("cpu_ratio", cpu / flat_cpu),
                                ("floor_ratio", floor_s / flat_s)):
                figures[name].append(value)
        case = {"flat_solve_ivp_s": spread(figures["flat_s"]),
                "simulate_s": spread(figures["simulate_s"]), "ratio": spread(figures["ratio"]),
                "cpu_ratio": spread(figures["cpu_ratio"]),
                "flat_rhs_calls": int(flat.nfev), "rhs_calls": int(result.nfev),
                "rhs_calls_ratio": result.nfev / flat.nfev,
                "flat_through_input_output_response_s": spread(figures["floor_s"]),
                "floor_ratio": spread(figures["floor_ratio"])}
        if plain:
            system = tc.closed_loop(law)
            x_start = tc.simulation.initial_state(system, scenario)
            plain_s, reference = timed(lambda: ct.input_output_response(
                system, grid, 0.0, x_start, **kwargs))
            counter = CallCounter()
            compiled_s, compiled = timed(lambda: compile_system(system).input_output_response(
                grid, 0.0, x_start, rhs_counter=counter, **kwargs))
            case.update({
                "python_control_s": plain_s, "compiled_s": compiled_s,
                "python_control_over_compiled": plain_s / compiled_s,
                "compiled_us_per_rhs_call": 1e6 * compiled_s / counter.calls,
                "python_control_us_per_rhs_call": 1e6 * plain_s / counter.calls,
                "flat_us_per_rhs_call": 1e6 * statistics.median(figures["flat_s"]) / flat.nfev,
                "compiled_minus_python_control": float(np.max(np.abs(
                    compiled.outputs - reference.outputs)))})
        cases[law] = case
    return {"solver": solver, "laws": cases}


# -- work and precision -------------------------------------------------------

def work_precision(laws, candidates, repeats):
    from reference import reference_run

    import twolink_ctl as tc

    scenario = tc.Scenario()
    grid = np.linspace(0.0, scenario.tf, scenario.samples)
    rows = {}
    for law in laws:
        exact = reference_run(law, grid)["q"]
        rows[law] = []
        for method, rtol, atol in candidates:
            times = []
            for _ in range(repeats):
                seconds, result = timed(lambda: tc.simulate(
                    law, scenario, method=method, rtol=rtol, atol=atol))
                times.append(seconds)
            # None: the run did not reach tf (no error to speak of).
            error = float(np.max(np.abs(result.q - exact))) if result.status == "ok" else None
            rows[law].append({"method": method, "rtol": rtol, "atol": atol,
                              "max_error_rad": error, "rhs_calls": int(result.nfev),
                              "wall_s": spread(times)})
    return rows


def choose_default(table, goal=ACCURACY_GOAL):
    """The cheapest (method, rtol, atol) within `goal` [rad] for every law.

    Cost is the wall time summed over the laws (medians); right-hand side
    calls are reported beside it.
    """
    settings = {}
    for law, rows in table.items():
        for row in rows:
            key = (row["method"], row["rtol"], row["atol"])
            entry = settings.setdefault(key, {"worst_error_rad": 0.0, "wall_s": 0.0,
                                              "rhs_calls": 0, "laws": 0})
            error = row["max_error_rad"]
            entry["worst_error_rad"] = max(entry["worst_error_rad"],
                                           float("inf") if error is None else error)
            entry["wall_s"] += row["wall_s"]["median"]
            entry["rhs_calls"] += row["rhs_calls"]
            entry["laws"] += 1
    accurate = [(entry["wall_s"], key, entry) for key, entry in settings.items()
                if entry["worst_error_rad"] <= goal and entry["laws"] == len(table)]
    if not accurate:
        return None
    _, (method, rtol, atol), entry = min(accurate)
    return {"method": method, "rtol": rtol, "atol": atol,
            "worst_error_rad": entry["worst_error_rad"],
            "wall_s_per_run": entry["wall_s"] / entry["laws"],
            "rhs_calls_per_run": entry["rhs_calls"] / entry["laws"],
            "goal_rad": goal, "drake": DRAKE}


def floors_at(choice, laws, repeats):
    """What the flat equations alone take at the setting `choice`, per run.

    Medians over `laws` of the flat ``solve_ivp`` and of the same flat
    function integrated by ``control.input_output_response`` (no diagram at
    all): the floor of any simulation whose simulator of record is
    python-control's.
    """
    solver = {key: choice[key] for key in ("method", "rtol", "atol")}
    cases = simulate_cases(laws, repeats, plain=False, solver=solver)["laws"].values()
    return {"flat_solve_ivp_s": statistics.median(
                case["flat_solve_ivp_s"]["median"] for case in cases),
            "flat_through_input_output_response_s": statistics.median(
                case["flat_through_input_output_response_s"]["median"] for case in cases)}


# -- the command line ---------------------------------------------------------

CLI_CASES = {
    "simulate --law pid": ["-m", "twolink_ctl.simulate", "--law", "pid"],
    "simulate (all laws)": ["-m", "twolink_ctl.simulate"],
    # Example 3.4-1's four laws, the original's Ctl_Option 1-4 (pd is not one of them).
    "simulate --law 1 --law 2 --law 3 --law 4": [
        "-m", "twolink_ctl.simulate", "--law", "1", "--law", "2", "--law", "3", "--law", "4"],
    "simulate --law pid --no-plots": ["-m", "twolink_ctl.simulate", "--law", "pid",
                                      "--no-plots"],
    "analyze --law pid": ["-m", "twolink_ctl.analyze", "--law", "pid"],
    "analyze (all laws)": ["-m", "twolink_ctl.analyze"],
}
QUICK_CLI = ("simulate --law pid --no-plots",)


def cli_cases(names, repeats):
    env = {**os.environ, "MPLBACKEND": "Agg"}

    def run(arguments, folder):
        out = ["--out", folder, "--quiet"] if arguments[:1] == ["-m"] else []
        return timed(lambda: subprocess.run([sys.executable, *arguments, *out], env=env,
                                            capture_output=True, check=False))

    cases = {name: {"s": [], "minus_import_s": [], "over_import": [], "exit": None}
             for name in names}
    baseline = []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeats):
            seconds, _ = run(["-c", "import control"], folder)
            baseline.append(seconds)
            for name in names:
                seconds, done = run(CLI_CASES[name], folder)
                case = cases[name]
                case["s"].append(seconds)
                case["minus_import_s"].append(seconds - baseline[-1])
                case["over_import"].append(seconds / baseline[-1])
                case["exit"] = done.returncode
    return {"import_control_s": spread(baseline),
            **{name: {key: spread(value) if isinstance(value, list) else value
                      for key, value in case.items()} for name, case in cases.items()}}


# -- sweeps -------------------------------------------------------------------

def sweep_case(points, repeats):
    """Serial against 2 workers: the default (workers forked for the sweep,
    where that is safe), and joblib's loky workers, started for the sweep
    ("fresh": their start imports python-control) and kept from the sweep
    before ("kept": joblib keeps them for the next sweep)."""
    import twolink_ctl as tc
    from twolink_ctl.sweeps import stop_workers

    grid = {"ki": list(np.linspace(0.0, 1500.0, points))}
    names = ("serial", "default", "loky_fresh", "loky_kept")
    figures = {name: [] for name in names + tuple(f"{n}_speedup" for n in names[1:])}
    for _ in range(repeats):
        serial, _ = timed(lambda: tc.sweep("pid", grid, n_jobs=1))
        # loky's kept workers (and their threads) end here: otherwise the
        # default sweep would run on them, forking being unsafe beside threads.
        stop_workers()
        default, result = timed(lambda: tc.sweep("pid", grid, n_jobs=2))
        fresh, _ = timed(lambda: tc.sweep("pid", grid, n_jobs=2, backend="loky"))
        kept, _ = timed(lambda: tc.sweep("pid", grid, n_jobs=2, backend="loky"))
        for name, value in zip(names, (serial, default, fresh, kept)):
            figures[name].append(value)
            if name != "serial":
                figures[f"{name}_speedup"].append(serial / value)
    stop_workers()
    return {"points": points, "law": "pid", "backend": result.backend,
            "serial_s": spread(figures["serial"]),
            "two_workers_s": spread(figures["default"]),
            "speedup": spread(figures["default_speedup"]),
            "loky_fresh_workers_s": spread(figures["loky_fresh"]),
            "loky_fresh_speedup": spread(figures["loky_fresh_speedup"]),
            "loky_kept_workers_s": spread(figures["loky_kept"]),
            "loky_kept_speedup": spread(figures["loky_kept_speedup"])}


# -- ensembles: many members in one integration --------------------------------

#: The Python that has pydrake (a separate venv: Drake 1.51 wants Python 3.11).
DRAKE_PYTHON = os.environ.get("TWOLINK_DRAKE_PYTHON", "/work/drake-venv/bin/python")

#: Where the ensemble section's own results are kept (the page's ensemble tables).
ENSEMBLE_RESULTS = HERE / "results" / "ensemble"

#: The accuracy the ensemble targets are stated at [rad].
ENSEMBLE_GOAL = 1e-8

#: Members per batch of the scaling table.
ENSEMBLE_SIZES = (1, 10, 100, 1000, 10000)


def monte_carlo_points(count, spread=0.2, seed=1):
    """`count` arms with m1, m2, a1, a2 each uniform within +-`spread` of Lewis's."""
    rng = np.random.default_rng(seed)
    draws = rng.uniform(1.0 - spread, 1.0 + spread, size=(count, 4))
    return [dict(zip(("m1", "m2", "a1", "a2"), map(float, row))) for row in draws]


def _ct_pid(signals, model, gains):
    """Full computed torque with a PID outer loop (Drake's InverseDynamicsController):
    ``M(q) (ddq_d + Kv de + Kp e + Ki eps) + V(q, dq) + G(q)``, on entries."""
    from twolink_ctl.dynamics import inverse_dynamics_entries

    (q1, q2), (dq1, dq2) = signals["q"], signals["dq"]
    (f1, f2), (e1, e2) = signals["ddq_d"], signals["e"]
    (de1, de2), (i1, i2) = signals["de"], signals["eps"]
    a1 = f1 + gains.kv * de1 + gains.kp * e1 + gains.ki * i1
    a2 = f2 + gains.kv * de2 + gains.kp * e2 + gains.ki * i2
    return np.array(inverse_dynamics_entries(q1, q2, dq1, dq2, a1, a2, model))


def ct_pid_law():
    import twolink_ctl as tc

    return tc.Law("ct-pid", _ct_pid, ("q", "dq", "ddq_d", "e", "de", "eps"),
                  title="computed torque + PID",
                  formula="tau = M(q)(ddq_d + Kv de + Kp e + Ki eps) + V(q,dq) + G(q)",
                  integral_action=True)


def closed_form_q(grid, kp=100.0, kv=20.0, ki=500.0, x0=(0.1, 0.0, 0.0, 0.0)):
    """Joint angles of exact computed torque + PID on Example 3.4-1's sinusoid.

    With the integral ``eps`` of the error, ``(eps, e, de)' = A (eps, e,
    de)``, ``de' = -Ki eps - Kp e - Kv de``: ``expm(A t)`` of the start.
    """
    from scipy.linalg import expm

    grid = np.asarray(grid, dtype=float)
    q_d = np.array([0.1 * np.sin(np.pi * grid), 0.1 * np.cos(np.pi * grid)])
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kv]])
    start = [np.array([0.0, 0.0 - x0[0], 0.1 * np.pi - x0[2]]),
             np.array([0.0, 0.1 - x0[1], 0.0 - x0[3]])]
    error = np.array([[(expm(A * moment) @ state)[1] for moment in grid] for state in start])
    return q_d - error


def _subset(count, most=20):
    return sorted(set(np.linspace(0, count - 1, min(count, most)).round().astype(int)))


def batch_error(law, points, scenario, batch, indices):
    """Largest |q| difference [rad] of the members at `indices` from their own runs."""
    import twolink_ctl as tc

    return max(float(np.max(np.abs(batch.q[i] - tc.simulate(law, scenario, **points[i]).q)))
               for i in indices)


def ensemble_precision(points, scenario, tolerances, repeats):
    """The batch's own work-precision on `points` (pid): the loosest tolerance
    whose members stay within ENSEMBLE_GOAL of their own runs (the fewest
    right-hand-side calls: a count, which a busy machine does not change,
    where the fastest median would choose by the machine's load)."""
    from twolink_ctl.batch import integrate_batch

    rows, indices = [], _subset(len(points))
    for tol in tolerances:
        times = []
        for _ in range(repeats):
            seconds, batch = timed(lambda: integrate_batch(
                "pid", points, scenario, method="DOP853", rtol=tol, atol=tol))
            times.append(seconds)
        rows.append({"method": "DOP853", "rtol": tol, "atol": tol, "members": len(points),
                     "wall_s": spread(times), "rhs_calls": int(batch.nfev.max()),
                     "max_error_vs_own_runs_rad": batch_error("pid", points, scenario,
                                                               batch, indices),
                     "checked_members": len(indices)})
    within = [row for row in rows if row["max_error_vs_own_runs_rad"] <= ENSEMBLE_GOAL]
    chosen = min(within, key=lambda row: row["rhs_calls"]) if within else rows[-1]
    return rows, chosen


def ensemble_scaling(scenario, tol, sizes, repeats):
    """Wall time, time per member and error against the members' own runs, per N."""
    from twolink_ctl.batch import CHUNK, integrate_batch, simulate_batch

    rows = []
    for count in sizes:
        points = monte_carlo_points(count)
        times, cpu = [], []
        for _ in range(repeats if count <= 1000 else 1):
            wall, used, result = timed_both(lambda: simulate_batch(
                "pid", points, scenario, rtol=tol, atol=tol))
            times.append(wall)
            cpu.append(used)
        indices = _subset(count, 10)
        errors = []     # the members' own chunks, integrated again, member by member
        for start in range(0, count, CHUNK):
            mine = [i - start for i in indices if start <= i < start + CHUNK]
            if mine:
                piece = points[start:start + CHUNK]
                batch = integrate_batch("pid", piece, scenario, rtol=tol, atol=tol)
                errors.append(batch_error("pid", piece, scenario, batch, mine))
        rows.append({"members": count, "wall_s": spread(times), "cpu_s": spread(cpu),
                     "per_member_ms": 1e3 * statistics.median(times) / count,
                     "max_error_vs_own_runs_rad": max(errors),
                     "checked_members": len(indices),
                     "all_ok": bool(np.all(result.column("status") == "ok"))})
    return rows


def chunk_sizes(scenario, tol, count, chunks):
    """One batch of `count` members in chunks of each size."""
    from twolink_ctl.batch import simulate_batch

    points = monte_carlo_points(count, seed=2)
    rows = []
    for chunk in chunks:
        seconds, _ = timed(lambda: simulate_batch("pid", points, scenario, chunk=chunk,
                                                  rtol=tol, atol=tol))
        rows.append({"chunk": chunk, "members": count, "wall_s": seconds,
                     "per_member_ms": 1e3 * seconds / count})
    return rows


def per_run_sweep(points, scenario, timed_points):
    """Today's per-run sweep (tc.sweep, one worker) on the first `timed_points`
    of `points`: its time per point, and for all of them at that rate."""
    import twolink_ctl as tc

    seconds, _ = timed(lambda: tc.sweep("pid", points[:timed_points], scenario, n_jobs=1,
                                        batch=False))
    return {"timed_points": timed_points, "timed_s": seconds,
            "per_point_s": seconds / timed_points,
            "all_points_s": seconds / timed_points * len(points), "points": len(points)}


def drake_side(loop_accuracy=None, loop_mode="samples", runs=100, quick=False,
               only_loop=False, loop_integrator="RK5"):
    """Drake's figures from the Python that has pydrake; None where there is none."""
    if not Path(DRAKE_PYTHON).exists():
        return None
    arguments = [DRAKE_PYTHON, str(HERE / "drake_arm.py"), "--runs", str(runs),
                 "--loop-mode", loop_mode, "--loop-integrator", loop_integrator]
    if loop_accuracy is not None:
        arguments += ["--loop-accuracy", repr(loop_accuracy)]
    if quick:
        arguments.append("--quick")
    if only_loop:
        arguments.append("--only-loop")
    done = subprocess.run(arguments, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        return {"error": lines[-1] if lines else f"exit {done.returncode}"}
    return json.loads(done.stdout)


def same_law_table(quick, repeats):
    """Computed torque + PID (the law of Drake's InverseDynamicsController),
    exact model: ours (tc.simulate, and a batch of 1,000 arms within +-20 %,
    each known to its controller) against the closed form."""
    import twolink_ctl as tc
    from twolink_ctl.batch import integrate_batch

    law = ct_pid_law()
    scenario = tc.Scenario()
    grid = np.linspace(0.0, scenario.tf, scenario.samples)
    exact = closed_form_q(grid)
    rows = []
    settings = [("LSODA", 1e-11), ("DOP853", 1e-8)] if quick else \
        [("LSODA", 1e-9), ("LSODA", 1e-10), ("LSODA", 1e-11), ("DOP853", 1e-7),
         ("DOP853", 1e-8), ("DOP853", 1e-9), ("DOP853", 1e-10)]
    for method, tol in settings:
        times = []
        for _ in range(repeats):
            seconds, result = timed(lambda: tc.simulate(law, scenario, method=method,
                                                        rtol=tol, atol=tol))
            times.append(seconds)
        rows.append({"method": method, "tol": tol, "wall_s": spread(times),
                     "rhs_calls": int(result.nfev),
                     "max_error_rad": float(np.max(np.abs(result.q - exact)))})
    points = monte_carlo_points(100 if quick else 1000, seed=3)
    batches = []
    for tol in ((1e-8,) if quick else (1e-7, 1e-8, 1e-9)):
        times = []
        for _ in range(repeats):
            seconds, batch = timed(lambda: integrate_batch(law, points, scenario,
                                                           method="DOP853", rtol=tol, atol=tol))
            times.append(seconds)
        batches.append({"members": len(points), "method": "DOP853", "tol": tol,
                        "wall_s": statistics.median(times), "wall_spread": spread(times),
                        "rhs_calls": int(batch.nfev.max()),
                        "per_member_law": bool(batch.per_member_law),
                        "max_error_rad": float(np.max(np.abs(batch.q - exact[None])))})
    return rows, batches


def drake_errors(drake, exact):
    return [{key: row[key] for key in ("integrator", "accuracy", "mode",
                                        "derivative_evaluations")}
            | {"wall_s": spread(row["wall_s"]),
               "max_error_rad": float(np.max(np.abs(np.array(row["q"]) - exact)))}
            for row in drake["table"]]


def _uptime():
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True,
                              check=False).stdout.strip()
    except OSError:
        return None


def ensemble(quick=False, sweep_points=100, drake_runs=100):
    """The ensemble section (module docstring)."""
    import twolink_ctl as tc

    scenario = tc.Scenario(model=tc.ArmParams())   # the controller believes Lewis's arm
    started = time.perf_counter()
    section = {"date": datetime.date.today().isoformat(),
               "time": datetime.datetime.now(datetime.timezone.utc).strftime("%H:%M UTC"),
               "quick": quick, "machine": machine(), "load_before": load(),
               "uptime_before": _uptime(), "goal_rad": ENSEMBLE_GOAL}
    count = 100 if quick else 1000
    points = monte_carlo_points(count)
    precision, chosen = ensemble_precision(points, scenario,
                                           (1e-8,) if quick else (1e-7, 1e-8, 1e-9),
                                           1 if quick else 3)
    section["precision"], section["chosen"], tol = precision, chosen, chosen["rtol"]
    sizes = ENSEMBLE_SIZES[:3] if quick else ENSEMBLE_SIZES
    section["scaling"] = ensemble_scaling(scenario, tol, sizes, 1 if quick else 3)
    section["chunks"] = chunk_sizes(scenario, tol, 200 if quick else 2000,
                                    (50, 200) if quick else (100, 250, 500, 1000, 2000))
    section["sweep"] = per_run_sweep(points, scenario, 10 if quick else sweep_points)
    mine = next(row for row in section["scaling"] if row["members"] == count)
    section["monte_carlo"] = {
        "members": count, "tol": tol, "batch_s": mine["wall_s"]["median"],
        "max_error_vs_own_runs_rad": mine["max_error_vs_own_runs_rad"],
        "sweep_s": section["sweep"]["all_points_s"],
        "speedup_over_sweep": section["sweep"]["all_points_s"] / mine["wall_s"]["median"]}
    ours, batches = same_law_table(quick, 1 if quick else 3)
    section["same_law"] = {"tc_simulate": ours, "batch": batches}
    drake = drake_side(quick=quick)
    if drake is None:
        section["drake"] = {"missing": f"pydrake is not importable here ({DRAKE_PYTHON} "
                                       "not found: pip install drake==1.51.1 in a Python "
                                       "3.11 venv, and name its python in "
                                       "TWOLINK_DRAKE_PYTHON)"}
    elif "error" in drake:
        section["drake"] = {"missing": f"Drake failed: {drake['error']}"}
    else:
        table = drake_errors(drake, closed_form_q(np.asarray(drake["grid"])))
        section["drake"] = {"version": drake["drake"], "table": table}
        # At equal error: the cheapest batch within the goal, and Drake's
        # cheapest setting whose error is no larger than the batch's.
        batch = min((b for b in batches if b["max_error_rad"] <= ENSEMBLE_GOAL),
                    key=lambda b: b["rhs_calls"], default=batches[-1])
        fair = [row for row in table if row["max_error_rad"] <= batch["max_error_rad"]]
        if fair:
            best = min(fair, key=lambda row: row["wall_s"]["median"])
            runs = 5 if quick else drake_runs
            loop = drake_side(best["accuracy"], best["mode"], runs, only_loop=True,
                              loop_integrator=best["integrator"])
            loop = (loop or {}).get("loop")
            if loop:
                loop_s = loop["wall_s"] / loop["runs"] * batch["members"]
                section["drake"]["loop"] = {
                    **loop, "members": batch["members"], "loop_s": loop_s,
                    "drake_error_rad": best["max_error_rad"], "batch_s": batch["wall_s"],
                    "batch_error_rad": batch["max_error_rad"], "batch_tol": batch["tol"],
                    "speedup": loop_s / batch["wall_s"]}
    section["load_after"] = load()
    section["uptime_after"] = _uptime()
    section["seconds"] = time.perf_counter() - started
    return section


# -- the run ------------------------------------------------------------------

def run(quick):
    import twolink_ctl as tc
    from reference import LAW_NUMBER

    laws = [law for law in tc.LAWS if law in LAW_NUMBER]
    skipped = [law for law in tc.LAWS if law not in LAW_NUMBER]
    started, load_before = time.perf_counter(), load()
    results = {
        "date": datetime.date.today().isoformat(), "quick": quick,
        "machine": machine(), "load_before": load_before,
        "laws_without_flat_reference": skipped,
        "simulate": [simulate_cases(laws if not quick else laws[:2], 2 if quick else 7,
                                    plain=True)],
    }
    if not quick:   # the previous default, for comparison
        results["simulate"].append(simulate_cases(
            laws, 3, plain=False, solver={"method": "DOP853", "rtol": 1e-10, "atol": 1e-10}))
    table = work_precision(laws if not quick else laws[3:4],
                           QUICK_CANDIDATES if quick else CANDIDATES, 1 if quick else 3)
    results["work_precision"] = table
    results["default"] = choose_default(table)
    # Drake's accuracy, and what it costs here (its goal: 2x Drake's time).
    results["accurate"] = choose_default(table, DRAKE["error_rad"])
    if results["accurate"] is not None:
        results["accurate"]["floors"] = floors_at(results["accurate"], laws[:2] if quick
                                                  else laws, 1 if quick else 3)
    results["cli"] = cli_cases(QUICK_CLI if quick else tuple(CLI_CASES), 1 if quick else 5)
    results["sweep"] = {"skipped": "--quick"} if quick else sweep_case(64, 3)
    results["ensemble"] = ensemble(quick)
    results["load_after"] = load()
    results["seconds"] = time.perf_counter() - started
    results["busy"] = busy(results)
    return results


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few cases, a few repeats")
    parser.add_argument("--ensemble", action="store_true",
                        help="the ensemble section alone (batched runs, the per-run sweep "
                             "and Drake)")
    parser.add_argument("--plot", metavar="FILE.json",
                        help="draw the ensemble's cost against N from an earlier run")
    parser.add_argument("--json", metavar="FILE", help="write every figure to FILE")
    parser.add_argument("--markdown", metavar="FILE.json",
                        help="print the tables of an earlier run as Markdown, run nothing")
    args = parser.parse_args(argv)
    if args.markdown:
        data = json.loads(Path(args.markdown).read_text())
        render = performance_tables.markdown if "simulate" in data else \
            performance_tables.ensemble_markdown
        print(render(data), end="")
        return 0
    os.environ.setdefault("MPLBACKEND", "Agg")
    if args.plot:
        data = json.loads(Path(args.plot).read_text())
        performance_tables.ensemble_plot(data.get("ensemble", data),
                                         ROOT / "docs" / "images" / "ensemble_cost.png")
        return 0
    if args.ensemble:
        results = ensemble(args.quick)
        print(performance_tables.ensemble_markdown(results), end="")
        if args.json:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
        return 0
    results = run(args.quick)
    print(performance_tables.markdown(results), end="")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
