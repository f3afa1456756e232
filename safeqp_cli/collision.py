"""Capsule radii that cover a robot's collision geometry, for the presets' ``robot.radii``.

A link p_i -> p_{i+1} is fixed in every body in which both its ends stay put (``rigid_bodies``): the
body that carries it and, for a segment on a joint's axis, the body beyond that joint too. Each point
of a body's collision geometry (the URDF's <collision> elements, loaded by Pinocchio with coal) goes
to the nearest link fixed in that body, and a link's covering radius [m] is the largest distance of
its points: the union of the capsules then holds the geometry of every body that carries a link, so
a capsule distance never exceeds the true one there (bodies that carry no link, such as the base,
are not covered). Meshes count by their vertices; a box by its
corners, a sphere, cylinder or capsule by its exact farthest points (centre distance plus radius, or
the rims). Geometry is placed at q = neutral: a rigid segment and its body do not move relative to
each other.
"""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from .robot import RIGID_TOL, RobotModel, check_configurations

#: Points per rim of a cylinder when its farthest point from a segment is sought [-]: the rim's
#: farthest point is then found to within radius (1 - cos(pi / RIM_POINTS)), 0.05 % of the radius.
RIM_POINTS = 128


def rigid_bodies(model: pin.Model, frame_a: int, frame_b: int) -> list[int]:
    """Joints (body ids) in whose frame both frames' origins stay put over ``check_configurations``."""
    data, poses = model.createData(), []
    for q in check_configurations(model):
        pin.framesForwardKinematics(model, data, q)
        ends = (data.oMf[frame_a].translation.copy(), data.oMf[frame_b].translation.copy())
        poses.append([np.concatenate([data.oMi[j].actInv(p) for p in ends]) for j in range(model.njoints)])
    first = poses[0]
    return [j for j in range(1, model.njoints)
            if max(float(np.abs(pose[j] - first[j]).max()) for pose in poses) <= RIGID_TOL]


def _points(geometry, placement: pin.SE3) -> tuple[np.ndarray, float]:
    """World points of a geometry whose distance plus the returned pad bounds its farthest point [m]."""
    if isinstance(geometry, coal.Box):
        half = np.array(geometry.halfSide)
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
        pad = 0.0
    elif isinstance(geometry, coal.Sphere):
        local, pad = np.zeros((1, 3)), float(geometry.radius)
    elif isinstance(geometry, (coal.Cylinder, coal.Capsule)):
        angle = np.linspace(0.0, 2 * np.pi, RIM_POINTS, endpoint=False)
        rim = np.c_[np.cos(angle), np.sin(angle)]
        rim_radius = geometry.radius if isinstance(geometry, coal.Cylinder) else 0.0
        local = np.vstack([np.c_[rim_radius * rim, np.full(RIM_POINTS, z)]
                           for z in (-geometry.halfLength, geometry.halfLength)])
        pad = 0.0 if isinstance(geometry, coal.Cylinder) else float(geometry.radius)
    else:
        local, pad = np.array(geometry.vertices()), 0.0
    return local @ placement.rotation.T + placement.translation, pad


def placed_geometry(robot: RobotModel, urdf: str | Path, package_dirs: list[str]):
    """(data, GeometryModel, GeometryData) of the URDF's collision geometry placed at q = neutral (world frame)."""
    model, data = robot.model, robot.create_data()
    geometry = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=package_dirs)
    geometry_data = geometry.createData()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
    return data, geometry, geometry_data


def covering_radii(robot: RobotModel, urdf: str | Path, package_dirs: list[str]) -> np.ndarray:
    """Per link, (N,) [m]: the largest distance from the link's segment of the collision points assigned to it
    (each point of a body's geometry to the nearest link fixed in that body).

    ``urdf`` is the robot's URDF file (the one ``robot`` was built from; locked joints are fine: their
    bodies' geometry moves to the body they are fixed to), ``package_dirs`` the folders that hold the
    packages its meshes name (package://NAME/... resolves in FOLDER/NAME). A link with no collision
    geometry in its bodies gets 0 (the wire).
    """
    model = robot.model
    data, geometry, geometry_data = placed_geometry(robot, urdf, package_dirs)
    frames = robot.point_frames
    segments = [(data.oMf[frames[i]].translation, data.oMf[frames[i + 1]].translation) for i in range(robot.n_links)]
    fixed_in = [set(rigid_bodies(model, frames[i], frames[i + 1])) for i in range(robot.n_links)]
    radii = np.zeros(robot.n_links)
    for k, obj in enumerate(geometry.geometryObjects):
        links = [i for i in range(robot.n_links) if obj.parentJoint in fixed_in[i]]
        if not links:
            continue
        points, pad = _points(obj.geometry, geometry_data.oMg[k])
        distances = np.array([_distances(points, *segments[i]) for i in links]) + pad  # (links, points)
        nearest = distances.argmin(axis=0)
        for j, i in enumerate(links):
            if np.any(nearest == j):
                radii[i] = max(radii[i], float(distances[j, nearest == j].max()))
    return radii


def _distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each point, (P, 3), from the segment a -> b [m], (P,)."""
    edge = b - a
    s = np.clip((points - a) @ edge / (edge @ edge), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * edge), axis=1)
