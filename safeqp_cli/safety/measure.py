"""The measurements of one step, taken in every run, and the context the constraints read.

At each step with obstacles: the per-link nearest points (shared by the contact test and
the approaching point), the contacts and the human's reaction torque tau_e, the approaching
point's E_imp and E_lim (Table I) and the contacts' force maps (Table II). They are the same
whatever the constraints, so every arm and every variant of a study is judged alike.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..config import Config
from ..geometry import wire_nearest
from ..obstacles import Obstacles, static_obstacles
from ..human import any_contact, contacts_from_nearest, human_reaction
from ..robot import RobotState
from .contact import ContactDiagnostics, measure_contacts
from .context import PredictedPose, SafetyContext
from .impact import measure_approach


def measure_step(
    state: RobotState,
    obstacles: Obstacles | np.ndarray,
    config: Config,
    predictor: Callable[[SafetyContext], PredictedPose] | None = None,
) -> SafetyContext:
    """The context of the constraints at ``state`` with its measurements.

    ``obstacles`` are the human's spheres at this step (``obstacles.Obstacles``), or obstacle points
    (K, 3) [m] at rest that carry the config's human (``obstacles.static_obstacles``).
    ``predictor(context)``, when given, computes the pose at the end of the step for the
    constraints that ask for it (``SafetyContext.predicted``).
    """
    if not isinstance(obstacles, Obstacles):
        obstacles = static_obstacles(config, obstacles)
    nv, radius = len(state.dq), config.human.radius
    nearest = wire_nearest(state.points, state.point_velocities, obstacles.centers, radii=state.radii,
                           obstacle_radii=obstacles.radii, obstacle_velocities=obstacles.velocities)
    contacts = None
    if any_contact(nearest.links, radius):
        contacts = contacts_from_nearest(state, nearest.links, radius)
        tau_e, _ = human_reaction(state, contacts, config.human, obstacles)
        fdiag = measure_contacts(contacts, nv, config.constraints.degenerate_jacobian_norm,
                                 config.constraints.degenerate_singular_value)
    else:
        # Most steps: no torque and NaN diagnostics, without building empty Contacts.
        tau_e = np.zeros(nv)
        fdiag = ContactDiagnostics.none((len(nearest.links), len(state.points) - 1), nv)
    idiag = measure_approach(state, nearest.approaches, config.limits, obstacles)
    return SafetyContext(state, obstacles, nearest, contacts, tau_e, config.simulation.dt, idiag, fdiag, predictor)
