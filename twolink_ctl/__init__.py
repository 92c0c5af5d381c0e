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

from ._commands import interrupt_quietly_while_starting

# A command's first second is this import (python-control, SciPy, NumPy):
# a Ctrl-C in it must be one line and exit 130 too.  An exception will not
# do: third-party imports swallow it (measured: a Ctrl-C 0.3 s in was lost
# and the run went on), so a command process ends at the signal itself.
# Importing the package from Python leaves Ctrl-C alone.
interrupt_quietly_while_starting()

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
