"""Messages to and from plain data (dicts, lists, numbers): for goals written in YAML, as
`ros2 action send_goal` takes them, and for plans written to YAML or JSON files.

The rosidl setters of this build check nothing (a goal's ``seed = -5`` is stored and fails
only when the message is serialized, as a traceback), so ``set_fields`` checks every value
against the field's IDL type first: integer vs float vs bool vs string, the integer's
range, sequence lengths, nested messages. It checks types, not meanings: NaN and infinite
floats pass (the server answers them with INVALID_GOAL and a sentence), as does a task
number the server does not know.
"""

from __future__ import annotations

import array
import importlib
import math
from typing import Any

import numpy as np
from rosidl_parser import definition as idl


class FieldError(ValueError):
    """A value that does not fit the message; the message names the field."""


# Inclusive ranges of the IDL integer types.
INTEGER_RANGES: dict[str, tuple[int, int]] = {
    **{f"int{bits}": (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) for bits in (8, 16, 32, 64)},
    **{f"uint{bits}": (0, (1 << bits) - 1) for bits in (8, 16, 32, 64)},
    "short": (-(1 << 15), (1 << 15) - 1), "unsigned short": (0, (1 << 16) - 1),
    "long": (-(1 << 31), (1 << 31) - 1), "unsigned long": (0, (1 << 32) - 1),
    "long long": (-(1 << 63), (1 << 63) - 1), "unsigned long long": (0, (1 << 64) - 1),
}
FLOAT32_MAX = 3.4028234663852886e38


def set_fields(message, values: dict[str, Any], path: str = "") -> None:
    """Set ``message``'s fields from ``values`` (nested dicts for nested messages), each
    checked against its type first; raises FieldError naming the first field that does not
    fit, and then leaves ``message`` partly set."""
    if not isinstance(values, dict):
        raise FieldError(f"{path or 'the goal'} must be a mapping of field names to values "
                         f"({{name: value, ...}}), not {_kind(values)}")
    slots = dict(zip(message.get_fields_and_field_types(), message.SLOT_TYPES))
    for name, value in values.items():
        where = f"{path}.{name}" if path else str(name)
        if name not in slots:
            owner = type(message).__name__.replace("_Goal", " goal").replace("_Request",
                                                                               " request")
            raise FieldError(f"{owner} has no field {where!r} (it has {', '.join(slots)})")
        slot = slots[name]
        if isinstance(slot, idl.NamespacedType):
            set_fields(getattr(message, name), value, where)
        else:
            setattr(message, name, _converted(slot, value, where))


def _converted(slot, value: Any, where: str) -> Any:
    """``value`` as the setter of a field of IDL type ``slot`` wants it; FieldError if it
    does not fit."""
    if value is None:
        raise FieldError(f"{where} has no value; give one, or leave the field out for its "
                         "default")
    if isinstance(slot, idl.NamespacedType):
        message = _message_class(slot)()
        set_fields(message, value, where)
        return message
    if isinstance(slot, idl.AbstractNestedType):
        return _sequence(slot, value, where)
    if isinstance(slot, idl.AbstractGenericString):
        if not isinstance(value, str):
            raise FieldError(f"{where}: {_shown(value)} is {_kind(value)}, not a string; "
                             f"quote it if it is one ({where.rsplit('.', 1)[-1]}: \"{value}\")")
        if "\0" in value:
            raise FieldError(f"{where}: a string cannot hold a NUL character")
        limit = getattr(slot, "maximum_size", None)
        if limit is not None and len(value) > limit:
            raise FieldError(f"{where}: {len(value)} characters, more than its {limit}")
        return value
    return _basic(slot.typename, value, where)


def _basic(typename: str, value: Any, where: str) -> Any:
    if typename == "boolean":
        if not isinstance(value, bool):
            raise FieldError(f"{where}: {_shown(value)} is {_kind(value)}, not a bool; write "
                             "true or false")
        return value
    if typename in ("double", "float", "long double"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise FieldError(f"{where}: {_shown(value)} is {_kind(value)}, not a number "
                             f"({typename})")
        value = float(value)
        if typename == "float" and math.isfinite(value) and abs(value) > FLOAT32_MAX:
            raise FieldError(f"{where}: {value:g} is beyond a float32's range "
                             f"(+-{FLOAT32_MAX:.4g})")
        return value
    if typename in INTEGER_RANGES:
        low, high = INTEGER_RANGES[typename]
        if isinstance(value, bool) or not isinstance(value, int):
            kind = "not" if isinstance(value, float) else f"{_kind(value)}, not"
            raise FieldError(f"{where}: {_shown(value)} is {kind} an integer ({typename}, "
                             f"{low}..{high})")
        if not low <= value <= high:
            raise FieldError(f"{where}: {value} is out of range for {typename} "
                             f"({low}..{high})")
        return value
    if typename == "octet":
        if isinstance(value, bytes) and len(value) == 1:
            return value
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 255:
            return bytes([value])
        raise FieldError(f"{where}: {_shown(value)} is not a byte (an integer 0..255)")
    if typename in ("char", "wchar"):
        if isinstance(value, str) and len(value) == 1:
            return value
        raise FieldError(f"{where}: {_shown(value)} is not a single character")
    raise FieldError(f"{where}: fields of type {typename} cannot be set from the command line")


def _sequence(slot, value: Any, where: str) -> list:
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)):
        raise FieldError(f"{where}: {_shown(value)} is {_kind(value)}, not a list; write "
                         "[a, b, ...]")
    if isinstance(slot, idl.Array) and len(value) != slot.size:
        raise FieldError(f"{where}: {len(value)} values; it takes exactly {slot.size}")
    if isinstance(slot, idl.BoundedSequence) and len(value) > slot.maximum_size:
        raise FieldError(f"{where}: {len(value)} values, more than its {slot.maximum_size}")
    items = [_converted(slot.value_type, item, f"{where}[{i}]") for i, item in enumerate(value)]
    if isinstance(slot.value_type, idl.BasicType) and slot.value_type.typename == "octet":
        return b"".join(items)
    return items


def _message_class(slot: idl.NamespacedType):
    module = importlib.import_module(".".join(slot.namespaces))
    return getattr(module, slot.name)


def _shown(value: Any) -> str:
    """A value as the person wrote it in YAML."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "{...}"
    if isinstance(value, (list, tuple)):
        return "[...]"
    return repr(value)


def _kind(value: Any) -> str:
    for kind, name in ((bool, "a bool"), ((int, float), "a number"), (str, "a string"),
                       (dict, "a mapping"), ((list, tuple), "a list")):
        if isinstance(value, kind):
            return name
    return f"a {type(value).__name__}"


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
