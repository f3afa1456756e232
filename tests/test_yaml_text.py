"""load_yaml: safe_load's values, but a key given twice in one mapping is an error with its lines."""

from pathlib import Path

import pytest
import yaml

from safeqp_cli.yaml_text import load_yaml

ROOT = Path(__file__).resolve().parent.parent


def test_a_repeated_key_is_refused_with_both_lines():
    with pytest.raises(yaml.YAMLError, match=r"found the key 'duration' twice \(first on line 2\)") as info:
        load_yaml("simulation:\n  duration: 1.5\n  dt: 0.002\n  duration: 3.0\n")
    assert info.value.problem_mark.line + 1 == 4


def test_a_repeated_section_and_a_flow_mapping_are_refused():
    with pytest.raises(yaml.YAMLError, match="'limits' twice"):
        load_yaml("limits: {force_safe: 150}\nsimulation: {dt: 0.002}\nlimits: {energy_safe: 3}\n")
    with pytest.raises(yaml.YAMLError, match="'dt' twice"):
        load_yaml("simulation: {dt: 0.002, dt: 0.001}\n")


def test_equal_keys_in_different_mappings_and_merge_overrides_are_allowed():
    text = "a: {x: 1}\nb: {x: 2}\nbase: &b {y: 1, z: 2}\nc:\n  <<: *b\n  y: 5\n"
    assert load_yaml(text) == yaml.safe_load(text) == {
        "a": {"x": 1}, "b": {"x": 2}, "base": {"y": 1, "z": 2}, "c": {"y": 5, "z": 2}}


@pytest.mark.parametrize("path", sorted((ROOT / "configs").rglob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_yaml_file_reads_as_safe_load_reads_it(path):
    text = path.read_text(encoding="utf-8")
    assert load_yaml(text) == yaml.safe_load(text)


def test_a_mapping_merged_before_it_is_read_keeps_only_its_own_keys():
    """A merge flattens the merged mapping in place, here before that mapping is constructed: its x is
    still given once (it overrides the x it merges), and safe_load reads the same values."""
    text = "a: &a {x: 1}\ndefs:\n  b: &b\n    <<: *a\n    x: 2\nc:\n  <<: *b\n"
    assert load_yaml(text) == yaml.safe_load(text) == {"a": {"x": 1}, "defs": {"b": {"x": 2}}, "c": {"x": 2}}


def test_an_alias_used_twice_as_a_key_is_refused():
    with pytest.raises(yaml.YAMLError, match="twice"):
        load_yaml("k: &k dt\nsimulation: {*k : 0.002, *k : 0.001}\n")
