"""Model files: reading and writing a :class:`~twolink_ctl.Scenario` as TOML or JSON.

Any document gives a valid scenario or a one-line
:class:`~twolink_ctl.ParameterError` that names the file, the line and the
key: never a traceback, whatever the file holds.  The layout is that of
``models/lewis_3_4_1.toml``; :class:`~twolink_ctl.Scenario` documents the
keys.

Limits, so that no file can exhaust the reader: at most
:data:`MAX_FILE_BYTES` bytes, tables and arrays nested at most
:data:`MAX_NESTING` deep, numbers of at most :data:`MAX_DIGITS` digits.  A
UTF-8 byte-order mark is accepted.
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

from .errors import ParameterError
from .parameters import PARAMETERS, section_keys
from .trajectories import file_keys, trajectory_class
from .validation import finite_vector, suggest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["read_file", "read_toml", "read_json", "to_toml", "SCHEMA",
           "MAX_FILE_BYTES", "MAX_NESTING", "MAX_DIGITS"]

#: Largest model file read [bytes]: a scenario takes about one kilobyte.
MAX_FILE_BYTES = 1 << 20

#: Deepest nesting of arrays and inline tables accepted.
MAX_NESTING = 32

#: Most digits in one number: doubles carry 17 significant ones.
MAX_DIGITS = 100

ARM_KEYS = ("m1", "m2", "a1", "a2", "g", "payload", "viscous", "coulomb")

#: Sections and their keys; ``trajectory`` keys depend on its ``kind``.  The
#: numbers' keys come from their declarations (:data:`~twolink_ctl.parameters.PARAMETERS`).
SCHEMA = {
    "arm": ARM_KEYS,
    "model": ARM_KEYS,
    "trajectory": ("kind", "amplitude", "period"),
    "gains": section_keys("gains"),
    "initial_state": ("q", "dq"),
    "simulation": ("method",) + section_keys("simulation"),
    "actuators": ("tau_max", "anti_windup") + section_keys("actuators"),
    "controller": section_keys("controller"),
}

#: Sections that may be left out, and keys that may be left out of a section
#: (a partial ``[arm]`` or ``[model]`` overrides only what it names).
OPTIONAL_SECTIONS = {"model", "actuators", "controller"}
OPTIONAL_KEYS = {"arm": set(ARM_KEYS), "model": set(ARM_KEYS),
                 "trajectory": {"kind"}, "simulation": {"max_steps"},
                 "actuators": set(SCHEMA["actuators"]),
                 "controller": {"compute_delay"}}

# Scenario fields whose model-file key has another name.
FILE_KEYS = {
    **{p.name: p.key for p in PARAMETERS.values() if p.section not in ("arm", "model")},
    "method": "simulation.method", "tau_max": "actuators.tau_max",
    "anti_windup": "actuators.anti_windup", "x0": "initial_state",
}


# -- reading ------------------------------------------------------------------

def read_text(path):
    """The text of a model file, checked against the limits; BOM removed."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"a model file is named by a path, got {type(path).__name__}",
                             field="model", value=path, allowed="a str or a pathlib.Path")
    shown = str(path)
    if shown == "":
        raise ParameterError("no model file given (the name is empty)", field="model")
    path = Path(path)
    try:
        # Opened without blocking, then checked: a FIFO or a device would
        # otherwise wait for a writer, or never end.
        with open(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):
                raise ParameterError("model file is not a regular file (a FIFO, a device "
                                     "or a socket)", source=shown)
            data = stream.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ParameterError("model file not found", source=shown) from None
    except IsADirectoryError:
        raise ParameterError("model file is a directory", source=shown) from None
    except OSError as err:
        raise ParameterError(f"cannot read model file: {err.strerror or err}",
                             source=shown) from None
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(f"model file is larger than {MAX_FILE_BYTES // 1024} KiB "
                             "(a scenario takes about 1 KiB)", source=shown)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ParameterError(f"cannot read model file: it is not UTF-8 text (byte {err.start})",
                             source=shown) from None
    return text.removeprefix("\ufeff")


def _check_limits(text, source):
    """Reject over-long numbers and over-deep nesting before any parser sees them."""
    too_long = re.compile(rf"[0-9_]{{{MAX_DIGITS + 1},}}")
    depth = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if too_long.search(line):
            raise ParameterError(f"a number of more than {MAX_DIGITS} digits",
                                 source=source, line=number)
        in_string = None  # a model file's strings end with their line
        for char in line:
            if in_string:
                if char == in_string:
                    in_string = None
            elif char in "\"'":
                in_string = char
            elif char == "#":
                break
            elif char in "[{":
                depth += 1
                if depth > MAX_NESTING:
                    raise ParameterError(
                        f"arrays or tables nested more than {MAX_NESTING} deep",
                        source=source, line=number)
            elif char in "]}":
                depth = max(depth - 1, 0)


def read_toml(path):
    """``(data, text)`` of a TOML model file, or a ParameterError."""
    text = read_text(path)
    _check_limits(text, str(path))
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as err:
        # tomllib gives the position only in its message before Python
        # 3.14 (tomli also as .lineno): read it from there, the same way
        # on every version.
        where = re.search(r"at line (\d+)", str(err))
        raise ParameterError(f"not valid TOML: {err}", source=str(path),
                             line=int(where.group(1)) if where else None) from None
    except (RecursionError, ValueError, MemoryError) as err:
        raise ParameterError(f"cannot read model file: {type(err).__name__}",
                             source=str(path)) from None


def read_json(path):
    """``(data, text)`` of a JSON scenario or ``run.json`` record."""
    text = read_text(path)
    _check_limits(text, str(path))
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ParameterError(f"not valid JSON: {err.msg}", source=str(path),
                             line=err.lineno) from None
    except (RecursionError, ValueError, MemoryError) as err:
        raise ParameterError(f"cannot read model file: {type(err).__name__}",
                             source=str(path)) from None
    if isinstance(data, dict) and "scenario" in data:
        return data["scenario"], None
    if isinstance(data, dict) and {"laws", "command", "status"} & set(data):
        raise ParameterError("this run record has no 'scenario' entry to repeat",
                             source=str(path))
    return data, text


def read_file(path):
    """``(data, text)`` from a ``.json`` record or scenario, else a TOML model file."""
    if Path(path).suffix.lower() == ".json":
        return read_json(path)
    return read_toml(path)


# -- checking the layout --------------------------------------------------------

def check_layout(data, where):
    """Raise for unknown or missing sections and keys (with suggestions)."""
    if not isinstance(data, dict):
        raise where.error("the model must be a table of sections", None, None)
    _check_keys(data, SCHEMA, None, where, optional=OPTIONAL_SECTIONS)
    for section, keys in SCHEMA.items():
        if section not in data:
            continue
        table = data[section]
        if not isinstance(table, dict):
            raise where.error(f"[{section}] must be a table of keys", section, None)
        if section == "trajectory":
            try:
                keys = file_keys(trajectory_class(table.get("kind", "sinusoid")))
            except ParameterError as err:
                raise where.locate(err, "trajectory.kind") from None
        # [gains] also holds the law's own parameters, checked against the
        # law when it runs (Law.param_values).
        _check_keys(table, keys, section, where, optional=OPTIONAL_KEYS.get(section, ()),
                    others=str.isidentifier if section == "gains" else None)


def _check_keys(table, allowed, section, where, optional=(), others=None):
    label = (lambda key: key) if section is None else (lambda key: f"{section}.{key}")
    missing = [key for key in allowed if key not in table and key not in optional]
    for key in table:
        # Another key is taken only where it is not a misspelt missing one.
        if key not in allowed and not (others and others(key) and not suggest(key, missing)):
            kind = "section" if section is None else "key"
            shown = f"[{key}]" if section is None else label(key)
            raise where.error(
                f"unknown {kind} {shown}{suggest(key, allowed)}", section, key,
                allowed=", ".join(allowed))
    for key in allowed:
        if key not in table and key not in optional:
            shown = f"section [{key}]" if section is None else f"key {label(key)}"
            raise where.error(f"missing {shown}", section, key, allowed=None)


def initial_state(table):
    """``x0`` from an ``[initial_state]`` table."""
    return (finite_vector("initial_state.q", table["q"], 2)
            + finite_vector("initial_state.dq", table["dq"], 2))


# -- writing --------------------------------------------------------------------

def _toml_value(value):
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def to_toml(data):
    """The text of a model file for nested data in the model-file layout."""
    lines = []
    for section, values in data.items():
        lines.append(f"[{section}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in values.items()]
        lines.append("")
    return "\n".join(lines)


# -- messages that name the file, key and line ------------------------------------

class Locator:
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
            message, field=".".join(str(p) for p in (section, key) if p is not None),
            allowed=allowed, source=self.source, line=self.line_of(section, key))

    def locate(self, err, file_name=None):
        """`err` with its field spelt as in the file, and the file and line.

        `file_name` is the field's name in the file; by default the
        scenario field's name mapped through :data:`FILE_KEYS`.
        """
        if err.source is not None:
            return err
        name = err.field or ""
        if file_name is None:
            base, bracket, index = name.partition("[")
            file_name = FILE_KEYS.get(base, base) + bracket + index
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
