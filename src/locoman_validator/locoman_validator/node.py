"""The validator node: /locoman/validate_plan (service)."""

from __future__ import annotations

from locoman_msgs.srv import ValidatePlan
from locoman_planner.errors import not_available
from locoman_planner.ros.runtime import DEFAULT_NAMESPACE, declare_float, declare_string, run_node
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node


class ValidatorNode(Node):
    def __init__(self) -> None:
        super().__init__("validator", namespace=DEFAULT_NAMESPACE)
        self.scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.simulation_rate = declare_float(
            self, "simulation_rate", 1000.0,
            "Forward-dynamics integration rate in Hz.", 100.0, 100000.0)
        self._service = self.create_service(
            ValidatePlan, "validate_plan", self._validate,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info("ready: validate_plan")

    def _validate(self, _request: ValidatePlan.Request, response: ValidatePlan.Response):
        outcome = not_available("validation layer")
        response.valid = False
        response.error_code = int(outcome.code)
        response.error_message = outcome.message
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ValidatorNode, args)
