"""The contact_planner node: /locoman/plan_task (action) and /locoman/get_scene (service).

Thin by design: it checks the goal, runs the core's contact planner in the action's own
thread, and turns the core's outcome into result fields.
"""

from __future__ import annotations

import threading

from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node

from locoman_planner.errors import ErrorCode, not_available
from locoman_planner.ros.conversions import fill_scene_response
from locoman_planner.ros.runtime import (DEFAULT_NAMESPACE, declare_float, declare_string,
                                         load_scene_parameter, run_node)


class ContactPlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("contact_planner", namespace=DEFAULT_NAMESPACE)
        self.scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, self.scene_file)
        self.max_planning_time = declare_float(
            self, "max_planning_time", 30.0,
            "Planning budget in s for a goal whose max_planning_time is 0.", 0.1, 3600.0)
        self._busy = threading.Lock()
        self._action = ActionServer(
            self, PlanTask, "plan_task",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self._scene_service = self.create_service(
            GetScene, "get_scene", self._get_scene,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: plan_task, get_scene ({self.scene.name}, "
                               f"{self.scene.robot.name})")

    def _on_goal(self, _goal: PlanTask.Goal) -> GoalResponse:
        # One goal at a time: a second goal is rejected while one runs, so that a client
        # never has its work preempted by another client.
        if not self._busy.acquire(blocking=False):
            self.get_logger().warning("goal rejected: another goal is being planned")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, goal_handle) -> PlanTask.Result:
        try:
            result = PlanTask.Result()
            outcome = not_available("contact-planning layer")
            result.error_code = int(outcome.code)
            result.error_message = outcome.message
            goal_handle.abort()
            return result
        finally:
            self._busy.release()

    def _get_scene(self, _request: GetScene.Request, response: GetScene.Response):
        fill_scene_response(self.scene, response)
        response.error_code = int(ErrorCode.SUCCESS)
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ContactPlannerNode, args)
