"""simulation.safety_step and the shared empty rows: the step's shortcuts give the public functions' results."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.config import Config, ContactForceConfig, ImpactEnergyConfig, with_overrides
from safeqp_cli.human import find_contacts, human_reaction
from safeqp_cli.robot import compute_state
from safeqp_cli.safety import ConstraintRows, build_constraints, contact_force_rows, impact_energy_rows
from safeqp_cli.safety.contact import ContactDiagnostics
from safeqp_cli.simulation import safety_step


#: Rows mapped torque -> acceleration through M and back agree to a few ulps of their largest
#: entries: M (entries up to ~10 kg m^2) times M^-1 adds ~1e-15 relative per product.
MAPPED_RTOL, MAPPED_ATOL = 1e-9, 1e-9

IMPACT_FIELDS = ("energy", "limit", "distance", "velocity", "mass", "jacobian_norm", "link", "s", "row_jacobian")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


#: The paper's two constraints, each alone, both, and none (the arm without constraints).
CONSTRAINT_SETS = {
    "none": (),
    "impact": (ImpactEnergyConfig(),),
    "force": (ContactForceConfig(),),
    "both": (ImpactEnergyConfig(), ContactForceConfig()),
}


@pytest.mark.parametrize("formulation", ["torque", "acceleration"])
def test_safety_step_is_the_public_pipeline(robot, data, random_state, random_wire_point, formulation):
    """safety_step (shared nearest points, no Contacts built without a contact, rows from the constraint
    interface mapped to the QP's variable in one place) gives bitwise the tau_e, rows and diagnostics of
    find_contacts -> human_reaction -> impact_energy_rows / contact_force_rows stacked, with and without
    contacts, for one and two obstacles and every subset of the paper's two constraints."""
    radius = Config().human.radius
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
                for name, entries in CONSTRAINT_SETS.items():
                    config = with_overrides(Config(), "constraints", formulation=formulation, safety=entries)
                    tau_e, _ = human_reaction(state, contacts, config.human)
                    dt, cons = config.simulation.dt, config.constraints
                    impact, idiag = impact_energy_rows(state, obstacles, tau_e, dt, config.limits, formulation)
                    force, fdiag = contact_force_rows(
                        state, contacts, tau_e, config.limits.force_safe, formulation, cons.degenerate_jacobian_norm
                    )
                    step = safety_step(state, obstacles, config, build_constraints(config))
                    assert _same(step.tau_external, tau_e)
                    expected = ConstraintRows.empty(6, formulation)
                    expected = expected.stack(impact) if name in ("impact", "both") else expected
                    expected = expected.stack(force) if name in ("force", "both") else expected
                    assert step.rows.variable == formulation and step.torque_rows.variable == "torque"
                    if formulation == "torque":
                        assert _same(step.rows.A, expected.A) and _same(step.rows.b, expected.b), name
                    else:
                        # The impact row is mapped from its torque form: equal to round-off.
                        np.testing.assert_allclose(step.rows.A, expected.A, rtol=MAPPED_RTOL, atol=MAPPED_ATOL)
                        np.testing.assert_allclose(step.rows.b, expected.b, rtol=MAPPED_RTOL, atol=MAPPED_ATOL)
                    for field in IMPACT_FIELDS:
                        assert _same(getattr(step.impact, field), getattr(idiag, field)), field
                    for field in ("force_map", "distance", "s", "degenerate", "jacobian_norm"):
                        assert _same(getattr(step.contact, field), getattr(fdiag, field)), field
                    assert step.diagnostics == {}  # the paper's constraints declare no field of their own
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


def test_stacked_rows_follow_the_order_of_their_parts():
    first = ConstraintRows(np.eye(2), np.array([1.0, 2.0]), "torque")
    second = ConstraintRows(np.array([[3.0, 4.0]]), np.array([5.0]), "torque")
    both = ConstraintRows.stacked([first, ConstraintRows.empty(2, "torque"), second], 2)
    np.testing.assert_array_equal(both.A, [[1.0, 0.0], [0.0, 1.0], [3.0, 4.0]])
    np.testing.assert_array_equal(both.b, [1.0, 2.0, 5.0])
    assert ConstraintRows.stacked([], 2) is ConstraintRows.empty(2, "torque")
    with pytest.raises(ValueError, match="cannot stack"):
        ConstraintRows.stacked([first, ConstraintRows(np.eye(2), np.zeros(2), "acceleration")], 2)


def test_contact_diagnostics_none():
    """ContactDiagnostics.none: NaN maps of shape (K, L), force map (K, L, nv), no degenerate flag."""
    diag = ContactDiagnostics.none((2, 6), 6)
    assert diag.force_map.shape == (2, 6, 6) and np.isnan(diag.force_map).all()
    for values in (diag.distance, diag.s, diag.jacobian_norm):
        assert values.shape == (2, 6) and np.isnan(values).all()
    assert diag.degenerate.dtype == bool and diag.degenerate.shape == (2, 6) and not diag.degenerate.any()
    assert np.isnan(diag.force(np.ones(6))).all()


def test_a_formulation_other_than_torque_or_acceleration_is_refused(robot, data, random_state):
    """A typo ("torgue") in a library call is an error, not the acceleration form: the rows, both paper
    constraints (with and without a contact) and the mapping of a context's rows say so."""
    from safeqp_cli.safety import measure_step

    q, dq = random_state()
    state = compute_state(robot, data, q, dq)
    far, touching = np.array([[5.0, 5.0, 5.0]]), state.points[3][None, :]
    config = Config()
    with pytest.raises(ValueError, match="formulation 'torgue': expected 'torque' or 'acceleration'"):
        ConstraintRows(np.eye(6), np.ones(6), "torgue")
    for obstacles in (far, touching):
        contacts = find_contacts(state, obstacles, config.human.radius)
        with pytest.raises(ValueError, match="'torgue'"):
            contact_force_rows(state, contacts, np.zeros(6), 150.0, "torgue")
        with pytest.raises(ValueError, match="'torgue'"):
            impact_energy_rows(state, obstacles, np.zeros(6), 0.002, config.limits, "torgue")
    context = measure_step(state, touching, config)
    with pytest.raises(ValueError, match="'accel'"):
        context.in_formulation(ConstraintRows.empty(6, "torque"), "accel")
