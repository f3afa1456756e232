"""ISO/TS 15066 body regions: the limits of a contact with each region, and the masses of a free contact.

``configs/body_regions.yaml`` holds, per body region of ISO/TS 15066:2016 Annex A, the
quasi-static force limit F_qs [N] (clamped contact), the transient force limit F_t [N]
(free contact; none where the standard permits no transient contact: skull and face),
the effective spring constant k [N/m] and the effective body mass m_H [kg]. A region
turns into the limits of a run (``region_limits``):

    force_safe  = F_qs (clamped) or F_t (free)                                  [N]
    energy_safe = F^2 / (2 k), F = F_t (F_qs where no transient contact exists)  [J]
    stiffness   = k, the human's contact spring k_h                             [N/m]
    mass        = m_H, the human's side of the reduced mass                     [kg]

The energy is the one a spring of stiffness k stores at the force F: an impact that
transfers more would compress the region beyond its force limit. These are design
estimates from the standard's table, not a certification (``DESIGN_ESTIMATE``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import yaml

from .yaml_text import load_yaml, yaml_problem

#: The table shipped with safeqp.
REGION_TABLE = Path(__file__).resolve().parent.parent / "configs" / "body_regions.yaml"

#: Said by every output of a run whose limits come from body regions.
DESIGN_ESTIMATE = ("limits from ISO/TS 15066 body regions: design estimates from the standard's table, "
                   "not a certification")

Contact = Literal["clamped", "free"]


@dataclass(frozen=True)
class BodyRegion:
    """One row of the table (SI units)."""

    name: str
    quasi_static_force: float  # [N]
    transient_force: float | None  # [N]; None: no transient contact permitted
    spring_constant: float  # [N/m]
    effective_mass: float  # [kg]

    def force_limit(self, contact: Contact) -> float:
        """F_safe [N] of a ``contact``: the quasi-static limit when clamped, the transient one when free.

        Raises:
            ValueError: free contact with a region that permits no transient contact.
        """
        if contact == "clamped":
            return self.quasi_static_force
        if self.transient_force is None:
            raise ValueError(f"ISO/TS 15066 permits no transient (free) contact with the region {self.name}; "
                             "use human.contact: clamped")
        return self.transient_force

    @property
    def energy_limit(self) -> float:
        """E_safe [J]: F^2 / (2 k) with the transient limit F (the quasi-static one where there is none)."""
        force = self.quasi_static_force if self.transient_force is None else self.transient_force
        return transferable_energy(force, self.spring_constant)


def transferable_energy(force: float, stiffness: float) -> float:
    """E = F^2 / (2 k) [J]: the energy a spring of ``stiffness`` k [N/m] stores at the ``force`` F [N]."""
    return force * force / (2.0 * stiffness)


def reduced_mass(human_mass: float, robot_mass: float) -> float:
    """mu = 1 / (1/m_H + 1/m_R) [kg], the mass of the relative motion of two free bodies; m_H = inf gives m_R."""
    return 1.0 / (1.0 / human_mass + 1.0 / robot_mass)


class RegionTableError(ValueError):
    """The region table is unreadable or malformed; the message names the file and the entry."""


_KEYS = ("quasi_static_force", "transient_force", "spring_constant", "effective_mass")


def load_regions(path: str | Path = REGION_TABLE) -> dict[str, BodyRegion]:
    """The regions of the table at ``path``, by name, in file order."""
    path = Path(path)
    try:
        raw = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise RegionTableError(f"{path}: cannot read the body-region table ({exc})") from None
    except yaml.YAMLError as exc:
        raise RegionTableError(f"{path}: the body-region table is not valid YAML ({yaml_problem(exc)})") from None
    entries = raw.get("regions") if isinstance(raw, dict) else None
    if not isinstance(entries, dict) or not entries:
        raise RegionTableError(f"{path}: expected a mapping 'regions' of region name -> limits")
    regions = {}
    for name, entry in entries.items():
        if not isinstance(entry, dict) or any(key not in entry for key in _KEYS):
            raise RegionTableError(f"{path}: regions.{name} needs {', '.join(_KEYS)}")
        values = {key: entry[key] for key in _KEYS}
        numbers = [v for key, v in values.items() if not (key == "transient_force" and v is None)]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                   for v in numbers):
            raise RegionTableError(f"{path}: regions.{name}: limits must be finite numbers > 0 "
                                   "(transient_force may be null)")
        regions[name] = BodyRegion(name, *(None if v is None else float(v) for v in values.values()))
    return regions


def region_limits(region: BodyRegion, contact: Contact) -> dict[str, dict[str, float]]:
    """The config keys a region sets, by section: limits.force_safe, limits.energy_safe, human.stiffness, human.mass."""
    return {"limits": {"force_safe": region.force_limit(contact), "energy_safe": region.energy_limit},
            "human": {"stiffness": region.spring_constant, "mass": region.effective_mass}}
