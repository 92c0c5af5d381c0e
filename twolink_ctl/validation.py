"""Checks of user-supplied values, shared by every parameter dataclass.

Each check returns the value in canonical form (``float``, ``int`` or a tuple
of floats) or raises :class:`~twolink_ctl.errors.ParameterError` naming the
field, the value and what is allowed.  The dataclasses call these in
``__post_init__``, so a value is checked once, wherever it came from (Python,
a model file or the command line).
"""

from __future__ import annotations

import difflib
import math
import numbers

from .errors import ParameterError

__all__ = [
    "finite_number", "positive_number", "nonnegative_number", "bounded_number",
    "whole_number", "finite_vector", "suggest",
]


def _describe(value):
    """`value` as a message shows it: a string in quotes, on one line."""
    if isinstance(value, str) and value.isprintable():
        return f"'{value}'"
    return repr(value)   # escapes a newline or a tab in a string


def _refuse(message, field, value, allowed):
    raise ParameterError(message, field=field, value=value, allowed=allowed)


def finite_number(field, value, allowed="a finite number"):
    """Return `value` as a float, or raise if it is not a finite real number."""
    # bool is an int subclass; "true" for a mass is a typo, not a number.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _refuse(f"{field} must be a number, got {_describe(value)}", field, value, allowed)
    value = float(value)
    if not math.isfinite(value):
        _refuse(f"{field} must be finite, got {value!r}", field, value, allowed)
    return value


def positive_number(field, value):
    """Return `value` as a float, or raise unless it is finite and > 0."""
    allowed = "a finite number > 0"
    value = finite_number(field, value, allowed)
    if not value > 0:
        _refuse(f"{field} must be positive, got {value!r}", field, value, allowed)
    return value


def nonnegative_number(field, value):
    """Return `value` as a float, or raise unless it is finite and >= 0."""
    allowed = "a finite number >= 0"
    value = finite_number(field, value, allowed)
    if value < 0:
        _refuse(f"{field} must not be negative, got {value!r}", field, value, allowed)
    return value


def bounded_number(field, value, low, high, unit=""):
    """Return `value` as a float, or raise unless ``low <= value <= high``.

    The bounds are the plausible range of a physical parameter: wide enough
    for any sensible study, narrow enough that every accepted value can be
    simulated (no overflow, no run that never ends).
    """
    unit = f" {unit}" if unit else ""
    allowed = f"a number from {low:g} to {high:g}{unit}"
    value = finite_number(field, value, allowed)
    if low > 0 and value <= 0:
        _refuse(f"{field} must be positive, got {value!r}", field, value, allowed)
    if not low <= value <= high:
        _refuse(f"{field} = {value!r} is outside the range {low:g} to {high:g}{unit}",
                field, value, allowed)
    return value


def whole_number(field, value, minimum, maximum=None):
    """Return `value` as an int, or raise unless ``minimum <= value <= maximum``."""
    allowed = f"a whole number >= {minimum}" if maximum is None else \
        f"a whole number from {minimum} to {maximum:,}"
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        _refuse(f"{field} must be a whole number, got {_describe(value)}", field, value,
                allowed)
    value = int(value)
    if value < minimum:
        _refuse(f"{field} must be at least {minimum}, got {value}", field, value, allowed)
    if maximum is not None and value > maximum:
        _refuse(f"{field} must be at most {maximum:,}, got {value:,}", field, value, allowed)
    return value


def finite_vector(field, value, length):
    """Return `value` as a tuple of `length` finite floats, or raise."""
    allowed = f"a list of {length} finite numbers"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        _refuse(f"{field} must be a list of {length} numbers, got {_describe(value)}",
                field, value, allowed)
    if len(value) != length:
        _refuse(f"{field} must have {length} entries, got {len(value)}", field, value, allowed)
    return tuple(finite_number(f"{field}[{i}]", v, allowed)
                 for i, v in enumerate(value))


def suggest(name, choices):
    """Return ``" (did you mean 'x'?)"`` for a near miss of `name`, else ``""``.

    Case is ignored in the comparison (``rk45`` suggests ``RK45``).
    """
    choices = list(choices)
    by_lower = {str(choice).lower(): choice for choice in choices}
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=2, cutoff=0.6)
    if not close:
        return ""
    # Two near misses of about the same closeness ("pdi": pd or pid) are both named.
    score = [difflib.SequenceMatcher(None, str(name).lower(), c).ratio() for c in close]
    if len(close) == 2 and score[1] >= score[0] - 0.15:
        return f" (did you mean '{by_lower[close[0]]}' or '{by_lower[close[1]]}'?)"
    return f" (did you mean '{by_lower[close[0]]}'?)"
