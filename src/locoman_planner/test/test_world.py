"""The world state that executed plans move: after a plan it is the plan's own end state,
mid-plan it is what the latch commands done so far make it, and a start that differs from
it is named."""

import dataclasses

import numpy as np
import pytest

from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.execution.world import WorldState


def _plan(scene, goal):
    result = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    return result.value.plan


@pytest.fixture(scope="module")
def pick_place(wm_scene):
    """From servicer/s3, module_2 onto client/c2 (the paper's D1)."""
    start = ContactState.initial(wm_scene)
    start.base_support = "servicer/s3"
    return _plan(wm_scene, TaskGoal(2, start, object_id="module_2", place_support="client/c2",
                                    place_rotation_index=1, seed=1))


def _run(world, scene, plan, time=None):
    """The world after ``plan``, or stopped at ``time``."""
    steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
    t = plan.trajectory.t
    if time is None:
        return world.after(scene, plan.latches, steps, float(t[-1]), plan.end)
    k = int(np.searchsorted(t, time - 1e-9))
    return world.at(scene, plan.latches, steps, float(t[k]), plan.trajectory.q[k])


def test_after_a_plan_the_world_is_the_plans_end(wm_scene, pick_place):
    """The replay of the latch commands and the planner's own end state agree."""
    world = WorldState(pick_place.start, ())
    after = _run(world, wm_scene, pick_place)
    end = pick_place.end
    assert after.revision == 1
    assert after.contact.object_latches == end.object_latches
    assert after.contact.object_latches["module_2"].support == "client/c2"
    assert (after.contact.grounded_end_effector, after.contact.base_support) == \
        (end.grounded_end_effector, end.base_support)
    assert after.contact.grasp is None and np.array_equal(after.contact.q, end.q)
    assert after.difference(end) == ""


def test_a_walk_leaves_what_its_latch_commands_say(wm_scene, walk):
    """Latched pairs after the walk = the start's + every latch - every unlatch, by hand."""
    world = WorldState.initial(wm_scene)
    expected = set(world.latched)
    for event in walk.latches:
        pair = (event.interface_a, event.interface_b, event.rotation_index)
        if event.latch:
            expected.add(pair)
        else:
            expected.discard(pair)
    after = _run(world, wm_scene, walk)
    assert set(after.latched) == expected
    # Both feet stay latched; the one that latched last counts as grounded, as in plan.end.
    assert {("ee_a", "servicer/s1"), ("ee_b", "servicer/s3")} <= {p[:2] for p in after.latched}
    assert (after.contact.grounded_end_effector, after.contact.base_support) == \
        (walk.end.grounded_end_effector, walk.end.base_support) == ("ee_b", "servicer/s3")
    assert after.difference(walk.end) == ""


@pytest.mark.slow
def test_a_plan_from_the_world_after_a_walk_records_its_trailing_foot(wm_scene, walk):
    """The next plan starts with ee_a still latched on servicer/s1: its start's latched
    pairs are the world's, the trailing foot included, and it unlatches that foot before it
    moves it."""
    after = _run(WorldState.initial(wm_scene), wm_scene, walk)
    plan = _plan(wm_scene, TaskGoal(2, after.contact, object_id="module_2",
                                    place_support="client/c2", seed=1))
    assert plan.start_latched == after.latched
    assert ("ee_a", "servicer/s1") in {p[:2] for p in plan.start_latched}
    first = plan.latches[0]
    assert (first.interface_a, first.interface_b, first.latch) == ("ee_a", "servicer/s1", False)
    # A plan from the scene file's start knows only its grounded foot and the objects.
    assert walk.start_latched == WorldState.initial(wm_scene).latched


def test_stopped_while_carrying_the_module_is_holding_it(wm_scene, pick_place):
    released = next(e.time for e in pick_place.latches
                    if not e.latch and e.interface_a == "module_2/bottom")
    placed = next(e.time for e in pick_place.latches
                  if e.latch and e.interface_a == "module_2/bottom")
    mid = _run(WorldState(pick_place.start, ()), wm_scene, pick_place,
               time=(released + placed) / 2)
    assert mid.contact.grasp is not None and mid.contact.grasp.object_id == "module_2"
    assert "module_2" not in mid.contact.object_latches


def test_a_start_that_differs_is_named(wm_scene, pick_place):
    world = WorldState.initial(wm_scene)  # standing on servicer/s1
    assert "servicer/s3" in world.difference(pick_place.start)
    assert "servicer/s1" in world.difference(pick_place.start)
    moved = _run(WorldState(pick_place.start, ()), wm_scene, pick_place)
    assert "module_2" in moved.difference(pick_place.start)
    nudged = dataclasses.replace(pick_place.end, q=pick_place.end.q + np.eye(7)[3] * 0.01)
    sentence = moved.difference(nudged)
    assert "joint 3" in sentence and "0.01 rad apart" in sentence
    assert world.difference(ContactState.initial(wm_scene)) == ""


def test_a_start_that_takes_a_foot_as_latched_or_free_is_named(wm_scene, walk):
    after = _run(WorldState.initial(wm_scene), wm_scene, walk)
    trailing = next(p for p in after.latched if p[0] == "ee_a")
    free = tuple(p for p in after.latched if p != trailing)
    assert after.difference(walk.end, latched=after.latched) == ""
    assert "ee_a on servicer/s1 (r = 1) unlatched, but the robot has it latched" in \
        after.difference(walk.end, latched=free)
    fresh = WorldState.initial(wm_scene)
    assert "ee_b on servicer/s3" in fresh.difference(ContactState.initial(wm_scene),
                                                     latched=fresh.latched + (("ee_b", "servicer/s3", 1),))


# --- an operator's world state (execution.world_check) ------------------------------------

from locoman_common.errors import ErrorCode  # noqa: E402
from locoman_planner.execution.world_check import RobotFields, checked_world, same_world  # noqa: E402
from locoman_planner.motion.path_planner import PathOptions, PathPlanner  # noqa: E402


@pytest.fixture(scope="module")
def start_check(wm_scene):
    paths = PathPlanner(wm_scene, PathOptions())
    return lambda state: paths.check_state(state, "start")


def _fields(scene, world, **changes):
    """A world state's robot fields and latches as a message carries them."""
    c = world.contact
    g = c.grasp
    robot = RobotFields(c.grounded_end_effector, c.base_support, c.base_rotation_index,
                        list(scene.robot.joint_names), [float(x) for x in c.q],
                        g.object_id if g else "", g.end_effector if g else "",
                        g.interface if g else "", g.rotation_index if g else 0)
    return dataclasses.replace(robot, **changes), [tuple(p) for p in world.latched]


def test_the_world_as_it_is_is_accepted_unchanged(wm_scene, start_check):
    world = WorldState.initial(wm_scene)
    robot, latches = _fields(wm_scene, world)
    checked = checked_world(wm_scene, robot, latches[::-1], 7, start_check)
    assert checked.ok, checked.message
    assert checked.value.revision == 7 and same_world(checked.value, world)


def test_a_module_moved_by_hand_is_where_the_latches_say(wm_scene, start_check):
    world = WorldState.initial(wm_scene)
    robot, latches = _fields(wm_scene, world)
    latches = [p for p in latches if p[0] != "module_1/bottom"]
    latches.append(("client/c5", "module_1/top", 3))  # either order, the other SI
    checked = checked_world(wm_scene, robot, latches, 1, start_check)
    assert checked.ok, checked.message
    moved = checked.value.contact.object_latches["module_1"]
    assert (moved.interface, moved.support, moved.rotation_index) == \
        ("module_1/top", "client/c5", 3)
    assert not same_world(checked.value, world)
    assert "module_1" in world.difference(checked.value.contact)


def test_a_world_stopped_while_carrying_round_trips(wm_scene, pick_place, start_check):
    released = next(e.time for e in pick_place.latches
                    if not e.latch and e.interface_a == "module_2/bottom")
    placed = next(e.time for e in pick_place.latches
                  if e.latch and e.interface_a == "module_2/bottom")
    for time in ((released + placed) / 2, released - 1e-3):  # held; grasped, not released
        mid = _run(WorldState(pick_place.start, ()), wm_scene, pick_place, time=time)
        robot, latches = _fields(wm_scene, mid)
        checked = checked_world(wm_scene, robot, latches, mid.revision + 1, start_check)
        assert checked.ok, checked.message
        assert same_world(checked.value, mid)


def _without(latches, name):
    return [p for p in latches if name not in p[:2]]


@pytest.mark.parametrize("change, culprit", [
    (lambda r, pairs: (r, pairs + [("ee_b", "ee_a", 1)]), "ee_a"),
    (lambda r, pairs: (r, pairs + [("module_1/top", "nowhere/s9", 1)]), "nowhere/s9"),
    (lambda r, pairs: (r, pairs + [("module_1/top", "client/c1", 5)]), "rotation index 5"),
    (lambda r, pairs: (r, pairs + [("module_1/top", "servicer/s1", 1)]), "latched twice"),
    (lambda r, pairs: (r, pairs + [("module_1/top", "client/c1", 1)]), "one support"),
    (lambda r, pairs: (r, _without(pairs, "module_3/bottom")), "module_3"),
    (lambda r, pairs: (r, _without(pairs, "ee_a")), "servicer/s1"),
    (lambda r, pairs: (dataclasses.replace(r, base_rotation_index=0), pairs), "1..4"),
    (lambda r, pairs: (dataclasses.replace(r, grounded_end_effector="ee_z"), pairs), "ee_z"),
    (lambda r, pairs: (dataclasses.replace(r, joint_names=[]), pairs), "every joint"),
    (lambda r, pairs: (dataclasses.replace(r, positions=[p + 10.0 for p in r.positions]), pairs),
     "outside its limits"),
    (lambda r, pairs: (dataclasses.replace(r, held_object="module_4", holding_end_effector="ee_b",
                                       grasp_interface="module_4/top", tip_rotation_index=1),
                   pairs), "module_4"),
    (lambda r, pairs: (r, _without(pairs, "module_4/bottom") + [("ee_b", "module_4/top", 1)]),
     "held_object"),
    (lambda r, pairs: (r, _without(pairs, "module_1/bottom") + [("module_1/top", "client/c1", 3)]),
     "collision"),
], ids=["two end effectors", "unknown SI", "rotation index", "support twice", "two supports",
        "floating", "grounding not latched", "base rotation", "unknown end effector",
        "no joints", "joint limits", "grasp not latched", "latched grasp not said",
        "module in the robot's way"])
def test_an_impossible_world_is_refused_with_a_sentence(wm_scene, start_check, change, culprit):
    robot, latches = change(*_fields(wm_scene, WorldState.initial(wm_scene)))
    checked = checked_world(wm_scene, robot, latches, 1, start_check)
    assert not checked.ok and checked.code == ErrorCode.INVALID_GOAL
    assert culprit in checked.message, checked.message
