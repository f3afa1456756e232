"""YAML text to Python values, refusing a key given twice in one mapping.

PyYAML keeps the last of two equal keys without a word, so a config that sets
``simulation.duration`` twice would silently run with the second value. Every YAML file
safeqp reads (configs, human models, the body-region table) goes through ``load_yaml``.
"""

from __future__ import annotations

import yaml
from yaml.constructor import ConstructorError

_MERGE_TAG = "tag:yaml.org,2002:merge"


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` whose mappings refuse a key that appears twice."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first: dict[object, yaml.Node] = {}
            # The node's own keys only: keys a merge (<<) brings in may be overridden, as YAML allows.
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    earlier = first.setdefault(key, key_node)
                except TypeError:  # an unhashable key: the base constructor reports it
                    continue
                if earlier is not key_node:
                    raise ConstructorError(
                        "while reading a mapping", node.start_mark,
                        f"found the key {key!r} twice (first on line {earlier.start_mark.line + 1}); "
                        "keep one", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def load_yaml(text: str) -> object:
    """The value of the YAML document ``text``; a ``yaml.YAMLError`` (with ``problem_mark``) if it is not
    valid YAML or a mapping repeats a key."""
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: "line L, column C: what is wrong" (the position where PyYAML has one)."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    return where + str(getattr(exc, "problem", None) or exc)
