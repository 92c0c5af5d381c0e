"""Lesson: computed torque run by a computer, and the sample period that breaks it.

A digital controller reads the arm at t_k = k T, computes a torque, and a
zero-order hold keeps that torque until t_{k+1}; with a compute delay of
one sample the torque computed at t_k is applied only from t_{k+1}.  The
arm itself moves on in continuous time.  This lesson shows

1. what the zero-order hold costs laws ct and pid on Lewis's reference: a
   gap to the continuous loop's error proportional to T;
2. the largest stable sample period found three ways: in closed form (each
   joint's error under computed torque is a double integrator under a held
   PD; Jury's test gives T_max = min(2 Kv / Kp, 2 / Kv) without delay and
   the smallest root of a cubic with one sample of delay), from the
   discrete linearisation's poles, and from simulation;
3. the run just below and just above T_max, the held torque drawn as the
   steps it is.

Run:  python examples/digital_control.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc
from twolink_ctl.analysis import sampling
from twolink_ctl.sampled import simulate_sampled

args = _common.arguments(__doc__, "digital_control")
record = _common.record
scenario = tc.Scenario(tf=args.tf)
kp, kv = scenario.kp, scenario.kv

# 1. The closed form.  Under computed torque with an exact model, at rest
#    where gravity's stiffness vanishes, each joint's error obeys e'' = -u,
#    u = Kp e + Kv de held over a period.  Jury's test on the discrete
#    characteristic polynomial gives the limit.
print(f"gains: Kp = {kp:g} 1/s^2, Kv = {kv:g} 1/s")
for delay in (0, 1):
    polynomial = sampling.characteristic_polynomial(kp, kv, 0.05, delay)
    print(f"compute delay {delay}: characteristic polynomial at T = 0.05 s: "
          + " ".join(f"{c:+.4g}" for c in polynomial))
closed = {delay: sampling.t_max_closed_form(kp, kv, delay) for delay in (0, 1)}
print(f"1. closed form: T_max = min(2 Kv/Kp, 2/Kv) = min({2 * kv / kp:g}, {2 / kv:g}) = "
      f"{record(args, 'closed_0', closed[0], '.4g')} s without delay, "
      f"{record(args, 'closed_1', closed[1], '.4g')} s with one sample of delay")
record(args, "two_kv_over_kp", 2 * kv / kp, "g")
record(args, "two_over_kv", 2 / kv, "g")

# 2. The discrete linearisation (the arm's linearisation under a zero-order
#    hold, the controller's at the instant) and simulation, for ct and pid.
limits = {}
print("2. largest stable sample period [s]:")
print(f"   {'law':<5} {'delay':>5}  {'closed form':>11}  {'linearised':>11}  {'simulated':>11}")
for law in ("ct", "pid"):
    for delay in (0, 1):
        linear = sampling.t_max_linearized(law, scenario, delay)
        simulated = sampling.t_max_simulated(law, scenario, delay, guess=linear, rtol=5e-3)
        limits[law, delay] = linear
        form = closed[delay] if law == "ct" else None
        record(args, f"{law.replace('-', '_')}_{delay}_linearized", linear, ".5g")
        record(args, f"{law.replace('-', '_')}_{delay}_simulated", simulated.t_max, ".4g")
        print(f"   {law:<5} {delay:>5}  {'-' if form is None else format(form, '.6g'):>11}  "
              f"{linear:>11.6g}  {simulated.t_max:>11.4g}")

# 3. What the hold costs on Lewis's reference: the largest gap between the
#    sampled run's error and the continuous run's, against T.
periods = np.array([0.005, 0.01, 0.02, 0.04, 0.07])
gaps = {}
for law in ("ct", "pid"):
    reference = tc.simulate(law, scenario)
    gaps[law] = np.array([np.abs(simulate_sampled(law, scenario, T).e - reference.e).max()
                          for T in periods])
    slope = np.polyfit(np.log(periods[:3]), np.log(gaps[law][:3]), 1)[0]
    record(args, f"{law}_slope", slope, ".2f")
    record(args, f"{law}_gap_10ms", gaps[law][1], ".2e")
    print(f"3. law {law}: max |e_sampled - e_continuous| [rad]: " + ", ".join(
        f"{gap:.2e} (T = {T:g})" for T, gap in zip(periods, gaps[law])))
    print(f"   log-log slope over the three shortest periods: {slope:.2f} (1: gap ~ T)")

# 4. Just below and just above the limit, from a small error at rest.
at_rest = scenario.replace(trajectory=tc.Sinusoid(amplitude=(0.0, 0.0)),
                           x0=(0.01, -0.01, 0.0, 0.0), samples=2001)
edge = {}
for factor in (0.9, 1.1):
    edge[factor] = simulate_sampled("ct", at_rest, factor * closed[0])
    size = np.abs(edge[factor].e).max(axis=0)
    print(f"4. ct at T = {factor:g} T_max = {factor * closed[0]:.4g} s: |e| from "
          f"{size[0]:.3g} to {size[-1]:.3g} rad ({edge[factor].status})")
    record(args, f"edge_{int(factor * 100)}_final", size[-1], ".2e")

# 5. Figures.
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for law, colour in (("ct", "#1f5fa8"), ("pid", "#c0392b")):
    ax.loglog(periods, gaps[law], "o-", color=colour, label=f"law {law}")
for delay, style in ((0, "--"), (1, "-.")):
    ax.axvline(closed[delay], color="black", linestyle=style,
               label=f"$T_{{max}}$ of ct, delay {delay}: {closed[delay]:.3g} s")
ax.set_xlabel("sample period $T$ [s]")
ax.set_ylabel(r"max $|e_{sampled} - e_{continuous}|$ [rad]")
ax.set_title("What the zero-order hold costs, against the sample period")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=8)
_common.save(fig, args, "error_against_period")

fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
lin = sampling.SampledLinearizer("ct", scenario)
grid = np.linspace(0.002, 0.15, 150)
for delay, style in ((0, "-"), (1, "--")):
    ax.plot(grid, [lin.largest_magnitude(T, delay) for T in grid], style, color="#7b3294",
            label=f"ct, delay {delay}")
ax.axhline(1.0, color="black", linewidth=0.8)
ax.set_xlabel("sample period $T$ [s]")
ax.set_ylabel("largest $|z|$ of the discrete linearisation")
ax.set_title("Discrete poles against the sample period (law ct, at rest)")
ax.grid(True, alpha=0.3)
ax.legend()
_common.save(fig, args, "pole_magnitude")

fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True, layout="constrained")
for column, factor in enumerate((0.9, 1.1)):
    run = edge[factor]
    axes[0, column].plot(run.t, run.e[0], color="#1f5fa8", label="joint 1")
    axes[0, column].plot(run.t, run.e[1], color="#c0392b", label="joint 2")
    axes[0, column].set_title(f"ct, T = {factor:g} $T_{{max}}$ = {factor * closed[0]:.3g} s")
    axes[1, column].plot(run.t, run.tau[0], drawstyle="steps-post", color="#1f5fa8")
    axes[1, column].plot(run.t, run.tau[1], drawstyle="steps-post", color="#c0392b")
    axes[1, column].set_xlabel("t [s]")
for ax in axes.flat:
    ax.grid(True, alpha=0.3)
axes[0, 0].set_ylabel("e [rad]")
axes[1, 0].set_ylabel("held torque [N m]")
axes[0, 0].legend()
_common.save(fig, args, "below_and_above")
_common.finish(args)

# Exercises
# 1. Halve Kv (scenario = tc.Scenario(kv=10)): which of 2 Kv / Kp and 2 / Kv
#    now sets T_max?  Check it against sampling.t_max_linearized.
# 2. With one sample of delay, how much of the no-delay limit is left at
#    Lewis's gains?  Plot t_max_closed_form(kp, kv, 1) / t_max_closed_form(kp, kv)
#    against Kv for Kp = 100.
# 3. Run pid at T = 0.02 s and compare its integral eps with the continuous
#    run's: how large is the forward-Euler error of eps_{k+1} = eps_k + T e_k?
