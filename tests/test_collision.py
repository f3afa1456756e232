"""Covering radii of a robot's collision geometry: the presets' robot.radii are those of their meshes."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from safeqp_cli import load_config, load_robot
from safeqp_cli.collision import _points, covering_radii, placed_geometry, rigid_bodies
from safeqp_cli.packages import package_roots, resolve_package_url

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
#: The presets round the computed radii up to the mm [m].
ROUNDING = 1e-3
#: Slack of the brute-force cover check: floating-point distances of metre-sized geometry [m].
COVER_TOL = 1e-9


def _preset(name):
    config = load_config(CONFIGS / f"{name}.yaml")
    robot = load_robot(config.robot)
    urdf = resolve_package_url(config.robot.urdf)
    return config, robot, urdf, [str(package_roots("example-robot-data")[0].parent)]


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_preset_radii_are_the_covering_radii_rounded_up_to_the_mm(name):
    config, robot, urdf, dirs = _preset(name)
    computed = covering_radii(robot, urdf, dirs)
    stored = np.array(config.robot.link_radii)
    assert np.all(stored >= computed) and np.all(stored < computed + ROUNDING), (stored, computed)


def test_every_mesh_point_of_a_body_that_carries_a_link_lies_in_one_of_its_capsules():
    """Brute force on the UR5: every collision point of a body in which some link is fixed is within r_i of such a
    link i's segment (the union of capsules holds the geometry), and the radii are as small as that allows."""
    _, robot, urdf, dirs = _preset("ur5")
    radii = covering_radii(robot, urdf, dirs)
    model = robot.model
    data, geometry, gdata = placed_geometry(robot, urdf, dirs)
    ends = [data.oMf[f].translation for f in robot.point_frames]
    fixed = [set(rigid_bodies(model, robot.point_frames[i], robot.point_frames[i + 1])) for i in range(robot.n_links)]
    tight = np.zeros(robot.n_links, dtype=bool)
    for k, obj in enumerate(geometry.geometryObjects):
        links = [i for i in range(robot.n_links) if obj.parentJoint in fixed[i]]
        if not links:
            continue
        points, pad = _points(obj.geometry, gdata.oMg[k])
        for p in points:
            gaps = []
            for i in links:
                a, b = ends[i], ends[i + 1]
                s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
                gaps.append(np.linalg.norm(p - (a + s * (b - a))) + pad - radii[i])
            assert min(gaps) <= COVER_TOL
            tight[links[int(np.argmin(gaps))]] |= abs(min(gaps)) <= COVER_TOL
    assert tight.all()  # each radius is reached by some point: none is larger than needed


def test_primitive_geometry_gives_its_farthest_points():
    """A box by its 8 corners, a sphere by its centre and radius, a cylinder by its rims: the farthest distance
    from a segment through the origin along z is then exact (to the rim's sampling for the cylinder)."""
    at = pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0]))
    corners, pad = _points(coal.Box(0.2, 0.4, 0.6), at)
    assert pad == 0 and len(corners) == 8 and \
        np.isclose(np.abs(corners - at.translation).max(axis=0), [0.1, 0.2, 0.3]).all()
    centre, pad = _points(coal.Sphere(0.05), at)
    assert pad == 0.05 and np.allclose(centre, [[0.3, 0, 0]])
    rims, pad = _points(coal.Cylinder(0.1, 0.4), at)
    farthest = np.linalg.norm(rims[:, :2], axis=1).max()
    assert pad == 0 and np.isclose(farthest, 0.4, rtol=1e-12) and np.isclose(np.abs(rims[:, 2]).max(), 0.2)
