"""One simulation run, as data: :class:`Scenario`.

``Scenario()`` is Lewis, Abdallah & Dawson's Example 3.4-1 as the original
MATLAB solution runs it, with an accurate solver.  A model file (TOML) holds
the same fields (:mod:`twolink_ctl.modelfile` reads and writes them);
``models/lewis_3_4_1.toml`` in the source tree is the default written out::

    [arm]                 # the real arm; keys left out are Example 3.4-1's
    m1 = 1.0              # kg
    m2 = 1.0              # kg
    a1 = 1.0              # m
    a2 = 1.0              # m
    g = 9.8               # m/s^2

    [model]               # optional: the arm the controller believes in
    m2 = 1.2              # (same keys as [arm]; keys left out = the real arm's)

    [trajectory]
    kind = "sinusoid"       # or "quintic", "circle" (twolink_ctl.trajectories)
    amplitude = [0.1, 0.1]  # rad
    period = 1.0            # s

    [gains]
    kp = 100.0            # 1/s^2
    kv = 20.0             # 1/s
    ki = 500.0            # 1/s^3 (laws with integral action)
    # lam = 5.0           # a law's own parameter, by its name (Law.params)

    [initial_state]
    q = [0.1, 0.0]        # rad
    dq = [0.0, 0.0]       # rad/s

    [simulation]
    tf = 10.0             # s
    samples = 1000
    method = "LSODA"      # any scipy.integrate.solve_ivp method
    rtol = 1e-11
    atol = 1e-11
    max_steps = 2000000   # optional: budget of right-hand-side calls

    [controller]          # optional: a digital controller
    sample_period = 0.01  # s: evaluated every T, its torque held between
    compute_delay = 0     # samples: 1 applies each torque one period later

    [actuators]           # optional: motors that cannot give any torque
    tau_max = [40.0, 15.0]      # N m, each joint's limit
    anti_windup = "clamp"       # or "backcalc" (laws with integral action)
    backcalc_gain = 0.1         # rad/(N m), for "backcalc"

``[arm]`` (and ``[model]``) may also give ``payload`` [kg] at the tool and
joint friction ``viscous = [Fv1, Fv2]`` [N m s/rad], ``coulomb = [Fc1,
Fc2]`` [N m] (see :class:`~twolink_ctl.ArmParams`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from . import modelfile
from .dynamics import ARM_FIELDS, ArmParams
from .errors import ParameterError
from .law import Gains
from .trajectories import Sinusoid, is_trajectory, trajectory_from_dict
from .parameters import PARAMETERS
from .validation import bounded_number, finite_number, finite_vector, suggest

__all__ = ["Scenario", "SOLVER_METHODS", "DEFAULT_METHOD", "DEFAULT_RTOL",
           "DEFAULT_ATOL", "MATLAB_ODE23", "STATE_LIMIT", "MAX_SAMPLES",
           "MAX_STEPS", "TF_RANGE", "RTOL_RANGE", "ATOL_RANGE", "MIN_SAMPLE_PERIOD",
    "COMPUTE_DELAYS"]

#: Arm parameters the controller does not know unless it is told
#: (``model_payload``, ...): their values it believes without being told.
UNKNOWN_TO_THE_CONTROLLER = {"payload": 0.0, "viscous": (0.0, 0.0), "coulomb": (0.0, 0.0)}

#: Methods of :func:`scipy.integrate.solve_ivp` accepted as ``method``.
SOLVER_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

# The cheapest setting that keeps every sample of every law within 1e-9 rad
# of an independent flat model integrated by DOP853 at rtol = atol = 1e-13
# (worst 2.1e-10 rad, ~2,700 right-hand-side calls): the work-precision
# table of tests/benchmarks/run.py, on the Performance page.
DEFAULT_METHOD = "LSODA"
DEFAULT_RTOL = 1e-11
DEFAULT_ATOL = 1e-11

#: Bound on the magnitude of every initial state entry [rad, rad/s].
STATE_LIMIT = 1.0e3

#: Upper bound on ``samples``: each sample stores ~16 signals of 8 bytes, so
#: this caps a run's output near 130 MB.
MAX_SAMPLES = int(PARAMETERS["samples"].high)

#: Default budget of right-hand-side calls for one run: some 70 times what
#: Example 3.4-1's 10 s need at the default tolerances (about 2,700), enough
#: for a non-stiff run of some 10 minutes of simulated time.  A run that
#: uses it up stops, labelled, instead of running on: on a stiff problem,
#: whose calls cost some 270 us (measured: a 1e4-rad sinusoid at a 1 ms
#: period), after about a minute.
MAX_STEPS = 200_000

#: Accepted final times [s].
TF_RANGE = (PARAMETERS["tf"].low, PARAMETERS["tf"].high)

#: Accepted solver tolerances: below 1e-14 no double-precision solver can
#: meet them; above 0.1 nothing is computed.
RTOL_RANGE = (PARAMETERS["rtol"].low, PARAMETERS["rtol"].high)
ATOL_RANGE = (PARAMETERS["atol"].low, PARAMETERS["atol"].high)

#: The original MATLAB solution's ``ode23`` settings: ``RK23``, RelTol
#: 1e-3, AbsTol 1e-6 (MATLAB's defaults).
MATLAB_ODE23 = {"method": "RK23", "rtol": 1e-3, "atol": 1e-6}

#: Accepted torque limits [N m].
TAU_MAX_RANGE = (1e-6, 1e6)

#: Anti-windup modes for laws with integral action (``None``: none).
ANTI_WINDUP = ("clamp", "backcalc")

#: Default back-calculation gain [rad/(N m)]: with Ki = 500 and an inertia of
#: about 2 kg m^2, it bleeds a wound-up integral off in ~10 ms.
BACKCALC_GAIN = 0.1

#: Shortest sample period of a digital controller [s]: a million samples a second.
MIN_SAMPLE_PERIOD = PARAMETERS["sample_period"].low

#: Computation delays of a digital controller [samples].
COMPUTE_DELAYS = (0, 1)

#: Gains' accepted ranges, wide enough for any sensible loop and narrow
#: enough that every accepted value can be integrated.
GAIN_RANGES = {name: (PARAMETERS[name].low, PARAMETERS[name].high)
               for name in ("kp", "kv", "ki")}


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run needs.

    Parameters
    ----------
    arm : ArmParams
        The real arm (the plant).
    model : ArmParams or None
        The arm the controller believes it drives; ``None`` means the real
        arm's masses and lengths (exact model knowledge) but no payload and
        no friction, which the controller is not told of.
    trajectory : trajectory
        The reference: any object of the trajectory protocol
        (:mod:`twolink_ctl.trajectories`); one defined in the tool's
        workspace (``Circle``) is bound to the real arm's link lengths.
    kp, kv, ki : float
        Gains (see :class:`~twolink_ctl.Gains` for units);
        ``kp`` in [1e-6, 1e8], ``kv`` in [1e-6, 1e5], ``ki`` in [0, 1e10].
    x0 : tuple of 4 floats
        Initial state ``(q1, q2, dq1, dq2)`` [rad, rad, rad/s, rad/s], each
        of magnitude below :data:`STATE_LIMIT`.  An integral of the error
        always starts at zero.
    tf : float
        Final time [s], in :data:`TF_RANGE`.
    samples : int
        Number of output samples on ``linspace(0, tf, samples)``, from 2 to
        :data:`MAX_SAMPLES`.
    method : str
        :func:`scipy.integrate.solve_ivp` method, one of
        :data:`SOLVER_METHODS`.
    rtol, atol : float
        Solver tolerances, in :data:`RTOL_RANGE` and :data:`ATOL_RANGE`.
    max_steps : int
        Budget of right-hand-side calls (default :data:`MAX_STEPS`): a run
        that uses it up stops there, with what it computed, instead of
        running on for hours on a stiff or badly scaled problem.
    tau_max : tuple of 2 floats or None
        Each joint's torque limit [N m], > 0: an ``actuators`` saturation
        block then stands between controller and arm.  ``None``: no limit.
    anti_windup : {None, "clamp", "backcalc"}
        What the integrator of a law with integral action does while the
        torque is limited (needs `tau_max`; see
        :func:`~twolink_ctl.integrator_system`).
    backcalc_gain : float
        Back-calculation gain ``Kb`` [rad/(N m)], in [1e-6, 1e3]; 0.1 by
        default.
    sample_period : float or None
        ``None``: a continuous controller.  Otherwise the period T [s] of a
        digital one: the law is evaluated at t = kT on the state at kT and
        its torque held until the next instant (a zero-order hold); its
        integral and its own states advance by forward Euler.  Positive,
        at most `tf`.
    compute_delay : int
        With a sample period, 0 (the torque applies at once) or 1 (one
        period later, zero before the first result).
    law_params : dict
        Values of a law's own parameters (:attr:`~twolink_ctl.Law.params`),
        ``{name: number}``; those left out take the law's defaults.  They are
        checked against the law when it runs (a name it does not declare, a
        value out of its range), and written in ``[gains]``.

    Each number's name, model-file key, unit and range are declared once,
    in :data:`twolink_ctl.parameters.PARAMETERS`.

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
    trajectory: object = field(default_factory=Sinusoid)
    kp: float = 100.0
    kv: float = 20.0
    ki: float = 500.0
    x0: tuple = (0.1, 0.0, 0.0, 0.0)
    tf: float = 10.0
    samples: int = 1000
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    max_steps: int = MAX_STEPS
    tau_max: tuple | None = None
    anti_windup: str | None = None
    backcalc_gain: float = BACKCALC_GAIN
    sample_period: float | None = None
    compute_delay: int = 0
    law_params: dict = field(default_factory=dict, hash=False)

    def __post_init__(self):
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if not isinstance(self.arm, ArmParams):
            raise ParameterError(f"arm must be an ArmParams, got {self.arm!r}",
                                 field="arm", value=self.arm)
        if self.model is not None and not isinstance(self.model, ArmParams):
            raise ParameterError(f"model must be an ArmParams or None, got {self.model!r}",
                                 field="model", value=self.model)
        if not is_trajectory(self.trajectory):
            raise ParameterError(
                f"trajectory must follow the trajectory protocol (kind, desired, "
                f"cycle_time, horizon, description, to_dict), got {self.trajectory!r}",
                field="trajectory", value=self.trajectory)
        if hasattr(self.trajectory, "for_arm"):
            set_("trajectory", self.trajectory.for_arm(self.arm))
        for name in GAIN_RANGES:
            set_(name, PARAMETERS[name].check(getattr(self, name)))
        Gains(self.kp, self.kv, self.ki)  # the gains' own checks (kp, kv > 0)
        set_("x0", finite_vector("x0", self.x0, 4))
        for i, value in enumerate(self.x0):
            if abs(value) >= STATE_LIMIT:
                raise ParameterError(
                    f"x0[{i}] = {value!r} is beyond {STATE_LIMIT:g}",
                    field=f"x0[{i}]", value=value,
                    allowed=f"magnitude below {STATE_LIMIT:g} rad or rad/s")
        for name in ("tf", "samples"):
            set_(name, PARAMETERS[name].check(getattr(self, name)))
        if self.method not in SOLVER_METHODS:
            raise ParameterError(
                f"unknown solver method {self.method!r}{suggest(self.method, SOLVER_METHODS)}",
                field="method", value=self.method, allowed=", ".join(SOLVER_METHODS))
        for name in ("rtol", "atol", "max_steps"):
            set_(name, PARAMETERS[name].check(getattr(self, name)))
        if self.tau_max is not None:
            limits = finite_vector("tau_max", self.tau_max, 2)
            set_("tau_max", tuple(bounded_number(f"tau_max[{i}]", v, *TAU_MAX_RANGE, "N m")
                                  for i, v in enumerate(limits)))
        if self.anti_windup is not None:
            if self.anti_windup not in ANTI_WINDUP:
                raise ParameterError(
                    f"unknown anti-windup mode {self.anti_windup!r}"
                    f"{suggest(str(self.anti_windup), ANTI_WINDUP)}", field="anti_windup",
                    value=self.anti_windup, allowed=", ".join(ANTI_WINDUP))
            if self.tau_max is None:
                raise ParameterError("anti_windup needs a torque limit tau_max: without "
                                     "one nothing winds up", field="anti_windup",
                                     value=self.anti_windup)
        set_("backcalc_gain", PARAMETERS["backcalc_gain"].check(self.backcalc_gain))
        if self.sample_period is not None:
            set_("sample_period", PARAMETERS["sample_period"].check(self.sample_period,
                                                                    high=self.tf))
        set_("compute_delay", PARAMETERS["compute_delay"].check(self.compute_delay))
        if not hasattr(self.law_params, "items"):
            raise ParameterError(f"law_params must map parameter names to numbers, got "
                                 f"{type(self.law_params).__name__}", field="law_params",
                                 value=self.law_params)
        set_("law_params", {_law_param_name(name): finite_number(name, value)
                            for name, value in self.law_params.items()})

    # -- derived values ----------------------------------------------------

    @property
    def gains(self):
        """The gains as a :class:`~twolink_ctl.Gains`."""
        return Gains(self.kp, self.kv, self.ki)

    @property
    def controller_model(self):
        """The arm the controller uses: `model`, or else :meth:`nominal_arm`."""
        return self.nominal_arm() if self.model is None else self.model

    def nominal_arm(self):
        """The real arm as a controller knows it untold: no payload, no friction."""
        return dataclasses.replace(self.arm, **UNKNOWN_TO_THE_CONTROLLER)

    @property
    def solver(self):
        """``{"method": ..., "rtol": ..., "atol": ...}``."""
        return {"method": self.method, "rtol": self.rtol, "atol": self.atol}

    def changes(self, reference=None):
        """Every model-file key whose value differs from `reference`.

        `reference` defaults to ``Scenario()``, Example 3.4-1.  Returns
        ``{"gains.ki": 2000.0, "model.m2": 1.5, ...}`` in file order, for
        titles and tables that must say when a run is not Lewis's.

        Examples
        --------
        >>> Scenario(ki=2000.0).changes()
        {'gains.ki': 2000.0}
        >>> Scenario(model=ArmParams(m2=1.5)).changes()
        {'model.m2': 1.5}
        """
        reference = Scenario() if reference is None else reference
        mine, theirs = _flat(self.to_dict(complete=True)), _flat(reference.to_dict(complete=True))
        changed = {key: value for key, value in mine.items() if theirs.get(key) != value}
        if self.model is None:  # the controller knows the arm: one change, not two
            changed = {key: value for key, value in changed.items()
                       if not key.startswith("model.")}
        return changed

    # -- changing ----------------------------------------------------------

    def replace(self, law=None, **overrides):
        """Return a copy with some fields replaced (and checked).

        Keys are field names (``kp=``, ``ki=``, ``tf=``, ``x0=``,
        ``method=``, ``trajectory=``, ``arm=``, ...), or an arm parameter by
        name: ``m2=1.5`` changes the real arm, ``model_m2=1.5`` the arm the
        controller believes in (starting from the real one).  Given a `law`
        (a :class:`~twolink_ctl.Law`), its own parameters are keys too
        (``lam=3.0``), added to :attr:`law_params`.  An unknown key raises
        :class:`~twolink_ctl.ParameterError` with a suggestion.

        Examples
        --------
        >>> Scenario().replace(m2=2.0).arm.m2
        2.0
        >>> Scenario().replace(model_m2=2.0).controller_model.m2
        2.0
        """
        names = [f.name for f in dataclasses.fields(self)]
        model_names = [f"model_{name}" for name in ARM_FIELDS]
        own = [] if law is None else list(law.params)
        allowed = names + list(ARM_FIELDS) + model_names + own
        if own and any(key in own for key in overrides):
            values = {key: overrides.pop(key) for key in own if key in overrides}
            law.param_values(values)  # the law's own checks: its ranges
            overrides["law_params"] = {**overrides.get("law_params", self.law_params),
                                       **values}
        for key in overrides:
            if key not in allowed:
                raise ParameterError(
                    f"unknown scenario field {key!r}{suggest(key, allowed)}",
                    field=key, value=overrides[key], allowed=", ".join(allowed))
        fields = {key: value for key, value in overrides.items() if key in names}
        arm = {key: value for key, value in overrides.items() if key in ARM_FIELDS}
        model = {key[len("model_"):]: value for key, value in overrides.items()
                 if key in model_names}
        if arm:
            fields["arm"] = dataclasses.replace(fields.get("arm", self.arm), **arm)
        if model:
            base = fields.get("model", self.model)
            base = fields.get("arm", self.arm) if base is None else base
            fields["model"] = dataclasses.replace(base, **model)
        return dataclasses.replace(self, **fields)

    # -- files -------------------------------------------------------------

    def to_dict(self, complete=False):
        """The scenario as nested plain data, in the model-file layout.

        ``[model]`` is left out when the controller knows the real arm,
        unless `complete`.  ``max_steps`` is written only when it is not
        the default.
        """
        data = {"arm": self.arm.to_dict()}
        if self.model is not None or complete:
            data["model"] = self.controller_model.to_dict()
        data["trajectory"] = self.trajectory.to_dict()
        data["gains"] = {"kp": self.kp, "kv": self.kv, "ki": self.ki, **self.law_params}
        data["initial_state"] = {"q": list(self.x0[:2]), "dq": list(self.x0[2:])}
        data["simulation"] = {"tf": self.tf, "samples": self.samples,
                              "method": self.method, "rtol": self.rtol,
                              "atol": self.atol}
        if self.max_steps != MAX_STEPS or complete:
            data["simulation"]["max_steps"] = self.max_steps
        actuators = {}
        if self.tau_max is not None:
            actuators["tau_max"] = list(self.tau_max)
        if self.anti_windup is not None:
            actuators["anti_windup"] = self.anti_windup
        if self.backcalc_gain != BACKCALC_GAIN or self.anti_windup == "backcalc":
            actuators["backcalc_gain"] = self.backcalc_gain
        if actuators:
            data["actuators"] = actuators
        if self.sample_period is not None:
            data["controller"] = {"sample_period": self.sample_period,
                                  "compute_delay": self.compute_delay}
        return data

    def with_model_error(self, fraction):
        """A copy whose controller believes every mass and length ``1 + fraction`` times.

        ``fraction = 0.2`` makes ``m1, m2, a1, a2`` and the payload the
        controller believes 20 % larger than the real arm's (``-0.2``: 20 %
        smaller), for quick robustness studies.

        Examples
        --------
        >>> Scenario().with_model_error(0.2).controller_model.m2
        1.2
        """
        fraction = bounded_number("model_error", fraction, -0.9, 10.0)
        base = self.controller_model
        scale = 1.0 + fraction
        return self.replace(model=dataclasses.replace(
            base, m1=base.m1 * scale, m2=base.m2 * scale, a1=base.a1 * scale,
            a2=base.a2 * scale, payload=base.payload * scale))

    def to_toml(self):
        """The scenario as the text of a model file."""
        return modelfile.to_toml(self.to_dict())

    @classmethod
    def from_dict(cls, data, source=None, text=None):
        """Build a scenario from nested data in the model-file layout.

        Sections ``[arm]`` and ``[model]`` may be partial: the keys given
        override Example 3.4-1's arm (for ``[arm]``) or the real arm (for
        ``[model]``, whose payload and friction are zero unless given);
        ``[model]`` may be left out (exact knowledge of the arm).  The
        other sections are required with all their keys
        (``trajectory.kind`` defaults to ``"sinusoid"``,
        ``simulation.max_steps`` to :data:`MAX_STEPS`).  Unknown sections or
        keys are errors.  `source` (a file name) and `text` (its contents,
        to find line numbers) only improve the error messages.
        """
        where = modelfile.Locator(source, text)
        modelfile.check_layout(data, where)
        try:
            arm = where.build(_partial_arm(ArmParams()), data["arm"], "arm")
            nominal = dataclasses.replace(arm, **UNKNOWN_TO_THE_CONTROLLER)
            model = (where.build(_partial_arm(nominal), data["model"], "model")
                     if "model" in data else None)
            trajectory = where.build(lambda **table: trajectory_from_dict(table),
                                     data["trajectory"], "trajectory")
            gains, simulation = data["gains"], data["simulation"]
            law_params = {key: value for key, value in gains.items()
                          if key not in ("kp", "kv", "ki")}
            return cls(arm=arm, model=model, trajectory=trajectory,
                       kp=gains["kp"], kv=gains["kv"], ki=gains["ki"], law_params=law_params,
                       x0=modelfile.initial_state(data["initial_state"]),
                       **simulation, **data.get("actuators", {}), **data.get("controller", {}))
        except ParameterError as err:
            raise where.locate(err) from None

    @classmethod
    def from_toml(cls, path):
        """Read a scenario from a TOML model file.

        Raises :class:`~twolink_ctl.ParameterError` naming the file (and the
        key and line) for a missing file, bad TOML, a missing or unknown key,
        a wrong type, a non-physical value, or a file beyond the reader's
        limits (:mod:`twolink_ctl.modelfile`).
        """
        data, text = modelfile.read_toml(path)
        return cls.from_dict(data, source=str(path), text=text)

    @classmethod
    def from_file(cls, path):
        """Read a scenario from a ``.toml`` model file or a ``run.json`` record.

        A JSON file may hold the scenario itself or, as ``run.json`` does,
        under the key ``"scenario"``.
        """
        data, text = modelfile.read_file(path)
        return cls.from_dict(data, source=str(path), text=text)


def _law_param_name(name):
    if not isinstance(name, str) or not name.isidentifier() or name in GAIN_RANGES:
        raise ParameterError(f"a law parameter's name is an identifier other than kp, kv "
                             f"and ki, got {name!r}", field="law_params", value=name)
    return name


def _partial_arm(base):
    """``build(**table)``: `base` with the keys of a partial section replaced."""
    def build(**table):
        return dataclasses.replace(base, **table)
    return build


def _flat(data, prefix=""):
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat |= _flat(value, f"{prefix}{key}.")
        else:
            flat[prefix + key] = value
    return flat


#: Kept for code that reads the layout from here; see :data:`modelfile.SCHEMA`.
_SCHEMA = modelfile.SCHEMA
