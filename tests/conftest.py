"""Shared fixtures: the paper's robot (loaded once), a Pinocchio workspace, a seeded rng."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli import Config, load_robot
from safeqp_cli.config import Friction, RobotConfig

#: Seed of every random test: failures are reproducible.
SEED = 20240611


@pytest.fixture(scope="session")
def robot():
    """The paper's Appendix E robot with the default (paper) configuration."""
    return load_robot(Config().robot)


@pytest.fixture(scope="session")
def frictionless_robot():
    """The paper's robot with all joint friction set to zero (for conservation checks)."""
    return load_robot(RobotConfig(friction=Friction(viscous=(0.0,) * 6, coulomb=(0.0,) * 6)))


@pytest.fixture
def data(robot):
    """A fresh Pinocchio workspace of the paper robot."""
    return robot.create_data()


@pytest.fixture
def rng():
    """A seeded generator, fresh for every test."""
    return np.random.default_rng(SEED)


@pytest.fixture
def random_state(rng):
    """Sampler of random states drawn from ``rng``.

    ``random_state(speed=1.0)`` returns (q, dq): q uniform in [-pi, pi]^6 and dq normal with
    standard deviation ``speed`` [rad/s].
    """

    def sample(speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        return rng.uniform(-np.pi, np.pi, 6), rng.normal(0.0, speed, 6)

    return sample
