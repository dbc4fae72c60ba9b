"""The validation layer on the planner's plans: good plans validate clean under the strict
checks, and a plan changed to break exactly one rule is caught with the right code, at the
right time, on the right subject. The independent plant catches a planner-side dynamics
error."""

import copy
from dataclasses import replace

import numpy as np
import pytest
import yaml
from locoman_msgs.action import PlanTask
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common import scene as scene_module
from locoman_common.errors import Outcome
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.contact.validated import Verdict, plan_validated
from locoman_planner.model.collision import excluded_self_pairs
from locoman_planner.ros.conversions import task_goal_from_msg
from locoman_planner.ros.fields import set_fields
from locoman_validator.checks import (
    CLOSED_CHAIN_MOTION,
    COLLISION,
    DISCONTINUITY,
    LATCH_MISMATCH,
    OBJECT_UNSUPPORTED,
    TORQUE_LIMIT,
    VELOCITY_LIMIT,
    WRENCH_LIMIT,
)
from locoman_validator.simulate import ValidationOptions, Validator


@pytest.fixture(scope="module")
def validator(scene):
    return Validator(scene, ValidationOptions())


def run(validator, plan_input):
    outcome = validator.validate(plan_input)
    assert outcome.ok, outcome.message
    return outcome.value


def found(report, code):
    return [v for v in report.violations if v.code == code]


@pytest.mark.parametrize("name", ["d1", "d4"])
def test_good_plans_validate_clean(scene, validator, request, name):
    plan = request.getfixturevalue(name)
    report = run(validator, as_input(scene, plan))
    assert report.valid, report.violations[:3]
    assert report.simulated_duration == pytest.approx(plan.trajectory.duration)
    # The validator's own plant agrees with the planner's model on a good plan.
    assert report.max_torque_ratio == pytest.approx(plan.max_torque_ratio, rel=0.02)
    assert report.max_wrench_ratio == pytest.approx(plan.max_wrench_ratio, rel=0.02)


def test_the_independent_plant_catches_a_planner_side_dynamics_error(scene, validator,
                                                                     monkeypatch):
    # A planner bug: every payload weighs a tenth of its mass. The module is made heavy
    # enough that the truth breaks a limit; the planner, fooled, plans the move anyway.
    heavy = copy.copy(scene)
    heavy.objects = dict(scene.objects)
    module = scene.objects["module_2"]
    heavy.objects["module_2"] = replace(module, mass=40.0, inertia=module.inertia * 40.0 / module.mass)
    real = scene_module.SceneObject.spatial_inertia
    monkeypatch.setattr(scene_module.SceneObject, "spatial_inertia",
                        lambda self: real(replace(self, mass=self.mass / 10,
                                                  inertia=self.inertia / 10)))
    start = ContactState.initial(heavy)
    start.base_support = "servicer/s3"
    goal = TaskGoal(2, start, object_id="module_2", place_support="client/c2",
                    place_rotation_index=1, seed=1)
    outcome = TaskPlanner(heavy, TaskOptions()).plan(goal, Progress(60))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    assert plan.max_torque_ratio < 1 and plan.max_wrench_ratio < 1  # the planner thinks so
    monkeypatch.undo()
    report = run(Validator(heavy, ValidationOptions()), as_input(heavy, plan))
    assert found(report, TORQUE_LIMIT) or found(report, WRENCH_LIMIT), report.violations[:3]
    pick = next(e.time for e in plan.latches if e.interface_a == "module_2/bottom"
                or e.interface_b == "module_2/top")
    assert min(v.time for v in report.violations if v.code in (TORQUE_LIMIT, WRENCH_LIMIT)) \
        >= pick - 1e-9


def test_time_scaled_too_fast_breaks_the_velocity_limit(scene, validator, d4):
    fast = as_input(scene, d4)
    fast.t, fast.v, fast.a = fast.t / 2, fast.v * 2, fast.a * 4
    fast.latches = [replace(e, time=e.time / 2) for e in fast.latches]
    violation = found(run(validator, fast), VELOCITY_LIMIT)[0]
    assert abs(violation.value) > 0.35 * 1.5 and violation.limit == pytest.approx(0.35)
    assert violation.time < d4.steps[0].end_time / 2


def test_a_position_jump_is_a_discontinuity_where_it_is(scene, validator, d4):
    jumped = as_input(scene, d4)
    k = len(jumped.t) // 3
    jumped.q[k:, 1] += 0.3
    violation = found(run(validator, jumped), DISCONTINUITY)[0]
    assert violation.subject == "wm_j2" and violation.time == pytest.approx(jumped.t[k])


def test_a_shifted_rotation_index_is_a_latch_mismatch(scene, validator, d4):
    shifted = as_input(scene, d4)
    first = shifted.latches[0]
    shifted.latches[0] = replace(first, rotation_index=first.rotation_index % 4 + 1)
    violation = found(run(validator, shifted), LATCH_MISMATCH)[0]
    assert violation.time == pytest.approx(first.time)
    assert violation.subject == f"{first.interface_a}|{first.interface_b}"


def bump(plan_input, joint, middle, width, depth):
    """A smooth raised-cosine bump of one joint, with its velocity and acceleration."""
    s = np.clip((plan_input.t - middle) / width + 0.5, 0.0, 1.0)
    inside = (s > 0) & (s < 1)
    w = 2 * np.pi / width
    plan_input.q[:, joint] += depth * 0.5 * (1 - np.cos(2 * np.pi * s))
    plan_input.v[:, joint] += depth * 0.5 * w * np.sin(2 * np.pi * s) * inside
    plan_input.a[:, joint] += depth * 0.5 * w * w * np.cos(2 * np.pi * s) * inside


def test_a_waypoint_moved_into_the_structure_is_a_collision(scene, validator, d4):
    dipped = as_input(scene, d4)
    transfer = d4.steps[0]
    middle = (transfer.start_time + transfer.end_time) / 2
    bump(dipped, scene.robot.joint_index("wm_j3"), middle, 3.0, 1.2)
    violation = found(run(validator, dipped), COLLISION)[0]
    assert middle - 1.5 <= violation.time <= middle + 1.5


def test_joints_moving_while_both_ends_are_latched_pull_one_off(scene, validator, d4):
    moved = as_input(scene, d4)
    # The rest between the latch of the next support and the unlatch of the last one.
    latch = next(e for e in moved.latches if e.latch)
    unlatch = next(e for e in moved.latches if not e.latch and e.time > latch.time)
    middle = (latch.time + unlatch.time) / 2
    bump(moved, scene.robot.joint_index("wm_j4"), middle, 1.0, 0.05)
    violation = found(run(validator, moved), CLOSED_CHAIN_MOTION)[0]
    assert latch.time < violation.time < unlatch.time
    assert violation.subject in (latch.interface_a, unlatch.interface_a)


def test_a_module_released_before_it_is_placed_is_unsupported(scene, validator, d1):
    dropped = as_input(scene, d1)
    place = next(e for e in dropped.latches if e.latch and e.interface_a.startswith("module_2"))
    dropped.latches = [e for e in dropped.latches if e is not place]
    violation = found(run(validator, dropped), OBJECT_UNSUPPORTED)[0]
    assert violation.subject == "module_2" and violation.time > place.time


def test_joints_in_another_order_are_read_by_name(scene, validator, d4):
    shuffled = as_input(scene, d4)
    order = list(reversed(range(len(shuffled.joint_names))))
    shuffled.joint_names = [shuffled.joint_names[i] for i in order]
    shuffled.q, shuffled.v, shuffled.a = (x[:, order] for x in (shuffled.q, shuffled.v, shuffled.a))
    assert run(validator, shuffled).valid


def _primitive_names(links):
    """Each collision primitive named by its link and its place among that link's."""
    seen = {}
    names = []
    for link in links:
        names.append((link, seen.get(link, 0)))
        seen[link] = seen.get(link, 0) + 1
    return names


def test_planner_and_validator_leave_out_the_same_self_collision_pairs(scene, validator):
    rooted = scene.robot.rooted(scene.initial.grounded_end_effector)
    ours = _primitive_names([g.link for g in rooted.geometry])
    planner = {tuple(sorted((ours[i], ours[j]))) for i, j in excluded_self_pairs(scene.robot)}
    geometry = validator.geometry
    theirs = _primitive_names(geometry.links)
    n = len(theirs)
    checked = {tuple(sorted((theirs[i], theirs[j]))) for i, j in geometry.self_pairs}
    left_out = {tuple(sorted((theirs[i], theirs[j])))
                for i in range(n) for j in range(i + 1, n)} - checked
    assert planner == left_out and len(left_out) >= 5


# D3 walks and manipulates. bench/validation.py plans all five paper tasks this way and
# prints each verdict, and test_plan_task validates all five through the nodes.
@pytest.mark.slow
@pytest.mark.parametrize("task", ["D3"])
def test_each_paper_task_planned_with_validate_passes_the_strict_validator(scene, validator,
                                                                            task):
    # The task file as the node reads it (its own seed).
    message = PlanTask.Goal()
    set_fields(message, yaml.safe_load((ROOT / "config" / "tasks" / f"{task}.yaml").read_text()))
    goal = task_goal_from_msg(scene, message)
    assert goal.ok, goal.message

    def check(plan):
        report = run(validator, as_input(scene, plan))
        return Outcome.success(Verdict(report.valid, report.violations, "checked"))

    outcome = plan_validated(TaskPlanner(scene, TaskOptions()), goal.value, Progress(120), check)
    assert outcome.ok, outcome.message
    report = run(validator, as_input(scene, outcome.value.plan))
    assert report.valid and report.max_torque_ratio < 1 and report.max_wrench_ratio < 1
