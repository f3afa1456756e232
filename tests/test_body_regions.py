"""body_regions and the config keys it resolves: the ISO/TS 15066 table, the limits a region sets, the reduced mass."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from safeqp_cli.body_regions import (
    REGION_TABLE,
    RegionTableError,
    load_regions,
    reduced_mass,
    transferable_energy,
)
from safeqp_cli.config import ConfigError, config_from_text, load_config
from safeqp_cli.scenario import Scenario

#: The regions of ISO/TS 15066 Annex A, in the table's order.
REGIONS = ("skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen", "pelvis", "upper_arm_elbow",
           "lower_arm_wrist", "hands_fingers", "thighs_knees", "lower_legs")


def test_every_region_loads_as_written():
    """Each region's four numbers are the file's, in SI units (N, N/m, kg), with a source for each; the
    transient limit is twice the quasi-static one where the standard permits transient contact, none on
    skull and face; the spring constants are whole N/mm."""
    raw = yaml.safe_load(REGION_TABLE.read_text())["regions"]
    regions = load_regions()
    assert tuple(regions) == REGIONS
    for name, region in regions.items():
        entry = raw[name]
        assert (region.quasi_static_force, region.transient_force, region.spring_constant, region.effective_mass) == (
            entry["quasi_static_force"], entry["transient_force"], entry["spring_constant"], entry["effective_mass"])
        assert set(entry["sources"]) == {"quasi_static_force", "transient_force", "spring_constant", "effective_mass"}
        assert (region.spring_constant / 1000.0).is_integer()  # the standard gives N/mm
        if name in ("skull_forehead", "face"):
            assert region.transient_force is None
        else:
            assert region.transient_force == 2.0 * region.quasi_static_force


@pytest.mark.parametrize("name", REGIONS)
def test_a_region_sets_the_limits_and_the_derived_energy(name):
    """limits.body_region sets F_safe (quasi-static when clamped, transient when free), E_safe = F^2 / (2 k) with
    the transient F (the quasi-static one where there is none), k_h = k and m_H; the resolved values are what the
    config writes out, and reading them back gives the same config."""
    region = load_regions()[name]
    for contact in ("clamped", "free"):
        text = f"limits: {{body_region: {name}}}\nhuman: {{contact: {contact}}}"
        if contact == "free" and region.transient_force is None:
            continue
        config = config_from_text(text)
        force = region.quasi_static_force if contact == "clamped" else region.transient_force
        energy_force = region.transient_force or region.quasi_static_force
        assert config.limits.force_safe == force
        assert config.limits.energy_safe == energy_force ** 2 / (2.0 * region.spring_constant)
        assert config.human.stiffness == region.spring_constant and config.human.mass == region.effective_mass
        stored = yaml.safe_load(config.to_yaml())
        assert stored["limits"]["energy_safe"] == config.limits.energy_safe
        assert config_from_text(config.to_yaml()) == config


def test_chest_numbers():
    """One region worked by hand: chest, 140 N quasi-static, 280 N transient, 25 N/mm: E_safe = 280^2 / 50000 J."""
    config = config_from_text("limits: {body_region: chest}")
    assert (config.limits.force_safe, config.human.stiffness) == (140.0, 25000.0)
    assert config.limits.energy_safe == pytest.approx(1.568, rel=1e-15)
    assert transferable_energy(280.0, 25000.0) == 280.0 ** 2 / 50000.0


def test_explicit_keys_override_a_region():
    """Keys given beside limits.body_region win over the region's; the others are the region's."""
    config = config_from_text("limits: {body_region: hands_fingers, force_safe: 100, energy_safe: 0.3}\n"
                              "human: {stiffness: 1.0e4}")
    assert (config.limits.force_safe, config.limits.energy_safe, config.human.stiffness) == (100.0, 0.3, 1.0e4)
    assert config.human.mass == load_regions()["hands_fingers"].effective_mass
    assert config.limits.distance_safe == 0.1 and config.limits.energy_slope == 17.5  # the run's, not the region's


@pytest.mark.parametrize("name", ["skull_forehead", "face"])
def test_free_contact_is_refused_where_the_standard_permits_none(name, tmp_path):
    """Free (transient) contact with skull or face is an error naming the region and what to use instead,
    for limits.body_region and for a part of a human model."""
    with pytest.raises(ConfigError, match=f"no transient.*{name}.*human.contact: clamped"):
        config_from_text(f"limits: {{body_region: {name}}}\nhuman: {{contact: free}}")
    model = {"anchor": "a", "parts": [{"name": "a", "region": name, "center": [0, 0, 1.6], "radius": 0.1}]}
    (tmp_path / "model.yaml").write_text(yaml.safe_dump(model))
    (tmp_path / "run.yaml").write_text("human: {contact: free, model: model.yaml}\n")
    with pytest.raises(ConfigError, match=f"part 'a'.*no transient.*{name}"):
        load_config(tmp_path / "run.yaml")


def test_unknown_region_and_missing_mass_are_errors():
    with pytest.raises(ConfigError, match=r"limits\.body_region: .*unknown body region.*chest"):
        config_from_text("limits: {body_region: elbow}")
    with pytest.raises(ConfigError, match="mass_model: reduced needs human.mass"):
        config_from_text("limits: {mass_model: reduced}")
    assert config_from_text("limits: {mass_model: reduced}\nhuman: {mass: 5}").human.mass == 5.0


def test_a_malformed_table_is_an_error(tmp_path):
    path = tmp_path / "regions.yaml"
    path.write_text("regions: {chest: {quasi_static_force: 140, transient_force: 280, spring_constant: -1, "
                    "effective_mass: 40}}")
    with pytest.raises(RegionTableError, match="regions.chest: limits must be finite numbers > 0"):
        load_regions(path)
    path.write_text("regions: {chest: {quasi_static_force: 140}}")
    with pytest.raises(RegionTableError, match="regions.chest needs"):
        load_regions(path)


def test_reduced_mass_lies_below_both_masses_and_tends_to_the_robots():
    """mu = 1 / (1/m_H + 1/m_R) < min(m_H, m_R) for finite masses, and mu -> m_R as m_H -> inf."""
    rng = np.random.default_rng(3)
    for m_h, m_r in rng.uniform(0.1, 100.0, (50, 2)):
        mu = reduced_mass(m_h, m_r)
        assert mu < min(m_h, m_r)
    m_r = 7.3
    gaps = [m_r - reduced_mass(m_h, m_r) for m_h in (1e2, 1e4, 1e6, 1e8)]
    assert all(g > 0 for g in gaps) and all(b < a / 50 for a, b in zip(gaps, gaps[1:]))
    # Two divisions, each rounded: within two units of the last place (the engine adds 1/m_H = 0 exactly).
    assert reduced_mass(math.inf, m_r) == pytest.approx(m_r, rel=4 * np.finfo(float).eps)


def test_every_output_of_a_body_region_run_says_its_limits_are_design_estimates(wire_scenarios, tmp_path):
    """tables.md and tables.json, the comparison (Markdown, JSON) and the dashboard title of a run with a body
    region carry the note; a run with the paper's limits does not."""
    from safeqp_cli.analysis.compare import build_comparison
    from safeqp_cli.analysis.compare_table import comparison_markdown
    from safeqp_cli.analysis.tables import build_tables, tables_markdown
    from safeqp_cli.obstacles import design_note
    from safeqp_cli.show.dashboard import dashboard_figure
    from safeqp_cli.simulation import simulate

    region = config_from_text("limits: {body_region: chest}\nsimulation: {duration: 0.02}")
    paper = config_from_text("simulation: {duration: 0.02}")
    assert design_note(paper) is None and "not a certification" in design_note(region)
    for config, noted in ((region, True), (paper, False)):
        trace = simulate(config, Scenario(**wire_scenarios[0]), with_constraints=True)
        tables = build_tables({"with": [trace]}, config)
        comparison = build_comparison([("run", [trace], config)], resamples=10)
        fig = dashboard_figure({"with": trace}, config, "run", np.full(6, 320.0))
        texts = (tables_markdown(tables), str(tables.get("limits_note")), comparison_markdown(comparison),
                 str(comparison.get("limits_notes")), fig._suptitle.get_text())
        assert all(("design estimates" in text) == noted for text in texts)


def test_a_region_given_twice_is_an_error(tmp_path):
    path = tmp_path / "regions.yaml"
    row = "{quasi_static_force: 140, transient_force: 280, spring_constant: 25, effective_mass: 40}"
    path.write_text(f"regions:\n  chest: {row}\n  chest: {row}\n")
    message = r"the body-region table is not valid YAML \(line 3, column 3: found the key 'chest' twice"
    with pytest.raises(RegionTableError, match=message):
        load_regions(path)
