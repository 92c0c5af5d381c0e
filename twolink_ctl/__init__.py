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

from ._startup import quiet_interrupts as _quiet_interrupts

_quiet_interrupts()

from .controllers import LAWS, Gains, Law, commanded_torque, controller_system, get_law
from .diagram import blocks, closed_loop
from .dynamics import (ArmParams, coriolis_matrix, coriolis_vector,
                       elbow_position, forward_dynamics, gravity_torque,
                       inverse_dynamics, kinetic_energy, mass_matrix,
                       nonlinear_torque, potential_energy, tool_jacobian,
                       tool_position, total_energy)
from .arm import arm_system
from .errors import ParameterError, SimulationError
from .graph import diagram_dot
from .integrator import integrator_system
from .scenario import SEED_SOLVER, Scenario
from .simulation import SimulationResult, simulate
from .trajectory import SinusoidTrajectory, trajectory_system

__version__ = "0.1.0"

__all__ = [
    "ArmParams", "Gains", "LAWS", "Law", "ParameterError", "SEED_SOLVER",
    "Scenario", "SimulationError", "SimulationResult", "SinusoidTrajectory",
    "arm_system", "blocks", "closed_loop", "commanded_torque",
    "controller_system", "coriolis_matrix", "coriolis_vector", "diagram_dot",
    "elbow_position", "forward_dynamics", "get_law", "gravity_torque",
    "integrator_system", "inverse_dynamics", "kinetic_energy", "mass_matrix",
    "nonlinear_torque", "potential_energy", "simulate", "tool_jacobian",
    "tool_position", "total_energy", "trajectory_system",
]
