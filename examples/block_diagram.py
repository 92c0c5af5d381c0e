"""Lesson 5: build your own control law as a block and wire it by name.

Every law in this toolbox is a python-control IO system, and the closed loop
is ``control.interconnect`` of blocks that share signal names.  Here we
write a new controller, the classic *PD plus gravity* law that needs no
inertia model at all,

    tau = Kp e + Kv de + G(q)          (gains in N m/rad and N m s/rad),

wire it to the package's arm and trajectory blocks, simulate it with
``control.input_output_response``, and draw the diagram from its own
connection list with ``tc.diagram_dot``.

First, as a check of the wiring, the same steps rebuild law 3
(``M(q) (Kv de + Kp e) + G(q)``) by hand and compare it with
``tc.simulate("pd-gravity")``.

Run:  python examples/block_diagram.py [--out DIR] [--tf SECONDS] [--show]
"""

import shutil

import control as ct
import numpy as np

import _common
import twolink_ctl as tc
from _common import pair
from twolink_ctl.graph import connections, render_dot

args = _common.arguments(__doc__, "block_diagram")
scenario = tc.Scenario(tf=args.tf)
arm, kp, kv = scenario.arm, scenario.kp, scenario.kv
joint = ["[0]", "[1]"]


def signal(name):
    """The two channel names of a joint signal: ``q`` -> ``q[0], q[1]``."""
    return [name + index for index in joint]


# 1. A controller is a static block: inputs q, e, de; output tau.  Its
#    function receives the inputs stacked in the order they are declared.
def pd_gravity_output(t, x, u, params):
    q, e, de = u[0:2], u[2:4], u[4:6]
    return kp * e + kv * de + tc.gravity_torque(q, arm)


def law3_output(t, x, u, params):
    q, e, de = u[0:2], u[2:4], u[4:6]
    return tc.mass_matrix(q, arm) @ (kv * de + kp * e) + tc.gravity_torque(q, arm)


def controller(output):
    return ct.nlsys(None, output, inputs=signal("q") + signal("e") + signal("de"),
                    outputs=signal("tau"), name="controller")


# 2. The diagram.  Blocks that share a signal name are connected:
#
#    trajectory --q_d---> (+ tracking_error -) <---------- q ---+
#        |                        | e                           |
#        +------dq_d---> (+ rate_error -) <------- dq ---+      |
#                                 | de                   |      |
#                                 v                      |      |
#                  q --->    controller  --- tau --->   arm  ---+
def closed_loop(controller_block):
    parts = [tc.trajectory_system(scenario.trajectory),
             ct.summing_junction(["q_d", "-q"], "e", dimension=2, name="tracking_error"),
             ct.summing_junction(["dq_d", "-dq"], "de", dimension=2, name="rate_error"),
             controller_block,
             tc.arm_system(arm)]
    outputs = signal("q") + signal("e") + signal("tau")
    # ddq_d is left unconnected on purpose (no feed-forward); say so, so
    # that interconnect's check for unused signals stays on for the rest.
    return ct.interconnect(parts, outlist=outputs, outputs=outputs,
                           check_unused=True, name="my_closed_loop",
                           ignore_outputs=[f"trajectory.ddq_d{i}" for i in joint])


def simulate(system):
    """``input_output_response`` from Lewis's initial state."""
    x0 = np.zeros(system.nstates)
    for name, value in zip(("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]"), scenario.x0):
        x0[system.state_labels.index(name)] = value
    timepts = np.linspace(0.0, scenario.tf, scenario.samples)
    return ct.input_output_response(system, timepts, 0.0, x0, solve_ivp_method="DOP853",
                                    solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-10})


# 3. The wiring check: law 3 rebuilt by hand against the library's law 3.
rebuilt = simulate(closed_loop(controller(law3_output)))
library = tc.simulate("pd-gravity", scenario)
check = np.abs(rebuilt.outputs[2:4] - library.e).max()
print(f"law 3 rebuilt by hand: max |e - e of tc.simulate('pd-gravity')| = {check:.2e} rad")

# 4. The new law.
system = closed_loop(controller(pd_gravity_output))
print(f"\n{system.name}: {len(system.syslist)} blocks, {system.nstates} states "
      f"({', '.join(system.state_labels)})")
print("wires (read from the interconnection's connect_map):")
for wire in connections(system):
    if wire.destination != "output":
        sign = f" ({wire.sign})" if wire.sign else ""
        print(f"   {wire.source:>14} --{wire.signal}--> {wire.destination}{sign}")
response = simulate(system)
t, e, tau = response.time, response.outputs[2:4], response.outputs[4:6]
last_half = t >= args.tf / 2
print("max |e| per joint over the last half:")
print(f"   PD + gravity (no M(q)):     {pair(np.abs(e[:, last_half]).max(axis=1), 'rad')}")
print(f"   law 3, M(q)(Kv de + Kp e) + G: "
      f"{pair(np.abs(library.e[:, last_half]).max(axis=1), 'rad')}")
# Without M(q) the same gains meet an inertia of up to m11 = 5 kg m^2 at
# joint 1: the loop is softer, the error larger.
print(f"   M(q) at q = 0: m11 = {tc.mass_matrix((0.0, 0.0), arm)[0, 0]:g}, "
      f"m22 = {tc.mass_matrix((0.0, 0.0), arm)[1, 1]:g} kg m^2")

# 5. The picture, generated from the connection list (Graphviz if present).
dot = tc.diagram_dot(system)
(args.out / "my_closed_loop.dot").write_text(dot)
args.written.append("my_closed_loop.dot")
if shutil.which("dot"):
    render_dot(dot, args.out / "my_closed_loop.svg")
    args.written.append("my_closed_loop.svg")
else:
    print("Graphviz 'dot' not found: wrote the DOT text only")

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

fig, (ax_e, ax_tau) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
for j, (color, marker) in enumerate((("#1f5fa8", "o"), ("#c0392b", "s"))):
    every = (j * 40, 80)
    ax_e.plot(t, e[j], color=color, marker=marker, markevery=every,
              label=f"$e_{j + 1}$, PD + gravity")
    ax_e.plot(library.t, library.e[j], color=color, linestyle=(0, (5, 3)), linewidth=1.0,
              label=f"$e_{j + 1}$, law 3")
    ax_tau.plot(t, tau[j], color=color, marker=marker, markevery=every,
                label=f"$\\tau_{j + 1}$, PD + gravity")
ax_e.set_ylabel("tracking error $e$ [rad]")
ax_e.set_title("Your own law: PD + gravity, wired with control.interconnect")
ax_tau.set_ylabel("joint torque $\\tau$ [N m]")
ax_tau.set_xlabel("time $t$ [s]")
for ax in (ax_e, ax_tau):
    ax.grid(True, alpha=0.35)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
_common.save(fig, args, "my_law")
_common.finish(args)
