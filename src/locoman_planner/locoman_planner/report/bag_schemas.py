"""ROS 2 message definitions and channel metadata for bags, as rosbag2 (Jazzy) writes them.

A schema's text is the type's .msg file followed by every type it depends on, each after a
separator line of 80 '=' and a line ``MSG: pkg/Type``, depth first, each dependency once, a
type's dependencies in sorted order (rosbag2_cpp's LocalMessageDefinitionSource). The .msg
files are read from the installed packages (ament index: the ROS wheels in the .venv and
this workspace's install/). tf2_msgs has no wheel here: its one-line standard definition is
written below, and its type hash is computed from its parts' type descriptions.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from functools import lru_cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

SEPARATOR = "=" * 80

# Types with no installed package here: (.msg text, its fields' type description)
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_BUILTIN_DEFINITIONS = {
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}
# type_description_interfaces/FieldType: NESTED_TYPE (1) + UNBOUNDED_SEQUENCE offset (144)
_NESTED_UNBOUNDED_SEQUENCE = 145

# rosbag2's pattern for a field's type at the start of a line, and the primitives it skips
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string"}
_TYPE_NAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")


class SchemaError(LookupError):
    """A message type whose definition cannot be found."""


def _split(type_name: str) -> tuple[str, str]:
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise SchemaError(f"{type_name!r} is not a message type name (pkg/msg/Type)")
    return match.group(1), match.group(2)


def _share(package: str) -> Path:
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError as error:
        raise SchemaError(f"the ROS package {package} is not installed (ament index): "
                          "run ./scripts/setup.sh") from error


@lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The .msg file of ``type_name`` ("pkg/Type" or "pkg/msg/Type") as installed."""
    package, name = _split(type_name)
    builtin = _BUILTIN_DEFINITIONS.get(f"{package}/{name}")
    if builtin is not None:
        return builtin
    path = _share(package) / "msg" / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as error:
        raise SchemaError(f"no definition of {type_name}: cannot read {path}") from error


def dependencies(text: str, package: str) -> list[str]:
    """The message types a .msg text uses, as "pkg/Type", sorted (a type without a package is
    the text's own package's)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        found.add(name if "/" in name else f"{package}/{name}")
    return sorted(found)


@lru_cache(maxsize=None)
def full_text(type_name: str) -> str:
    """The concatenated definition of ``type_name`` ("pkg/msg/Type") with its dependencies."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"the definition of {type_name} nests too deep")
        text = msg_text(name)
        result = text
        for dependency in dependencies(text, _split(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += f"\n{SEPARATOR}\nMSG: {dependency}\n" + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


def _type_description(type_name: str) -> dict:
    """The hashable type description of an installed type (its .json beside the .msg)."""
    package, name = _split(type_name)
    path = _share(package) / "msg" / f"{name}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))["type_description_msg"]
    except (OSError, ValueError, KeyError) as error:
        raise SchemaError(f"no type description of {type_name}: {path}") from error


def rihs01(description: dict) -> str:
    """RIHS01 type hash of a type description (REP 2011), as rosidl computes it."""
    hashable = copy.deepcopy(description)
    for fields in [hashable["type_description"]["fields"]] + [
            ref["fields"] for ref in hashable["referenced_type_descriptions"]]:
        for field in fields:
            field.pop("default_value", None)
    text = json.dumps(hashable, ensure_ascii=True, allow_nan=False, indent=None,
                      separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def sequence_of(type_name: str, element: str, field: str) -> dict:
    """The type description of a message with one field, an unbounded sequence of
    ``element`` (how tf2_msgs/msg/TFMessage is made)."""
    inner = _type_description(element)
    refs = {r["type_name"]: r for r in inner["referenced_type_descriptions"]}
    refs[inner["type_description"]["type_name"]] = inner["type_description"]
    return {
        "type_description": {"type_name": type_name, "fields": [{
            "name": field,
            "type": {"type_id": _NESTED_UNBOUNDED_SEQUENCE, "capacity": 0,
                     "string_capacity": 0, "nested_type_name": element},
            "default_value": ""}]},
        "referenced_type_descriptions": [refs[n] for n in sorted(refs)],
    }


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` ("pkg/msg/Type"), the channels' topic_type_hash."""
    if type_name == TF_MESSAGE:
        return rihs01(sequence_of(TF_MESSAGE, "geometry_msgs/msg/TransformStamped",
                                  "transforms"))
    return rihs01(_type_description(type_name))


# rmw's "infinite" duration, as a publisher with default QoS offers it
_INFINITE = "\n    sec: 9223372036\n    nsec: 854775807"


def offered_qos(depth: int, latched: bool) -> str:
    """The offered_qos_profiles metadata of a channel: one reliable keep-last publisher,
    transient-local when ``latched`` (as /tf_static and /robot_description publish). The
    YAML of rosbag2's metadata version 9 (names, not numbers)."""
    durability = "transient_local" if latched else "volatile"
    return (f"- history: keep_last\n  depth: {depth}\n  reliability: reliable\n"
            f"  durability: {durability}\n  deadline:{_INFINITE}\n  lifespan:{_INFINITE}\n"
            f"  liveliness: automatic\n  liveliness_lease_duration:{_INFINITE}\n"
            "  avoid_ros_namespace_conventions: false")
