"""Lesson 1: exact computed torque makes the tracking error a linear ODE.

The seed's problem 1 (Lewis, Abdallah & Dawson, Example 3.4-1): the law

    tau = M(q) (ddq_d + Kv de + Kp e) + V(q, dq) + G(q)

cancels the arm's own dynamics ``M(q) ddq + V + G = tau`` exactly, so each
joint's error ``e = q_d - q`` obeys

    e'' + Kv e' + Kp e = 0.

With Kp = 100, Kv = 20 both roots of ``s^2 + 20 s + 100`` sit at s = -10:
critically damped, and the solution is known in closed form,

    e(t) = (e0 + (de0 + 10 e0) t) exp(-10 t).

This script simulates the nonlinear arm, draws the seed's seven figures, and
compares the simulated error with that formula.

Run:  python examples/computed_torque.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc

args = _common.arguments(__doc__, "computed_torque")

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
print(f"initial error: e(0) = {e0.ravel().tolist()} rad, "
      f"de(0) = [{de0[0, 0]:.6f}, {de0[1, 0]:.6f}] rad/s")
print(f"max |e - closed form| over {t.size} samples: {deviation.max():.3e} rad")
print(f"max |e| over the last half of the run: "
      f"{result.metrics()['max_error_last_half']:.3e} rad")
print(f"solver: {result.scenario.method}, rtol = {result.scenario.rtol:g}, "
      f"{result.nfev} right-hand side evaluations")

# 4. The same run with the seed's ode23 settings (RK23, rtol 1e-3): its
#    integration error is far larger than the physics it is meant to show.
loose = tc.simulate("ct", tf=args.tf, **tc.SEED_SOLVER)
loose_deviation = np.abs(loose.e - closed_form).max()
print(f"with the seed's ode23 settings: max |e - closed form| = {loose_deviation:.3e} rad")

# 5. Figures: the seed's seven (and a summary page), then the comparison.
_common.save_run_figures(result, args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True,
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
                linewidth=1.0, label="either joint, seed's ode23 settings")
top.set_ylabel("tracking error $|e|$ [rad]")
top.set_title("Law ct: simulated error and $(e_0 + (\\dot e_0 + 10 e_0)\\,t)\\,e^{-10 t}$")
top.legend(loc="upper right")
bottom.set_ylabel("$|e - e_{closed}|$ [rad]")
bottom.set_xlabel("time $t$ [s]")
bottom.set_title("deviation from the closed form")
bottom.legend(loc="center right")
for ax in (top, bottom):
    ax.grid(True, alpha=0.35)
_common.save(fig, args, "ct_closed_form")
_common.finish(args)
