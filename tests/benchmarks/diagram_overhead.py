"""Benchmark: the block diagram against a flat right-hand side, as ratios.

Run ``python tests/benchmarks/diagram_overhead.py``.  Prints, per law, the
cost of one right-hand side evaluation of the interconnected closed loop
and of the hand-written flat model (tests/reference.py), and of a whole
default simulation through :func:`twolink_ctl.simulate` against
``solve_ivp`` on the flat model with the same method and tolerances.
Times are medians of repeated runs within this one process; compare the
ratios, not the absolute numbers, which depend on the machine's load.
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import twolink_ctl as tc  # noqa: E402
from reference import LAW_NUMBER, flat_rhs  # noqa: E402


def median_time(call, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def per_call(call, n=2000, repeat=5):
    return median_time(lambda: [call() for _ in range(n)], repeat) / n


def main():
    scenario = tc.Scenario()
    print(f"{'law':<12}{'diagram RHS':>14}{'flat RHS':>12}{'ratio':>8}"
          f"{'simulate':>11}{'flat ivp':>11}{'ratio':>8}")
    for law, number in LAW_NUMBER.items():
        system = tc.closed_loop(law, scenario)
        x = np.zeros(system.nstates)
        x[:4] = scenario.x0 if law != "pid" else 0.0
        u = np.zeros(0)
        rhs, _ = flat_rhs(number)
        xf = list(scenario.x0) + [0.0, 0.0]
        t_diagram = per_call(lambda: system._rhs(0.3, x, u))
        t_flat = per_call(lambda: rhs(0.3, xf))
        t_sim = median_time(lambda: tc.simulate(law, scenario), 3)
        timepts = np.linspace(0, scenario.tf, scenario.samples)
        t_ivp = median_time(lambda: solve_ivp(
            rhs, (0, scenario.tf), xf, method=scenario.method, t_eval=timepts,
            rtol=scenario.rtol, atol=scenario.atol), 3)
        print(f"{law:<12}{t_diagram * 1e6:>11.1f} us{t_flat * 1e6:>9.1f} us"
              f"{t_diagram / t_flat:>8.1f}{t_sim:>9.2f} s{t_ivp:>9.2f} s{t_sim / t_ivp:>8.1f}")


if __name__ == "__main__":
    main()
