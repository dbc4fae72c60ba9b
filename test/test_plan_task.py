"""/locoman/plan_task over DDS: the paper's tasks D1..D5 end to end, the goal policy,
feedback, cancellation, and a goal built for each failure."""

from __future__ import annotations

import math
import time

import pytest
import rclpy
import yaml
from action_msgs.msg import GoalStatus
from locoman_msgs.action import PlanTask
from rclpy.action import ActionClient
from ros_harness import ROOT

from locoman_common.errors import ErrorCode
from locoman_common.ros.durations import seconds
from locoman_planner.ros.calls import call_action
from locoman_planner.ros.fields import set_fields

pytestmark = pytest.mark.ros
TASKS = ROOT / "config" / "tasks"
ACTION = "/locoman/plan_task"


def goal_from_file(name: str, **changes) -> PlanTask.Goal:
    goal = PlanTask.Goal()
    set_fields(goal, yaml.safe_load((TASKS / f"{name}.yaml").read_text()))
    for key, value in changes.items():
        setattr(goal, key, value)
    return goal


def plan(ros_node, goal, timeout=60.0):
    outcome = call_action(ros_node, PlanTask, ACTION, goal, timeout)
    assert outcome.ok, outcome.message
    return outcome.value.status, outcome.value.result


def check_plan(plan_msg):
    """What a JointTrajectoryController and a latch bridge need, checked on the message."""
    points = plan_msg.trajectory.points
    times = [seconds(p.time_from_start) for p in points]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    joints = len(plan_msg.trajectory.joint_names)
    for point in points:
        assert len(point.positions) == len(point.velocities) == len(point.accelerations) == joints
    assert all(v == 0.0 for v in points[-1].velocities)
    latch_times = [seconds(c.time_from_start) for c in plan_msg.latch_commands]
    assert latch_times == sorted(latch_times)
    for t in latch_times:  # at rest whenever a latch command happens
        k = min(range(len(times)), key=lambda i: abs(times[i] - t))
        assert abs(times[k] - t) < 1e-6 and all(abs(v) < 1e-9 for v in points[k].velocities)
    assert all(1 <= c.rotation_index <= 4 for c in plan_msg.latch_commands)
    steps = plan_msg.steps
    assert all(seconds(a.end_time) <= seconds(b.start_time) + 1e-9 for a, b in zip(steps, steps[1:]))
    assert 0 < plan_msg.max_torque_ratio <= 1 and 0 < plan_msg.max_wrench_ratio <= 1


def walking_steps(plan_msg) -> int:
    return len({s.contact_index for s in plan_msg.steps if s.phase == s.PHASE_LOCOMOTION})


@pytest.fixture(scope="module")
def contact_planner(launched, ros_node):
    from rclpy.action import get_action_names_and_types
    from ros_harness import wait_for

    assert wait_for(lambda: any(n == ACTION for n, _ in get_action_names_and_types(ros_node)), 30)
    return launched


@pytest.mark.slow
@pytest.mark.parametrize("name, steps", [("D1", 0), ("D2", 0), ("D3", 1), ("D4", 3), ("D5", 3)])
def test_paper_task_succeeds_end_to_end_and_validates_clean(contact_planner, ros_node, name,
                                                           steps):
    walks = name in ("D4", "D5")
    status, result = plan(ros_node, goal_from_file(name, validate=True, include_graph=walks),
                          timeout=120)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.error_code == ErrorCode.SUCCESS
    # The graph comes only when asked for; its path is the plan's walk.
    graph = result.graph
    assert bool(graph.nodes) == walks
    if walks:
        path = [e for e in graph.edges if e.on_path]
        assert len(path) == steps and graph.nodes[path[0].parent].start
        assert graph.nodes[path[-1].child].goal
        assert graph.nodes[path[-1].child].base_support == result.plan.end.base_support
    # The plan as planned passes the validation layer: no retry was needed.
    assert [a.split(":")[0] for a in result.validation_attempts] == ["plan as planned"]
    check_plan(result.plan)
    # The goal left its margin unset: the node's (config/contact_planner.yaml), kept.
    plan_msg = result.plan
    assert plan_msg.margin == pytest.approx(0.01)
    assert min(plan_msg.velocity_margin, plan_msg.acceleration_margin, plan_msg.torque_margin,
               plan_msg.wrench_margin) >= 0.01 - 1e-9
    assert plan_msg.torque_margin == pytest.approx(1.0 - plan_msg.max_torque_ratio)
    # The paper fixes these: D3 relocates exactly one step, D4 and D5 take 3 steps.
    assert walking_steps(result.plan) == steps
    latches = result.plan.latch_commands
    if name in ("D4", "D5"):
        # Walking alternates end effectors: each step latches the other one.
        latched = [c.interface_a for c in latches if c.latch]
        assert all(a != b for a, b in zip(latched, latched[1:]))
        assert result.plan.end.base_support == goal_from_file(name).target_support
        assert result.graph_nodes >= 4
    else:
        # Both the end effector-object and the object-support pairs are commanded.
        pairs = [(c.interface_a, c.interface_b, c.latch) for c in latches]
        obj = goal_from_file(name).object_id
        place = goal_from_file(name).place_support
        assert (f"{obj}/bottom", place, True) in pairs
        assert any(a.startswith("ee_") and b == f"{obj}/top" and on for a, b, on in pairs)
        assert result.candidates >= 1 and result.plan.cost > 0


def test_manipulation_returns_cost_ordered_candidate_plans(contact_planner, ros_node):
    """D1: the chosen tip rotation index is the cheapest by eq. 1 among the candidate plans,
    and the others come back as alternatives in cost order. (The paper's chosen indices,
    r = 2 for D1 and r = 3 for D2, rest on SI frame conventions it does not publish, and
    here the cheapest index depends on the seed, as the paper's conclusion says it may: they
    are not asserted.)"""
    _, result = plan(ros_node, goal_from_file("D1"))
    plans = [result.plan, *result.alternatives]
    costs = [p.cost for p in plans]
    assert costs == sorted(costs) and len(costs) >= 3
    chosen = [[c.rotation_index for c in p.latch_commands
               if c.latch and c.interface_b == "module_2/top"] for p in plans]
    assert all(len(r) == 1 for r in chosen)
    assert len({r[0] for r in chosen}) == len(chosen)  # one plan per tip rotation index


@pytest.mark.slow
def test_same_seed_same_plan(contact_planner, ros_node):
    first = plan(ros_node, goal_from_file("D4"))[1].plan
    second = plan(ros_node, goal_from_file("D4"))[1].plan
    assert [list(p.positions) for p in first.trajectory.points] == \
        [list(p.positions) for p in second.trajectory.points]


@pytest.mark.slow
def test_feedback_comes_often_and_cancel_is_honoured(contact_planner, ros_node):
    client = ActionClient(ros_node, PlanTask, ACTION)
    try:
        assert client.wait_for_server(timeout_sec=30)
        stamps = []
        sent = client.send_goal_async(goal_from_file("D3"),
                                      feedback_callback=lambda _: stamps.append(time.monotonic()))
        rclpy.spin_until_future_complete(ros_node, sent, timeout_sec=30)
        handle = sent.result()
        assert handle.accepted
        deadline = time.monotonic() + 30
        while len(stamps) < 6 and time.monotonic() < deadline:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert len(stamps) >= 6
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        # Nominally every 0.25 s; allow for a loaded 2-core machine.
        assert max(gaps) < 1.0, gaps
        asked = time.monotonic()
        cancel = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(ros_node, cancel, timeout_sec=10)
        result = handle.get_result_async()
        rclpy.spin_until_future_complete(ros_node, result, timeout_sec=10)
        took = time.monotonic() - asked
        assert result.result().status == GoalStatus.STATUS_CANCELED
        assert result.result().result.error_code == ErrorCode.CANCELED
        assert took < 2.0, took  # the search polls for it; nominally well under 0.5 s
    finally:
        client.destroy()


@pytest.mark.slow
def test_a_second_goal_is_rejected_while_one_runs(contact_planner, ros_node):
    client = ActionClient(ros_node, PlanTask, ACTION)
    try:
        assert client.wait_for_server(timeout_sec=30)
        first = client.send_goal_async(goal_from_file("D3"))
        rclpy.spin_until_future_complete(ros_node, first, timeout_sec=30)
        assert first.result().accepted
        second = client.send_goal_async(goal_from_file("D4"))
        rclpy.spin_until_future_complete(ros_node, second, timeout_sec=30)
        assert not second.result().accepted
        done = first.result().get_result_async()
        rclpy.spin_until_future_complete(ros_node, done, timeout_sec=60)
        assert done.result().status == GoalStatus.STATUS_SUCCEEDED
        third = client.send_goal_async(goal_from_file("D4"))  # free again
        rclpy.spin_until_future_complete(ros_node, third, timeout_sec=30)
        assert third.result().accepted
        finished = third.result().get_result_async()
        rclpy.spin_until_future_complete(ros_node, finished, timeout_sec=60)
    finally:
        client.destroy()


def _goal(**fields) -> PlanTask.Goal:
    goal = PlanTask.Goal()
    set_fields(goal, fields)
    return goal


FAILURES = {
    "INVALID_GOAL (task)": (_goal(task=7), ErrorCode.INVALID_GOAL, "task must be"),
    "INVALID_GOAL (rotation index)": (_goal(task=1, target_support="client/c5",
                                            target_rotation_index=9),
                                      ErrorCode.INVALID_GOAL, "0 (any) or 1..4"),
    "INVALID_GOAL (NaN joint)": (
        _goal(task=1, target_support="client/c5",
              start={"grounded_end_effector": "ee_a", "base_support": "servicer/s1",
                     "base_rotation_index": 1,
                     "joint_state": {"name": [f"wm_j{i}" for i in range(1, 8)],
                                     "position": [0.0, math.nan, 0.6, 1.2, 0.6, 0.0, 0.0]}}),
        ErrorCode.INVALID_GOAL, "NaN"),
    "UNKNOWN_SUPPORT": (_goal(task=1, target_support="dock/9"), ErrorCode.UNKNOWN_SUPPORT,
                        "dock/9"),
    "UNKNOWN_OBJECT": (_goal(task=2, object_id="module_9", place_support="client/c2"),
                       ErrorCode.UNKNOWN_OBJECT, "module_9"),
    "UNKNOWN_END_EFFECTOR": (_goal(task=1, target_support="client/c5", target_end_effector="ee_c"),
                             ErrorCode.UNKNOWN_END_EFFECTOR, "ee_c"),
    "TARGET_OCCUPIED (walk)": (_goal(task=1, target_support="servicer/s2"),
                               ErrorCode.TARGET_OCCUPIED, "module_1"),
    "TARGET_OCCUPIED (place)": (_goal(task=3, object_id="module_4", place_support="client/c4"),
                                ErrorCode.TARGET_OCCUPIED, "module_5"),
    "TARGET_IN_COLLISION": (
        _goal(task=2, object_id="module_2", place_support="client/v3",
              start={"grounded_end_effector": "ee_a", "base_support": "servicer/s3",
                     "base_rotation_index": 1}),
        ErrorCode.TARGET_IN_COLLISION, "collide"),
    "PAYLOAD_TOO_HEAVY": (
        _goal(task=2, object_id="module_3", place_support="client/c2",
              start={"grounded_end_effector": "ee_a", "base_support": "servicer/s3",
                     "base_rotation_index": 1}),
        ErrorCode.PAYLOAD_TOO_HEAVY, "too heavy"),
    "NO_CONTACT_SEQUENCE": (_goal(task=3, object_id="module_6", place_support="servicer/v1"),
                            ErrorCode.NO_CONTACT_SEQUENCE, "reach both"),
    "TIMED_OUT": (_goal(task=3, object_id="module_4", place_support="client/c1",
                        max_planning_time=0.05),
                  ErrorCode.TIMED_OUT, "max_planning_time"),
    "INVALID_GOAL (margin)": (_goal(task=1, target_support="client/c5", margin=0.6),
                              ErrorCode.INVALID_GOAL, "margin must be a fraction in [0, 0.5)"),
    # D3 with a 0.05 margin: the WM and module_4 weigh (14 + 11) x 9.81 N on the grounded
    # SI's axis, 0.981 of its 250 N limit, in every posture.
    "WRENCH_LIMIT (margin)": (_goal(task=3, object_id="module_4", place_support="client/c1",
                                    place_rotation_index=1, seed=1, margin=0.05),
                              ErrorCode.WRENCH_LIMIT,
                              "axial load at rest holding module_4 is 0.981 of its limit; no "
                              "plan keeps a 0.05 margin"),
}


# D3 refused for its margin searches every posture first: slow.
@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c.startswith("WRENCH")
                                  else c for c in FAILURES], ids=lambda c: c.replace(" ", "_"))
def test_each_failure_is_produced_by_a_goal_built_for_it(contact_planner, ros_node, case):
    goal, code, phrase = FAILURES[case]
    status, result = plan(ros_node, goal)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code, result.error_message
    assert phrase in result.error_message and result.error_message.endswith(".")
    assert len(result.plan.trajectory.points) == 0


@pytest.mark.slow
def test_cli_plans_a_task_file_and_writes_the_plan(contact_planner, tmp_path):
    import subprocess
    import sys

    output = tmp_path / "plan.json"
    done = subprocess.run([sys.executable, "-m", "locoman_planner.ros.cli", "plan",
                           "--goal-file", str(TASKS / "D4.yaml"), "--output", str(output)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "walking steps: 3" in done.stdout and output.stat().st_size > 10_000
    import json

    data = json.loads(output.read_text())
    assert data["robot"] == "mosar_wm" and len(data["latch_commands"]) == 5
    bad = subprocess.run([sys.executable, "-m", "locoman_planner.ros.cli", "plan",
                          "{task: 1, target_suport: x}"], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and "no field 'target_suport'" in bad.stderr


@pytest.mark.slow
def test_validate_runs_the_validation_layer_and_says_what_it_tried(contact_planner, ros_node):
    status, result = plan(ros_node, goal_from_file("D3", validate=True), timeout=120)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert list(result.validation_attempts) and result.validation_attempts[-1].endswith(")")
    assert "valid" in result.validation_attempts[-1] and result.validation_time > 0
    assert walking_steps(result.plan) == 1


@pytest.mark.slow
def test_validate_measures_the_plans_robustness_when_asked(contact_planner, ros_node):
    """One walking step, validated, then bisected on the plant's weight (several heavier
    simulations: a budget to match): a fraction in [0, 0.5] to 0.005 and the limit that
    binds first; not measured when not asked."""
    goal = _goal(task=1, target_support="servicer/s3", seed=1, validate=True,
                 max_planning_time=240.0)
    goal.measure_robustness = True
    status, result = plan(ros_node, goal, timeout=300)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert result.robustness_measured
    assert 0.0 <= result.robustness <= 0.5
    assert round(result.robustness / 0.005, 6).is_integer()
    assert result.robustness_binding
    goal.measure_robustness = False
    status, plain = plan(ros_node, goal, timeout=120)
    assert status == GoalStatus.STATUS_SUCCEEDED and not plain.robustness_measured


@pytest.mark.slow
def test_validate_without_a_validator_says_so(tmp_path, ros_node):
    import subprocess

    from rclpy.action import get_action_names_and_types
    from ros_harness import wait_for

    exe = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "contact_planner"
    alone = subprocess.Popen([str(exe), "--ros-args", "-r", "__ns:=/alone", "--params-file",
                              str(ROOT / "config" / "contact_planner.yaml")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: any(n == "/alone/plan_task"
                                    for n, _ in get_action_names_and_types(ros_node)), 30)
        goal = goal_from_file("D4", validate=True)
        outcome = call_action(ros_node, PlanTask, "/alone/plan_task", goal, 60)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert result.error_code == ErrorCode.NOT_AVAILABLE
        assert "no validator answers on /alone/validate_plan" in result.error_message
    finally:
        alone.terminate()
        alone.wait(timeout=15)
