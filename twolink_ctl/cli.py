"""What the command-line tools share: scenario options, output folders, errors.

The CLI modules (:mod:`twolink_ctl.simulate`, :mod:`twolink_ctl.analyze`)
stay thin: they parse with the helpers here, call the library, print and
write files.  Exit status everywhere: 0 success, 1 a run that failed or
diverged, 2 a usage or input error, 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
from pathlib import Path

from ._startup import restore_interrupts
from .laws import LAWS, get_law
from .errors import ParameterError, SimulationError
from .files import atomic_writer
from .scenario import MATLAB_ODE23, SOLVER_METHODS, Scenario

__all__ = [
    "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED",
    "add_law_argument", "add_scenario_arguments", "scenario_from_args",
    "laws_from_args", "prepare_output_dir", "write_run_record", "run",
    "stability_warnings", "UsageError", "number_argument", "whole_argument",
    "positive_whole_argument", "program_name", "recorded_laws",
]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class UsageError(Exception):
    """A problem with the command line that argparse cannot see itself."""


def number_argument(text):
    """argparse type: a finite float, or a one-line error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def whole_argument(text):
    """argparse type: an int, or a one-line error."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None


def positive_whole_argument(text):
    """argparse type: an int >= 1, or a one-line error."""
    value = whole_argument(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def program_name(script, module):
    """How the user started us: the console `script`, else ``python -m module``."""
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return name if name.startswith(script) else f"python -m {module}"


def add_law_argument(parser):
    """``--law``: a law name, its number 1-4, or ``all`` (the default)."""
    choices = ", ".join(f"{law.name} ({law.number})" for law in LAWS.values())
    parser.add_argument(
        "--law", default="all", metavar="LAW",
        help=f"control law: {choices}, or 'all' (default: all)")


def add_scenario_arguments(parser):
    """The options that build or change a :class:`~twolink_ctl.Scenario`."""
    group = parser.add_argument_group("scenario (defaults: Lewis Example 3.4-1)")
    group.add_argument("--model", metavar="FILE",
                       help="scenario model file (.toml, or a run.json written "
                            "by an earlier run); default: the built-in Lewis "
                            "Example 3.4-1")
    group.add_argument("--kp", type=number_argument, metavar="KP",
                       help="proportional gain Kp [1/s^2], > 0 (default 100)")
    group.add_argument("--kv", type=number_argument, metavar="KV",
                       help="derivative gain Kv [1/s], > 0 (default 20)")
    group.add_argument("--ki", type=number_argument, metavar="KI",
                       help="integral gain Ki [1/s^3], >= 0, law pid only; "
                            "stable iff Ki < Kp*Kv (default 500)")
    group.add_argument("--tf", type=number_argument, metavar="SECONDS",
                       help="final time [s], > 0 (default 10)")
    group.add_argument("--samples", type=whole_argument, metavar="N",
                       help="output samples on linspace(0, tf, N), >= 2 (default 1000)")
    group.add_argument("--x0", type=number_argument, nargs=4,
                       metavar=("Q1", "Q2", "DQ1", "DQ2"),
                       help="initial state [rad, rad, rad/s, rad/s] "
                            "(default 0.1 0 0 0)")
    solver = parser.add_argument_group("solver (default: DOP853, rtol = atol = 1e-10)")
    solver.add_argument("--method", metavar="METHOD",
                        help=f"solve_ivp method: {', '.join(SOLVER_METHODS)}")
    solver.add_argument("--rtol", type=number_argument, metavar="RTOL",
                        help="relative tolerance, > 0")
    solver.add_argument("--atol", type=number_argument, metavar="ATOL",
                        help="absolute tolerance, > 0")
    solver.add_argument("--seed-solver", action="store_true",
                        help="the seed's MATLAB ode23 settings: RK23, rtol 1e-3, "
                             "atol 1e-6 (fast, but its error exceeds law ct's "
                             "real tracking error)")


def scenario_from_args(args):
    """The scenario the options describe: the model file, then overrides.

    Raises
    ------
    ParameterError
        For a bad model file or a non-physical override.
    UsageError
        For ``--seed-solver`` together with ``--method/--rtol/--atol``.
    """
    scenario = Scenario() if args.model is None else Scenario.from_file(args.model)
    overrides = {name: getattr(args, name)
                 for name in ("kp", "kv", "ki", "tf", "samples", "method", "rtol", "atol")
                 if getattr(args, name, None) is not None}
    if getattr(args, "x0", None) is not None:
        overrides["x0"] = tuple(args.x0)
    if getattr(args, "seed_solver", False):
        clash = sorted({"method", "rtol", "atol"} & overrides.keys())
        if clash:
            raise UsageError("--seed-solver sets method, rtol and atol; do not "
                             f"also give --{', --'.join(clash)}")
        overrides.update(MATLAB_ODE23)
    return scenario.replace(**overrides) if overrides else scenario


def laws_from_args(args):
    """The laws ``--law`` names, in their numbered order."""
    if str(args.law).strip().lower() == "all":
        return list(LAWS.values())
    return [get_law(args.law)]


def recorded_laws(path):
    """The law names a ``run.json`` record lists, or None.

    None for a file that is not JSON, or has no ``"laws"``: a TOML model
    file names no laws.  Problems with reading the file are left to
    :meth:`Scenario.from_file`, which reports them.

    Raises
    ------
    ParameterError
        If the record lists a law that does not exist.
    """
    path = Path(path)
    if path.suffix.lower() != ".json":
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    laws = data.get("laws") if isinstance(data, dict) else None
    if laws is None:
        return None
    if not isinstance(laws, list) or not laws:
        raise ParameterError("laws must be a non-empty list of law names",
                             field="laws", value=laws, source=str(path))
    try:
        return [get_law(law).name for law in laws]
    except ParameterError as err:
        raise err.located(str(path)) from None


def prepare_output_dir(path):
    """Create `path` (and parents) if needed and check that it is writable.

    Existing contents are kept.  Raises :class:`UsageError` if `path` is a
    file, or cannot be created or written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"output folder {str(path)!r} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise UsageError(f"cannot write to output folder {str(path)!r}: "
                         f"{err.strerror or err}") from None
    return path


def stability_warnings(law, scenario):
    """Warnings, in words, for gains that break the linear stability condition.

    ``Kp, Kv > 0`` needs no warning: :class:`~twolink_ctl.Scenario` rejects
    anything else, so only ``Ki < Kp Kv`` of the PID law is left to check.
    """
    law = get_law(law)
    notes = []
    if law.integral_action and scenario.ki >= scenario.kp * scenario.kv:
        notes.append(
            f"law {law.name}: Ki = {scenario.ki:g} >= Kp*Kv = "
            f"{scenario.kp * scenario.kv:g} violates the stability condition "
            "Ki < Kp*Kv (Routh-Hurwitz on s^3 + Kv s^2 + Kp s + Ki); "
            "expect the arm to diverge")
    return notes


def versions():
    """Versions of this package, its dependencies and Python."""
    from importlib.metadata import PackageNotFoundError, version

    found = {}
    for name in ("twolink_ctl", "control", "numpy", "scipy", "matplotlib"):
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = None
    found["python"] = platform.python_version()
    return found


def write_run_record(out_dir, scenario, laws, command, extra=None):
    """Write ``run.json``: scenario, laws, versions and command line.

    `command` is the command line as a list of words (e.g. ``[parser.prog]
    + argv``).  ``--model run.json`` reruns the scenario.  Returns the path.
    """
    record = {
        "scenario": scenario.to_dict(),
        "laws": [get_law(law).name for law in laws],
        "versions": versions(),
        "command": list(command),
    }
    if extra:
        record.update(extra)
    path = Path(out_dir) / "run.json"
    with atomic_writer(path) as stream:
        json.dump(record, stream, indent=2)
        stream.write("\n")
    return path


def run(parser, body, argv=None):
    """Parse `argv` with `parser`, call ``body(args)``, and map errors to exits.

    `body` returns an exit status, and so does this function, instead of
    raising :class:`SystemExit` (argparse's ``--help`` and usage errors
    included), so that a command can be called from Python and tests.  A
    :class:`~twolink_ctl.ParameterError` or :class:`UsageError` becomes
    ``prog: error: message`` and exit 2, a
    :class:`~twolink_ctl.SimulationError` a message and exit 1, Ctrl-C a
    one-line note and exit 130, a closed standard output (piped into
    ``head``) a quiet exit 0.  No traceback reaches the user.
    """
    try:
        restore_interrupts()  # from here on, KeyboardInterrupt is caught below
        args = parser.parse_args(argv)
        return body(args)
    except SystemExit as exit:
        return exit.code if isinstance(exit.code, int) else EXIT_USAGE
    except (ParameterError, UsageError) as err:
        parser.print_usage(sys.stderr)
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # Point stdout at /dev/null so that flushing it at exit is silent.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
