"""twolink_ctl: the two-link planar elbow arm and computed-torque control.

A block-diagram toolbox on the Python Control Systems Library.  The arm,
the reference generator, each controller and the PID integrator are
separate IO systems, wired by signal name with :func:`control.interconnect`
and simulated with :func:`control.input_output_response`.

>>> import twolink_ctl as tc
>>> result = tc.simulate("pid")          # Lewis Example 3.4-1, law 4
>>> result.q.shape
(2, 1000)
"""

import sys as _sys

try:
    from .laws import (LAWS, SIGNALS_A_LAW_READS, Gains, Law, Param, get_law, load_law,
                       register_law)
    from .trajectories import (TRAJECTORIES, Circle, Quintic, Sinusoid,
                               register_trajectory, trajectory_from_dict)
    from .blocks import arm_system, controller_system, integrator_system, trajectory_system
    from .diagram import blocks, closed_loop, scenario_params
    from .dynamics import (ArmParams, coriolis_matrix, coriolis_vector,
                           elbow_position, forward_dynamics, friction_torque, gravity_torque,
                           inverse_dynamics, kinetic_energy, mass_matrix,
                           nonlinear_torque, potential_energy, regressor, tool_jacobian,
                           tool_position, total_energy)
    from .errors import ParameterError, SimulationError
    from .graph import diagram_dot
    from .scenario import MATLAB_ODE23, Scenario
    from .simulation import SimulationResult, simulate
    from .sweeps import SweepResult, sweep
    from .batch import simulate_batch
    from .sampled import simulate_sampled
except KeyboardInterrupt:
    # A Ctrl-C while a command starts (python-control takes about a second
    # to import): the commands promise one line and exit status 130.  From
    # Python, the interrupt is the caller's.
    _argv = list(getattr(_sys, "orig_argv", ()))
    _module = _argv[_argv.index("-m") + 1] if "-m" in _argv[:-1] else ""
    _script = _sys.argv[0].rsplit("/", 1)[-1] if _sys.argv and _sys.argv[0] else ""
    _name = (f"python -m {_module}" if _module.startswith("twolink_ctl.")
             else _script if _script.startswith("twolink-") else None)
    if _name is None:
        raise
    print(f"{_name}: interrupted", file=_sys.stderr, flush=True)
    # Nothing is written yet.  Not SystemExit: an interrupt that landed in
    # code a C extension runs while it imports marks the interpreter as
    # interrupted, and it would then end by SIGINT instead of with 130.
    import os as _os
    _os._exit(130)

__version__ = "0.2.0"

__all__ = [
    "ArmParams", "Circle", "Gains", "LAWS", "Law", "MATLAB_ODE23", "Param", "ParameterError",
    "Quintic", "SIGNALS_A_LAW_READS", "Scenario", "SimulationError",
    "SimulationResult", "Sinusoid", "TRAJECTORIES",
    "arm_system", "blocks", "closed_loop", "controller_system", "coriolis_matrix",
    "coriolis_vector", "diagram_dot", "elbow_position", "forward_dynamics",
    "friction_torque", "get_law", "gravity_torque", "integrator_system", "inverse_dynamics",
    "kinetic_energy", "load_law", "mass_matrix", "nonlinear_torque",
    "potential_energy", "register_law", "register_trajectory", "regressor",
    "scenario_params", "simulate", "simulate_batch", "simulate_sampled", "sweep",
    "SweepResult", "tool_jacobian", "tool_position", "total_energy",
    "trajectory_from_dict", "trajectory_system",
]
