"""The base of every config model: frozen, unknown keys and NaN refused, no true/false for numbers.

Also ``ConfigError``, the one error of a config that cannot be used, and the check of a body-region name.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator, model_validator

from .body_regions import REGION_TABLE, load_regions


class ConfigError(ValueError):
    """A configuration file could not be used; the message says where and why."""


def not_utf8(path: Path, exc: UnicodeDecodeError) -> str:
    """The message for a file that is not UTF-8 text."""
    return f"{path} is not UTF-8 text (undecodable byte at offset {exc.start}); a config is a YAML text file"


def read_text_file(path: Path, where: str) -> str:
    """The UTF-8 text of ``path``; a ``ConfigError`` starting with ``where`` (the file and key that name it)
    if it cannot be read or decoded."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{where}cannot read {path} ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(where + not_utf8(path, exc)) from None


def _check_region(name: str | None) -> str | None:
    if name is not None:
        regions = load_regions()
        if name not in regions:
            raise ValueError(f"unknown body region; {REGION_TABLE.name} has {', '.join(regions)}")
    return name


def _holds_bool(value: object) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(_holds_bool(v) for v in value)


class _Section(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, value: object, info: ValidationInfo) -> object:
        # pydantic's lax mode reads true/false as 1/0 for numbers: `seed: true` would silently be seed 1.
        if cls.model_fields[info.field_name].annotation is not bool and _holds_bool(value):
            raise ValueError("true/false given where a number is expected")
        return value


class _Options(BaseModel):
    """A list entry chosen by its ``type`` key (a discriminator may not have a field validator)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, raw: object) -> object:
        if isinstance(raw, dict):
            for name, value in raw.items():
                spec = cls.model_fields.get(name)
                if spec is not None and spec.annotation is not bool and name != "type" and _holds_bool(value):
                    raise ValueError(f"{name}: true/false given where a number is expected")
        return raw
