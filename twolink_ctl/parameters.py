r"""Every number a run is made of, declared once: :data:`PARAMETERS`.

Each entry says what a scenario number is called in Python, in a model
file and on the command line, how figures and reports write it, its unit,
the range it is accepted in and what it does.  The declaration drives the
checks of :class:`~twolink_ctl.Scenario`, the model-file schema
(:mod:`twolink_ctl.modelfile`), the commands' options, the axes a sweep may
vary and the labels of figures and reports.  A law's own parameters
(:class:`~twolink_ctl.Param`) join the table for a run of that law
(:func:`parameter_table`).

==================  ==========================  =========  ===============  ================
name                model-file key              symbol     unit             option
==================  ==========================  =========  ===============  ================
``kp``              ``gains.kp``                Kp         1/s^2            ``--kp``
``kv``              ``gains.kv``                Kv         1/s              ``--kv``
``ki``              ``gains.ki``                Ki         1/s^3            ``--ki``
``m1`` ... ``g``    ``arm.m1`` ...              m1 ...     kg, m, m/s^2     (sweeps only)
``model_m1`` ...    ``model.m1`` ...            model m1   kg, m, m/s^2     (sweeps only)
``payload``         ``arm.payload``             payload    kg               ``--payload``
``tf``              ``simulation.tf``           tf         s                ``--tf``
``samples``         ``simulation.samples``      samples                     ``--samples``
``rtol``            ``simulation.rtol``         rtol                        ``--rtol``
``atol``            ``simulation.atol``         atol                        ``--atol``
``max_steps``       ``simulation.max_steps``    max steps                   ``--max-steps``
``backcalc_gain``   ``actuators.backcalc_gain`` Kb         rad/(N m)        ``--backcalc-gain``
``sample_period``   ``controller.sample_period``  T        s                ``--sample-period``
``compute_delay``   ``controller.compute_delay``  delay    sample           ``--compute-delay``
==================  ==========================  =========  ===============  ================

(``--kp`` is in N m/rad and ``--kv`` in N m s/rad for a law that does not
act through the inertia matrix, such as ``pd``.)

Examples
--------
>>> PARAMETERS["kp"].check(200)
200.0
>>> PARAMETERS["ki"].key, PARAMETERS["ki"].option
('gains.ki', '--ki')
>>> label("sample_period", 0.01)
'T = 0.01 s'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .dynamics import ARM_RANGES
from .errors import ParameterError
from .validation import bounded_number, whole_number

__all__ = ["Parameter", "PARAMETERS", "SWEEPABLE", "parameter_table", "label",
           "cli_options", "section_keys"]


@dataclass(frozen=True)
class Parameter:
    """One number of a run: its names, unit, range and meaning.

    Attributes
    ----------
    name : str
        The keyword of :class:`~twolink_ctl.Scenario`, ``simulate`` and a
        sweep's grid (``"kp"``, ``"model_m2"``).
    key : str
        The model-file key, ``"section.key"``.
    symbol : str
        How figures, tables and reports write it (``"Kp"``).
    unit : str
        Its unit, ``""`` for a pure number.
    low, high : float
        The accepted range (ends included; a zero `low` of a positive
        quantity is written as its smallest accepted value).
    help : str
        What it does, for ``--help``.
    option : str or None
        Its command-line option, or None where it has none of its own.
    whole : bool
        Whether it is a whole number.
    sweepable : bool
        Whether a sweep may vary it.
    """

    name: str
    key: str
    symbol: str
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    help: str = ""
    option: str | None = None
    whole: bool = False
    sweepable: bool = False

    @property
    def section(self):
        """The model-file section, ``"gains"`` of ``"gains.kp"``."""
        return self.key.partition(".")[0]

    def check(self, value, high=None):
        """`value` as a float (an int if `whole`) in range, else a one-line ParameterError.

        `high` overrides the upper bound where it depends on another number
        (a sample period is at most the run's ``tf``).
        """
        high = self.high if high is None else high
        if self.whole:
            return whole_number(self.name, value, int(self.low),
                                None if math.isinf(high) else int(high))
        return bounded_number(self.name, value, self.low, high, self.unit)


def _arm_parameters():
    units = {"m1": "kg", "m2": "kg", "a1": "m", "a2": "m", "g": "m/s^2", "payload": "kg"}
    meaning = {"m1": "mass of link 1", "m2": "mass of link 2", "a1": "length of link 1",
               "a2": "length of link 2", "g": "gravity", "payload": "point mass at the tool"}
    real = [Parameter(name, f"arm.{name}", name, units[name], low, high,
                      f"the real arm's {meaning[name]}",
                      option="--payload" if name == "payload" else None, sweepable=True)
            for name, (low, high) in ARM_RANGES.items()]
    believed = [Parameter(f"model_{p.name}", f"model.{p.name}", f"model {p.name}", p.unit,
                          p.low, p.high, f"the controller's model: {meaning[p.name]}",
                          sweepable=True) for p in real]
    return real + believed


#: Every scenario number, by name.
PARAMETERS = {p.name: p for p in (
    Parameter("kp", "gains.kp", "Kp", "1/s^2", 1e-6, 1e8,
              "proportional gain Kp, > 0 (for pd in N m/rad)", "--kp", sweepable=True),
    Parameter("kv", "gains.kv", "Kv", "1/s", 1e-6, 1e5,
              "derivative gain Kv, > 0 (for pd in N m s/rad)", "--kv", sweepable=True),
    Parameter("ki", "gains.ki", "Ki", "1/s^3", 0.0, 1e10,
              "integral gain Ki, >= 0, for laws with integral action (stable iff "
              "Ki < Kp*Kv)", "--ki", sweepable=True),
    *_arm_parameters(),
    Parameter("tf", "simulation.tf", "tf", "s", 1e-6, 1e5, "final time", "--tf"),
    Parameter("samples", "simulation.samples", "samples", "", 2, 1_000_000,
              "output samples on linspace(0, tf, N)", "--samples", whole=True),
    Parameter("rtol", "simulation.rtol", "rtol", "", 1e-14, 0.1,
              "the solver's relative tolerance", "--rtol"),
    Parameter("atol", "simulation.atol", "atol", "", 1e-14, 1.0,
              "the solver's absolute tolerance", "--atol"),
    Parameter("max_steps", "simulation.max_steps", "max steps", "", 100, math.inf,
              "budget of right-hand-side evaluations per run", "--max-steps", whole=True),
    Parameter("backcalc_gain", "actuators.backcalc_gain", "Kb", "rad/(N m)", 1e-6, 1e3,
              "back-calculation gain of the anti-windup", "--backcalc-gain"),
    Parameter("sample_period", "controller.sample_period", "T", "s", 1e-6, 1e5,
              "a digital controller's sample period: the law is evaluated every T "
              "and its torque held until the next sample (at most tf)",
              "--sample-period", sweepable=True),
    Parameter("compute_delay", "controller.compute_delay", "delay", "sample", 0, 1,
              "a digital controller's computation delay: 0 (the torque applies at "
              "once) or 1 (one period later)", "--compute-delay", whole=True),
)}

#: The names a sweep may vary (and, for a run of a law, its own parameters).
SWEEPABLE = tuple(p.name for p in PARAMETERS.values() if p.sweepable)


def parameter_table(law=None):
    """:data:`PARAMETERS` and, given a `law`, its own parameters as entries too.

    A law's parameter ``lam`` becomes ``Parameter("lam", "gains.lam", ...)``
    with the unit, range, help and symbol of its :class:`~twolink_ctl.Param`;
    it may be swept.
    """
    table = dict(PARAMETERS)
    for name, param in ({} if law is None else law.params).items():
        table[name] = Parameter(name, f"gains.{name}", param.symbol or name, param.unit,
                                param.low, param.high, param.help, sweepable=True)
    return table


def label(name, value=None, law=None):
    """``"Kp"``, or ``"Kp = 200 1/s^2"`` with a value: how a figure or report writes it.

    Names outside the table (a trajectory's, say) are written as they are.
    """
    entry = parameter_table(law).get(name)
    if entry is None:
        return name if value is None else f"{name} = {value:g}"
    if value is None:
        return entry.symbol
    unit = f" {entry.unit}" if entry.unit else ""
    return f"{entry.symbol} = {value:g}{unit}"


def cli_options():
    """The entries with a command-line option of their own, in table order."""
    return [p for p in PARAMETERS.values() if p.option is not None]


def section_keys(section):
    """The model-file keys of `section` that the table declares, in table order."""
    return tuple(p.key.partition(".")[2] for p in PARAMETERS.values()
                 if p.section == section)


def _check_unique():
    keys = [p.key for p in PARAMETERS.values()]
    if len(set(keys)) != len(keys):  # a table with a key twice is a typo of ours
        raise ParameterError("two parameters share a model-file key", field="PARAMETERS")


_check_unique()
