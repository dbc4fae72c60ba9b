"""The executor over DDS: a plan executed moves the world state to the plan's end, a plan
that does not start there is refused with a sentence, /joint_states are the plan at their
stamps, and a cancel stops the robot within its acceleration limits where the world state
says it rests. Each test starts an executor of its own, on a fresh world."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from locoman_msgs.action import ExecutePlan
from locoman_msgs.msg import WorldState
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile
from ros_harness import ROOT, stop_process, wait_for
from sensor_msgs.msg import JointState

from locoman_common.errors import ErrorCode
from locoman_planner.execution.stop import position_at
from locoman_planner.ros.calls import call_action, send_goal, wait_for_result
from locoman_planner.ros.conversions import plan_msg

EXE = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "executor"
pytestmark = pytest.mark.slow  # motions executed in real time


@pytest.fixture
def executor(ros_node, request):
    """An executor of its own, in a namespace of its own, on a fresh world."""
    ns = f"/exec_{request.node.name[:20].replace('[', '_').replace(']', '')}"
    process = subprocess.Popen([str(EXE), "--ros-args", "-r", f"__ns:={ns}", "--params-file",
                                str(ROOT / "config" / "executor.yaml")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from rclpy.action import get_action_names_and_types

        assert wait_for(lambda: any(n == f"{ns}/execute_plan"
                                    for n, _ in get_action_names_and_types(ros_node)), 60)
        yield ns
    finally:
        stop_process(process)


class Listener:
    """/joint_states and the world state, as a subscriber on the test's node gets them."""

    def __init__(self, node, ns: str) -> None:
        self.states: list[JointState] = []
        self.worlds: list[WorldState] = []
        self.subscriptions = [
            node.create_subscription(JointState, "/joint_states", self.states.append, 1000),
            node.create_subscription(WorldState, f"{ns}/world_state", self.worlds.append,
                                     QoSProfile(depth=1,
                                                durability=DurabilityPolicy.TRANSIENT_LOCAL))]
        self.node = node

    def close(self) -> None:
        for s in self.subscriptions:
            self.node.destroy_subscription(s)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_a_plan_executed_moves_the_world_and_the_same_plan_is_then_refused(
        executor, ros_node, scene, walk):
    listener = Listener(ros_node, executor)
    try:
        assert wait_for(lambda: (rclpy.spin_once(ros_node, timeout_sec=0.05), listener.worlds)[1],
                        30)
        assert listener.worlds[-1].revision == 0
        assert listener.worlds[-1].robot.base_support == "servicer/s1"
        goal = ExecutePlan.Goal(plan=plan_msg(scene, walk))
        outcome = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan", goal, 60)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert outcome.value.status == GoalStatus.STATUS_SUCCEEDED, result.error_message
        assert result.completed and result.error_code == ErrorCode.SUCCESS
        assert (result.world.robot.grounded_end_effector, result.world.robot.base_support) == \
            ("ee_b", "servicer/s3")
        assert wait_for(lambda: (rclpy.spin_once(ros_node, timeout_sec=0.05),
                                 listener.worlds[-1].revision == 1)[1], 10)
        # The joint states are the plan at their stamps.
        traj = walk.trajectory
        started = _seconds(result.started)
        states = [s for s in listener.states if _seconds(s.header.stamp) >= started - 1e-6]
        assert len(states) > 100  # (the rate is measured by a benchmark, not here)
        order = [list(states[0].name).index(n) for n in scene.robot.joint_names]
        worst = 0.0
        for state in states:
            tau = _seconds(state.header.stamp) - started
            expected = position_at(traj.t, traj.q, traj.v, min(tau, traj.t[-1]))
            worst = max(worst, np.abs(np.array(state.position)[order] - expected).max())
        assert worst < 1e-6
        # The same plan again: the robot is no longer where it starts.
        again = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan", goal, 60)
        assert again.ok and again.value.result.error_code == ErrorCode.INVALID_GOAL
        assert "does not start where the robot is" in again.value.result.error_message
        assert "servicer/s3" in again.value.result.error_message
    finally:
        listener.close()


def test_cancel_stops_within_the_limits_where_the_world_says(executor, ros_node, scene, walk):
    listener = Listener(ros_node, executor)
    name = f"{executor}/execute_plan"
    client = ActionClient(ros_node, ExecutePlan, name)
    try:
        assert client.wait_for_server(timeout_sec=30)
        handle = send_goal(ros_node, client, ExecutePlan.Goal(plan=plan_msg(scene, walk)),
                           None, 30)
        assert handle is not None and handle.accepted
        until = time.monotonic() + 3.0  # mid-transfer (the walk's transfer lasts 6 s)
        while time.monotonic() < until:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        handle.cancel_goal_async()
        outcome = wait_for_result(ros_node, client, handle, name, 60)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert outcome.value.status == GoalStatus.STATUS_CANCELED
        assert result.error_code == ErrorCode.CANCELED and not result.completed
        assert 0.0 < result.plan_time < walk.trajectory.t[-1]
        assert result.stop_duration > 0 and result.stop_acceleration_ratio <= 1.0
        for _ in range(20):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        started = _seconds(result.started)
        states = [s for s in listener.states if _seconds(s.header.stamp) >= started - 1e-6]
        order = [list(states[0].name).index(n) for n in scene.robot.joint_names]
        t = np.array([_seconds(s.header.stamp) for s in states])
        v = np.array([s.velocity for s in states])[:, order]
        limit = scene.robot.acceleration_limit
        # Between any two joint states the mean acceleration is within the limit.
        assert np.all(np.abs(np.diff(v, axis=0)) / np.diff(t)[:, None] <= limit * (1 + 1e-6))
        assert np.all(v[-1] == 0.0)
        last = np.array(states[-1].position)[order]
        world = result.world.robot
        assert np.abs(np.array(world.joint_state.position) - last).max() < 1e-12
        assert world.base_support == "servicer/s1"  # no latch was commanded before the stop
    finally:
        client.destroy()
        listener.close()
