"""simulation.safety_step and the shared empty rows: the step's shortcuts give the public functions' results."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.config import Config, with_overrides
from safeqp_cli.human import find_contacts, human_reaction
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import ConstraintRows, contact_force_rows, impact_energy_rows
from safeqp_cli.safety.contact import ContactDiagnostics
from safeqp_cli.simulation import safety_step


IMPACT_FIELDS = ("energy", "limit", "distance", "velocity", "mass", "jacobian_norm", "link", "s", "row_jacobian")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("formulation", ["torque", "acceleration"])
def test_safety_step_is_the_public_pipeline(robot, data, random_state, random_wire_point, formulation):
    """safety_step (shared nearest points, no Contacts built without a contact) gives bitwise the tau_e,
    rows and diagnostics of find_contacts -> human_reaction -> impact_energy_rows / contact_force_rows
    stacked, with and without contacts, for one and two obstacles and every use_impact/use_force."""
    config = with_overrides(Config(), "constraints", formulation=formulation)
    radius, cons = config.human.radius, config.constraints
    with_contact = set()
    for _ in range(12):
        q, dq = random_state(speed=1.5)
        state = compute_state(robot, data, q, dq)
        _, base, direction = random_wire_point(state)
        for offset in (0.5 * radius, 0.3):
            near = base + offset * direction
            for obstacles in (near[None], np.array([near, [0.4, -0.3, 0.9]])):
                contacts = find_contacts(state, obstacles, radius)
                with_contact.add(contacts.count > 0)
                tau_e, _ = human_reaction(state, contacts, config.human)
                dt = config.simulation.dt
                impact, idiag = impact_energy_rows(state, obstacles, tau_e, dt, config.limits, formulation)
                force, fdiag = contact_force_rows(
                    state, contacts, tau_e, config.limits.force_safe, formulation, cons.degenerate_jacobian_norm
                )
                for use_impact in (False, True):
                    for use_force in (False, True):
                        step = safety_step(state, obstacles, config, use_impact, use_force)
                        assert _same(step.tau_external, tau_e)
                        expected = ConstraintRows.empty(6, formulation)
                        expected = expected.stack(impact) if use_impact else expected
                        expected = expected.stack(force) if use_force else expected
                        assert step.rows.variable == formulation
                        assert _same(step.rows.A, expected.A) and _same(step.rows.b, expected.b)
                        for name in IMPACT_FIELDS:
                            assert _same(getattr(step.impact, name), getattr(idiag, name)), name
                        for name in ("force_map", "distance", "s", "degenerate", "jacobian_norm"):
                            assert _same(getattr(step.contact, name), getattr(fdiag, name)), name
    assert with_contact == {True, False}


def test_empty_rows_are_one_read_only_instance():
    """ConstraintRows.empty is shared per (nv, variable), so it must be immutable: frozen, read-only arrays."""
    rows = ConstraintRows.empty(6, "torque")
    assert rows is ConstraintRows.empty(6, "torque")
    assert rows is not ConstraintRows.empty(6, "acceleration") and rows is not ConstraintRows.empty(5, "torque")
    assert rows.A.shape == (0, 6) and rows.b.shape == (0,) and rows.count == 0
    assert not rows.A.flags.writeable and not rows.b.flags.writeable
    with pytest.raises(ValueError):
        rows.A.resize((1, 6))
    with pytest.raises(AttributeError):
        rows.A = np.zeros((1, 6))
    other = ConstraintRows(np.ones((1, 6)), np.ones(1), "torque")
    assert rows.stack(other) is other and other.stack(rows) is other


def test_contact_diagnostics_none():
    """ContactDiagnostics.none: NaN maps of shape (K, L), force map (K, L, nv), no degenerate flag."""
    diag = ContactDiagnostics.none((2, 6), 6)
    assert diag.force_map.shape == (2, 6, 6) and np.isnan(diag.force_map).all()
    for values in (diag.distance, diag.s, diag.jacobian_norm):
        assert values.shape == (2, 6) and np.isnan(values).all()
    assert diag.degenerate.dtype == bool and diag.degenerate.shape == (2, 6) and not diag.degenerate.any()
    assert np.isnan(diag.force(np.ones(6))).all()
