"""HDF5 result store: scenario files and run files (layout in docs/store.md).

Files are never modified in place: each is written to a temporary file in the
same folder and renamed over the target, so a reader never sees a half-written
file. A run checkpoints every finished scenario as its own small file in
``<run>.parts/`` (also written by rename); ``--resume`` reuses them and the final
run file is assembled from them.
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import io
import importlib.metadata as _md
import os
import shutil
import subprocess
from contextlib import contextmanager
from dataclasses import dataclass, field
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


@functools.lru_cache(maxsize=1)
def _build_info() -> tuple[tuple[str, str], ...]:
    # What made this process's files does not change while it runs: ask git once.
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
    return (
        ("safeqp_version", _version("safeqp")),
        ("git_commit", commit),
        ("git_dirty", dirty),
        ("pinocchio_version", _version("pin")),
        ("clarabel_version", _version("clarabel")),
        ("numpy_version", _version("numpy")),
        ("h5py_version", _version("h5py")),
    )


def provenance() -> dict[str, str]:
    """What made a file: package and library versions, git commit and dirtiness, time."""
    info = dict(_build_info())
    info["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    return info


@contextmanager
def _replacing(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed to ``path`` on success only."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextmanager
def atomic_h5(path: Path) -> Iterator[h5py.File]:
    """Open a temporary HDF5 file beside ``path``; rename it to ``path`` on success only."""
    with _replacing(path) as tmp, h5py.File(tmp, "w") as f:
        yield f
        f.flush()


@contextmanager
def _open(path: Path, kind: str) -> Iterator[h5py.File]:
    """The file ``path`` of ``kind``, open for reading; any HDF5 read error in the body is a StoreError."""
    path = Path(path)
    if not path.is_file():
        raise StoreError(f"{path}: file not found")
    try:
        f = h5py.File(path, "r")
    except (OSError, RuntimeError) as exc:
        raise StoreError(f"{path}: not a readable HDF5 file ({exc})") from None
    with f:
        if f.attrs.get("kind") != kind:
            found = f.attrs.get("kind", "no 'kind' attribute")
            raise StoreError(f"{path}: not a {kind} file (found {found})")
        try:
            yield f
        except (OSError, RuntimeError) as exc:  # damaged data or metadata: h5py raises either
            raise StoreError(f"{path}: damaged HDF5 file, a dataset cannot be read ({exc})") from None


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
    """Write a scenarios file (a search checkpoint when ``scenario_set.complete`` is False); returns its content hash."""
    arrays = scenario_set.arrays()
    text = config.to_yaml()
    digest = content_hash(arrays, text)
    with atomic_h5(path) as f:
        f.attrs.update(provenance())
        f.attrs.update(kind=SCENARIOS_KIND, seed=scenario_set.seed, tries=scenario_set.tries,
                       accepted=scenario_set.accepted, content_sha256=digest, complete=scenario_set.complete)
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
        empty = np.zeros(0)
        sset = ScenarioSet(
            scenarios, int(f.attrs.get("seed", 0)), int(f.attrs.get("tries", len(scenarios))),
            arrays.get("contact_time", empty), arrays.get("contact_link", empty), arrays.get("contact_s", empty),
            bool(f.attrs.get("complete", True)),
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


def encode_trace(trace: Trace) -> bytes:
    """One scenario's checkpoint file (group ``trace``, compressed) as bytes.

    Workers encode their traces, so the compression runs in parallel and the single
    writer of the run only puts bytes on disk.
    """
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        _write_trace(f.create_group("trace"), trace)
    return buffer.getvalue()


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
    indices: dict[str, list[int]] = field(default_factory=dict)
    provenance: dict[str, str] = field(default_factory=dict)

    def finished_in_every_arm(self) -> dict[str, list[Trace]]:
        """The traces of the scenarios present in every non-empty arm, in scenario order.

        For a complete run this is ``arms``; for an interrupted one, the part that the
        arms can be compared on.
        """
        held = {arm: dict(zip(self.indices[arm], traces)) for arm, traces in self.arms.items() if traces}
        if not held:
            return {}
        common = sorted(set.intersection(*(set(h) for h in held.values())))
        return {arm: [h[i] for i in common] for arm, h in held.items()} if common else {}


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
        empty = np.zeros(0)
        sset = ScenarioSet(_scenarios_from_group(f["scenarios"]), int(f.attrs.get("seed", 0)),
                           int(f.attrs.get("tries", 0)), arrays.get("contact_time", empty),
                           arrays.get("contact_link", empty), arrays.get("contact_s", empty))
        data, indices = {}, {}
        for arm in arms:
            if arm in f:
                names = sorted(f[arm], key=scenario_index)
                try:
                    data[arm] = [_read_trace(f[arm][n]) for n in names]
                except KeyError as exc:  # an external link whose checkpoint file is gone
                    raise StoreError(f"{path}:/{arm}: a scenario cannot be read ({exc})") from None
                indices[arm] = [scenario_index(n) for n in names]
        made = {key: str(f.attrs[key]) for key in (*dict(_build_info()), "created") if key in f.attrs}
        return RunData(config, sset, str(f.attrs.get("scenarios_sha256", "")), data,
                       bool(f.attrs.get("complete", False)), indices, made)


class RunWriter:
    """Writes a run file that is valid at every moment of a run.

    Every finished scenario is saved at once as ``<out>.parts/<arm>/sNNN.h5`` (by
    rename, so it is whole or absent), and ``out`` is then rewritten, again by rename,
    as a small index whose scenario groups are HDF5 external links to those files:
    a run killed at any point leaves a readable ``out`` (``complete = False``) that
    holds every finished scenario. ``finish`` assembles the self-contained file and
    removes the checkpoints. Arms already in a compatible ``out`` (same scenarios and
    config) that this writer does not write are kept.
    """

    def __init__(self, out: Path, scenario_set: ScenarioSet, scenarios_sha256: str, config: Config,
                 arms: tuple[str, ...] = ARMS):
        self.out = Path(out)
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.scenario_set = scenario_set
        self.scenarios_sha256 = scenarios_sha256
        self.config_text = config.to_yaml()
        self.arms = tuple(arms)
        self.signature = hashlib.sha256((scenarios_sha256 + self.config_text).encode()).hexdigest()
        self.kept: tuple[str, ...] = ()
        self._kept_names: dict[str, list[str]] = {}

    def _part(self, arm: str, index: int) -> Path:
        return self.parts / arm / f"{scenario_name(index)}.h5"

    @property
    def _previous(self) -> Path:
        return self.parts / "previous.h5"

    def open(self, resume: bool = False, overwrite: bool = False) -> None:
        """Check ``out`` and the checkpoints against this run, then write the first index.

        Raises:
            StoreError: ``out`` holds other scenarios or config, or already holds an arm
                of this run (without ``overwrite``); checkpoints exist without ``resume``
                or ``overwrite``, or belong to another run.
        """
        sig = self.parts / "signature"
        discard = False
        if self.parts.exists():
            if not (resume or overwrite):
                raise StoreError(
                    f"{self.parts}: checkpoints of an interrupted run; pass --resume to continue it "
                    "or --overwrite to discard them"
                )
            if resume and sig.exists() and sig.read_text() != self.signature:
                raise StoreError(
                    f"{self.parts}: checkpoints of another run (other scenarios or config); "
                    "run without --resume and with --overwrite to discard them"
                )
            discard = not resume
        present: dict[str, int] = {}
        complete = True
        if self.out.exists():
            try:
                digest, text, present = run_arms(self.out)
                complete = run_complete(self.out)
            except StoreError:
                if not overwrite:
                    raise
                digest, text, present = "", "", {}
            compatible = digest == self.scenarios_sha256 and text == self.config_text
            if not compatible and not overwrite:
                raise StoreError(
                    f"{self.out}: holds a run of other scenarios or another config; "
                    "pass --overwrite or choose another --out"
                )
            clash = [a for a in self.arms if a in present]
            if clash and not overwrite and not (resume and not complete):
                raise StoreError(f"{self.out}: already holds the arm(s) {', '.join(clash)}; pass --overwrite to replace them")
            if compatible:
                self.kept = tuple(a for a in ARMS if a in present and a not in self.arms)
        kept_copy = None
        if self.kept and (discard or not self._previous_holds(self.kept)):
            # Copy the kept arms out of the file being replaced (following its links into the
            # checkpoints) before any checkpoint is discarded.
            kept_copy = self.out.with_name(f".{self.out.name}.kept.{os.getpid()}")
            with h5py.File(self.out, "r") as old, atomic_h5(kept_copy) as prev:
                for arm in self.kept:
                    old.copy(old[arm], prev, name=arm, expand_external=True)
        if discard:
            shutil.rmtree(self.parts)
        self.parts.mkdir(parents=True, exist_ok=True)
        sig.write_text(self.signature)
        if kept_copy is not None:
            os.replace(kept_copy, self._previous)
        if self.kept:
            with h5py.File(self._previous, "r") as prev:
                self._kept_names = {arm: sorted(prev[arm], key=scenario_index) for arm in self.kept}
        self._write_index()

    def _previous_holds(self, arms: tuple[str, ...]) -> bool:
        """Whether previous.h5 (from an earlier resume) already holds every arm in ``arms``."""
        if not self._previous.exists():
            return False
        with h5py.File(self._previous, "r") as prev:
            return all(arm in prev for arm in arms)

    def done(self, arm: str) -> set[int]:
        """Indices of scenarios of ``arm`` already checkpointed."""
        folder = self.parts / arm
        if not folder.is_dir():
            return set()
        return {scenario_index(p.stem) for p in folder.glob("s*.h5")}

    def save(self, arm: str, index: int, trace: Trace) -> None:
        """Checkpoint one finished scenario and update the index file."""
        self.save_encoded(arm, index, encode_trace(trace))

    def save_encoded(self, arm: str, index: int, blob: bytes) -> None:
        """Checkpoint one finished scenario given as ``encode_trace`` bytes; update the index file."""
        path = self._part(arm, index)
        path.parent.mkdir(parents=True, exist_ok=True)
        with _replacing(path) as tmp:
            tmp.write_bytes(blob)
        self._write_index()

    def sync(self) -> None:
        """Rewrite the index from the checkpoints on disk.

        After an interruption the last checkpoint may be newer than the index (the
        signal arrived between the two renames); this makes ``out`` list it too.
        """
        self._write_index()

    def _write_header(self, f: h5py.File) -> None:
        sset = self.scenario_set
        f.attrs.update(provenance())
        f.attrs.update(kind=RUN_KIND, seed=sset.seed, tries=sset.tries, accepted=sset.accepted,
                       scenarios_sha256=self.scenarios_sha256)
        f.create_dataset("config", data=self.config_text)
        _write_scenarios_group(f, sset.arrays())

    def _write_index(self) -> None:
        with atomic_h5(self.out) as f:
            self._write_header(f)
            for arm in self.kept:
                g = f.create_group(arm)
                for name in self._kept_names[arm]:
                    g[name] = h5py.ExternalLink(f"{self.parts.name}/{self._previous.name}", f"/{arm}/{name}")
            for arm in self.arms:
                g = f.create_group(arm)
                for index in sorted(self.done(arm)):
                    part = self._part(arm, index).relative_to(self.out.parent)
                    g[scenario_name(index)] = h5py.ExternalLink(part.as_posix(), "/trace")
            f.attrs["complete"] = False

    def finish(self) -> bool:
        """Assemble the self-contained run file; returns whether it is complete.

        Complete means every arm in the file holds every scenario; the checkpoints are
        then removed, otherwise kept for ``--resume``.
        """
        sset = self.scenario_set
        with atomic_h5(self.out) as f:
            self._write_header(f)
            if self.kept:
                with h5py.File(self._previous, "r") as prev:
                    for arm in self.kept:
                        prev.copy(prev[arm], f, name=arm)
            for arm in self.arms:
                g = f.create_group(arm)
                for index in sorted(self.done(arm)):
                    with h5py.File(self._part(arm, index), "r") as part:
                        part.copy(part["trace"], g, name=scenario_name(index))
            complete = all(len(f[a]) == sset.accepted for a in ARMS if a in f)
            f.attrs["complete"] = complete
        if complete:
            shutil.rmtree(self.parts, ignore_errors=True)
        return complete


def run_complete(path: Path) -> bool:
    """Whether a run file is marked complete (an interrupted run is not)."""
    with _open(Path(path), RUN_KIND) as f:
        return bool(f.attrs.get("complete", False))
