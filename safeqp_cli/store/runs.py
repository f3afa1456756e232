"""Run files: the traces of every scenario in each arm, checkpointed as they finish."""

from __future__ import annotations

import hashlib
import io
import os
import re
import shutil
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..config import Config
from ..scenarios import ScenarioSet
from ..trace import FIELD_NAMES, TRACE_FIELDS, FieldSpec, Trace
from .files import (
    _COMPRESSION, RUN_KIND, StoreError, _build_info, _config_of, _config_text, _open, _replacing, _urdf_of, _write_urdf,
    atomic_h5, provenance,
)
from .scenario_files import _write_scenarios_group, scenarios_group

#: The study's arms: without and with the safety constraints.
ARMS = ("without", "with")

#: Attributes of a scenario's trace that time the machine, not the result: they differ from run to run.
TIMING_ATTRS = ("step_seconds",)


def _write_trace(g: h5py.Group, trace: Trace) -> None:
    for spec in trace.fields:
        values = trace.arrays[spec.name]
        chunks = (min(len(values), 512),) + values.shape[1:] if values.size else None
        opts = _COMPRESSION if values.size else {}
        ds = g.create_dataset(spec.name, data=values, chunks=chunks, **opts)
        ds.attrs.update(unit=spec.unit, shape=spec.shape, description=spec.description)
    g.attrs.update(goal_reached=bool(trace.goal_reached), status=trace.status, message=trace.message)
    for key in TIMING_ATTRS:  # wall time, not part of the result: an attribute, never a dataset
        if key in trace.extra:
            g.attrs[key] = float(trace.extra[key])


def encode_trace(trace: Trace) -> bytes:
    """One scenario's checkpoint file (group ``trace``, compressed) as bytes.

    Workers encode their traces, so the compression runs in parallel and the single
    writer of the run only puts bytes on disk.
    """
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        _write_trace(f.create_group("trace"), trace)
    return buffer.getvalue()


def _dimensions(spec: FieldSpec) -> int:
    """Dimensions of a field's shape such as "(S,)" or "(S, K, L)"."""
    return spec.shape.count(",") + (not spec.shape.endswith(",)"))


def _read_trace(g: h5py.Group, fields: frozenset[str] | None = None) -> Trace:
    """A stored trace: the fields of every trace, then those its constraints declared, as stored;
    with ``fields``, only those of them that are in ``fields``."""
    wanted = set(FIELD_NAMES) if fields is None else set(FIELD_NAMES) & fields
    missing = wanted - set(g)
    if missing:
        raise StoreError(f"{g.file.filename}:{g.name}: missing datasets {sorted(missing)}")
    declared = []
    for name in sorted(set(g) - set(FIELD_NAMES)):
        if fields is not None and name not in fields:
            continue
        attrs, values = g[name].attrs, g[name]
        declared.append(FieldSpec(name, str(attrs.get("unit", "")), str(attrs.get("shape", "")),
                                  str(attrs.get("description", "")), values.dtype.name))
    specs = tuple(spec for spec in TRACE_FIELDS if spec.name in wanted) + tuple(declared)
    arrays = {spec.name: g[spec.name][()] for spec in specs}
    samples = {len(a) if a.ndim else None for a in arrays.values()}
    wrong = [spec for spec in specs if spec.shape.startswith("(S") and arrays[spec.name].ndim != _dimensions(spec)]
    if len(samples) > 1 or wrong:
        what = "its datasets have different sample counts" if not wrong else (
            f"{wrong[0].name} has {arrays[wrong[0].name].ndim} dimension(s), its shape {wrong[0].shape} "
            f"has {_dimensions(wrong[0])}")
        raise StoreError(f"{g.file.filename}:{g.name}: {what}: damaged, or not a trace safeqp wrote")
    return Trace(arrays, status=str(g.attrs.get("status", "unknown")),
                 message=str(g.attrs.get("message", "")), goal_reached=bool(g.attrs.get("goal_reached", False)),
                 fields=specs,
                 extra={key: float(g.attrs[key]) for key in TIMING_ATTRS if key in g.attrs})


def scenario_name(index: int) -> str:
    """Group name of scenario ``index``: s000, s001, ..."""
    return f"s{index:03d}"


#: The group names of scenarios in an arm: s and three or more digits.
_SCENARIO_GROUP = re.compile(r"s\d{3,}")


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
    #: The URDF text of the robot the run was simulated with (``RobotModel.urdf``); None in files made before
    #: run files stored it.
    robot_urdf: str | None = None

    def finished_in_every_arm(self) -> dict[str, list[Trace]]:
        """The traces of the scenarios present in every non-empty arm, in scenario order.

        For a complete run this is ``arms``; for an interrupted one, the part that the
        arms can be compared on. ``common_indices`` names their scenarios.
        """
        held = self._held()
        common = self.common_indices()
        return {arm: [h[i] for i in common] for arm, h in held.items()} if common else {}

    def common_indices(self) -> list[int]:
        """Scenario indices (0-based, as the groups s000, s001, ...) finished in every non-empty arm, sorted."""
        held = self._held()
        return sorted(set.intersection(*(set(h) for h in held.values()))) if held else []

    def _held(self) -> dict[str, dict[int, Trace]]:
        return {arm: dict(zip(self.indices[arm], traces)) for arm, traces in self.arms.items() if traces}


def run_arms(path: Path) -> tuple[str, str, dict[str, int]]:
    """(scenarios hash, config text, {arm: scenarios stored}) of a run file."""
    with _open(Path(path), RUN_KIND) as f:
        return _arms_of(f, path)


def _arms_of(f: h5py.File, path: Path) -> tuple[str, str, dict[str, int]]:
    """``run_arms`` of the open run file ``f``."""
    present = {arm: len(f[arm]) for arm in ARMS if arm in f}
    return str(f.attrs.get("scenarios_sha256", "")), _config_text(f, path), present


def read_run(path: Path, arms: tuple[str, ...] = ARMS, fields: Collection[str] | None = None) -> RunData:
    """Every trace of the requested arms present in a run file.

    ``fields``: read only these trace fields, what an analysis needs, in a fraction of the memory and
    time. A name of ``trace.TRACE_FIELDS`` that a trace does not store is a ``StoreError``; other names
    (the constraints' fields) are read where a trace has them and left out elsewhere. Include ``"t"``:
    the analysis tells simulated samples by it (``analysis.samples.recorded``).
    """
    path = Path(path)
    fields = None if fields is None else frozenset(fields)
    with _open(path, RUN_KIND) as f:
        config = _config_of(f, path)
        arrays, scenarios = scenarios_group(f, path)
        empty = np.zeros(0)
        sset = ScenarioSet(scenarios, int(f.attrs.get("seed", 0)),
                           int(f.attrs.get("tries", 0)), arrays.get("contact_time", empty),
                           arrays.get("contact_link", empty), arrays.get("contact_s", empty))
        data, indices = {}, {}
        for arm in arms:
            if arm in f:
                strange = [n for n in f[arm] if not _SCENARIO_GROUP.fullmatch(n) or scenario_index(n) >= sset.accepted]
                if strange:
                    raise StoreError(f"{path}:/{arm}: {strange[0]!r} is not a scenario group of its {sset.accepted} "
                                     f"scenarios (s000 to {scenario_name(sset.accepted - 1)}): not a file safeqp wrote")
                names = sorted(f[arm], key=scenario_index)
                try:
                    data[arm] = [_read_trace(f[arm][n], fields) for n in names]
                except KeyError as exc:  # an external link whose checkpoint file is gone
                    raise StoreError(f"{path}:/{arm}: a scenario cannot be read ({exc})") from None
                indices[arm] = [scenario_index(n) for n in names]
        made = {key: str(f.attrs[key]) for key in (*dict(_build_info()), "created") if key in f.attrs}
        return RunData(config, sset, str(f.attrs.get("scenarios_sha256", "")), data,
                       bool(f.attrs.get("complete", False)), indices, made, _urdf_of(f, path))


class RunWriter:
    """Writes a run file that is valid at every moment of a run.

    Every finished scenario is saved at once as ``<out>.parts/<arm>/sNNN.h5`` (by
    rename, so it is whole or absent), and ``out`` is then rewritten, again by rename,
    as a small index whose scenario groups are HDF5 external links to those files:
    a run killed at any point leaves a readable ``out`` (``complete = False``) that
    holds every finished scenario. ``finish`` assembles the self-contained file and
    removes the checkpoints. Arms already in a compatible ``out`` (same scenarios, config and
    robot URDF) that this writer does not write are kept.

    ``urdf`` is the text of the robot's URDF (``RobotModel.urdf``): stored in the file, and part of what
    makes checkpoints and arms the same run, so that a URDF edited between an interruption and its
    ``--resume`` is not mixed into one run file. Checkpoints, and arms kept, of a safeqp that did not
    store the URDF are taken to be of this one (their URDF is not known).
    """

    def __init__(self, out: Path, scenario_set: ScenarioSet, scenarios_sha256: str, config: Config,
                 arms: tuple[str, ...] = ARMS, urdf: str = ""):
        self.out = Path(out)
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.scenario_set = scenario_set
        self.scenarios_sha256 = scenarios_sha256
        self.config_text = config.to_yaml()
        self.urdf = urdf
        self.arms = tuple(arms)
        self.signature = hashlib.sha256((scenarios_sha256 + self.config_text + urdf).encode()).hexdigest()
        # Checkpoints written before run files held the URDF signed the scenarios and config alone.
        self._unsigned_urdf = hashlib.sha256((scenarios_sha256 + self.config_text).encode()).hexdigest()
        self.kept: tuple[str, ...] = ()
        self._kept_names: dict[str, list[str]] = {}

    def _part(self, arm: str, index: int) -> Path:
        return self.parts / arm / f"{scenario_name(index)}.h5"

    @property
    def _previous(self) -> Path:
        return self.parts / "previous.h5"

    def finished(self) -> bool:
        """Whether ``out`` already holds this whole run: complete, every scenario of every arm of it, the same
        scenarios and config, and no checkpoints left (what ``--resume`` finds after a run that ended)."""
        if self.parts.exists() or not self.out.exists():
            return False
        try:
            same, present, complete = self._held()
        except StoreError:
            return False
        return same and complete and all(present.get(arm) == self.scenario_set.accepted for arm in self.arms)

    def _held(self) -> tuple[bool, dict[str, int], bool]:
        """What ``out`` holds: (a run of the same scenarios, config and URDF, {arm: scenarios stored}, complete).

        A file made before run files stored the URDF, or a writer given none, is taken to have the same.
        """
        with _open(self.out, RUN_KIND) as f:  # one read of the file for all of it
            (digest, text, present), stored = _arms_of(f, self.out), _urdf_of(f, self.out)
            complete = bool(f.attrs.get("complete", False))
        same_robot = stored is None or not self.urdf or stored == self.urdf
        return digest == self.scenarios_sha256 and text == self.config_text and same_robot, present, complete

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
            if resume and sig.exists() and sig.read_text() not in (self.signature, self._unsigned_urdf):
                raise StoreError(
                    f"{self.parts}: checkpoints of another run (other scenarios, config or robot URDF); "
                    "run without --resume and with --overwrite to discard them"
                )
            discard = not resume
        present: dict[str, int] = {}
        complete = True
        if self.out.exists():
            try:
                compatible, present, complete = self._held()
            except StoreError:
                if not overwrite:
                    raise
                compatible, present = False, {}
            if not compatible and not overwrite:
                raise StoreError(
                    f"{self.out}: holds a run of other scenarios, another config or another robot URDF; "
                    "pass --overwrite or choose another --out"
                )
            clash = [a for a in self.arms if a in present]
            if clash and not overwrite and not (resume and not complete):
                raise StoreError(f"{self.out}: already holds the arm(s) {', '.join(clash)}; pass --overwrite to "
                                 "replace them")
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
        _write_urdf(f, self.urdf)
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
