"""Lesson 2: what the Coriolis/centripetal torque V(q, dq) contributes.

Problem 2 of the original MATLAB solution: law ``ct-gravity`` keeps the inertia and gravity
compensation of computed torque but leaves out ``V(q, dq)``:

    tau = M(q) (ddq_d + Kv de + Kp e) + G(q).

Put into the arm ``M(q) ddq + V + G = tau`` this gives, exactly,

    e'' + Kv e' + Kp e = M(q)^-1 V(q, dq),

the equation of lesson 1 driven by the acceleration that the neglected
torque causes.  Law ``ct`` starts from the same initial error, so the
*difference* of the two laws' errors obeys the same equation from zero
initial conditions: it is ``M^-1 V`` seen through the filter
``1 / (s^2 + Kv s + Kp)``.  This script checks that, and how big V is.

Run:  python examples/dropping_coriolis.py [--out DIR] [--tf SECONDS] [--show]
"""

import control as ct
import numpy as np

import _common
import twolink_ctl as tc
from _common import pair

args = _common.arguments(__doc__, "dropping_coriolis")

# 1. The two laws on the same scenario.
exact = tc.simulate("ct", tf=args.tf)
no_coriolis = tc.simulate("ct-gravity", tf=args.tf)
t, arm = no_coriolis.t, no_coriolis.scenario.arm
kp, kv = no_coriolis.scenario.kp, no_coriolis.scenario.kv

# 2. The torque law 2 leaves out, along its own run, and the acceleration it
#    causes: d = M(q)^-1 V(q, dq) [rad/s^2] (solved sample by sample).
coriolis = tc.coriolis_vector(no_coriolis.q, no_coriolis.dq, arm)
inertia = np.moveaxis(tc.mass_matrix(no_coriolis.q, arm), -1, 0)   # (N, 2, 2)
drive = np.linalg.solve(inertia, coriolis.T[..., None])[..., 0].T   # (2, N)

# 3. The error difference, and the same difference predicted by filtering
#    the drive through 1/(s^2 + Kv s + Kp) from rest.
difference = no_coriolis.e - exact.e
error_filter = ct.tf([1.0], [1.0, kv, kp])
predicted = np.array([ct.forced_response(error_filter, t, drive[j]).outputs
                      for j in range(2)])

last_half = t >= args.tf / 2
record = _common.record
for law, run in (("ct", exact), ("ct-gravity", no_coriolis)):
    errors = np.abs(run.e[:, last_half]).max(axis=1)
    record(args, f"{law}_error", errors.max(), ".0e" if law == "ct" else ".1e")
    print(f"law {law:<11} max |e| per joint over the last half: {pair(errors, 'rad')}")
print(f"the arm's speed: max |dq| per joint = "
      f"{pair(np.abs(no_coriolis.dq).max(axis=1), 'rad/s', '.2f')}, "
      f"max |q2| = {record(args, 'max_q2', np.abs(no_coriolis.q[1]).max(), '.2f')} rad")
record(args, "max_dq", np.abs(no_coriolis.dq).max(), ".1f")
print(f"neglected torque: max |V(q, dq)| per joint = {pair(np.abs(coriolis).max(axis=1), 'N m')}")
record(args, "max_V", np.abs(coriolis).max(), ".1g")
print(f"for scale, peak |tau| per joint = {pair(np.abs(no_coriolis.tau).max(axis=1), 'N m', '.2f')}")
record(args, "peak_tau", np.abs(no_coriolis.tau).max(), ".0f")
print(f"its acceleration: max |M^-1 V| per joint = {pair(np.abs(drive).max(axis=1), 'rad/s^2')}")
print(f"max |e(ct-gravity) - e(ct)| per joint: {pair(np.abs(difference).max(axis=1), 'rad')}")
# The filter's impulse response t exp(-10 t) is never negative, so its peak
# gain on any signal is its DC gain 1/Kp: a bound that needs no simulation.
bound = np.abs(drive).max(axis=1) / kp
print(f"bound: max |M^-1 V| / Kp per joint = {pair(bound, 'rad')}")
reached = np.abs(difference).max(axis=1) / bound
print(f"the difference reaches {pair(100 * reached, '%', '.0f')} of the bound")
record(args, "bound_reached", 100 * reached.max(), ".0f")
residual = np.abs(difference - predicted).max(axis=1)
print(f"max |difference - filtered M^-1 V| per joint = {pair(residual, 'rad')}")
relative = residual / np.abs(difference).max(axis=1)
print(f"relative to the difference itself: {pair(relative, '', '.1e')}")
record(args, "relative_residual", relative.max(), ".0e")
print("(the residue is the filter's linear interpolation of M^-1 V between samples)")

# 4. Figures: the original's seven for law 2, then what V does.
_common.save_run_figures(no_coriolis, args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

styles = (("#1f5fa8", "o"), ("#c0392b", "s"))
fig, axes = plt.subplots(3, 1, figsize=(8, 8.6), sharex=True, layout="constrained")
for joint, (color, marker) in enumerate(styles):
    n, every = joint + 1, (joint * 40, 80)
    axes[0].semilogy(t, np.abs(no_coriolis.e[joint]), color=color, marker=marker,
                     markevery=every, label=f"$|e_{n}|$, ct-gravity")
    axes[1].plot(t, coriolis[joint], color=color, marker=marker, markevery=every,
                 label=f"$V_{n}(q, \\dot q)$")
    axes[2].plot(t, difference[joint], color=color, marker=marker, markevery=every,
                 label=f"joint {n}: $e_{{ct-gravity}} - e_{{ct}}$")
    axes[2].plot(t, predicted[joint], color="black", linestyle=(0, (5, 3)),
                 linewidth=1.0, label="filtered $M^{-1}V$" if joint == 0 else None)
axes[0].semilogy(t, np.ma.masked_equal(np.abs(exact.e).max(axis=0), 0), color="0.5",
                 linewidth=1.0, label="$\\max_j |e_j|$, ct (exact)")
axes[0].set_ylim(1e-16, 1.0)
axes[0].set_ylabel("$|e|$ [rad]")
axes[0].set_title("Tracking error with and without Coriolis compensation")
axes[1].set_ylabel("torque [N m]")
axes[1].set_title("The torque law ct-gravity leaves out")
axes[2].set_ylabel("error difference [rad]")
axes[2].set_title("It explains the whole difference: $1/(s^2 + K_v s + K_p)$ applied to $M^{-1}V$")
axes[2].set_xlabel("time $t$ [s]")
for ax in axes:
    ax.grid(True, alpha=0.35)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
_common.save(fig, args, "coriolis_effect")
_common.finish(args)
