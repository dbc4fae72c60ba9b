"""Stand-ins for a real robot's control stack, to try the executor's follow_joint_trajectory
backend without hardware (and to test it): a trajectory controller and an SI driver.

``mock_controller`` publishes /joint_states (from ``initial_positions``, then where each goal
left it) and serves control_msgs FollowJointTrajectory as ros2_control's
joint_trajectory_controller (Jazzy) does: it refuses a goal that breaks that controller's
acceptance rules (ros/controller_rules.py), follows an accepted trajectory at ``rate`` Hz
(linear in position between points), reports feedback (desired, actual, error), aborts
with PATH_TOLERANCE_VIOLATED when the actual position leaves a goal's path tolerance while
moving, and at the end succeeds within the goal tolerance or aborts with
GOAL_TOLERANCE_VIOLATED after goal_time_tolerance. Its actual positions are the desired ones
plus ``position_offset`` (rad), and from ``disturb_after`` s into a goal plus
``disturbance`` (rad), to exercise the tolerances; with ``hang`` it never ends a goal (a
stuck controller). A cancel holds where it is.

``mock_si_driver`` serves locoman_msgs CommandLatch: every pair latches or unlatches after
``latch_duration`` s, except the pairs of ``fail_pairs`` ("a|b"), which answer
MECHANISM_FAILED and stay as they were.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from locoman_msgs.srv import CommandLatch
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from control_msgs.action import FollowJointTrajectory
from locoman_common.ros.durations import duration_msg, seconds
from locoman_common.ros.parameters import ConfigurationError, declare_float, declare_string
from locoman_common.ros.runtime import LocomanNode, run_node
from locoman_planner.ros.controller_rules import trajectory_problems

Result = FollowJointTrajectory.Result


class MockController(LocomanNode):
    def __init__(self) -> None:
        super().__init__("mock_controller")
        self.joints = list(self.declare_parameter(
            "joints", Parameter.Type.STRING_ARRAY).value or [])
        if not self.joints:
            raise ConfigurationError("mock_controller: give its joints (-p joints:=[j1, j2, ...])")
        action = declare_string(self, "action_name",
                                "/joint_trajectory_controller/follow_joint_trajectory",
                                "The FollowJointTrajectory action it serves.")
        self.rate = declare_float(self, "rate", 50.0, "Control and feedback rate, Hz.", 1.0,
                                  1000.0)
        self.offset = declare_float(self, "position_offset", 0.0,
                                    "Actual minus desired position, rad, every joint.", -10, 10)
        self.disturb_after = declare_float(self, "disturb_after", -1.0,
                                           "Seconds into each goal when the disturbance "
                                           "starts (< 0: never).", -1.0, 1e6)
        self.disturbance = declare_float(self, "disturbance", 0.0,
                                         "Extra actual position error, rad, every joint.",
                                         -10, 10)
        self.hang = self.declare_parameter("hang", False).value  # never end a goal itself
        # false: refuse every goal, as a controller that is not active does
        self.active = self.declare_parameter("active", True).value
        start = self.declare_parameter("initial_positions", Parameter.Type.DOUBLE_ARRAY).value
        # Where the robot is (rad, in ``joints`` order), published on /joint_states at the
        # rate as a joint_state_broadcaster does; None until known.
        self.q = np.array(start, dtype=float) if start else None
        self._states = self.create_publisher(JointState, "/joint_states", 10)
        self.create_timer(1.0 / self.rate, self._publish_state)
        self.goals = 0
        self._lock = threading.Lock()
        self._server = ActionServer(self, FollowJointTrajectory, action,
                                    execute_callback=self._execute, goal_callback=self._on_goal,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT,
                                    callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"ready: {self.resolve_service_name(action)} for "
                               f"{len(self.joints)} joints")

    def _publish_state(self) -> None:
        if self.q is not None:
            message = JointState(name=self.joints, position=self.q.tolist())
            message.header.stamp = self.get_clock().now().to_msg()
            self._states.publish(message)

    def _on_goal(self, goal) -> GoalResponse:
        if not self.active:
            self.get_logger().error("Can't accept new action goals. Controller is not running.")
            return GoalResponse.REJECT
        problems = trajectory_problems(goal.trajectory, self.joints)
        if problems:
            self.get_logger().error(f"Rejected the goal: {'; '.join(problems)}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, handle) -> Result:
        with self._lock:
            self.goals += 1
            return self._follow(handle)

    def _follow(self, handle) -> Result:
        goal = handle.request
        trajectory = goal.trajectory
        order = [list(trajectory.joint_names).index(n) for n in self.joints]
        times = np.array([seconds(p.time_from_start) for p in trajectory.points])
        points = np.array([[p.positions[k] for k in order] for p in trajectory.points])
        path = _tolerances(goal.path_tolerance, self.joints)
        final = _tolerances(goal.goal_tolerance, self.joints)
        began, period = time.monotonic(), 1.0 / self.rate
        end = float(times[-1]) + seconds(goal.goal_time_tolerance)
        while True:
            elapsed = time.monotonic() - began
            desired = np.array([np.interp(elapsed, times, points[:, j])
                                for j in range(len(self.joints))])
            actual = desired + self.offset
            if 0.0 <= self.disturb_after <= elapsed:
                actual = actual + self.disturbance
            self.q = actual
            error = desired - actual
            handle.publish_feedback(self._feedback(elapsed, desired, actual, error))
            if handle.is_cancel_requested:
                handle.canceled()
                return Result(error_code=Result.SUCCESSFUL, error_string="canceled: holding")
            moving = elapsed < times[-1] or self.hang
            if moving and np.any((path > 0) & (np.abs(error) > path)):
                return self._abort(handle, Result.PATH_TOLERANCE_VIOLATED, error, path)
            if not moving:
                if not np.any((final > 0) & (np.abs(error) > final)):
                    handle.succeed()
                    return Result(error_code=Result.SUCCESSFUL)
                if elapsed > end:
                    return self._abort(handle, Result.GOAL_TOLERANCE_VIOLATED, error, final)
            time.sleep(period)

    def _feedback(self, elapsed: float, desired, actual, error):
        stamp = duration_msg(elapsed)
        message = FollowJointTrajectory.Feedback(joint_names=self.joints)
        message.header.stamp = self.get_clock().now().to_msg()
        message.desired = JointTrajectoryPoint(positions=desired.tolist(), time_from_start=stamp)
        message.actual = JointTrajectoryPoint(positions=actual.tolist(), time_from_start=stamp)
        message.error = JointTrajectoryPoint(positions=error.tolist(), time_from_start=stamp)
        return message

    def _abort(self, handle, code: int, error, tolerance) -> Result:
        worst = int(np.argmax(np.abs(error) - np.where(tolerance > 0, tolerance, np.inf)))
        words = (f"joint {self.joints[worst]} is {abs(error[worst]):.4f} rad off its "
                 f"reference (tolerance {tolerance[worst]:.4f} rad)")
        self.get_logger().warning(f"Aborted: {words}")
        handle.abort()
        return Result(error_code=code, error_string=words)


class MockSIDriver(LocomanNode):
    def __init__(self) -> None:
        super().__init__("mock_si_driver")
        service = declare_string(self, "service_name", "/si_driver/command_latch",
                                 "The CommandLatch service it serves.")
        self.duration = declare_float(self, "latch_duration", 0.1,
                                      "Seconds a latch or unlatch takes.", 0.0, 60.0)
        self.fail = {tuple(sorted(p.split("|"))) for p in self.declare_parameter(
            "fail_pairs", Parameter.Type.STRING_ARRAY).value or []}
        self.latched: set[tuple[str, str]] = set()
        self.commands: list = []
        self._service = self.create_service(CommandLatch, service, self._command,
                                            callback_group=ReentrantCallbackGroup())
        self.get_logger().info(f"ready: {self.resolve_service_name(service)}")

    def _command(self, request, response):
        command = request.command
        pair = tuple(sorted((command.interface_a, command.interface_b)))
        self.commands.append(command)
        time.sleep(self.duration)
        if pair in self.fail:
            response.result = CommandLatch.Response.MECHANISM_FAILED
            response.message = f"the {pair[0]}|{pair[1]} mechanism jammed (fail_pairs)"
        else:
            (self.latched.add if command.latch else self.latched.discard)(pair)
            response.result = CommandLatch.Response.DONE
        response.latched = pair in self.latched
        self.get_logger().info(f"{'latch' if command.latch else 'unlatch'} {pair[0]}|"
                               f"{pair[1]}: {response.result}")
        return response


def _tolerances(tolerances, joints: list[str]) -> np.ndarray:
    """Position tolerance per joint (rad; 0: unchecked), from a goal's JointTolerance list."""
    by_name = {t.name: t.position for t in tolerances}
    return np.array([max(0.0, by_name.get(n, 0.0)) for n in joints])


def controller_main(args: list[str] | None = None) -> int:
    return run_node(MockController, args)


def si_driver_main(args: list[str] | None = None) -> int:
    return run_node(MockSIDriver, args)
