"""A plan of one point (what a goal already met is answered with: the start, at rest, at
0 s) is validated as that point held for one control period: valid when the start is,
and every check of a rest still applies to it."""

import numpy as np
from validator_hand_plans import standing

from locoman_common.errors import ErrorCode
from locoman_validator.checks import SELF_COLLISION, START_MISMATCH
from locoman_validator.simulate import held_one_period


def _one_point(scene, q=None):
    plan = standing(scene, q=q, seconds=0.0)
    assert len(plan.t) == 1 and plan.t[0] == 0.0
    return plan


def test_one_point_at_the_start_is_valid(scene, validator):
    outcome = validator.validate(_one_point(scene), profiles=True)
    assert outcome.ok, outcome.message
    report = outcome.value
    assert report.valid, report.violations
    # It was simulated, not waved through: the robot's weight is on its grounded SI.
    assert 0 < report.max_torque_ratio < 1 and report.min_clearance > 0
    assert {s for _, s, _ in report.wrenches} == {scene.initial.grounded_end_effector}


def test_one_point_is_checked_as_a_rest(scene, validator):
    away = _one_point(scene)
    away.q = away.q + 0.01  # not where the start state says the robot is
    codes = {v.code for v in validator.validate(away).value.violations}
    assert START_MISMATCH in codes
    q = scene.initial.q.copy()
    q[scene.robot.joint_index("wm_j6")] = 2.5  # ee_b folded back onto wm_l5
    folded = _one_point(scene, q)
    assert SELF_COLLISION in {v.code for v in validator.validate(folded).value.violations}


def test_one_point_that_claims_to_move_is_not_valid(scene, validator):
    moving = _one_point(scene)
    moving.v = np.full_like(moving.q, 0.05)
    assert not validator.validate(moving).value.valid


def test_held_one_period_keeps_the_point_and_what_it_claims(scene):
    plan = _one_point(scene)
    plan.v = np.full_like(plan.q, 0.05)
    held = held_one_period(plan, 0.001)
    assert np.array_equal(held.t, [0.0, 0.001])
    assert np.array_equal(held.q, np.repeat(plan.q, 2, axis=0))
    assert np.array_equal(held.v, np.repeat(plan.v, 2, axis=0))


def test_no_point_at_all_is_refused(scene, validator):
    plan = _one_point(scene)
    plan.t, plan.q, plan.v, plan.a = plan.t[:0], plan.q[:0], plan.v[:0], plan.a[:0]
    outcome = validator.validate(plan)
    assert outcome.code == ErrorCode.INVALID_GOAL and "at least one point" in outcome.message
