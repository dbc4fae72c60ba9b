"""The executor's real-robot backend (robot_interface: follow_joint_trajectory): a plan sent
to the robot's trajectory controller and SI driver, segment by segment.

Each motion segment between two latch commands (execution.segments) goes to ros2_control's
joint_trajectory_controller as one control_msgs FollowJointTrajectory goal, each latch
command to the SI driver (locoman_msgs CommandLatch), each awaited before the next. Nothing
is sent unless the robot's measured joints (its joint states) are at the plan's start. The
world state is built from what the robot reports: its joint states after each goal (the
controller's feedback while it moves) and the driver's measured latch state, never from the
plan alone. A cancel is passed on to the controller, which then holds where it is (its own
stop). Units: s, rad.

It runs in the executor's action thread and never spins: the futures complete on the
executor's other threads (a reentrant group), and it waits on events.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from action_msgs.msg import GoalStatus
from locoman_msgs.msg import LatchCommand
from locoman_msgs.srv import CommandLatch
from rclpy.action import ActionClient
from sensor_msgs.msg import JointState

from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.durations import duration_msg, seconds
from locoman_common.ros.parameters import declare_float
from locoman_planner.contact.plan import LatchEvent, TaskPlan
from locoman_planner.execution.segments import TIME_TOLERANCE, controller_steps
from locoman_planner.execution.world import WorldState
from locoman_planner.ros.controller_rules import segment_msg, trajectory_problems

POLL = 0.02  # s between looks at a stop request while waiting
GONE_AFTER = 5.0  # s a controller may be missing from the ROS graph before it counts as gone
RESULT_NAMES = {0: "SUCCESSFUL", -1: "INVALID_GOAL", -2: "INVALID_JOINTS",
                -3: "OLD_HEADER_TIMESTAMP", -4: "PATH_TOLERANCE_VIOLATED",
                -5: "GOAL_TOLERANCE_VIOLATED"}
LATCH_RESULTS = {0: "DONE", 1: "NOT_MATED", 2: "MECHANISM_FAILED", 3: "UNKNOWN_INTERFACE",
                 4: "REFUSED"}


@dataclass(frozen=True)
class ControllerOptions:
    """``path_tolerance`` and ``goal_tolerance`` (rad, every joint; 0: the controller's
    own), ``goal_time_tolerance`` (s past a segment's end to reach its goal tolerance),
    ``found_within`` (s for the controller and the driver to be there and to accept, and for
    a joint state to come), ``latch_within`` (s for the driver to answer a command),
    ``start_tolerance`` (rad: how far the measured joints may be from the plan's start
    before anything is sent; the controller would jump there)."""
    path_tolerance: float = 0.05
    goal_tolerance: float = 0.01
    goal_time_tolerance: float = 1.0
    found_within: float = 5.0
    latch_within: float = 30.0
    start_tolerance: float = 0.01

    def __post_init__(self) -> None:
        for name in ("path_tolerance", "goal_tolerance", "goal_time_tolerance",
                     "start_tolerance"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0")
        if not (self.found_within > 0.0 and self.latch_within > 0.0):
            raise ValueError("found_within and latch_within must be > 0 s")


@dataclass
class Executed:
    """Where the robot ended: ``world`` (from its reports; None if nothing was sent, the
    world is as it was), ``plan_time`` (s) and whether the whole plan ran."""
    completed: bool
    plan_time: float
    world: WorldState | None


def declared_options(node) -> ControllerOptions:
    """The follow_joint_trajectory backend's options, from the node's parameters."""
    return ControllerOptions(
        path_tolerance=declare_float(node, "controller_path_tolerance", 0.05,
                                     "Path tolerance (rad, every joint) of each segment's "
                                     "goal; 0: the controller's own.", 0.0, 10.0),
        goal_tolerance=declare_float(node, "controller_goal_tolerance", 0.01,
                                     "Goal tolerance (rad, every joint) at each segment's "
                                     "end; 0: the controller's own.", 0.0, 10.0),
        goal_time_tolerance=declare_float(node, "controller_goal_time_tolerance", 1.0,
                                          "Time (s) past a segment's end to reach its goal "
                                          "tolerance.", 0.0, 60.0),
        found_within=declare_float(node, "controller_timeout", 5.0,
                                   "Longest wait (s) for the controller and the SI driver to "
                                   "be found and to accept a goal.", 0.1, 600.0),
        latch_within=declare_float(node, "latch_timeout", 30.0,
                                   "Longest wait (s) for the SI driver's answer to a latch "
                                   "command.", 0.1, 600.0),
        start_tolerance=declare_float(node, "controller_start_tolerance", 0.01,
                                      "Largest distance (rad, any joint) of the measured joints "
                                      "from a plan's start; farther, nothing is sent.",
                                      0.0, 10.0))


class ControllerRobot:
    """The robot of ``joint_names`` (physical order) behind the controller action
    ``action`` and the SI driver service ``service`` of ``node``; its measured joints on
    ``joint_states`` (the robot's joint_state_broadcaster)."""

    def __init__(self, node, action: str, service: str, joint_states: str,
                 joint_names: list[str], options: ControllerOptions, group) -> None:
        self.node, self.names, self.options = node, list(joint_names), options
        self._measured: tuple[float, np.ndarray] | None = None  # (when, positions)
        self.index = {name: k for k, name in enumerate(self.names)}  # name -> physical order
        self.joint_states_topic = node.resolve_topic_name(joint_states)
        node.create_subscription(JointState, joint_states, self._on_joint_state, 10,
                                 callback_group=group)
        self.action = ActionClient(node, FollowJointTrajectory, action, callback_group=group)
        self.driver = node.create_client(CommandLatch, service, callback_group=group)
        self.action_name = node.resolve_service_name(action)
        self.service_name = node.resolve_service_name(service)

    def execute(self, scene, world: WorldState, plan: TaskPlan, plan_msg, scale: float,
                should_stop: Callable[[], bool], on_progress: Callable[[float, np.ndarray, list], None],
                ) -> tuple[Outcome, Executed]:
        """Run ``plan`` (its message ``plan_msg``) from ``world`` at ``scale`` (plan s per
        wall s). The Outcome is SUCCESS (also when stopped: Executed.completed says), or
        INVALID_GOAL, NOT_AVAILABLE, CONTROLLER_FAILED or LATCH_FAILED with a sentence; Executed is
        where the robot ended, as it reported, in every case. ``on_progress(plan time, the
        measured positions, the latch commands done)`` follows the controller's feedback."""
        run = _Run(self, scene, world, plan, scale, should_stop, on_progress)
        try:
            steps = controller_steps(plan.trajectory.t, plan.latches)
        except ValueError as error:
            return Outcome.failure(ErrorCode.INVALID_GOAL, f"The plan cannot be cut into "
                                   f"controller goals: {error}."), run.executed(False)
        goals = [segment_msg(plan_msg.trajectory, s.motion, scale) if s.motion else None
                 for s in steps]
        for k, goal in enumerate(goals):
            problems = trajectory_problems(goal, self.names) if goal is not None else []
            if problems:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       f"Motion segment {k + 1} would be refused by the "
                                       f"controller: {'; '.join(problems)}; nothing was sent."
                                       ), run.executed(False)
        missing = self._missing(any(s.latch for s in steps))
        if missing:
            return Outcome.failure(ErrorCode.NOT_AVAILABLE, missing), run.executed(False)
        off = self._off_start(plan.trajectory.q[0])
        if off:
            return off, run.executed(False)
        for step, goal in zip(steps, goals):
            if should_stop():
                return Outcome.success(None), run.executed(False)
            outcome = run.motion(step.motion, goal) if step.motion else run.latch(step.latch)
            if not outcome.ok or run.stopped:
                return outcome, run.executed(False)
        return Outcome.success(None), run.executed(True)

    def _missing(self, latches: bool) -> str:
        """Why the robot cannot be driven (the controller or a needed driver absent), or ""."""
        wait = self.options.found_within
        if not self.action.wait_for_server(timeout_sec=wait):
            return (f"No trajectory controller answers on {self.action_name} within {wait:g} s "
                    "(controller_action); is its controller active? Nothing moved.")
        if latches and not self.driver.wait_for_service(timeout_sec=wait):
            return (f"No SI driver answers on {self.service_name} within {wait:g} s "
                    "(si_driver_service); the plan has latch commands. Nothing moved.")
        return ""

    def _on_joint_state(self, message: JointState) -> None:
        found = [(self.index[n], p) for n, p in zip(message.name, message.position)
                 if n in self.index]
        if len(found) == len(self.names):
            q = np.empty(len(self.names))
            for k, p in found:
                q[k] = p
            self._measured = (time.monotonic(), q)

    def measured_since(self, since: float, wait: float) -> np.ndarray | None:
        """The joints (physical order, rad) of a joint state received after ``since``
        (time.monotonic()), waiting at most ``wait`` s; None if none came."""
        while self._measured is None or self._measured[0] < since:
            if time.monotonic() - since > wait:
                return None
            time.sleep(POLL / 4)
        return self._measured[1].copy()

    def _off_start(self, start: np.ndarray) -> Outcome | None:
        """A failure when no fresh joint state of every joint comes within found_within, or
        when the robot is farther than start_tolerance from ``start``; None otherwise."""
        wait = self.options.found_within
        measured = self.measured_since(time.monotonic(), wait)
        if measured is None:
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"No joint state of every joint on {self.joint_states_topic} "
                                   f"within {wait:g} s (joint_states_topic); is the "
                                   "joint_state_broadcaster active? Nothing moved.")
        gap = np.abs(measured - np.asarray(start, dtype=float))
        worst = int(np.argmax(gap))
        if gap[worst] > self.options.start_tolerance:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"The robot is {gap[worst]:.4f} rad from the plan's start "
                                   f"at {self.names[worst]} (controller_start_tolerance "
                                   f"{self.options.start_tolerance:g} rad); nothing was sent. "
                                   "Set the world state as the robot is (locoman world --set) "
                                   "and plan again.")
        return None

    def goal(self, trajectory) -> FollowJointTrajectory.Goal:
        options = self.options
        goal = FollowJointTrajectory.Goal(trajectory=trajectory,
                                          goal_time_tolerance=duration_msg(
                                              options.goal_time_tolerance))
        goal.path_tolerance = [JointTolerance(name=n, position=options.path_tolerance)
                               for n in self.names]
        goal.goal_tolerance = [JointTolerance(name=n, position=options.goal_tolerance)
                               for n in self.names]
        return goal


class _Run:
    """One plan's execution: what has been done and measured so far."""

    def __init__(self, robot: ControllerRobot, scene, world: WorldState, plan: TaskPlan,
                 scale: float, should_stop, on_progress) -> None:
        self.robot, self.scene, self.start, self.plan, self.scale = robot, scene, world, plan, scale
        self.should_stop, self.on_progress = should_stop, on_progress
        self.q = np.array(world.contact.q, dtype=float)  # last measured positions
        self.plan_time = 0.0
        self.done: list[LatchEvent] = []  # latch commands the driver reported done
        self.stopped = False
        self.sent = False  # a goal or a command has reached the robot

    def executed(self, completed: bool) -> Executed:
        if not self.sent:
            return Executed(False, 0.0, None)
        # Steps that begin at the time the robot rests have not begun: a grounding switch
        # there follows a latch that may have failed.
        steps = [(s.start_time, s.grounded_end_effector) for k, s in enumerate(self.plan.steps)
                 if k == 0 or completed or s.start_time < self.plan_time - TIME_TOLERANCE]
        if completed:
            world = self.start.after(self.scene, self.done, steps, self.plan_time,
                                     _with_q(self.plan.end, self.q))
        else:
            world = self.start.at(self.scene, self.done, steps, self.plan_time, self.q)
        return Executed(completed, self.plan_time, world)

    def motion(self, segment, trajectory) -> Outcome:
        robot = self.robot
        got = _wait(robot.action.send_goal_async(robot.goal(trajectory),
                                                 feedback_callback=self._feedback(segment)),
                    robot.options.found_within)
        if got is None or not got.accepted:
            return Outcome.failure(ErrorCode.CONTROLLER_FAILED,
                                   f"The controller on {robot.action_name} "
                                   f"{'did not answer' if got is None else 'rejected'} motion "
                                   f"segment {segment.start:.2f}-{segment.end:.2f} s (see its "
                                   "log for why); the robot did not start it.")
        self.sent = True
        future = got.get_result_async()
        # A controller that neither ends nor leaves is given the segment's time, its goal
        # time tolerance and the wait for an answer, then canceled.
        allowed = (segment.end - segment.start) / self.scale + \
            robot.options.goal_time_tolerance + robot.options.found_within
        now = time.monotonic()
        deadline, last_seen, overdue = now + allowed, now, False
        while not future.done():
            now = time.monotonic()
            if (self.should_stop() or now > deadline) and not self.stopped:
                self.stopped, overdue = True, now > deadline
                got.cancel_goal_async()
            if robot.action.server_is_ready():
                last_seen = now
            elif now - last_seen > GONE_AFTER:
                return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                       f"The controller on {robot.action_name} went away "
                                       f"during the motion at {self.plan_time:.2f} s.")
            time.sleep(POLL)
        answer = future.result()
        # Where the robot rests now: a joint state after the goal's end, which the last
        # feedback (on another topic, another thread) may not be.
        rested = robot.measured_since(time.monotonic(), robot.options.found_within)
        if rested is not None:
            self.q = rested
        code = answer.result.error_code
        if answer.status == GoalStatus.STATUS_SUCCEEDED and code == 0:
            self.plan_time = segment.end
            return Outcome.success(None)
        if overdue:
            return Outcome.failure(ErrorCode.CONTROLLER_FAILED,
                                   f"The controller on {robot.action_name} did not end motion "
                                   f"segment {segment.start:.2f}-{segment.end:.2f} s within "
                                   f"{allowed:.1f} s (its duration, goal_time_tolerance and "
                                   "controller_timeout); it was canceled.")
        if answer.status == GoalStatus.STATUS_CANCELED or self.stopped:
            self.stopped = True
            return Outcome.success(None)
        return Outcome.failure(ErrorCode.CONTROLLER_FAILED,
                               f"The controller aborted the motion at {self.plan_time:.2f} s "
                               f"of plan time: {RESULT_NAMES.get(code, code)} ({code}): "
                               f"{answer.result.error_string or 'no reason given'}.")

    def _feedback(self, segment):
        index = self.robot.index

        def on_feedback(message) -> None:
            f = message.feedback
            if len(f.actual.positions) == len(f.joint_names):
                for name, value in zip(f.joint_names, f.actual.positions):
                    if name in index:
                        self.q[index[name]] = value
            self.plan_time = min(segment.end, segment.start +
                                 seconds(f.desired.time_from_start) * self.scale)
            self.on_progress(self.plan_time, self.q.copy(), list(self.done))
        return on_feedback

    def latch(self, event: LatchEvent) -> Outcome:
        robot = self.robot
        command = LatchCommand(time_from_start=duration_msg(event.time),
                               interface_a=event.interface_a, interface_b=event.interface_b,
                               rotation_index=int(event.rotation_index), latch=bool(event.latch))
        answer = _wait(robot.driver.call_async(CommandLatch.Request(command=command)),
                       robot.options.latch_within)
        self.sent = True
        word = "latch" if event.latch else "unlatch"
        what = f"the {word} of {event.interface_a} and {event.interface_b} at {event.time:.2f} s"
        self.plan_time = event.time
        if answer is None:
            return Outcome.failure(ErrorCode.LATCH_FAILED,
                                   f"The SI driver on {robot.service_name} did not answer "
                                   f"{what} within {robot.options.latch_within:g} s; the world "
                                   "state counts the pair as it was before.")
        if answer.latched == event.latch:
            self.done.append(event)  # the pair is as asked, whatever else the driver says
        if answer.result != CommandLatch.Response.DONE:
            return Outcome.failure(ErrorCode.LATCH_FAILED,
                                   f"The SI driver failed {what}: "
                                   f"{LATCH_RESULTS.get(answer.result, answer.result)}: "
                                   f"{answer.message or 'no reason given'}; it measures the "
                                   f"pair {'latched' if answer.latched else 'unlatched'}.")
        return Outcome.success(None)


def _wait(future, timeout: float):
    """The future's result within ``timeout`` s, or None (the future is then canceled)."""
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    if not done.wait(timeout):
        future.cancel()
        return None
    return future.result()


def _with_q(state, q: np.ndarray):
    return dataclasses.replace(state, q=np.array(q, dtype=float))
