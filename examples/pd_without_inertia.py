"""Lesson 6: PD plus gravity, with no model of the arm's inertia.

The built-in law ``pd`` (Takegaki and Arimoto, 1981) is

    tau = Kp e + Kv de + G(q)

with the gains acting directly as torques (N m/rad, N m s/rad).  Put into
the arm ``M(q) ddq + V + G = tau``, the error obeys

    M(q) e'' + Kv e' + Kp e = M(q) ddq_d + V(q, dq):

the same gains now meet the arm's own, configuration-dependent inertia.

This script shows three things:

1. regulation (a constant reference) is globally asymptotically stable:
   W = 1/2 dq' M(q) dq + 1/2 Kp |e|^2 never grows, since dW/dt = -Kv |dq|^2;
2. at rest the linearised loop's poles are the roots of
   det(M(q*) s^2 + Kv s + Kp I), found here from M(q*) alone and compared
   with the poles of the linearised block diagram;
3. on Lewis's trajectory the steady error is set by that inertia: the
   frequency response of the loop linearised at q = 0 predicts it, and it is
   larger than law 3's, which divides the same gains by M(q).

Run:  python examples/pd_without_inertia.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc
from _common import pair
from twolink_ctl import analysis

args = _common.arguments(__doc__, "pd_without_inertia")
record = _common.record
scenario = tc.Scenario(tf=args.tf)
arm, kp, kv = scenario.arm, scenario.kp, scenario.kv
law = tc.get_law("pd")
print(f"law pd: {law.formula}")
print(f"gains: Kp = {kp:g} N m/rad, Kv = {kv:g} N m s/rad")

# 1. Regulation from far away: hold q_d = 0 and start the arm hanging well
#    below it.  W is the arm's kinetic energy plus the "spring" energy of Kp.
start = np.array([-1.2, 1.0])
record(args, "start", f"({start[0]:g}, {start[1]:g})")
hold = tc.Sinusoid(amplitude=(0.0, 0.0))          # q_d = (0, 0) at all times
run = tc.simulate("pd", scenario, trajectory=hold, x0=(*start, 0.0, 0.0),
                  samples=int(200 * args.tf) + 1)
kinetic = np.array([tc.kinetic_energy(run.q[:, k], run.dq[:, k], arm)
                    for k in range(run.t.size)])
# q_d = (0, A2 cos 0) = (0, 0) here, so e = -q.
lyapunov = kinetic + 0.5 * kp * np.sum(run.e**2, axis=0)
rises = np.diff(lyapunov).max()
# Its whole decrease is what Kv dissipates: W(0) - W(t) = integral Kv |dq|^2 dt.
dissipated = np.concatenate([[0.0], np.cumsum(
    0.5 * (kv * np.sum(run.dq[:, 1:]**2 + run.dq[:, :-1]**2, axis=0)) * np.diff(run.t))])
balance = np.abs(lyapunov[0] - lyapunov - dissipated).max() / lyapunov[0]
print(f"1. regulation to q_d = (0, 0) from q = {tuple(start.tolist())} rad, at rest:")
print(f"   W(0) = {lyapunov[0]:.4f} J, W(tf) = {lyapunov[-1]:.3e} J,")
print(f"   largest change of W between samples: {record(args, 'rise', rises, '.1e')} J")
print(f"   W(0) - W(t) against the integral of Kv |dq|^2: relative mismatch "
      f"{record(args, 'balance', balance, '.0e')}")
print("   (the trapezoid rule on the samples)")
print(f"   final error |e(tf)| = {pair(np.abs(run.e[:, -1]), 'rad')}")
record(args, "final_error", np.abs(run.e[:, -1]).max(), ".0e")

# 2. At rest: det(M(q*) s^2 + Kv s + Kp I) = 0.  With M = [[a, b], [b, c]]
#    the determinant is (a s^2 + Kv s + Kp)(c s^2 + Kv s + Kp) - b^2 s^4.
rest = np.zeros(2)
(a, b), (_, c) = tc.mass_matrix(rest, arm)
first = np.array([a, kv, kp])
second = np.array([c, kv, kp])
quartic = np.polymul(first, second) - np.array([b * b, 0, 0, 0, 0])
predicted = np.sort_complex(np.roots(quartic))
linearised = np.sort_complex(analysis.rest_analysis("pd", scenario).poles[0])
print("2. at rest at q* = (0, 0), M(q*) = "
      f"{np.round(tc.mass_matrix(rest, arm), 6).tolist()} kg m^2:")


def poles_text(poles):
    """``-5.2351, -1.7157 +/- 3.7701j``: each pole once, conjugate pairs together."""
    shown = sorted({(round(p.real, 4), round(abs(p.imag), 4)) for p in poles})
    return ", ".join(f"{re:.4f}" if im == 0 else f"{re:.4f} +/- {im:.4f}j" for re, im in shown)


print(f"   roots of det(M s^2 + Kv s + Kp I): {poles_text(predicted)} 1/s")
print(f"   poles of the linearised diagram:   {poles_text(linearised)} 1/s")
pole_check = np.abs(predicted - linearised).max()
print(f"   largest difference: {record(args, 'pole_check', pole_check, '.0e')} 1/s")
slowest = predicted[np.argmax(predicted.real)]
record(args, "slowest", f"{slowest.real:.2f} \\pm {abs(slowest.imag):.2f}j")
record(args, "slowest_damping", -slowest.real / abs(slowest), ".2f")

# 3. Tracking Lewis's sinusoid.  Linearised at q = 0, the error responds to
#    the reference through H(s) = (M s^2 + Kv s + Kp I)^-1 M s^2 (the arm's
#    own inertia filters the reference acceleration).  The reference is
#    q_d = Re(Q exp(j w t)) with Q = (-j A1, A2).
w = scenario.trajectory.frequency
inertia = tc.mass_matrix(rest, arm)
amplitude = np.asarray(scenario.trajectory.amplitude)
phasor = np.array([-1j * amplitude[0], amplitude[1]])
s = 1j * w
response = np.linalg.solve(inertia * s**2 + kv * s * np.eye(2) + kp * np.eye(2),
                           inertia @ (s**2 * phasor))
prediction = np.abs(response)
tracking = tc.simulate("pd", scenario)
law3 = tc.simulate("pd-gravity", scenario)
cycle = scenario.trajectory.cycle_time
settle = 8.0 / abs(slowest.real)      # the slowest mode down by exp(-8), 3e-4 of its start
cycles = int((args.tf - settle) // cycle)
if cycles < 1:
    raise SystemExit(f"--tf must be at least {settle + cycle:.3g} s for one whole cycle "
                     "after the transient")
window = tracking.t >= args.tf - cycles * cycle
simulated = (tracking.e[:, window].max(axis=1) - tracking.e[:, window].min(axis=1)) / 2
law3_error = (law3.e[:, window].max(axis=1) - law3.e[:, window].min(axis=1)) / 2
print(f"3. tracking Lewis's sinusoid (whole cycles from t = {args.tf - cycles * cycle:g} s):")
print("   steady error amplitude per joint:")
print(f"   pd, predicted (linearised at q = 0):   {pair(prediction, 'rad')}")
print(f"   pd, simulated:                         {pair(simulated, 'rad')}")
print(f"   law 3, M(q)(Kv de + Kp e) + G, sim.:   {pair(law3_error, 'rad')}")
for j in range(2):
    record(args, f"predicted{j + 1}", prediction[j], ".3e")
    record(args, f"simulated{j + 1}", simulated[j], ".3e")
    record(args, f"law3_{j + 1}", law3_error[j], ".3e")
    record(args, f"relative{j + 1}", 100 * (simulated[j] - prediction[j]) / prediction[j], "+.1f")
record(args, "m11", inertia[0, 0], "g")
record(args, "m22", inertia[1, 1], "g")

# 4. Figures: the original's seven for pd, the regulation run, the comparison.
_common.save_run_figures(tracking, args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.6), sharex=False, layout="constrained")
top.semilogy(run.t, lyapunov, color="black", label="$W = \\frac{1}{2}\\dot q^T M \\dot q"
             " + \\frac{1}{2} K_p |e|^2$")
top.semilogy(run.t, np.abs(run.e).max(axis=0), color="#1f5fa8", linestyle=(0, (5, 3)),
             label="$\\max_j |e_j|$ [rad]")
top.set_title(f"Regulation to $q_d = 0$ from $q = ({start[0]:g}, {start[1]:g})$: W never grows")
top.set_xlabel("time $t$ [s]")
top.set_ylabel("W [J], |e| [rad]")
for j, (color, marker) in enumerate((("#1f5fa8", "o"), ("#c0392b", "s"))):
    every = (j * 40, 80)
    bottom.plot(tracking.t, tracking.e[j], color=color, marker=marker, markevery=every,
                label=f"$e_{j + 1}$, pd")
    bottom.plot(law3.t, law3.e[j], color=color, linestyle=(0, (5, 3)), linewidth=1.0,
                label=f"$e_{j + 1}$, pd-gravity (law 3)")
bottom.set_title("Tracking Lewis's sinusoid: without $M(q)$ the same gains are softer")
bottom.set_xlabel("time $t$ [s]")
bottom.set_ylabel("tracking error $e$ [rad]")
for ax in (top, bottom):
    ax.grid(True, alpha=0.35)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
_common.save(fig, args, "pd_lesson")
_common.finish(args)
