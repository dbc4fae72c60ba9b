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
import time

from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, ValidatePlan
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node

from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner
from locoman_planner.contact.validated import Verdict, plan_validated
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
        self.validation_reserve = declare_float(
            self, "validation_reserve", 0.2,
            "A goal with validate: the fraction of its budget kept for validation once a plan "
            "is found (the search stops improving it then).", 0.0, 0.9)
        self.validation_timeout = declare_float(
            self, "validation_timeout", 60.0,
            "How long to wait for the validator's answer on one plan, s.", 1.0, 3600.0)
        # Limits of the locomotion search: off (0) by default, the goal's time budget bounds it.
        max_nodes = int(self.declare_parameter("max_nodes", 0, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="Locomotion search: states reached before it stops; 0 = no limit.",
            integer_range=[IntegerRange(from_value=0, to_value=10**9, step=1)])).value)
        max_branch_cost = declare_float(
            self, "max_branch_cost", 0.0,
            "Locomotion search: a branch costing more is not explored; 0 = no limit.", 0.0, 1e9)
        step_planning_time = declare_float(
            self, "step_planning_time", 3.0,
            "Locomotion search: the most time one step's motion may take to plan, s.", 0.01, 600.0)
        optimality_gap = declare_float(
            self, "optimality_gap", 1.0,
            "Loco-manipulation: after a plan of cost C, try only groundings whose bound is below "
            "C / (1 + gap); 0 = until none can beat C.", 0.0, 1e9)
        walk_optimality_gap = declare_float(
            self, "walk_optimality_gap", 1.0,
            "Locomotion search: once a walk of cost C is found, stop when nothing left can cost "
            "less than C / (1 + gap); 0 = the cheapest walk.", 0.0, 1e9)
        options = TaskOptions(
            path=PathOptions(timing=TimingOptions(sample_period=sample_period)),
            locomotion=LocomotionOptions(w_vertex=weights["w_vertex"], w_edge=weights["w_edge"],
                                         max_nodes=max_nodes, max_branch_cost=max_branch_cost,
                                         step_planning_time=step_planning_time,
                                         optimality_gap=walk_optimality_gap),
            w_locomotion=weights["w_locomotion"], w_manipulation=weights["w_manipulation"],
            max_planning_time=max_planning_time, latch_duration=latch_duration,
            optimality_gap=optimality_gap)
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
        self._validator = self.create_client(ValidatePlan, "validate_plan",
                                             callback_group=ReentrantCallbackGroup())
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
            if outcome.value is not None:  # a plan, or the validation record of one
                planned = outcome.value
                result.graph_nodes = planned.graph_nodes
                result.candidates = planned.candidates
                result.validation_attempts = list(planned.attempts)
                result.violations = list(planned.violations)
                result.validation_time = planned.validation_time
                result.planning_time = progress.elapsed - planned.validation_time
            if outcome.ok:
                result.plan = plan_msg(self.scene, planned.plan)
                result.alternatives = [plan_msg(self.scene, p) for p in planned.alternatives]
                result.alternatives_validated = planned.alternative_flags()
            if handle.is_cancel_requested:
                result.error_code = int(ErrorCode.CANCELED)
                result.error_message = "The goal was canceled."
                result.plan = type(result.plan)()
                result.alternatives = []
                result.alternatives_validated = []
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
        task_goal = task_goal_from_msg(self.scene, goal)
        if not task_goal.ok:
            return task_goal
        if goal.validate:
            return plan_validated(self.planner, task_goal.value, progress,
                                  lambda plan: self._validate_remote(plan, progress),
                                  validation_reserve=self.validation_reserve)
        return self.planner.plan(task_goal.value, progress)

    def _validate_remote(self, plan, progress: Progress) -> Outcome[Verdict]:
        """Ask the validator node about a plan. Called from the action's thread, it waits on
        the answer without spinning (the executor's other threads deliver it), and gives up
        as soon as the goal is canceled or out of time."""
        name = self.resolve_service_name(self._validator.srv_name)
        if not self._validator.wait_for_service(timeout_sec=2.0):
            return Outcome.failure(
                ErrorCode.NOT_AVAILABLE,
                f"validate was requested, but no validator answers on {name}; start it "
                "(scripts/launch.sh does) or send the goal with validate false.")
        future = self._validator.call_async(ValidatePlan.Request(plan=plan_msg(self.scene, plan)))
        answered = threading.Event()
        future.add_done_callback(lambda _: answered.set())
        deadline = time.monotonic() + self.validation_timeout
        while not answered.wait(0.05):
            if progress.should_stop():
                future.cancel()
                return progress.stopped()
            if time.monotonic() > deadline:
                future.cancel()
                return Outcome.failure(ErrorCode.TIMED_OUT,
                                       f"The validator on {name} did not answer within "
                                       f"{self.validation_timeout:g} s.")
        response = future.result()
        if response.error_code != ErrorCode.SUCCESS:
            return Outcome.failure(ErrorCode(response.error_code),
                                   f"The validator could not check the plan: "
                                   f"{response.error_message}")
        if response.valid:
            summary = f"valid ({response.validation_time:.2f} s)"
        else:
            first = response.violations[0]
            summary = (f"{len(response.violations)} violations, first {first.subject} at "
                       f"{first.time:.2f} s: {first.message}")
        return Outcome.success(Verdict(response.valid, list(response.violations), summary))

    def _get_scene(self, _request: GetScene.Request, response: GetScene.Response):
        fill_scene_response(self.scene, response)
        response.error_code = int(ErrorCode.SUCCESS)
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ContactPlannerNode, args)
