"""/locoman/plan_path over DDS, for both robots, and each of its error codes."""

from __future__ import annotations

import math

import pytest
from locoman_msgs.msg import ContactState
from locoman_msgs.srv import PlanPath
from ros_harness import Launched, wait_for

from locoman_common.errors import ErrorCode
from locoman_common.ros.durations import seconds
from locoman_planner.ros.calls import call_service

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def both_robots(tmp_path_factory):
    """The nodes twice: /wm on the MOSAR demonstrator, /mar on the MIRROR telescope."""
    logs = tmp_path_factory.mktemp("plan_path")
    wm = Launched(logs / "wm.log", "-r", "__ns:=/wm")
    mar = Launched(logs / "mar.log", "-r", "__ns:=/mar",
                   "-p", "scene_file:=config/scenes/mirror_telescope.yaml")
    yield {"wm": wm, "mar": mar}
    wm.stop()
    mar.stop()


def _call(ros_node, robot, request, timeout=60.0):
    outcome = call_service(ros_node, PlanPath, f"/{robot}/plan_path", request, timeout)
    assert outcome.ok, outcome.message
    return outcome.value


def _check_trajectory(response, joints):
    trajectory = response.trajectory
    assert list(trajectory.joint_names) == joints
    times = [seconds(p.time_from_start) for p in trajectory.points]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    for point in trajectory.points:
        assert len(point.positions) == len(point.velocities) == len(point.accelerations) == len(joints)
    assert all(v == 0.0 for v in trajectory.points[-1].velocities)
    assert all(abs(v) <= 0.35 + 1e-9 for p in trajectory.points for v in p.velocities)


@pytest.mark.parametrize("robot, target, joints", [
    ("wm", "servicer/s3", 7),
    ("mar", "backplane/pm1p1", 15),
])
def test_plans_to_latched_ready_for_both_robots(both_robots, ros_node, robot, target, joints):
    assert wait_for(lambda: any(n == f"/{robot}/plan_path"
                                for n, _ in ros_node.get_service_names_and_types()), 30)
    response = _call(ros_node, robot, PlanPath.Request(goal_interface=target, seed=1,
                                                       cartesian_approach=True,
                                                       max_planning_time=20.0))
    assert response.error_code == ErrorCode.SUCCESS, response.error_message
    assert response.trajectory.joint_names and len(response.trajectory.joint_names) == joints
    _check_trajectory(response, list(response.trajectory.joint_names))
    assert 0 < response.max_torque_ratio < 1 and 0 < response.max_wrench_ratio < 1
    assert response.planning_time > 0


def test_same_seed_same_trajectory_over_dds(both_robots, ros_node):
    request = PlanPath.Request(goal_interface="servicer/s3", goal_rotation_index=3, seed=21,
                               cartesian_approach=True)
    first, second = _call(ros_node, "wm", request), _call(ros_node, "wm", request)
    assert first.error_code == ErrorCode.SUCCESS
    assert [list(p.positions) for p in first.trajectory.points] == \
        [list(p.positions) for p in second.trajectory.points]


def test_a_joint_goal_in_the_start_states_joint_order(both_robots, ros_node):
    start = ContactState(grounded_end_effector="ee_a", base_support="servicer/s1",
                         base_rotation_index=1)
    names = ["wm_j7", "wm_j6", "wm_j5", "wm_j4", "wm_j3", "wm_j2", "wm_j1"]  # reversed order
    start.joint_state.name = names
    start.joint_state.position = [0.0, 0.0, 0.6, 1.2, 0.6, 0.0, 0.0]
    goal = [0.3, 0.0, 0.6, 1.2, 0.6, 0.0, 0.0]  # wm_j7 (first in this order) to 0.3
    response = _call(ros_node, "wm", PlanPath.Request(start=start, goal_joint_positions=goal))
    assert response.error_code == ErrorCode.SUCCESS, response.error_message
    final = dict(zip(response.trajectory.joint_names, response.trajectory.points[-1].positions))
    assert final["wm_j7"] == pytest.approx(0.3) and final["wm_j1"] == pytest.approx(0.0)


def test_a_margin_is_kept_and_reported(both_robots, ros_node):
    """Unset (-1), the node's margin parameter (config/path_planner.yaml: 0.01); 0.2 keeps
    every joint at 0.8 of its 0.35 rad/s, and the response says what it keeps."""
    default = _call(ros_node, "wm", PlanPath.Request(goal_interface="servicer/s3", seed=1))
    assert default.error_code == ErrorCode.SUCCESS, default.error_message
    assert default.margin == pytest.approx(0.01)
    wide = _call(ros_node, "wm", PlanPath.Request(goal_interface="servicer/s3", seed=1,
                                                  margin=0.2))
    assert wide.error_code == ErrorCode.SUCCESS, wide.error_message
    assert wide.margin == pytest.approx(0.2)
    fastest = max(abs(v) for p in wide.trajectory.points for v in p.velocities)
    assert fastest <= 0.8 * 0.35 + 1e-9
    assert wide.velocity_margin == pytest.approx(1.0 - fastest / 0.35)
    for kept in (wide.velocity_margin, wide.acceleration_margin, wide.torque_margin,
                 wide.wrench_margin):
        assert kept >= 0.2 - 1e-9
    assert wide.torque_margin == pytest.approx(1.0 - wide.max_torque_ratio)


def _start(**fields):
    start = ContactState(grounded_end_effector="ee_a", base_support="servicer/s1",
                         base_rotation_index=1)
    start.joint_state.name = [f"wm_j{i}" for i in range(1, 8)]
    start.joint_state.position = fields.pop("q", [0.0, 0.0, 0.6, 1.2, 0.6, 0.0, 0.0])
    for key, value in fields.items():
        setattr(start, key, value)
    return start


ERRORS = {
    "INVALID_GOAL (no goal)": (PlanPath.Request(), ErrorCode.INVALID_GOAL, "Give a goal"),
    "INVALID_GOAL (NaN)": (PlanPath.Request(goal_joint_positions=[math.nan] * 7),
                           ErrorCode.INVALID_GOAL, "NaN"),
    "INVALID_GOAL (wrong length)": (PlanPath.Request(goal_joint_positions=[0.0] * 3),
                                    ErrorCode.INVALID_GOAL, "has 3 values"),
    "INVALID_GOAL (rotation index)": (PlanPath.Request(goal_interface="servicer/s3",
                                                       goal_rotation_index=9),
                                      ErrorCode.INVALID_GOAL, "0..4"),
    "UNKNOWN_INTERFACE": (PlanPath.Request(goal_interface="servicer/s42"),
                          ErrorCode.UNKNOWN_INTERFACE, "servicer/s42"),
    "UNKNOWN_END_EFFECTOR": (PlanPath.Request(goal_interface="servicer/s3",
                                              moving_end_effector="gripper"),
                             ErrorCode.UNKNOWN_END_EFFECTOR, "gripper"),
    "UNKNOWN_SUPPORT": (PlanPath.Request(start=_start(base_support="dock/9"),
                                         goal_interface="servicer/s3"),
                        ErrorCode.UNKNOWN_SUPPORT, "dock/9"),
    "START_STATE_INVALID (collision)": (
        PlanPath.Request(start=_start(q=[0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0]),
                         goal_interface="servicer/s3"),
        ErrorCode.START_STATE_INVALID, "collision"),
    "TARGET_OCCUPIED": (PlanPath.Request(goal_interface="servicer/s2"),
                        ErrorCode.TARGET_OCCUPIED, "module_1"),
    # client/c5: 2.0 m from servicer/s1, beyond the WM's 1.609 m bound on its reach.
    "NO_IK_SOLUTION": (PlanPath.Request(goal_interface="client/c5", cartesian_approach=True),
                       ErrorCode.NO_IK_SOLUTION, "beyond"),
    "NO_PATH": (PlanPath.Request(goal_interface="servicer/s3", max_planning_time=1e-6),
                ErrorCode.NO_PATH, "max_planning_time"),
    "INVALID_GOAL (margin 0.5)": (PlanPath.Request(goal_interface="servicer/s3", margin=0.5),
                                  ErrorCode.INVALID_GOAL, "margin must be a fraction"),
    "INVALID_GOAL (margin NaN)": (PlanPath.Request(goal_interface="servicer/s3",
                                                   margin=math.nan),
                                  ErrorCode.INVALID_GOAL, "margin must be a fraction"),
}


@pytest.mark.parametrize("case", list(ERRORS), ids=lambda c: c.replace(" ", "_"))
def test_each_failure_has_its_code_and_a_sentence(both_robots, ros_node, case):
    request, code, phrase = ERRORS[case]
    response = _call(ros_node, "wm", request)
    assert response.error_code == code, response.error_message
    assert phrase in response.error_message and response.error_message.endswith(".")
    assert len(response.trajectory.points) == 0
