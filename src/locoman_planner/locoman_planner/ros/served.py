"""The launcher's check that no other set of locoman nodes serves the endpoints:
``python -m locoman_planner.ros.served [ROS arguments]`` (scripts/launch.sh runs it)."""

from __future__ import annotations

import importlib
import os
import sys
import time

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from locoman_common.ros.runtime import DEFAULT_NAMESPACE

# Every endpoint a launch starts, relative to the nodes' namespace.
SERVICES = {"plan_path": "locoman_msgs.srv.PlanPath",
            "validate_plan": "locoman_msgs.srv.ValidatePlan",
            "get_scene": "locoman_msgs.srv.GetScene",
            "set_world_state": "locoman_msgs.srv.SetWorldState"}
ACTIONS = {"plan_task": "locoman_msgs.action.PlanTask",
           "execute_plan": "locoman_msgs.action.ExecutePlan"}


def served_endpoints(ros_args: list[str], wait: float = 2.5) -> list[str]:
    """The endpoints (resolved with ``ros_args``' remaps, e.g. ``-r __ns:=/other``) that
    already have a server on this domain, after ``wait`` s of discovery."""
    def load(path: str):
        module, name = path.rsplit(".", 1)
        return getattr(importlib.import_module(module), name)

    rclpy.init(args=["--ros-args", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node("locoman_launch_check", namespace=DEFAULT_NAMESPACE,
                    start_parameter_services=False)
        clients = {node.resolve_service_name(name): node.create_client(load(t), name)
                   for name, t in SERVICES.items()}
        actions = {node.resolve_service_name(name): ActionClient(node, load(t), name)
                   for name, t in ACTIONS.items()}
        found: set[str] = set()
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and len(found) < len(clients) + len(actions):
            rclpy.spin_once(node, timeout_sec=0.1)
            found |= {n for n, c in clients.items() if c.service_is_ready()}
            found |= {n for n, c in actions.items() if c.server_is_ready()}
        node.destroy_node()
        return sorted(found)
    finally:
        rclpy.try_shutdown()


def check_free_main(argv: list[str] | None = None) -> int:
    """``python -m locoman_planner.ros.served [ROS arguments]``: exit 3, naming them, when
    locoman's endpoints already have servers on this domain; else 0."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--ros-args"]:
        args = args[1:]
    found = served_endpoints(args)
    if found:
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        print(f"locoman launch: {', '.join(found)} already served on ROS_DOMAIN_ID={domain} "
              "(another launch?); stop it first, or start this one on another ROS_DOMAIN_ID or "
              "namespace (-r __ns:=/other)", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(check_free_main())
