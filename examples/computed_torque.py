"""Lesson 1: exact computed torque makes the tracking error a linear ODE.

Problem 1 of the original MATLAB solution (Lewis, Abdallah & Dawson,
Example 3.4-1): the law

    tau = M(q) (ddq_d + Kv de + Kp e) + V(q, dq) + G(q)

cancels the arm's own dynamics ``M(q) ddq + V + G = tau`` exactly, so each
joint's error ``e = q_d - q`` obeys

    e'' + Kv e' + Kp e = 0.

With Kv^2 = 4 Kp (Lewis's Kp = 100, Kv = 20) both roots of
``s^2 + Kv s + Kp`` sit at s = -Kv/2: critically damped, and the solution is
known in closed form,

    e(t) = (e0 + (de0 + Kv/2 e0) t) exp(-Kv t / 2).

This script simulates the nonlinear arm, draws the original's seven
figures, and compares the simulated error with that formula.

Run:  python examples/computed_torque.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc

args = _common.arguments(__doc__, "computed_torque")
record = _common.record

# 1. Simulate law 1 on Lewis's scenario: the arm starts at q = (0.1, 0) rad,
#    off the reference q_d(0) = (0, 0.1) rad, so there is an error to remove.
result = tc.simulate("ct", tf=args.tf)
kp, kv = result.scenario.kp, result.scenario.kv
print(f"law ct: {result.law.formula}")
print(f"gains: Kp = {kp:g} 1/s^2, Kv = {kv:g} 1/s")

# 2. The error equation's roots.  Kv^2 = 4 Kp is the critically damped case:
#    the fastest decay without overshoot, a double root at s = -Kv/2.
roots = np.roots([1.0, kv, kp])
print(f"roots of s^2 + Kv s + Kp: {', '.join(f'{r.real:.6g}' for r in roots)} 1/s")
if not np.isclose(kv**2, 4 * kp):
    raise SystemExit("this lesson's closed form needs Kv^2 = 4 Kp (critical damping)")
rate = kv / 2.0

# 3. The closed form, from the initial error and its rate (both per joint).
#    de0 is not zero: the reference starts moving at dq_d(0) = (0.1 pi, 0).
e0, de0 = result.e[:, :1], result.de[:, :1]
t = result.t
closed_form = (e0 + (de0 + rate * e0) * t) * np.exp(-rate * t)
deviation = np.abs(result.e - closed_form)
last_half = t >= args.tf / 2
print(f"initial error: e(0) = {e0.ravel().tolist()} rad, "
      f"de(0) = [{de0[0, 0]:.6f}, {de0[1, 0]:.6f}] rad/s")
print(f"max |e - closed form| over {t.size} samples: "
      f"{record(args, 'deviation', deviation.max(), '.1e')} rad")
print(f"solver: {result.scenario.method}, rtol = {result.scenario.rtol:g}, "
      f"{result.nfev} right-hand side evaluations")

# 4. The error itself, late in the run.  The closed form keeps falling; what
#    the simulation shows instead is the solver's rounding floor, which a
#    tighter tolerance lowers.
floor = np.abs(result.e[:, last_half]).max()
late = 10.0 ** np.ceil(np.log10(np.abs(closed_form[:, last_half]).max()))  # a power of ten above
print(f"over the last half (t >= {args.tf / 2:g} s): the closed form is below "
      f"{record(args, 'late_closed_form', late, '.0e')} rad,")
print(f"   the simulated error reaches {record(args, 'floor', floor, '.1e')} rad: "
      "the solver's floor, not the law")
print(f"   the closed form at t = {args.tf:g} s: "
      f"{record(args, 'final_closed_form', np.abs(closed_form[:, -1]).max(), '.1e')} rad")
tolerance = 1e-12
tight = tc.simulate("ct", tf=args.tf, rtol=tolerance, atol=tolerance)
tight_floor = np.abs(tight.e[:, last_half]).max()
print(f"   with rtol = atol = {record(args, 'tight_tolerance', tolerance, 'g')} the floor drops to "
      f"{record(args, 'tight_floor', tight_floor, '.1e')} rad")

# 5. The same run with the original's ode23 settings (RK23, rtol 1e-3): its
#    integration error is larger than the error it is meant to show, once
#    the transient has decayed.
loose = tc.simulate("ct", tf=args.tf, **tc.MATLAB_ODE23)
loose_deviation = np.abs(loose.e - closed_form).max()
print(f"with the original's ode23 settings: max |e - closed form| = "
      f"{record(args, 'ode23_deviation', loose_deviation, '.1e')} rad")
above = np.abs(closed_form).max(axis=0) >= loose_deviation
dominates = t[min(np.flatnonzero(above)[-1] + 1, t.size - 1)] if above.any() else 0.0
print(f"   larger than the true error |e| from t = "
      f"{record(args, 'ode23_dominates', dominates, '.2g')} s on")

# 6. Figures: the original's seven (and a summary page), then the comparison.
_common.save_run_figures(result, args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (top, bottom) = plt.subplots(2, 1, figsize=(9.5, 6.4), sharex=True,
                                  layout="constrained")
for joint, (color, marker) in enumerate((("#1f5fa8", "o"), ("#c0392b", "s"))):
    n = joint + 1
    top.semilogy(t, np.abs(result.e[joint]), color=color, marker=marker,
                 markevery=(joint * 40, 80), label=f"$|e_{n}|$ simulated")
    bottom.semilogy(t, np.ma.masked_equal(deviation[joint], 0), color=color,
                    marker=marker, markevery=(joint * 40, 80),
                    label=f"joint {n}, accurate solver")
for joint in range(2):
    top.semilogy(t, np.abs(closed_form[joint]), color="black",
                 linestyle=(0, (5, 3)), linewidth=1.0,
                 label="closed form" if joint == 0 else None)
# Below ~1e-14 rad the simulated error is the solver's rounding, not physics.
top.set_ylim(1e-17, 1.0)
bottom.semilogy(t, np.abs(loose.e - closed_form).max(axis=0), color="0.45",
                linewidth=1.0, label="either joint, the\noriginal's ode23 settings")
top.set_ylabel("tracking error $|e|$ [rad]")
top.set_title(f"Law ct: simulated error and $(e_0 + (\\dot e_0 + {rate:g} e_0)\\,t)\\,"
              f"e^{{-{rate:g} t}}$")
# Legends beside the axes: inside, they would cover the curves.
top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
bottom.set_ylabel("$|e - e_{closed}|$ [rad]")
bottom.set_xlabel("time $t$ [s]")
bottom.set_title("deviation from the closed form")
bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
for ax in (top, bottom):
    ax.grid(True, alpha=0.35)
_common.save(fig, args, "ct_closed_form")
_common.finish(args)
