"""The contact_planner node: /locoman/plan_task (action) and /locoman/get_scene (service).

Thin by design: it turns the goal into the core's TaskGoal, runs the core's TaskPlanner in
the action's own thread, and turns the outcome into result fields. Feedback comes from a
timer every ``feedback_period`` s while a goal runs; a cancel is seen by the search itself,
which polls for it.

One goal at a time: a goal that arrives while another is being planned is rejected, so
that no client has its work preempted by another. Goals plan in the latest world state on
world_state (transient local: the executor's, after the plans it executed), or in the scene
file's initial state until one has come: a goal with no start starts there, a goal with a
start of its own gives the robot only and finds the objects where the world has them. The
plans say which world they start in (Plan.start_latches), and the validator checks them
against the same world state. get_scene answers the scene file and, in its world and
object_poses, the scene as it is now.

Every goal ends with a result: when the node is asked to stop (SIGINT, SIGTERM), the goal
in flight is aborted with NOT_AVAILABLE "the planner is shutting down" within the stop's
grace (see ros/runtime.py). With validate, a validator is looked for before the search
(NOT_AVAILABLE at once when none is discovered), and one that leaves the graph while it
checks a plan ends the goal with NOT_AVAILABLE naming its service.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import threading
import time

from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, ValidatePlan
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.parameters import (
    ConfigurationError,
    apply_parameter_changes,
    declare_float,
    declare_int,
    declare_string,
    load_scene_parameter,
)
from locoman_common.ros.runtime import LocomanNode, guarded, run_node
from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner
from locoman_planner.contact.validated import Verdict, plan_validated
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.ik import IkOptions
from locoman_planner.motion.margin import DEFAULT_MARGIN, MAX_MARGIN
from locoman_planner.motion.path_planner import PathOptions
from locoman_planner.motion.timing import TimingOptions
from locoman_planner.ros.conversions import (
    fill_scene_response,
    graph_msg,
    plan_msg,
    task_goal_from_msg,
)

# s to wait for the validator's service to be discovered before a goal with validate fails.
_VALIDATOR_DISCOVERY = 1.5

# Parameters that a running node takes up from its next goal on (`ros2 param set`); the
# others (scene_file, sample_period, feedback_period, result_keep_time) are read-only.
DYNAMIC = ("max_planning_time", "w_vertex", "w_edge", "w_locomotion", "w_manipulation",
           "latch_duration", "max_nodes", "max_branch_cost", "step_planning_time",
           "optimality_gap", "walk_optimality_gap", "validation_reserve", "validation_timeout",
           "margin", "settle_time")


class ContactPlannerNode(LocomanNode):
    def __init__(self) -> None:
        super().__init__("contact_planner")
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file, load_scene)
        sample_period = declare_float(
            self, "sample_period", 0.01, "Period of the plan's trajectory samples, s.", 0.001, 1.0,
            read_only=True)
        feedback_period = declare_float(
            self, "feedback_period", 0.25, "Time between feedback messages, s.", 0.05, 0.5,
            read_only=True)
        result_keep_time = declare_float(
            self, "result_keep_time", 60.0,
            "How long a finished goal's result is kept for clients that ask for it, s.",
            1.0, 3600.0, read_only=True)
        self._declare_dynamic()
        kinetostatic = bool(self.declare_parameter("kinetostatic", True, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL, read_only=True,
            description="Where IK is redundant, the configuration with the least static load "
                        "(torque and SI load ratios) at latch, grasp, place and rest poses; "
                        "false: IK solutions as found.")).value)
        self._path_options = PathOptions(timing=TimingOptions(sample_period=sample_period),
                                         ik=IkOptions(kinetostatic=kinetostatic))
        values = {name: self.get_parameter(name).value for name in DYNAMIC}
        try:
            self._apply(values)
        except ValueError as error:
            raise ConfigurationError(f"{self.get_fully_qualified_name()}: {error}") from error
        self.planner = TaskPlanner(self.scene, self._options)
        # The scene file's planner, and one per arrangement a reconfiguration left.
        self._planners = {id(self.scene): self.planner}
        apply_parameter_changes(self, self._apply)
        self._busy = threading.Lock()
        self._active: tuple | None = None  # (goal handle, Progress) of the goal being planned
        self._action = ActionServer(
            self, PlanTask, "plan_task",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
            result_timeout=int(math.ceil(result_keep_time)),
        )
        self._feedback_timer = self.create_timer(
            feedback_period, self._publish_feedback,
            callback_group=MutuallyExclusiveCallbackGroup())
        self._validator = self.create_client(ValidatePlan, "validate_plan",
                                             callback_group=ReentrantCallbackGroup())
        # A goal with no start plans from the latest world state (the executor's), once one
        # has come; until then from the scene file's initial state. (contact state, the
        # scene it is in: the file's, or as a reconfiguration left it)
        self._world: tuple | None = None
        self._world_message = None  # the same, as it came (for get_scene)
        self.follow_world_state(self.scene, self._on_world)
        self._scene_service = self.create_service(
            GetScene, "get_scene", self._get_scene,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: plan_task, get_scene ({self.scene.name}, "
                               f"{self.scene.robot.name})")

    def _declare_dynamic(self) -> None:
        """Declare the parameters of DYNAMIC: those a running node takes up from its next
        goal on (_apply builds the goals' options of them)."""
        declare_float(self, "max_planning_time", 30.0,
                      "Planning budget in s for a goal whose max_planning_time is 0.", 0.1, 3600.0)
        for name in ("w_vertex", "w_edge", "w_locomotion", "w_manipulation"):
            declare_float(self, name, 1.0, f"Default {name} (dimensionless) for a goal that "
                          "gives 0.", 0.0, 1000.0)
        declare_float(self, "latch_duration", 2.0, "Rest while an SI latches or unlatches, s.",
                      0.01, 60.0)
        declare_float(self, "settle_time", 0.5,
                      "Rest at latched-ready before each latch command, for a robot whose model "
                      "is not exact to come to rest, s.", 0.0, 60.0)
        declare_float(self, "validation_reserve", 0.2,
                      "A goal with validate: the fraction of its budget kept for validation once "
                      "a plan is found (the search stops improving it then).", 0.0, 0.9)
        declare_float(self, "validation_timeout", 60.0,
                      "How long to wait for the validator's answer on one plan, s.", 1.0, 3600.0)
        # Limits of the locomotion search: off (0) by default, the goal's time budget bounds it.
        declare_int(self, "max_nodes", 0,
                    "Locomotion search: states reached before it stops; 0 = no limit.")
        declare_float(self, "max_branch_cost", 0.0,
                      "Locomotion search: a branch costing more is not explored; 0 = no limit.",
                      0.0, 1e9)
        declare_float(self, "step_planning_time", 3.0,
                      "Locomotion search: the most time one step's motion may take to plan, s.",
                      0.01, 600.0)
        declare_float(self, "optimality_gap", 1.0,
                      "Loco-manipulation: after a plan of cost C, try only groundings whose bound "
                      "is below C / (1 + gap); 0 = until none can beat C.", 0.0, 1e9)
        declare_float(self, "walk_optimality_gap", 1.0,
                      "Locomotion search: once a walk of cost C is found, stop when nothing left "
                      "can cost less than C / (1 + gap); 0 = the cheapest walk.", 0.0, 1e9)
        declare_float(self, "margin", DEFAULT_MARGIN,
                      "Headroom for a goal whose margin is -1 (unset): the fraction of every "
                      "joint velocity, acceleration and torque limit and SI load limit that "
                      f"plans keep free, in [0, {MAX_MARGIN:g}).", 0.0, MAX_MARGIN)

    def _apply(self, values: dict) -> None:
        """Build the options of the next goals from the parameters' values; ValueError (the
        core's reason) when they do not go together."""
        locomotion = LocomotionOptions(
            w_vertex=values["w_vertex"], w_edge=values["w_edge"], max_nodes=values["max_nodes"],
            max_branch_cost=values["max_branch_cost"],
            step_planning_time=values["step_planning_time"],
            optimality_gap=values["walk_optimality_gap"])
        options = TaskOptions(
            path=dataclasses.replace(self._path_options, margin=values["margin"]),
            locomotion=locomotion,
            w_locomotion=values["w_locomotion"], w_manipulation=values["w_manipulation"],
            max_planning_time=values["max_planning_time"],
            latch_duration=values["latch_duration"], settle_time=values["settle_time"],
            optimality_gap=values["optimality_gap"])
        # One assignment each, read once per goal: a goal in flight keeps what it started with.
        self._options = options
        self._validation = (values["validation_reserve"], values["validation_timeout"])

    def _on_world(self, state, message, scene) -> None:
        # One assignment each: a goal reads _world once, get_scene _world_message once.
        self._world = (state, scene)
        self._world_message = message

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
        with self.working():
            try:
                self._run_goal(handle, result)
            finally:
                self._active = None
                self._busy.release()
        return result

    def _run_goal(self, handle, result: PlanTask.Result) -> None:
        goal = handle.request
        world, scene = self._world or (None, self.scene)
        # The options of this goal: parameters set while it runs apply from the next one.
        if id(scene) not in self._planners:
            self._planners[id(scene)] = TaskPlanner(scene, self._options)
        planner = copy.copy(self._planners[id(scene)])
        planner.options = self._options
        budget = goal.max_planning_time or planner.options.max_planning_time
        progress = Progress(budget, canceled=lambda: (handle.is_cancel_requested
                                                      or self.stopping.is_set()))
        self._active = (handle, progress)
        outcome = (self.shutting_down("planner") if self.stopping.is_set()
                   else guarded(self, lambda: self._plan(planner, goal, progress, world)))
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
            if planned.robustness is not None:
                result.robustness_measured = True
                result.robustness, result.robustness_binding = planned.robustness
        if outcome.ok:
            result.plan = plan_msg(scene, planned.plan)
            result.alternatives = [plan_msg(scene, p) for p in planned.alternatives]
            result.alternatives_validated = planned.alternative_flags()
            if planned.graph is not None:
                result.graph = graph_msg(planned.graph)
        if handle.is_cancel_requested or self.stopping.is_set():
            # Whatever the search returned when it was cut short is not the answer to the
            # goal (a validate goal's plan may not have been checked): no plan.
            result.plan = type(result.plan)()
            result.alternatives = []
            result.alternatives_validated = []
            result.graph = type(result.graph)()
        if handle.is_cancel_requested:
            result.error_code = int(ErrorCode.CANCELED)
            result.error_message = "The goal was canceled."
            handle.canceled()
        elif self.stopping.is_set():
            stopped = self.shutting_down("planner")
            result.error_code = int(stopped.code)
            result.error_message = stopped.message
            handle.abort()
            self.get_logger().info("goal aborted: the node is stopping")
        elif outcome.ok:
            handle.succeed()
        else:
            handle.abort()

    def _plan(self, planner: TaskPlanner, goal: PlanTask.Goal, progress: Progress,
              world) -> Outcome:
        """Plan ``goal`` in the planner's scene, from ``world`` (a contact state; None: the
        scene file's start) unless the goal gives a start."""
        task_goal = task_goal_from_msg(planner.scene, goal, world)
        if not task_goal.ok:
            return task_goal
        if not goal.validate:
            return planner.plan(task_goal.value, progress)
        reserve, timeout = self._validation
        # Before planning: a goal that cannot be validated fails now, not after the search.
        name = self.resolve_service_name(self._validator.srv_name)
        if not self._validator.wait_for_service(timeout_sec=_VALIDATOR_DISCOVERY):
            return Outcome.failure(
                ErrorCode.NOT_AVAILABLE,
                f"validate was requested, but no validator answers on {name}; start it "
                "(scripts/launch.sh does) or send the goal with validate false.")
        robustness = bool(goal.measure_robustness)
        return plan_validated(planner, task_goal.value, progress,
                              lambda plan: self._validate_remote(plan, progress, timeout,
                                                                 robustness, planner.scene),
                              validation_reserve=reserve)

    def _validate_remote(self, plan, progress: Progress, timeout: float,
                         robustness: bool, scene) -> Outcome[Verdict]:
        """Ask the validator node about a plan. Called from the action's thread, it waits on
        the answer without spinning (the executor's other threads deliver it), and gives up
        as soon as the goal is canceled or out of time, or the validator leaves the graph."""
        name = self.resolve_service_name(self._validator.srv_name)
        if not self._validator.wait_for_service(timeout_sec=_VALIDATOR_DISCOVERY):
            return Outcome.failure(
                ErrorCode.NOT_AVAILABLE,
                f"validate was requested, but the validator on {name} is gone; start it "
                "(scripts/launch.sh does) or send the goal with validate false.")
        asked = self._validator_servers(name)
        future = self._validator.call_async(ValidatePlan.Request(
            plan=plan_msg(scene, plan), measure_robustness=robustness))
        answered = threading.Event()
        future.add_done_callback(lambda _: answered.set())
        deadline = time.monotonic() + timeout
        while not answered.wait(0.05):
            if progress.should_stop():
                future.cancel()
                return progress.stopped()
            # Killed while it checked the plan: DDS drops its endpoints when its lease ends
            # (ros/runtime.py), even if scripts/launch.sh has started another meanwhile.
            if not self._validator.service_is_ready() or (
                    asked and not asked & self._validator_servers(name)):
                future.cancel()
                return Outcome.failure(
                    ErrorCode.NOT_AVAILABLE,
                    f"The validator on {name} stopped answering while it checked the plan "
                    "(it left the ROS graph); send the goal again when it is back "
                    "(scripts/launch.sh restarts it), or without validate.")
            if time.monotonic() > deadline:
                future.cancel()
                return Outcome.failure(ErrorCode.TIMED_OUT,
                                       f"The validator on {name} did not answer within "
                                       f"{timeout:g} s.")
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
        measured = ((response.robustness, response.robustness_binding)
                    if response.robustness_measured else None)
        return Outcome.success(Verdict(response.valid, list(response.violations), summary,
                                       measured))

    def _validator_servers(self, name: str) -> set[bytes]:
        """The ids of the validator servers on the graph now (the writers of the service's
        replies, in the DDS middlewares' naming; empty if it is another's)."""
        infos = self.get_publishers_info_by_topic(f"rr{name}Reply", no_mangle=True)
        return {bytes(info.endpoint_gid) for info in infos}

    def _get_scene(self, _request: GetScene.Request, response: GetScene.Response):
        world = self._world
        fill_scene_response(self.scene if world is None else world[1], response,
                            self._world_message)
        response.error_code = int(ErrorCode.SUCCESS)
        return response


def main(args: list[str] | None = None) -> int:
    return run_node(ContactPlannerNode, args)
