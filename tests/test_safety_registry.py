"""safety/registry.py: the constraints of a run built from constraints.safety, and their declared fields."""

from __future__ import annotations

import pytest

from safeqp_cli.config import (
    Config,
    ContactForceConfig,
    ImpactEnergyConfig,
    JointVelocityConfig,
    SpeedBarrierConfig,
    config_from_text,
    with_overrides,
)
from safeqp_cli.safety import (
    CONSTRAINT_TYPES,
    ContactForce,
    ImpactEnergy,
    JointVelocity,
    SpeedBarrier,
    build_constraints,
    constraint_fields,
)
from safeqp_cli.trace import SHAPES, TRACE_FIELDS


def test_default_is_the_papers_two_constraints_without_fields_of_their_own():
    constraints = build_constraints(Config())
    assert [type(c) for c in constraints] == [ImpactEnergy, ContactForce]
    assert all(c.paper for c in constraints) and constraint_fields(constraints) == ()


def test_every_type_builds_from_its_defaults_and_declares_valid_fields():
    """Each entry type of the config union has a factory, and its fields have known shapes and new names."""
    entries = (ImpactEnergyConfig(per_link=True), ContactForceConfig(pose="both"), SpeedBarrierConfig(),
               JointVelocityConfig())
    assert {e.type for e in entries} == set(CONSTRAINT_TYPES)
    constraints = build_constraints(with_overrides(Config(), "constraints", safety=entries))
    assert [type(c) for c in constraints] == [ImpactEnergy, ContactForce, SpeedBarrier, JointVelocity]
    core = {f.name for f in TRACE_FIELDS}
    for field in constraint_fields(constraints):
        assert field.shape in SHAPES and field.name not in core and field.unit


def test_options_reach_the_constraint():
    text = """
constraints:
  safety:
    - {type: impact_energy, per_link: true, margin: 0.05}
    - {type: contact_force, activation_distance: 0.003, margin: 0.1}
"""
    impact, force = build_constraints(config_from_text(text))
    assert impact.options.per_link and impact.options.margin == 0.05 and not impact.paper
    assert force.force_limit == pytest.approx(135.0) and force.options.activation_distance == 0.003


def test_two_constraints_declaring_one_field_are_refused():
    entries = (ImpactEnergyConfig(per_link=True), ImpactEnergyConfig(predict=True))
    with pytest.raises(ValueError, match="declared twice: impact_guarded, impact_rows"):
        build_constraints(with_overrides(Config(), "constraints", safety=entries))


def test_constraints_say_whether_they_read_the_predicted_pose():
    """predicts: the simulation builds a predictor only for constraints that read the predicted pose."""
    entries = (ImpactEnergyConfig(), ImpactEnergyConfig(predict=True), ContactForceConfig(),
               ContactForceConfig(pose="both"), SpeedBarrierConfig(), JointVelocityConfig())
    predicts = [CONSTRAINT_TYPES[e.type](e, Config()).predicts for e in entries]
    assert predicts == [False, True, False, True, True, False]
