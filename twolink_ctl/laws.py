r"""Control laws as plug-ins: :class:`Law`, the registry :data:`LAWS`, :class:`Gains`.

A law is data plus one function of named signals.  The function
``torque(signals, model, gains)`` receives a mapping from each signal name
the law ``reads`` to its 2-vector, the controller's own model of the arm
(:class:`~twolink_ctl.ArmParams`) and the :class:`Gains`, and returns the
commanded joint torque [N m].  The controller block is generic over laws:
its inputs are the law's ``reads``, in that order, and the diagram adds the
integrator where the law has ``integral_action``.

The built-in laws (the first four are Example 3.4-1's, the original's
``Ctl_Option`` 1-4):

=====  ==============  =========================================  ==============================
#      name            law                                        keeps
=====  ==============  =========================================  ==============================
1      ``ct``          ``M (ddq_d + Kv de + Kp e) + V + G``       everything: exact computed torque
2      ``ct-gravity``  ``M (ddq_d + Kv de + Kp e) + G``           all but the Coriolis torque
3      ``pd-gravity``  ``M (Kv de + Kp e) + G``                   no acceleration feed-forward
4      ``pid``         ``M (Kv de + Kp e + Ki eps) + G``          as 3, with an integral term
-      ``pd``          ``Kp e + Kv de + G``                       no inertia matrix at all
=====  ==============  =========================================  ==============================

``pd`` is PD control with gravity compensation (Takegaki and Arimoto,
1981): without ``M(q)`` its gains act directly as torques, Kp in N m/rad and
Kv in N m s/rad, and it is globally asymptotically stable at rest for any
positive gains.

Writing a law of your own::

    import numpy as np
    import twolink_ctl as tc

    def half_coriolis(signals, model, gains):
        q, dq = signals["q"], signals["dq"]
        a = signals["ddq_d"] + gains.kv * signals["de"] + gains.kp * signals["e"]
        return (tc.mass_matrix(q, model) @ a + 0.5 * tc.coriolis_vector(q, dq, model)
                + tc.gravity_torque(q, model))

    law = tc.register_law(tc.Law("half-coriolis", half_coriolis,
                                 reads=("q", "dq", "ddq_d", "e", "de")))
    tc.simulate("half-coriolis")

or, from a file, ``python -m twolink_ctl.simulate --law my_law.py:law``.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dynamics import gravity_torque_entries, inverse_dynamics_entries
from .errors import ParameterError
from .validation import nonnegative_number, positive_number, suggest

__all__ = ["Law", "LAWS", "Gains", "SIGNALS_A_LAW_READS", "get_law",
           "register_law", "load_law"]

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
    """

    kp: float = 100.0
    kv: float = 20.0
    ki: float = 500.0

    def __post_init__(self):
        object.__setattr__(self, "kp", positive_number("kp", self.kp))
        object.__setattr__(self, "kv", positive_number("kv", self.kv))
        object.__setattr__(self, "ki", nonnegative_number("ki", self.ki))


@dataclass(frozen=True)
class Law:
    """A control law: its name, the signals it reads, and its torque function.

    Parameters
    ----------
    name : str
        Used on the command line and in file names, e.g. ``"pid"``.
    torque : callable
        ``torque(signals, model, gains) -> ndarray (2,)``, the commanded
        torque [N m]; ``signals`` maps each name in `reads` to a 2-vector,
        ``model`` is the controller's :class:`~twolink_ctl.ArmParams` (which
        may differ from the real arm's), ``gains`` is a :class:`Gains`.
    reads : sequence of str
        The signals the law needs, any of :data:`SIGNALS_A_LAW_READS`; they
        become the controller block's inputs, in this order.
    title : str
        A few words for titles and tables; defaults to `name`.
    formula : str
        The law as a one-line formula.
    number : int or None
        An alias on the command line (the original's ``Ctl_Option`` 1-4).
    integral_action : bool
        Whether the law integrates the error: the diagram then holds the
        ``integrator`` block and `reads` must contain ``"eps"``.

    Examples
    --------
    >>> LAWS["pid"].reads
    ('q', 'e', 'de', 'eps')
    >>> LAWS["pid"].gain_names
    ('kp', 'kv', 'ki')
    """

    name: str
    torque: object
    reads: tuple
    title: str = ""
    formula: str = ""
    number: int | None = None
    integral_action: bool = False

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip() or ":" in self.name:
            raise ParameterError(f"a law's name must be a non-empty string without ':', "
                                 f"got {self.name!r}", field="law.name", value=self.name)
        if not callable(self.torque):
            raise ParameterError(f"law {self.name}: torque must be a function "
                                 "torque(signals, model, gains)", field="law.torque")
        reads = (self.reads,) if isinstance(self.reads, str) else tuple(self.reads)
        for signal in reads:
            if signal not in SIGNALS_A_LAW_READS:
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

    @property
    def gain_names(self):
        """The gains the law uses: ``("kp", "kv")``, plus ``"ki"`` with integral action."""
        return ("kp", "kv", "ki") if self.integral_action else ("kp", "kv")

    @property
    def feeds_forward(self):
        """Whether the law reads the desired acceleration ``ddq_d``."""
        return "ddq_d" in self.reads


# -- the built-in laws --------------------------------------------------------

# Written on the entries of the signals (dynamics.py's *_entries): floats
# one configuration at a time, which is the controller block's hot path,
# or rows of arrays with one column per sample.

def _pair(signal):
    """A signal's two entries: floats for one sample (a tenth of the cost of
    NumPy scalars), the rows themselves for many."""
    return signal.tolist() if getattr(signal, "ndim", None) == 1 else signal


def _torque(signals, tau1, tau2):
    """The torque as the signals came: two floats for pairs of floats (the
    compiled evaluation's hot path), else an array, ``(2,)`` or ``(2, N)``."""
    return (tau1, tau2) if isinstance(signals["q"], tuple) else np.array((tau1, tau2))


def _outer_loop(signals, gains):
    """``Kv de + Kp e``: the PD part every built-in law shares [rad/s^2]."""
    (e1, e2), (de1, de2) = _pair(signals["e"]), _pair(signals["de"])
    return gains.kv * de1 + gains.kp * e1, gains.kv * de2 + gains.kp * e2


def _through_inertia(signals, model, a, coriolis=False):
    """``M(q) a + G(q)``, plus ``V(q, dq)`` if `coriolis` [N m]."""
    q1, q2 = _pair(signals["q"])
    dq1, dq2 = _pair(signals["dq"]) if coriolis else (0.0, 0.0)  # V(q, 0) = 0 exactly
    return _torque(signals, *inverse_dynamics_entries(q1, q2, dq1, dq2, a[0], a[1], model))


def _computed_torque(signals, model, gains):
    (f1, f2), (a1, a2) = _pair(signals["ddq_d"]), _outer_loop(signals, gains)
    return _through_inertia(signals, model, (f1 + a1, f2 + a2), coriolis=True)


def _computed_torque_gravity(signals, model, gains):
    (f1, f2), (a1, a2) = _pair(signals["ddq_d"]), _outer_loop(signals, gains)
    return _through_inertia(signals, model, (f1 + a1, f2 + a2))


def _pd_gravity_through_inertia(signals, model, gains):
    return _through_inertia(signals, model, _outer_loop(signals, gains))


def _pid_gravity(signals, model, gains):
    (a1, a2), (i1, i2) = _outer_loop(signals, gains), _pair(signals["eps"])
    return _through_inertia(signals, model, (a1 + gains.ki * i1, a2 + gains.ki * i2))


def _pd_gravity(signals, model, gains):
    (a1, a2), (q1, q2) = _outer_loop(signals, gains), _pair(signals["q"])
    g1, g2 = gravity_torque_entries(q1, q2, model)
    return _torque(signals, a1 + g1, a2 + g2)


LAWS = {law.name: law for law in (
    Law("ct", _computed_torque, ("q", "dq", "ddq_d", "e", "de"),
        title="computed torque",
        formula="tau = M(q)(ddq_d + Kv de + Kp e) + V(q,dq) + G(q)", number=1),
    Law("ct-gravity", _computed_torque_gravity, ("q", "ddq_d", "e", "de"),
        title="computed torque without Coriolis",
        formula="tau = M(q)(ddq_d + Kv de + Kp e) + G(q)", number=2),
    Law("pd-gravity", _pd_gravity_through_inertia, ("q", "e", "de"),
        title="PD + gravity, no feed-forward",
        formula="tau = M(q)(Kv de + Kp e) + G(q)", number=3),
    Law("pid", _pid_gravity, ("q", "e", "de", "eps"),
        title="PID + gravity",
        formula="tau = M(q)(Kv de + Kp e + Ki eps) + G(q)", number=4,
        integral_action=True),
    Law("pd", _pd_gravity, ("q", "e", "de"),
        title="PD + gravity, no inertia matrix",
        formula="tau = Kp e + Kv de + G(q)"),
)}


def register_law(law, replace=False):
    """Add `law` to :data:`LAWS` and return it.

    Raises :class:`~twolink_ctl.ParameterError` if its name (or number) is
    taken, unless `replace` is true.

    Examples
    --------
    >>> law = Law("pd-test", LAWS["pd"].torque, ("q", "e", "de"))
    >>> register_law(law) is get_law("pd-test")
    True
    >>> del LAWS["pd-test"]
    """
    if not isinstance(law, Law):
        raise ParameterError(f"register_law takes a Law, got {type(law).__name__}",
                             field="law", value=law)
    if not replace:
        if law.name in LAWS:
            raise ParameterError(f"a law named {law.name!r} is already registered "
                                 "(pass replace=True to replace it)", field="law", value=law.name)
        taken = [other.name for other in LAWS.values()
                 if law.number is not None and other.number == law.number]
        if taken:
            raise ParameterError(f"law number {law.number} is taken by {taken[0]!r}",
                                 field="law.number", value=law.number)
    LAWS[law.name] = law
    return law


def get_law(law):
    """Return the :class:`Law` for a name, a number, a file spec or a Law.

    Accepts a :class:`Law`; a registered name (``"ct"``, ...); a number
    1-4 as ``int`` or string (the original's ``Ctl_Option``); or
    ``"path/to/file.py:NAME"``, which loads the Law named ``NAME`` from a
    Python file (see :func:`load_law`).

    Examples
    --------
    >>> get_law(4).name
    'pid'
    """
    if isinstance(law, Law):
        return law
    if isinstance(law, bool) or not isinstance(law, (str, int)):
        raise ParameterError(f"a law is a Law, a name or a number, got {type(law).__name__}",
                             field="law", value=law, allowed=_allowed())
    key = str(law).strip()
    if ":" in key and key.split(":")[0].lower().endswith(".py"):
        return load_law(key)
    lowered = key.lower()
    for candidate in LAWS.values():
        if lowered == candidate.name.lower() or (
                candidate.number is not None and lowered == str(candidate.number)):
            return candidate
    raise ParameterError(f"unknown control law {key!r}{suggest(lowered, LAWS)}",
                         field="law", value=law, allowed=_allowed())


def _allowed():
    names = [f"{law.name} ({law.number})" if law.number is not None else law.name
             for law in LAWS.values()]
    return ", ".join(names) + ", or FILE.py:NAME"


def load_law(spec):
    """Load a :class:`Law` from ``"path/to/file.py:NAME"``.

    The file is run as a module (so it may import numpy and twolink_ctl);
    ``NAME`` must be a :class:`Law` in it.  The law is returned, not
    registered.  Errors are one-line :class:`~twolink_ctl.ParameterError`.
    """
    path_text, _, name = str(spec).rpartition(":")
    path = Path(path_text)
    if not name.isidentifier():
        raise ParameterError(f"{spec!r}: after the ':' comes the name of a Law in the file",
                             field="law", value=spec, allowed="FILE.py:NAME")
    if not path.is_file():
        raise ParameterError(f"law file not found: {path_text}", field="law", value=spec)
    module_name = f"_twolink_law_{abs(hash(str(path.resolve())))}"
    try:
        module_spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(module_spec)
        # Registered in sys.modules so that process workers can unpickle
        # the law's function by reference to the same file.
        sys.modules[module_name] = module
        module_spec.loader.exec_module(module)
    except ParameterError:
        raise
    except Exception as err:  # the student's file: report, never a traceback
        sys.modules.pop(module_name, None)
        raise ParameterError(f"{path_text}: cannot load the law file: "
                             f"{type(err).__name__}: {err}", field="law", value=spec) from None
    law = getattr(module, name, None)
    if not isinstance(law, Law):
        found = sorted(k for k, v in vars(module).items() if isinstance(v, Law))
        hint = f" (it defines {', '.join(found)})" if found else " (it defines no Law)"
        raise ParameterError(f"{path_text} has no Law named {name!r}{hint}",
                             field="law", value=spec)
    return law


def commanded_torque(law, model, gains, signals):
    """The torque [N m] `law` commands for `signals` (``{name: 2-vector}``).

    Checks the shape of the result, so that a law of one's own that returns
    the wrong thing is named in one line.
    """
    tau = np.asarray(law.torque(signals, model, gains), dtype=float)
    # One sample, shape (2,); or, for a law written on entries, many: (2, N).
    samples = np.shape(next(iter(signals.values()), ()))[1:]
    if tau.shape != (2,) + samples:
        raise ParameterError(f"law {law.name}: torque() must return 2 numbers, "
                             f"got shape {tau.shape}", field="law.torque")
    return tau
