"""The contact_planner node: /locoman/plan_task (action) and /locoman/get_scene (service).

Thin by design: it turns the goal into the core's TaskGoal, runs the core's TaskPlanner in
the action's own thread, and turns the outcome into result fields. Feedback comes from a
timer every ``feedback_period`` s while a goal runs; a cancel is seen by the search itself,
which polls for it.

One goal at a time: a goal that arrives while another is being planned is rejected, so
that no client has its work preempted by another.
"""

from __future__ import annotations

import threading

from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node

from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner
from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.motion.path_planner import PathOptions
from locoman_planner.motion.timing import TimingOptions
from locoman_planner.ros.conversions import fill_scene_response, plan_msg, task_goal_from_msg
from locoman_planner.ros.runtime import (DEFAULT_NAMESPACE, declare_float, declare_string,
                                         guarded, load_scene_parameter, run_node)


class ContactPlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("contact_planner", namespace=DEFAULT_NAMESPACE)
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file)
        max_planning_time = declare_float(
            self, "max_planning_time", 30.0,
            "Planning budget in s for a goal whose max_planning_time is 0.", 0.1, 3600.0)
        weights = {name: declare_float(self, name, 1.0, f"Default {name} (dimensionless) for "
                                       "a goal that gives 0.", 0.0, 1000.0)
                   for name in ("w_vertex", "w_edge", "w_locomotion", "w_manipulation")}
        latch_duration = declare_float(
            self, "latch_duration", 2.0, "Rest while an SI latches or unlatches, s.", 0.01, 60.0)
        sample_period = declare_float(
            self, "sample_period", 0.01, "Period of the plan's trajectory samples, s.", 0.001, 1.0)
        self.feedback_period = declare_float(
            self, "feedback_period", 0.25, "Time between feedback messages, s.", 0.05, 0.5)
        options = TaskOptions(
            path=PathOptions(timing=TimingOptions(sample_period=sample_period)),
            locomotion=LocomotionOptions(w_vertex=weights["w_vertex"], w_edge=weights["w_edge"]),
            w_locomotion=weights["w_locomotion"], w_manipulation=weights["w_manipulation"],
            max_planning_time=max_planning_time, latch_duration=latch_duration)
        self.planner = TaskPlanner(self.scene, options)
        self._busy = threading.Lock()
        self._active: tuple | None = None  # (goal handle, Progress) of the goal being planned
        self._action = ActionServer(
            self, PlanTask, "plan_task",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self._feedback_timer = self.create_timer(
            self.feedback_period, self._publish_feedback,
            callback_group=MutuallyExclusiveCallbackGroup())
        self._scene_service = self.create_service(
            GetScene, "get_scene", self._get_scene,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: plan_task, get_scene ({self.scene.name}, "
                               f"{self.scene.robot.name})")

    def _on_goal(self, _goal: PlanTask.Goal) -> GoalResponse:
        if not self._busy.acquire(blocking=False):
            self.get_logger().warning("goal rejected: another goal is being planned")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _publish_feedback(self) -> None:
        active = self._active
        if active is None:
            return
        handle, progress = active
        feedback = PlanTask.Feedback(stage=progress.stage, elapsed=progress.elapsed,
                                     nodes_expanded=progress.nodes_expanded,
                                     candidates_evaluated=progress.candidates_evaluated,
                                     best_cost=float(progress.best_cost))
        handle.publish_feedback(feedback)

    def _execute(self, handle) -> PlanTask.Result:
        result = PlanTask.Result()
        try:
            goal = handle.request
            budget = goal.max_planning_time or self.planner.options.max_planning_time
            progress = Progress(budget, canceled=lambda: handle.is_cancel_requested)
            self._active = (handle, progress)
            outcome = guarded(self, lambda: self._plan(goal, progress))
            result.error_code = int(outcome.code)
            result.error_message = outcome.message
            result.planning_time = progress.elapsed
            result.candidates = progress.candidates_evaluated
            if outcome.ok:
                planned = outcome.value
                result.plan = plan_msg(self.scene, planned.plan)
                result.alternatives = [plan_msg(self.scene, p) for p in planned.alternatives]
                result.graph_nodes = planned.graph_nodes
                result.candidates = planned.candidates
            if handle.is_cancel_requested:
                result.error_code = int(ErrorCode.CANCELED)
                result.error_message = "The goal was canceled."
                result.plan = type(result.plan)()
                result.alternatives = []
                handle.canceled()
            elif outcome.ok:
                handle.succeed()
            else:
                handle.abort()
            return result
        finally:
            self._active = None
            self._busy.release()

    def _plan(self, goal: PlanTask.Goal, progress: Progress) -> Outcome:
        if goal.validate:
            return Outcome.failure(
                ErrorCode.NOT_AVAILABLE,
                "validate was requested, but the validation layer is not available yet in this "
                "version of locoman; send the goal with validate false.")
        task_goal = task_goal_from_msg(self.scene, goal)
        if not task_goal.ok:
            return task_goal
        return self.planner.plan(task_goal.value, progress)

    def _get_scene(self, _request: GetScene.Request, response: GetScene.Response):
        fill_scene_response(self.scene, response)
        response.error_code = int(ErrorCode.SUCCESS)
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ContactPlannerNode, args)
