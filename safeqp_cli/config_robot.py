"""The robot and controller sections of a config: the URDF and its wire points, friction, the
impedance controller and the tasks added to it (part of ``config``'s interface).

SI units; angles in rad.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import Field, ValidationInfo, field_validator

from .config_base import _Options, _Section
from .packages import is_package_url

#: The robot shipped with safeqp (the paper's Appendix E manipulator).
DEFAULT_URDF = Path(__file__).resolve().parent.parent / "urdf" / "myrobot.urdf"

#: Wire points p1..p7 of the paper's robot: link frame origins, then the end-effector.
DEFAULT_POINTS = ("link01", "link02", "link03", "link04", "link05", "link06", "endeffector")


class Friction(_Section):
    """Joint friction tau_D = D_v dq + D_s sign(dq), per joint (paper eq. 29-31)."""

    viscous: tuple[float, ...] = Field(
        (0.24150, 0.37328) * 3, description="D_v, one per joint [N m s/rad]"
    )
    coulomb: tuple[float, ...] = Field(
        (0.31909, 0.18130) * 3, description="D_s, one per joint [N m]"
    )

    @field_validator("viscous", "coulomb")
    @classmethod
    def _non_negative(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(x < 0 for x in v):
            raise ValueError("friction coefficients must be >= 0")
        return v


class RobotConfig(_Section):
    """The robot model and its links: capsules around segments between frame origins (radius 0: the wire)."""

    urdf: Union[Path, str] = Field(
        DEFAULT_URDF,
        description="URDF file; relative paths resolve against the config file's folder; package://NAME/PATH "
        "against the installed package NAME (example-robot-data: pip install 'safeqp[robots]')",
    )
    points: tuple[str, ...] = Field(
        DEFAULT_POINTS,
        description="frames whose origins are the links' end points p1..pN+1 (link i is the segment p_i -> p_i+1, "
        "both ends fixed in one body)",
    )
    radii: Union[float, tuple[float, ...]] = Field(
        0.0,
        description="capsule radius of each link [m]: one value per link (N), or one value for every link; "
        "0 is the paper's wire",
    )
    torque_limit: Union[float, tuple[float, ...], None] = Field(
        None,
        description="actuator limits tau_max [N m]: one value for every joint, one value per joint, or null for "
        "the URDF's effort limits (urdf/myrobot.urdf: 320, the paper's)",
    )
    gravity: tuple[float, float, float] = Field((0.0, 0.0, -9.81), description="gravity in world [m/s^2]")
    friction: Friction = Friction()

    locked_joints: dict[str, float] = Field(
        {},
        description="joints held fixed at the given position [rad, or m for a prismatic joint], removed from the "
        "model (Pinocchio's reduced model), e.g. a Panda's fingers; {} locks none",
    )

    @field_validator("urdf", mode="before")
    @classmethod
    def _path_or_package(cls, v: object) -> object:
        # package://NAME/PATH stays text (a Path would fold its "//"); everything else is a path.
        return v if is_package_url(v) else Path(v) if isinstance(v, str) else v

    @field_validator("torque_limit")
    @classmethod
    def _positive_limits(cls, v: float | tuple[float, ...] | None) -> float | tuple[float, ...] | None:
        values = v if isinstance(v, tuple) else () if v is None else (v,)
        if isinstance(v, tuple) and not v:
            raise ValueError("give one value per joint, one for every joint, or null for the URDF's effort limits")
        if not all(math.isfinite(x) and x > 0 for x in values):
            raise ValueError("torque limits must be finite and > 0 [N m]")
        return v

    @field_validator("points")
    @classmethod
    def _two_points(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if len(v) < 2:
            raise ValueError("need at least two wire points (one link)")
        return v

    @field_validator("radii")
    @classmethod
    def _radius_per_link(cls, v: float | tuple[float, ...], info: ValidationInfo) -> float | tuple[float, ...]:
        # A field validator (points is declared first, so it is in info.data when valid): the error names robot.radii.
        values = v if isinstance(v, tuple) else (v,)
        if not all(math.isfinite(x) and x >= 0 for x in values):
            raise ValueError("capsule radii must be finite and >= 0 [m]")
        points = info.data.get("points")
        if isinstance(v, tuple) and points is not None and len(v) != len(points) - 1:
            raise ValueError(f"{len(v)} radii given, but robot.points makes {len(points) - 1} links: give one "
                             "per link, or one value for every link")
        return v

    @property
    def link_radii(self) -> tuple[float, ...]:
        """The capsule radius of each of the N links [m]."""
        return self.radii if isinstance(self.radii, tuple) else (float(self.radii),) * (len(self.points) - 1)


class _NullSpaceTaskConfig(_Options):
    """A spring-damper task in the end point's null space, weighted against the end-point task (docs/method.md)."""

    type: str
    stiffness: float = Field(ge=0, description="spring of the task [N m/rad]")
    damping: float = Field(
        0.0, ge=0, description="damping of the task on top of the end-point task's joint damping B, which already "
        "damps every joint (more damping lowers the explicit step's stability bound, docs/method.md) [N m s/rad]"
    )
    weight: float = Field(1.0, gt=0, description="w of the task's term, against the end-point task's 1 [-]")


class PostureTaskConfig(_NullSpaceTaskConfig):
    """Joint-space spring-damper tau_p = K_p (q_n - q) - D_p dq toward a nominal configuration."""

    type: Literal["posture"] = "posture"
    stiffness: float = Field(20.0, ge=0, description="K_p: joint spring toward the nominal configuration [N m/rad]")
    nominal: Union[tuple[float, ...], None] = Field(
        None, description="q_n, one value per joint [rad]; null: the scenario's start configuration q0"
    )

    @field_validator("nominal")
    @classmethod
    def _one_value_per_joint(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and not v:
            raise ValueError("give one value per joint [rad], or null for the start configuration")
        return v


class OrientationTaskConfig(_NullSpaceTaskConfig):
    """Rotational spring-damper on the end-effector frame: the moment K_o e - D_o omega, e its orientation error."""

    type: Literal["orientation"] = "orientation"
    stiffness: float = Field(50.0, ge=0, description="K_o: rotational spring of the end-effector frame [N m/rad]")
    rpy: Union[tuple[float, float, float], None] = Field(
        None, description="desired orientation in world, roll, pitch, yaw about world x, y, z "
        "(R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention) [rad]; null: the start orientation"
    )


#: One entry of ``controller.tasks``, chosen by its ``type`` key.
TaskConfig = Annotated[Union[PostureTaskConfig, OrientationTaskConfig], Field(discriminator="type")]


class ControllerConfig(_Section):
    """Impedance controller with gravity compensation (paper eq. 42-46), and the tasks added to it."""

    stiffness: float = Field(175.0, gt=0, description="translational spring K_t [N/m]")
    damping: float = Field(7.5, ge=0, description="joint damping B [N m s/rad]")
    approach_time: float = Field(2.5, gt=0, description="T*: time for the spring end to reach the goal [s]")
    regularization: float = Field(0.01, ge=0, description="epsilon of the QP objective [-]")
    spring_wrench: Literal["point", "paper_code"] = Field(
        "point",
        description=(
            "'point': tau_S = J_v^T F (correct); 'paper_code': the paper's MATLAB pairing, "
            "which adds J_w^T (p_x x F)"
        ),
    )
    tasks: tuple[TaskConfig, ...] = Field(
        (),
        description="tasks added to the end-point task, each chosen by its 'type' (posture, orientation) with its "
        "options; each adds a term to the QP objective acting in the end point's null space (docs/method.md); "
        "the default, none, is the paper's controller",
    )
