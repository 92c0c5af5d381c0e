"""Benchmark: accuracy and cost of solver settings against a reference.

Run ``python tests/benchmarks/solver_accuracy.py``.  For each law and each
candidate (method, rtol, atol), prints the worst error over the 1000
samples of the default scenario in q [rad] and tau [N m] against the
independent flat model integrated by DOP853 at rtol = atol = 1e-13, and the
number of right-hand side evaluations.  This table chose the defaults in
twolink_ctl/scenario.py.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import twolink_ctl as tc  # noqa: E402
from reference import LAW_NUMBER, reference_run  # noqa: E402

CANDIDATES = [
    ("DOP853", 1e-10, 1e-10), ("DOP853", 1e-9, 1e-9), ("DOP853", 1e-8, 1e-8),
    ("RK45", 1e-8, 1e-10), ("LSODA", 1e-10, 1e-10), ("Radau", 1e-8, 1e-10),
    ("RK23", 1e-3, 1e-6),
]


def main():
    scenario = tc.Scenario()
    t = np.linspace(0, scenario.tf, scenario.samples)
    references = {law: reference_run(law, t) for law in LAW_NUMBER}
    print(f"{'method':<8}{'rtol':>8}{'atol':>8}{'law':>12}{'max|dq| rad':>13}"
          f"{'max|dtau| Nm':>14}{'RHS calls':>11}")
    for method, rtol, atol in CANDIDATES:
        for law, ref in references.items():
            r = tc.simulate(law, scenario, method=method, rtol=rtol, atol=atol)
            print(f"{method:<8}{rtol:>8.0e}{atol:>8.0e}{law:>12}"
                  f"{np.abs(r.q - ref['q']).max():>13.2e}"
                  f"{np.abs(r.tau - ref['tau']).max():>14.2e}{r.nfev:>11d}")


if __name__ == "__main__":
    main()
