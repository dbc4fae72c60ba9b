"""/locoman/validate_plan over DDS: a plan from /locoman/plan_task validates clean, the same
plan with a wrong rotation index does not, a plan for another scene is refused, and the
profiles and the tolerances in force come back."""

from __future__ import annotations

import copy

import pytest
import yaml
from action_msgs.msg import GoalStatus
from locoman_msgs.action import PlanTask
from locoman_msgs.msg import Violation
from locoman_msgs.srv import ValidatePlan
from ros_harness import ROOT

from locoman_common.errors import ErrorCode
from locoman_planner.ros.calls import call_action, call_service
from locoman_planner.ros.fields import set_fields

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def d4_plan(launched, ros_node):
    goal = PlanTask.Goal()
    set_fields(goal, yaml.safe_load((ROOT / "config" / "tasks" / "D4.yaml").read_text()))
    outcome = call_action(ros_node, PlanTask, "/locoman/plan_task", goal, 60)
    assert outcome.ok and outcome.value.status == GoalStatus.STATUS_SUCCEEDED
    return outcome.value.result.plan


def _validate(ros_node, plan, profiles=False, code=ErrorCode.SUCCESS):
    outcome = call_service(ros_node, ValidatePlan, "/locoman/validate_plan",
                           ValidatePlan.Request(plan=plan, include_profiles=profiles), 120)
    assert outcome.ok, outcome.message
    assert outcome.value.error_code == code, outcome.value.error_message
    return outcome.value


def test_a_planned_plan_validates_clean_with_profiles(d4_plan, ros_node):
    response = _validate(ros_node, d4_plan, profiles=True)
    assert response.valid, [v.message for v in response.violations[:3]]
    assert response.simulated_duration == pytest.approx(
        d4_plan.trajectory.points[-1].time_from_start.sec
        + d4_plan.trajectory.points[-1].time_from_start.nanosec * 1e-9, abs=1e-6)
    assert 0 < response.max_torque_ratio < 1 and response.validation_time > 0
    assert len(response.torque_profile.points) > 100
    assert all(len(p.effort) == 7 for p in response.torque_profile.points)
    # Each grounded SI of the walk has a load profile, and it carries the robot's weight.
    interfaces = {w.interface for w in response.wrench_profiles}
    assert interfaces == {"ee_a", "ee_b"}
    # Every hard limit is exact; the tolerances in force are reported by name.
    tolerances = dict(zip(response.tolerance_names, response.tolerance_values))
    assert tolerances["velocity_tolerance"] == tolerances["wrench_tolerance"] == 0.0
    assert tolerances["tracking_tolerance"] > 0
    assert response.min_clearance > 0 and "|" in response.clearance_pair
    assert 0 < response.max_velocity_ratio <= 1 and 0 < response.max_acceleration_ratio <= 1


def test_a_plan_for_another_scene_is_refused(d4_plan, ros_node):
    plan = copy.deepcopy(d4_plan)
    plan.scene = "mirror_telescope"
    response = _validate(ros_node, plan, code=ErrorCode.INVALID_GOAL)
    assert not response.valid and "mirror_telescope" in response.error_message


def test_a_wrong_rotation_index_is_a_latch_mismatch(d4_plan, ros_node):
    d4_plan = copy.deepcopy(d4_plan)
    command = d4_plan.latch_commands[0]
    command.rotation_index = command.rotation_index % 4 + 1
    response = _validate(ros_node, d4_plan)
    assert not response.valid
    mismatch = [v for v in response.violations if v.code == Violation.LATCH_MISMATCH]
    assert mismatch and mismatch[0].time == pytest.approx(
        command.time_from_start.sec + command.time_from_start.nanosec * 1e-9, abs=1e-6)


@pytest.mark.slow
def test_a_dispersion_study_comes_back_in_the_response(d4_plan, ros_node):
    """Two dispersed plants, on the cluster the validator starts on this machine."""
    outcome = call_service(ros_node, ValidatePlan, "/locoman/validate_plan",
                           ValidatePlan.Request(plan=d4_plan, dispersions=2, dispersion_seed=3),
                           10, 300)
    assert outcome.ok, outcome.message
    response = outcome.value
    assert response.error_code == ErrorCode.SUCCESS, response.error_message
    assert response.valid and response.dispersions_run
    assert response.dispersion_samples == 2 and response.dispersion_retried == 0
    assert list(response.dispersion_worst_names) == ["torque", "wrench", "velocity",
                                                     "acceleration", "tracking"]
    assert all(r > 0 for r in response.dispersion_worst_ratios[:2])
    failing = response.dispersion_samples - response.dispersion_valid
    assert (response.dispersion_first_failing >= 0) == (failing > 0)
    assert all(0 < c <= 2 for c in response.dispersion_violation_counts)


@pytest.mark.parametrize("fields, says", [
    ({"dispersions": 10_001}, "max_dispersions"),
    ({"dispersions": 2, "magnitude_names": ["mass_sigma"], "magnitude_values": [-0.1]},
     "mass_sigma"),
    ({"dispersions": 2, "magnitude_names": ["com_sigma"], "magnitude_values": [float("nan")]},
     "com_sigma"),
    ({"dispersions": 2, "magnitude_names": ["mass"], "magnitude_values": [0.1]},
     "magnitude_names"),
])
def test_a_bad_dispersion_request_is_an_invalid_goal(d4_plan, ros_node, fields, says):
    outcome = call_service(ros_node, ValidatePlan, "/locoman/validate_plan",
                           ValidatePlan.Request(plan=d4_plan, **fields), 10, 60)
    assert outcome.ok, outcome.message
    assert outcome.value.error_code == ErrorCode.INVALID_GOAL
    assert says in outcome.value.error_message and not outcome.value.dispersions_run
