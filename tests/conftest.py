"""Shared fixtures: the paper's robot (loaded once), a Pinocchio workspace, a seeded rng."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeqp_cli import Config, load_config, load_robot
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


#: Robots of the capsule tests, by name: a RobotConfig whose links have radii > 0 (another robot is one more
#: entry). The paper's robot with the radii of its URDF's link cylinders (0.05 m) around 0.01 m, and a wire
#: link at the tip, so that a robot mixing capsules and wire links is covered; and the UR5 preset (configs/ur5.yaml),
#: whose radii cover its collision meshes.
CAPSULE_ROBOTS = {"paper": RobotConfig(radii=(0.06, 0.05, 0.05, 0.04, 0.04, 0.0)),
                  "ur5": load_config(Path(__file__).resolve().parent.parent / "configs" / "ur5.yaml").robot}


@pytest.fixture(scope="session", params=sorted(CAPSULE_ROBOTS))
def capsule_robot(request):
    """Each robot of CAPSULE_ROBOTS, loaded once."""
    return load_robot(CAPSULE_ROBOTS[request.param])


@pytest.fixture
def capsule_state(capsule_robot, rng):
    """Sampler of states of ``capsule_robot`` drawn from ``rng``.

    ``capsule_state(speed=1.0)`` returns its ``compute_state`` at q uniform within the joint limits
    (clipped to [-pi, pi]) and dq normal with standard deviation ``speed`` [rad/s].
    """
    from safeqp_cli.robot import compute_state

    model, data = capsule_robot.model, capsule_robot.create_data()
    lower = np.maximum(model.lowerPositionLimit, -np.pi)
    upper = np.minimum(model.upperPositionLimit, np.pi)

    def sample(speed: float = 1.0):
        return compute_state(capsule_robot, data, rng.uniform(lower, upper), rng.normal(0.0, speed, model.nv))

    return sample


@pytest.fixture(scope="session")
def body_point_jacobian_fd():
    """``body_point_jacobian_fd(robot, q, link, point)``: the Jacobian [m/rad], (3, nv), of ``point`` (world [m]
    at q) held fixed in the body that carries ``link`` (0-based; ``RobotModel.link_body_points``), by central
    differences of its world position in q (step 1e-6 rad: O(h^2) truncation plus ~1e-16/h rounding, ~1e-9 m/rad)."""
    import pinocchio as pin

    step = 1e-6

    def jacobian(robot, q, link, point):
        model, data = robot.model, robot.create_data()
        joint = model.frames[robot.point_frames[robot.link_body_points[link]]].parentJoint
        pin.forwardKinematics(model, data, q)
        local = data.oMi[joint].actInv(np.asarray(point, dtype=float))
        columns = []
        for e in np.eye(model.nv):
            ends = []
            for sign in (1.0, -1.0):
                pin.forwardKinematics(model, data, pin.integrate(model, q, sign * step * e))
                ends.append(data.oMi[joint].act(local))
            columns.append((ends[0] - ends[1]) / (2 * step))
        return np.column_stack(columns)

    return jacobian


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


@pytest.fixture
def random_wire_point(rng):
    """Sampler of a random interior point of a random link (2..L) of a state's wire.

    ``random_wire_point(state)`` returns (link 0-based, point [m] (3,), unit direction (3,)):
    an obstacle at ``point + r * direction`` is at distance about r from that link's axis.
    ``random_wire_point(state, capsule=True)`` draws among the links 2..L of radius > 0 only.
    """
    from safeqp_cli.geometry import points_at

    def sample(state, capsule: bool = False) -> tuple[int, np.ndarray, np.ndarray]:
        links = [i for i in range(1, len(state.points) - 1) if not capsule or state.radii[i] > 0]
        link = int(links[rng.integers(0, len(links))])
        point = points_at(state.points[link : link + 2], np.array([rng.uniform(0.1, 0.9)]))[0]
        direction = rng.normal(size=3)
        return link, point, direction / np.linalg.norm(direction)

    return sample


# ----------------------------------------------------------------------------- CLI, store, search, study
# Fixtures of tests/test_cli.py, test_store.py, test_scenarios.py and test_study.py: small studies that
# run in a fraction of a second, and an HDF5 dump for comparing result files.

#: Start and goal of configs/quick.yaml [rad], [m].
QUICK_Q0 = (1.578662, 2.06186, -0.095958, -1.745759, 0.829282, 2.577516)
QUICK_GOAL = (-1.667532, -0.327314, 0.220748)
#: Duration of the small explicit studies [s]: 151 samples at the paper's dt = 0.002 s.
SHORT_DURATION = 0.3
#: Where the obstacles of ``wire_scenarios`` sit on the free motion: (sample, link, s) per obstacle.
WIRE_PLACEMENTS = (((50, 6, 0.5),), ((100, 4, 0.3), (120, 3, 0.7)), ())


@pytest.fixture(scope="session")
def wire_scenarios(robot):
    """Three explicit scenarios (configs/quick.yaml's start and goal) with 1, 2 and 0 obstacles.

    Every obstacle is a point of the free motion's wire within SHORT_DURATION (WIRE_PLACEMENTS), so
    the robot touches it. Returned as plain lists, ready for a YAML ``scenarios.explicit``.
    """
    from safeqp_cli import Scenario, simulate
    from safeqp_cli.config import with_overrides
    from safeqp_cli.robot import wire_points

    config = with_overrides(Config(), "simulation", duration=SHORT_DURATION)
    free = simulate(config, Scenario(QUICK_Q0, QUICK_GOAL), with_constraints=False, robot=robot)
    data = robot.create_data()

    def on_wire(sample: int, link: int, s: float) -> list[float]:
        p = wire_points(robot, data, free.q[sample])
        return [float(x) for x in p[link - 1] + s * (p[link] - p[link - 1])]

    return [
        {"q0": list(QUICK_Q0), "goal": list(QUICK_GOAL), "obstacles": [on_wire(*place) for place in places]}
        for places in WIRE_PLACEMENTS
    ]


@pytest.fixture(scope="session")
def write_config():
    """Writer of small YAML configs.

    ``write_config(path, duration=SHORT_DURATION, explicit=None, sections=None, **scenarios)`` writes
    ``simulation.duration``, the ``scenarios`` keys given (and ``explicit`` if not None) and any other
    ``sections`` (a dict of section -> keys) to ``path`` and returns ``path``.
    """
    import yaml

    def write(path, duration=SHORT_DURATION, explicit=None, sections=None, **scenarios):
        doc = {"simulation": {"duration": duration}}
        for name, keys in (sections or {}).items():
            doc[name] = {**doc.get(name, {}), **keys}
        if explicit is not None:
            scenarios["explicit"] = explicit
        if scenarios:
            doc["scenarios"] = scenarios
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path

    return write


@pytest.fixture(scope="session")
def h5_dump():
    """``h5_dump(path)``: {name: value} of every dataset of an HDF5 file, and {name: attrs} of every object."""
    import h5py

    def dump(path):
        datasets, attrs = {}, {}
        with h5py.File(path, "r") as f:
            attrs["/"] = dict(f.attrs)

            def visit(name, obj):
                attrs[name] = dict(obj.attrs)
                if isinstance(obj, h5py.Dataset):
                    datasets[name] = obj[()]

            f.visititems(visit)
        return datasets, attrs

    return dump


@pytest.fixture(scope="session")
def assert_same_datasets():
    """``assert_same_datasets(a, b)``: the two {name: value} dumps hold the same names and bitwise equal values."""

    def check(a: dict, b: dict) -> None:
        assert sorted(a) == sorted(b)
        for name in a:
            x, y = a[name], b[name]
            if isinstance(x, np.ndarray):
                assert isinstance(y, np.ndarray), name
                assert (x.dtype, x.shape) == (y.dtype, y.shape), name
                assert x.tobytes() == y.tobytes(), name
            else:
                assert type(x) is type(y) and x == y, name

    return check


@pytest.fixture
def safety_context(robot, data):
    """Builder of ``safety.SafetyContext`` objects of the paper robot, with a predictor.

    ``safety_context(state, obstacles, config=Config(), tau_ref=None, model=None)`` measures ``state`` against
    ``obstacles`` (K, 3) [m]; the pose at the end of the step is predicted under the torque ``tau_ref``
    [N m] (gravity compensation g(q) by default) with the robot ``model`` (the paper's by default).
    """
    from functools import partial

    from safeqp_cli.safety import measure_step, predict_pose

    def build(state, obstacles, config=None, tau_ref=None, model=None):
        config = config or Config()
        tau = state.gravity if tau_ref is None else np.asarray(tau_ref, dtype=float)
        predictor = partial(predict_pose, robot, data, tau=tau) if model is None else \
            partial(predict_pose, model, model.create_data(), tau=tau)
        return measure_step(state, np.asarray(obstacles, dtype=float).reshape(-1, 3), config, predictor)

    return build
