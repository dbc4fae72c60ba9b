"""DUAL_ARM_MANIPULATION (issue 14): the MAR grounded on its torso moves two tiles with its
two arms in one plan; the plan validates, corrupted copies do not; bad goals are refused
with clear codes; two held objects load the dynamics and the collision model.

Scene: config/scenes/mirror_telescope_assembly.yaml. Its slots' neighbours (0.6 m) are too
close for the torso (a 1.0 m tile placed there covers it), but the support
backplane/pp3p0 (1.2 m from both slots pp4m2 and pp2p2) lets ee_r reach tile_17 and its
slot and ee_l reach tile_19 and its slot with the torso joint fixed, so the scene file is
used as it is.
"""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from project_paths import ROOT

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame
from locoman_common.state import ContactState, Grasp
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.collision import CollisionModel
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.scene import load_scene
from locoman_validator.checks import LATCH_MISMATCH, OBJECT_UNSUPPORTED
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, Validator

SCENE = ROOT / "config" / "scenes" / "mirror_telescope_assembly.yaml"
TORSO_SUPPORT = "backplane/pp3p0"
MOVES = dict(object_id="tile_17", place_support="backplane/pp4m2", place_rotation_index=1,
             second_object_id="tile_19", second_place_support="backplane/pp2p2",
             second_place_rotation_index=1)


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def planner(scene):
    return TaskPlanner(scene, TaskOptions())


def torso_start(scene, support=TORSO_SUPPORT) -> ContactState:
    return ContactState("torso_ee", support, 1, scene.robot.home.copy(), None,
                        dict(scene.object_latches))


def dual_goal(scene, **fields) -> TaskGoal:
    values = dict(MOVES, seed=1)
    values.update(fields)
    start = values.pop("start", None) or torso_start(scene)
    return TaskGoal(5, start, **values)


@pytest.fixture(scope="module")
def planned(scene, planner):
    outcome = planner.plan(dual_goal(scene), Progress(120.0))
    assert outcome.ok, outcome.message
    return outcome.value.plan


@pytest.fixture(scope="module")
def validator(scene):
    return Validator(scene, ValidationOptions())


def as_input(scene, plan, latches=None) -> PlanInput:
    t = plan.trajectory
    commands = latches if latches is not None else [
        LatchCommand(e.time, e.interface_a, e.interface_b, e.rotation_index, e.latch)
        for e in plan.latches]
    return PlanInput(list(scene.robot.joint_names), t.t.copy(), t.q.copy(), t.v.copy(),
                     t.a.copy(), commands, plan.start, plan.robot, plan.scene)


# --- the plan --------------------------------------------------------------------------

@pytest.mark.slow
def test_two_tiles_placed_by_the_two_arms_in_one_plan(scene, planned):
    plan = planned
    assert plan.start.grounded_end_effector == plan.end.grounded_end_effector == "torso_ee"
    assert plan.end.base_support == TORSO_SUPPORT and plan.end.grasps() == ()
    assert plan.end.object_latches["tile_17"].support == "backplane/pp4m2"
    assert plan.end.object_latches["tile_19"].support == "backplane/pp2p2"
    motions = [s for s in plan.steps if s.state is not None]
    assert motions and all(set(s.movers()) == {"ee_l", "ee_r"} for s in motions)
    # The carry holds both tiles: both payloads in its contact state.
    carry = [s for s in motions if len(s.state.grasps()) == 2]
    assert carry and {g.object_id for g in carry[0].state.grasps()} == {"tile_17", "tile_19"}
    # Every arm latches its tile, every tile leaves its parking support and latches on its slot.
    events = {(e.interface_a, e.interface_b, e.latch) for e in plan.latches}
    for arm, tile in zip(plan.notes["arms"], plan.notes["objects"]):
        grasp = f"{tile}/grasp"
        assert (arm, grasp, True) in events and (arm, grasp, False) in events
        assert (f"{tile}/mount", scene.object_latches[tile].support, False) in events
    assert plan.notes["objects"] == ["tile_17", "tile_19"]
    assert sorted(plan.notes["arms"]) == ["ee_l", "ee_r"]
    assert plan.cost == pytest.approx(sum(s.cost for s in plan.steps))
    assert 0 < plan.max_torque_ratio <= 1.0 and plan.max_wrench_ratio <= 1.0
    assert plan.cost == pytest.approx(plan.notes["manipulation_cost"])  # w_manipulation 1


@pytest.mark.slow
def test_the_dual_arm_plan_validates_with_both_payloads(scene, planned, validator):
    report = validator.validate(as_input(scene, planned))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]
    # The validator's own plant carries both tiles: its largest torque and SI load agree
    # with the planner's model (a missing 12 kg tile would change both).
    assert report.value.max_torque_ratio == pytest.approx(planned.max_torque_ratio, rel=0.05)
    assert report.value.max_wrench_ratio == pytest.approx(planned.max_wrench_ratio, rel=0.05)


@pytest.mark.slow
def test_a_grasp_latch_removed_is_refused(scene, planned, validator):
    arm, tile = planned.notes["arms"][1], planned.notes["objects"][1]
    latches = [LatchCommand(e.time, e.interface_a, e.interface_b, e.rotation_index, e.latch)
               for e in planned.latches
               if not (e.interface_a == arm and e.interface_b == f"{tile}/grasp" and e.latch)]
    report = validator.validate(as_input(scene, planned, latches))
    assert report.ok
    found = {(v.code, v.subject) for v in report.value.violations}
    assert (OBJECT_UNSUPPORTED, tile) in found


@pytest.mark.slow
def test_a_place_latch_moved_earlier_is_refused(scene, planned, validator):
    tile, place = planned.notes["objects"][0], planned.notes["place_supports"][0]
    # Moved to the rest where the tiles leave their parking supports, before the carry.
    early = next(e.time for e in planned.latches if e.interface_a == f"{tile}/mount"
                 and not e.latch)
    latches = [LatchCommand(early if e.interface_b == place and e.latch else e.time,
                            e.interface_a, e.interface_b, e.rotation_index, e.latch)
               for e in planned.latches]
    report = validator.validate(as_input(scene, planned, latches))
    assert report.ok
    codes = {v.code for v in report.value.violations}
    assert LATCH_MISMATCH in codes


@pytest.mark.slow
def test_the_same_seed_gives_the_same_plan(scene, planner, planned):
    again = TaskPlanner(scene, TaskOptions()).plan(dual_goal(scene), Progress(120.0))
    assert again.ok, again.message
    plan = again.value.plan
    assert np.array_equal(plan.trajectory.q, planned.trajectory.q)
    assert [(e.time, e.interface_a, e.interface_b) for e in plan.latches] == \
        [(e.time, e.interface_a, e.interface_b) for e in planned.latches]


# --- goals refused ---------------------------------------------------------------------

@pytest.mark.parametrize("fields, code, words", [
    ({"second_object_id": "tile_17"}, ErrorCode.INVALID_GOAL, "two different objects"),
    ({"second_place_support": "backplane/pp4m2"}, ErrorCode.INVALID_GOAL, "its own place"),
    ({"second_object_id": "tile_99"}, ErrorCode.UNKNOWN_OBJECT, "tile_99"),
    ({"place_support": "backplane/nowhere"}, ErrorCode.UNKNOWN_SUPPORT, "nowhere"),
    ({"second_place_support": "backplane/pp0p0"}, ErrorCode.TARGET_OCCUPIED, "tile_10/mount"),
    ({"grasp_interface": "tile_17/mount"}, ErrorCode.INVALID_GOAL, "grasp another SI"),
    ({"second_grasp_interface": "tile_19/handle"}, ErrorCode.UNKNOWN_INTERFACE, "handle"),
    ({"second_object_id": "", "second_place_support": ""}, ErrorCode.INVALID_GOAL,
     "second_object_id"),
    ({"end_effector": "torso_ee"}, ErrorCode.INVALID_GOAL, "must name an arm"),
], ids=["same_object", "same_place", "unknown_object", "unknown_support", "occupied_place",
        "grasp_on_mount", "unknown_interface", "no_second", "torso_as_arm"])
def test_bad_goals_are_refused(scene, planner, fields, code, words):
    outcome = planner.plan(dual_goal(scene, **fields), Progress(30.0))
    assert outcome.code == code, outcome.message
    assert words in outcome.message


def test_an_unreachable_place_fails_with_an_actionable_sentence(scene, planner):
    # backplane/pp3p1 is free and tile_19 fits there, but it is 0.6 m from the torso's
    # support: the 1.0 m tile placed there would cover the torso, so no posture of the arm
    # that reaches tile_19 (ee_l) puts it there collision-free; ee_r does not reach tile_19.
    outcome = planner.plan(dual_goal(scene, second_place_support="backplane/pp3p1"),
                           Progress(60.0))
    assert outcome.code == ErrorCode.NO_IK_SOLUTION, outcome.message
    assert "ee_l cannot put tile_19 on backplane/pp3p1" in outcome.message
    assert "Ground the torso" in outcome.message


# --- two held objects in the model ---------------------------------------------------

def _two_grasps(scene) -> tuple[ContactState, tuple[Grasp, Grasp]]:
    grasps = (Grasp("tile_17", "ee_r", "tile_17/grasp", 1),
              Grasp("tile_19", "ee_l", "tile_19/grasp", 1))
    return torso_start(scene).holding(grasps), grasps


def test_a_state_lists_and_latches_both_grasps(scene):
    state, grasps = _two_grasps(scene)
    assert state.grasps() == grasps and state.grasp == grasps[0]
    assert "tile_17" not in state.object_poses(scene) and "tile_19" not in state.object_poses(scene)
    pairs = state.latched_pairs()
    for g in grasps:
        assert (g.end_effector, g.interface, 1) in pairs or (g.interface, g.end_effector, 1) in pairs
    assert not any("tile_17/mount" in p or "tile_19/mount" in p for p in pairs)
    with pytest.raises(ValueError):
        dataclasses.replace(state, further_grasps=(Grasp("tile_18", "ee_r", "tile_18/grasp", 1),))


def _dynamics(scene, grasps):
    rooted = scene.robot.rooted("torso_ee")
    base = mating_frame(scene.supports[TORSO_SUPPORT].pose, 1)
    return rooted, GroundedDynamics(rooted, scene, base, grasps)


def test_both_payloads_load_the_torso_si(scene):
    """Static, base horizontal: the torso SI's axial load grows by the two tiles' weight
    (m g each), its bending moment by each tile's lever arm about the SI times its weight,
    and each grasp carries its own tile's weight."""
    _, grasps = _two_grasps(scene)
    rooted, bare = _dynamics(scene, ())
    _, both = _dynamics(scene, grasps)
    q = rooted.to_model(scene.robot.home)
    bare.torques(q)
    without = bare.si_wrench()
    both.torques(q)
    with_two = both.si_wrench()
    g = np.linalg.norm(scene.gravity)
    masses = [scene.objects[k.object_id].mass for k in grasps]
    assert abs(with_two.linear[2] - without.linear[2]) == pytest.approx(sum(masses) * g, rel=1e-9)
    # The lever arms: each tile's centre in the SI frame, from forward kinematics.
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, q)
    gravity_si = both.model.gravity.linear
    moment = np.zeros(3)
    for grasp, mass in zip(grasps, masses):
        link = scene.robot.end_effectors[grasp.end_effector].interface_link
        centre = (data.oMf[rooted.frame_id(link)] * grasp.object_in_ee_si(scene)).translation
        moment += np.cross(centre, -mass * gravity_si)  # the support holds the weight up
    assert with_two.angular - without.angular == pytest.approx(moment, abs=1e-9)
    for wrench, mass in zip(both.grasp_wrenches(), masses):
        assert np.linalg.norm(wrench.linear) == pytest.approx(mass * g, rel=1e-9)
    # Each grasp is checked against its own SI's limits: the larger ratio of the two.
    ratios = [limits.ratio(w) for limits, w in zip(both.all_grasp_limits, both.grasp_wrenches())]
    assert both.grasp_wrench_ratio() == pytest.approx(max(ratios))
    # One grasp as a tuple is the one-object model of before.
    _, one = _dynamics(scene, grasps[0])
    _, one_tuple = _dynamics(scene, grasps[:1])
    assert np.allclose(one.torques(q), one_tuple.torques(q))


def test_both_held_objects_are_in_the_collision_model(scene):
    state, grasps = _two_grasps(scene)
    rooted = scene.robot.rooted("torso_ee")
    context = CollisionModel(rooted, scene).context(state.base_pose(scene),
                                                    state.object_poses(scene), state.grasps())
    held = [k for k, kind in enumerate(context.kinds) if kind == "held"]
    assert len(held) == 2
    pairs = {tuple(sorted(p)) for p in context.pairs}
    assert tuple(sorted(held)) in pairs  # the two held tiles against each other
    for index, grasp in zip(held, sorted(grasps, key=lambda g: list(scene.objects).index(g.object_id))):
        holder = scene.robot.end_effectors[grasp.end_effector].link
        other = next(e.link for e in scene.robot.end_effectors.values()
                     if e.id not in (grasp.end_effector, "torso_ee"))
        robot = {name.split("#")[0]: k for k, name in enumerate(context.names)
                 if context.kinds[k] == "robot"}
        assert tuple(sorted((robot[other], index))) in pairs  # the other arm's hand is checked
        assert tuple(sorted((robot[holder], index))) not in pairs  # its own hand touches it


@pytest.mark.slow
def test_the_validator_refuses_one_tile_in_two_hands(scene, planned, validator):
    """A corrupted copy: the second arm latches onto the first arm's tile (its mount, free
    once off its support) instead of onto its own: LATCH_STATE, one object in two hands."""
    from locoman_validator.checks import LATCH_STATE
    (_, second), (tile, other) = planned.notes["arms"], planned.notes["objects"]
    off = next(e.time for e in planned.latches if e.interface_a == f"{tile}/mount" and not e.latch)
    # The second arm's own grasp latch (and its unlatch) replaced by a latch on the tile.
    latches = [LatchCommand(e.time, e.interface_a, e.interface_b, e.rotation_index, e.latch)
               for e in planned.latches
               if not (e.interface_a == second and e.interface_b == f"{other}/grasp")]
    latches.append(LatchCommand(off + 0.5, second, f"{tile}/mount", 1, True))
    report = validator.validate(as_input(scene, planned, latches))
    assert report.ok
    assert any(v.code == LATCH_STATE and v.subject == tile for v in report.value.violations)
