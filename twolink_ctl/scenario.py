"""One simulation run, as data: :class:`Scenario` and its model files.

``Scenario()`` is Lewis, Abdallah & Dawson's Example 3.4-1 as the seed runs
it, with an accurate solver.  A model file (TOML) holds the same fields;
``models/lewis_3_4_1.toml`` in the source tree is the default written out::

    [arm]                 # the real arm
    m1 = 1.0              # kg
    m2 = 1.0              # kg
    a1 = 1.0              # m
    a2 = 1.0              # m
    g = 9.8               # m/s^2

    [model]               # optional: the arm the controller believes in
    ...                   # (same keys as [arm]; omitted = the real arm)

    [trajectory]
    amplitude = [0.1, 0.1]  # rad
    period = 1.0            # s

    [gains]
    kp = 100.0            # 1/s^2
    kv = 20.0             # 1/s
    ki = 500.0            # 1/s^3 (pid only)

    [initial_state]
    q = [0.1, 0.0]        # rad
    dq = [0.0, 0.0]       # rad/s

    [simulation]
    tf = 10.0             # s
    samples = 1000
    method = "DOP853"     # any scipy.integrate.solve_ivp method
    rtol = 1e-10
    atol = 1e-10
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

from .controllers import Gains
from .dynamics import ArmParams
from .errors import ParameterError
from .trajectory import SinusoidTrajectory
from .validation import (finite_vector, positive_number, suggest,
                         whole_number)

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["Scenario", "SOLVER_METHODS", "DEFAULT_METHOD", "DEFAULT_RTOL",
           "DEFAULT_ATOL", "SEED_SOLVER"]

#: Methods of :func:`scipy.integrate.solve_ivp` accepted as ``method``.
SOLVER_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

# Chosen by measurement against an independent flat model integrated by
# DOP853 at rtol = atol = 1e-13 (tests/benchmarks/solver_accuracy.py): over
# the four laws the worst angle error is 1.5e-11 rad and the worst torque
# error 1.4e-8 N m, five orders inside the promised 1e-6 rad and 1e-4 N m,
# for ~6,700 right-hand side calls.  rtol = 1e-9 saves a quarter of the
# calls for ten times the error; RK45 and Radau cost more for less.
DEFAULT_METHOD = "DOP853"
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-10

#: Bound on the magnitude of every initial state entry [rad, rad/s]: a run
#: that starts beyond it is diverged before it begins
#: (:data:`twolink_ctl.simulation.DIVERGENCE_LIMIT` is the same number).
STATE_LIMIT = 1.0e3

#: Upper bound on ``samples``: each sample stores ~16 signals, so this caps a
#: run's output near 2 GB rather than letting it fail with MemoryError.
MAX_SAMPLES = 10_000_000

#: The seed's MATLAB ``ode23`` settings: ``RK23``, RelTol 1e-3, AbsTol 1e-6.
SEED_SOLVER = {"method": "RK23", "rtol": 1e-3, "atol": 1e-6}


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs.

    Parameters
    ----------
    arm : ArmParams
        The real arm (the plant).
    model : ArmParams or None
        The arm the controller believes it drives; ``None`` means the real
        arm (exact model knowledge).
    trajectory : SinusoidTrajectory
        The reference.
    kp, kv, ki : float
        Gains [1/s^2, 1/s, 1/s^3]; ``kp, kv > 0``, ``ki >= 0``.
    x0 : tuple of 4 floats
        Initial state ``(q1, q2, dq1, dq2)`` [rad, rad, rad/s, rad/s], each
        of magnitude below :data:`STATE_LIMIT`.  The PID integral always
        starts at zero.
    tf : float
        Final time [s], > 0.
    samples : int
        Number of output samples on ``linspace(0, tf, samples)``, from 2 to
        :data:`MAX_SAMPLES`.
    method : str
        :func:`scipy.integrate.solve_ivp` method, one of
        :data:`SOLVER_METHODS`.
    rtol, atol : float
        Solver tolerances, > 0.

    Examples
    --------
    >>> s = Scenario()
    >>> s.kp, s.kv, s.ki, s.tf, s.samples
    (100.0, 20.0, 500.0, 10.0, 1000)
    >>> s.replace(ki=100).ki
    100.0
    """

    arm: ArmParams = field(default_factory=ArmParams)
    model: ArmParams | None = None
    trajectory: SinusoidTrajectory = field(default_factory=SinusoidTrajectory)
    kp: float = 100.0
    kv: float = 20.0
    ki: float = 500.0
    x0: tuple = (0.1, 0.0, 0.0, 0.0)
    tf: float = 10.0
    samples: int = 1000
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        for name, kind in (("arm", ArmParams), ("trajectory", SinusoidTrajectory)):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(
                    f"{name} must be a {kind.__name__}, got {getattr(self, name)!r}",
                    field=name, value=getattr(self, name))
        if self.model is not None and not isinstance(self.model, ArmParams):
            raise ParameterError(f"model must be an ArmParams or None, got {self.model!r}",
                                 field="model", value=self.model)
        gains = Gains(self.kp, self.kv, self.ki)
        set_("kp", gains.kp)
        set_("kv", gains.kv)
        set_("ki", gains.ki)
        set_("x0", finite_vector("x0", self.x0, 4))
        for i, value in enumerate(self.x0):
            if abs(value) >= STATE_LIMIT:
                raise ParameterError(
                    f"x0[{i}] = {value!r} is beyond the divergence limit {STATE_LIMIT:g}",
                    field=f"x0[{i}]", value=value,
                    allowed=f"magnitude below {STATE_LIMIT:g} rad or rad/s")
        set_("tf", positive_number("tf", self.tf))
        set_("samples", whole_number("samples", self.samples, 2, MAX_SAMPLES))
        if self.method not in SOLVER_METHODS:
            raise ParameterError(
                f"unknown solver method {self.method!r}{suggest(self.method, SOLVER_METHODS)}",
                field="method", value=self.method, allowed=", ".join(SOLVER_METHODS))
        set_("rtol", positive_number("rtol", self.rtol))
        set_("atol", positive_number("atol", self.atol))

    # -- derived values ----------------------------------------------------

    @property
    def gains(self):
        """The gains as a :class:`~twolink_ctl.Gains`."""
        return Gains(self.kp, self.kv, self.ki)

    @property
    def controller_model(self):
        """The arm the controller uses: `model`, or `arm` when that is None."""
        return self.arm if self.model is None else self.model

    @property
    def solver(self):
        """``{"method": ..., "rtol": ..., "atol": ...}``."""
        return {"method": self.method, "rtol": self.rtol, "atol": self.atol}

    # -- changing ----------------------------------------------------------

    def replace(self, **overrides):
        """Return a copy with some fields replaced (and checked).

        Keys are field names (``kp=``, ``ki=``, ``tf=``, ``x0=``,
        ``method=``, ``rtol=``, ``atol=``, ``arm=``, ...).  An unknown key
        raises :class:`~twolink_ctl.ParameterError` with a suggestion.
        """
        names = [f.name for f in dataclasses.fields(self)]
        for key in overrides:
            if key not in names:
                raise ParameterError(
                    f"unknown scenario field {key!r}{suggest(key, names)}",
                    field=key, value=overrides[key], allowed=", ".join(names))
        return dataclasses.replace(self, **overrides)

    # -- files -------------------------------------------------------------

    def to_dict(self):
        """The scenario as nested plain data, in the model-file layout."""
        data = {"arm": self.arm.to_dict()}
        if self.model is not None:
            data["model"] = self.model.to_dict()
        data["trajectory"] = self.trajectory.to_dict()
        data["gains"] = {"kp": self.kp, "kv": self.kv, "ki": self.ki}
        data["initial_state"] = {"q": list(self.x0[:2]), "dq": list(self.x0[2:])}
        data["simulation"] = {"tf": self.tf, "samples": self.samples,
                              "method": self.method, "rtol": self.rtol,
                              "atol": self.atol}
        return data

    def to_toml(self):
        """The scenario as the text of a model file."""
        lines = []
        for section, values in self.to_dict().items():
            lines.append(f"[{section}]")
            lines += [f"{key} = {_toml_value(value)}" for key, value in values.items()]
            lines.append("")
        return "\n".join(lines)

    @classmethod
    def from_dict(cls, data, source=None, text=None):
        """Build a scenario from nested data in the model-file layout.

        Every section but ``model`` is required, with all its keys; unknown
        sections or keys are errors.  `source` (a file name) and `text` (its
        contents, to find line numbers) only improve the error messages.
        """
        where = _Locator(source, text)
        if not isinstance(data, dict):
            raise where.error("the model must be a table of sections", None, None)
        _check_keys(data, _SCHEMA, None, where, optional={"model"})
        for section, keys in _SCHEMA.items():
            if section in data:
                if not isinstance(data[section], dict):
                    raise where.error(f"[{section}] must be a table of keys",
                                      section, None)
                _check_keys(data[section], keys, section, where)
        try:
            return cls(
                arm=where.build(ArmParams, data["arm"], "arm"),
                model=(where.build(ArmParams, data["model"], "model")
                       if "model" in data else None),
                trajectory=where.build(SinusoidTrajectory, data["trajectory"],
                                       "trajectory"),
                kp=data["gains"]["kp"], kv=data["gains"]["kv"], ki=data["gains"]["ki"],
                x0=_state(data["initial_state"], where),
                **data["simulation"],
            )
        except ParameterError as err:
            raise where.locate(err) from None

    @classmethod
    def from_toml(cls, path):
        """Read a scenario from a TOML model file.

        Raises :class:`~twolink_ctl.ParameterError` naming the file (and the
        key and line) for a missing file, bad TOML, a missing or unknown key,
        a wrong type or a non-physical value.
        """
        path = Path(path)
        text = _read_text(path)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            # tomllib gives the position only in its message before Python
            # 3.14 (tomli also as .lineno): read it from there, the same way
            # on every version.
            where = re.search(r"at line (\d+)", str(err))
            raise ParameterError(f"not valid TOML: {err}", source=str(path),
                                 line=int(where.group(1)) if where else None) from None
        return cls.from_dict(data, source=str(path), text=text)

    @classmethod
    def from_file(cls, path):
        """Read a scenario from a ``.toml`` model file or a ``run.json`` record.

        A JSON file may hold the scenario itself or, as ``run.json`` does,
        under the key ``"scenario"``.
        """
        path = Path(path)
        if path.suffix.lower() != ".json":
            return cls.from_toml(path)
        text = _read_text(path)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ParameterError(f"not valid JSON: {err.msg}", source=str(path),
                                 line=err.lineno) from None
        if isinstance(data, dict) and "scenario" in data:
            data = data["scenario"]
        return cls.from_dict(data, source=str(path))


# -- model-file helpers ------------------------------------------------------

_ARM_KEYS = ("m1", "m2", "a1", "a2", "g")
_SCHEMA = {
    "arm": _ARM_KEYS,
    "model": _ARM_KEYS,
    "trajectory": ("amplitude", "period"),
    "gains": ("kp", "kv", "ki"),
    "initial_state": ("q", "dq"),
    "simulation": ("tf", "samples", "method", "rtol", "atol"),
}


# Scenario fields whose model-file key has another name.
_FILE_KEYS = {
    "kp": "gains.kp", "kv": "gains.kv", "ki": "gains.ki",
    "tf": "simulation.tf", "samples": "simulation.samples",
    "method": "simulation.method", "rtol": "simulation.rtol",
    "atol": "simulation.atol",
}


def _read_text(path):
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError("model file not found", source=str(path)) from None
    except IsADirectoryError:
        raise ParameterError("model file is a directory", source=str(path)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ParameterError(f"cannot read model file: {err}", source=str(path)) from None


def _toml_value(value):
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _check_keys(table, allowed, section, where, optional=()):
    label = (lambda key: key) if section is None else (lambda key: f"{section}.{key}")
    for key in table:
        if key not in allowed:
            kind = "section" if section is None else "key"
            shown = f"[{key}]" if section is None else label(key)
            raise where.error(
                f"unknown {kind} {shown}{suggest(key, allowed)}", section, key,
                allowed=", ".join(allowed))
    for key in allowed:
        if key not in table and key not in optional:
            shown = f"section [{key}]" if section is None else f"key {label(key)}"
            raise where.error(f"missing {shown}", section, key,
                              allowed=None)


def _state(table, where):
    q = finite_vector("initial_state.q", table["q"], 2)
    dq = finite_vector("initial_state.dq", table["dq"], 2)
    return q + dq


class _Locator:
    """Turns errors into messages that name the file, key and line."""

    def __init__(self, source, text):
        self.source = source
        self.lines = text.splitlines() if text else []

    def line_of(self, section, key):
        """Line number of ``key`` inside ``[section]`` (or of the section)."""
        current = None
        for number, line in enumerate(self.lines, start=1):
            header = re.match(r"\s*\[\s*([^\]]+?)\s*\]", line)
            if header:
                current = header.group(1)
                if key is None and current == section:
                    return number
                continue
            if section is None and key is not None:
                continue
            if current == section and key is not None and \
                    re.match(rf"\s*\"?{re.escape(key)}\"?\s*=", line):
                return number
        if section is None and key is not None:
            return self.line_of(key, None)
        return None

    def error(self, message, section, key, allowed=None):
        return ParameterError(
            message, field=".".join(p for p in (section, key) if p),
            allowed=allowed, source=self.source, line=self.line_of(section, key))

    def locate(self, err, file_name=None):
        """`err` with its field spelt as in the file, and the file and line.

        `file_name` is the field's name in the file; by default the
        scenario field's name mapped through ``_FILE_KEYS``.
        """
        if err.source is not None:
            return err
        name = err.field or ""
        if file_name is None:
            base, bracket, index = name.partition("[")
            file_name = _FILE_KEYS.get(base, base) + bracket + index
        reason = err.reason
        if name and reason.startswith(name):
            reason = file_name + reason[len(name):]
        section, _, key = file_name.partition(".")
        key = key.split("[")[0] or None
        return ParameterError(reason, field=file_name, value=err.value,
                              allowed=err.allowed, source=self.source,
                              line=self.line_of(section or None, key))

    def build(self, kind, table, section):
        """``kind(**table)``, with field names prefixed by `section` in errors."""
        try:
            return kind(**table)
        except ParameterError as err:
            name = err.field or ""
            if not name.startswith(section + "."):
                name = f"{section}.{name}"
            raise self.locate(err, name) from None
