r"""The linearisation of one law's block diagram, at any point and any gains.

Everything is :func:`control.linearize` of the diagram that
:func:`twolink_ctl.simulate` integrates -- its blocks, wired by name --
closed, or broken at the joint torques (:func:`open_loop_at_torque`).  A
:class:`Linearizer` builds those diagrams once per law and scenario, each
evaluated by its compiled evaluation, and linearises them at any point
(:mod:`twolink_ctl.analysis.points`) and any gains through python-control's
``params``: a sweep over Ki reuses one diagram.
"""

from __future__ import annotations

import warnings

import control as ct
import numpy as np

from ..compiled import compile_system
from ..diagram import blocks, closed_loop, scenario_params, unread_outputs
from ..errors import ParameterError
from ..laws import get_law
from ..scenario import Scenario
from ..simulation import law_signals, placed_law_state
from ..signals import JOINTS, indexed
from ..validation import finite_vector, positive_number
from .points import REST_CONFIGURATION, HeldReference, LinearizationPoint, angles_text

__all__ = ["FINITE_DIFFERENCE_STEP", "rest_point", "Linearizer", "as_linearizer",
           "linearize_closed_loop",
           "open_loop_at_torque", "linearize_loop_at_torque", "joint_loop",
           "joint_loop_matrices"]

#: Step of the central differences [rad, rad/s, rad s, N m]: the truncation
#: error of a central difference is O(h^2), its rounding error
#: O(1e-16 |f| / h); 1e-5 balances the two for signals of order 1-100.
#: Measured at rest against the analytic characteristic polynomials, the
#: coefficients agree to 4e-12 relative (forward differences at
#: control.linearize's default 1e-6 give 5e-11 and, away from rest, an
#: O(h) truncation error).
FINITE_DIFFERENCE_STEP = 1e-5

# A rest point is an equilibrium when the state derivative there is below
# this [rad/s, rad/s^2]: round-off of the arm's equations at rest.  One
# found by root finding may miss by its own tolerance, at most this:
_EQUILIBRIUM_TOLERANCE = 1e-10
_FOUND_TOLERANCE = 1e-8


def rest_point(q=REST_CONFIGURATION, law=None, scenario=None):
    """The arm at rest at configuration `q` [rad], with a constant reference.

    Without `law` this is the point ``q_d = q``, zero velocity, ``eps = 0``.
    With a `law`, it is where that law holds the arm with the reference at
    `q` (:meth:`Linearizer.rest_point`).

    Examples
    --------
    >>> rest_point((0.5, 0.0)).label
    'rest at q = (0.5, 0) rad'
    """
    point = LinearizationPoint(q=finite_vector("at", q, JOINTS))
    if law is None:
        return point
    return Linearizer(law, scenario).rest_point(point.q)


# -- the diagram broken at the torques ------------------------------------------

def open_loop_at_torque(law, scenario=None, reference="input"):
    r"""The diagram of `law` broken at the joint torques.

    The same blocks as :func:`~twolink_ctl.closed_loop` (from
    :func:`~twolink_ctl.diagram.blocks`), wired by name except for the one
    wire ``controller.tau -> arm.tau``, which is cut::

        q_d, dq_d, (ddq_d)      +------------+  tau_cmd
        ----------------------->| controller |---------->   (output)
                  +------------>|  (+ errors,|
                  |   q, dq     | integrator)|
                  |             +------------+
                  |   +-----+
                  +---| arm |<--------------------------   tau (input)
                      +-----+

    Inputs
    ------
    q_d[0..1], dq_d[0..1] (, ddq_d[0..1]) : the reference, with
        ``reference="input"``; with ``"trajectory"`` the trajectory block
        gives it (parameter ``trajectory``)
    tau[0], tau[1] : torque applied to the arm [N m]

    Outputs
    -------
    tau_cmd[0], tau_cmd[1] : torque the controller commands [N m]

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
        Its values are the diagram's ``params``
        (:func:`~twolink_ctl.diagram.scenario_params`).
    reference : {"input", "trajectory"}
        As for :func:`~twolink_ctl.closed_loop`.

    Closing ``tau = tau_cmd`` gives back the closed loop.
    """
    law = get_law(law)
    scenario = Scenario() if scenario is None else scenario
    parts = blocks(law, scenario, reference=reference)
    providers = {}
    for part in parts:
        for name in part.output_labels:
            providers.setdefault(name, []).append(part.name)
    connections, external = [], {}
    for part in parts:
        for name in part.input_labels:
            cut = part.name == "arm" and name in indexed("tau")
            if name in providers and not cut:
                (source,) = providers[name]
                connections.append([f"{part.name}.{name}", f"{source}.{name}"])
            else:
                external.setdefault(name, []).append(f"{part.name}.{name}")
    names = list(external)
    outlist = [f"controller.{n}" for n in indexed("tau")]
    return ct.interconnect(
        parts, connections=connections, inplist=[external[n] for n in names],
        inputs=names, outlist=outlist, outputs=indexed("tau_cmd"),
        name=f"open_loop_at_torque[{law.name}]", params=scenario_params(scenario),
        ignore_outputs=unread_outputs(parts, outlist))


# -- linearisation --------------------------------------------------------------

def _central_differences(system, x0, u0, step, params):
    """``(A, B, C, D)`` of `system` at ``(x0, u0)`` by :func:`control.linearize`, central.

    The average of a forward (``eps = +h``) and a backward (``eps = -h``)
    difference is the central difference, accurate to O(h^2).
    """
    ahead = ct.linearize(system, x0, u0, params=params, eps=step)
    behind = ct.linearize(system, x0, u0, params=params, eps=-step)
    return tuple((getattr(ahead, m) + getattr(behind, m)) / 2 for m in "ABCD")


class _Layout:
    """Where each signal of an operating point sits in one system's vectors.

    A law's own states (and those of the blocks it brings) are set where
    the law's ``initial`` puts them for the point's signals: the state a
    run started at that point would have.
    """

    def __init__(self, system, own_state=None):
        states, inputs = list(system.state_labels), list(system.input_labels)

        def where(labels, base):
            names = indexed(base)
            return [labels.index(n) for n in names] if names[0] in labels else None

        self.nstates, self.ninputs = system.nstates, system.ninputs
        self.q, self.dq = where(states, "arm_q"), where(states, "arm_dq")
        self.eps = where(states, "integrator_eps")
        self.reference = [(where(inputs, name), name) for name in ("q_d", "dq_d", "ddq_d")]
        self.tau = where(inputs, "tau")
        self.states, self.own_state = states, own_state

    def vectors(self, point):
        x0, u0 = np.zeros(self.nstates), np.zeros(self.ninputs)
        x0[self.q], x0[self.dq] = point.q, point.dq
        if self.eps is not None:
            x0[self.eps] = point.eps
        for rows, values in ([] if self.own_state is None
                             else self.own_state(point, self.states)):
            x0[rows] = values
        for where, name in self.reference:
            if where is not None:
                u0[where] = getattr(point, name)
        return x0, u0

    def point(self, x, template):
        """`template` with the arm's state (and the integral) read from `x`."""
        eps = template.eps if self.eps is None else x[self.eps]
        return LinearizationPoint(q=x[self.q], dq=x[self.dq], ddq_d=template.ddq_d,
                                  t=template.t, q_d=template.q_d, dq_d=template.dq_d,
                                  eps=eps)


class _Evaluated:
    """One diagram, and the ``nlsys`` of its compiled evaluation that is linearised.

    :func:`twolink_ctl.compiled.compile_system` evaluates the diagram's
    equations as python-control does, at a fraction of the cost.
    """

    def __init__(self, diagram, own_state=None):
        self.diagram = diagram
        self.layout = _Layout(diagram, own_state)
        self.compiled = compile_system(diagram)
        self.system = self.compiled.nlsys()


def _arm_state_loop(law, scenario):
    """The closed loop, reference from its trajectory block, with the states as outputs.

    The same blocks and wires as :func:`~twolink_ctl.closed_loop`; only its
    outputs differ, so that a linearisation for the poles (which need
    ``A`` alone) does not evaluate the controller once more per difference.
    """
    law = get_law(law)
    outputs = indexed("q") + indexed("dq") + (indexed("eps") if law.integral_action else [])
    parts = blocks(law, scenario, reference="trajectory")
    return ct.interconnect(parts, outlist=outputs, outputs=outputs,
                           name=f"closed_loop[{law.name}]$states",
                           params=scenario_params(scenario),
                           ignore_outputs=unread_outputs(parts, outputs))


class Linearizer:
    """One law's diagrams, linearised at many points and gains.

    Each diagram is built (and compiled) once, on first use: the closed
    loop and the loop broken at the torques, each with its trajectory block
    fed the point's reference, held (:class:`HeldReference`), and the closed
    loop with the reference as input for :meth:`closed_loop_at`.  Every
    linearisation passes the scenario's values, updated by the call's, as
    python-control's ``params``.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
        Lewis Example 3.4-1 by default.
    step : float
        Central-difference step (:data:`FINITE_DIFFERENCE_STEP`).

    Examples
    --------
    >>> lin = Linearizer("pid")
    >>> point = lin.rest_point((0.0, 0.0))
    >>> [float(np.round(np.poly(lin.state_matrix(point, ki=k))[-1], 3)) for k in (500.0, 1000.0)]
    [250000.0, 1000000.0]
    """

    def __init__(self, law, scenario=None, step=FINITE_DIFFERENCE_STEP):
        self.law = get_law(law)
        self.scenario = Scenario() if scenario is None else scenario
        self.step = positive_number("step", step)
        self.params = scenario_params(self.scenario)
        self._evaluated = {}

    _BUILDERS = {"closed": _arm_state_loop,
                 "open": lambda law, s: open_loop_at_torque(law, s, reference="trajectory"),
                 "closed with reference input":
                     lambda law, s: closed_loop(law, s, reference="input")}

    def _diagram(self, kind):
        if kind not in self._evaluated:
            self._evaluated[kind] = _Evaluated(self._BUILDERS[kind](self.law, self.scenario),
                                               self.own_state)
        return self._evaluated[kind]

    def own_state(self, point, labels):
        """``[(rows, values)]``: the law's own states (and its blocks') at `point`
        among `labels`, where the law's ``initial`` puts them for the point's signals."""
        signals = law_signals(point.q, point.dq, point.q_d, point.dq_d, point.ddq_d, point.eps)
        return placed_law_state(self.law, self.scenario, signals, labels)

    @property
    def closed_loop(self):
        """The closed loop with the reference as input (built once)."""
        return self._diagram("closed with reference input").diagram

    @property
    def open_loop(self):
        """The diagram broken at the joint torques, its trajectory block held (built once)."""
        return self._diagram("open").diagram

    @property
    def state_labels(self):
        """The states of every linearisation: ``arm_q[0]``, ... (``integrator_eps[j]``,
        a law's own ``controller_NAME[i]``)."""
        return list(self._diagram("closed").diagram.state_labels)

    def _params(self, point, overrides):
        return {**self.params, "trajectory": HeldReference.of(point), **overrides}

    def closed_loop_at(self, point, **params):
        """The closed loop linearised at `point`, with `params` overriding the scenario's.

        Returns
        -------
        control.StateSpace
            States ``arm_q[0..1]``, ``arm_dq[0..1]`` (and
            ``integrator_eps[0..1]``), inputs ``q_d``, ``dq_d`` (``ddq_d``),
            outputs as :func:`~twolink_ctl.closed_loop` with
            ``reference="input"``.
        """
        evaluated = self._diagram("closed with reference input")
        system = evaluated.diagram
        x0, u0 = evaluated.layout.vectors(point)
        A, B, C, D = _central_differences(evaluated.system, x0, u0, self.step,
                                          {**self.params, **params})
        return ct.ss(A, B, C, D, inputs=system.input_labels, outputs=system.output_labels,
                     states=system.state_labels, name=f"{system.name}$linearized")

    def state_matrix(self, point, **params):
        """The closed loop's state matrix ``A`` at `point` [1/s, 1/s^2].

        States as :meth:`closed_loop_at`'s; the reference held at the point's.
        """
        evaluated = self._diagram("closed")
        x0, u0 = evaluated.layout.vectors(point)
        return _central_differences(evaluated.system, x0, u0, self.step,
                                    self._params(point, params))[0]

    def loop_at(self, point, **params):
        """The 2x2 loop transfer function at the plant input, at `point`.

        Linearises :func:`open_loop_at_torque` (its reference held at the
        point's) with the arm's torque input held at the torque the
        controller commands at `point` (so that closing the linear loop gives
        the closed-loop linearisation) and returns ``L = -d tau_cmd / d tau``:
        python-control's margins assume negative feedback, ``u = -L u``.

        Returns
        -------
        control.StateSpace
            Inputs ``tau[0], tau[1]``, outputs ``tau_cmd[0], tau_cmd[1]``.
        """
        evaluated = self._diagram("open")
        params = self._params(point, params)
        layout = evaluated.layout
        x0, u0 = layout.vectors(point)
        # The torque the controller commands at the point: feed back its output.
        u0[layout.tau] = evaluated.compiled.output(0.0, x0, u0, params)
        A, B, C, D = _central_differences(evaluated.system, x0, u0, self.step, params)
        torque = layout.tau
        return ct.ss(A, -B[:, torque], C, -D[:, torque], inputs=indexed("tau"),
                     outputs=indexed("tau_cmd"), states=evaluated.diagram.state_labels,
                     name=f"L[{self.law.name}]")

    def rest_point(self, q=REST_CONFIGURATION, **params):
        """Where the law holds the arm still with the reference held at `q` [rad].

        The closed loop's equilibrium with ``q_d = q``, ``dq_d = ddq_d = 0``:
        ``dq = 0`` and the arm's angles and the integral such that nothing
        moves, found from ``q``, ``eps = 0`` by
        :func:`control.find_operating_point` (it is that point itself for
        a law that compensates gravity exactly).  Where no equilibrium is
        found the point ``q``, ``eps = 0`` is returned, with a warning that
        it is not one.

        Returns
        -------
        LinearizationPoint
        """
        guess = LinearizationPoint(q=finite_vector("at", q, JOINTS))
        evaluated = self._diagram("closed")
        params_given, params = params, self._params(guess, params)
        x0, u0 = evaluated.layout.vectors(guess)
        if _at_rest(evaluated.compiled, x0, u0, params):
            return guess
        with np.errstate(all="ignore"):
            found = ct.find_operating_point(evaluated.system, x0, u0, params=params,
                                            root_kwargs={"tol": 1e-14},
                                            return_result=True)
        x = np.asarray(found.states, dtype=float)
        # The residual decides: the root finder may call a root at round-off
        # level "not making good progress".
        if _at_rest(evaluated.compiled, x, u0, params, scale=_FOUND_TOLERANCE):
            return evaluated.layout.point(x, guess)
        given = "".join(f", {name} = {value:g}" for name, value in params_given.items())
        warnings.warn(f"law {self.law.name}{given}: no rest point found with the reference "
                      f"at q_d = {angles_text(guess.q)}; linearised there, which is not an "
                      "equilibrium", RuntimeWarning, stacklevel=2)
        return guess


def as_linearizer(law, scenario=None):
    """`law` as a :class:`Linearizer` of `scenario`: a Linearizer given is used as it is.

    The analysis functions take a law or a Linearizer (to reuse its
    diagrams); a Linearizer carries its own scenario, so another one given
    beside it is an error rather than silently ignored.
    """
    if isinstance(law, Linearizer):
        if scenario is not None and scenario != law.scenario:
            raise ParameterError("a Linearizer analyses its own scenario: build one for "
                                 "this scenario, or pass the law instead",
                                 field="scenario", value=scenario)
        return law
    return Linearizer(law, scenario)


def _at_rest(system, x, u, params, scale=_EQUILIBRIUM_TOLERANCE):
    """True if nothing moves at state `x` under the constant input `u`."""
    rate = np.asarray(system.dynamics(0.0, x, u, params), dtype=float)
    return bool(np.all(np.isfinite(rate)) and np.max(np.abs(rate), initial=0.0) <= scale)


def linearize_closed_loop(law, scenario=None, point=None, step=FINITE_DIFFERENCE_STEP):
    """The closed loop of `law` linearised at `point`, reference as input.

    Parameters
    ----------
    law : str, int or Law
    scenario : Scenario, optional
        Lewis Example 3.4-1 by default.
    point : LinearizationPoint, optional
        Defaults to the law's rest point at ``q_d = (0, 0)``
        (:meth:`Linearizer.rest_point`).
    step : float
        Central-difference step.

    Returns
    -------
    control.StateSpace
        See :meth:`Linearizer.closed_loop_at`.

    Examples
    --------
    >>> import numpy as np
    >>> A = linearize_closed_loop("ct").A
    >>> np.round(np.poly(A), 6).tolist()     # (s^2 + 20 s + 100)^2
    [1.0, 40.0, 600.0, 4000.0, 10000.0]
    """
    linearizer = Linearizer(law, scenario, step)
    point = linearizer.rest_point() if point is None else point
    return linearizer.closed_loop_at(point)


def linearize_loop_at_torque(law, scenario=None, point=None, step=FINITE_DIFFERENCE_STEP):
    """The 2x2 loop transfer function at the plant input (see :meth:`Linearizer.loop_at`).

    `point` defaults to the law's rest point at ``q_d = (0, 0)``.
    """
    linearizer = Linearizer(law, scenario, step)
    point = linearizer.rest_point() if point is None else point
    return linearizer.loop_at(point)


def joint_loop_matrices(loop, joint):
    """``(a, b, c, d)`` of :func:`joint_loop`: ``b`` a column, ``c`` a row, ``d`` a number."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in (loop.A, loop.B, loop.C, loop.D))
    i, j = joint, 1 - joint
    # u_j = -(C_j x + D_ji u_i) / (1 + D_jj)
    closing = 1.0 / (1.0 + D[j, j])
    gain_x, gain_u = -closing * C[j], -closing * D[j, i]
    a = A + np.outer(B[:, j], gain_x)
    b = B[:, i] + B[:, j] * gain_u
    c = C[i] + D[i, j] * gain_x
    d = D[i, i] + D[i, j] * gain_u
    return a, b, c, float(d)


def joint_loop(loop, joint):
    """Loop-at-a-time: joint `joint`'s loop with the other joint's loop closed.

    For the 2x2 loop ``L`` this is ``L_ii - L_ij (1 + L_jj)^-1 L_ji``: the
    other channel closed by ``u_j = -y_j``, in state space.

    Examples
    --------
    >>> import control as ct
    >>> L = ct.ss([[-1.0, 0], [0, -2.0]], [[1.0, 0], [0, 1.0]], [[1.0, 0], [1.0, 1.0]], 0)
    >>> round(float(ct.dcgain(joint_loop(L, 1))), 12)   # 1/(s+2): joint 1 does not reach it
    0.5
    >>> round(float(ct.dcgain(joint_loop(L, 0))), 12)   # 1/(s+1): nor joint 2 this one
    1.0
    """
    a, b, c, d = joint_loop_matrices(loop, joint)
    return ct.ss(a, b.reshape(-1, 1), c.reshape(1, -1), [[d]],
                 states=loop.state_labels, name=f"{loop.name}[{joint}]")
