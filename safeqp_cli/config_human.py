"""Config models of the human and the limits, and how a body region or a human model resolves at load.

``limits.body_region`` and the parts of ``human.model`` fill, before validation, the keys they set
and that are not given beside them (``resolve_human``); ``read_model`` replaces a model file name by
its content. The resolved values are what a run file stores.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Union

import yaml
from pydantic import BaseModel, Field, field_validator, model_validator

from .body_regions import load_regions, region_limits
from .config_base import ConfigError, _check_region, _Section, read_text_file
from .yaml_text import load_yaml, yaml_problem


class BodyPartConfig(_Section):
    """One sphere of a human model, with its body region's limits (resolved at load from the region, or the run's)."""

    name: str = Field(description="the part's name, unique in the model")
    region: Union[str, None] = Field(
        None, description="ISO/TS 15066 body region of configs/body_regions.yaml; null: the run's limits")
    center: tuple[float, float, float] = Field(
        description="centre in the human's frame (origin on the floor between the feet, x forward, y left, z up) [m]")
    radius: float = Field(ge=0, description="sphere radius [m]")
    force_safe: Union[float, None] = Field(None, gt=0, description="F_safe [N]; null: from the region")
    energy_safe: Union[float, None] = Field(None, gt=0, description="E_safe [J]; null: from the region")
    stiffness: Union[float, None] = Field(None, gt=0, description="contact spring k_h [N/m]; null: from the region")
    mass: Union[float, None] = Field(None, gt=0, description="m_H [kg]; null: from the region")

    @field_validator("region")
    @classmethod
    def _known_region(cls, v: str | None) -> str | None:
        return _check_region(v)


class HumanModelConfig(_Section):
    """A human of spheres, each tagged with a body region (configs/humans/standing.yaml)."""

    placement: Literal["floor", "anchor"] = Field(
        "floor", description="floor: the part nearest a scenario's obstacle point in height has its surface at the "
        "point, the human facing the robot's base and standing about on the floor; anchor: the anchor part's centre "
        "at the point")
    anchor: Union[str, None] = Field(None, description="with placement anchor: the part placed at the point")
    parts: tuple[BodyPartConfig, ...] = Field(description="the spheres")

    @model_validator(mode="after")
    def _named_parts(self) -> HumanModelConfig:
        names = [p.name for p in self.parts]
        if not names:
            raise ValueError("a human model needs at least one part")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"part names used twice: {', '.join(twice)}")
        if self.placement == "anchor" and self.anchor not in names:
            raise ValueError(f"anchor {self.anchor!r} names no part (placement: anchor needs one of "
                             f"{', '.join(names)})")
        return self


class HumanConfig(_Section):
    """Point obstacle with a spherical contact zone (paper eq. 32), or a model of body parts."""

    stiffness: float = Field(30000.0, gt=0, description="contact stiffness k_h [N/m]; limits.body_region sets the "
                             "region's effective spring constant")
    radius: float = Field(0.01, gt=0, description="contact radius r_phi [m]")
    damping: float = Field(0.1, ge=0, description="contact damping D_phi [N s/m]")
    contact: Literal["clamped", "free"] = Field(
        "clamped", description="clamped: the human cannot move away (quasi-static force limit of a body region); "
        "free: it can (transient limit; with limits.mass_model: reduced, the energy of the relative motion)"
    )
    mass: Union[float, None] = Field(
        None, gt=0, description="m_H, the human's effective mass in a reduced-mass energy [kg]; null: none given "
        "(limits.body_region sets the region's)"
    )
    model: Union[HumanModelConfig, None] = Field(
        None, description="a human of body parts: a file (configs/humans/standing.yaml, relative to this config) or "
        "its content; each part gets its region's limits (stored resolved in the run file); null: the paper's point"
    )


class LimitsConfig(_Section):
    """Safety limits (paper eq. 14 and 18)."""

    energy_safe: float = Field(3.0, gt=0, description="E_safe [J]")
    distance_safe: float = Field(0.1, gt=0, description="d_safe: E_lim = E_safe up to this distance [m]")
    energy_slope: float = Field(17.5, ge=0, description="kappa_E: growth of E_lim beyond d_safe [J/m]")
    force_safe: float = Field(150.0, gt=0, description="F_safe [N]")
    body_region: Union[str, None] = Field(
        None, description="an ISO/TS 15066 body region of configs/body_regions.yaml (e.g. chest, hands_fingers): "
        "sets force_safe (quasi-static limit when human.contact is clamped, transient when free), energy_safe "
        "(F^2 / (2 k)), human.stiffness (k) and human.mass (m_H), unless given beside it; null: the paper's limits"
    )
    mass_model: Literal["robot", "reduced"] = Field(
        "robot", description="mass of E_imp = 1/2 m v^2: robot, the approaching point's effective mass m_ap (the "
        "paper); reduced, mu = 1 / (1/m_H + 1/m_ap) with m_H = human.mass (free contact, ISO/TS 15066)"
    )

    @field_validator("body_region")
    @classmethod
    def _known_region(cls, v: str | None) -> str | None:
        return _check_region(v)


def _resolve_body_region(raw: object) -> object:
    """``raw`` with the keys that ``limits.body_region`` sets and that are not given beside it."""
    if not isinstance(raw, dict):
        return raw
    sections = {name: raw.get(name) for name in ("limits", "human")}
    sections = {name: part.model_dump(exclude_unset=True) if isinstance(part, BaseModel) else part
                for name, part in sections.items()}
    limits, human = sections["limits"], sections["human"]
    name = limits.get("body_region") if isinstance(limits, dict) else None
    regions = load_regions() if isinstance(name, str) else {}
    if name not in regions:
        return raw  # no region, or an unknown one that LimitsConfig's validator reports
    human = human if isinstance(human, dict) else {}
    try:
        values = region_limits(regions[name], human.get("contact", "clamped"))
    except ValueError as exc:
        raise ValueError(f"limits.body_region {name} with human.contact free: {exc}") from None
    resolved = {section: {**values[section], **part} for section, part in (("limits", limits), ("human", human))}
    return {**raw, **resolved}


def _resolve_parts(raw: object) -> object:
    """A human model's parts with their limits: a region's, or the run's without a region; keys given win."""
    if not isinstance(raw, dict) or not isinstance(raw.get("human"), dict):
        return raw
    human = raw["human"]
    model = human.get("model")
    if not isinstance(model, dict) or not isinstance(model.get("parts"), (list, tuple)):
        return raw
    limits = raw.get("limits")
    limits = limits.model_dump() if isinstance(limits, BaseModel) else limits if isinstance(limits, dict) else {}
    fields, run = LimitsConfig.model_fields, HumanConfig.model_fields
    own = {"force_safe": limits.get("force_safe", fields["force_safe"].default),
           "energy_safe": limits.get("energy_safe", fields["energy_safe"].default),
           "stiffness": human.get("stiffness", run["stiffness"].default), "mass": human.get("mass")}
    regions, contact = load_regions(), human.get("contact", "clamped")
    parts = []
    for part in model["parts"]:
        if not isinstance(part, dict):
            parts.append(part)
            continue
        region = regions.get(part.get("region")) if isinstance(part.get("region"), str) else None
        if region is None:
            values = own
        else:
            try:
                values = {key: v for section in region_limits(region, contact).values() for key, v in section.items()}
            except ValueError as exc:
                raise ValueError(f"human.model part {part.get('name')!r}, human.contact free: {exc}") from None
        parts.append({**{k: v for k, v in values.items() if v is not None}, **part})
    return {**raw, "human": {**human, "model": {**model, "parts": parts}}}


def resolve_human(raw: object) -> object:
    """``raw`` with the keys a body region sets, then each part of a human model with its limits."""
    return _resolve_parts(_resolve_body_region(raw))


def read_model(raw: dict, base: Path | None, source: str) -> tuple[dict, Path | None]:
    """``human.model: FILE`` replaced by the file's content (relative to ``base``), so that it is stored resolved;
    and the file read (None: no model file named)."""
    human = raw.get("human")
    if not isinstance(human, dict) or not isinstance(human.get("model"), str):
        return raw, None
    path = Path(human["model"])
    path = path if path.is_absolute() else (base or Path.cwd()) / path
    text = read_text_file(path, f"{source}: human.model: ")
    try:
        model = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: human.model: {path} is not valid YAML ({yaml_problem(exc)})") from None
    if model is None:
        raise ConfigError(f"{source}: human.model: {path} is empty; give the parts of the human (configs/humans/)")
    return {**raw, "human": {**human, "model": model}}, path
