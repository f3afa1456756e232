"""``package://NAME/PATH`` URDF locations, resolved against installed packages.

Robot descriptions name their files the ROS way, ``package://example-robot-data/robots/...``.
safeqp resolves such a location in two places, in this order: the share folder of an installed
Python distribution of that name packaged with cmeel (``pip install example-robot-data``
installs ``<site-packages>/cmeel.prefix/share/example-robot-data``), and the folders of the
``ROS_PACKAGE_PATH`` environment variable (each holding NAME/). A config that names a URDF
this way runs on any machine with the package, whatever its install path.
"""

from __future__ import annotations

import os
from importlib import metadata
from pathlib import Path

PREFIX = "package://"
#: The optional extra that installs the robot descriptions of the presets.
ROBOTS_EXTRA = "pip install 'safeqp[robots]'"


class PackageNotFound(LookupError):
    """A ``package://`` location whose package is not installed; the message says what to install."""


def is_package_url(location: object) -> bool:
    """Whether ``location`` is a ``package://NAME/PATH`` string."""
    return isinstance(location, str) and location.startswith(PREFIX)


def package_roots(name: str) -> list[Path]:
    """Folders that hold package ``name``'s files, in search order (existing ones only)."""
    roots = []
    try:
        share = Path(str(metadata.distribution(name).locate_file(f"cmeel.prefix/share/{name}")))
        roots.append(share)
    except metadata.PackageNotFoundError:
        pass
    roots += [Path(folder) / name for folder in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if folder]
    return [root for root in roots if root.is_dir()]


def resolve_package_url(location: str) -> Path:
    """The file of ``package://NAME/PATH``; raises PackageNotFound naming the package to install."""
    name, _, rest = location[len(PREFIX):].partition("/")
    if not name or not rest:
        raise PackageNotFound(f"{location}: not of the form package://NAME/PATH")
    for root in package_roots(name):
        if (root / rest).is_file():
            return root / rest
    hint = f" ({ROBOTS_EXTRA})" if name == "example-robot-data" else ""
    found = [str(r) for r in package_roots(name)]
    where = f"; looked in {', '.join(found)}" if found else f": package {name} is not installed{hint}"
    raise PackageNotFound(f"{location}: no such file{where}")
