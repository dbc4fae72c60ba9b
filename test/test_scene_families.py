"""bench/scenes.py's scene families: each writes a scene that loads under the checked schema,
has the supports asked for, starts in a valid state, and (for a short beam) plans the walk
one step per support pitch."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from ros_harness import ROOT

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import (
    PICK_RELOCATE_PLACE_TASK,
    TaskGoal,
    TaskOptions,
    TaskPlanner,
)
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.path_planner import PathOptions, PathPlanner

sys.path.insert(0, str(ROOT / "bench"))
import scenes  # noqa: E402  (bench/scenes.py)

FAMILIES = {
    "beam": lambda: scenes.beam(8),
    "u_benches": lambda: scenes.u_benches(3),
    "wall_gap": lambda: scenes.wall_gap(2),
    "lattice_20": lambda: scenes.lattice(20),
    "lattice_50": lambda: scenes.lattice(50, seed=3),
    "lattice_100": lambda: scenes.lattice(100),
    "beam_mar": lambda: scenes.beam(5, pitch=1.2, robot="mar"),
    "carry_corner": lambda: scenes.carry_corner(4),
}


@pytest.mark.parametrize("family", FAMILIES)
def test_family_writes_a_scene_that_loads_and_starts_valid(tmp_path, family):
    generated = FAMILIES[family]()
    path = generated.write(tmp_path)
    assert path.parent == tmp_path and path.name == f"{generated.name}.yaml"
    scene = load_scene(path)
    for support in (generated.start, generated.target, generated.place):
        assert not support or support in scene.supports
    assert generated.start == scene.initial.base_support
    if generated.object_id:
        assert generated.object_id in scene.objects
    state = ContactState.initial(scene)
    checked = PathPlanner(scene, PathOptions()).check_state(state)
    assert checked.ok, checked.message


@pytest.mark.parametrize("n", [20, 50, 100])
def test_lattice_has_the_supports_asked_for(tmp_path, n):
    generated = scenes.lattice(n)
    scene = load_scene(generated.write(tmp_path))
    assert len(scene.supports) == n
    # The module's place is two pitches from it, along its row.
    module = scene.supports[scene.object_latches["module_1"].support].pose.translation
    place = scene.supports[generated.place].pose.translation
    assert np.isclose(np.linalg.norm(module - place), 2 * 0.6)


def test_beam_supports_are_one_pitch_apart(tmp_path):
    scene = load_scene(scenes.beam(6).write(tmp_path))
    xs = sorted(s.pose.translation[0] for s in scene.supports.values())
    assert np.allclose(np.diff(xs), 0.6)


def test_a_five_step_beam_walk_takes_one_step_per_support(tmp_path):
    generated = scenes.beam(6)
    scene = load_scene(generated.write(tmp_path))
    goal = TaskGoal(1, ContactState.initial(scene), target_support=generated.target, seed=1)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(120))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    assert plan.walking_steps() == 5 and plan.end.base_support == generated.target
    landed = [e.interface_b for e in plan.latches if e.latch]
    assert landed == [f"beam/s{k:03d}" for k in range(1, 6)]


def test_a_walk_across_a_gap_no_step_spans_fails_at_once_and_says_why(tmp_path):
    """Supports 5 m apart, beyond the WM's 2.3 m span: no chain of supports within a step's
    reach links the start to the target, so the search answers NO_CONTACT_SEQUENCE before
    planning a step, with the reach it used."""
    generated = scenes.beam(3, pitch=5.0)
    scene = load_scene(generated.write(tmp_path))
    goal = TaskGoal(1, ContactState.initial(scene), target_support=generated.target, seed=1)
    progress = Progress(120)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, progress)
    assert outcome.code == ErrorCode.NO_CONTACT_SEQUENCE
    assert "No chain of free supports" in outcome.message and "m standing on ee_a" in outcome.message
    assert progress.candidates_evaluated == 0 and progress.nodes_expanded == 0


def test_a_pick_relocate_place_turns_the_corner_of_an_l(tmp_path):
    """The module at one end of an L, its place at the other: no base reaches both, and the
    carry walk turns the corner; the plan ends with the module on its place."""
    generated = scenes.carry_corner(6)
    scene = load_scene(generated.write(tmp_path))
    goal = TaskGoal(PICK_RELOCATE_PLACE_TASK, ContactState.initial(scene),
                    object_id=generated.object_id, place_support=generated.place, seed=1)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(120))
    assert outcome.ok, f"{outcome.code.name}: {outcome.message}"
    plan = outcome.value.plan
    assert plan.end.object_latches[generated.object_id].support == generated.place
    assert plan.walking_steps() >= 2
    carried = [e for e in plan.latches if e.latch and e.interface_b in scene.supports
               and e.time > plan.latches[0].time]
    assert {e.interface_b.split("/")[0] for e in carried} == {"leg_a", "leg_b"}


@pytest.mark.slow
def test_a_loco_manipulation_on_a_lattice_of_50_supports(tmp_path):
    """Issue 10's scaling defect: on a cluttered lattice of 50 supports, relocating and then
    moving the module plans (it used to time out in the manipulation candidates)."""
    generated = scenes.lattice(50)
    scene = load_scene(generated.write(tmp_path))
    start = ContactState.initial(scene)
    goal = TaskGoal(3, start, object_id=generated.object_id, place_support=generated.place,
                    seed=1, max_planning_time=180.0)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(180.0))
    assert outcome.ok, f"{outcome.code.name}: {outcome.message}"
    plan = outcome.value.plan
    assert plan.walking_steps() >= 1  # the module is out of reach from the start
    assert plan.end.object_latches[generated.object_id].support == generated.place
    lift = [e for e in plan.latches if e.interface_a == f"{generated.object_id}/bottom"]
    assert [e.latch for e in lift] == [False, True] and lift[-1].interface_b == generated.place
