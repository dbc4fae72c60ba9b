"""The executor node: /locoman/execute_plan (action), a simulator bridge that plays plans,
and the owner of the world state (/locoman/world_state, transient local).

Thin: it turns the goal's Plan into the core's, plays it with execution.player on the
simulated robot (the reference is copied to /joint_states, at ``rate`` Hz, stamped with
this node's clock; latch commands go out on /locoman/latch_events at their times), and
publishes the world state it leaves. Cancel stops the robot along its path within its
acceleration limits and holds. One goal at a time: a goal sent while one runs is rejected.
A real robot replaces ``SimulatedRobot`` (execution.player.Robot): the references to its
controller, the latch commands to its SIs' driver.
"""

from __future__ import annotations

import threading
import time

from builtin_interfaces.msg import Time
from locoman_msgs.action import ExecutePlan
from locoman_msgs.msg import LatchCommand, WorldState
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.execution.player import PlayOptions, play
from locoman_planner.execution.world import WorldState as CoreWorldState
from locoman_planner.ros.conversions import task_plan_from_msg, world_state_msg
from locoman_planner.ros.durations import duration_msg
from locoman_planner.ros.parameters import declare_float, declare_string, load_scene_parameter
from locoman_planner.ros.runtime import LocomanNode, guarded, run_node

FEEDBACK_PERIOD = 0.1  # s of wall time between feedback messages
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class SimulatedRobot:
    """The robot as the executor simulates it: it follows its reference exactly."""

    def __init__(self, node: ExecutorNode, names: list[str], began: float) -> None:
        self.node, self.names, self.began = node, names, began

    def send_reference(self, time_s: float, q, v, a) -> None:
        message = JointState(name=self.names, position=[float(x) for x in q],
                             velocity=[float(x) for x in v])
        message.header.stamp = self.node.stamp(self.began + time_s)
        self.node.joint_states.publish(message)

    def send_latch(self, command) -> None:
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
        self.scene = load_scene_parameter(self, scene_file)
        self.rate = declare_float(self, "rate", 100.0,
                                  "Joint references (and /joint_states) per second, Hz.",
                                  1.0, 1000.0, read_only=True)
        self.max_time_scale = declare_float(
            self, "max_time_scale", 1.0,
            "Fastest time_scale a goal may ask for; 1 = as planned. Only a simulated robot may "
            "replay faster (a real one would break its velocity and acceleration limits).",
            1.0, 1000.0, read_only=True)
        self.world = CoreWorldState.initial(self.scene)
        self.world_states = self.create_publisher(WorldState, "world_state", LATCHED)
        self.joint_states = self.create_publisher(JointState, "/joint_states", 10)
        self.latch_events = self.create_publisher(LatchCommand, "latch_events", 10)
        self._busy = threading.Lock()
        self._action = ActionServer(
            self, ExecutePlan, "execute_plan", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup())
        self._publish_world()
        self.get_logger().info(f"ready: execute_plan, world_state ({self.scene.name}, "
                               f"{self.scene.robot.name})")

    @staticmethod
    def stamp(wall: float) -> Time:
        """The ROS time of a wall-clock instant (time.time() seconds)."""
        nanoseconds = int(round(wall * 1e9))
        return Time(sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)

    def _publish_world(self) -> None:
        self.world_states.publish(world_state_msg(self.scene, self.world, self.stamp(time.time())))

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
        result.world = world_state_msg(self.scene, self.world, self.stamp(time.time()))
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
        # The player keeps time on the monotonic clock, from its first reading, just after
        # this wall-clock reading: the stamps are that wall time plus the player's times.
        began = time.time()
        robot = SimulatedRobot(self, list(self.scene.robot.joint_names), began)
        last = [0.0]

        def on_progress(tau: float) -> None:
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
        result.started = self.stamp(began)
        result.latch_in_progress = value.latch_in_progress
        result.stop_duration = value.stop_duration
        result.stop_acceleration_ratio = value.stop_acceleration_ratio
        return played


def main(args: list[str] | None = None) -> int:
    return run_node(ExecutorNode, args)
