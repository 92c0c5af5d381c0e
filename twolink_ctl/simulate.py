"""Command line: ``python -m twolink_ctl.simulate --law LAW``.

Simulates the closed loop of one law (or all four) on a scenario and prints
a summary.  The library function of the same name is
:func:`twolink_ctl.simulation.simulate`; see the note at the end of this
module.
"""

from __future__ import annotations

import argparse
import sys
import types

from . import simulation
from .controllers import LAWS, get_law
from .errors import ParameterError, SimulationError
from .scenario import Scenario


def build_parser():
    parser = argparse.ArgumentParser(
        prog="python -m twolink_ctl.simulate",
        description="Simulate the two-link arm under a computed-torque law "
                    "(Lewis, Abdallah & Dawson, Example 3.4-1).")
    names = [law.name for law in LAWS.values()]
    parser.add_argument("--law", default="all",
                        help=f"one of {', '.join(names)} (or 1-4), or 'all' "
                             "(default)")
    parser.add_argument("--model", metavar="FILE",
                        help="scenario model file (TOML); default: the built-in "
                             "Lewis Example 3.4-1")
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        scenario = Scenario() if args.model is None else Scenario.from_file(args.model)
        laws = list(LAWS.values()) if args.law == "all" else [get_law(args.law)]
    except ParameterError as err:
        parser.error(str(err))
    status = 0
    print(f"{'law':<12}{'max |e| [rad]':>15}{'last half':>12}{'final':>12}"
          f"{'RHS calls':>11}{'time [s]':>10}")
    for law in laws:
        try:
            result = simulation.simulate(law, scenario)
        except SimulationError as err:
            print(f"error: {err}", file=sys.stderr)
            status = 1
            continue
        m = result.metrics()
        print(f"{law.name:<12}{m['max_error']:>15.3e}{m['max_error_last_half']:>12.3e}"
              f"{m['final_error']:>12.3e}{result.nfev:>11d}{result.wall_time:>10.2f}")
        if result.diverged:
            print(f"error: law {law.name} diverged at t = {result.diverged_at:.3f} s",
                  file=sys.stderr)
            status = 1
    return status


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
