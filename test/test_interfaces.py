"""locoman_msgs: the generated interfaces import, round-trip, document themselves, and carry
the same error codes as the core."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from builtin_interfaces.msg import Duration
from locoman_msgs.action import ExecutePlan, PlanTask
from locoman_msgs.msg import (
    ContactState,
    Latch,
    LatchCommand,
    Plan,
    PlanStep,
    SceneObject,
    Support,
    Violation,
    WrenchProfile,
)
from locoman_msgs.srv import GetScene, PlanPath, SetWorldState, ValidatePlan
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectoryPoint

from locoman_common.errors import ErrorCode

MSGS_DIR = Path(__file__).resolve().parents[1] / "src" / "locoman_msgs"
RESULT_TYPES = [PlanTask.Result, PlanPath.Response, ValidatePlan.Response, GetScene.Response,
                ExecutePlan.Result, SetWorldState.Response]


def _sample_plan() -> Plan:
    plan = Plan(robot="mosar_wm", scene="mosar_demonstrator", cost=1.25,
                max_torque_ratio=0.5, max_wrench_ratio=0.25)
    plan.trajectory.joint_names = ["j1", "j2"]
    plan.trajectory.points = [
        JointTrajectoryPoint(positions=[0.0, 0.1], velocities=[0.0, 0.0],
                             accelerations=[0.0, 0.0], time_from_start=Duration(sec=0)),
        JointTrajectoryPoint(positions=[0.2, -0.1], velocities=[0.0, 0.0],
                             accelerations=[0.0, 0.0], time_from_start=Duration(sec=2, nanosec=5)),
    ]
    plan.latch_commands = [LatchCommand(time_from_start=Duration(sec=2, nanosec=5),
                                        interface_a="ee_b", interface_b="servicer/s2",
                                        rotation_index=3, latch=True)]
    plan.steps = [PlanStep(kind=PlanStep.APPROACH, phase=PlanStep.PHASE_LOCOMOTION,
                           contact_index=0, grounded_end_effector="ee_a",
                           moving_end_effector="ee_b", from_interface="servicer/s1",
                           to_interface="servicer/s2", max_torque_ratio=0.5, cost=0.7,
                           max_wrench_ratio=0.3)]
    plan.start = ContactState(grounded_end_effector="ee_a", base_support="servicer/s1",
                              base_rotation_index=1)
    plan.start.joint_state.name = ["j1", "j2"]
    plan.start.joint_state.position = [0.0, 0.1]
    return plan


@pytest.mark.parametrize("message", [
    _sample_plan(),
    Violation(code=Violation.TORQUE_LIMIT, time=1.5, subject="wm_j2", value=210.0, limit=200.0,
              message="joint wm_j2 needs 210 N m; its limit is 200 N m"),
    WrenchProfile(interface="ee_a", time=[0.0, 0.001]),
    Support(id="servicer/s1", body="servicer", si_type="hotdock", latched_to="ee_a"),
    SceneObject(id="module_1", mass=10.5, interfaces=["module_1/bottom"], latched_to=[""]),
    Latch(interface_a="module_1/bottom", interface_b="servicer/s3", rotation_index=2),
    PlanTask.Goal(task=PlanTask.Goal.LOCO_MANIPULATION, object_id="module_1",
                  place_support="client/s1", seed=42, validate=True, max_alternatives=3),
    PlanTask.Result(error_code=PlanTask.Result.NO_PATH, error_message="no path in 5 s",
                    plan=_sample_plan(), alternatives=[_sample_plan()],
                    alternatives_validated=[False], graph_nodes=17),
    PlanTask.Feedback(stage="locomotion search", elapsed=0.5, nodes_expanded=3, best_cost=1.5),
    PlanPath.Request(goal_interface="servicer/s2", goal_rotation_index=3, seed=7,
                     goal_joint_positions=[0.1, math.pi]),
    ValidatePlan.Request(plan=_sample_plan(), include_profiles=True),
    ValidatePlan.Response(valid=False, violations=[Violation(code=Violation.COLLISION)]),
    GetScene.Response(robot="mosar_wm", supports=[Support(id="s1")], joints=["j1"]),
], ids=lambda m: type(m).__name__)
def test_round_trip_through_serialisation(message):
    again = deserialize_message(serialize_message(message), type(message))
    assert again == message


@pytest.mark.parametrize("result_type", RESULT_TYPES, ids=lambda t: t.__qualname__)
def test_result_error_codes_are_the_cores(result_type):
    in_message = {name: getattr(result_type, name) for name in dir(result_type)
                  if name.isupper() and isinstance(getattr(result_type, name), int)}
    assert in_message == {code.name: int(code) for code in ErrorCode}


def test_violation_codes_are_the_validators():
    from locoman_validator import checks

    in_message = {name: getattr(Violation, name) for name in dir(Violation)
                  if name.isupper() and isinstance(getattr(Violation, name), int)}
    in_validator = {name: value for name, value in vars(checks).items()
                    if name.isupper() and isinstance(value, int) and name in in_message}
    assert in_validator == in_message and len(in_message) == 16


def test_constants_are_distinct():
    for owner, names in [(Violation, ["COLLISION", "SELF_COLLISION", "POSITION_LIMIT",
                                      "VELOCITY_LIMIT", "ACCELERATION_LIMIT", "TORQUE_LIMIT",
                                      "WRENCH_LIMIT", "TRACKING_ERROR", "DISCONTINUITY",
                                      "LATCH_MISMATCH"]),
                         (PlanStep, ["TRANSFER", "APPROACH", "RETREAT", "LATCH", "UNLATCH"]),
                         (PlanTask.Goal, ["LOCOMOTION", "MANIPULATION", "LOCO_MANIPULATION"])]:
        values = [getattr(owner, name) for name in names]
        assert len(set(values)) == len(values), owner


def _interface_files():
    return sorted(p for sub in ("msg", "srv", "action") for p in (MSGS_DIR / sub).iterdir())


@pytest.mark.parametrize("path", _interface_files(), ids=lambda p: p.name)
def test_every_field_and_constant_is_documented(path):
    """`ros2 interface show` prints the comments: each field or constant needs one, at its end
    or in a comment block above it that no blank line separates from it (a group of fields
    may share one block)."""
    undocumented = []
    commented_above = False
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if not stripped or stripped == "---":
            commented_above = False
            continue
        if stripped.startswith("#"):
            commented_above = True
            continue
        if "#" not in stripped and not commented_above:
            undocumented.append(stripped)
    assert not undocumented, f"{path.name}: no comment for {undocumented}"


def test_contract_fields_exist():
    """The fields ../shared/design/interfaces.md names, with their meaning."""
    required = {
        LatchCommand: "time_from_start interface_a interface_b rotation_index latch",
        ContactState: "grounded_end_effector base_support base_rotation_index joint_state "
                      "held_object holding_end_effector grasp_interface tip_rotation_index",
        PlanStep: "kind start_time end_time grounded_end_effector moving_end_effector "
                  "from_interface to_interface max_torque_ratio cost max_wrench_ratio",
        Plan: "trajectory latch_commands steps start end cost max_torque_ratio max_wrench_ratio",
        Violation: "code time subject value limit message",
        PlanTask.Goal: "task start target_support target_rotation_index target_end_effector "
                       "object_id grasp_interface place_support place_rotation_index "
                       "end_effector w_vertex w_edge w_locomotion w_manipulation "
                       "max_planning_time validate seed max_alternatives",
        PlanTask.Feedback: "stage elapsed nodes_expanded candidates_evaluated best_cost",
        PlanTask.Result: "error_code error_message plan alternatives alternatives_validated "
                         "violations planning_time validation_time graph_nodes candidates",
        PlanPath.Request: "start goal_joint_positions goal_interface goal_rotation_index "
                          "moving_end_effector cartesian_approach max_planning_time seed",
        PlanPath.Response: "error_code error_message trajectory max_torque_ratio planning_time",
        ValidatePlan.Request: "plan include_profiles",
        ValidatePlan.Response: "valid error_code error_message violations max_torque_ratio "
                               "max_wrench_ratio simulated_duration validation_time",
    }
    for message_type, fields in required.items():
        declared = set(message_type.get_fields_and_field_types())
        missing = set(fields.split()) - declared
        assert not missing, f"{message_type.__name__} lacks {missing}"
    assert re.fullmatch(r"uint8", LatchCommand.get_fields_and_field_types()["rotation_index"])
