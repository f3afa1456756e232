"""Helpers of the ``safeqp show`` tests: a hand-built trace of the paper robot whose every shown quantity varies."""

from __future__ import annotations

import numpy as np

from safeqp_cli import Config, Scenario, Trace

CONFIG = Config()
#: tau_max of the paper robot, every joint (urdf/myrobot.urdf's effort limits) [N m].
TORQUE_LIMIT = np.full(6, 320.0)
#: Start of configs/quick.yaml [rad]; the synthetic motion goes from it by MOTION [rad].
Q0 = np.array([1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516])
MOTION = np.array([-0.6, 0.4, 0.3, -0.5, 0.2, 0.1])
#: Obstacles of the synthetic scenario, world [m], (2, 3).
OBSTACLES = np.array([[0.4, 0.3, 0.5], [-0.3, 0.5, 0.8]])
GOAL = np.array([-0.5, 0.4, 0.6])
#: Contact episodes (obstacle, link 0-based, first sample, samples) and the samples over E_lim set by hand.
CONTACTS = ((0, 2, 40, 15), (1, 4, 70, 10))
ENERGY_OVER = (10, 11, 12, 55)
#: A sample whose E_imp and force equal their limits exactly: on the limit is not over it.
AT_LIMIT = 30


def synthetic_trace(seed: int, samples: int = 101, diverged_at: int | None = None) -> Trace:
    """A trace of the paper robot (6 joints, 6 links) with 2 obstacles, built by hand.

    Joint motion Q0 -> Q0 + MOTION; E_imp below E_lim but at ENERGY_OVER (over) and AT_LIMIT (equal);
    contact forces on CONTACTS, over F_safe at every other sample (the second episode's negative) and
    equal to it at the first episode's second sample; QP torques beyond the torque limit clipped.
    ``diverged_at``: NaN from that sample on, status "diverged".
    """
    rng = np.random.default_rng(seed)
    trace = Trace.allocate(samples, 6, len(OBSTACLES), 6)
    a, dt, f_safe = trace.arrays, CONFIG.simulation.dt, CONFIG.limits.force_safe
    a["t"][:] = np.arange(samples) * dt
    a["q"][:] = Q0 + np.linspace(0, 1, samples)[:, None] * MOTION
    a["dq"][:] = MOTION / (samples * dt)
    a["tau_qp"][:] = rng.normal(0, 250, (samples, 6))
    a["tau"][:] = np.clip(a["tau_qp"], -TORQUE_LIMIT, TORQUE_LIMIT)
    a["ee"][:] = GOAL + np.linspace(1, 0, samples)[:, None] * rng.normal(0, 0.3, 3)
    a["goal_error"][:] = np.linspace(0.8, 0.004, samples)
    for j in range(len(OBSTACLES)):
        approaching = rng.random(samples) < 0.85
        approaching[[*ENERGY_OVER, AT_LIMIT]] = True
        distance = np.linspace(0.6, 0.005, samples) + 0.1 * j
        limit = CONFIG.limits.energy_safe + CONFIG.limits.energy_slope * np.maximum(distance - 0.1, 0)
        energy = limit * rng.uniform(0.0, 0.9, samples)
        energy[list(ENERGY_OVER)] = limit[list(ENERGY_OVER)] * (1.5 + j)
        energy[AT_LIMIT] = limit[AT_LIMIT]
        for name, values in (("approach_distance", distance), ("approach_energy_limit", limit),
                             ("approach_energy", energy), ("approach_link", rng.integers(1, 7, samples)),
                             ("approach_s", rng.uniform(0, 1, samples))):
            a[name][:, j] = np.where(approaching, values, np.nan)
    for j, link, start, length in CONTACTS:
        k = np.arange(start, start + length)
        a["contact_force"][k, j, link] = f_safe * np.where(k % 2, 1.4, 0.6) * (1 if j == 0 else -1)
        a["contact_distance"][k, j, link] = rng.uniform(0, CONFIG.human.radius, length)
    a["contact_force"][CONTACTS[0][2] + 1, 0, CONTACTS[0][1]] = f_safe
    if diverged_at is not None:
        for spec in trace.fields:
            if spec.dtype == "float64":
                a[spec.name][diverged_at:] = np.nan
        trace.status = "diverged"
    trace.goal_reached = seed % 2 == 0
    return trace


def synthetic_scenario() -> Scenario:
    """The scenario of ``synthetic_trace``: its start, goal and obstacles."""
    return Scenario(Q0, GOAL, OBSTACLES)
