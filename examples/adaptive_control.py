"""Lesson: adaptive computed torque (Slotine-Li) learns a payload it is not told of.

The arm carries a 1 kg payload at the tool; the controller's model has
none.  Law ct, the inverse dynamics of the arm it believes in, keeps an
error.  Law adaptive (twolink_ctl.laws_textbook.ADAPTIVE),

    tau = Y(q, dq, v, a) theta_hat + kd s,   d theta_hat/dt = gamma Y^T s,

with v = dq_d + lam e, a = ddq_d + lam de, s = de + lam e and
Y theta = M(q) a + C(q, dq) v + G(q) linear in theta = (m1, m2 + payload),
estimates the masses as it goes.  This lesson shows

1. the error of ct against that of adaptive, and theta_hat moving to the
   true masses (1, 2) kg on Lewis's sinusoid;
2. the Lyapunov function V = 1/2 s^T M s + 1/2 |theta_hat - theta|^2 / gamma
   never increasing, and falling by kd times the integral of |s|^2;
3. what happens without persistent excitation: after a quintic move the
   arm rests, and only gravity's torque still informs the estimates.
   Resting with link 2 upright (q1 + q2 = pi/2), gravity reveals only
   m1 + m2: the error goes to zero, the sum is learnt, the masses are not.

Run:  python examples/adaptive_control.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc
from twolink_ctl.laws_textbook import ADAPTIVE

args = _common.arguments(__doc__, "adaptive_control")
record = _common.record
arm = tc.ArmParams(payload=1.0)                # the real arm; the model has no payload
scenario = tc.Scenario(arm=arm, tf=args.tf)
true = np.array([arm.m1, arm.tip_mass])
gains = ADAPTIVE.gains()
print(f"real arm: m1 = {arm.m1:g} kg, m2 = {arm.m2:g} kg, payload = {arm.payload:g} kg; "
      "the controller's model: no payload")
print(f"law adaptive: {ADAPTIVE.formula}")
print(f"parameters: lam = {record(args, 'lam', gains.lam, 'g')} 1/s, "
      f"kd = {record(args, 'kd', gains.kd, 'g')} N m s/rad, "
      f"gamma = {record(args, 'gamma', gains.gamma, 'g')}")


def lyapunov(result):
    """``V(t)`` [J] of a run of the adaptive law on `arm`."""
    s = result.de + gains.lam * result.e
    m = tc.mass_matrix(result.q, arm)
    error = result.states["theta_hat"] - true[:, None]
    return 0.5 * np.einsum("in,ijn,jn->n", s, m, s) + 0.5 * np.sum(error**2, 0) / gains.gamma


# 1. ct against adaptive on Lewis's reference.
ct_run = tc.simulate("ct", scenario)
runs = {"sinusoid": tc.simulate(ADAPTIVE, scenario, samples=int(400 * args.tf) + 1)}
adaptive = runs["sinusoid"]
last = adaptive.t >= args.tf - 1.0
print(f"1. max |e| over the last second [rad]: ct "
      f"{record(args, 'ct_error', np.abs(ct_run.e[:, ct_run.t >= args.tf - 1.0]).max())}, "
      f"adaptive {record(args, 'adaptive_error', np.abs(adaptive.e[:, last]).max())}")
theta = adaptive.states["theta_hat"]
print(f"   theta_hat: from ({theta[0, 0]:g}, {theta[1, 0]:g}) kg to "
      f"({record(args, 'm1_hat', theta[0, -1], '.5f')}, "
      f"{record(args, 'm2_hat', theta[1, -1], '.5f')}) kg; true ({true[0]:g}, {true[1]:g}) kg")

# 2. The Lyapunov function.
v = lyapunov(adaptive)
rises = np.diff(v)
s = adaptive.de + gains.lam * adaptive.e
decrease = gains.kd * np.trapezoid(np.sum(s**2, 0), adaptive.t)
print(f"2. V from {record(args, 'v_start', v[0], '.4g')} J to "
      f"{record(args, 'v_end', v[-1], '.3e')} J; largest step up "
      f"{record(args, 'v_largest_rise', max(rises.max(), 0.0), '.1e')} J "
      f"(the solver's round-off: V never increases)")
balance = 100 * abs(decrease / (v[0] - v[-1]) - 1)
print(f"   V(0) - V(tf) = {v[0] - v[-1]:.5g} J; kd * integral |s|^2 dt = {decrease:.5g} J "
      f"(trapezoids, {record(args, 'v_balance', balance, '.2f')} % apart)")

# 3. Without persistent excitation: a quintic move, then rest with link 2
#    upright.  At rest s = 0 needs Y(q, 0, 0, 0) theta_hat = G(q); with
#    cos(q1 + q2) = 0 that fixes only m1 + m2 (Y's second row is zero).
move = tc.Quintic(start=(0.0, 0.1), end=(0.3, np.pi / 2 - 0.3), duration=2.0)
runs["quintic"] = quintic = tc.simulate(ADAPTIVE, scenario, trajectory=move,
                                        x0=(0.1, 0.1, 0.0, 0.0),
                                        samples=int(400 * args.tf) + 1)
theta_q = quintic.states["theta_hat"]
print(f"3. quintic move: max |e| over the last second "
      f"{record(args, 'quintic_error', np.abs(quintic.e[:, quintic.t >= args.tf - 1.0]).max())} "
      f"rad; theta_hat ends at ({record(args, 'quintic_m1', theta_q[0, -1], '.4f')}, "
      f"{record(args, 'quintic_m2', theta_q[1, -1], '.4f')}) kg, not ({true[0]:g}, {true[1]:g}),"
      f"\n   but its sum is {record(args, 'quintic_sum', theta_q[:, -1].sum(), '.6f')} kg "
      f"(true {true.sum():g}): at rest with link 2 upright gravity reveals only m1 + m2")
print(f"   V still never increases: largest step up "
      f"{max(np.diff(lyapunov(quintic)).max(), 0.0):.1e} J")

# 4. Figures.
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True, layout="constrained")
for j, colour in enumerate(("#1f5fa8", "#c0392b")):
    axes[0].semilogy(ct_run.t, np.abs(ct_run.e[j]), color=colour, linestyle=":",
                     label=f"ct, joint {j + 1}")
    axes[0].semilogy(adaptive.t, np.abs(adaptive.e[j]), color=colour,
                     label=f"adaptive, joint {j + 1}")
axes[0].set_ylabel("|e| [rad]")
axes[0].set_title("Unknown 1 kg payload: computed torque against adaptive")
axes[0].legend(ncol=2, fontsize=8)
for j, name in enumerate(("$m_1$", "$m_2$ + payload")):
    axes[1].plot(adaptive.t, theta[j], label=f"estimate of {name}")
    axes[1].axhline(true[j], color="0.4", linestyle="--", linewidth=0.8)
axes[1].set_ylabel(r"$\hat\theta$ [kg]")
axes[1].legend()
axes[2].semilogy(adaptive.t, v, color="#7b3294")
axes[2].set_ylabel("V [J]")
axes[2].set_xlabel("t [s]")
axes[2].set_title(r"$V = \frac{1}{2} s^T M s + \frac{1}{2}|\tilde\theta|^2/\gamma$ never increases")
for ax in axes:
    ax.grid(True, which="both", alpha=0.3)
_common.save(fig, args, "adaptive_against_ct")

fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
for j, colour in enumerate(("#1f5fa8", "#c0392b")):
    axes[0].plot(quintic.t, quintic.e[j], color=colour, label=f"joint {j + 1}")
    axes[1].plot(quintic.t, theta_q[j], color=colour)
    axes[1].axhline(true[j], color=colour, linestyle="--", linewidth=0.8)
axes[0].set_ylabel("e [rad]")
axes[0].set_title("A quintic move, then rest with link 2 upright: no persistent excitation")
axes[0].legend()
axes[1].set_ylabel(r"$\hat\theta$ [kg] (dashed: true)")
axes[1].set_xlabel("t [s]")
for ax in axes:
    ax.grid(True, alpha=0.3)
_common.save(fig, args, "no_persistent_excitation")
_common.finish(args)

# Exercises
# 1. Sweep gamma over 0.5, 1, 2, 5, 10: how fast does theta_hat settle, and
#    what does a large gamma do to the torque?
# 2. Start the estimates far off: a model with m1 = 2 kg and m2 = 0.5 kg
#    (scenario.replace(model=tc.ArmParams(m1=2.0, m2=0.5))).  Is V still
#    monotone?  Does theta_hat reach the true masses?
# 3. Add viscous friction to the real arm (tc.ArmParams(payload=1.0,
#    viscous=(0.5, 0.5))): the regressor has no friction column.  What
#    happens to V and to the error?
