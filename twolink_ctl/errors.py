"""Exceptions raised by twolink_ctl.

Every problem with what a user supplied (a parameter, a model file, a
command-line value) is a :class:`ParameterError`, a subclass of
:class:`ValueError`, so ``except ValueError`` keeps working for callers that
do not know this package.  Its message names the field, the value, the file
and line where they are known, and what is allowed.
"""

from __future__ import annotations

import traceback
from pathlib import Path

__all__ = ["ParameterError", "SimulationError", "first_line", "described"]

# Where an exception passed through that is not the user's own code: this
# package's folder and the libraries it calls.
_LIBRARIES = (str(Path(__file__).parent), "/control/", "/scipy/", "/numpy/")


def first_line(err):
    """One line for an exception: an OS error's own words, else its message's first line.

    >>> first_line(OSError(28, "No space left on device")), first_line(KeyError())
    ('No space left on device', 'KeyError')
    """
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


def described(err):
    """``KeyError: 'ddq_d' (my_law.py, line 12)``: an unexpected exception in one line.

    The place is the last one it passed through outside this package and the
    libraries it calls, so that a failure in a law of one's own points at the
    student's code (else the last place of all).

    >>> try:
    ...     {}["ddq_d"]
    ... except KeyError as err:
    ...     described(err).split(" (")[0]
    "KeyError: 'ddq_d'"
    """
    text = str(err).strip().splitlines()
    line = f"{type(err).__name__}: {text[0]}" if text else type(err).__name__
    frames = traceback.extract_tb(err.__traceback__)
    own = [frame for frame in frames if not any(lib in frame.filename for lib in _LIBRARIES)]
    if own or frames:
        frame = (own or frames)[-1]
        line += f" ({Path(frame.filename).name}, line {frame.lineno})"
    return line


class ParameterError(ValueError):
    """A value given by the user is not allowed.

    Its attributes say which: the dotted ``field`` (``"arm.m1"``), the
    rejected ``value`` (None when the field is missing), what would have
    been ``allowed`` in words, the ``source`` file and ``line`` it came
    from where they are known, and the ``reason`` without them.
    """

    def __init__(self, message, *, field=None, value=None, allowed=None,
                 source=None, line=None):
        self.field, self.value, self.allowed = field, value, allowed
        self.source, self.line, self.reason = source, line, message
        where = "" if source is None else \
            f"{source}: " if line is None else f"{source}, line {line}: "
        super().__init__(where + message + (f" (allowed: {allowed})" if allowed else ""))

    def located(self, source, line=None):
        """Return a copy of this error that names the file (and line)."""
        return ParameterError(self.reason, field=self.field, value=self.value,
                              allowed=self.allowed, source=source,
                              line=line if line is not None else self.line)


class SimulationError(RuntimeError):
    """The ODE solver could not integrate the closed loop.

    The message carries the solver's own reason.
    """
