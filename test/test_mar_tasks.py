"""The paper's MAR tasks planned through the core planner (no DDS): each succeeds, and its
plan has the paper's shape (walking steps that alternate the arms, the latch commands of a
pick and place, no closed chain moved). The tasks and the checks are test/mar_plans.py's.

The suite plans the tasks that guard each shape: L6 (the paper's one-step graph), L7 (one
step) and L9 (two steps, the arms alternating), M6..M10 (each arm and the torso, from either
foot, a place of any rotation), and LM7 (a two-step relocation, then the torso's pick and
place). The other walks and loco-manipulations (L8, L10, LM6, LM8..LM10) take minutes
together and check the same shapes: bench/mar_task_shapes.py plans and checks all fifteen.
Tests that take more than about 10 s are marked ``slow``.
"""

from __future__ import annotations

import functools

import pytest
from mar_plans import SCENE, check_loco_manipulation, check_locomotion, check_manipulation, plan_task

from locoman_planner.model.scene import load_scene


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def planned(scene):
    """Each task file planned once for the module: name -> (goal, result)."""
    return functools.cache(lambda name: plan_task(scene, name))


# --- locomotion -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["L6", "L7", pytest.param("L9", marks=pytest.mark.slow)])
def test_mar_locomotion_task_walks_to_its_target(scene, planned, name):
    check_locomotion(scene, name, *planned(name))


def test_l6_is_the_papers_single_step_graph(planned):
    """The paper's L6 graph has 2 nodes: the first candidate step is the target."""
    _, result = planned("L6")
    assert result.graph_nodes == 2


# --- manipulation: M6..M10 ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["M6", "M7", "M8", "M9",
                                  pytest.param("M10", marks=pytest.mark.slow)])
def test_mar_manipulation_task_moves_the_tile_without_walking(scene, planned, name):
    check_manipulation(scene, name, *planned(name))


def test_torso_manipulation_plans_use_the_torso_and_keep_both_arms_off_the_tile(planned):
    """M7 and M9 manipulate with torso_ee; neither arm touches the tile."""
    for name in ("M7", "M9"):
        _, result = planned(name)
        touching = {e.interface_a for e in result.plan.latches
                    if e.interface_b.startswith("tile_19/grasp")}
        assert touching == {"torso_ee"}


# --- loco-manipulation ----------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", ["LM7"])
def test_mar_loco_manipulation_task_relocates_then_moves_the_tile(scene, planned, name):
    check_loco_manipulation(scene, name, *planned(name))
