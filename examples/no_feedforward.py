"""Lesson 3: without acceleration feed-forward the error never dies out.

Problem 3 of the original MATLAB solution: law ``pd-gravity`` drops
``ddq_d`` (and ``V``):

    tau = M(q) (Kv de + Kp e) + G(q).

Put into the arm ``M(q) ddq + V + G = tau`` this gives, exactly,

    e'' + Kv e' + Kp e = ddq_d + M(q)^-1 V(q, dq).

The reference acceleration is now a *forcing term*.  It is a sinusoid of
frequency w = pi / P and amplitude A w^2, so once the transient has gone each
joint's error is a sinusoid too, with amplitude given by the frequency
response of ``1 / (s^2 + Kv s + Kp)``:

    |e| = A w^2 / |Kp - w^2 + j Kv w|.

The Coriolis term, which this law does not cancel either, adds a small
non-sinusoidal part; the script measures it and checks it against the bound
``max |M^-1 V| / Kp`` (the filter's impulse response is never negative, so
its peak gain is its DC gain 1/Kp).

Run:  python examples/no_feedforward.py [--out DIR] [--tf SECONDS] [--show]
"""

import control as ct
import numpy as np

import _common
import twolink_ctl as tc
from _common import pair

args = _common.arguments(__doc__, "no_feedforward")
record = _common.record

# 1. Simulate law 3.
result = tc.simulate("pd-gravity", tf=args.tf)
scenario, t = result.scenario, result.t
kp, kv = scenario.kp, scenario.kv
w = scenario.trajectory.frequency                    # pi / P [rad/s]
amplitude = np.asarray(scenario.trajectory.amplitude)  # A per joint [rad]

# 2. The prediction: the error filter's gain at w, times |ddq_d| = A w^2.
error_filter = ct.tf([1.0], [1.0, kv, kp])
response = complex(error_filter(1j * w))           # 1/(Kp - w^2 + j Kv w)
predicted = amplitude * w**2 * abs(response)
print(f"law pd-gravity: {result.law.formula}")
print(f"reference: A = {pair(amplitude, 'rad', 'g')}, w = pi/P = {w:.6f} rad/s,")
print(f"   |ddq_d| = A w^2 = {pair(amplitude * w**2, 'rad/s^2', '.6f')}")
print(f"|1/(Kp - w^2 + j Kv w)| = {abs(response):.6e} s^2, "
      f"phase {record(args, 'phase', np.degrees(np.angle(response)), '.1f')} deg")
record(args, "drive", amplitude[0] * w**2, ".5g")
record(args, "denominator", 1 / abs(response), ".5g")
record(args, "predicted", predicted[0], ".3e")

# 3. The simulated amplitude: half the peak-to-peak error over whole cycles
#    after the transient (exp(-10 t) is below 1e-8 of its start by t = 2 s).
settle, cycle = 2.0, scenario.trajectory.cycle_time
record(args, "settle", settle, "g")
cycles = int((args.tf - settle) // cycle)
if cycles < 1:
    raise SystemExit(f"--tf must be at least {settle + cycle:g} s for one whole "
                     "cycle after the transient")
window = t >= args.tf - cycles * cycle
simulated = (result.e[:, window].max(axis=1) - result.e[:, window].min(axis=1)) / 2
print(f"steady error amplitude, predicted: {pair(predicted, 'rad', '.6e')}")
print(f"steady error amplitude, simulated: {pair(simulated, 'rad', '.6e')}")
print(f"   (half the peak-to-peak error over the last {cycles} cycles, "
      f"t >= {args.tf - cycles * cycle:g} s)")
print(f"relative difference (simulated - predicted) / predicted: "
      f"{pair((simulated - predicted) / predicted, '', '+.3%')}")
for j in range(2):
    record(args, f"simulated{j + 1}", simulated[j], ".3e")
    record(args, f"relative{j + 1}", 100 * (simulated[j] - predicted[j]) / predicted[j], "+.2f")

# 4. Where the difference comes from: the Coriolis acceleration M^-1 V along
#    the run.  Its bound, and the full linear equation with it included.
arm = scenario.arm
inertia = np.moveaxis(tc.mass_matrix(result.q, arm), -1, 0)
coriolis = tc.coriolis_vector(result.q, result.dq, arm)
drive = np.linalg.solve(inertia, coriolis.T[..., None])[..., 0].T
bound = np.abs(drive[:, window]).max(axis=1) / kp
print(f"|simulated - predicted| = {pair(np.abs(simulated - predicted), 'rad')}")
print(f"bound max |M^-1 V| / Kp = {pair(bound, 'rad')}")
for j in range(2):
    record(args, f"bound{j + 1}", bound[j], ".1e")
# Why joint 2's share is the larger: M^-1 couples the joints.
inverse = np.linalg.inv(tc.mass_matrix(np.zeros(2), arm))
print(f"M(q)^-1 at q = 0: {np.round(inverse, 6).tolist()}")
record(args, "inverse_mass", "[[" + "], [".join(", ".join(f"{v:g}" for v in row)
                                                for row in inverse) + "]]")

# The steady sinusoid the prediction describes: ddq_d through the filter.
_, _, ddq_d = scenario.trajectory.desired(t)
phase = np.angle(response)
steady = np.array([-amplitude[0] * w**2 * abs(response) * np.sin(w * t + phase),
                   -amplitude[1] * w**2 * abs(response) * np.cos(w * t + phase)])
# The whole equation, solved as a linear filter from the initial error:
# free response plus the filter applied to ddq_d + M^-1 V.
e0, de0 = result.e[:, :1], result.de[:, :1]
free = (e0 + (de0 + kv / 2 * e0) * t) * np.exp(-kv / 2 * t)   # Kv^2 = 4 Kp here
coriolis_part = np.array([ct.forced_response(error_filter, t, drive[j]).outputs
                          for j in range(2)])
full = free + coriolis_part + np.array(
    [ct.forced_response(error_filter, t, ddq_d[j]).outputs for j in range(2)])
print(f"with M^-1 V in the forcing, max |e - linear solution|: "
      f"{pair(np.abs(result.e - full).max(axis=1), 'rad')}")
record(args, "linear_residual", np.abs(result.e - full).max(), ".0e")

# 5. Figures: the original's seven for law 3, then the prediction.
_common.save_run_figures(result, args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, axes = plt.subplots(2, 1, figsize=(8, 6.6), sharex=True, layout="constrained")
for joint, (color, marker) in enumerate((("#1f5fa8", "o"), ("#c0392b", "s"))):
    n, every = joint + 1, (joint * 40, 80)
    axes[0].plot(t, result.e[joint], color=color, marker=marker, markevery=every,
                 label=f"$e_{n}$ simulated")
    axes[0].plot(t, steady[joint], color="black", linestyle=(0, (5, 3)), linewidth=1.0,
                 label="frequency-response prediction" if joint == 0 else None)
    axes[1].plot(t[window], (result.e - steady)[joint, window], color=color,
                 marker=marker, markevery=every, label=f"joint {n}: $e - e_{{steady}}$")
    axes[1].plot(t[window], coriolis_part[joint, window], color="black",
                 linestyle=(0, (5, 3)), linewidth=1.0,
                 label="$M^{-1}V$ through the filter" if joint == 0 else None)
axes[0].set_ylim(-2.5 * predicted.max(), 2.5 * predicted.max())
axes[0].set_ylabel("tracking error $e$ [rad]")
axes[0].set_title("Law pd-gravity: error vs $|\\ddot q_d| / |K_p - \\omega^2 + j K_v \\omega|$"
                  " (initial transient off scale)")
axes[1].set_ylabel("difference [rad]")
axes[1].set_title("What is left: the uncancelled Coriolis acceleration, filtered")
axes[1].set_xlabel("time $t$ [s]")
for ax in axes:
    ax.grid(True, alpha=0.35)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
_common.save(fig, args, "steady_error")
_common.finish(args)
