"""The validator on plans written by hand: standing still is valid; a joint held outside
its range, or a plan for other joints, is not. Only the model layer is used."""

from pathlib import Path

import numpy as np
import pytest

from locoman_planner.model.scene import load_scene
from locoman_planner.model.state import ContactState
from locoman_validator.simulate import (DISCONTINUITY, POSITION_LIMIT, PlanInput,
                                        ValidationOptions, validate)

SCENE = Path(__file__).resolve().parents[3] / "config" / "scenes" / "mosar_demonstrator.yaml"


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


def standing(scene, q, seconds=1.0):
    t = np.arange(0, seconds + 1e-9, 0.01)
    rows = np.tile(q, (len(t), 1))
    return PlanInput(list(scene.robot.joint_names), t, rows, np.zeros_like(rows),
                     np.zeros_like(rows), [], ContactState.initial(scene))


def test_standing_still_in_the_start_pose_is_valid(scene):
    report = validate(scene, standing(scene, scene.initial.q), ValidationOptions()).value
    assert report.valid and report.simulated_duration == pytest.approx(1.0)
    # Holding the arch costs the gravity torque of the start pose, and the SI carries 14 kg.
    assert 0 < report.max_torque_ratio < 1 and 0 < report.max_wrench_ratio < 1


def test_a_joint_held_past_its_range_is_a_position_limit(scene):
    q = scene.initial.q.copy()
    q[3] = scene.robot.upper[3] + 0.1  # wm_j4 (elbow) 0.1 rad beyond +165 deg
    report = validate(scene, standing(scene, q), ValidationOptions()).value
    found = [v for v in report.violations if v.code == POSITION_LIMIT]
    assert found and found[0].subject == "wm_j4" and found[0].time == 0.0
    assert found[0].value == pytest.approx(q[3], abs=1e-6)


def test_a_plan_for_other_joints_is_refused(scene):
    plan = standing(scene, scene.initial.q)
    plan.joint_names = [f"other_{i}" for i in range(7)]
    report = validate(scene, plan, ValidationOptions()).value
    assert [v.code for v in report.violations] == [DISCONTINUITY]
