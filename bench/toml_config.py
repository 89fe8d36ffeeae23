"""Loading a TOML configuration file against a JSON schema, with errors that name the file, the key and why."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import jsonschema


class ConfigError(Exception):
    """A configuration file that cannot be used: ``<file>: <key>: <reason>``."""


def load_toml(path: Path, schema: dict) -> tuple[dict, str]:
    """The validated content of ``path`` and its text; raises :class:`ConfigError`."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    try:
        raw = tomllib.loads(text, parse_float=_finite_float)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{Path(path).name}: not valid TOML: {exc}") from None
    except ValueError as exc:
        raise ConfigError(f"{Path(path).name}: {exc}") from None
    error = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(raw))
    if error is not None:
        key = ".".join(str(p) for p in error.absolute_path) or "(top level)"
        raise ConfigError(f"{Path(path).name}: {key}: {error.message}")
    return raw, text


def _finite_float(text: str) -> float:
    """A TOML float that is a number: ``nan`` passes every JSON-schema bound, ``inf`` every unbounded one."""
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not a finite number")
    return value


def number(minimum: float, maximum: float, description: str) -> dict:
    return {"type": "number", "minimum": minimum, "maximum": maximum, "description": description}


def integer(minimum: int, maximum: int, description: str) -> dict:
    return {"type": "integer", "minimum": minimum, "maximum": maximum, "description": description}


def table(properties: dict, required: tuple[str, ...] = ()) -> dict:
    return {"type": "object", "additionalProperties": False, "properties": properties, "required": list(required)}
