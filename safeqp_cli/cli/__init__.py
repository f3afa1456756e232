"""The ``safeqp`` command line: find scenarios, run them, analyze and watch the traces.

Each command loads its inputs, calls one library function and writes results; all the work
lives in the library. Errors in the user's inputs end with a message naming what to fix and
exit code 2, never a traceback. ``common`` holds what the commands share; each other module
registers its commands on ``app``.
"""

from __future__ import annotations

# Each module registers its commands on app; --help lists them in this order, the order of a study.
from . import study  # noqa: F401, I001  (find-scenarios, run)
from . import results  # noqa: F401  (analyze, compare, pool, reproduction)
from . import horizon  # noqa: F401
from . import show  # noqa: F401
from . import feasibility  # noqa: F401
from . import bench  # noqa: F401
from .common import EXIT_USAGE, UsageError, app, console, out

__all__ = ["EXIT_USAGE", "UsageError", "app", "console", "main", "out"]


def main() -> None:  # pragma: no cover - console entry point
    app()
