"""safeqp: human-safety inequality constraints for QP-based robot control.

Library entry points::

    from safeqp_cli import Config, Scenario, load_config, simulate

    trace = simulate(Config(), Scenario(q0, goal, obstacles), with_constraints=True)
    trace.approach_energy   # (samples, obstacles) [J]
"""

from .config import Config, ConfigError, load_config
from .robot import RobotModel, RobotState, compute_state, load_robot
from .scenario import Scenario
from .simulation import simulate, simulate_many
from .trace import TRACE_FIELDS, Trace

__version__ = "0.1.0"

__all__ = [
    "TRACE_FIELDS",
    "Config",
    "ConfigError",
    "RobotModel",
    "RobotState",
    "Scenario",
    "Trace",
    "compute_state",
    "load_config",
    "load_robot",
    "simulate",
    "simulate_many",
    "__version__",
]
