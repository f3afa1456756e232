"""HDF5 file basics of the store: kinds, provenance, atomic writes and checked reading."""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import importlib.metadata as _md
import os
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import h5py

from ..config import Config, ConfigError, config_from_text

SCENARIOS_KIND = "safeqp-scenarios"
RUN_KIND = "safeqp-run"
#: The dataset holding the URDF text of the file's robot (``RobotModel.urdf``), with its SHA-256 in the
#: file attribute ``robot_urdf_sha256``.
URDF_DATASET = "robot_urdf"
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
    root = Path(__file__).resolve().parents[2]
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
def _open(path: Path, kind: str | tuple[str, ...]) -> Iterator[h5py.File]:
    """The file ``path`` of ``kind`` (or one of several), open for reading; any HDF5 read error in the body is a
    StoreError."""
    path = Path(path)
    kinds = (kind,) if isinstance(kind, str) else kind
    kind = " or ".join(kinds)
    if path.is_dir():
        raise StoreError(f"{path}: a folder, not a {kind} file")
    if not path.is_file():
        raise StoreError(f"{path}: file not found")
    try:
        f = h5py.File(path, "r")
    except (OSError, RuntimeError) as exc:
        raise StoreError(f"{path}: not a readable HDF5 file ({exc})") from None
    with f:
        try:
            if f.attrs.get("kind") not in kinds:
                found = f.attrs.get("kind", "no 'kind' attribute")
                raise StoreError(f"{path}: not a {kind} file (found {found})")
            yield f
        except (OSError, RuntimeError) as exc:  # damaged data or metadata: h5py raises either
            raise StoreError(f"{path}: damaged HDF5 file, a dataset cannot be read ({exc})") from None


def _config_text(f: h5py.File, path: Path) -> str:
    """The stored config's YAML text of the safeqp file ``f`` (at ``path``); a StoreError if there is none."""
    try:
        return f["config"][()].decode("utf-8")
    except KeyError:
        raise StoreError(f"{path}: has no 'config' dataset") from None
    except (AttributeError, UnicodeDecodeError):  # not a byte string, or not UTF-8: not what safeqp writes
        raise StoreError(f"{path}: its 'config' dataset is not the YAML text of a config "
                         "(damaged or not safeqp's)") from None


def _config_of(f: h5py.File, path: Path) -> Config:
    text = _config_text(f, path)
    try:
        return config_from_text(text, source=f"{path}:/config")
    except ConfigError as exc:
        raise StoreError(str(exc)) from None


def urdf_sha256(text: str) -> str:
    """SHA-256 of a URDF text (the file attribute ``robot_urdf_sha256``)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _write_urdf(f: h5py.File, text: str) -> None:
    """Store the URDF text of the file's robot and its hash; nothing for "" (a robot not read from a file)."""
    if text:
        f.create_dataset(URDF_DATASET, data=text)
        f.attrs["robot_urdf_sha256"] = urdf_sha256(text)


def _urdf_of(f: h5py.File, path: Path) -> str | None:
    """The stored URDF text of the safeqp file ``f``; None in a file written before safeqp stored it."""
    if URDF_DATASET not in f:
        return None
    try:
        return f[URDF_DATASET][()].decode("utf-8")
    except (AttributeError, UnicodeDecodeError):
        raise StoreError(f"{path}: its {URDF_DATASET!r} dataset is not a URDF text (damaged or not safeqp's)") from None


def stored_urdf(path: Path) -> str | None:
    """The URDF text of the robot a run or scenarios file was made with; None if the file predates it."""
    with _open(Path(path), (RUN_KIND, SCENARIOS_KIND)) as f:
        return _urdf_of(f, Path(path))
