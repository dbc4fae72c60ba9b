"""Typed conversion of goals and requests from plain data (YAML): every field of PlanTask's
goal and PlanPath's request, by its IDL type, with values that fit and values that do not."""

import math

import pytest
import yaml
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import PlanPath
from rosidl_parser import definition as idl

from locoman_planner.ros.fields import INTEGER_RANGES, FieldError, set_fields, to_data

MESSAGES = [PlanTask.Goal, PlanPath.Request]


def _leaves(message_class, prefix=""):
    """(dotted path, IDL slot) of every non-message field, nested messages walked into."""
    for name, slot in zip(message_class.get_fields_and_field_types(), message_class.SLOT_TYPES):
        path = f"{prefix}{name}"
        if isinstance(slot, idl.NamespacedType):
            nested = type(getattr(message_class(), name))
            yield from _leaves(nested, f"{path}.")
        else:
            yield path, slot


def _nest(path: str, value):
    """{"a": {"b": value}} for "a.b"."""
    for name in reversed(path.split(".")):
        value = {name: value}
    return value


def _get(message, path: str):
    for name in path.split("."):
        message = getattr(message, name)
    return message


def _kind(slot) -> str:
    if isinstance(slot, idl.AbstractNestedType):
        return "sequence"
    if isinstance(slot, idl.AbstractGenericString):
        return "string"
    return slot.typename


LEAVES = [(cls, path, slot) for cls in MESSAGES for path, slot in _leaves(cls)]
IDS = [f"{cls.__qualname__}.{path}" for cls, path, _ in LEAVES]


def _good_and_bad(slot):
    """Values a field of this type must take, and values it must refuse."""
    kind = _kind(slot)
    if kind == "sequence":
        element_good, element_bad = _good_and_bad(slot.value_type)
        return ([[], element_good[:2]],
                [element_good[0], "abc", {"a": 1}, [element_bad[0]], [element_good[0], None]])
    if kind == "string":
        return ["", "servicer/s3", "ünïcode"], [5, 1.5, True, ["a"], {"a": "b"}, "a\0b"]
    if kind == "boolean":
        return [True, False], [0, 1, 3, 1.0, "true", "yes", [True]]
    if kind in ("double", "float"):
        return [0, -2, 1.5, 1e300 if kind == "double" else 1e30, math.inf, math.nan], \
            [True, False, "1.5", "one", [1.0]] + ([1e39] if kind == "float" else [])
    low, high = INTEGER_RANGES[kind]
    return [low, high, (low + high) // 2], [low - 1, high + 1, 1.5, 2.0, "one", "1", True, [1]]


@pytest.mark.parametrize("message_class, path, slot", LEAVES, ids=IDS)
def test_every_field_takes_what_fits_its_type(message_class, path, slot):
    good, _ = _good_and_bad(slot)
    for value in good:
        message = message_class()
        set_fields(message, yaml.safe_load(yaml.safe_dump(_nest(path, value))))
        stored = _get(message, path)
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(stored)
        elif _kind(slot) == "sequence":
            assert list(stored) == value
        else:
            assert stored == value and type(stored) is type(value) or \
                (isinstance(stored, float) and stored == float(value))


@pytest.mark.parametrize("message_class, path, slot", LEAVES, ids=IDS)
def test_every_field_refuses_what_does_not_fit_naming_it(message_class, path, slot):
    _, bad = _good_and_bad(slot)
    for value in bad:
        with pytest.raises(FieldError) as raised:
            set_fields(message_class(), _nest(path, value))
        assert str(raised.value).startswith(path), (value, str(raised.value))
        assert "\n" not in str(raised.value)


@pytest.mark.parametrize("message_class, path, slot", LEAVES, ids=IDS)
def test_a_null_value_is_refused(message_class, path, slot):
    with pytest.raises(FieldError, match="has no value"):
        set_fields(message_class(), _nest(path, None))


def test_an_integer_out_of_range_says_the_range():
    with pytest.raises(FieldError) as raised:
        set_fields(PlanTask.Goal(), {"seed": 2**32})
    assert f"{2**32 - 1}" in str(raised.value) and "uint32" in str(raised.value)


def test_the_issue_examples_are_refused():
    for values in ({"task": "one"}, {"task": 1.5}, {"target_support": 5}, {"seed": -5},
                   {"seed": 4294967296}, {"validate": 3}):
        with pytest.raises(FieldError, match=f"^{next(iter(values))}: "):
            set_fields(PlanTask.Goal(), values)


def test_unknown_fields_and_non_mappings_are_refused():
    with pytest.raises(FieldError, match="no field 'target'.*target_support"):
        set_fields(PlanTask.Goal(), {"target": "client/c5"})
    with pytest.raises(FieldError, match="no field 'start.base'"):
        set_fields(PlanTask.Goal(), {"start": {"base": "x"}})
    for values in ([1, 2], "task: 1", 3):
        with pytest.raises(FieldError, match="mapping"):
            set_fields(PlanTask.Goal(), values)
    with pytest.raises(FieldError, match="^start must be a mapping"):
        set_fields(PlanTask.Goal(), {"start": "servicer/s1"})


def test_a_refused_element_is_named_by_its_index():
    with pytest.raises(FieldError, match=r"^start\.joint_state\.position\[2\]: "):
        set_fields(PlanPath.Request(), {"start": {"joint_state": {"position": [0, 1, "x"]}}})


def test_a_whole_goal_round_trips_through_plain_data():
    goal = PlanTask.Goal()
    values = {"task": 3, "object_id": "module_4", "place_support": "client/c1",
              "place_rotation_index": 1, "seed": 4294967295, "validate": True,
              "max_planning_time": 12, "start": {"base_support": "servicer/s3",
                                                 "base_rotation_index": 2,
                                                 "joint_state": {"name": ["a", "b"],
                                                                 "position": [0.5, 1]}}}
    set_fields(goal, values)
    data = to_data(goal)
    again = PlanTask.Goal()
    set_fields(again, data)
    assert to_data(again) == data
    assert data["seed"] == values["seed"] and data["max_planning_time"] == 12.0
    assert data["start"]["joint_state"]["position"] == [0.5, 1.0]
