"""A goal the start already meets (locomotion to the support the robot stands on, an
object already on its place support) is SUCCESS with an empty plan that the validator
accepts; anything short of that is planned as usual."""

import numpy as np
import pytest

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.contact.validated import Verdict, plan_validated
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, Validator


@pytest.fixture(scope="module")
def planners(wm_scene, mar_scene):
    return {scene.name: (TaskPlanner(scene, TaskOptions()), Validator(scene, ValidationOptions()))
            for scene in (wm_scene, mar_scene)}


def _as_input(scene, plan) -> PlanInput:
    t = plan.trajectory
    return PlanInput(list(scene.robot.joint_names), t.t.copy(), t.q.copy(), t.v.copy(),
                     t.a.copy(), [LatchCommand(e.time, e.interface_a, e.interface_b,
                                               e.rotation_index, e.latch) for e in plan.latches],
                     plan.start, plan.robot, plan.scene)


def _assert_empty_and_valid(scene, validator, outcome, start):
    assert outcome.ok, outcome.message
    assert outcome.message.startswith("Nothing to do")
    plan = outcome.value.plan
    assert plan.steps == [] and plan.latches == [] and plan.walking_steps() == 0
    assert np.array_equal(plan.trajectory.t, [0.0])
    assert np.array_equal(plan.trajectory.q, start.q[None, :])
    assert not plan.trajectory.v.any() and not plan.trajectory.a.any()
    assert plan.end.base_support == start.base_support and plan.cost == 0.0
    report = validator.validate(_as_input(scene, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations


def _locomotion(start, **fields):
    return TaskGoal(1, start, target_support=start.base_support, seed=1, **fields)


@pytest.mark.parametrize("fields", [{}, {"target_end_effector": "grounded"},
                                    {"target_rotation_index": "same"}],
                         ids=["any", "same_end_effector", "same_rotation_index"])
def test_locomotion_to_the_support_it_stands_on(planners, any_scene, fields):
    planner, validator = planners[any_scene.name]
    start = ContactState.initial(any_scene)
    values = {"grounded": start.grounded_end_effector, "same": start.base_rotation_index}
    goal = _locomotion(start, **{k: values[v] for k, v in fields.items()})
    outcome = planner.plan(goal, Progress(30.0))
    _assert_empty_and_valid(any_scene, validator, outcome, start)
    assert start.grounded_end_effector in outcome.message


def test_with_validate_the_empty_plan_passes_first_time(planners, wm_scene):
    planner, validator = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)

    def validate(plan) -> Outcome[Verdict]:
        report = validator.validate(_as_input(wm_scene, plan))
        if not report.ok:
            return report
        return Outcome.success(Verdict(report.value.valid, report.value.violations,
                                       "valid" if report.value.valid else "invalid"))

    outcome = plan_validated(planner, _locomotion(start), Progress(30.0), validate)
    assert outcome.ok, outcome.message
    assert outcome.value.attempts == ["plan as planned: valid"]
    assert outcome.value.plan.steps == []


def test_another_rotation_index_or_end_effector_is_not_a_no_op(planners, wm_scene):
    planner, _ = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)
    other_ee = next(e for e in wm_scene.robot.end_effectors if e != start.grounded_end_effector)
    other_r = start.base_rotation_index % 4 + 1
    for goal in (_locomotion(start, target_rotation_index=other_r, max_planning_time=1.0),
                 _locomotion(start, target_end_effector=other_ee, max_planning_time=1.0)):
        outcome = planner.plan(goal, Progress(1.0))
        assert not outcome.message.startswith("Nothing to do"), outcome.message
        if outcome.ok:  # a walk away and back
            assert outcome.value.plan.walking_steps() >= 2


def test_a_no_op_from_a_colliding_start_is_still_refused(planners, wm_scene):
    planner, _ = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)
    start.q = start.q.copy()
    start.q[wm_scene.robot.joint_index("wm_j6")] = 2.5  # ee_b folded onto its own arm
    outcome = planner.plan(_locomotion(start), Progress(30.0))
    assert outcome.code == ErrorCode.START_STATE_INVALID and "collision" in outcome.message


@pytest.mark.parametrize("task", [2, 3], ids=["manipulation", "loco_manipulation"])
def test_an_object_already_on_its_place_support(planners, wm_scene, task):
    planner, validator = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)
    object_id, latch = next(iter(wm_scene.object_latches.items()))
    for r in (0, latch.rotation_index):
        goal = TaskGoal(task, start, object_id=object_id, place_support=latch.support,
                        place_rotation_index=r, seed=1)
        outcome = planner.plan(goal, Progress(30.0))
        _assert_empty_and_valid(wm_scene, validator, outcome, start)
        assert object_id in outcome.message and latch.support in outcome.message


def test_turning_an_object_on_its_support_is_not_a_no_op(planners, wm_scene):
    planner, _ = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)
    object_id, latch = next(iter(wm_scene.object_latches.items()))
    goal = TaskGoal(2, start, object_id=object_id, place_support=latch.support,
                    place_rotation_index=latch.rotation_index % 4 + 1, seed=1,
                    max_planning_time=2.0)
    outcome = planner.plan(goal, Progress(2.0))
    assert not outcome.message.startswith("Nothing to do")
    assert not outcome.ok or outcome.value.plan.steps


def test_an_unknown_grasp_interface_is_still_reported(planners, wm_scene):
    planner, _ = planners[wm_scene.name]
    start = ContactState.initial(wm_scene)
    object_id, latch = next(iter(wm_scene.object_latches.items()))
    goal = TaskGoal(2, start, object_id=object_id, place_support=latch.support,
                    grasp_interface="no_such_si", seed=1)
    assert planner.plan(goal, Progress(5.0)).code == ErrorCode.UNKNOWN_INTERFACE
