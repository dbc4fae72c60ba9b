"""The executor node: /locoman/execute_plan (action), a simulator bridge that plays plans,
and the owner of the world state (/locoman/world_state, transient local), which an operator
sets with /locoman/set_world_state.

Thin: it turns the goal's Plan into the core's, plays it with execution.player on the
simulated robot (the reference is copied to /joint_states, at ``rate`` Hz, stamped with
this node's clock; latch commands go out on /locoman/latch_events at their times), and
publishes the world state it leaves. With the goal's ``simulate``, the validator
(``validator_service``) first simulates the whole plan (forward dynamics under its joint
controller, with profiles), and the simulated positions and velocities are played instead
of the reference (execution.simulated). Cancel stops the robot along the path it plays
within its acceleration limits and holds. One goal at a time: a goal sent while one runs is
rejected.

For viewers (RViz, Foxglove): /robot_description (the URDF, transient local), /tf of every
link and object at every joint state and when the world changes, /tf_static (the URDF's
fixed joints and the supports, transient local), and scene_markers (MarkerArray, transient
local: the structure, the supports and every object where it is), republished when the
world changes and when an object moves to or from a hand or a support during a play
(execution.view: the MCAP export's tree and markers).

A real robot replaces ``SimulatedRobot`` (execution.player.Robot): the references to its
controller, the latch commands to its SIs' driver.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
from builtin_interfaces.msg import Time
from locoman_msgs.action import ExecutePlan
from locoman_msgs.msg import LatchCommand, WorldState
from locoman_msgs.srv import SetWorldState, ValidatePlan
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.durations import duration_msg
from locoman_common.ros.parameters import (
    ConfigurationError,
    declare_float,
    declare_int,
    declare_string,
    load_scene_parameter,
)
from locoman_common.ros.runtime import LocomanNode, guarded, run_node
from locoman_common.ros.state_messages import world_scene_from_msg
from locoman_planner.execution.player import PlayOptions, play
from locoman_planner.execution.simulated import Tracking, simulated_plan
from locoman_planner.execution.view import Contact, PlayedContact, WorldView
from locoman_planner.execution.world import WorldState as CoreWorldState
from locoman_planner.execution.world_check import checked_world, same_world
from locoman_planner.model.reassembly import mates_after
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.path_planner import PathOptions, PathPlanner
from locoman_planner.ros.controller_robot import ControllerRobot, declared_options
from locoman_planner.ros.conversions import (
    marker_array_msg,
    motion_from_msg,
    robot_fields_from_msg,
    task_plan_from_msg,
    tf_msg,
    world_latches_from_msg,
    world_state_msg,
)
from locoman_planner.ros.foxglove_view import FoxgloveView
from tf2_msgs.msg import TFMessage

FEEDBACK_PERIOD = 0.1  # s of wall time between feedback messages
VALIDATOR_DISCOVERY = 5.0  # s to wait for the validator's service to appear
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ROBOT_INTERFACES = ("simulated", "follow_joint_trajectory")


class SimulatedRobot:
    """The robot as the executor simulates it: it is where its reference puts it (the
    plan's, or with simulate the validator's simulated motion). Each reference goes out on
    /joint_states and /tf with the same stamp; the markers again when an object moves to
    or from a hand or a support."""

    def __init__(self, node: ExecutorNode, names: list[str], began: int, scale: float,
                 contact: PlayedContact) -> None:
        self.node, self.names, self.began, self.scale = node, names, began, scale
        now = Contact.of(node.world.contact)
        self.contact, self.shown = contact, (now.grasps, now.object_latches)
        self.last_q = np.zeros(len(names))

    def send_reference(self, time_s: float, q, v, a) -> None:
        # In integer nanoseconds: a float of epoch seconds resolves only 0.24 us.
        stamp = self.node.stamp_ns(self.began + int(round(time_s * 1e9)))
        message = JointState(name=self.names, position=[float(x) for x in q],
                             velocity=[float(x) for x in v])
        message.header.stamp = stamp
        self.node.joint_states.publish(message)
        self.last_q = np.asarray(q, dtype=float)
        # During a stop, time_s * scale runs ahead of the plan time: only a grounding switch
        # inside the stop would be shown early, and those happen at rest, where stops are
        # immediate.
        contact = self.contact.at(time_s * self.scale)
        # The markers show the objects only: again when one is grasped, released or placed
        # (a MarkerArray takes some 30 ms to build, three periods of the rate).
        objects = (contact.grasps, contact.object_latches)
        self.node.publish_view(contact, self.last_q, stamp, markers=objects != self.shown)
        self.shown = objects

    def joint_positions(self) -> None:
        return None  # it rests exactly at its last reference

    def send_latch(self, command) -> None:
        self.contact.sent(command)
        self.node.latch_events.publish(LatchCommand(
            time_from_start=duration_msg(command.time), interface_a=command.interface_a,
            interface_b=command.interface_b, rotation_index=int(command.rotation_index),
            latch=bool(command.latch)))


class ExecutorNode(LocomanNode):
    def __init__(self) -> None:
        super().__init__("executor")
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); the world starts in it.")
        self.file_scene = load_scene_parameter(self, scene_file, load_scene)
        self.rate = declare_float(self, "rate", 100.0,
                                  "Joint references (and /joint_states) per second, Hz.",
                                  1.0, 1000.0, read_only=True)
        self.max_time_scale = declare_float(
            self, "max_time_scale", 1.0,
            "Fastest time_scale a goal may ask for; 1 = as planned. Only a simulated robot may "
            "replay faster (a real one would break its velocity and acceleration limits).",
            1.0, 1000.0, read_only=True)
        validator = declare_string(
            self, "validator_service", "validate_plan",
            "The validator's ValidatePlan service (relative: in this node's namespace), which "
            "simulates the plan of a goal with simulate.")
        self.validator_timeout = declare_float(
            self, "validator_timeout", 120.0,
            "Longest wait (s) for the validator to simulate a plan of a goal with simulate.",
            1.0, 3600.0)
        self.robot_interface = declare_string(
            self, "robot_interface", "simulated",
            "simulated: the executor plays plans on a simulated robot. follow_joint_trajectory: "
            "it sends each motion segment between latch commands to controller_action "
            "(ros2_control's joint_trajectory_controller) and each latch command to "
            "si_driver_service (docs/ros2_control.md).")
        if self.robot_interface not in ROBOT_INTERFACES:
            raise ConfigurationError(f"{self.get_fully_qualified_name()}: parameter "
                                     f"robot_interface must be one of {ROBOT_INTERFACES}, not "
                                     f"{self.robot_interface!r}")
        self.world = CoreWorldState.initial(self.file_scene)
        self._paths = {}  # the planner's start check per scene, built at set_world_state
        group = ReentrantCallbackGroup()
        port = declare_int(self, "foxglove_port", 0,
                           "Port of a Foxglove WebSocket server with the executor's topics, "
                           "live (0: none).", 0, 65535, read_only=True)
        host = declare_string(self, "foxglove_host", "127.0.0.1",
                              "Address the Foxglove server binds to (0.0.0.0: every "
                              "interface; it has no authentication).")
        self.foxglove = FoxgloveView(self.get_fully_qualified_name(), host, port) \
            if port else None
        self.world_states = self._publisher(WorldState, "world_state", LATCHED)
        self.joint_states = self._publisher(JointState, "/joint_states", 10)
        self.latch_events = self._publisher(LatchCommand, "latch_events", 10)
        self.tf = self._publisher(TFMessage, "/tf", 100)
        self.tf_static = self._publisher(TFMessage, "/tf_static", LATCHED)
        self.markers = self._publisher(MarkerArray, "scene_markers", LATCHED)
        self.robot_description = self._publisher(String, "/robot_description", LATCHED)
        self._validator = self.create_client(ValidatePlan, validator, callback_group=group)
        self._controller = self._real_robot(group)
        self._busy = threading.Lock()
        self._action = ActionServer(
            self, ExecutePlan, "execute_plan", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=group)
        self._set_service = self.create_service(SetWorldState, "set_world_state",
                                                self._set_world, callback_group=group)
        self._publish_robot()
        self._publish_world()
        if self.foxglove is not None:
            self.get_logger().info(f"Foxglove: ws://{host}:{self.foxglove.port}")
        self.get_logger().info(f"ready: execute_plan, set_world_state, world_state "
                               f"({self.scene.name}, {self.scene.robot.name}; robot "
                               f"{self.robot_interface})")

    @property
    def scene(self):
        """The scene the robot is in now: the scene file's, or as a reconfiguration left it
        (its assembly and parked modules)."""
        return self.world.scene(self.file_scene)

    def _publish_robot(self) -> None:
        """/robot_description and /tf_static of the robot's assembly now."""
        self.view = WorldView(self.scene)
        self.robot_description.publish(String(data=self.scene.robot.urdf_text))
        contact = Contact.of(self.world.contact)
        self.tf_static.publish(tf_msg(self.view.tree(contact, self.world.contact.q).static,
                                      self.stamp(time.time())))

    def _real_robot(self, group) -> ControllerRobot | None:
        """The ros2_control backend (robot_interface follow_joint_trajectory), or None."""
        if self.robot_interface != "follow_joint_trajectory":
            return None
        return ControllerRobot(
            self, declare_string(self, "controller_action",
                                 "/joint_trajectory_controller/follow_joint_trajectory",
                                 "The robot's FollowJointTrajectory action."),
            declare_string(self, "si_driver_service", "/si_driver/command_latch",
                           "The SI driver's CommandLatch service."),
            declare_string(self, "joint_states_topic", "/joint_states",
                           "The robot's measured joints (its joint_state_broadcaster)."),
            self.scene.robot.joint_names, declared_options(self), group)

    def _publisher(self, message_type, topic: str, qos):
        """A publisher, mirrored to the Foxglove view when there is one."""
        publisher = self.create_publisher(message_type, topic, qos)
        if self.foxglove is None:
            return publisher
        return self.foxglove.mirror(publisher, latched=qos is LATCHED)

    def destroy_node(self) -> None:
        if self.foxglove is not None:
            self.foxglove.stop()
        super().destroy_node()

    @staticmethod
    def stamp(wall: float) -> Time:
        """The ROS time of a wall-clock instant (time.time() seconds)."""
        return ExecutorNode.stamp_ns(int(round(wall * 1e9)))

    @staticmethod
    def stamp_ns(nanoseconds: int) -> Time:
        """The ROS time of a wall-clock instant in ns (time.time_ns())."""
        return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)

    def _publish_world(self) -> None:
        """The world state, and the view of it (/tf, scene_markers); the robot's
        description too when a reconfiguration changed its assembly."""
        if self.view.scene is not self.scene:
            self._publish_robot()
        stamp = self.stamp(time.time())
        self.world_states.publish(world_state_msg(self.file_scene, self.world, stamp))
        self.publish_view(Contact.of(self.world.contact), self.world.contact.q, stamp, True)

    def publish_view(self, contact: Contact, q: np.ndarray, stamp: Time, markers: bool) -> None:
        """/tf of every link and object at ``contact`` and ``q``; the markers when asked."""
        self.tf.publish(tf_msg(self.view.tree(contact, q, supports=False).dynamic, stamp))
        if markers:
            self.markers.publish(marker_array_msg(self.view.markers(
                contact, q, {"sec": stamp.sec, "nanosec": stamp.nanosec})))

    def _set_world(self, request: SetWorldState.Request,
                   response: SetWorldState.Response) -> SetWorldState.Response:
        if not self._busy.acquire(blocking=False):
            outcome = Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                      "A plan is executing: set the world state once it has "
                                      "ended (or cancel it first).")
        else:
            try:
                with self.working():
                    outcome = guarded(self, lambda: self._take_world(request.world))
            finally:
                self._busy.release()
        response.error_code, response.error_message = int(outcome.code), outcome.message
        response.world = world_state_msg(self.file_scene, self.world, self.stamp(time.time()))
        if not outcome.ok:
            self.get_logger().warning(f"set_world_state refused: {outcome.message}")
        return response

    def _take_world(self, msg: WorldState) -> Outcome:
        """Check an operator's world and make it the world state (the same world again
        changes nothing, so that a request sent twice counts once)."""
        if msg.scene and msg.scene != self.file_scene.name:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"The world state is of the scene {msg.scene}; this executor "
                                   f"runs {self.file_scene.name}.")
        scene = world_scene_from_msg(self.file_scene, msg)
        if not scene.ok:
            return scene
        scene = scene.value
        if id(scene) not in self._paths:
            self._paths[id(scene)] = PathPlanner(scene, PathOptions())
        paths = self._paths[id(scene)]
        world = checked_world(scene, robot_fields_from_msg(msg.robot),
                              world_latches_from_msg(msg), self.world.revision + 1,
                              lambda state: paths.check_state(state, "start"))
        if not world.ok:
            return world
        taken = replace(world.value, rearranged=None if scene is self.file_scene else scene)
        if not same_world(self.world, taken):
            self.world = taken
            self._publish_world()
            self.get_logger().info(f"world state set by an operator (revision "
                                   f"{self.world.revision})")
        return Outcome.success(None)

    def _on_goal(self, _goal) -> GoalResponse:
        if not self._busy.acquire(blocking=False):
            self.get_logger().warning("goal rejected: a plan is being executed")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, handle) -> ExecutePlan.Result:
        result = ExecutePlan.Result()
        try:
            with self.working():
                self._run(handle, result)
        finally:
            self._busy.release()
        return result

    def _run(self, handle, result: ExecutePlan.Result) -> None:
        goal = handle.request
        scale = goal.time_scale or 1.0
        outcome = guarded(self, lambda: self._play(handle, scale, result))
        result.error_code = int(outcome.code)
        result.error_message = outcome.message
        result.world = world_state_msg(self.file_scene, self.world, self.stamp(time.time()))
        if outcome.ok and not result.completed:
            result.error_code = int(ErrorCode.CANCELED)
            result.error_message = (f"Stopped at {result.plan_time:.2f} s of plan time: "
                                    + ("the node is stopping." if self.stopping.is_set()
                                       else "the goal was canceled."))
        if handle.is_cancel_requested:
            handle.canceled()
        elif outcome.ok and result.completed:
            handle.succeed()
        else:
            handle.abort()

    def _play(self, handle, scale: float, result: ExecutePlan.Result) -> Outcome:
        try:
            options = PlayOptions(rate=self.rate, time_scale=scale,
                                  max_time_scale=self.max_time_scale)
        except ValueError as error:
            return Outcome.failure(ErrorCode.INVALID_GOAL, f"time_scale {scale:g}: {error}")
        plan = task_plan_from_msg(self.scene, handle.request.plan,
                                  self.world.contact.object_latches)
        if not plan.ok:
            return plan
        if self._controller is not None:
            if handle.request.simulate:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       "simulate is for the simulated robot; this executor "
                                       "drives a real one (robot_interface "
                                       "follow_joint_trajectory).")
            return self._drive(handle, plan.value, scale, result)
        reference = plan.value.trajectory
        names = list(self.scene.robot.joint_names)
        tracking = Tracking(reference, names)
        if handle.request.simulate:
            difference = self.world.difference(plan.value.start,
                                               latched=plan.value.start_latched)
            if difference:  # before the validator is asked to simulate it
                return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan does not start where "
                                                               f"the robot is: {difference}")
            simulated = self._simulate(handle, plan.value)
            if not simulated.ok:
                return simulated
            plan = simulated
        # The player keeps time on the monotonic clock, from its first reading, just after
        # this wall-clock reading: the stamps are that wall time plus the player's times.
        steps = [(s.start_time, s.grounded_end_effector) for s in plan.value.steps]
        began = time.time_ns()
        robot = SimulatedRobot(self, names, began, scale,
                               PlayedContact(self.scene, self.world, steps))
        last = [0.0]

        def on_progress(tau: float) -> None:
            if handle.request.simulate:  # the state just sent, at the plan time it was for
                tracking.add(tau, robot.last_q)
            now = time.monotonic()
            if now - last[0] >= FEEDBACK_PERIOD:
                last[0] = now
                index = sum(1 for s in plan.value.steps if s.start_time <= tau) - 1
                handle.publish_feedback(ExecutePlan.Feedback(
                    plan_time=tau, step_index=max(0, index),
                    latch_commands_sent=sum(1 for e in plan.value.latches if e.time <= tau)))

        played = play(self.scene, self.world, plan.value, robot, options,
                      clock=time.monotonic, sleep=time.sleep,
                      should_stop=lambda: handle.is_cancel_requested or self.stopping.is_set(),
                      on_progress=on_progress)
        if not played.ok:
            return played
        value = played.value
        self.world = value.world
        self._publish_world()
        result.completed, result.plan_time = value.completed, value.plan_time
        result.started = self.stamp_ns(began)
        result.latch_in_progress = value.latch_in_progress
        result.stop_duration = value.stop_duration
        result.stop_acceleration_ratio = value.stop_acceleration_ratio
        result.max_tracking_error, result.tracking_joint = tracking.error, tracking.joint
        return played

    def _drive(self, handle, plan, scale: float, result: ExecutePlan.Result) -> Outcome:
        """Execute through the robot's controller and SI driver; the world state is what
        they report, whatever the outcome."""
        if self.scene is not self.file_scene or mates_after(self.scene, plan.latches,
                                                             plan.trajectory.t[-1]):
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "A reconfiguration (and a plan for an assembly it left) is "
                                   "executed on the simulated robot only: the controller "
                                   "drives the joints of the scene file's assembly.")
        difference = self.world.difference(plan.start, latched=plan.start_latched)
        if difference:
            return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan does not start where "
                                                           f"the robot is: {difference}")
        began, last = time.time_ns(), [0.0]
        steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
        played = PlayedContact(self.scene, self.world, steps)
        tracking = Tracking(plan.trajectory, list(self.scene.robot.joint_names))

        def on_progress(tau: float, q: np.ndarray, latches_done: list) -> None:
            tracking.add(tau, q)
            now = time.monotonic()
            if now - last[0] >= FEEDBACK_PERIOD:
                last[0] = now
                played.events = latches_done
                self.publish_view(played.at(tau), q, self.stamp(time.time()), markers=False)
                index = sum(1 for s in plan.steps if s.start_time <= tau) - 1
                handle.publish_feedback(ExecutePlan.Feedback(
                    plan_time=tau, step_index=max(0, index),
                    latch_commands_sent=sum(1 for e in plan.latches if e.time <= tau)))

        outcome, executed = self._controller.execute(
            self.scene, self.world, plan, handle.request.plan, scale,
            lambda: handle.is_cancel_requested or self.stopping.is_set(), on_progress)
        if executed.world is not None:
            self.world = executed.world
            self._publish_world()
        result.completed, result.plan_time = executed.completed, executed.plan_time
        result.started = self.stamp_ns(began)
        result.max_tracking_error, result.tracking_joint = tracking.error, tracking.joint
        return outcome

    def _simulate(self, handle, plan) -> Outcome:
        """The plan with the validator's simulated motion as its trajectory. Called from the
        action's thread, it waits on the answer without spinning (the executor's other
        threads deliver it), and gives up when the goal is canceled, the node stops, the
        validator leaves or validator_timeout runs out."""
        name = self.resolve_service_name(self._validator.srv_name)
        if not self._validator.wait_for_service(timeout_sec=VALIDATOR_DISCOVERY):
            return Outcome.failure(
                ErrorCode.NOT_AVAILABLE,
                f"simulate was requested, but no validator answers on {name}; start it "
                "(scripts/launch.sh does) or send the goal with simulate false.")
        future = self._validator.call_async(ValidatePlan.Request(plan=handle.request.plan,
                                                                 include_profiles=True))
        answered = threading.Event()
        future.add_done_callback(lambda _: answered.set())
        deadline = time.monotonic() + self.validator_timeout
        while not answered.wait(0.05):
            if handle.is_cancel_requested or self.stopping.is_set():
                future.cancel()
                return Outcome.failure(ErrorCode.CANCELED,
                                       "Canceled while the validator simulated the plan; the "
                                       "robot did not move.")
            if not self._validator.service_is_ready():
                future.cancel()
                return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                       f"The validator on {name} left while it simulated the "
                                       "plan; the robot did not move.")
            if time.monotonic() > deadline:
                future.cancel()
                return Outcome.failure(ErrorCode.TIMED_OUT,
                                       f"The validator on {name} did not simulate the plan "
                                       f"within {self.validator_timeout:g} s (validator_timeout)"
                                       "; the robot did not move.")
        response = future.result()
        if response.error_code != ErrorCode.SUCCESS:
            return Outcome.failure(ErrorCode(response.error_code),
                                   f"The validator could not simulate the plan: "
                                   f"{response.error_message}")
        if not response.valid:
            first = response.violations[0]
            self.get_logger().warning(
                f"simulating a plan that breaks {len(response.violations)} constraints "
                f"(first {first.subject} at {first.time:.2f} s: {first.message})")
        motion = motion_from_msg(self.scene, response.torque_profile)
        if not motion.ok:
            return motion
        return simulated_plan(plan, *motion.value)


def main(args: list[str] | None = None) -> int:
    return run_node(ExecutorNode, args)
