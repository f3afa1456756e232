"""HDF5 result store: scenario files and run files (layout in docs/store.md).

Files are never modified in place: each is written to a temporary file in the
same folder and renamed over the target, so a reader never sees a half-written
file. A run checkpoints every finished scenario as its own small file in
``<run>.parts/`` (also written by rename); ``--resume`` reuses them and the final
run file is assembled from them.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata as _md
import os
import shutil
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from .config import Config, ConfigError, config_from_text
from .scenarios import Scenario, ScenarioSet
from .trace import FIELD_NAMES, FIELD_UNITS, Trace

ARMS = ("without", "with")
SCENARIOS_KIND = "safeqp-scenarios"
RUN_KIND = "safeqp-run"
_COMPRESSION = dict(compression="gzip", compression_opts=1, shuffle=True)


class StoreError(ValueError):
    """A result file is missing, unreadable or not what the command needs."""


def _version(package: str) -> str:
    try:
        return _md.version(package)
    except _md.PackageNotFoundError:
        return "unknown"


def provenance() -> dict[str, str]:
    """What made a file: package and library versions, git commit and dirtiness, time."""
    root = Path(__file__).resolve().parent.parent
    commit, dirty = "unknown", "unknown"
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout
        dirty = "true" if status.strip() else "false"
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "safeqp_version": _version("safeqp"),
        "git_commit": commit,
        "git_dirty": dirty,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "pinocchio_version": _version("pin"),
        "clarabel_version": _version("clarabel"),
        "numpy_version": _version("numpy"),
        "h5py_version": _version("h5py"),
    }


@contextmanager
def atomic_h5(path: Path) -> Iterator[h5py.File]:
    """Open a temporary HDF5 file beside ``path``; rename it to ``path`` on success only."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            yield f
            f.flush()
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _open(path: Path, kind: str) -> h5py.File:
    path = Path(path)
    if not path.is_file():
        raise StoreError(f"{path}: file not found")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise StoreError(f"{path}: not a readable HDF5 file ({exc})") from None
    if f.attrs.get("kind") != kind:
        found = f.attrs.get("kind", "no 'kind' attribute")
        f.close()
        raise StoreError(f"{path}: not a {kind} file (found {found})")
    return f


def _config_of(f: h5py.File, path: Path) -> Config:
    try:
        text = f["config"][()].decode()
    except KeyError:
        raise StoreError(f"{path}: has no 'config' dataset") from None
    try:
        return config_from_text(text, source=f"{path}:/config")
    except ConfigError as exc:
        raise StoreError(str(exc)) from None


# ----------------------------------------------------------------------------- scenarios


_SCENARIO_UNITS = {"q0": "rad", "goal": "m", "obstacles": "m", "contact_time": "s", "contact_link": "1", "contact_s": "1"}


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


def write_scenarios(path: Path, scenario_set: ScenarioSet, config: Config) -> str:
    """Write a scenarios file; returns its content hash."""
    arrays = scenario_set.arrays()
    text = config.to_yaml()
    digest = content_hash(arrays, text)
    with atomic_h5(path) as f:
        f.attrs.update(provenance())
        f.attrs.update(kind=SCENARIOS_KIND, seed=scenario_set.seed, tries=scenario_set.tries,
                       accepted=scenario_set.accepted, content_sha256=digest)
        f.create_dataset("config", data=text)
        _write_scenarios_group(f, arrays)
    return digest


def _scenarios_from_group(g: h5py.Group) -> list[Scenario]:
    q0, goal, obstacles = g["q0"][()], g["goal"][()], g["obstacles"][()]
    out = []
    for i in range(len(q0)):
        obs = obstacles[i]
        out.append(Scenario(q0[i], goal[i], obs[~np.isnan(obs).any(axis=1)]))
    return out


def read_scenarios(path: Path) -> tuple[ScenarioSet, Config, str]:
    """Scenarios, their config and content hash from a scenarios file."""
    path = Path(path)
    with _open(path, SCENARIOS_KIND) as f:
        config = _config_of(f, path)
        try:
            g = f["scenarios"]
            arrays = {name: g[name][()] for name in g}
            scenarios = _scenarios_from_group(g)
        except KeyError as exc:
            raise StoreError(f"{path}: missing dataset {exc}") from None
        digest = content_hash(arrays, f["config"][()].decode())
        nan = np.full(len(scenarios), np.nan)
        sset = ScenarioSet(
            scenarios, int(f.attrs.get("seed", 0)), int(f.attrs.get("tries", len(scenarios))),
            arrays.get("contact_time", nan), arrays.get("contact_link", nan), arrays.get("contact_s", nan),
        )
    return sset, config, digest


# ----------------------------------------------------------------------------- runs


def _write_trace(g: h5py.Group, trace: Trace) -> None:
    for name in FIELD_NAMES:
        values = trace.arrays[name]
        chunks = (min(len(values), 512),) + values.shape[1:] if values.size else None
        opts = _COMPRESSION if values.size else {}
        ds = g.create_dataset(name, data=values, chunks=chunks, **opts)
        ds.attrs["unit"] = FIELD_UNITS[name]
    g.attrs.update(goal_reached=bool(trace.goal_reached), status=trace.status, message=trace.message)


def _read_trace(g: h5py.Group) -> Trace:
    arrays = {name: g[name][()] for name in FIELD_NAMES if name in g}
    missing = set(FIELD_NAMES) - set(arrays)
    if missing:
        raise StoreError(f"{g.file.filename}:{g.name}: missing datasets {sorted(missing)}")
    return Trace(arrays, status=str(g.attrs.get("status", "unknown")), message=str(g.attrs.get("message", "")),
                 goal_reached=bool(g.attrs.get("goal_reached", False)))


def scenario_name(index: int) -> str:
    """Group name of scenario ``index``: s000, s001, ..."""
    return f"s{index:03d}"


def scenario_index(name: str) -> int:
    """Index of the scenario group ``name`` (s000 -> 0, s1000 -> 1000); sort names by it, not as text."""
    return int(name[1:])


@dataclass
class RunData:
    """A run file's content: config, scenarios and the traces of each arm present."""

    config: Config
    scenarios: ScenarioSet
    scenarios_sha256: str
    arms: dict[str, list[Trace]]
    complete: bool


def run_arms(path: Path) -> tuple[str, str, dict[str, int]]:
    """(scenarios hash, config text, {arm: scenarios stored}) of a run file."""
    with _open(Path(path), RUN_KIND) as f:
        return (str(f.attrs.get("scenarios_sha256", "")), f["config"][()].decode(),
                {arm: len(f[arm]) for arm in ARMS if arm in f})


def read_run(path: Path, arms: tuple[str, ...] = ARMS) -> RunData:
    """Every trace of the requested arms present in a run file."""
    path = Path(path)
    with _open(path, RUN_KIND) as f:
        config = _config_of(f, path)
        if "scenarios" not in f:
            raise StoreError(f"{path}: has no 'scenarios' group")
        arrays = {name: f["scenarios"][name][()] for name in f["scenarios"]}
        nan = np.full(len(arrays["q0"]), np.nan)
        sset = ScenarioSet(_scenarios_from_group(f["scenarios"]), int(f.attrs.get("seed", 0)),
                           int(f.attrs.get("tries", 0)), arrays.get("contact_time", nan),
                           arrays.get("contact_link", nan), arrays.get("contact_s", nan))
        data = {}
        for arm in arms:
            if arm in f:
                names = sorted(f[arm], key=scenario_index)
                data[arm] = [_read_trace(f[arm][n]) for n in names]
        return RunData(config, sset, str(f.attrs.get("scenarios_sha256", "")), data,
                       bool(f.attrs.get("complete", False)))


class RunWriter:
    """Writes a run file from per-scenario checkpoints in ``<out>.parts/``.

    Every finished scenario is saved at once as ``<out>.parts/<arm>/sNNN.h5`` (by
    rename, so it is whole or absent). ``finish`` assembles the run file: the arms
    already in an existing compatible ``out`` (same scenarios and config) are kept.
    """

    def __init__(self, out: Path, scenario_set: ScenarioSet, scenarios_sha256: str, config: Config):
        self.out = Path(out)
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.scenario_set = scenario_set
        self.scenarios_sha256 = scenarios_sha256
        self.config_text = config.to_yaml()
        self.signature = hashlib.sha256((scenarios_sha256 + self.config_text).encode()).hexdigest()

    def _part(self, arm: str, index: int) -> Path:
        return self.parts / arm / f"{scenario_name(index)}.h5"

    def prepare(self, resume: bool) -> None:
        """Create the checkpoint folder; without ``resume`` discard earlier checkpoints."""
        if self.parts.exists() and not resume:
            shutil.rmtree(self.parts)
        self.parts.mkdir(parents=True, exist_ok=True)
        sig = self.parts / "signature"
        if sig.exists() and sig.read_text() != self.signature:
            raise StoreError(
                f"{self.parts}: checkpoints of another run (other scenarios or config); "
                "remove the folder or run without --resume"
            )
        sig.write_text(self.signature)

    def done(self, arm: str) -> set[int]:
        """Indices of scenarios of ``arm`` already checkpointed."""
        folder = self.parts / arm
        if not folder.is_dir():
            return set()
        return {int(p.stem[1:]) for p in folder.glob("s*.h5")}

    def save(self, arm: str, index: int, trace: Trace) -> None:
        """Checkpoint one finished scenario."""
        path = self._part(arm, index)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_h5(path) as f:
            f.attrs["signature"] = self.signature
            _write_trace(f.create_group("trace"), trace)

    def finish(self, arms: tuple[str, ...], complete: bool = True) -> Path:
        """Assemble the run file from the checkpoints of ``arms`` plus compatible arms already in ``out``."""
        keep: list[str] = []
        if self.out.exists():
            try:
                digest, text, present = run_arms(self.out)
            except StoreError:
                present, digest, text = {}, "", ""
            if digest == self.scenarios_sha256 and text == self.config_text:
                keep = [a for a in present if a not in arms]
        sset = self.scenario_set
        with atomic_h5(self.out) as f:
            f.attrs.update(provenance())
            f.attrs.update(kind=RUN_KIND, seed=sset.seed, tries=sset.tries, accepted=sset.accepted,
                           scenarios_sha256=self.scenarios_sha256)
            f.create_dataset("config", data=self.config_text)
            _write_scenarios_group(f, sset.arrays())
            if keep:
                with h5py.File(self.out, "r") as old:
                    for arm in keep:
                        old.copy(old[arm], f, name=arm)
            for arm in arms:
                g = f.create_group(arm)
                for index in sorted(self.done(arm)):
                    with h5py.File(self._part(arm, index), "r") as part:
                        part.copy(part["trace"], g, name=scenario_name(index))
            # Complete only if every arm in the file holds every scenario (an arm kept from an
            # interrupted run may not).
            complete = bool(complete and all(len(f[a]) == sset.accepted for a in ARMS if a in f))
            f.attrs["complete"] = complete
        if complete:
            shutil.rmtree(self.parts, ignore_errors=True)
        return self.out
