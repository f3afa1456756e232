"""HDF5 result store: scenario files and run files (layout in docs/store.md).

Files are never modified in place: each is written to a temporary file in the
same folder and renamed over the target, so a reader never sees a half-written
file. A run checkpoints every finished scenario as its own small file in
``<run>.parts/`` (also written by rename); ``--resume`` reuses them and the final
run file is assembled from them.
"""

from __future__ import annotations

from .files import RUN_KIND, SCENARIOS_KIND, StoreError, atomic_h5, provenance, stored_urdf, urdf_sha256
from .runs import (
    ARMS, RunData, RunWriter, encode_trace, read_run, run_arms, run_complete, scenario_index, scenario_name,
)
from .scenario_files import content_hash, read_scenarios, write_scenarios

__all__ = [
    "ARMS",
    "RUN_KIND",
    "SCENARIOS_KIND",
    "RunData",
    "RunWriter",
    "StoreError",
    "atomic_h5",
    "content_hash",
    "encode_trace",
    "provenance",
    "read_run",
    "read_scenarios",
    "run_arms",
    "run_complete",
    "scenario_index",
    "scenario_name",
    "stored_urdf",
    "urdf_sha256",
    "write_scenarios",
]
