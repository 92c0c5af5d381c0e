"""What the commands share: their options, how they are read, how a run goes.

Each command (``simulate``, ``analyze``, ``sweep``) builds its parser from
the option groups here, turns the options into a scenario and laws with
the readers here, and runs inside :func:`command_main` and
:func:`output_run`.  Exit statuses, signals and the stop path:
:mod:`twolink_ctl.cli.stop`; the folder, its lock and ``run.json``:
:mod:`twolink_ctl.cli.output`; the terminal: :mod:`twolink_ctl.cli.console`.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
import warnings
from pathlib import Path

from ..errors import ParameterError, SimulationError, described
from ..parameters import PARAMETERS, cli_options
from ..modelfile import read_text
from ..validation import suggest
from ..laws import LAWS, get_law, law_file
from ..scenario import (ANTI_WINDUP, DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, MATLAB_ODE23,
                        MAX_STEPS, SOLVER_METHODS, Scenario)
from ..trajectories import TRAJECTORIES, trajectory_class
from .console import Console
from .output import OutputRun
from .stop import EXIT_FAILED, EXIT_OK, UsageError, run

__all__ = [
    "command_main", "output_run", "finish", "exit_status", "warnings_for_users",
    "warning_lines", "failure",
    "number_argument", "whole_argument", "bounded_whole_argument", "name_value_argument",
    "torque_limit_argument", "law_param_argument", "program_name", "command_line",
    "add_law_argument", "laws_from_args", "law_spec", "recorded_laws", "without_law",
    "with_law", "add_scenario_arguments", "scenario_from_args", "checked_input",
    "check_laws_fit", "scenario_for", "stability_warnings", "add_output_arguments",
    "check_output_arguments", "FORMATS",
]

#: File formats of the figures.
FORMATS = ("png", "pdf", "svg")


# -- how a command runs -------------------------------------------------------------

def command_main(build_parser, run_command, argv=None, report_warnings=False):
    """Run a command: ``run_command(args, parser, argv)`` inside :func:`~.stop.run`.

    Returns the exit status instead of raising :class:`SystemExit`, so that
    a command can be called from Python and tests.  Python's warnings
    (NumPy's, matplotlib's) are not for a student's terminal: what a user
    must know a command reports itself.  With `report_warnings`, each
    distinct warning is said once, in one line, at the end.
    """
    parser = build_parser()
    with warnings_for_users() as caught:
        if not report_warnings:
            warnings.simplefilter("ignore")
        status = run(parser, lambda args: run_command(args, parser, argv), argv)
    Console(parser.prog).warn(*warning_lines(caught))
    return status


@contextlib.contextmanager
def output_run(console, parser, argv, args, scenario, laws, details):
    """The run's :class:`~.output.OutputRun` of ``args.out``, its notes said."""
    with OutputRun(args.out, scenario, [law_spec(law) for law in laws],
                   command_line(parser, argv), details) as out:
        console.warn(*out.notes)
        yield out


def finish(console, out, since=0):
    """Write the run's record; say the problems from the `since`-th on; its status."""
    status = out.finish()
    console.error(*out.writer.problems[since:])
    return status


def exit_status(status):
    """The exit status for a run's final ``status`` (``"ok"``: 0, else 1)."""
    return EXIT_OK if status == "ok" else EXIT_FAILED


@contextlib.contextmanager
def warnings_for_users():
    """Record every warning the block gives a user, each time it is given.

    ``with warnings_for_users() as caught:``; the command reports them in
    one line each.  Deprecation warnings are left out: they tell the
    authors of a library's callers (matplotlib's of its own parser, say)
    what to change, and are no news to a user at a terminal.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for kind in (DeprecationWarning, PendingDeprecationWarning):
            warnings.simplefilter("ignore", kind)
        yield caught


def warning_lines(caught, source=""):
    """The distinct first lines of the warnings `caught` from a file named like `source`."""
    lines = (str(w.message).strip().splitlines() for w in caught if source in str(w.filename))
    return list(dict.fromkeys(text[0] for text in lines if text))


def failure(law, what, err):
    """One line for a failed simulation or analysis of `law`: ``law pid: the ... failed: ...``."""
    return f"law {law.name}: the {what} failed: " + \
        (str(err) if isinstance(err, SimulationError) else described(err))


# -- argument types ----------------------------------------------------------------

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


def torque_limit_argument(text):
    """argparse type: ``N`` (both joints) or ``N1,N2`` [N m], finite numbers."""
    parts = [part.strip() for part in str(text).split(",")]
    if len(parts) not in (1, 2):
        raise argparse.ArgumentTypeError(
            f"give one limit for both joints or two separated by a comma, got {text!r}")
    values = [number_argument(part) for part in parts]
    return tuple(values * 2 if len(values) == 1 else values)


def name_value_argument(parse, value_word="VALUE"):
    """argparse type: ``NAME=VALUE``, a law parameter's name and ``parse(VALUE)``."""
    def parse_pair(text):
        name, equals, value = str(text).partition("=")
        name = name.strip()
        if not equals or not name.isidentifier():
            raise argparse.ArgumentTypeError(
                f"give a law parameter as NAME={value_word}, got {text!r}")
        return name, parse(value.strip())
    return parse_pair


#: argparse type: ``NAME=VALUE``, a law parameter's name and a finite number.
law_param_argument = name_value_argument(number_argument)


def bounded_whole_argument(low, high):
    """argparse type: an int from `low` to `high`, or a one-line error naming the range."""
    def parse(text):
        value = whole_argument(text)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        if value > high:
            raise argparse.ArgumentTypeError(f"must be at most {high} (the range is "
                                             f"{low} to {high}), got {value}")
        return value
    return parse


def program_name(script, module):
    """How the user started us: the console `script`, else ``python -m module``."""
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return name if name.startswith(script) else f"python -m {module}"


def command_line(parser, argv=None):
    """The command line as words, for the record: ``prog`` and the arguments."""
    return parser.prog.split() + list(sys.argv[1:] if argv is None else argv)


# -- laws ------------------------------------------------------------------------------

def add_law_argument(parser):
    """``--law``: a registered name, a number, ``FILE.py:NAME`` or ``all``; repeatable.

    The default (None) means every registered law, or those of a
    ``run.json`` given to ``--model``.
    """
    names = ", ".join(f"{law.name} ({law.number})" if law.number is not None else law.name
                      for law in LAWS.values())
    parser.add_argument(
        "--law", action="append", metavar="LAW",
        help=f"control law: {names}; FILE.py:NAME, a Law named NAME in a "
             "Python file of your own; or 'all' (the default: every law "
             "above); may be given more than once")


def laws_from_args(args, recorded=None):
    """The laws ``--law`` names, once each: ``(laws, notes)``.

    Without ``--law``, the laws `recorded` (names from a run record) or,
    if None, every registered law in the registry's order.  ``all`` stands
    for every registered law.  A law named twice runs once, with a note in
    `notes`.  ParameterError for an unknown law or a law file that cannot
    be loaded; UsageError for two different laws of the same name (their
    files would be written over each other).
    """
    specs = args.law if args.law else (recorded or ["all"])
    laws, notes, loaded = [], [], {}
    for spec in specs:
        file = law_file(spec)   # the same file's law, however its path is written
        key = None if file is None else (str(Path(file[0]).resolve()), file[1])
        if key is not None and key in loaded:  # the same file's law again
            notes.append(f"law {loaded[key].name} is named more than once; it runs once")
            continue
        found = list(LAWS.values()) if str(spec).strip().lower() == "all" else [get_law(spec)]
        if key is not None:
            loaded[key] = found[0]
        for law in found:
            twin = next((known for known in laws if known.name == law.name), None)
            if twin is None:
                laws.append(law)
            elif twin is not law:
                raise UsageError(f"two different laws are named {law.name!r} "
                                 f"({law_spec(twin)} and {law_spec(law)}); their files "
                                 "would be written over each other")
            else:
                notes.append(f"law {law.name} is named more than once; it runs once")
    return laws, list(dict.fromkeys(notes))


def law_spec(law):
    """How a record names `law` so that it can be found again.

    A registered law by its name; a law loaded from a file as
    ``/absolute/path/file.py:NAME``.
    """
    if LAWS.get(law.name) is law:
        return law.name
    module = sys.modules.get(getattr(law.torque, "__module__", None) or "")
    path = getattr(module, "__file__", None)
    if path:
        for name, value in vars(module).items():
            if value is law:
                return f"{Path(path).resolve()}:{name}"
    return law.name


def without_law(law, result):
    """`result` (a simulation's or an analysis') ready to leave a worker.

    Where `law` is a :func:`law_spec` (the worker found the law from it),
    the result travels without its law, for the caller to attach its own
    (:func:`with_law`): a law loaded from a file in a worker is not the
    caller's object.
    """
    return dataclasses.replace(result, law=None) if isinstance(law, str) else result


def with_law(law, result):
    """`result` with its law: `law` itself, or, where `law` is a
    :func:`law_spec` and the result came without one, the law found from it."""
    if isinstance(law, str):
        return result if result.law is not None else \
            dataclasses.replace(result, law=get_law(law))
    return result if result.law is law else dataclasses.replace(result, law=law)


def recorded_laws(path):
    """The laws a ``run.json`` record lists (as given to :func:`get_law`), or None.

    None for a file that is not JSON, or has no ``"laws"``: a TOML model
    file names no laws.  Call it after :meth:`Scenario.from_file` has
    accepted the file, which reports any problem with reading it.  A record
    never runs code: a law file it names is a UsageError, and runs only
    when the user names it with ``--law``; ``laws`` that are not a
    non-empty list of laws are a ParameterError.
    """
    path = Path(path)
    if path.suffix.lower() != ".json":
        return None
    try:
        data = json.loads(read_text(path))
    except (ParameterError, ValueError, RecursionError):
        return None
    laws = data.get("laws") if isinstance(data, dict) else None
    if laws is None:
        return None
    if not isinstance(laws, list) or not laws or \
            not all(isinstance(law, (str, int)) for law in laws):
        raise ParameterError("laws must be a non-empty list of law names",
                             field="laws", value=laws, source=str(path))
    for law in laws:
        if law_file(law) is not None:
            raise UsageError(f"{path} was run with the law file {law}; a record never runs "
                             f"a file you did not name: give --law {law} to run it again")
    try:
        for law in laws:
            get_law(law)
    except ParameterError as err:
        raise err.located(str(path)) from None
    return [str(law) for law in laws]


# -- the scenario --------------------------------------------------------------------------

#: The trajectory options, each named as the field it sets: the kinds of
#: reference it belongs to, its metavar (None: --elbow's choices), its help.
_TRAJECTORY_OPTIONS = {
    "amplitude": (("sinusoid",), ("A1", "A2"), "sinusoid: amplitudes [rad] (default 0.1 0.1)"),
    "period": (("sinusoid", "circle"), "P", "sinusoid: P [s] in sin(pi t/P), so it repeats "
               "every 2 P (default 1); circle: one lap [s] (default 4)"),
    "start": (("quintic",), ("Q1", "Q2"),
              "quintic: joint angles at rest at t = 0 [rad] (default 0 0)"),
    "end": (("quintic",), ("Q1", "Q2"),
            "quintic: joint angles at rest at the end [rad] (default 0.5 -0.5)"),
    "duration": (("quintic",), "SECONDS",
                 "quintic: time of the move [s], then holding --end (default 2)"),
    "center": (("circle",), ("X", "Y"),
               "circle: centre of the tool's circle [m] (default 1.2 0.3)"),
    "radius": (("circle",), "R", "circle: radius [m]; the circle must lie within the reach "
               "a1 + a2 (default 0.2)"),
    "elbow": (("circle",), None, "circle: which of the two arm postures (default up)"),
}


def add_scenario_arguments(parser, law_params=True):
    """The options that build or change a :class:`~twolink_ctl.Scenario`.

    With `law_params`, ``--param NAME=VALUE`` too (a command that sweeps
    law parameters reads its own ``--param``).
    """
    group = parser.add_argument_group("scenario (defaults: Lewis Example 3.4-1)")
    group.add_argument("--model", metavar="FILE",
                       help="scenario model file (.toml, or a run.json written "
                            "by an earlier run); default: the built-in Lewis "
                            "Example 3.4-1")
    for name in ("kp", "kv", "ki", "tf", "samples"):
        _add_parameter(group, name)
    group.add_argument("--x0", type=number_argument, nargs=4,
                       metavar=("Q1", "Q2", "DQ1", "DQ2"),
                       help="initial state [rad, rad, rad/s, rad/s] "
                            "(default 0.1 0 0 0)")
    if law_params:
        group.add_argument("--param", type=law_param_argument, action="append",
                           metavar="NAME=VALUE",
                           help="a parameter of the law's own (see the law's "
                                "params), e.g. --param T_f=0.01; may be given more "
                                "than once")

    kinds = ", ".join(TRAJECTORIES)
    path = parser.add_argument_group(
        "reference trajectory (default: the sinusoid of Example 3.4-1)")
    path.add_argument("--trajectory", metavar="KIND",
                      help=f"kind of reference: {kinds} (default: sinusoid, or "
                           "the model file's)")
    for dest, (_, metavar, text) in _TRAJECTORY_OPTIONS.items():
        if metavar is None:
            path.add_argument(f"--{dest}", choices=("up", "down"), help=text)
        else:
            path.add_argument(f"--{dest}", type=number_argument, metavar=metavar, help=text,
                              nargs=len(metavar) if isinstance(metavar, tuple) else None)

    beyond = parser.add_argument_group(
        "beyond Example 3.4-1: what the controller is not told (default: none)")
    _add_parameter(beyond, "payload", help="a point mass at the tool [kg], >= 0, that the "
                                           "controller does not know of (default 0)")
    beyond.add_argument("--model-error", type=number_argument, metavar="FRACTION",
                        help="the controller believes every mass and length 1 + FRACTION "
                             "times the real arm's (0.2: 20 %% too large), from -0.9 to 10")
    beyond.add_argument("--tau-max", type=torque_limit_argument, metavar="N*M[,N*M]",
                        help="motor torque limit [N m], one for both joints or one per "
                             "joint (e.g. 32,11): a saturation block between controller "
                             "and arm")
    beyond.add_argument("--anti-windup", choices=ANTI_WINDUP,
                        help="what the integral of a law with integral action does while "
                             "the torque is limited: clamp (stop integrating) or backcalc "
                             "(bleed it off, gain --backcalc-gain); needs --tau-max")
    _add_parameter(beyond, "backcalc_gain")

    digital = parser.add_argument_group(
        "digital controller (default: continuous)")
    _add_parameter(digital, "sample_period")
    _add_parameter(digital, "compute_delay")

    solver = parser.add_argument_group(
        f"solver (default: {DEFAULT_METHOD}, rtol {DEFAULT_RTOL:g}, atol {DEFAULT_ATOL:g})")
    solver.add_argument("--method", metavar="METHOD",
                        help=f"solve_ivp method: {', '.join(SOLVER_METHODS)}")
    _add_parameter(solver, "rtol")
    _add_parameter(solver, "atol")
    solver.add_argument("--matlab-ode23", action="store_true",
                        help="the original MATLAB solution's ode23 settings: RK23, "
                             "rtol 1e-3, atol 1e-6 (fast, but its error of ~1e-4 "
                             "rad exceeds law ct's tracking error)")
    _add_parameter(solver, "max_steps",
                   help="budget of right-hand-side evaluations per run; a run that needs "
                        "more stops with what it has (exit status 1), >= 100 (default: "
                        f"the model file's, else {MAX_STEPS:_})".replace("_", " "))


def _add_parameter(group, name, help=None):
    """The option of a declared parameter (:data:`~twolink_ctl.parameters.PARAMETERS`):
    its name, type, unit and help from the declaration, its default from
    Example 3.4-1."""
    parameter = PARAMETERS[name]
    if help is None:
        default = getattr(Scenario(), name)
        unit = f" [{parameter.unit}]" if parameter.unit else ""
        shown = "" if default is None else f" (default {default:g})"
        help = f"{parameter.help}{unit}{shown}"
    group.add_argument(parameter.option, dest=name, metavar=name.upper(), help=help,
                       type=whole_argument if parameter.whole else number_argument)


def _trajectory(args, scenario):
    """The reference the trajectory options describe, built through the registry."""
    given = {dest: getattr(args, dest, None) for dest in _TRAJECTORY_OPTIONS}
    given = {dest: value for dest, value in given.items() if value is not None}
    if getattr(args, "trajectory", None) is not None and not args.trajectory.strip():
        raise UsageError(f"--trajectory needs a kind: {', '.join(TRAJECTORIES)}")
    kind = args.trajectory if getattr(args, "trajectory", None) else scenario.trajectory.kind
    cls = trajectory_class(str(kind).strip().lower())
    fields = {}
    for dest, value in given.items():
        kinds = _TRAJECTORY_OPTIONS[dest][0]
        if cls.kind not in kinds:
            raise UsageError(f"--{dest} is an option of --trajectory "
                             f"{' or '.join(kinds)}, not of {cls.kind}")
        fields[dest] = tuple(value) if isinstance(value, list) else value
    # (A trajectory in the tool's workspace is bound to the real arm's
    # links by the Scenario it goes into.)
    if isinstance(scenario.trajectory, cls):
        return dataclasses.replace(scenario.trajectory, **fields) if fields else \
            scenario.trajectory
    return cls(**fields)


def scenario_from_args(args):
    """The scenario the options describe: the model file, then overrides.

    ParameterError for a bad model file, an unknown trajectory kind or a
    value out of its range; UsageError for options that contradict each
    other (``--matlab-ode23`` with ``--method``, ``--radius`` for a
    sinusoid, an empty ``--model``).
    """
    model = getattr(args, "model", None)
    if model is not None and not str(model).strip():
        raise UsageError("--model needs a file name (it was empty)")
    scenario = Scenario() if model is None else Scenario.from_file(model)
    names = [parameter.name for parameter in cli_options()] + ["method", "tau_max",
                                                                "anti_windup"]
    overrides = {name: getattr(args, name) for name in names
                 if getattr(args, name, None) is not None}
    if getattr(args, "x0", None) is not None:
        overrides["x0"] = tuple(args.x0)
    if getattr(args, "compute_delay", None) is not None and \
            getattr(args, "sample_period", None) is None and scenario.sample_period is None:
        raise UsageError("--compute-delay is an option of a digital controller: give "
                         "--sample-period too")
    if getattr(args, "matlab_ode23", False):
        clash = sorted({"method", "rtol", "atol"} & overrides.keys())
        if clash:
            raise UsageError("--matlab-ode23 sets method, rtol and atol; do not "
                             f"also give --{', --'.join(clash)}")
        overrides.update(MATLAB_ODE23)
    if overrides:
        scenario = scenario.replace(**overrides)
    if hasattr(args, "trajectory"):
        trajectory = _trajectory(args, scenario)
        if trajectory is not scenario.trajectory:
            scenario = scenario.replace(trajectory=trajectory)
    if getattr(args, "model_error", None) is not None:
        scenario = scenario.with_model_error(args.model_error)
    if getattr(args, "param", None):
        scenario = scenario.replace(law_params={**scenario.law_params, **dict(args.param)})
    return scenario


def checked_input(args):
    """``(scenario, laws, notes)`` of the options, all checked before a file is written."""
    check_output_arguments(args)
    scenario = scenario_from_args(args)
    recorded = recorded_laws(args.model) if args.model and not args.law else None
    laws, notes = laws_from_args(args, recorded)
    check_laws_fit(laws, scenario)
    return scenario, laws, notes


def check_laws_fit(laws, scenario):
    """UsageError for an anti-windup mode when no law has integral action;
    ParameterError for a law parameter that no law declares, or a value out
    of the range of a law that does."""
    if scenario.anti_windup is not None and not any(law.integral_action for law in laws):
        names = ", ".join(law.name for law in laws)
        raise UsageError(f"--anti-windup {scenario.anti_windup} needs a law with integral "
                         f"action ({', '.join(n for n, l in LAWS.items() if l.integral_action)})"
                         f"; {names} has none")
    declared = {name for law in laws for name in law.params}
    for name, value in scenario.law_params.items():
        if name not in declared:
            names = ", ".join(law.name for law in laws)
            known = ", ".join(sorted(declared)) or "none"
            raise ParameterError(
                f"no law of this run has a parameter {name!r}{suggest(name, declared)} "
                f"(laws {names}; their parameters: {known})", field="param", value=name,
                allowed=known)
    for law in laws:
        law.param_values(_own_params(law, scenario))


def _own_params(law, scenario):
    return {name: value for name, value in scenario.law_params.items() if name in law.params}


def scenario_for(law, scenario):
    """`scenario` as `law` runs it: anti-windup only where there is an integral,
    and only the law parameters `law` declares."""
    if scenario.anti_windup is not None and not law.integral_action:
        scenario = scenario.replace(anti_windup=None)
    own = _own_params(law, scenario)
    return scenario if own == scenario.law_params else scenario.replace(law_params=own)


def stability_warnings(law, scenario):
    """Warnings, in words, for gains at or beyond the linear stability limit.

    ``Kp, Kv > 0`` needs no warning: :class:`~twolink_ctl.Scenario` rejects
    anything else, so only ``Ki < Kp Kv`` of a law with integral action is
    left: at ``Ki = Kp Kv`` the linear loop is marginal (a sustained
    oscillation), above it unstable.
    """
    law = get_law(law)
    if not law.integral_action:
        return []
    ki, limit = scenario.ki, scenario.kp * scenario.kv
    if ki < limit:
        return []
    condition = ("the stability condition Ki < Kp*Kv (Routh-Hurwitz on "
                 "s^3 + Kv s^2 + Kp s + Ki)")
    if ki == limit:
        return [f"law {law.name}: Ki = {ki:g} = Kp*Kv, at the limit of {condition}; "
                "the loop is marginal: expect a sustained oscillation that neither "
                "decays nor grows"]
    return [f"law {law.name}: Ki = {ki:g} >= Kp*Kv = {limit:g} violates {condition}; "
            "expect the arm to diverge"]


# -- output ----------------------------------------------------------------------------------

def add_output_arguments(parser, default_out, figures_help="no figures"):
    """``--out``, ``--format``, ``--no-plots``, ``--quiet``: the ``output`` group.

    Returns the group, so that a command can add its own output options.
    `figures_help` is the help of ``--no-plots`` (what is still written).
    """
    output = parser.add_argument_group("output")
    shown = str(Path(default_out)) + "/"
    output.add_argument("--out", default=str(default_out), metavar="DIR",
                        help="folder for the results; created if needed, other "
                             f"files in it are kept (default: {shown})")
    output.add_argument("--format", default="png", choices=FORMATS,
                        help="file format of the figures (default: png)")
    output.add_argument("--no-plots", action="store_true", help=figures_help)
    output.add_argument("--quiet", "-q", action="store_true",
                        help="print nothing but errors")
    return output


def check_output_arguments(args):
    """Output options that argparse cannot check: a non-empty ``--out``."""
    if not str(args.out).strip():
        raise UsageError("--out needs a folder name (it was empty)")
