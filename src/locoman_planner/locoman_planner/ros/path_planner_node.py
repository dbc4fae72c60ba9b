"""The path_planner node: /locoman/plan_path (service), the path-planning layer."""

from __future__ import annotations

from locoman_msgs.srv import PlanPath
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node

from locoman_planner.errors import not_available
from locoman_planner.ros.runtime import DEFAULT_NAMESPACE, declare_float, declare_string, run_node


class PathPlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("path_planner", namespace=DEFAULT_NAMESPACE)
        self.scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.max_planning_time = declare_float(
            self, "max_planning_time", 5.0,
            "Planning budget in s for a request whose max_planning_time is 0.", 0.01, 600.0)
        self._service = self.create_service(
            PlanPath, "plan_path", self._plan_path,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info("ready: plan_path")

    def _plan_path(self, _request: PlanPath.Request, response: PlanPath.Response):
        outcome = not_available("path-planning layer")
        response.error_code = int(outcome.code)
        response.error_message = outcome.message
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(PathPlannerNode, args)
