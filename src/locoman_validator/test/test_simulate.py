"""The simulation on plans written by hand: what a still robot carries, and each rule a plan
can break, found at its time and on its subject."""

import copy

import numpy as np
import pytest
from validator_hand_plans import MAR_SCENE, command, standing, swing

import locoman_validator.simulation as simulation
import locoman_validator.stepping as stepping
from locoman_common.state import ContactState, Grasp
from locoman_planner.model.scene import load_scene
from locoman_validator.checks import (
    ACCELERATION_LIMIT,
    GROUNDING_LOST,
    LATCH_STATE,
    NOT_AT_REST,
    OBJECT_UNSUPPORTED,
    POSITION_LIMIT,
    SELF_COLLISION,
    START_MISMATCH,
    TORQUE_LIMIT,
    TRACKING_ERROR,
    WRENCH_LIMIT,
)
from locoman_validator.simulate import ValidationOptions, Validator

G = 9.81
WM_MASS = 14.0  # kg, the published target the URDF sums to


def run(validator, plan, profiles=False):
    outcome = validator.validate(plan, profiles=profiles)
    assert outcome.ok, outcome.message
    return outcome.value


def found(report, code):
    return [v for v in report.violations if v.code == code]


def test_standing_still_is_valid_and_its_si_carries_the_robots_weight(scene, validator):
    report = run(validator, standing(scene), profiles=True)
    assert report.valid, report.violations
    assert 0 < report.max_torque_ratio < 1 and report.min_clearance > 0
    samples = [(s, w) for _, s, w in report.wrenches]
    assert {s for s, _ in samples} == {scene.initial.grounded_end_effector}
    # A weight balance: the structure holds the robot up with its weight, whatever the pose.
    for _, w in samples:
        assert np.linalg.norm(w[:3]) == pytest.approx(WM_MASS * G, rel=1e-9)


def test_the_mar_stands_on_its_torso_si_with_its_weight():
    scene = load_scene(MAR_SCENE)
    report = run(Validator(scene, ValidationOptions()), standing(scene), profiles=True)
    assert report.valid, report.violations[:3]
    weight = 50.0 * np.linalg.norm(scene.gravity)  # 50 kg in the scene's gravity
    assert {s for _, s, _ in report.wrenches} == {scene.initial.grounded_end_effector}
    assert np.linalg.norm(report.wrenches[0][2][:3]) == pytest.approx(weight, rel=1e-9)


def test_a_held_module_hangs_its_weight_on_the_grasp_si(scene, validator):
    start = ContactState.initial(scene)
    module = next(iter(scene.objects.values()))
    holder = next(ee for ee in scene.robot.end_effectors if ee != start.grounded_end_effector)
    start.grasp = Grasp(module.id, holder, next(iter(module.interfaces)), 1)
    del start.object_latches[module.id]
    report = run(validator, standing(scene, seconds=0.3, start=start), profiles=True)
    grasp = [w for _, s, w in report.wrenches if s == f"{holder}|{start.grasp.interface}"]
    anchor = [w for _, s, w in report.wrenches if s == start.grounded_end_effector]
    assert grasp and anchor
    assert np.linalg.norm(grasp[-1][:3]) == pytest.approx(module.mass * G, rel=1e-9)
    assert np.linalg.norm(anchor[-1][:3]) == pytest.approx((WM_MASS + module.mass) * G, rel=1e-9)


def test_a_heavier_plant_carries_more_and_the_figures_say_so(scene, validator):
    nominal = run(validator, standing(scene), profiles=True)
    heavier = Validator(scene, ValidationOptions(model_uncertainty=0.1))
    report = run(heavier, standing(scene, seconds=2.0), profiles=True)
    assert report.tolerances["model_uncertainty"] == 0.1
    # Once the controller has settled, the SI holds the plant's own weight, 10 % more.
    assert np.linalg.norm(report.wrenches[-1][2][:3]) == pytest.approx(1.1 * WM_MASS * G,
                                                                         rel=1e-6)
    assert report.max_torque_ratio > nominal.max_torque_ratio


def test_a_joint_held_past_its_range_is_a_position_limit(scene, validator):
    q = scene.initial.q.copy()
    j = scene.robot.joint_index("wm_j4")
    q[j] = scene.robot.upper[j] + 0.1
    report = run(validator, standing(scene, q))
    violation = found(report, POSITION_LIMIT)[0]
    assert violation.subject == "wm_j4" and violation.time == 0.0
    assert violation.value == pytest.approx(q[j], abs=1e-6)


@pytest.mark.parametrize("times", [3.0, 10.0])
def test_accelerations_past_the_limit_are_caught(scene, validator, times):
    limit = scene.robot.acceleration_limit[scene.robot.joint_index("wm_j7")]
    plan = swing(scene, "wm_j7", times * limit, seconds=0.2)
    violation = next(v for v in found(run(validator, plan), ACCELERATION_LIMIT)
                     if v.subject == "wm_j7")
    assert violation.time == 0.0 and abs(violation.value) == pytest.approx(times * limit)
    assert violation.limit == limit


def test_a_limit_has_no_slack_unless_a_tolerance_is_named(scene, validator):
    limit = scene.robot.acceleration_limit[scene.robot.joint_index("wm_j7")]
    over = swing(scene, "wm_j7", limit * (1 + 1e-4), seconds=1.0)
    assert [v.subject for v in found(run(validator, over), ACCELERATION_LIMIT)] == ["wm_j7"]
    assert run(validator, swing(scene, "wm_j7", limit * 0.99, seconds=1.0)).valid
    tolerant = Validator(scene, ValidationOptions(acceleration_tolerance=1e-3))
    report = run(tolerant, over)
    assert report.valid and report.tolerances["acceleration_tolerance"] == 1e-3


def test_unlatching_the_only_grounded_end_effector_loses_the_grounding(scene, validator):
    start = scene.initial
    plan = standing(scene, latches=[command(0.5, start.grounded_end_effector, start.base_support,
                                            start.base_rotation_index, False)])
    report = run(validator, plan, profiles=True)
    violation = found(report, GROUNDING_LOST)[0]
    assert violation.time == 0.5 and violation.subject == start.grounded_end_effector
    # Nothing holds it any more: no SI carries a load after the unlatch.
    assert not [t for t, _, _ in report.wrenches if t > 0.5]


def test_latches_that_do_not_match_the_latch_state(scene, validator):
    start = scene.initial
    other = next(ee for ee in scene.robot.end_effectors if ee != start.grounded_end_effector)
    free = next(s for s in scene.supports if not scene.occupant(s))
    plan = standing(scene, latches=[command(0.3, other, free, 1, False),
                                    command(0.6, start.grounded_end_effector, free, 1, True)])
    violations = found(run(validator, plan), LATCH_STATE)
    assert [(v.time, v.subject) for v in violations] == [
        (0.3, f"{other}|{free}"), (0.6, f"{start.grounded_end_effector}|{free}")]
    assert "is not latched" in violations[0].message and "already" in violations[1].message


def test_a_module_let_go_of_without_a_grasp_is_unsupported(scene, validator):
    module, latch = next(iter(scene.object_latches.items()))
    plan = standing(scene, latches=[command(0.4, latch.interface, latch.support,
                                            latch.rotation_index, False)])
    violation = found(run(validator, plan), OBJECT_UNSUPPORTED)[0]
    assert violation.time == 0.4 and violation.subject == module


def test_a_latch_command_while_the_robot_moves(scene, validator):
    _, latch = next(iter(scene.object_latches.items()))
    plan = swing(scene, "wm_j7", 0.2, seconds=1.0)
    plan.latches = [command(0.3, latch.interface, latch.support, latch.rotation_index, False)]
    violation = found(run(validator, plan), NOT_AT_REST)[0]
    assert violation.time == 0.3 and violation.value == pytest.approx(0.06, rel=1e-3)


def test_a_first_point_away_from_the_start_state(scene, validator):
    plan = standing(scene)
    plan.q = plan.q.copy()
    plan.q[:, 6] += 0.01
    violation = found(run(validator, plan), START_MISMATCH)[0]
    assert violation.subject == scene.robot.joint_names[6] and violation.time == 0.0


def test_a_drive_too_weak_to_hold_the_arm_lets_it_sag(scene, validator):
    # Gravity scaled so that the most loaded drive would need 1/0.997 of its limit to hold
    # the start pose: the copy of a still rest would hide it; the simulation must not.
    ratio = run(validator, standing(scene)).max_torque_ratio
    heavy = copy.copy(scene)
    heavy.gravity = scene.gravity / (0.997 * ratio)
    report = run(Validator(heavy, ValidationOptions()), standing(heavy, seconds=3.0))
    assert found(report, TORQUE_LIMIT) and found(report, TRACKING_ERROR)


def test_a_copied_rest_is_the_rest_simulated(scene, validator, monkeypatch):
    plan = swing(scene, "wm_j2", 0.3, seconds=1.0)
    still = standing(scene, plan.q[-1], seconds=2.0)
    plan.t = np.concatenate([plan.t, still.t[1:] + plan.t[-1]])
    plan.q, plan.v, plan.a = (np.concatenate([x, y[1:]]) for x, y in
                              ((plan.q, still.q), (plan.v, still.v), (plan.a, still.a)))
    copied = run(validator, plan, profiles=True)
    monkeypatch.setattr(stepping, "STILL_VELOCITY", -1.0)  # never a fixed point: integrate
    integrated = run(validator, plan, profiles=True)
    assert copied.max_torque_ratio == pytest.approx(integrated.max_torque_ratio, rel=1e-9)
    assert copied.max_wrench_ratio == pytest.approx(integrated.max_wrench_ratio, rel=1e-9)
    assert np.allclose(copied.positions, integrated.positions, atol=1e-9)


@pytest.mark.parametrize("grounded", ["ee_a", "ee_b"])
def test_the_held_model_and_the_free_floating_plant_agree(scene, validator, grounded):
    start = ContactState.initial(scene)
    start.grounded_end_effector = grounded  # the same pose, standing on the other end
    plan = swing(scene, "wm_j2", 0.3, seconds=1.0)
    plan.start = start
    held = run(validator, plan, profiles=True)
    # Any difference between the plant and the controller's model puts the simulation on
    # the free-floating plant under constraint dynamics.
    free = run(Validator(scene, ValidationOptions(model_uncertainty=1e-12)), plan, profiles=True)
    assert free.max_torque_ratio == pytest.approx(held.max_torque_ratio, rel=1e-6)
    assert free.max_wrench_ratio == pytest.approx(held.max_wrench_ratio, rel=1e-6)
    assert np.allclose(free.positions, held.positions, atol=1e-7)


def test_a_start_with_a_module_elsewhere_than_the_world_it_is_checked_in(scene, validator):
    start = ContactState.initial(scene)
    module, latch = next(iter(scene.object_latches.items()))
    free = next(s for s in scene.supports if not scene.occupant(s))
    start.object_latches[module] = type(latch)(latch.interface, free, latch.rotation_index)
    plan = standing(scene, start=start)
    plan.world = dict(scene.object_latches)  # checked in the scene file's placement
    violation = next(v for v in found(run(validator, plan), START_MISMATCH)
                     if v.subject == module)
    assert free in violation.message and latch.support in violation.message
    # With no world to compare with, the plan is checked in the world it records.
    plan.world = None
    assert not found(run(validator, plan), START_MISMATCH)
    # And in that moved world as the reference, it starts where it should.
    plan.world = dict(start.object_latches)
    assert not found(run(validator, plan), START_MISMATCH)


def test_a_wrist_folded_onto_its_own_link_is_a_self_collision(scene, validator):
    q = scene.initial.q.copy()
    q[scene.robot.joint_index("wm_j6")] = 2.5  # ee_b folded back onto wm_l5
    subjects = {v.subject for v in found(run(validator, standing(scene, q)), SELF_COLLISION)}
    assert "wm_l5|ee_b" in subjects


def test_twice_the_gravity_overloads_the_grounded_si(scene):
    # The robot's weight along the SI's axis: 14 kg x 9.81 m/s^2 = 137 N, 274 N in 2 g,
    # past HOTDOCK's 250 N axial limit.
    heavy = copy.copy(scene)
    heavy.gravity = scene.gravity * 2
    report = run(Validator(heavy, ValidationOptions()), standing(heavy))
    violation = next(v for v in found(report, WRENCH_LIMIT)
                     if v.subject == f"{scene.initial.grounded_end_effector} (axial)")
    assert violation.time == 0.0 and violation.limit == 250.0
    assert violation.value <= 2 * WM_MASS * G + 1e-9 and violation.value > 250.0


def test_a_stop_asked_for_mid_segment_ends_the_simulation_canceled(scene, validator,
                                                                   monkeypatch):
    # Chunks of 100 steps: a 1 s segment is 10 chunks; the stop comes after the first.
    monkeypatch.setattr(simulation, "CHUNK", 100)
    calls = []

    def should_stop() -> bool:
        calls.append(1)
        return len(calls) > 1

    outcome = validator.validate(standing(scene, seconds=1.0), should_stop=should_stop)
    assert outcome.code == simulation.ErrorCode.CANCELED, outcome.message
    # Asked before the segment, at its second chunk (which ends it), and once after it: the
    # other eight chunks are not simulated.
    assert len(calls) == 3
