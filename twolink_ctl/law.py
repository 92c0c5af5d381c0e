r"""A control law as data: :class:`Law`, its :class:`Param` and :class:`Gains`.

A law is a function of named signals plus a few words about it: the
signals it ``reads`` (:data:`SIGNALS_A_LAW_READS`, each a 2-vector) become
its controller block's inputs, and ``torque(signals, model, gains)``
returns the commanded joint torque [N m] for the controller's model of the
arm (an :class:`~twolink_ctl.ArmParams`) and the gains.  The registry of
laws and the built-in ones are :mod:`twolink_ctl.laws`.

A law with parameters and states of its own
-------------------------------------------

A law may declare parameters of its own (``params``) and states of its own
(``states``); its controller block is then a python-control ``nlsys`` with
those states and parameters, wired, simulated, linearised and swept like
every other block:

=================  ===================================================  ==============
argument           what it is                                           example
=================  ===================================================  ==============
``params``         ``{NAME: default}`` or ``{NAME: Param(...)}``: the   ``{"T_f": 0.01}``
                   law's parameters, read as ``gains.NAME`` 
``states``         ``{NAME: entries}``: the law's own states            ``{"z": 2}``
``initial``        ``initial(signals, model, gains) -> {NAME: values}``
                   at t = 0 (``signals``: the law's reads at t = 0;
                   zeros if omitted)
``derivative``     ``derivative(signals, state, model, gains)
                   -> {NAME: values}``: d(state)/dt
``torque``         with states: ``torque(signals, model, gains, state)``
``blocks``         ``blocks(scenario) -> [IO systems]``: systems the law
                   brings, wired by signal name
=================  ===================================================  ==============

``state`` maps each name to its entries (a 2-vector for ``{"z": 2}``).  A
PD law with a filtered derivative, which reads no ``dq``::

    def initial(signals, model, gains):
        return {"z": signals["q"]}                   # the filter starts at q(0)

    def derivative(signals, state, model, gains):
        return {"z": (signals["q"] - state["z"]) / gains.T_f}

    def torque(signals, model, gains, state):
        w = (signals["q"] - state["z"]) / gains.T_f  # the filtered joint rate
        a = gains.kp * signals["e"] + gains.kv * (signals["dq_d"] - w)
        return tc.mass_matrix(signals["q"], model) @ a + tc.gravity_torque(signals["q"], model)

    law = tc.Law("pd-filtered", torque, reads=("q", "e", "dq_d"),
                 params={"T_f": tc.Param(0.01, unit="s", low=1e-5, high=1.0,
                                         help="time constant of the rate filter")},
                 states={"z": 2}, initial=initial, derivative=derivative)
    tc.simulate(law, T_f=0.02)

Parameter values are set wherever a gain is: ``tc.simulate(law,
T_f=0.02)``; ``Scenario(law_params={"T_f": 0.02})``; ``[gains] T_f = 0.02``
in a model file; ``--param T_f=0.02`` on the command line; a sweep's grid
``{"T_f": [...]}``.  A parameter's name is an identifier, not one of
:data:`RESERVED_NAMES` (the scenario's own).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .dynamics import inverse_dynamics_entries
from .errors import ParameterError
from .validation import bounded_number, nonnegative_number, positive_number, suggest

__all__ = ["Law", "Gains", "Param", "SIGNALS_A_LAW_READS", "RESERVED_NAMES",
           "commanded_torque", "state_derivative", "initial_law_state"]


#: The signals a law may read, each a 2-vector (see :mod:`twolink_ctl.signals`).
SIGNALS_A_LAW_READS = ("q", "dq", "q_d", "dq_d", "ddq_d", "e", "de", "eps")


@dataclass(frozen=True)
class Gains:
    """Scalar feedback gains, the same for both joints.

    Parameters
    ----------
    kp : float
        Proportional gain Kp, > 0: [1/s^2] for laws that act through
        ``M(q)``, [N m/rad] for ``pd``.
    kv : float
        Derivative gain Kv, > 0: [1/s], or [N m s/rad] for ``pd``.
    ki : float
        Integral gain Ki [1/s^3], >= 0; read only by laws with integral action.
    params : tuple of (name, value) pairs
        A law's own parameters (:attr:`Law.params`), read as attributes:
        ``Gains(params=(("lam", 5.0),)).lam == 5.0``.

    Examples
    --------
    >>> Gains(params=(("lam", 5.0),)).lam
    5.0
    """

    kp: float = 100.0
    kv: float = 20.0
    ki: float = 500.0
    params: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "kp", positive_number("kp", self.kp))
        object.__setattr__(self, "kv", positive_number("kv", self.kv))
        object.__setattr__(self, "ki", nonnegative_number("ki", self.ki))
        object.__setattr__(self, "params", tuple(dict(self.params).items()))

    def __getattr__(self, name):
        # Only names not found otherwise: a law's own parameters.  While a
        # copy is unpickled, ``params`` is not there yet.
        if name != "params" and not name.startswith("__"):
            for key, value in self.params:
                if key == name:
                    return value
        raise AttributeError(f"the gains have no parameter {name!r}"
                             f"{suggest(name, ('kp', 'kv', 'ki', *dict(self.params)))}")


@dataclass(frozen=True)
class Param:
    """A law's own parameter: its default, unit, accepted range and meaning.

    Parameters
    ----------
    default : float
        The value a run uses unless told otherwise.
    unit : str
        For tables, figures and ``--help``, e.g. ``"1/s"``.
    low, high : float
        The accepted range, ends included.
    help : str
        What the parameter does, in a few words.
    symbol : str
        How figures write it (matplotlib mathtext without the dollars),
        e.g. ``"\\lambda"``; defaults to the name.

    Examples
    --------
    >>> Param(5.0, unit="1/s", low=0.0).check("lam", 2.0)
    2.0
    """

    default: float
    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    help: str = ""
    symbol: str = ""

    def __post_init__(self):
        if not self.low <= self.high:
            raise ParameterError(f"a parameter's range needs low <= high, got "
                                 f"[{self.low}, {self.high}]", field="param", value=self.low)
        self.check("default", self.default)
        object.__setattr__(self, "default", float(self.default))

    def check(self, name, value):
        """`value` as a float if it lies in the range, else a one-line ParameterError."""
        return bounded_number(name, value, self.low, self.high, self.unit)


#: Names a law's parameters or states cannot take: the scenario's and the
#: blocks' own parameters (a law's parameters share python-control's
#: ``params`` with them).
RESERVED_NAMES = frozenset((
    "kp", "kv", "ki", "m1", "m2", "a1", "a2", "g", "payload", "viscous", "coulomb",
    "trajectory", "tau_max", "backcalc_gain", "arm", "model", "x0", "tf", "samples",
    "method", "rtol", "atol", "max_steps", "anti_windup", "law_params", "params",
    "sample_period", "compute_delay"))

_PLAIN_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*\Z")


@dataclass(frozen=True)
class Law:
    """A control law: its name, the signals it reads, its torque function,
    and any parameters and states of its own.

    Parameters
    ----------
    name : str
        Used on the command line and in file names, e.g. ``"pid"``: letters,
        digits, ``-``, ``_`` and ``.`` (not first).
    torque : callable
        ``torque(signals, model, gains) -> ndarray (2,)``, the commanded
        torque [N m]; ``signals`` maps each name in `reads` to a 2-vector,
        ``model`` is the controller's :class:`~twolink_ctl.ArmParams` (which
        may differ from the real arm's), ``gains`` is a :class:`Gains` (with
        the law's `params` as attributes).  With `states`:
        ``torque(signals, model, gains, state)``.
    reads : sequence of str
        The signals the law needs, any of :data:`SIGNALS_A_LAW_READS` or an
        output of the law's `blocks`; they become the controller block's
        inputs, in this order.
    title : str
        A few words for titles and tables; defaults to `name`.
    formula : str
        The law as a one-line formula.
    number : int or None
        An alias on the command line (the original's ``Ctl_Option`` 1-4).
    integral_action : bool
        Whether the law integrates the error: the diagram then holds the
        ``integrator`` block and `reads` must contain ``"eps"``.
    params : dict, optional
        ``{NAME: default}`` or ``{NAME: Param(...)}``: the law's own
        parameters (see :class:`Param`).
    states : dict, optional
        ``{NAME: entries}``: the law's own states, e.g. ``{"theta_hat": 2}``.
    initial : callable, optional
        ``initial(signals, model, gains) -> {NAME: values}``: the states at
        t = 0, from the law's reads at t = 0 (zeros where omitted); a key
        naming one of the law's `blocks` gives that block's initial state.
    derivative : callable
        ``derivative(signals, state, model, gains) -> {NAME: values}``, the
        states' time derivative; required with `states`.
    blocks : callable, optional
        ``blocks(scenario) -> list of IO systems`` the law brings (a filter,
        an observer), wired by signal name like every other block.
    gains_used : tuple of str, optional
        Which of ``kp, kv, ki`` the law reads, for a law whose gains are its
        own parameters (``()`` for the adaptive law); by default ``kp, kv``
        and, with integral action, ``ki``.

    Examples
    --------
    >>> law = Law("pid-like", lambda signals, model, gains: signals["e"],
    ...           reads=("q", "e", "de", "eps"), integral_action=True)
    >>> law.reads, law.gain_names
    (('q', 'e', 'de', 'eps'), ('kp', 'kv', 'ki'))
    """

    name: str
    torque: object
    reads: tuple
    title: str = ""
    formula: str = ""
    number: int | None = None
    integral_action: bool = False
    # Not hashed (a law is a cache key; dicts are not hashable), compared.
    params: dict = field(default=None, hash=False)
    states: dict = field(default=None, hash=False)
    initial: object = None
    derivative: object = None
    blocks: object = None
    gains_used: tuple | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not _PLAIN_NAME.match(self.name):
            raise ParameterError(f"a law's name is a plain name (letters, digits, '-', '_', "
                                 f"'.' not first), got {self.name!r}",
                                 field="law.name", value=self.name)
        arguments = "torque(signals, model, gains" + (", state)" if self.states else ")")
        if not callable(self.torque):
            raise ParameterError(f"law {self.name}: torque must be a function {arguments}",
                                 field="law.torque")
        reads = (self.reads,) if isinstance(self.reads, str) else tuple(self.reads)
        for signal in reads:
            if not isinstance(signal, str) or (
                    signal not in SIGNALS_A_LAW_READS and self.blocks is None):
                raise ParameterError(
                    f"law {self.name}: cannot read signal {signal!r}"
                    f"{suggest(str(signal), SIGNALS_A_LAW_READS)}", field="law.reads",
                    value=signal, allowed=", ".join(SIGNALS_A_LAW_READS))
        if len(set(reads)) != len(reads):
            raise ParameterError(f"law {self.name}: reads names a signal twice: {reads}",
                                 field="law.reads", value=reads)
        if self.integral_action != ("eps" in reads):
            raise ParameterError(
                f"law {self.name}: a law reads 'eps' exactly when it has integral_action",
                field="law.reads", value=reads)
        if self.number is not None and (isinstance(self.number, bool)
                                        or not isinstance(self.number, int)):
            raise ParameterError(f"law {self.name}: number must be an int or None",
                                 field="law.number", value=self.number)
        object.__setattr__(self, "reads", reads)
        object.__setattr__(self, "title", self.title or self.name)
        object.__setattr__(self, "params", _declared_params(self.name, self.params))
        object.__setattr__(self, "states", _declared_states(self.name, self.states))
        if self.gains_used is not None:
            used = tuple(self.gains_used)
            if not set(used) <= {"kp", "kv", "ki"}:
                raise ParameterError(f"law {self.name}: gains_used names gains among kp, "
                                     f"kv and ki, got {used}", field="law.gains_used")
            object.__setattr__(self, "gains_used", used)
        for role in ("initial", "derivative", "blocks"):
            function = getattr(self, role)
            if function is not None and not callable(function):
                raise ParameterError(f"law {self.name}: {role} must be a function",
                                     field=f"law.{role}")
        if bool(self.states) != (self.derivative is not None):
            raise ParameterError(f"law {self.name}: a law with states needs "
                                 "derivative(signals, state, model, gains), and only "
                                 "such a law has one", field="law.derivative")
        clash = set(self.params) & set(self.states)
        if clash:
            raise ParameterError(f"law {self.name}: {sorted(clash)[0]!r} is both a "
                                 "parameter and a state", field="law.params")

    @property
    def gain_names(self):
        """The scenario's gains the law uses: `gains` if given, else ``("kp", "kv")``,
        plus ``"ki"`` with integral action."""
        if self.gains_used is not None:
            return self.gains_used
        return ("kp", "kv", "ki") if self.integral_action else ("kp", "kv")

    @property
    def feeds_forward(self):
        """Whether the law reads the desired acceleration ``ddq_d``."""
        return "ddq_d" in self.reads

    @property
    def state_labels(self):
        """The controller block's state names: ``["theta_hat[0]", "theta_hat[1]"]``."""
        return [f"{name}[{i}]" for name, count in self.states.items() for i in range(count)]

    def param_values(self, values=None):
        """``{name: value}`` of every parameter of the law: `values` over the defaults.

        Raises a one-line :class:`~twolink_ctl.ParameterError` for a name
        the law does not declare (with a suggestion) or a value out of its
        range.

        Examples
        --------
        >>> law = Law("x", lambda signals, model, gains: signals["e"], ("e",),
        ...           params={"lam": 5.0})
        >>> law.param_values({"lam": 2})
        {'lam': 2.0}
        """
        values = dict(values or {})
        for name in values:
            if name not in self.params:
                declared = ", ".join(self.params) or "none"
                raise ParameterError(
                    f"law {self.name} has no parameter {name!r}{suggest(name, self.params)} "
                    f"(its parameters: {declared})", field=name, value=values[name],
                    allowed=declared)
        return {name: param.check(name, values.get(name, param.default))
                for name, param in self.params.items()}

    def gains(self, kp=100.0, kv=20.0, ki=500.0, params=None):
        """The :class:`Gains` this law's functions receive."""
        return Gains(kp, kv, ki, tuple(self.param_values(params).items()))


def _declared_params(law, params):
    """`params` as ``{name: Param}``, every name checked."""
    declared = {}
    for name, param in dict(params or {}).items():
        _check_own_name(law, name, "parameter")
        declared[name] = param if isinstance(param, Param) else Param(param)
    return declared


def _declared_states(law, states):
    declared = {}
    for name, count in dict(states or {}).items():
        _check_own_name(law, name, "state")
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 1000:
            raise ParameterError(f"law {law}: state {name!r} needs a number of entries "
                                 f"from 1 to 1000, got {count!r}", field="law.states",
                                 value=count)
        declared[name] = count
    return declared


def _check_own_name(law, name, kind):
    if not isinstance(name, str) or not name.isidentifier() or name in RESERVED_NAMES:
        raise ParameterError(f"law {law}: a {kind}'s name is an identifier other than "
                             f"the scenario's own ({', '.join(sorted(RESERVED_NAMES))}), "
                             f"got {name!r}", field=f"law.{kind}", value=name)


# -- entries: the built-in laws' arithmetic ----------------------------------

# Written on the entries of the signals (dynamics.py's *_entries): floats
# one configuration at a time, which is the controller block's hot path,
# or rows of arrays with one column per sample.

def entries(signal):
    """A signal's two entries: floats for one sample (a tenth of the cost of
    NumPy scalars), the rows themselves for many."""
    return signal.tolist() if getattr(signal, "ndim", None) == 1 else signal


def torque_as(signals, tau1, tau2):
    """The torque as the signals came: two floats for pairs of floats (the
    compiled evaluation's hot path), else an array, ``(2,)`` or ``(2, N)``."""
    return (tau1, tau2) if isinstance(signals["q"], tuple) else np.array((tau1, tau2))


def outer_loop(signals, gains):
    """``Kv de + Kp e``: the PD part every built-in law shares [rad/s^2]."""
    (e1, e2), (de1, de2) = entries(signals["e"]), entries(signals["de"])
    return gains.kv * de1 + gains.kp * e1, gains.kv * de2 + gains.kp * e2


def through_inertia(signals, model, a, coriolis=False):
    """``M(q) a + G(q)``, plus ``V(q, dq)`` if `coriolis` [N m]."""
    q1, q2 = entries(signals["q"])
    dq1, dq2 = entries(signals["dq"]) if coriolis else (0.0, 0.0)  # V(q, 0) = 0 exactly
    return torque_as(signals, *inverse_dynamics_entries(q1, q2, dq1, dq2, a[0], a[1], model))


def commanded_torque(law, model, gains, signals, state=None):
    """The torque [N m] `law` commands for `signals` (``{name: 2-vector}``).

    `state` (``{name: entries}``) is passed on to a law with states.  The
    result is checked, so that a law of one's own that returns the wrong
    thing is named in one line.
    """
    tau = law.torque(signals, model, gains, state) if law.states else \
        law.torque(signals, model, gains)
    # One sample, shape (2,); or, for a law written on entries, many: (2, N).
    samples = np.shape(next(iter(signals.values()), ()))[1:]
    return _real(law, "torque", tau, (2,) + samples, "2 numbers")


def state_derivative(law, model, gains, signals, state):
    """``d(state)/dt`` of a law with states, as one vector in :attr:`Law.state_labels` order."""
    found = law.derivative(signals, state, model, gains)
    return np.concatenate(_entries(law, "derivative", found))


def initial_law_state(law, model, gains, signals):
    """``{name: values}`` of the law's states and its blocks' states at t = 0."""
    found = {} if law.initial is None else law.initial(signals, model, gains)
    if not hasattr(found, "items"):
        raise ParameterError(f"law {law.name}: initial() must return a dict "
                             "{state name: values}", field="law.initial")
    values = dict(zip(law.states, _entries(law, "initial", {
        name: found.get(name, np.zeros(count)) for name, count in law.states.items()})))
    for name, value in found.items():
        if name not in law.states:  # a block's initial state, checked by its size later
            values[name] = _real(law, "initial", value, np.shape(value), "numbers")
    return values


def _entries(law, role, found):
    """The vectors of a ``{state name: values}`` result, each checked for size."""
    if not hasattr(found, "get"):
        raise ParameterError(f"law {law.name}: {role}() must return a dict "
                             "{state name: values}", field=f"law.{role}")
    missing = [name for name in law.states if name not in found]
    if missing:
        raise ParameterError(f"law {law.name}: {role}() gave no value for state "
                             f"{missing[0]!r}", field=f"law.{role}")
    return [_real(law, role, np.reshape(found[name], -1), (count,), f"{count} numbers")
            for name, count in law.states.items()]


def _real(law, role, value, shape, expected):
    value = np.asarray(value)
    if np.iscomplexobj(value) or value.dtype == object:
        raise ParameterError(f"law {law.name}: {role}() must return real numbers, "
                             f"got {value.dtype}", field=f"law.{role}")
    value = value.astype(float)
    if value.shape != shape:
        raise ParameterError(f"law {law.name}: {role}() must return {expected}, "
                             f"got shape {value.shape}", field=f"law.{role}")
    return value
