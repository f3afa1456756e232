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

    def __init__(self, stream):
        super().__init__(stream)
        self._checked: set[int] = set()  # ids of the mapping nodes whose own keys were checked

    def flatten_mapping(self, node):
        # Checked here, before a merge (<<) rewrites the node's keys in place: a mapping merged into
        # another is flattened as part of it, possibly before it is constructed itself, and then holds
        # the keys it merged besides its own (which YAML lets it override).
        if id(node) not in self._checked:
            self._checked.add(id(node))
            self._check_unique(node)
        super().flatten_mapping(node)

    def _check_unique(self, node: yaml.MappingNode) -> None:
        first: dict[object, int] = {}
        for position, (key_node, _) in enumerate(node.value):
            if key_node.tag == _MERGE_TAG:
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                earlier = first.setdefault(key, position)
            except TypeError:  # an unhashable key: the base constructor reports it
                continue
            if earlier != position:
                raise ConstructorError(
                    "while reading a mapping", node.start_mark,
                    f"found the key {key!r} twice (first on line {node.value[earlier][0].start_mark.line + 1}); "
                    "keep one", key_node.start_mark)


def load_yaml(text: str) -> object:
    """The value of the YAML document ``text``; a ``yaml.YAMLError`` (with ``problem_mark``) if it is not
    valid YAML or a mapping repeats a key."""
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: "line L, column C: what is wrong" (the position where PyYAML has one)."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    return where + str(getattr(exc, "problem", None) or exc)
