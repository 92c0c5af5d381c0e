"""What a sweep returns: :class:`SweepResult`, its rows, their CSV and DataFrame.

:func:`twolink_ctl.sweep` builds it; the columns are tabulated in
:mod:`twolink_ctl.sweeps`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .files import write_csv
from .laws import Law
from .scenario import Scenario
from .validation import suggest

__all__ = ["SweepResult", "TEXT_COLUMNS", "STATUSES", "METRICS", "DEFAULT_METRIC"]

#: The columns that hold text; every other one holds numbers (or bools).
TEXT_COLUMNS = ("status", "reason")

#: How a point's run may end (its ``status``), in the order they are counted.
STATUSES = ("ok", "unstable", "diverged", "stopped", "failed")

#: The columns a sweep's figure may show, with their labels and units.
METRICS = {
    "max_error": "max |e| over the run [rad]",
    "max_error_last_half": "steady error: max |e| over the second half [rad]",
    "rms_error": "RMS tracking error [rad]",
    "final_error": "final |e| [rad]",
    "peak_torque1": "peak |tau1| [N m]",
    "peak_torque2": "peak |tau2| [N m]",
    "nfev": "right-hand-side calls",
    "wall_time": "wall time per point [s]",
    "max_real_part": "worst real part of the poles at rest [1/s]",
    "min_damping": "smallest damping ratio at rest",
    "ki_limit": "Ki limit of the loop at rest [1/s^3]",
}

#: The metric a sweep shows unless told otherwise.
DEFAULT_METRIC = "max_error_last_half"


@dataclass(frozen=True, eq=False)
class SweepResult:
    """The rows of a sweep, one per point, in the order of the points.

    Attributes
    ----------
    law : Law
    scenario : Scenario
        The scenario the points changed.
    parameters : tuple of str
        The swept parameters, in the grid's order.
    rows : list of dict
        One dict per point, every key of :attr:`columns` in each (NaN, or
        ``""`` for text, where a run had nothing to say).
    grid : dict or None
        ``{parameter: tuple of values}`` of a product sweep; None for a
        sweep given as a list of points.
    wall_time : float
        Seconds the whole sweep took.
    backend : str
        Where the points ran: ``"fork"``, ``"loky"``, ``"threading"``,
        ``"dask"``, ``"sequential"`` (in this process, one after another),
        or the name of another backend a ``joblib.parallel_config`` set.
    columns : tuple of str
        The columns of every row, in order (see the module's table).

    Examples
    --------
    >>> import twolink_ctl as tc
    >>> short = tc.Scenario().replace(tf=1.0, samples=51)
    >>> r = tc.sweep("ct", {"kp": [100, 400]}, short, n_jobs=1)
    >>> r.columns[:4]
    ('kp', 'max_error', 'max_error_last_half', 'rms_error')
    >>> (r.column("final_error") < 1e-3).tolist()     # the initial error has died out
    [True, True]
    """

    law: Law
    scenario: Scenario
    parameters: tuple
    rows: list = field(repr=False)
    grid: dict | None = None
    wall_time: float = 0.0
    backend: str = "sequential"

    def __post_init__(self):
        columns = list(self.parameters)
        for row in self.rows:
            columns += [name for name in row if name not in columns]
        object.__setattr__(self, "columns", tuple(columns))
        for row in self.rows:
            for name in columns:
                row.setdefault(name, "" if name in TEXT_COLUMNS else math.nan)

    def __len__(self):
        return len(self.rows)

    def column(self, name):
        """The column `name` over all rows, as an array.

        Numbers come as floats (NaN where missing), ``diverged`` as bools,
        text (``status``, ``reason``) as Python strings.
        """
        if name not in self.columns:
            raise ParameterError(f"no column {name!r} in the sweep{suggest(name, self.columns)}",
                                 field="column", value=name, allowed=", ".join(self.columns))
        values = [row[name] for row in self.rows]
        if name in TEXT_COLUMNS:
            return np.array(values, dtype=object)
        if name == "diverged":
            return np.array(values, dtype=bool)
        return np.array(values, dtype=float)

    def status_counts(self):
        """``{status: number of points}``, in the order of :data:`STATUSES`."""
        statuses = self.column("status").tolist()
        return {status: statuses.count(status) for status in STATUSES if status in statuses}

    def to_csv(self, path):
        """Write the rows to `path` as CSV, atomically, numbers at full precision.

        The header is :attr:`columns`; floats are written with ``repr``
        (``nan`` where there is none), ``diverged`` as ``True``/``False``.
        """
        return write_csv(path, self.columns,
                         ([_cell(row[name]) for name in self.columns] for row in self.rows))

    def to_pandas(self):
        """The rows as a :class:`pandas.DataFrame` (needs pandas)."""
        try:
            import pandas
        except ImportError:
            raise ImportError("SweepResult.to_pandas needs pandas, which is not "
                              "installed: pip install pandas (or use .rows or "
                              ".to_csv)") from None
        return pandas.DataFrame(self.rows, columns=list(self.columns))


def _cell(value):
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, float):
        return repr(value)
    return value
