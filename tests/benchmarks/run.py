"""The benchmarks of issue 10, each measured beside its reference in one run.

    python tests/benchmarks/run.py [--quick] [--json FILE]
    python tests/benchmarks/run.py --markdown FILE.json     (the docs' tables)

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
    results["load_after"] = load()
    results["seconds"] = time.perf_counter() - started
    results["busy"] = busy(results)
    return results


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few cases, a few repeats")
    parser.add_argument("--json", metavar="FILE", help="write every figure to FILE")
    parser.add_argument("--markdown", metavar="FILE.json",
                        help="print the tables of an earlier run as Markdown, run nothing")
    args = parser.parse_args(argv)
    if args.markdown:
        print(performance_tables.markdown(json.loads(Path(args.markdown).read_text())), end="")
        return 0
    os.environ.setdefault("MPLBACKEND", "Agg")
    results = run(args.quick)
    print(performance_tables.markdown(results), end="")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
