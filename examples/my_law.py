"""Lesson 5: a control law of your own, in a file, run like the built-in ones.

A law is a function of named signals plus a few words about it, a
``tc.Law``.  This file defines one that is not built in: **PD plus
feed-forward** of the arm's dynamics computed along the *desired* motion,

    tau = M(q_d) ddq_d + V(q_d, dq_d) + G(q_d) + Kp e + Kv de,

(gains in N m/rad and N m s/rad, as for the built-in ``pd``).  The model
terms depend only on the reference, so a real controller can compute them
before the run; the feedback only has to correct the deviation.

Use the law from the command line:

    python -m twolink_ctl.simulate --law examples/my_law.py:pd_feedforward

or from Python:

    import twolink_ctl as tc
    law = tc.get_law("examples/my_law.py:pd_feedforward")
    tc.register_law(law)             # now tc.simulate("pd-feedforward") works

Run as a script, the file is lesson 5: it registers the law, simulates it
against the built-in ``pd`` (the same PD terms, gravity only), checks the
block diagram against a plain integration of the same equations, and draws
the errors.  Then two laws with a memory, from ``examples/laws/``: a PID
whose integral is a state of the law itself, against the built-in ``pid``,
and computed torque on a filtered rate, for three filter time constants.

Run:  python examples/my_law.py [--out DIR] [--tf SECONDS] [--show]
"""

from pathlib import Path

import numpy as np

# --8<-- [start:law]
import twolink_ctl as tc


def pd_feedforward_torque(signals, model, gains):
    """PD on the error plus the inverse dynamics of the desired motion [N m]."""
    q_d, dq_d = signals["q_d"], signals["dq_d"]
    feedforward = tc.inverse_dynamics(q_d, dq_d, signals["ddq_d"], model)
    return feedforward + gains.kp * signals["e"] + gains.kv * signals["de"]


#: The law: its name, its function, and the signals the function reads
#: (they become the controller block's inputs).
pd_feedforward = tc.Law(
    "pd-feedforward", pd_feedforward_torque, reads=("q_d", "dq_d", "ddq_d", "e", "de"),
    title="PD + feed-forward along the reference",
    formula="tau = M(q_d) ddq_d + V(q_d, dq_d) + G(q_d) + Kp e + Kv de")
# --8<-- [end:law]


def flat_right_hand_side(scenario):
    """The same closed loop as one plain function ``f(t, x)``, x = (q, dq).

    Written from the equations, not from the blocks: the check that the
    diagram built from ``pd_feedforward`` is the law on this page.
    """
    arm, kp, kv = scenario.arm, scenario.kp, scenario.kv

    def f(t, x):
        q, dq = x[:2], x[2:]
        q_d, dq_d, ddq_d = scenario.trajectory.desired(t)
        tau = (tc.inverse_dynamics(q_d, dq_d, ddq_d, arm) + kp * (q_d - q) + kv * (dq_d - dq))
        return np.concatenate([dq, tc.forward_dynamics(q, dq, tau, arm)])

    return f


def main():
    from scipy.integrate import solve_ivp

    import _common
    from _common import pair

    args = _common.arguments(__doc__, "my_law")
    record = _common.record

    # 1. Register the law: from now on it is a name like the built-in ones.
    law = tc.register_law(pd_feedforward, replace=True)
    print(f"registered law {law.name}:")
    print(f"   {law.formula}")
    print(f"   reads {', '.join(law.reads)}; gains {', '.join(law.gain_names)}")

    # 2. Simulate it and the built-in pd on Lewis's scenario.
    scenario = tc.Scenario(tf=args.tf)
    mine = tc.simulate("pd-feedforward", scenario)
    pd = tc.simulate("pd", scenario)
    last_half = mine.t >= args.tf / 2
    for run in (pd, mine):
        errors = np.abs(run.e[:, last_half]).max(axis=1)
        record(args, f"{run.law.name}_error", errors.max(), ".1e")
        print(f"max |e| per joint over the last half, {run.law.name:<15}\n"
              f"   {pair(errors, 'rad')}")
    ratio = np.abs(pd.e[:, last_half]).max() / np.abs(mine.e[:, last_half]).max()
    print(f"the feed-forward lowers the steady error by a factor of "
          f"{record(args, 'ratio', ratio, ',.0f')}")

    # 3. The check: the diagram against a plain integration of the equations,
    #    with its own, tighter tolerance (so its own steps).
    flat = solve_ivp(flat_right_hand_side(scenario), (0.0, scenario.tf), scenario.x0,
                     method="DOP853", t_eval=mine.t, rtol=1e-12, atol=1e-12)
    difference = np.abs(mine.q - flat.y[:2]).max()
    print("the block diagram against a plain solve_ivp of the same equations:")
    print(f"   max |q - q_plain| = {record(args, 'check', difference, '.1e')} rad")

    # 4. What the law commands: the feed-forward does most of the work.
    print(f"peak |tau| per joint: {pair(np.abs(mine.tau).max(axis=1), 'N m', '.2f')}")

    # 5. Figures: the original's seven for the new law, then the comparison.
    _common.save_run_figures(mine, args)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    for j, (color, marker) in enumerate((("#1f5fa8", "o"), ("#c0392b", "s"))):
        every = (j * 40, 80)
        ax.semilogy(mine.t, np.abs(mine.e[j]), color=color, marker=marker, markevery=every,
                    label=f"$|e_{j + 1}|$, {mine.law.name}")
        ax.semilogy(pd.t, np.abs(pd.e[j]), color=color, linestyle=(0, (5, 3)), linewidth=1.0,
                    label=f"$|e_{j + 1}|$, pd")
    # Down to a decade below the last tenth of the run, so that no curve is cut.
    last = np.abs(mine.e[:, -len(mine.t) // 10:]).max()
    ax.set_ylim(10.0 ** (np.floor(np.log10(min(last, 1e-3))) - 1), 1.0)
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel("tracking error $|e|$ [rad]")
    ax.set_title("Your own law in a file: PD + feed-forward against the built-in pd")
    ax.grid(True, which="both", alpha=0.35)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    _common.save(fig, args, "my_law")

    # 6. A law with a memory: states and a parameter of its own.
    laws = Path(__file__).resolve().parent / "laws"
    own_integral = tc.get_law(f"{laws / 'pid_own_integral.py'}:pid_own_integral")
    filtered = tc.get_law(f"{laws / 'pd_filtered.py'}:pd_filtered")
    builtin_pid = tc.simulate("pid", scenario)
    own = tc.simulate(own_integral, scenario)
    print("a law with a memory: PID whose integral is the law's own state")
    print(f"   states {own_integral.state_labels}; against the built-in pid "
          f"max |q - q_pid| = {record(args, 'own_integral_check', np.abs(own.q - builtin_pid.q).max(), '.1e')} rad")
    ct = tc.simulate("ct", scenario)
    print("computed torque on a filtered rate (no dq read), for three filter times T_f:")
    for T_f in (0.02, 0.005, 0.001):
        run = tc.simulate(filtered, scenario, T_f=T_f)
        error = run.metrics()["max_error_last_half"]
        record(args, f"filtered_error_{T_f * 1000:g}ms", error, ".1e")
        print(f"   T_f = {T_f:<6g} s: max |e| over the last half {error:.1e} rad")
    print(f"   (ct, which reads dq: {record(args, 'ct_error', ct.metrics()['max_error_last_half'], '.1e')} rad)")
    from twolink_ctl.plotting.states import law_states_figure
    _common.save(law_states_figure(tc.simulate(filtered, scenario)), args, "filtered_states")
    _common.finish(args)


if __name__ == "__main__":
    main()
