r"""Linearised analysis of the closed loop: poles, loop margins, the Ki limit.

Everything here is computed by :func:`control.linearize` of the blocks
that :func:`twolink_ctl.simulate` integrates, wired as in
:func:`twolink_ctl.closed_loop` (closed, or broken at the joint torques),
for any law, built in or registered; no hand-linearised model is used.
One :class:`Linearizer` per law builds those diagrams once and linearises
them at every point and gain through python-control's ``params``.
Hand-derived results are what the tests check these numbers against.

One room per job:

=================  ==========================================================
module             job
=================  ==========================================================
``points``         operating points: along the reference, at rest
``linearize``      the diagram (closed, broken at the torques) linearised
                   at any point and gains: :class:`Linearizer`
``poles``          frozen-time and rest poles, the rest point as
                   ``M d'' + D d' + K d = 0``
``margins``        gain, phase and disk margins at the plant input
``ki_limit``       the Ki limit by Routh-Hurwitz, on the linearisation, by
                   simulation, for the law analysed
``result``         :class:`LawAnalysis`, :func:`analyze`,
                   :func:`with_simulation_checks`, the JSON report
=================  ==========================================================

The text of the reports (terminal and Markdown) is in
:mod:`twolink_ctl.report`.

Three kinds of result
---------------------
**Frozen-time closed-loop poles.**  At times ``t_k`` over the reference's
horizon (one cycle, or the move; default 50), the closed loop is
linearised at the desired state (``q = q_d(t_k)``, ``dq = dq_d(t_k)``,
``eps = 0``) with the reference as an input held at its value at ``t_k``.
The poles are those of the tracking-error dynamics, not of the signal
generator.  The same is done *at rest*: the reference held at a fixed
configuration, the arm where the law holds it.

**Loop margins at the plant input.**  The loop is broken at the joint
torques, and for each joint the gain margin, phase margin and crossover
frequencies are computed with :func:`control.stability_margins` with the
other joint's loop closed (loop-at-a-time), plus the MIMO disk margin.

**The stability condition on Ki, three ways** (laws with integral action):
Routh-Hurwitz on the law's per-joint cubic where it has one (``pid``:
``s^3 + Kv s^2 + Kp s + Ki``, so ``Ki < Kp Kv``); the Ki where the
linearised diagram's worst real part crosses zero; simulations of the
nonlinear diagram just below and just above the limit.

What frozen-time analysis proves, and what it does not
------------------------------------------------------
At rest the linearisation is a genuine linear model of small motions, and
Lyapunov's indirect method applies: all poles in the open left half-plane
means the rest point is locally exponentially stable; a pole in the right
half-plane means it is unstable.  Along a moving reference the linearised
error dynamics are *time-varying*, ``de/dt = A(t) e``.  Freezing ``t`` and
asking whether each ``A(t_k)`` is Hurwitz is a heuristic: a time-varying
system can be unstable although every frozen ``A(t)`` is stable (and the
reverse), and samples at 50 instants say nothing about the instants in
between.  It is a sound test only when ``A(t)`` changes slowly compared
with the decay rates (or, as for exact computed torque, does not change at
all).  Frozen-time poles are evidence, not proof; the simulation is the
check.
"""

from __future__ import annotations

from ..report.text import format_number, format_poles
from .ki_limit import (KiSweep, SimulationCheck, ki_limit_linearized, ki_limit_routh_hurwitz,
                       ki_sweep, routh_hurwitz_limit, simulation_check)
from .linearize import (FINITE_DIFFERENCE_STEP, Linearizer, joint_loop, linearize_closed_loop,
                        linearize_loop_at_torque, open_loop_at_torque, rest_point)
from .points import (DEFAULT_TIMES, REST_CONFIGURATION, HeldReference, LinearizationPoint,
                     frozen_times, resolve_times, trajectory_point)
from .margins import (FIGURES, JointMargins, LoopMargins, MarginRange, disk_margin,
                      gain_margin_kind, json_number, loop_margins, margins_along_trajectory)
from .poles import (PoleAnalysis, RestDynamics, damping_ratios, frozen_time_analysis,
                    rest_analysis, rest_dynamics)
from .result import LawAnalysis, analyze, with_simulation_checks
from .sampling import (SampledLinearizer, linearize_sampled, sample_period_limits,
                       t_max_closed_form, t_max_linearized, t_max_simulated)

__all__ = [
    "DEFAULT_TIMES", "REST_CONFIGURATION", "FINITE_DIFFERENCE_STEP",
    "LinearizationPoint", "HeldReference", "Linearizer", "rest_point", "trajectory_point",
    "frozen_times", "resolve_times", "linearize_closed_loop", "open_loop_at_torque",
    "linearize_loop_at_torque", "joint_loop", "damping_ratios",
    "PoleAnalysis", "frozen_time_analysis", "rest_analysis", "RestDynamics", "rest_dynamics",
    "JointMargins", "LoopMargins", "MarginRange", "FIGURES", "gain_margin_kind",
    "loop_margins", "margins_along_trajectory", "disk_margin",
    "ki_limit_routh_hurwitz", "routh_hurwitz_limit", "ki_limit_linearized", "KiSweep",
    "ki_sweep", "SimulationCheck", "simulation_check",
    "LawAnalysis", "analyze", "with_simulation_checks", "json_number",
    "SampledLinearizer", "linearize_sampled", "sample_period_limits", "t_max_closed_form",
    "t_max_linearized", "t_max_simulated",
    # Kept here while callers move to twolink_ctl.report:
    "format_number", "format_poles",
]

