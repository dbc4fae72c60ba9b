"""Pick-relocate-place (issue 14): in the MIRROR gallery the tile's slot is 9.6 m from where it
is parked, beyond any single base of the MAR, so loco-manipulation fails; the MAR picks the
tile, walks on its free arm and its torso with the tile held, places it, and the strict
validator passes the plan. The WM cannot walk while it holds a module and says so."""

import copy

import numpy as np
import pytest
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.contact.latches import moving_joints
from locoman_planner.contact.plan import LOCOMOTION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import (
    LOCO_MANIPULATION_TASK,
    PICK_RELOCATE_PLACE_TASK,
    TaskGoal,
    TaskOptions,
    TaskPlanner,
)
from locoman_planner.model.scene import load_scene
from locoman_validator.simulate import ValidationOptions, Validator

TILE, SLOT = "tile_01", "backplane/pp16p0"


@pytest.fixture(scope="module")
def gallery():
    return load_scene(ROOT / "config" / "scenes" / "mirror_gallery.yaml")


@pytest.fixture(scope="module")
def planned(gallery):
    planner = TaskPlanner(gallery, TaskOptions())
    goal = TaskGoal(PICK_RELOCATE_PLACE_TASK, ContactState.initial(gallery), object_id=TILE,
                    place_support=SLOT, seed=1, max_planning_time=600)
    outcome = planner.plan(goal, Progress(600))
    assert outcome.ok, outcome.message
    return planner, outcome.value.plan


def test_loco_manipulation_cannot_reach_both_ends(gallery):
    planner = TaskPlanner(gallery, TaskOptions())
    goal = TaskGoal(LOCO_MANIPULATION_TASK, ContactState.initial(gallery), object_id=TILE,
                    place_support=SLOT, seed=1)
    outcome = planner.plan(goal, Progress(60))
    assert outcome.code == ErrorCode.NO_CONTACT_SEQUENCE
    assert "reach both" in outcome.message


@pytest.mark.slow
def test_the_tile_ends_on_its_slot_after_a_walk_holding_it(planned):
    _, plan = planned
    latch = plan.end.object_latches[TILE]
    assert latch.support == SLOT
    holder = plan.notes["holder"]
    grasped = next(e.time for e in plan.latches if e.latch and e.interface_a == holder
                   and e.interface_b.startswith(TILE))
    released = next(e.time for e in plan.latches if not e.latch and e.interface_a == holder
                    and e.interface_b.startswith(TILE))
    carrying = [s for s in plan.steps if s.phase == LOCOMOTION and grasped < s.start_time < released]
    assert plan.notes["carry_steps"] >= 2
    assert {s.contact_index for s in carrying} == set(range(
        min(s.contact_index for s in carrying), max(s.contact_index for s in carrying) + 1))
    assert len({s.contact_index for s in carrying}) == plan.notes["carry_steps"]
    # The holder never walks; the torso (a carrying base) stands in for it.
    assert all(holder not in (s.grounded_end_effector, s.moving_end_effector) for s in carrying)
    assert "torso_ee" in {s.grounded_end_effector for s in carrying}


@pytest.mark.slow
def test_every_carrying_step_is_planned_with_the_tile_held(planned):
    """Each walking motion's contact state holds the tile: its collisions and loads are
    those of the robot with the payload. The step's recorded ratios are the loads of its
    motion with the tile; re-evaluated without it, the same motion loads the robot
    otherwise: the tile's weight is in the step's figures."""
    planner, plan = planned
    holder = plan.notes["holder"]
    motions = [s for s in plan.steps if s.phase == LOCOMOTION and s.state is not None
               and s.state.grasp is not None and s.kind == "transfer"]
    assert motions and all(s.state.grasp.object_id == TILE for s in motions)
    assert all(s.state.grasp.end_effector == holder for s in motions)
    for step in motions:
        bare = copy.copy(step.state)
        bare.grasp = None
        held = planner.paths.window_loads(step.state, plan.trajectory, step.start_time,
                                          step.end_time)
        without = planner.paths.window_loads(bare, plan.trajectory, step.start_time,
                                             step.end_time)
        assert held.torque == pytest.approx(step.max_torque_ratio, rel=1e-9)
        assert held.wrench == pytest.approx(step.max_wrench_ratio, rel=1e-9)
        assert (without.torque, without.wrench) != pytest.approx((held.torque, held.wrench),
                                                                 rel=1e-6)


@pytest.mark.slow
def test_the_holding_arm_holds_still_after_the_first_carrying_step(planned, gallery):
    """The carry posture: the first carrying step brings the arm there, the others keep it."""
    _, plan = planned
    holder = plan.notes["holder"]
    robot = gallery.robot
    t, q = plan.trajectory.t, plan.trajectory.q
    indices = sorted({s.contact_index for s in plan.steps if s.phase == LOCOMOTION
                      and s.state is not None and s.state.grasp is not None})
    later = [s for s in plan.steps if s.contact_index in indices[1:] and s.phase == LOCOMOTION]
    for step in later:
        walker = step.moving_end_effector or step.grounded_end_effector
        arm = np.setdiff1d(moving_joints(robot, step.grounded_end_effector, holder),
                           moving_joints(robot, step.grounded_end_effector, walker))
        window = (t >= step.start_time - 1e-9) & (t <= step.end_time + 1e-9)
        assert np.ptp(q[window][:, arm], axis=0).max() == 0.0


@pytest.mark.slow
def test_the_strict_validator_passes_it(planned, gallery):
    _, plan = planned
    report = Validator(gallery, ValidationOptions()).validate(as_input(gallery, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]


@pytest.mark.slow
def test_the_plan_cost_is_its_walks_and_its_manipulation(planned):
    _, plan = planned
    walking = sum(s.cost for s in plan.steps if s.phase == LOCOMOTION)
    assert walking > 0
    assert plan.cost == pytest.approx(walking + plan.notes["manipulation_cost"], rel=1e-9)


def test_the_wm_cannot_relocate_holding_a_module(scene):
    planner = TaskPlanner(scene, TaskOptions())
    goal = TaskGoal(PICK_RELOCATE_PLACE_TASK, ContactState.initial(scene),
                    object_id="module_2", place_support="client/c1", seed=1)
    outcome = planner.plan(goal, Progress(30))
    assert outcome.code == ErrorCode.NO_CONTACT_SEQUENCE
    assert "cannot relocate while" in outcome.message and "LOCO_MANIPULATION" in outcome.message


@pytest.mark.parametrize("field, value, code", [
    ("object_id", "tile_99", ErrorCode.UNKNOWN_OBJECT),
    ("place_support", "backplane/nowhere", ErrorCode.UNKNOWN_SUPPORT),
    ("end_effector", "ee_x", ErrorCode.UNKNOWN_END_EFFECTOR),
    ("end_effector", "ee_l", ErrorCode.INVALID_GOAL),  # the grounded one
])
def test_bad_goals_are_refused(gallery, field, value, code):
    goal = TaskGoal(PICK_RELOCATE_PLACE_TASK, ContactState.initial(gallery), object_id=TILE,
                    place_support=SLOT, seed=1)
    setattr(goal, field, value)
    outcome = TaskPlanner(gallery, TaskOptions()).plan(goal, Progress(30))
    assert outcome.code == code, outcome.message


@pytest.fixture(scope="module")
def assembly():
    return load_scene(ROOT / "config" / "scenes" / "mirror_telescope_assembly.yaml")


def torso_start(scene):
    """DA1's start: the MAR standing on its torso, as a dual-arm task leaves it."""
    import yaml

    from locoman_common.state import build_contact_state

    start = yaml.safe_load((ROOT / "config" / "tasks" / "DA1.yaml").read_text())["start"]
    joints = start["joint_state"]
    state = build_contact_state(scene, start["grounded_end_effector"], start["base_support"],
                                start["base_rotation_index"], joints["name"], joints["position"])
    assert state.ok, state.message
    return state.value


def test_from_the_torso_it_picks_where_it_stands(assembly):
    """After a dual-arm task the robot stands on its torso: it does not walk empty-handed
    from there, so it picks with an arm from where it stands (here it reaches the slot as
    well)."""
    goal = TaskGoal(PICK_RELOCATE_PLACE_TASK, torso_start(assembly), object_id="tile_18",
                    place_support="backplane/pp4p0", place_rotation_index=1, seed=1)
    outcome = TaskPlanner(assembly, TaskOptions()).plan(goal, Progress(120))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    assert plan.notes["pick_base"] == "backplane/pp3p0" and plan.notes["holder"] in ("ee_l", "ee_r")
    assert plan.end.object_latches["tile_18"].support == "backplane/pp4p0"
    report = Validator(assembly, ValidationOptions()).validate(as_input(assembly, plan))
    assert report.ok and report.value.valid, report.value.violations[:3]

