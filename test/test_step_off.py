"""The paper's tasks from a start on the torso, as a dual-arm task leaves the MAR (issue 14):
an arm steps off onto a support first, the torso is released, and the task goes on from
there; the strict validator passes the whole plan."""

import numpy as np
import pytest
from ros_harness import ROOT
from test_pick_relocate_place import torso_start
from validator_plans import as_input

from locoman_common.state import ContactState
from locoman_planner.contact.plan import LOCOMOTION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import (
    LOCO_MANIPULATION_TASK,
    LOCOMOTION_TASK,
    TaskGoal,
    TaskOptions,
    TaskPlanner,
)
from locoman_planner.model.scene import load_scene
from locoman_validator.simulate import ValidationOptions, Validator


@pytest.fixture(scope="module")
def assembly():
    return load_scene(ROOT / "config" / "scenes" / "mirror_telescope_assembly.yaml")


@pytest.mark.parametrize("goal", [
    {"task": LOCOMOTION_TASK, "target_support": "backplane/pm3p0"},
    {"task": LOCO_MANIPULATION_TASK, "object_id": "tile_18", "place_support": "backplane/pp4p0",
     "place_rotation_index": 1},
])
def test_an_arm_steps_off_the_torso_then_the_task_is_planned(assembly, goal):
    start = torso_start(assembly)
    outcome = TaskPlanner(assembly, TaskOptions()).plan(TaskGoal(start=start, seed=1, **goal),
                                                        Progress(120))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    assert plan.start.grounded_end_effector == "torso_ee"
    assert plan.notes["stepped_off"] == "torso_ee"
    first, second = plan.latches[0], plan.latches[1]
    # An arm latches onto a support, then the torso unlatches from its own.
    assert first.latch and first.interface_a in ("ee_l", "ee_r")
    assert first.interface_b in assembly.supports
    assert (second.interface_a, second.interface_b, second.latch) == \
        ("torso_ee", start.base_support, False)
    assert plan.steps[0].phase == LOCOMOTION and plan.steps[0].contact_index == 0
    assert plan.steps[0].grounded_end_effector == "torso_ee"
    assert all(s.grounded_end_effector != "torso_ee" for s in plan.steps
               if s.start_time >= second.time)
    assert plan.cost == pytest.approx(sum(s.cost for s in plan.steps), rel=1e-9)
    times = [s.start_time for s in plan.steps]
    assert times == sorted(times) and plan.steps[-1].end_time == pytest.approx(
        plan.trajectory.duration)
    if goal["task"] == LOCOMOTION_TASK:
        assert plan.end.base_support == goal["target_support"]
    else:
        assert plan.end.object_latches["tile_18"].support == goal["place_support"]
    report = Validator(assembly, ValidationOptions()).validate(as_input(assembly, plan))
    assert report.ok and report.value.valid, report.value.violations[:3]


@pytest.mark.slow
def test_a_dual_arm_task_from_an_arm_walks_and_steps_onto_the_torso(assembly):
    """DA1's goal from the scene's start (the MAR on ee_l, too far from the tiles for the
    torso to step there at once): a walk on the arms, the torso onto a support, then both
    tiles by both arms; validated."""
    import yaml

    goal = yaml.safe_load((ROOT / "config" / "tasks" / "DA1.yaml").read_text())
    goal.pop("start")
    planner = TaskPlanner(assembly, TaskOptions())
    outcome = planner.plan(TaskGoal(start=ContactState.initial(assembly), **goal), Progress(180))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    assert plan.notes["stepped_on"] == "torso_ee"
    onto = next(e for e in plan.latches if e.interface_a == "torso_ee" and e.latch)
    grasps = [e for e in plan.latches if e.latch and e.interface_b.endswith("/grasp")]
    assert len(grasps) == 2 and all(g.time > onto.time for g in grasps)
    # Before the torso latched, the robot walked on its arms; after, it stands on the torso.
    assert any(s.phase == LOCOMOTION and s.grounded_end_effector in ("ee_l", "ee_r")
               and s.end_time <= onto.time for s in plan.steps)
    assert all(s.grounded_end_effector == "torso_ee" for s in plan.steps
               if s.start_time >= grasps[0].time)
    for tile, place in (("tile_17", goal["place_support"]),
                        ("tile_19", goal["second_place_support"])):
        assert plan.end.object_latches[tile].support == place
    # The cost is eq. 2's: w_l c_l(b) with b the torso's support, sigma the centroid of both
    # tiles and both places; plus w_m c_m (both weights 1).
    start = ContactState.initial(assembly)
    points = [assembly.object_pose(t, start.object_latches[t]).translation
              for t in ("tile_17", "tile_19")]
    points += [assembly.supports[goal[k]].pose.translation
               for k in ("place_support", "second_place_support")]
    b_start = assembly.supports[start.base_support].pose.translation
    b = assembly.supports[onto.interface_b].pose.translation
    c_l = np.linalg.norm(b - b_start) / np.linalg.norm(np.mean(points, axis=0) - b_start)
    assert plan.cost == pytest.approx(c_l + plan.notes["manipulation_cost"], rel=1e-9)
    assert plan.cost == pytest.approx(sum(s.cost for s in plan.steps), rel=1e-9)
    report = Validator(assembly, ValidationOptions()).validate(as_input(assembly, plan))
    assert report.ok and report.value.valid, report.value.violations[:3]


@pytest.mark.slow
def test_the_torso_steps_on_from_the_next_base_when_the_nearest_fails(assembly, monkeypatch):
    """DA1's goal from the scene's start, with the torso's step refused from the first base
    the walk reaches (as if no IK solution put it on its support from there): the search
    walks to the next base instead of giving up on the torso's best support."""
    import yaml

    from locoman_common.errors import ErrorCode, Outcome
    from locoman_planner.contact import torso_support

    refused: list[tuple[str, str]] = []  # (base, torso's support) of the refused steps
    stepped: list[tuple[str, str]] = []  # those of the steps made
    step = torso_support.step_to

    def refuse_first_base(services, goal, state, moving, support, tag, progress, r=0):
        if tag == "step on" and (not refused or refused[0][0] == state.base_support):
            refused.append((state.base_support, support))
            return Outcome.failure(ErrorCode.NO_IK_SOLUTION, "refused by the test")
        outcome = step(services, goal, state, moving, support, tag, progress, r)
        if tag == "step on" and outcome.ok:
            stepped.append((state.base_support, support))
        return outcome

    monkeypatch.setattr(torso_support, "step_to", refuse_first_base)
    goal = yaml.safe_load((ROOT / "config" / "tasks" / "DA1.yaml").read_text())
    goal.pop("start")
    outcome = TaskPlanner(assembly, TaskOptions()).plan(
        TaskGoal(start=ContactState.initial(assembly), **goal), Progress(300))
    assert outcome.ok, outcome.message
    assert refused, "the test's refusal was never asked"
    # The next step tried is onto the support it was refused, from another base.
    (base, support), = refused
    assert stepped and stepped[0][1] == support and stepped[0][0] != base
    assert outcome.value.plan.notes["stepped_on"] == "torso_ee"
