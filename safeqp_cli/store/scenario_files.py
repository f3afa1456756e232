"""Scenario files: the scenarios of a study (or a search checkpoint) and their content hash."""

from __future__ import annotations

import hashlib
from pathlib import Path

import h5py
import numpy as np

from ..config import Config
from ..scenario import Scenario
from ..scenarios import ScenarioSet
from .files import SCENARIOS_KIND, StoreError, _config_of, _config_text, _open, _write_urdf, atomic_h5, provenance

_SCENARIO_UNITS = {"q0": "rad", "goal": "m", "obstacles": "m", "contact_time": "s", "contact_link": "1",
                   "contact_s": "1", "paths": "s, m (t, x, y, z)"}


def content_hash(arrays: dict[str, np.ndarray], config_text: str) -> str:
    """SHA-256 of the scenario datasets and the config text (independent of file timestamps)."""
    h = hashlib.sha256(config_text.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode() + str(a.shape).encode() + str(a.dtype).encode() + a.tobytes())
    return h.hexdigest()


def _write_scenarios_group(f: h5py.File, arrays: dict[str, np.ndarray]) -> None:
    g = f.create_group("scenarios")
    for name, values in arrays.items():
        ds = g.create_dataset(name, data=values)
        ds.attrs["unit"] = _SCENARIO_UNITS[name]


def write_scenarios(path: Path, scenario_set: ScenarioSet, config: Config, urdf: str = "") -> str:
    """Write a scenarios file (a search checkpoint when ``scenario_set.complete`` is False); returns its content
    hash. ``urdf``: the text of the robot's URDF (``RobotModel.urdf``), stored beside the config; the content
    hash is of the scenarios and the config only."""
    arrays = scenario_set.arrays()
    text = config.to_yaml()
    digest = content_hash(arrays, text)
    with atomic_h5(path) as f:
        f.attrs.update(provenance())
        f.attrs.update(kind=SCENARIOS_KIND, seed=scenario_set.seed, tries=scenario_set.tries,
                       accepted=scenario_set.accepted, content_sha256=digest, complete=scenario_set.complete)
        f.create_dataset("config", data=text)
        _write_urdf(f, urdf)
        _write_scenarios_group(f, arrays)
    return digest


#: The datasets every scenarios group holds.
_REQUIRED = ("q0", "goal", "obstacles")


def _scenarios_from_arrays(arrays: dict[str, np.ndarray]) -> list[Scenario]:
    """The scenarios of a scenarios group's datasets (read once, by ``scenarios_group``)."""
    q0, goal, obstacles = arrays["q0"], arrays["goal"], arrays["obstacles"]
    paths = arrays.get("paths")
    counts = {"q0": len(q0), "goal": len(goal), "obstacles": len(obstacles),
              **({} if paths is None else {"paths": len(paths)})}
    if len(set(counts.values())) > 1:
        raise ValueError(", ".join(f"{n} {name}" for name, n in counts.items()) + " rows")
    out = []
    for i in range(len(q0)):
        obs = obstacles[i]
        held = ~np.isnan(obs).all(axis=1)  # rows of NaN only pad to the set's largest K
        try:
            out.append(Scenario(q0[i], goal[i], obs[held], None if paths is None else paths[i][held]))
        except ValueError as exc:  # "q0: holds a value that is not a finite number ...": say which scenario's
            raise _BadScenario(f"scenarios.{i}.{exc}") from None
    return out


class _BadScenario(ValueError):
    """A stored scenario that is no Scenario (a value not finite, a path whose times do not increase)."""


def scenarios_group(f: h5py.File, path: Path) -> tuple[dict[str, np.ndarray], list[Scenario]]:
    """The datasets of the ``scenarios`` group of the safeqp file ``f`` (at ``path``) and its scenarios;
    a ``StoreError`` for a group or dataset missing, or datasets that do not fit together."""
    if "scenarios" not in f:
        raise StoreError(f"{path}: has no 'scenarios' group")
    g = f["scenarios"]
    missing = [name for name in _REQUIRED if name not in g]
    if missing:
        raise StoreError(f"{path}: the scenarios group lacks the dataset(s) {', '.join(map(repr, missing))}")
    try:
        arrays = {name: g[name][()] for name in g}
        return arrays, _scenarios_from_arrays(arrays)
    except _BadScenario as exc:
        raise StoreError(f"{path}: {exc}") from None
    except (IndexError, ValueError) as exc:  # datasets of other lengths or shapes than safeqp writes
        raise StoreError(f"{path}: the scenarios group's datasets do not fit together ({exc})") from None


def read_scenarios(path: Path) -> tuple[ScenarioSet, Config, str]:
    """Scenarios, their config and content hash from a scenarios file."""
    path = Path(path)
    with _open(path, SCENARIOS_KIND) as f:
        config = _config_of(f, path)
        arrays, scenarios = scenarios_group(f, path)
        digest = content_hash(arrays, _config_text(f, path))
        empty = np.zeros(0)
        sset = ScenarioSet(
            scenarios, int(f.attrs.get("seed", 0)), int(f.attrs.get("tries", len(scenarios))),
            arrays.get("contact_time", empty), arrays.get("contact_link", empty), arrays.get("contact_s", empty),
            bool(f.attrs.get("complete", True)),
        )
    return sset, config, digest
