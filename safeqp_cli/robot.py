"""Robot model: Pinocchio model, wire points, point Jacobians and dynamics terms.

The robot is a chain of wire points p_1..p_{N+1} (frame origins named in the
config); link i is the segment p_i -> p_{i+1}. Every kinematic and dynamic
quantity comes from Pinocchio. ``RobotModel`` is constant; the Pinocchio ``Data``
workspace is passed in by the caller, as Pinocchio does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from .config import RobotConfig
from .packages import PackageNotFound, is_package_url, resolve_package_url


class RobotModelError(ValueError):
    """The URDF or its pairing with the config is unusable; the message says why."""


@dataclass(frozen=True)
class RobotModel:
    """Constant robot description.

    Attributes:
        model: Pinocchio model (gravity set from the config).
        point_frames: frame ids of the wire points p_1..p_{N+1}.
        point_names: their frame names.
        torque_limit: actuator limits tau_max [N m], (nv,): the config's, else the URDF's effort limits.
        viscous: D_v per joint [N m s/rad].
        coulomb: D_s per joint [N m].
        lower_triangle: indices of the strictly lower triangle of an (nv, nv) matrix, or None
            when this Pinocchio fills both triangles of M and M^-1 (checked once at load).
    """

    model: pin.Model
    point_frames: tuple[int, ...]
    point_names: tuple[str, ...]
    torque_limit: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    lower_triangle: tuple[np.ndarray, np.ndarray] | None

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self.model.nv

    @property
    def n_links(self) -> int:
        """Number of wire links (points - 1)."""
        return len(self.point_frames) - 1

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio workspace for this model."""
        return self.model.createData()

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Joint friction tau_D = D_v dq + D_s sign(dq) [N m] (paper eq. 29)."""
        return self.viscous * dq + self.coulomb * np.sign(dq)


def _check_inertias(model: pin.Model, source: Path) -> None:
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        name = model.names[jid]
        if not inertia.mass > 0:
            raise RobotModelError(f"{source}: body of joint '{name}' has mass {inertia.mass} kg; it must be > 0")
        eig = np.linalg.eigvalsh(inertia.inertia)
        if eig.min() <= 0:
            raise RobotModelError(
                f"{source}: body of joint '{name}' has a rotational inertia that is not positive definite "
                f"(eigenvalues {np.round(eig, 6).tolist()} kg m^2)"
            )


def _torque_limits(cfg: RobotConfig, model: pin.Model, source: Path) -> np.ndarray:
    """tau_max per joint [N m], (nv,): robot.torque_limit (one value, or one per joint), else the URDF's efforts."""
    if cfg.torque_limit is None:
        limits = np.array(model.effortLimit, dtype=float)
        joints = [(model.names[j], limits[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]]) for j in range(1, model.njoints)]
        bad = [name for name, values in joints if not np.all(np.isfinite(values) & (values > 0))]
        if bad:
            raise RobotModelError(f"robot.torque_limit: {source} gives no positive effort limit for joint(s) "
                                  f"{', '.join(bad)}; give robot.torque_limit (one value, or one per joint) [N m]")
        return limits
    if isinstance(cfg.torque_limit, tuple):
        if len(cfg.torque_limit) != model.nv:
            raise RobotModelError(f"robot.torque_limit: {len(cfg.torque_limit)} values given, but {source} has "
                                  f"{model.nv} joints")
        return np.array(cfg.torque_limit, dtype=float)
    return np.full(model.nv, float(cfg.torque_limit))


#: Position limits given to a continuous joint read as revolute [rad]: no limit in practice.
CONTINUOUS_LIMIT = 1e9
#: URDF joint types whose configuration is not one coordinate per velocity.
_MULTI_COORDINATE = ("floating", "planar")


def _revolute_continuous_joints(root: ElementTree.Element, source: Path) -> str:
    """The URDF text with every continuous joint made a revolute joint of limits +-CONTINUOUS_LIMIT.

    Pinocchio reads a continuous joint with two coordinates (cos, sin) per velocity; as a revolute joint its
    one coordinate is the angle, so q keeps one entry per joint (q and dq of the same size, as the traces,
    scenarios and integration q + dt dq + dt^2/2 ddq assume; for a one-coordinate joint that is what
    pin.integrate does) and the angle may grow past +-pi. Joints of several coordinates are refused.
    """
    for joint in root.iter("joint"):
        kind = joint.get("type")
        if kind in _MULTI_COORDINATE:
            raise RobotModelError(f"{source}: joint '{joint.get('name')}' is {kind}; safeqp simulates fixed-base arms "
                                  "of revolute, continuous and prismatic joints")
        if kind == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ElementTree.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", str(-CONTINUOUS_LIMIT))
            limit.set("upper", str(CONTINUOUS_LIMIT))
    return ElementTree.tostring(root, encoding="unicode")


def _locked(model: pin.Model, locked: dict[str, float], source: Path) -> pin.Model:
    """The model with ``locked`` joints fixed at their values (Pinocchio's reduced model); the frames stay."""
    if not locked:
        return model
    ids, reference = [], pin.neutral(model)
    for name, value in locked.items():
        if not model.existJointName(name):
            known = ", ".join(model.names[j] for j in range(1, model.njoints))
            raise RobotModelError(f"robot.locked_joints: joint '{name}' is not in {source}; its joints: {known}")
        jid = model.getJointId(name)
        if model.nqs[jid] != 1:
            raise RobotModelError(f"robot.locked_joints: joint '{name}' has {model.nqs[jid]} position coordinates; "
                                  "only one-coordinate joints (revolute, prismatic) can be locked at a value")
        lo, hi = model.lowerPositionLimit[model.idx_qs[jid]], model.upperPositionLimit[model.idx_qs[jid]]
        if lo < hi and not lo <= value <= hi:
            raise RobotModelError(f"robot.locked_joints: {name} = {value:g} is outside its limits [{lo:g}, {hi:g}]")
        ids.append(jid)
        reference[model.idx_qs[jid]] = value
    return pin.buildReducedModel(model, ids, reference)


def load_robot(cfg: RobotConfig) -> RobotModel:
    """Build the Pinocchio model of ``cfg.urdf`` and check it against the config."""
    if is_package_url(cfg.urdf):
        try:
            path = resolve_package_url(cfg.urdf)
        except PackageNotFound as exc:
            raise RobotModelError(f"robot.urdf: {exc}") from None
    else:
        path = Path(cfg.urdf)
    if not path.is_file():
        raise RobotModelError(f"{path}: URDF file not found (robot.urdf)")
    try:
        tree = ElementTree.parse(path)
    except (ElementTree.ParseError, OSError) as exc:
        raise RobotModelError(f"{path}: not a readable XML file ({exc})") from None
    try:
        model = pin.buildModelFromXML(_revolute_continuous_joints(tree.getroot(), path))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"{path}: Pinocchio cannot build a model from it ({exc})") from None
    model = _locked(model, cfg.locked_joints, path)
    if model.nv == 0:
        raise RobotModelError(f"{path}: the model has no movable joint")
    _check_inertias(model, path)
    model.gravity = pin.Motion(np.array(cfg.gravity, dtype=float), np.zeros(3))
    frames = []
    for name in cfg.points:
        # getFrameId returns an out-of-range id for an unknown name instead of raising.
        if not model.existFrame(name):
            known = sorted({f.name for f in model.frames} - {"universe"})
            raise RobotModelError(f"robot.points: frame '{name}' is not in {path}; frames there: {', '.join(known)}")
        frames.append(model.getFrameId(name))
    for key, values in (("viscous", cfg.friction.viscous), ("coulomb", cfg.friction.coulomb)):
        if len(values) != model.nv:
            raise RobotModelError(
                f"robot.friction.{key}: {len(values)} values given, but {path} has {model.nv} joints"
            )
    return RobotModel(
        model=model,
        point_frames=tuple(frames),
        point_names=tuple(cfg.points),
        torque_limit=_torque_limits(cfg, model, path),
        viscous=np.array(cfg.friction.viscous, dtype=float),
        coulomb=np.array(cfg.friction.coulomb, dtype=float),
        lower_triangle=None if _fills_both_triangles(model) else np.tril_indices(model.nv, -1),
    )


@dataclass
class RobotState:
    """Kinematics and dynamics of the robot at one state (q, dq).

    Attributes:
        q: joint positions [rad], (nv,).
        dq: joint velocities [rad/s], (nv,).
        mass_matrix: M(q), symmetric [kg m^2], (nv, nv).
        mass_matrix_inv: M(q)^-1, symmetric, (nv, nv).
        nonlinear: C(q, dq) dq + g(q) [N m], (nv,).
        gravity: g(q) [N m], (nv,).
        friction: tau_D(dq) [N m], (nv,).
        points: wire points p_i in world, ``oMf[i].translation`` [m], (P, 3); only the
            end point, (1, 3), when computed with ``wire=False``.
        point_jacobians: J_{i,v}: rows 0..2 of the LOCAL_WORLD_ALIGNED frame Jacobian
            of each of those points, i.e. d p_i/dt = J_{i,v} dq, world axes [m/rad], (P, 3, nv).
        point_velocities: d p_i/dt in world [m/s], (P, 3).
        ee_angular_jacobian: rows 3..5 of the end point's LOCAL_WORLD_ALIGNED Jacobian
            [1], (3, nv); used only by the paper-code spring option.
    """

    q: np.ndarray
    dq: np.ndarray
    mass_matrix: np.ndarray
    mass_matrix_inv: np.ndarray
    nonlinear: np.ndarray
    gravity: np.ndarray
    friction: np.ndarray
    points: np.ndarray
    point_jacobians: np.ndarray
    point_velocities: np.ndarray
    ee_angular_jacobian: np.ndarray

    @property
    def gamma(self) -> np.ndarray:
        """gamma = C dq + g + tau_D [N m] (paper eq. 22)."""
        return self.nonlinear + self.friction


def _fills_both_triangles(model: pin.Model) -> bool:
    """Whether computeAllTerms and computeMinverse return full symmetric matrices here.

    crba and computeMinverse are documented to fill the upper triangle only; recent
    Pinocchio versions fill both. One evaluation at a generic state tells which.
    """
    data = model.createData()
    q = np.linspace(0.3, 1.1, model.nq)
    pin.computeAllTerms(model, data, q, np.zeros(model.nv))
    mass, mass_inv = data.M.copy(), pin.computeMinverse(model, data, q).copy()
    lower = np.tril_indices(model.nv, -1)
    return all(np.array_equal(a, a.T) and np.any(a[lower] != 0) for a in (mass, mass_inv))


def _symmetric(a: np.ndarray, lower: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    out = a.copy()
    if lower is not None:
        out[lower] = a.T[lower]
    return out


def compute_state(
    robot: RobotModel, data: pin.Data, q: np.ndarray, dq: np.ndarray, wire: bool = True
) -> RobotState:
    """Evaluate every quantity of ``RobotState`` at (q, dq) with Pinocchio.

    One ``computeAllTerms`` pass fills M, nle, g and the joint Jacobians; frame
    Jacobians are read from it in the LOCAL_WORLD_ALIGNED frame (velocity of the
    frame origin, world axes), never WORLD (velocity of the point at the world origin).
    With ``wire=False`` only the end point is evaluated.
    """
    model = robot.model
    pin.computeAllTerms(model, data, q, dq)
    frames = robot.point_frames if wire else robot.point_frames[-1:]
    # updateFramePlacement refreshes oMf of just the frames used, and returns it.
    points = np.array([pin.updateFramePlacement(model, data, f).translation for f in frames])
    jac6 = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames])
    jacobians = jac6[:, :3]
    lower = robot.lower_triangle
    return RobotState(
        q=q,
        dq=dq,
        mass_matrix=_symmetric(data.M, lower),
        mass_matrix_inv=_symmetric(pin.computeMinverse(model, data, q), lower),
        nonlinear=data.nle.copy(),
        gravity=data.g.copy(),
        friction=robot.friction(dq),
        points=points,
        point_jacobians=jacobians,
        point_velocities=jacobians @ dq,
        ee_angular_jacobian=jac6[-1, 3:],
    )


def pose_state(robot: RobotModel, data: pin.Data, q: np.ndarray, dq: np.ndarray) -> RobotState:
    """The wire points, their Jacobians and velocities and M^-1 at (q, dq): what rows built at a
    predicted pose read. M, C dq + g, g and friction are NaN (not computed: a third of the cost).

    Jacobians: rows 0..2 of the LOCAL_WORLD_ALIGNED frame Jacobians, as ``compute_state``.
    """
    model = robot.model
    pin.computeJointJacobians(model, data, q)
    points = np.array([pin.updateFramePlacement(model, data, f).translation for f in robot.point_frames])
    jac6 = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in robot.point_frames])
    jacobians = jac6[:, :3]
    unknown = np.full(model.nv, np.nan)
    return RobotState(
        q=q, dq=dq, mass_matrix=np.full((model.nv, model.nv), np.nan),
        mass_matrix_inv=_symmetric(pin.computeMinverse(model, data, q), robot.lower_triangle),
        nonlinear=unknown, gravity=unknown, friction=unknown, points=points, point_jacobians=jacobians,
        point_velocities=jacobians @ dq, ee_angular_jacobian=jac6[-1, 3:],
    )


def end_point_terms(robot: RobotModel, data: pin.Data, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the task controller needs at q: the end point, its Jacobian and the gravity torque.

    Two cheap passes (``computeJointJacobians``, ``computeGeneralizedGravity``) instead of
    ``computeAllTerms``: free motion needs neither M nor the Coriolis terms.

    Returns:
        (p [m] (3,), J (6, nv), g [N m] (nv,)): ``oMf.translation`` of the last wire point, its
        LOCAL_WORLD_ALIGNED frame Jacobian (linear rows 0..2, angular rows 3..5, world axes) and g(q).
    """
    model, frame = robot.model, robot.point_frames[-1]
    pin.computeJointJacobians(model, data, q)
    position = pin.updateFramePlacement(model, data, frame).translation
    jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return position, jacobian, pin.computeGeneralizedGravity(model, data, q)


def forward_dynamics(robot: RobotModel, data: pin.Data, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """ddq = M(q)^-1 (tau - C(q, dq) dq - g(q)) [rad/s^2] by Pinocchio's ABA.

    ``tau`` [N m] is every joint torque but the Coriolis and gravity terms: actuators,
    contacts and minus friction, so that ddq = M^-1 (tau_act + tau_e - gamma) (paper eq. 19).
    """
    return pin.aba(robot.model, data, q, dq, tau).copy()


def end_effector_position(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """World position of the last wire point at q [m]."""
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.point_frames[-1]].translation.copy()


def wire_points(robot: RobotModel, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """World positions of all wire points at q [m], (P, 3)."""
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[f].translation for f in robot.point_frames])
