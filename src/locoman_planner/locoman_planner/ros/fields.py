"""Messages to and from plain data (dicts, lists, numbers): for goals written in YAML, as
`ros2 action send_goal` takes them, and for plans written to YAML or JSON files."""

from __future__ import annotations

import array
from typing import Any

import numpy as np


class FieldError(ValueError):
    """A value that does not fit the message; the message names the field."""


def set_fields(message, values: dict[str, Any], path: str = "") -> None:
    """Set ``message``'s fields from ``values`` (nested dicts for nested messages)."""
    if not isinstance(values, dict):
        raise FieldError(f"{path or 'the goal'} must be a mapping of field names to values")
    types = message.get_fields_and_field_types()
    for name, value in values.items():
        where = f"{path}.{name}" if path else name
        if name not in types:
            raise FieldError(f"{type(message).__name__} has no field {where!r} (it has "
                             f"{', '.join(types)})")
        current = getattr(message, name)
        if hasattr(current, "get_fields_and_field_types"):
            set_fields(current, value, where)
            continue
        kind = types[name]
        if kind in ("double", "float") and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if "sequence<double>" in kind and isinstance(value, list):
            value = [float(v) if isinstance(v, int) else v for v in value]
        try:
            setattr(message, name, value)
        except (AssertionError, TypeError, ValueError) as error:
            raise FieldError(f"{where}: {value!r} is not a valid {kind}") from error


def to_data(message) -> Any:
    """A message as plain data: dicts, lists, numbers and strings."""
    if hasattr(message, "get_fields_and_field_types"):
        return {name: to_data(getattr(message, name))
                for name in message.get_fields_and_field_types()}
    if isinstance(message, (list, tuple)):
        return [to_data(item) for item in message]
    if isinstance(message, (array.array, np.ndarray)):
        return [float(v) if isinstance(v, float) else v for v in message.tolist()]
    return message
