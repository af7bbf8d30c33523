"""Shared by every file reader: one-line messages that name the file, the field and the fault."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema

from liftpath.errors import LiftpathError


def field_path(parts: list[Any] | tuple[Any, ...]) -> str:
    """``["cranes", 0, "base"]`` -> ``cranes[0].base``."""
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def schema_message(error: jsonschema.ValidationError) -> str:
    """A JSON Schema error as ``field: what is wrong``."""
    where = field_path(list(error.absolute_path))
    v, value, limit = error.validator, error.instance, error.validator_value
    if v == "required":
        missing = [r for r in limit if r not in value]
        return f"{field_path([*error.absolute_path, missing[0]])}: missing"
    if v == "additionalProperties":
        extra = sorted(set(value) - set(error.schema.get("properties", {})))
        return f"{field_path([*error.absolute_path, extra[0]])}: unknown field"
    bounds = {"exclusiveMinimum": ">", "minimum": ">=", "maximum": "<=", "exclusiveMaximum": "<"}
    if v in bounds:
        return f"{where}: must be {bounds[v]} {limit} (got {value})"
    if v == "type":
        return f"{where}: must be {limit} (got {json.dumps(value)[:40]})"
    if v in ("minItems", "maxItems"):
        return f"{where}: wrong number of items ({len(value)}): {error.message.split(' is ')[-1]}"
    if v == "enum":
        return f"{where}: must be one of {', '.join(map(str, limit))}"
    return f"{where}: {error.message[:120]}"


def check_format(
    data: Any, expected_format: str, error: type[LiftpathError] = LiftpathError, what: str = "file"
) -> None:
    """A mapping of the expected ``format`` version; else ``error``."""
    if not isinstance(data, dict):
        raise error(f"not a liftpath {what}: the top level must be a mapping")
    got = data.get("format")
    if got != expected_format:
        raise error(
            f"format: unknown format version {got!r} (expected {expected_format!r})"
            if got is not None
            else f"format: missing (expected {expected_format!r})"
        )


def check_schema(
    data: Any, validator: jsonschema.Validator, error: type[LiftpathError] = LiftpathError
) -> None:
    """The best-matching schema error, if any, as ``error``."""
    found = jsonschema.exceptions.best_match(validator.iter_errors(data))
    if found is not None:
        raise error(schema_message(found))


def read_text(path: Path, error: type[LiftpathError] = LiftpathError) -> str:
    """A file's text, or ``error`` naming the file and why it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
