"""The path_planner node: /locoman/plan_path (service), the path-planning layer.

Thin: it turns the request into the core's PathRequest, runs the core's PathPlanner, and
turns the outcome into response fields. When the node is asked to stop, a request being
planned is cut short and answered NOT_AVAILABLE "shutting down", as are those that arrive
meanwhile (see ros/runtime.py). max_planning_time and margin can be set at run time; the
others are read-only.
A request's margin of -1 (the field's default) takes the margin parameter's.

It plans in the latest world state on world_state (transient local: the executor's, after
the plans it executed), or in the scene file's initial state until one has come: a
request's start gives the robot only, the objects are where the world has them.
"""

from __future__ import annotations

import math

from locoman_msgs.srv import PlanPath
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.parameters import (
    ConfigurationError,
    apply_parameter_changes,
    declare_float,
    declare_string,
    load_scene_parameter,
)
from locoman_common.ros.runtime import LocomanNode, guarded, run_node
from locoman_common.ros.state_messages import contact_state_from_msg
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.ik import IkOptions
from locoman_planner.motion.margin import DEFAULT_MARGIN, MAX_MARGIN, kept_margins, margin_error
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest
from locoman_planner.motion.timing import TimingOptions
from locoman_planner.ros.conversions import margin_from_msg, trajectory_msg


class PathPlannerNode(LocomanNode):
    def __init__(self) -> None:
        super().__init__("path_planner")
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file, load_scene)
        self.max_planning_time = declare_float(
            self, "max_planning_time", 5.0,
            "Planning budget in s for a request whose max_planning_time is 0.", 0.01, 600.0)
        self.sample_period = declare_float(
            self, "sample_period", 0.01, "Period of the trajectory's samples, s.", 0.001, 1.0,
            read_only=True)
        self.jerk_limit = declare_float(
            self, "jerk_limit", 2.0, "Joint jerk limit for jerk_limited requests, rad/s^3.",
            0.01, 1000.0, read_only=True)
        self.approach_distance = declare_float(
            self, "approach_distance", 0.05,
            "Length of the Cartesian approach and retreat along the SI axis, m.", 0.001, 0.5,
            read_only=True)
        self.kinetostatic = bool(self.declare_parameter("kinetostatic", True, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL, read_only=True,
            description="Where IK is redundant, the goal configuration with the least static "
                        "load (torque and SI load ratios); false: IK solutions as found.")).value)
        self.margin = declare_float(
            self, "margin", DEFAULT_MARGIN,
            "Headroom for a request whose margin is -1 (unset): the fraction of every joint "
            "velocity, acceleration and torque limit and SI load limit that motions keep free, "
            f"in [0, {MAX_MARGIN:g}).", 0.0, MAX_MARGIN)
        if margin_error(self.margin):
            raise ConfigurationError(f"{self.get_fully_qualified_name()}: "
                                     f"{margin_error(self.margin)}")
        self._planners: dict[tuple[int, bool, float], PathPlanner] = {}
        apply_parameter_changes(self, self._apply)
        # Where the objects are and the scene the robot is in (the file's, or as a
        # reconfiguration left it): the latest world state's, the scene file's until one came.
        self._world = (dict(self.scene.object_latches), self.scene)
        self.follow_world_state(self.scene, self._on_world)
        self._service = self.create_service(
            PlanPath, "plan_path", self._plan_path,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: plan_path ({self.scene.name}, {self.scene.robot.name})")

    def _apply(self, values: dict) -> None:
        if margin_error(values["margin"]):
            raise ValueError(margin_error(values["margin"]))
        self.max_planning_time = float(values["max_planning_time"])
        self.margin = float(values["margin"])

    def _on_world(self, state, _message, scene) -> None:
        # The world's held object is on no support: a request that holds nothing finds
        # it nowhere (the request's start says what the robot holds).
        self._world = (state.object_latches, scene)  # one assignment: a request reads it once

    def _planner(self, scene, jerk_limited: bool, margin: float) -> PathPlanner:
        key = (id(scene), jerk_limited, margin)
        if key not in self._planners:
            timing = TimingOptions(sample_period=self.sample_period, jerk_limited=jerk_limited,
                                   jerk_limit=self.jerk_limit)
            self._planners[key] = PathPlanner(
                scene, PathOptions(timing=timing, approach_distance=self.approach_distance,
                                        ik=IkOptions(kinetostatic=self.kinetostatic),
                                        margin=margin))
        return self._planners[key]

    def _plan_path(self, request: PlanPath.Request, response: PlanPath.Response):
        with self.working():
            return self._answer(request, response)

    def _answer(self, request: PlanPath.Request, response: PlanPath.Response):
        objects, scene = self._world
        outcome = (self.shutting_down("path planner") if self.stopping.is_set()
                   else guarded(self, lambda: self._plan(request, objects, scene)))
        if self.stopping.is_set() and not outcome.ok:  # cut short: not the request's answer
            outcome = self.shutting_down("path planner")
        response.error_code = int(outcome.code)
        response.error_message = outcome.message
        if outcome.ok:
            planned = outcome.value
            response.trajectory = trajectory_msg(scene.robot.joint_names, planned.trajectory)
            response.max_torque_ratio = planned.max_torque_ratio
            response.max_wrench_ratio = planned.max_wrench_ratio
            response.planning_time = planned.planning_time
            robot, trajectory = scene.robot, planned.trajectory
            kept = kept_margins(trajectory.v, trajectory.a, robot.velocity_limit,
                                robot.acceleration_limit, planned.max_torque_ratio,
                                planned.max_wrench_ratio)
            response.margin = planned.margin
            response.velocity_margin, response.acceleration_margin = (kept.velocity,
                                                                      kept.acceleration)
            response.torque_margin, response.wrench_margin = kept.torque, kept.wrench
        return response

    def _plan(self, request: PlanPath.Request, objects: dict, scene) -> Outcome:
        """Plan ``request`` in ``scene`` (the world's), with the objects at ``objects``."""
        state = contact_state_from_msg(scene, request.start, objects)
        if not state.ok:
            return state
        budget = request.max_planning_time or self.max_planning_time
        if not math.isfinite(budget) or budget <= 0:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "max_planning_time must be a positive number of seconds.")
        goal_q = None
        if len(request.goal_joint_positions):
            if request.goal_interface:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       "Give goal_joint_positions or goal_interface, not both.")
            names = list(request.start.joint_state.name) or list(scene.robot.joint_names)
            if len(request.goal_joint_positions) != len(names):
                return Outcome.failure(
                    ErrorCode.INVALID_GOAL,
                    f"goal_joint_positions has {len(request.goal_joint_positions)} values; the "
                    f"robot's joints (in start.joint_state.name order) are {len(names)}.")
            if not all(math.isfinite(v) for v in request.goal_joint_positions):
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       "goal_joint_positions has a NaN or infinite value.")
            goal_q = scene.robot.home.copy()
            for name, value in zip(names, request.goal_joint_positions):
                goal_q[scene.robot.joint_index(name)] = value
        elif not request.goal_interface:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "Give a goal: goal_joint_positions or goal_interface.")
        margin = margin_from_msg(request.margin)
        margin = self.margin if margin is None else margin
        if margin_error(margin):
            return Outcome.failure(ErrorCode.INVALID_GOAL, margin_error(margin))
        core_request = PathRequest(
            state.value, goal_q=goal_q, goal_interface=request.goal_interface,
            goal_rotation_index=int(request.goal_rotation_index),
            placed_interface=request.placed_interface,
            moving_end_effector=request.moving_end_effector,
            cartesian_approach=bool(request.cartesian_approach), max_planning_time=budget,
            seed=int(request.seed))
        return self._planner(scene, bool(request.jerk_limited), margin).plan(
            core_request, should_stop=self.stopping.is_set)


def main(args: list[str] | None = None) -> int:
    return run_node(PathPlannerNode, args)

