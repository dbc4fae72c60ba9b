"""Headroom (motion/margin.py): a margin is kept, a margin no plan can keep is refused naming
its static floor, and bad margins are INVALID_GOAL; each on a case computed by hand."""

import math

import numpy as np
import pytest

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.motion.margin import (
    DEFAULT_MARGIN,
    Floor,
    margin_error,
    refused_for_margin,
    rest_floor,
)
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest

G = 9.81


@pytest.mark.parametrize("margin", [-0.01, 0.5, 0.7, math.nan, math.inf, True, "0.1"])
def test_a_margin_outside_zero_to_a_half_is_refused(margin):
    assert margin_error(margin)
    with pytest.raises(ValueError, match="margin"):
        PathOptions(margin=margin)


@pytest.mark.parametrize("margin", [0.0, DEFAULT_MARGIN, 0.25, 0.4999])
def test_a_margin_in_zero_to_a_half_is_a_margin(margin):
    assert margin_error(margin) == ""


@pytest.mark.parametrize("margin", [-0.2, 0.5, math.nan])
def test_a_task_goal_with_a_bad_margin_is_invalid(wm_scene, margin):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3",
                    margin=margin)
    outcome = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(5))
    assert outcome.code == ErrorCode.INVALID_GOAL
    assert "margin must be a fraction in [0, 0.5)" in outcome.message


def test_a_swing_of_the_roll_joint_keeps_the_margin_on_velocity_and_acceleration(wm_scene):
    """wm_j1 (a roll about the vertical: gravity does not load it) swings 0.8 rad. With a
    0.2 margin it may use 0.8 of its 0.35 rad/s and 0.5 rad/s^2: it cruises at 0.28 rad/s
    after accelerating at 0.4 rad/s^2 for 0.7 s (0.098 rad, as much to stop), so the swing
    takes 0.8 / 0.28 + 0.28 / 0.4 = 3.557 s. Without a margin it is 0.99 of the limits."""
    state = ContactState.initial(wm_scene)
    goal = state.q.copy()
    goal[0] += 0.8
    found = {}
    for margin in (0.0, 0.2):
        planner = PathPlanner(wm_scene, PathOptions(margin=margin))
        outcome = planner.plan(PathRequest(state, goal_q=goal, seed=0))
        assert outcome.ok, outcome.message
        found[margin] = outcome.value
    planned = found[0.2]
    assert planned.margin == 0.2
    assert np.abs(planned.trajectory.v[:, 0]).max() == pytest.approx(0.28, abs=1e-9)
    assert np.abs(planned.trajectory.a[:, 0]).max() == pytest.approx(0.4, abs=1e-9)
    assert np.all(np.abs(planned.trajectory.v) <= 0.28 + 1e-12)
    assert np.all(np.abs(planned.trajectory.a) <= 0.4 + 1e-12)
    assert planned.trajectory.duration == pytest.approx(0.8 / 0.28 + 0.28 / 0.4, abs=0.02)
    assert np.abs(found[0.0].trajectory.v[:, 0]).max() == pytest.approx(0.99 * 0.35, abs=1e-9)


def test_the_grounded_si_carries_the_robots_weight_at_rest(wm_scene):
    """The WM stands on servicer/s1, a support facing up: the structure holds its 14 kg
    through the SI's axis, 14 x 9.81 = 137.3 N of the 250 N axial limit (0.549)."""
    planner = PathPlanner(wm_scene, PathOptions())
    state = ContactState.initial(wm_scene)
    context = planner.context(state)
    # The bodies on the joints, and the root's (the grounded HOTDOCK and wrist block).
    mass = sum(inertia.mass for inertia in context.dynamics.model.inertias[1:]) \
        + context.dynamics.root_inertia.mass
    assert mass == pytest.approx(14.0, abs=1e-6)
    dynamics = context.dynamics
    dynamics.torques(context.rooted.to_model(state.q))
    axial = dynamics.si_limits.component_ratios(dynamics.si_wrench().vector)[0]
    assert axial == pytest.approx(14.0 * G / 250.0, rel=1e-3)
    floor = planner.rest_floor(state, context.rooted.to_model(state.q))
    assert floor.ratio >= axial - 1e-12


def test_a_joints_torque_floor_names_the_joint(wm_scene):
    """A floor is the largest ratio at rest, and says which constraint it is on."""
    planner = PathPlanner(wm_scene, PathOptions())
    state = ContactState.initial(wm_scene)
    context = planner.context(state)
    q = context.rooted.to_model(state.q)
    names = list(context.rooted.model.names[1:])
    floor = rest_floor(context.dynamics, q, names)
    torques = np.abs(context.dynamics.torques(q)) / context.dynamics.effort_limit
    assert floor.ratio >= torques.max() - 1e-12
    if floor.code == ErrorCode.TORQUE_LIMIT:
        assert names[int(np.argmax(torques))] in floor.what


def test_a_refusal_needs_a_floor_the_margin_alone_rules_out():
    failed = Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE, "no walk")
    floor = Floor(0.97, ErrorCode.TORQUE_LIMIT, "wm_j2's torque at rest")
    refused = refused_for_margin(failed, 0.05, floor)
    assert refused.code == ErrorCode.TORQUE_LIMIT
    assert refused.message.startswith("Wm_j2's torque at rest is 0.970 of its limit; no plan "
                                      "keeps a 0.05 margin")
    # Over the limit itself: not the margin's doing; within the ceiling: no bar at all.
    assert refused_for_margin(failed, 0.05, Floor(1.2, ErrorCode.TORQUE_LIMIT, "x")) is failed
    assert refused_for_margin(failed, 0.05, Floor(0.9, ErrorCode.TORQUE_LIMIT, "x")) is failed
    canceled = Outcome.failure(ErrorCode.CANCELED, "canceled")
    assert refused_for_margin(canceled, 0.05, floor) is canceled


@pytest.fixture(scope="module")
def d3_goal(wm_scene):
    """D3: module_4 (11 kg) from servicer/s5 onto client/c1, the WM on the servicer's top."""
    return TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                    place_support="client/c1", place_rotation_index=1, seed=1)


@pytest.mark.slow
def test_a_margin_above_the_static_floor_is_refused_naming_it(wm_scene, d3_goal):
    """Whatever the posture, the WM standing on the servicer's top holds its own 14 kg and
    module_4's 11 kg through the grounded SI's axis: 25 x 9.81 = 245.3 N, 0.981 of the
    250 N axial limit. No plan of D3 keeps a 0.05 margin, and the refusal says so."""
    goal = TaskGoal(**{**d3_goal.__dict__, "margin": 0.05})
    outcome = TaskPlanner(wm_scene, TaskOptions()).plan(goal, Progress(60))
    floor = (14.0 + wm_scene.objects["module_4"].mass) * G / 250.0
    assert outcome.code == ErrorCode.WRENCH_LIMIT
    assert outcome.message.startswith(
        f"The grounded SI's axial load at rest holding module_4 is {floor:.3f} of its limit; "
        "no plan keeps a 0.05 margin")


def test_the_default_margin_plans_d3_and_keeps_it(wm_scene, d3_result):
    plan = d3_result.plan
    assert plan.margin == DEFAULT_MARGIN
    kept = plan.kept_margins(wm_scene.robot.velocity_limit, wm_scene.robot.acceleration_limit)
    assert kept.smallest() >= DEFAULT_MARGIN - 1e-9
    assert kept.wrench == pytest.approx(1.0 - plan.max_wrench_ratio)
    # Holding module_4 on the grounded SI is 0.981 of its axial limit: little is left.
    assert kept.wrench < 1.0 - (14.0 + 11.0) * G / 250.0 + 1e-9
