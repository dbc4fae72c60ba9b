"""What every locoman node shares: start-up, spinning, shutdown and parameter helpers."""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.model.config import ConfigError
from locoman_planner.model.scene import Scene, load_scene

DEFAULT_NAMESPACE = "locoman"


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it on a multi-threaded executor until SIGINT/SIGTERM, clean up.

    Returns the process exit code: 0 on a requested stop, 1 when the node failed to start.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        # Enough threads for a long action, its feedback timer, cancels and a service
        # client's answers at once, whatever the number of cores.
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigurationError as error:
        print(f"{error}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


class ConfigurationError(RuntimeError):
    """A node's parameters are unusable; the message says which and why."""


def declare_float(node: Node, name: str, default: float, description: str,
                  low: float = 0.0, high: float = 1e9) -> float:
    descriptor = ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=description,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
    )
    return float(node.declare_parameter(name, default, descriptor).value)


def declare_string(node: Node, name: str, default: str, description: str) -> str:
    descriptor = ParameterDescriptor(type=ParameterType.PARAMETER_STRING, description=description,
                                     read_only=True)
    return str(node.declare_parameter(name, default, descriptor).value)


def resolve_config_path(value: str) -> Path:
    """A configuration path as given in a parameter: absolute, or relative to the project root.

    The project root is LOCOMAN_ROOT (set by scripts/env.sh), else the current directory.
    """
    path = Path(value)
    if not path.is_absolute():
        path = Path(os.environ.get("LOCOMAN_ROOT", os.getcwd())) / path
    return path


def load_scene_parameter(node: Node, value: str) -> Scene:
    """Load the scene a node's ``scene_file`` parameter names, or stop the node with the
    loader's message (file, key and problem)."""
    path = resolve_config_path(value)
    try:
        return load_scene(path)
    except ConfigError as error:
        raise ConfigurationError(f"{node.get_fully_qualified_name()}: parameter scene_file: "
                                 f"{error}") from error


def guarded(node: Node, work: Callable[[], Outcome]) -> Outcome:
    """Run a request's work; a bug becomes an INTERNAL_ERROR answer, not a dead callback."""
    try:
        return work()
    except Exception as error:  # noqa: BLE001 - the caller must always get an answer
        node.get_logger().error(f"internal error: {traceback.format_exc()}")
        return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                               f"locoman failed on this request ({type(error).__name__}: "
                               f"{error}); please report it with the node's log.")
