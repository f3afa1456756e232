"""Robot model: Pinocchio model, the links, point Jacobians and dynamics terms.

The robot is a chain of points p_1..p_{N+1} (frame origins named in the config,
``robot.points``); link i is the capsule of radius r_i (``robot.radii``) around the
segment p_i -> p_{i+1}, whose two ends must be fixed in one body (checked at load);
radius 0 is the paper's wire. Every kinematic and dynamic quantity comes from
Pinocchio. ``RobotModel`` is constant; the Pinocchio ``Data`` workspace is passed in
by the caller, as Pinocchio does.
"""

from __future__ import annotations

import re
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
        radii: capsule radius r_i of each link [m], (N,); 0 is a wire link.
        capsules: whether any radius is > 0 (else every computation is the wire's, as without radii).
        link_body_points: for each link, the index (i or i + 1) of the end point whose frame's body
            carries the link: that frame's angular Jacobian is the link's, (N,) int.
        viscous: D_v per joint [N m s/rad].
        coulomb: D_s per joint [N m].
        lower_triangle: indices of the strictly lower triangle of an (nv, nv) matrix, or None
            when this Pinocchio fills both triangles of M and M^-1 (checked once at load).
        urdf: the URDF text the model was built from, as read (run files store it, so that the robot a
            run was simulated with is known and rebuilt from the file alone).
    """

    model: pin.Model
    point_frames: tuple[int, ...]
    point_names: tuple[str, ...]
    torque_limit: np.ndarray
    radii: tuple[float, ...]
    capsules: bool
    link_body_points: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    lower_triangle: tuple[np.ndarray, np.ndarray] | None
    urdf: str = ""

    @property
    def nv(self) -> int:
        """Number of joint velocities."""
        return self.model.nv

    @property
    def n_links(self) -> int:
        """Number of links (points - 1)."""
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
        joints = [(model.names[j], limits[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]])
                  for j in range(1, model.njoints)]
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


#: A link's end moves by less than this [m] in the frame of the body carrying its other end, over every
#: configuration of the check: it is fixed in that body. Frame positions are exact up to rounding (~1e-15 m
#: on a robot of metres), and an end that is not fixed moves by the length of a lever times a joint's turn.
RIGID_TOL = 1e-9
#: A link shorter than this [m] has no axis direction: refused. Far above the rounding of frame positions,
#: far below any real link.
MIN_LINK_LENGTH = 1e-6
#: The rigidity check poses q = neutral and this many configurations drawn uniformly within the joint limits
#: (limits wider than a turn about neutral, or none, clipped to one turn) from a fixed seed: a point not fixed
#: in a body moves there at every configuration but a set of measure zero.
RIGID_CHECK_POSES = 8
RIGID_CHECK_SEED = 0


def joint_intervals(model: pin.Model, half_width: float,
                    centre: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) per joint [rad, or m for a prismatic joint], (nq,) each: the URDF's position limits cut to
    ``centre`` +- ``half_width``.

    The limits alone where they lie entirely outside that window; ``centre`` +- ``half_width`` for a joint
    without usable limits (not finite, or lower >= upper, as Pinocchio reads a revolute joint without <limit>).
    """
    lower, upper = np.array(model.lowerPositionLimit, float), np.array(model.upperPositionLimit, float)
    centre = np.broadcast_to(np.asarray(centre, float), lower.shape)
    usable = np.isfinite(lower) & np.isfinite(upper) & (lower < upper)
    lo = np.where(usable, np.maximum(lower, centre - half_width), centre - half_width)
    hi = np.where(usable, np.minimum(upper, centre + half_width), centre + half_width)
    empty = lo >= hi
    return np.where(empty, lower, lo), np.where(empty, upper, hi)


def check_configurations(model: pin.Model) -> list[np.ndarray]:
    """q = neutral and RIGID_CHECK_POSES seeded configurations within the joint limits, cut to neutral +- pi.

    Every joint has one coordinate (continuous joints are read as revolute, multi-coordinate ones refused).
    """
    rng = np.random.default_rng(RIGID_CHECK_SEED)
    neutral = pin.neutral(model)
    lower, upper = joint_intervals(model, np.pi, neutral)
    return [neutral] + [rng.uniform(lower, upper) for _ in range(RIGID_CHECK_POSES)]


def _link_bodies(model: pin.Model, frames: list[int], names: tuple[str, ...], source: Path) -> np.ndarray:
    """For each link p_i -> p_{i+1}, the end (i or i + 1) whose body carries it; refuses a link of zero length
    or whose ends are not fixed in one body (``RobotModelError`` naming robot.points, the frames and why).

    p_{i+1} is fixed in the body carrying p_i when its position in that body's frame is the same at every
    configuration of ``check_configurations`` (to RIGID_TOL), or p_i in the body carrying p_{i+1}. Where
    both hold (a segment on a joint's axis is fixed in the bodies on either side: links 2 and 4 of the
    paper's robot lie on the axes of joints 3 and 5), the body nearer the base carries the link (the
    smaller joint index: Pinocchio numbers a parent before its children), in whichever order the points
    are listed: a URDF link's geometry runs from its joint to its child joints' origins. The choice
    matters to a capsule only: the two bodies differ by the spin about the axis, which moves the surface.
    """
    data = model.createData()
    joints = [model.frames[f].parentJoint for f in frames]
    relative, lengths = [], None
    for q in check_configurations(model):
        pin.framesForwardKinematics(model, data, q)
        world = [data.oMf[f].translation.copy() for f in frames]
        if lengths is None:  # q = neutral
            lengths = [float(np.linalg.norm(b - a)) for a, b in zip(world, world[1:])]
        # Per link: p_{i+1} in the frame of p_i's body, and p_i in the frame of p_{i+1}'s body [m].
        relative.append([(data.oMi[joints[i]].actInv(world[i + 1]), data.oMi[joints[i + 1]].actInv(world[i]))
                         for i in range(len(frames) - 1)])
    carriers = []
    for i, length in enumerate(lengths):
        link = f"link {i + 1} (frame '{names[i]}' -> frame '{names[i + 1]}' of {source})"
        if length < MIN_LINK_LENGTH:
            raise RobotModelError(f"robot.points: {link} has zero length ({length:.3g} m at q = neutral): a link "
                                  f"needs two end points at least {MIN_LINK_LENGTH:g} m apart")
        moves = [max(float(np.linalg.norm(pose[i][end] - relative[0][i][end])) for pose in relative) for end in (0, 1)]
        # moves[0]: p_{i+1} in the body of p_i (end i carries it), moves[1]: p_i in the body of p_{i+1}.
        fixed = [end for end, moved in zip((i, i + 1), moves) if moved <= RIGID_TOL]
        if fixed:
            carriers.append(min(fixed, key=lambda end: joints[end]))
        else:
            bodies = (model.names[joints[i]], model.names[joints[i + 1]])
            raise RobotModelError(
                f"robot.points: {link} is not fixed in one body: '{names[i + 1]}' moves by up to {moves[0]:.3g} m in "
                f"the frame of the body of joint '{bodies[0]}' (carrying '{names[i]}'), and '{names[i]}' by up to "
                f"{moves[1]:.3g} m in that of joint '{bodies[1]}', over {len(relative)} configurations within the "
                f"joint limits; list the frames between them in robot.points"
            )
    return np.array(carriers, dtype=int)


def load_robot(cfg: RobotConfig, urdf: str | None = None) -> RobotModel:
    """Build the Pinocchio model of ``cfg.urdf`` and check it against the config.

    ``urdf``: the URDF text to build from instead of reading ``cfg.urdf`` (a run file's stored
    ``RobotModel.urdf``); messages then name ``cfg.urdf`` as stored.
    """
    if urdf is not None:
        path, text = Path(f"{cfg.urdf} (as stored)"), urdf
    else:
        path = _urdf_path(cfg)
        if path.is_dir():
            raise RobotModelError(f"{path}: a folder, not a URDF file (robot.urdf)")
        if not path.is_file():
            raise RobotModelError(f"{path}: URDF file not found (robot.urdf)")
        try:
            text = _urdf_text(path.read_bytes(), path)
        except OSError as exc:
            raise RobotModelError(f"{path}: cannot read it ({exc.strerror})") from None
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise RobotModelError(f"{path}: not a readable XML file ({exc})") from None
    try:
        model = pin.buildModelFromXML(_revolute_continuous_joints(root, path))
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
    joints = f"{model.nv} joints" + (" once robot.locked_joints are locked" if cfg.locked_joints else "")
    for key, values in (("viscous", cfg.friction.viscous), ("coulomb", cfg.friction.coulomb)):
        if len(values) != model.nv:
            given = f"{len(values)} values given" if key in cfg.friction.model_fields_set else \
                f"the default's {len(values)} values (the paper arm's) apply"
            raise RobotModelError(f"robot.friction.{key}: {given}, but {path} has {joints}; give one per joint")
    radii = tuple(float(r) for r in cfg.link_radii)
    return RobotModel(
        model=model,
        point_frames=tuple(frames),
        point_names=tuple(cfg.points),
        torque_limit=_torque_limits(cfg, model, path),
        radii=radii,
        capsules=any(r > 0 for r in radii),
        link_body_points=_link_bodies(model, frames, tuple(cfg.points), path),
        viscous=np.array(cfg.friction.viscous, dtype=float),
        coulomb=np.array(cfg.friction.coulomb, dtype=float),
        lower_triangle=None if _fills_both_triangles(model) else np.tril_indices(model.nv, -1),
        urdf=text,
    )


#: The encoding named by an XML declaration at the start of a file (after a UTF-8 byte-order mark).
_DECLARED_ENCODING = re.compile(rb"""^(?:\xef\xbb\xbf)?\s*<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._-]+)["']""")


def _urdf_text(data: bytes, source: Path) -> str:
    """The text of a URDF file's bytes, decoded as XML does: UTF-16 by its byte-order mark, else in the encoding
    its declaration names, else UTF-8. Line ends are kept as they are, so the text's UTF-8 bytes are the
    file's for a UTF-8 file."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        encoding = "utf-16"
    else:
        declared = _DECLARED_ENCODING.match(data)
        encoding = declared.group(1).decode("ascii") if declared else "utf-8"
        if encoding.lower().replace("_", "-") in ("utf-8", "utf8"):
            encoding = "utf-8-sig"  # a byte-order mark is not part of the text
    try:
        return data.decode(encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise RobotModelError(f"{source}: not a readable XML file (not {encoding.removesuffix('-sig')} text: "
                              f"{exc})") from None


def _urdf_path(cfg: RobotConfig) -> Path:
    """The file ``cfg.urdf`` names: a path, or a package:// URL resolved to its installed file."""
    if not is_package_url(cfg.urdf):
        return Path(cfg.urdf)
    try:
        return resolve_package_url(cfg.urdf)
    except PackageNotFound as exc:
        raise RobotModelError(f"robot.urdf: {exc}") from None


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
        radii: the capsule radius of each link [m] (``RobotModel.radii``), None when every link has
            radius 0: the geometry is then the wire's, computed exactly as without radii.
        angular_jacobians: J_w of each link's body, rows 3..5 of the LOCAL_WORLD_ALIGNED frame Jacobian
            of its ``RobotModel.link_body_points`` end: omega = J_w dq in world axes [1], (N, 3, nv);
            None when ``radii`` is None (a wire link's points do not need it).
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
    radii: tuple[float, ...] | None = None
    angular_jacobians: np.ndarray | None = None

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


def _point_terms(robot: RobotModel, data: pin.Data, dq: np.ndarray, wire: bool = True) -> tuple:
    """The link end points' fields of ``RobotState`` (all points, or the end point alone without ``wire``),
    in field order (points .. angular_jacobians), from joint Jacobians already computed in ``data``.

    Frame Jacobians are read in the LOCAL_WORLD_ALIGNED frame (velocity of the frame origin, world axes),
    never WORLD (velocity of the point at the world origin). The links' angular Jacobians are read only
    when some link has a radius: a wire link needs none.
    """
    model = robot.model
    frames = robot.point_frames if wire else robot.point_frames[-1:]
    # updateFramePlacement refreshes oMf of just the frames used, and returns it.
    points = np.array([pin.updateFramePlacement(model, data, f).translation for f in frames])
    jac6 = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames])
    jacobians = jac6[:, :3]
    if robot.capsules and wire:
        return points, jacobians, jacobians @ dq, jac6[-1, 3:], robot.radii, jac6[robot.link_body_points, 3:]
    return points, jacobians, jacobians @ dq, jac6[-1, 3:], None, None


def compute_state(
    robot: RobotModel, data: pin.Data, q: np.ndarray, dq: np.ndarray, wire: bool = True
) -> RobotState:
    """Evaluate every quantity of ``RobotState`` at (q, dq) with Pinocchio.

    One ``computeAllTerms`` pass fills M, nle, g and the joint Jacobians; the points' frame
    Jacobians are read from it (``_point_terms``: LOCAL_WORLD_ALIGNED).
    With ``wire=False`` only the end point is evaluated.
    """
    model = robot.model
    try:
        pin.computeAllTerms(model, data, q, dq)
    except (RuntimeError, ValueError):
        # Sized only when Pinocchio refuses (not on every step); its own message names its C++ source file.
        if np.size(q) != model.nq or np.size(dq) != model.nv:
            raise ValueError(f"q has {np.size(q)} value(s) and dq {np.size(dq)}; the robot has nq = {model.nq} and "
                             f"nv = {model.nv}") from None
        raise
    lower = robot.lower_triangle
    # Positional: the per-step constructor call, cheaper than keywords.
    return RobotState(q, dq, _symmetric(data.M, lower), _symmetric(pin.computeMinverse(model, data, q), lower),
                      data.nle.copy(), data.g.copy(), robot.friction(dq), *_point_terms(robot, data, dq, wire))


def pose_state(robot: RobotModel, data: pin.Data, q: np.ndarray, dq: np.ndarray) -> RobotState:
    """The link end points, their Jacobians and velocities and M^-1 at (q, dq): what rows built at a
    predicted pose read. M, C dq + g, g and friction are NaN (not computed: a third of the cost).

    Jacobians: the LOCAL_WORLD_ALIGNED frame Jacobians, as ``compute_state``.
    """
    model = robot.model
    pin.computeJointJacobians(model, data, q)
    unknown = np.full(model.nv, np.nan)
    return RobotState(q, dq, np.full((model.nv, model.nv), np.nan),
                      _symmetric(pin.computeMinverse(model, data, q), robot.lower_triangle),
                      unknown, unknown, unknown, *_point_terms(robot, data, dq))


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
