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
-      ``robust``      ``M0 (ddq_d + Kv de + Kp e + w) + V0 + G0``  a robustifying term ``w``
-      ``adaptive``    ``Y(q, dq, v, a) theta_hat + kd s``        learns the masses (Slotine-Li)
=====  ==============  =========================================  ==============================

``robust`` and ``adaptive`` are the textbook's answers to a controller that
gets the arm wrong (:mod:`twolink_ctl.laws_textbook`): parameters of their
own, and for ``adaptive`` the mass estimates ``theta_hat`` as its states.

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

The law API itself (:class:`Law`, :class:`Param`, :class:`Gains`, laws with
states and parameters of their own) is :mod:`twolink_ctl.law`.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path

from .dynamics import gravity_torque_entries
from .errors import ParameterError
from .law import (RESERVED_NAMES, SIGNALS_A_LAW_READS, Gains, Law, Param, commanded_torque,
                  entries, initial_law_state, outer_loop, state_derivative, through_inertia,
                  torque_as)
from .laws_textbook import TEXTBOOK_LAWS
from .validation import suggest

__all__ = ["Law", "LAWS", "Gains", "Param", "SIGNALS_A_LAW_READS", "get_law",
           "register_law", "load_law", "RESERVED_NAMES", "commanded_torque",
           "state_derivative", "initial_law_state", "written_on_entries"]


# -- the built-in laws --------------------------------------------------------

def _computed_torque(signals, model, gains):
    (f1, f2), (a1, a2) = entries(signals["ddq_d"]), outer_loop(signals, gains)
    return through_inertia(signals, model, (f1 + a1, f2 + a2), coriolis=True)


def _computed_torque_gravity(signals, model, gains):
    (f1, f2), (a1, a2) = entries(signals["ddq_d"]), outer_loop(signals, gains)
    return through_inertia(signals, model, (f1 + a1, f2 + a2))


def _pd_gravity_through_inertia(signals, model, gains):
    return through_inertia(signals, model, outer_loop(signals, gains))


def _pid_gravity(signals, model, gains):
    (a1, a2), (i1, i2) = outer_loop(signals, gains), entries(signals["eps"])
    return through_inertia(signals, model, (a1 + gains.ki * i1, a2 + gains.ki * i2))


def _pd_gravity(signals, model, gains):
    (a1, a2), (q1, q2) = outer_loop(signals, gains), entries(signals["q"])
    g1, g2 = gravity_torque_entries(q1, q2, model)
    return torque_as(signals, a1 + g1, a2 + g2)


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
) + TEXTBOOK_LAWS}

#: The torque functions of the built-in laws, written on entries: they take
#: pairs of floats, and pairs of rows of arrays, as they come.
_ENTRYWISE_TORQUES = tuple(law.torque for law in LAWS.values())


def written_on_entries(law):
    """Whether `law` is a built-in law without states, whose torque takes
    its signals' entries as they come (floats, or rows of many samples or
    members) -- by identity: a law's torque may be any callable."""
    return not law.states and any(law.torque is torque for torque in _ENTRYWISE_TORQUES)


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
    if law_file(key) is not None:
        return load_law(key)
    lowered = key.lower()
    for candidate in LAWS.values():
        if lowered == candidate.name.lower() or (
                candidate.number is not None and lowered == str(candidate.number)):
            return candidate
    raise ParameterError(f"unknown control law {key!r}{suggest(lowered, LAWS)}",
                         field="law", value=law, allowed=_allowed())


def law_file(spec):
    """``(FILE, NAME)`` of a ``FILE.py:NAME`` spec, else None."""
    path, colon, name = str(spec).strip().rpartition(":")
    return (path, name) if colon and path.lower().endswith(".py") else None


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
        # An explicit loader: for a name not ending in ".py" (``LAW.PY``)
        # importlib finds none.
        loader = importlib.machinery.SourceFileLoader(module_name, str(path))
        module_spec = importlib.util.spec_from_loader(module_name, loader)
        module = importlib.util.module_from_spec(module_spec)
        # Registered in sys.modules so that process workers can unpickle
        # the law's function by reference to the same file.
        sys.modules[module_name] = module
        module_spec.loader.exec_module(module)
    except ParameterError:
        raise
    except (Exception, SystemExit) as err:  # the student's file: report, never a traceback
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
