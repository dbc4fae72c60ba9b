"""Node parameters: declared with descriptors (ranges, read-only), changed at run time
through a callback, and the scene a node's ``scene_file`` names."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from locoman_common.config import ConfigError
from locoman_common.scene import Scene


class ConfigurationError(RuntimeError):
    """A node's parameters are unusable; the message says which and why."""


def declare_float(node: Node, name: str, default: float, description: str,
                  low: float = 0.0, high: float = 1e9, read_only: bool = False) -> float:
    descriptor = ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)])
    return float(_declared(node, name, default, descriptor, "a number with a decimal point "
                           f"(e.g. {float(default)!r}) in [{low:g}, {high:g}]"))


def declare_int(node: Node, name: str, default: int, description: str,
                low: int = 0, high: int = 10**9, read_only: bool = False) -> int:
    descriptor = ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=description, read_only=read_only,
        integer_range=[IntegerRange(from_value=low, to_value=high, step=1)])
    return int(_declared(node, name, default, descriptor, f"an integer in [{low}, {high}]"))


def _declared(node: Node, name: str, default, descriptor: ParameterDescriptor, wanted: str):
    """The parameter's value; a value of the wrong type or out of range (from a parameter
    file or ``-p``) stops the node with a sentence saying what is wanted, not a traceback."""
    try:
        return node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as error:
        raise ConfigurationError(f"{node.get_fully_qualified_name()}: parameter {name} must be "
                                 f"{wanted} ({error})") from error


def declare_string(node: Node, name: str, default: str, description: str) -> str:
    descriptor = ParameterDescriptor(type=ParameterType.PARAMETER_STRING, description=description,
                                     read_only=True)
    return str(node.declare_parameter(name, default, descriptor).value)


def apply_parameter_changes(node: Node, apply: Callable[[dict], None]) -> None:
    """Apply ``ros2 param set`` changes of the node's writable parameters at run time.

    The descriptors have already refused read-only parameters and values out of range;
    ``apply`` gets every parameter's value with the changes in, builds what uses them and
    raises ValueError (the reason) if the combination is not valid, which refuses the change.
    """
    def on_set(parameters) -> SetParametersResult:
        values = {name: p.value for name, p in node.get_parameters_by_prefix("").items()}
        values.update({p.name: p.value for p in parameters})
        try:
            apply(values)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        changed = ", ".join(f"{p.name}={p.value}" for p in parameters)
        node.get_logger().info(f"parameters changed: {changed} (used from the next request)")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def resolve_config_path(value: str) -> Path:
    """A configuration path as given in a parameter: absolute, or relative to the project root.

    The project root is LOCOMAN_ROOT (set by scripts/env.sh), else the current directory.
    """
    path = Path(value)
    if not path.is_absolute():
        path = Path(os.environ.get("LOCOMAN_ROOT", os.getcwd())) / path
    return path


def load_scene_parameter(node: Node, value: str, load: Callable[[Path], Scene]) -> Scene:
    """Load with ``load`` the scene a node's ``scene_file`` parameter names (the planner's
    loader, or the validator's reader), or stop the node with the loader's message (file,
    key and problem)."""
    path = resolve_config_path(value)
    try:
        return load(path)
    except ConfigError as error:
        raise ConfigurationError(f"{node.get_fully_qualified_name()}: parameter scene_file: "
                                 f"{error}") from error
