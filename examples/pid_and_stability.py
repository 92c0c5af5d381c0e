"""Lesson 4: the integral term, and why Ki must stay below Kp Kv.

Problem 4 of the original MATLAB solution: law ``pid`` adds the integral
of the error,
``eps = integral of e dt``, to law 3:

    tau = M(q) (Kv de + Kp e + Ki eps) + G(q).

With M and G cancelled (and V small) each joint's error obeys

    e''' + Kv e'' + Kp e' + Ki e = d/dt (ddq_d + M^-1 V),

whose characteristic polynomial is ``s^3 + Kv s^2 + Kp s + Ki``.  The
original notes "Ki < Kp*Kv"; this script shows that condition three ways:

1. Routh-Hurwitz on the polynomial;
2. the poles of the block diagram linearised by ``control.linearize``
   (:mod:`twolink_ctl.analysis`), swept over Ki;
3. simulations of the nonlinear arm just below and just above the limit.

It also shows what the integral term does to the steady tracking error of
lesson 3: the error filter becomes ``s / (s^3 + Kv s^2 + Kp s + Ki)``.

Run:  python examples/pid_and_stability.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np
from scipy.signal import find_peaks

import _common
import twolink_ctl as tc
from _common import pair
from twolink_ctl import analysis, report

args = _common.arguments(__doc__, "pid_and_stability")
record = _common.record
scenario = tc.Scenario()
kp, kv, ki = scenario.kp, scenario.kv, scenario.ki

# 1. Routh-Hurwitz.  The first column of the Routh array of
#    s^3 + Kv s^2 + Kp s + Ki is 1, Kv, (Kv Kp - Ki)/Kv, Ki: no sign change,
#    hence no root in the right half-plane, iff 0 < Ki < Kp Kv.
limit = analysis.ki_limit_routh_hurwitz(kp, kv)
print(f"law pid: {tc.get_law('pid').formula}")
print(f"gains: Kp = {kp:g} 1/s^2, Kv = {kv:g} 1/s, Ki = {ki:g} 1/s^3")
print(f"Routh array, first column: 1, {kv:g}, (Kv Kp - Ki)/Kv = {(kv * kp - ki) / kv:g}, {ki:g}")
print(f"1. Routh-Hurwitz: stable iff 0 < Ki < Kp Kv = {record(args, 'limit', limit, 'g')} 1/s^3")
record(args, "sqrt_kp", np.sqrt(kp), "g")

# 2. Linearisation of the real diagram.  At rest (arm horizontal, constant
#    reference) the linearised poles are the roots of the polynomial, twice
#    (one set per joint); Brent's method finds where the worst one crosses zero.
rest = analysis.rest_analysis("pid", scenario)
cubic = np.roots([1.0, kv, kp, ki])



def poles_text(poles):
    """``-15.652, -2.174 +/- 5.217j``: each pole once, conjugate pairs together."""
    shown = sorted({(round(p.real, 3), round(abs(p.imag), 3)) for p in poles})
    return ", ".join(f"{re:g}" if im == 0 else f"{re:g} +/- {im:g}j" for re, im in shown)


print(f"poles at rest, linearised diagram: {poles_text(rest.poles[0])} 1/s (each twice)")
slow = rest.poles[0][np.argmax(rest.poles[0].real)]
record(args, "slow_pole", f"{slow.real:.2f} \\pm {abs(slow.imag):.2f}j")
record(args, "slow_damping", -slow.real / abs(slow), ".2f")
print(f"roots of s^3 + Kv s^2 + Kp s + Ki: {poles_text(cubic)} 1/s")
linearized = analysis.ki_limit_linearized(scenario)
print(f"2. linearisation: worst real part crosses zero at Ki = "
      f"{record(args, 'linearized', linearized, '.10g')} 1/s^3")
print(f"   relative difference from Kp Kv: "
      f"{report.format_relative_difference(linearized / limit - 1)}")
along = analysis.frozen_time_analysis("pid", scenario)
print(f"   along the trajectory, {along.times.size} frozen times: worst real part "
      f"{along.max_real_part:.4f} 1/s,\n   verdict: {along.verdict}")
record(args, "frozen_times", along.times.size, "d")
record(args, "frozen_worst", along.max_real_part, ".3f")
sweep = analysis.ki_sweep(scenario)

# 3. Simulation of the nonlinear arm.  First at rest (q_d = 0, small initial
#    error), where the error equation is exactly linear: the error's envelope
#    must grow or decay at exactly the rate of the worst pole.
print(f"3. simulation, {args.tf:g} s, Ki just below and just above the limit:")
at_rest = tc.Sinusoid(amplitude=(0.0, 0.0))
growth = {}
for factor in (0.9, 1.1):
    run = tc.simulate("pid", scenario, ki=factor * limit, tf=args.tf,
                      samples=int(200 * args.tf) + 1, trajectory=at_rest,
                      x0=(0.01, 0.0, 0.0, 0.0))
    peaks, _ = find_peaks(np.abs(run.e[0]))
    peaks = peaks[run.t[peaks] >= 2.0]          # after the fast pole at -20 is gone
    rate = np.polyfit(run.t[peaks], np.log(np.abs(run.e[0, peaks])), 1)[0]
    worst = np.roots([1.0, kv, kp, factor * limit]).real.max()
    growth[factor] = (rate, worst)
    name = "below" if factor < 1 else "above"
    record(args, f"{name}_factor", factor, "g")
    record(args, f"{name}_ki", factor * limit, "g")
    record(args, f"{name}_rate", rate, "+.5f")
    record(args, f"{name}_pole", worst, "+.5f")
    record(args, f"{name}_agreement", 100 * abs(rate - worst) / abs(worst), ".1g")
    print(f"   at rest, Ki = {factor:g} Kp Kv = {factor * limit:g}: e1's envelope grows "
          f"at {rate:+.5f} 1/s,\n      the worst pole's real part is {worst:+.5f} 1/s")
#    Then on Lewis's trajectory, with the library's check (max |e| over the
#    last quarter of the run divided by that over the first quarter).
checks = analysis.simulation_check(scenario, limit, factors=(0.9, 1.1), tf=args.tf)
for check in checks:
    print(f"   on the trajectory, Ki = {check.factor:g} Kp Kv: error growth "
          f"{check.growth:.3g}x, {check.verdict}")

# 4. The integral term and the steady error of lesson 3.  The error filter
#    from ddq_d is now s / (s^3 + Kv s^2 + Kp s + Ki) (Ki = 0 is lesson 3).
w = scenario.trajectory.frequency
amplitude = np.asarray(scenario.trajectory.amplitude)


def steady_amplitude(k):
    """Predicted steady error amplitude per joint [rad] for Ki = k."""
    s = 1j * w
    return amplitude * w**2 * abs(s / (s**3 + kv * s**2 + kp * s + k))


def settling_time(k):
    """Time [s] for the slowest error mode to fall by exp(-12) ~ 6e-6."""
    roots = np.roots([1.0, kv, kp, k])
    slowest = np.abs(roots.real[np.abs(roots) > 1e-9]).min()   # Ki = 0: no integrator mode
    return 12.0 / slowest


cycle = scenario.trajectory.cycle_time
simulated_points, runs = [], {}
print("steady error amplitude per joint [rad] (whole cycles after the transient):")
print(f"   {'Ki':>5}  {'predicted':<22}  {'simulated':<22}  window")
for label, k in (("zero", 0.0), ("half", ki / 2), ("lewis", ki)):
    runs[k] = run = tc.simulate("pid", scenario, ki=k, tf=args.tf)
    cycles = int((args.tf - settling_time(k)) // cycle)
    if cycles < 1:
        raise SystemExit(f"--tf is too short to see the steady error at Ki = {k:g}")
    window = run.t >= args.tf - cycles * cycle
    measured = (run.e[:, window].max(axis=1) - run.e[:, window].min(axis=1)) / 2
    simulated_points.append((k, measured))
    record(args, f"ki_{label}", k, "g")
    record(args, f"predicted_{label}", steady_amplitude(k)[0], ".3e")
    for j in range(2):
        record(args, f"simulated_{label}_{j + 1}", measured[j], ".3e")
    print(f"   {k:5g}  {pair(steady_amplitude(k), '', '.4e'):<22}  "
          f"{pair(measured, '', '.4e'):<22}  t >= {args.tf - cycles * cycle:g} s")
print("   (joint 2's shortfall is the uncancelled Coriolis term, as in lesson 3)")

# 5. Figures: the original's seven for law 4 (Lewis's Ki), the sweep, the runs.
_common.save_run_figures(runs[ki], args)

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (poles_ax, error_ax) = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                         layout="constrained")
poles_ax.plot(sweep.ki, sweep.max_real_part, color="#7b3294", marker="o", markersize=3,
              label="worst real part, linearised diagram")
poles_ax.axhline(0.0, color="black", linewidth=0.8)
for ax in (poles_ax, error_ax):
    ax.axvline(limit, color="#c0392b", linestyle=(0, (5, 3)),
               label=f"Routh-Hurwitz limit $K_p K_v$ = {limit:g}")
    ax.axvline(ki, color="0.4", linestyle=":", label=f"Lewis's $K_i$ = {ki:g}")
    ax.grid(True, alpha=0.35)
poles_ax.set_ylabel("max Re(pole) [1/s]")
poles_ax.set_title("Law pid: stability against $K_i$ (linearised at rest)")
poles_ax.legend(loc="lower right")
# Past the limit there is no steady state to predict: the error grows.
grid = np.linspace(0.0, limit, 400, endpoint=False)
error_ax.semilogy(grid, [steady_amplitude(k)[0] for k in grid], color="black",
                  label="predicted $|e|$ (frequency response)")
for ax in (poles_ax, error_ax):
    ax.axvspan(limit, sweep.ki.max(), color="#c0392b", alpha=0.08, lw=0)
for k, measured in simulated_points:
    error_ax.semilogy([k], [measured[0]], "o", color="#1f5fa8",
                      label="simulated, joint 1" if k == 0 else None)
    error_ax.semilogy([k], [measured[1]], "s", color="#c0392b",
                      label="simulated, joint 2" if k == 0 else None)
error_ax.set_ylabel("steady error amplitude [rad]")
error_ax.set_xlabel("integral gain $K_i$ [1/s$^3$]")
error_ax.set_title("Steady tracking error against $K_i$ (none beyond the limit: "
                   "the loop is unstable)")
error_ax.legend(loc="upper right")
_common.save(fig, args, "ki_sweep")
_common.finish(args)
