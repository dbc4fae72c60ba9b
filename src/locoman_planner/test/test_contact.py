"""The contact-planning layer in the core: costs by hand, the shape of plans, bounds."""

import numpy as np
import pytest

from locoman_planner.contact.locomotion import LocomotionOptions
from locoman_planner.contact.manipulation import Task
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.contact.validated import plan_validated
from locoman_planner.errors import ErrorCode
from locoman_planner.model.state import ContactState


@pytest.fixture(scope="module")
def planner(wm_scene):
    return TaskPlanner(wm_scene, TaskOptions())


def _at(scene, base, ee="ee_a"):
    state = ContactState.initial(scene)
    state.base_support, state.grounded_end_effector = base, ee
    return state


def test_relocation_cost_of_eq_2_by_hand(planner, wm_scene):
    """c_l(b) = |b - b_start| / |sigma_m - b_start|. b = s3 (-0.6, -0.2, 0.2), b_start = s1
    (-1.0, -0.2, 0.2); pick: module_4's centre (-0.2, -0.2, 0.375), place: client/c1
    (0.2, -0.2, 0.3), so sigma_m = (0, -0.2, 0.3375) and c_l = 0.4 / sqrt(1 + 0.1375^2)."""
    goal = planner.check_goal(TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                                       place_support="client/c1")).value
    b_start = wm_scene.supports["servicer/s1"].pose.translation
    c_l = planner._c_l(goal, Task("module_4", "client/c1"), "servicer/s3", b_start)
    assert c_l == pytest.approx(0.4 / np.sqrt(1 + 0.1375 ** 2), rel=1e-12)


def test_locomotion_cost_is_the_papers_sum(planner, wm_scene):
    """cost_v = cost_parent + w_v |b_i - b_t| / |b_parent - b_t| + w_e max torque ratio."""
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="client/c5", seed=1)
    result = planner.plan(goal, Progress(60))
    assert result.ok, result.message
    plan = result.value.plan
    target = wm_scene.supports["client/c5"].pose.translation
    base = wm_scene.supports["servicer/s1"].pose.translation
    expected, grounded = 0.0, "ee_a"
    steps = [s for s in plan.steps if s.kind == "transfer"]
    assert len(steps) == plan.walking_steps() == 3
    for step in steps:
        reached = wm_scene.supports[step.to_interface].pose.translation
        c_v = np.linalg.norm(reached - target) / np.linalg.norm(base - target)
        expected += c_v + step.max_torque_ratio
        assert step.grounded_end_effector == grounded  # walking alternates end effectors
        grounded = step.moving_end_effector
        base = reached
        assert step.max_torque_ratio <= 1.0
    assert plan.cost == pytest.approx(expected, rel=1e-9)
    assert plan.end.base_support == "client/c5"


def test_plan_timeline(planner, wm_scene):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    plan = planner.plan(goal, Progress(60)).value.plan
    t = plan.trajectory.t
    assert np.allclose(np.diff(t), 0.01) and t[0] == 0.0
    assert [(e.interface_a, e.interface_b, e.latch) for e in plan.latches] == [
        ("ee_b", "servicer/s3", True)]
    latch = plan.latches[0]
    rest = (t >= latch.time - 1e-9) & (t <= latch.time + 2.0 + 1e-9)
    assert np.allclose(plan.trajectory.v[rest], 0.0)  # at rest while the SI latches
    assert plan.trajectory.duration == pytest.approx(latch.time + 2.0, abs=0.011)
    assert np.allclose(np.diff(plan.trajectory.q, axis=0), 0, atol=0.35 * 0.01 + 1e-9)


def test_static_bound_never_exceeds_the_planned_cost(planner, wm_scene):
    start = _at(wm_scene, "servicer/s3")
    task = Task("module_2", "client/c2", place_rotation_index=1)
    moving = planner.manipulation.check(start, task).value
    candidates, _ = planner.manipulation.candidates(start, task, moving, Progress(60))
    assert len(candidates) == 4  # one per tip rotation index
    assert [c.bound for c in candidates] == sorted(c.bound for c in candidates)
    for candidate in candidates:
        planned = planner.manipulation.plan(start, task, moving, candidate, 1, Progress(60))
        assert planned.ok, planned.message
        assert candidate.bound <= planned.value.cost + 1e-9


def test_a_heavier_module_is_too_heavy_where_a_lighter_one_is_not(planner, wm_scene):
    start = _at(wm_scene, "servicer/s3")
    heavy = planner.plan(TaskGoal(2, start, object_id="module_3", place_support="client/c2"),
                         Progress(60))
    assert heavy.code == ErrorCode.PAYLOAD_TOO_HEAVY and "12.7 kg" in heavy.message
    light = planner.plan(TaskGoal(2, start, object_id="module_2", place_support="client/c2"),
                         Progress(60))
    assert light.ok, light.message


def test_canceled_and_timed_out_searches(planner, wm_scene):
    goal = TaskGoal(3, ContactState.initial(wm_scene), object_id="module_4",
                    place_support="client/c1")
    assert planner.plan(goal, Progress(60, canceled=lambda: True)).code == ErrorCode.CANCELED
    assert planner.plan(goal, Progress(0.01)).code == ErrorCode.TIMED_OUT


@pytest.mark.parametrize("bad", [{"w_vertex": -1.0}, {"max_nodes": 0}])
def test_locomotion_options_are_validated(bad):
    with pytest.raises(ValueError):
        LocomotionOptions(**bad)


def _fake_validator(accept_after: int):
    """A validator that rejects the first ``accept_after`` plans it sees."""
    seen = []

    def check(plan):
        from locoman_planner.contact.validated import Verdict
        from locoman_planner.errors import Outcome

        seen.append(plan)
        valid = len(seen) > accept_after
        return Outcome.success(Verdict(valid, [] if valid else ["broken"],
                                       "valid" if valid else "1 violation"))
    return check, seen


def test_validation_retries_slower_then_replanned_then_the_next_candidate(planner, wm_scene):
    goal = TaskGoal(2, _at(wm_scene, "servicer/s3"), object_id="module_2",
                    place_support="client/c2", place_rotation_index=1, seed=1)
    check, seen = _fake_validator(accept_after=4)
    result = plan_validated(planner, goal, Progress(120), check)
    assert result.ok, result.message
    labels = [a.split(":")[0] for a in result.value.attempts]
    assert labels == ["plan as planned", "plan as planned, timing slowed 2x",
                      "paths planned again", "paths planned again, timing slowed 2x",
                      "candidate plan 2"]
    slow, fast = seen[1], seen[0]
    assert slow.trajectory.duration == pytest.approx(2 * fast.trajectory.duration)
    assert np.max(np.abs(slow.trajectory.v)) == pytest.approx(np.max(np.abs(fast.trajectory.v)) / 2)
    assert [e.time for e in slow.latches] == pytest.approx([2 * e.time for e in fast.latches])


def test_validation_that_never_passes_is_validation_failed(planner, wm_scene):
    goal = TaskGoal(1, ContactState.initial(wm_scene), target_support="servicer/s3", seed=1)
    check, seen = _fake_validator(accept_after=10**6)
    result = plan_validated(planner, goal, Progress(120), check)
    assert result.code == ErrorCode.VALIDATION_FAILED
    assert result.value.violations == ["broken"] and len(result.value.attempts) == len(seen)
    assert "plan as planned" in result.message
