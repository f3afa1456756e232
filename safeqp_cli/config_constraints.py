"""Config models of the safety constraints (``constraints.safety``, a discriminated union) and of the QP's rows."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field

from .config_base import _Options, _Section


class ImpactEnergyConfig(_Options):
    """The impact-energy rows (paper eq. 23, 24) and the paper's proposed fixes (all off: the paper)."""

    type: Literal["impact_energy"] = "impact_energy"
    per_link: bool = Field(False, description="one row per link instead of one at the nearest approaching point")
    predict: bool = Field(
        False, description="rows at the pose predicted for the end of the step (its distance, direction and mass)"
    )
    margin: float = Field(0.0, ge=0, lt=1, description="relative margin: the rows hold E_imp <= (1 - margin) E_lim [-]")
    min_jacobian_norm: float = Field(
        0.0, ge=0, description="below this |J_ap| a row is replaced by the point's kinetic-energy bound [m/rad]"
    )
    axis_limit: bool = Field(
        False, description="a point on a joint axis (J_ap = 0: no row) gets the row of the points next to it on "
        "its link, whose E_imp does not vanish as they near the axis (a human of infinite mass, at rest)"
    )


class ContactForceConfig(_Options):
    """The contact-force rows (paper eq. 25, 26) and the paper's proposed fixes (all off: the paper)."""

    type: Literal["contact_force"] = "contact_force"
    activation_distance: float = Field(
        0.0, ge=0, description="rows for links within r_phi + this distance, before they touch [m]"
    )
    pose: Literal["current", "predicted", "both"] = Field(
        "current", description="contact points and Jacobians of the current pose, of the end of the step, or both"
    )
    normal_guard: float = Field(
        0.0, ge=0, description="contacts nearer than this to the obstacle's centre bound every component of the "
        "force, not only the one along their ill-defined normal [m]"
    )
    whole_force_gap: float = Field(
        0.0, ge=0, description="contacts whose surface gap to the obstacle is below this bound every component of "
        "the force too, as the normal guard does; on a sphere or a capsule that is a bound on the whole force near "
        "the surface, where the normal is well defined [m]"
    )
    margin: float = Field(0.0, ge=0, lt=1, description="relative margin: the rows hold F <= (1 - margin) F_safe [-]")


class SpeedBarrierConfig(_Options):
    """Discrete control-barrier rows on the approach speed margin h = sqrt(2 E_lim / m) - v (docs/method.md)."""

    type: Literal["speed_barrier"] = "speed_barrier"
    decay: float = Field(0.2, gt=0, le=1, description="alpha of h_k+1 >= (1 - alpha) h_k; 1 keeps only h_k+1 >= 0 [-]")
    margin: float = Field(0.0, ge=0, lt=1, description="relative margin on E_lim [-]")
    braking_deceleration: float = Field(
        0.0, ge=0, description="a_b: cap the speed so that the point can brake to the contact limit at a_b [m/s^2]"
    )


class JointVelocityConfig(_Options):
    """Joint-velocity limit |dq_k+1| <= dq_max at the end of every step (docs/method.md)."""

    type: Literal["joint_velocity"] = "joint_velocity"
    limit: float = Field(6.0, gt=0, description="dq_max of every joint [rad/s]")


#: One entry of ``constraints.safety``, chosen by its ``type`` key.
SafetyConstraintConfig = Annotated[
    Union[ImpactEnergyConfig, ContactForceConfig, SpeedBarrierConfig, JointVelocityConfig],
    Field(discriminator="type")
]


class ConstraintsConfig(_Section):
    """Which safety rows enter the QP, in which decision variable, and how the torque limit is met."""

    safety: tuple[SafetyConstraintConfig, ...] = Field(
        (ImpactEnergyConfig(), ContactForceConfig()),
        description="the safety constraints of the QP, each chosen by its 'type' (impact_energy, contact_force, "
        "speed_barrier, joint_velocity) with its options; the default is the paper's two",
    )
    formulation: Literal["torque", "acceleration"] = Field(
        "torque", description="decision variable of the QP: torque (eq. 24, 25) or acceleration (eq. 23, 26)"
    )
    torque_limit: Literal["clip", "qp"] = Field(
        "clip",
        description="'clip': the QP solution is clipped to +-tau_max (eq. 53); 'qp': |tau| <= tau_max inside the QP, "
        "the safety rows softened by slack variables when they cannot all hold",
    )
    correction_metric: Literal["torque", "inertia"] = Field(
        "torque",
        description="the norm in which the QP's torque is nearest the controller's when rows bind: 'torque', the "
        "paper's |tau - tau*|; 'inertia', the M^-1 norm of the change (Gauss's least constraint), which changes the "
        "acceleration along the dynamically consistent M^-1 J_p^T instead of loading the light joints; in the torque "
        "form, without binding rows the torque is the objective's minimiser bit for bit either way. With "
        "controller.tasks, 'inertia' weighs the end-point task's term and the added tasks keep theirs",
    )
    prediction_passes: int = Field(
        3, ge=1, description="most QP solves per step when rows use the predicted pose: each pass after the first "
        "predicts the end of the step under the torque of the pass before (the first under the QP's minimiser "
        "without rows: tau*/(1 + eps) for the paper's controller), until the torque no longer changes"
    )
    slack_penalty: float = Field(
        1e5, gt=0, description="cost per unit of slack of a safety row scaled to unit norm, added to the objective "
        "in (N m)^2: [N m] per N m of slack in the torque form (per rad/s^2 in the acceleration form)"
    )
    degenerate_jacobian_norm: float = Field(
        1e-3,
        gt=0,
        description="contact Jacobians with spectral norm below this are flagged degenerate [m/rad]",
    )
    degenerate_singular_value: float = Field(
        0.0,
        ge=0,
        description="contact Jacobians J_c whose smallest singular value that pinv(J_c^T) inverts is below this are "
        "flagged degenerate too: the force map then amplifies a torque by more than 1 / this [m/rad]; 0: the norm "
        "test alone (the paper's)",
    )
