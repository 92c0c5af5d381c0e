"""Drake's side of the ensemble benchmark: run by the Python that has pydrake.

    /path/to/python tests/benchmarks/drake_arm.py [--runs N] [--quick]

Example 3.4-1's arm as a MultibodyPlant (point masses at the ends of two
links in a vertical plane, revolute joints about z, gravity along -y)
under Drake's ``InverseDynamicsController``: full computed torque with a
PID outer loop, ``M(q) (ddq_d + Kp e + Kd de + Ki int e) + C(q, dq) dq -
tau_g(q)``, whose error obeys ``e''' + Kv e'' + Kp e' + Ki e = 0``: a
closed form.  The reference (Example 3.4-1's sinusoid) is Drake's own
``Sine`` source, so that the whole loop runs in C++.  Prints one JSON
object: per integrator and accuracy, the wall time of one 10 s run, the
derivative evaluations and the sampled joint angles (the caller measures
their error); then the time of a loop of runs at one setting.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import sys
import time

import numpy as np

from pydrake.all import (DiagramBuilder, InverseDynamicsController, MultibodyPlant,
                         Multiplexer, ResetIntegratorFromFlags, RevoluteJoint, RigidTransform, RotationalInertia,
                         Simulator, Sine, SpatialInertia)
import pydrake

KP, KV, KI = 100.0, 20.0, 500.0
X0 = (0.1, 0.0, 0.0, 0.0)
INTEGRATORS = {"RK3": "runge_kutta3", "RK5": "runge_kutta5", "Radau3": "radau3"}
ACCURACIES = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)


def point_mass(mass, length):
    """A point mass at the far end of a link of `length` along the body's x axis."""
    return SpatialInertia.MakeFromCentralInertia(mass, [length, 0.0, 0.0],
                                                 RotationalInertia(0.0, 0.0, 0.0))


def build(m1=1.0, m2=1.0, a1=1.0, a2=1.0, g=9.8):
    """``(diagram, plant)``: the arm under Drake's inverse-dynamics PID."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    link1 = plant.AddRigidBody("link1", point_mass(m1, a1))
    link2 = plant.AddRigidBody("link2", point_mass(m2, a2))
    shoulder = plant.AddJoint(RevoluteJoint("shoulder", plant.world_frame(),
                                            link1.body_frame(), [0.0, 0.0, 1.0]))
    elbow_frame = plant.AddFrame(pydrake.multibody.tree.FixedOffsetFrame(
        "elbow_frame", link1.body_frame(), RigidTransform([a1, 0.0, 0.0])))
    elbow = plant.AddJoint(RevoluteJoint("elbow", elbow_frame, link2.body_frame(),
                                         [0.0, 0.0, 1.0]))
    for joint in (shoulder, elbow):       # motors without limits or dynamics of their own
        plant.AddJointActuator(joint.name(), joint)
    plant.mutable_gravity_field().set_gravity_vector([0.0, -g, 0.0])
    plant.Finalize()
    controller = builder.AddSystem(InverseDynamicsController(
        plant, kp=[KP, KP], ki=[KI, KI], kd=[KV, KV], has_reference_acceleration=True))
    # q_d = (0.1 sin(pi t), 0.1 cos(pi t)): Drake's Sine gives value, rate, acceleration.
    reference = builder.AddSystem(Sine([0.1, 0.1], [math.pi, math.pi], [0.0, math.pi / 2],
                                       True))
    desired = builder.AddSystem(Multiplexer([2, 2]))
    builder.Connect(reference.get_output_port(0), desired.get_input_port(0))
    builder.Connect(reference.get_output_port(1), desired.get_input_port(1))
    builder.Connect(desired.get_output_port(0), controller.get_input_port_desired_state())
    builder.Connect(reference.get_output_port(2),
                    controller.get_input_port_desired_acceleration())
    builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(controller.get_output_port_control(), plant.get_actuation_input_port())
    return builder.Build(), plant


def run(diagram, plant, integrator, accuracy, grid, keep=True, mode="samples"):
    """One run over `grid`: ``(seconds, derivative evaluations, q (2, T))``.

    ``mode="samples"``: the simulator stops at every sample (as a logger
    publishing at the sample period makes it); ``"dense"``: one advance to
    the end, the samples read from the integrator's dense output (cubic
    Hermite), so that the steps are the error control's alone.
    """
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    start = time.perf_counter()
    context.SetTime(0.0)
    context.SetContinuousState(np.zeros(context.num_continuous_states()))
    plant.SetPositionsAndVelocities(plant_context, np.array(X0))
    ResetIntegratorFromFlags(simulator, INTEGRATORS[integrator], 0.1)
    stepper = simulator.get_mutable_integrator()
    stepper.set_target_accuracy(accuracy)
    simulator.Initialize()
    q = np.empty((2, len(grid))) if keep else None
    if mode == "dense":
        stepper.StartDenseIntegration()
        simulator.AdvanceTo(grid[-1])
        dense = stepper.StopDenseIntegration()
        if keep:
            rows = plant.GetPositions(plant_context).size
            values = np.array([dense.value(moment).ravel() for moment in grid]).T
            q[:] = values[:rows]
    else:
        for k, moment in enumerate(grid):
            simulator.AdvanceTo(moment)
            if keep:
                q[:, k] = plant.GetPositions(plant_context)
    seconds = time.perf_counter() - start
    return seconds, stepper.get_num_derivative_evaluations(), q


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="runs of the timed loop")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--loop-integrator", default="RK5")
    parser.add_argument("--loop-accuracy", type=float, default=None,
                        help="the loop's accuracy (default: the cheapest within 1e-8 rad, "
                             "chosen by the caller; without it, 1e-8)")
    parser.add_argument("--loop-mode", default="samples", choices=("samples", "dense"))
    parser.add_argument("--only-loop", action="store_true", help="the loop alone, no table")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    grid = np.linspace(0.0, 10.0, 1000)
    diagram, plant = build()
    table = []
    accuracies = ACCURACIES[:2] if args.quick else ACCURACIES
    for mode in () if args.only_loop else ("samples", "dense"):
        for integrator in INTEGRATORS:
            for accuracy in accuracies:
                times, evaluations, q = [], None, None
                for _ in range(1 if args.quick else args.repeats):
                    seconds, evaluations, q = run(diagram, plant, integrator, accuracy, grid,
                                                  mode=mode)
                    times.append(seconds)
                    if seconds > 2.0:   # a slow setting once: it is far from the fair ones
                        break
                table.append({"integrator": integrator, "accuracy": accuracy, "mode": mode,
                              "wall_s": sorted(times), "derivative_evaluations": evaluations,
                              "q": q.tolist()})
    loop = None
    if args.loop_accuracy is not None:
        started = time.perf_counter()
        for _ in range(args.runs):
            run(diagram, plant, args.loop_integrator, args.loop_accuracy, grid, keep=False,
                mode=args.loop_mode)
        loop = {"integrator": args.loop_integrator, "accuracy": args.loop_accuracy,
                "mode": args.loop_mode,
                "runs": args.runs, "wall_s": time.perf_counter() - started}
    print(json.dumps({"drake": importlib.metadata.version("drake"), "python": sys.version.split()[0], "table": table,
                      "loop": loop, "grid": grid.tolist()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
