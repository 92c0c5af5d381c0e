"""Lesson: robust computed torque against a model the controller gets wrong.

The real arm carries a 1 kg payload at the tool and its m2 is 1 kg; the
controller believes in m2 = 0.9 kg and no payload.  Law robust
(twolink_ctl.laws_textbook.ROBUST) adds to computed torque on that model
a robustifying term w:

    tau = M0(q) (ddq_d + Kv de + Kp e + w) + V0 + G0,
    w = rho s / |s| outside the boundary layer |s| > phi, rho s / phi inside,

with s = de + lam e.  The model error leaves in the error equation an
acceleration eta the model cannot explain, e'' + Kv e' + Kp e = -(w + eta).
This lesson shows

1. the error of ct (rho = 0) against robust for several rho;
2. the ultimate bound the theory predicts beside the measured one: inside
   the layer the loop is a PD of gains Kp + rho lam / phi and Kv + rho /
   phi, so a slow eta leaves |e| near |eta| / (Kp + rho lam / phi); and
   once rho covers |eta| the layer is reached and |e| <= phi / lam at the
   end;
3. the price: the torque the larger rho asks for.

Run:  python examples/robust_control.py [--out DIR] [--tf SECONDS] [--show]
"""

import numpy as np

import _common
import twolink_ctl as tc
from twolink_ctl.laws_textbook import ROBUST

args = _common.arguments(__doc__, "robust_control")
record = _common.record
arm = tc.ArmParams(payload=1.0)                  # the real arm
model = tc.ArmParams(m2=0.9)                     # what the controller believes
scenario = tc.Scenario(arm=arm, model=model, tf=args.tf)
defaults = ROBUST.gains()
lam, phi = defaults.lam, defaults.phi
kp, kv = scenario.kp, scenario.kv
print(f"real arm: m2 = {arm.m2:g} kg + payload {arm.payload:g} kg; the controller's model: "
      f"m2 = {model.m2:g} kg, no payload")
print(f"law robust: {ROBUST.formula}")
print(f"lam = {record(args, 'lam', lam, 'g')} 1/s, phi = {record(args, 'phi', phi, 'g')} rad/s; "
      f"boundary-layer bound phi / lam = {record(args, 'layer_bound', phi / lam, '.3g')} rad")


def eta_norm(result):
    """``|eta(t)|`` [rad/s^2]: the real arm's acceleration minus the one the model expects."""
    m0 = np.moveaxis(tc.mass_matrix(result.q, model), -1, 0)
    rest = result.tau - tc.nonlinear_torque(result.q, result.dq, model)
    expected = np.linalg.solve(m0, rest.T[..., None])[..., 0].T
    return np.linalg.norm(tc.forward_dynamics(result.q, result.dq, result.tau, arm)
                          - expected, axis=0)


rhos = (0.0, 5.0, 10.0, 25.0, 50.0, 100.0)
rows = []
print("rho [rad/s^2]  max|e| 2nd half [rad]  predicted [rad]  max|eta| [rad/s^2]  "
      "peak torque [N m]")
for rho in rhos:
    run = tc.simulate(ROBUST, scenario, rho=rho)
    half = run.t >= args.tf / 2
    measured = np.linalg.norm(run.e[:, half], axis=0).max()
    eta = eta_norm(run)[half].max()
    predicted = eta / (kp + rho * lam / phi)
    peak = max(run.metrics()["peak_torque"])
    rows.append((rho, measured, predicted, eta, peak, run))
    name = f"rho_{rho:g}"
    record(args, f"{name}_error", measured, ".2e")
    record(args, f"{name}_predicted", predicted, ".2e")
    record(args, f"{name}_eta", eta, ".3g")
    record(args, f"{name}_peak", peak, ".3g")
    print(f"{rho:13g}  {measured:21.3e}  {predicted:15.3e}  {eta:18.3g}  {peak:17.3g}")
ct_run = tc.simulate("ct", scenario)
same = np.abs(ct_run.q - rows[0][5].q).max()
print(f"rho = 0 is law ct: largest difference in q {record(args, 'rho0_vs_ct', same, '.1e')} rad")

# Figures.
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (error_ax, torque_ax) = plt.subplots(2, 1, figsize=(7, 7), sharex=True,
                                          layout="constrained")
shown = [row for row in rows if row[0] > 0]
error_ax.loglog([r[0] for r in shown], [r[1] for r in shown], "o-", color="#1f5fa8",
                label=r"measured max $|e|$, second half")
error_ax.loglog([r[0] for r in shown], [r[2] for r in shown], "s--", color="#c0392b",
                label=r"predicted $\max|\eta| / (K_p + \rho\lambda/\phi)$")
error_ax.axhline(phi / lam, color="black", linestyle=":",
                 label=rf"boundary layer $\phi/\lambda$ = {phi / lam:g} rad")
error_ax.axhline(rows[0][1], color="0.5", linestyle="-.", label=f"law ct: {rows[0][1]:.3g} rad")
error_ax.set_ylabel("tracking error [rad]")
error_ax.set_title("Robust computed torque: error against $\\rho$")
error_ax.legend(fontsize=8)
torque_ax.semilogx([r[0] for r in shown], [r[4] for r in shown], "o-", color="#7b3294")
torque_ax.axhline(rows[0][4], color="0.5", linestyle="-.", label="law ct")
torque_ax.set_ylabel("peak torque [N m]")
torque_ax.set_xlabel(r"$\rho$ [rad/s$^2$]")
torque_ax.legend()
for ax in (error_ax, torque_ax):
    ax.grid(True, which="both", alpha=0.3)
_common.save(fig, args, "error_against_rho")

fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
default = next(row for row in rows if row[0] == defaults.rho)[5]
for j, colour in enumerate(("#1f5fa8", "#c0392b")):
    ax.semilogy(ct_run.t, np.abs(ct_run.e[j]), ":", color=colour, label=f"ct, joint {j + 1}")
    ax.semilogy(default.t, np.abs(default.e[j]), color=colour,
                label=f"robust (rho = {defaults.rho:g}), joint {j + 1}")
ax.axhline(phi / lam, color="black", linestyle=":", linewidth=0.8)
ax.set_xlabel("t [s]")
ax.set_ylabel("|e| [rad]")
ax.set_title("Payload and model error: ct against robust")
ax.grid(True, which="both", alpha=0.3)
ax.legend(ncol=2, fontsize=8)
_common.save(fig, args, "ct_against_robust")
_common.finish(args)

# Exercises
# 1. Halve phi: what happens to the error, to the peak torque, and to the
#    solver's number of right-hand-side calls (result.nfev)?
# 2. Set rho below the measured max |eta| (e.g. 5): does the error still
#    stay within phi / lam?  Why does the theory no longer promise it?
# 3. Run robust as a digital controller (twolink_ctl.sampled.simulate_sampled)
#    at T = 1 ms and 5 ms.  twolink_ctl.analysis.sampling.t_max_closed_form
#    with the layer's gains (Kp + rho lam / phi, Kv + rho / phi) says which
#    one is stable: check.
