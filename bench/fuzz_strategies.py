"""Hypothesis strategies over the fields of locoman's request types, for bench/fuzz.py.

A field gets a random value of its rosidl type: integers over the type's full range and the
values that mean something (rotation indices, bounds), floats with NaN, inf, huge and negative
values, strings from the scene's ids or random text, sequences of random lengths (up to 5,000
items), nested messages field by field. Planning budgets stay small (``budgets``).
"""

from __future__ import annotations

import importlib
import math
import re

from hypothesis import strategies as st
from locoman_msgs.msg import ContactState

# The largest planning budget a fuzz request asks for, s.
MAX_BUDGET = 1.0

INT_RANGES = {"int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "octet": (0, 2**8 - 1),
              "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
              "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
              "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}
# Values every integer field is tried with besides its full range: rotation indices 0..5 and
# 255, the task constants, the type's bounds.
SMALL_INTS = (-1, 0, 1, 2, 3, 4, 5, 255, 256, 65535)
EDGE_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, -1.0, -0.0, 0.0, 5e-324,
               1e-9, 1.0, 3.14159, 1e6)
SEQUENCE = re.compile(r"sequence<(.+?)(?:, ?\d+)?>$")
ARRAY = re.compile(r"(.+)\[(\d+)\]$")


def integers(kind: str) -> st.SearchStrategy[int]:
    low, high = INT_RANGES[kind]
    return st.one_of(st.integers(low, high),
                     st.sampled_from([v for v in (*SMALL_INTS, low, high) if low <= v <= high]))


def floats(width: int = 64) -> st.SearchStrategy[float]:
    edges = [v for v in EDGE_FLOATS if width == 64 or abs(v) < 3e38 or math.isinf(v)
             or math.isnan(v)]
    return st.one_of(st.floats(width=width), st.sampled_from(edges))


def budgets(zero_allowed: bool) -> st.SearchStrategy[float]:
    """A planning budget, s: mostly small and positive (at most MAX_BUDGET), else a value the
    node must refuse (NaN, inf, negative), or 0 (the node's default) when allowed."""
    refused = [math.nan, math.inf, -math.inf, -1.0, -1e308, -0.0 if not zero_allowed else -5e-324]
    return st.one_of(st.floats(0.02, MAX_BUDGET), st.floats(0.02, MAX_BUDGET),
                     st.floats(0.02, MAX_BUDGET), st.sampled_from(refused),
                     st.sampled_from([1e-300, 1e-9] + ([0.0] if zero_allowed else [])))


def message_class(type_name: str) -> type:
    """The Python class of a ROS type named as rosidl does, e.g. ``trajectory_msgs/JointTrajectory``."""
    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class Strategies:
    """Hypothesis strategies for the fields of locoman's request types.

    ``ids`` are the strings that mean something to the nodes (the scene's supports, objects,
    SIs, end effectors, joints, robot and scene names); a random string field draws from
    them half the time, else random text (without NUL: a ROS string is a C string, and
    rclpy cuts it at the first NUL before it is sent).
    """

    def __init__(self, ids: list[str]) -> None:
        self.ids = sorted(set(ids))
        near_misses = [i.upper() for i in self.ids[:8]] + [i + " " for i in self.ids[:8]]
        self.strings = st.one_of(st.sampled_from(self.ids), st.sampled_from(self.ids),
                                 st.sampled_from(near_misses + ["", " ", "/", "..", "\t"]),
                                 st.text(st.characters(codec="utf-8", exclude_characters="\x00"),
                                         max_size=40))
        self._cache: dict[str, st.SearchStrategy] = {}

    def of_kind(self, kind: str, name: str = "") -> st.SearchStrategy:
        """A value for a field of rosidl kind ``kind`` (e.g. 'double', 'sequence<string>',
        'locoman_msgs/ContactState', 'double[36]')."""
        if name == "max_planning_time":
            return budgets(zero_allowed=True)
        if name == "start" and kind == "locoman_msgs/ContactState":
            # Half the time the scene's initial state, so that the rest of the request is
            # checked too (a random start is refused first).
            return st.one_of(st.builds(ContactState), self.message(ContactState))
        if kind == "boolean":
            return st.booleans()
        if kind in ("double", "float"):
            return floats(64 if kind == "double" else 32)
        if kind in INT_RANGES:
            return integers(kind)
        if kind.startswith("string") or kind.startswith("wstring"):
            return self.strings
        found = SEQUENCE.match(kind)
        if found:
            return self.sequences(found.group(1), name)
        found = ARRAY.match(kind)
        if found:
            return st.lists(self.of_kind(found.group(1)), min_size=int(found.group(2)),
                            max_size=int(found.group(2)))
        return self.message(message_class(kind))

    def sequences(self, kind: str, name: str) -> st.SearchStrategy[list]:
        element = self.of_kind(kind, name)
        small = st.lists(element, max_size=8)
        if "/" in kind:
            return small
        # Long sequences are made of one drawn value repeated, so that a long array costs
        # Hypothesis no more than a short one.
        long = st.tuples(element, st.integers(9, 5000)).map(lambda vn: [vn[0]] * vn[1])
        return st.one_of(small, small, small, long)

    def message(self, cls) -> st.SearchStrategy:
        """Messages of type ``cls`` with every field random."""
        key = f"{cls.__module__}.{cls.__name__}"
        if key not in self._cache:
            self._cache[key] = st.deferred(lambda: st.builds(cls, **{
                name: self.of_kind(kind, name)
                for name, kind in cls.get_fields_and_field_types().items()}))
        return self._cache[key]


def short(value, limit: int = 60) -> str:
    """``value`` as a request's recipe shows it: a long list by its first item and length."""
    text = repr(value)
    if isinstance(value, list) and len(value) > 4:
        text = f"[{value[0]!r}, ... {len(value)} items]"
    return text if len(text) <= limit else text[:limit] + "..."

