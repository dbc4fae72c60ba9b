"""Loco-manipulation on the MIRROR telescope (91 supports): the torso manipulates after a
walk, with the trailing arm unlatched first, and the strict validator passes the plan
(a closed chain would pull an arm off its support); the base search is lazy (issue 10,
items 2 and 4)."""

import pytest
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common.state import ContactState
from locoman_planner.contact.loco_manipulation import base_candidates
from locoman_planner.contact.manipulation import Task
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_validator.simulate import ValidationOptions, Validator


@pytest.fixture(scope="module")
def mar():
    return load_scene(ROOT / "config" / "scenes" / "mirror_telescope.yaml")


@pytest.fixture(scope="module")
def torso_after_a_walk(mar):
    """tile_19, parked at the lattice's edge, into the empty slot, by the torso: the MAR
    starts 2.5 m away, so it walks first."""
    planner = TaskPlanner(mar, TaskOptions())
    goal = TaskGoal(3, ContactState.initial(mar), object_id="tile_19",
                    place_support="backplane/pp4m2", end_effector="torso_ee", seed=1)
    progress = Progress(600)
    outcome = planner.plan(goal, progress)
    assert outcome.ok, outcome.message
    return planner, goal, progress, outcome.value.plan


@pytest.mark.slow
def test_the_torso_manipulates_after_the_trailing_arm_is_unlatched(mar, torso_after_a_walk):
    _, _, _, plan = torso_after_a_walk
    assert plan.walking_steps() >= 1
    latches = [(e.interface_a, e.interface_b, e.latch) for e in plan.latches]
    grasp = latches.index(("torso_ee", "tile_19/grasp", True))
    walk_end = max(k for k, (a, b, latched) in enumerate(latches[:grasp])
                   if latched and a in ("ee_l", "ee_r"))
    trailing = {"ee_l": "ee_r", "ee_r": "ee_l"}[latches[walk_end][0]]
    # Between the last step's latch and the grasp: the trailing arm is unlatched.
    between = latches[walk_end + 1:grasp]
    assert [(a, latched) for a, b, latched in between] == [(trailing, False)]
    trailing_step = next(s for s in plan.steps if s.kind == "retreat"
                         and s.moving_end_effector == trailing
                         and s.start_time >= plan.latches[walk_end + 1].time)
    assert trailing_step.end_time <= plan.latches[grasp].time


@pytest.mark.slow
def test_the_strict_validator_passes_it(mar, torso_after_a_walk):
    _, _, _, plan = torso_after_a_walk
    report = Validator(mar, ValidationOptions()).validate(as_input(mar, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]


@pytest.mark.slow
def test_the_base_search_costs_few_of_its_groundings_by_ik(torso_after_a_walk):
    """Lazy: IK only for groundings whose cheap bound w_l c_l could still win. The eager
    search ran IK for all of them (4 tip rotation indices each)."""
    planner, goal, progress, _ = torso_after_a_walk
    task = Task(goal.object_id, goal.place_support, end_effector=goal.end_effector)
    groundings = len(base_candidates(planner.scene, goal, task))
    assert groundings > 200  # 91 supports, 2 arms, 4 rotation indices, within reach
    assert progress.candidates_evaluated < groundings * 4 / 3
