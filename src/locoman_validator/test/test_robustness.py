"""Issue 21, the validator's side of plans with margin: the controller's integral action
(a heavier plant does not sag), its bumpless transfer at a change of base (no transient
when the load moves from one foot to the other), and the measured robustness of a plan
(the largest model uncertainty it survives, and the limit that binds first)."""

import copy

import numpy as np
import pinocchio as pin
import pytest
from validator_hand_plans import command, standing

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame
from locoman_validator.checks import ACCELERATION_LIMIT, TORQUE_LIMIT, WRENCH_LIMIT
from locoman_validator.robustness import STEP, with_uncertainty
from locoman_validator.simulate import ValidationOptions, Validator

# D3's double support (seed 1, the core planner): ee_a on servicer/s1 (the scene's start
# support), ee_b latched-ready on servicer/s3 at rotation index 1, the robot at rest.
DOUBLE_SUPPORT = [-0.806913503084386, 1.217293811381173, 1.134809136264492,
                  2.4219876787689114, -0.4152041805903411, 1.2172938040207133,
                  2.334679129153197]


def run(validator, plan, profiles=False):
    outcome = validator.validate(plan, profiles=profiles)
    assert outcome.ok, outcome.message
    return outcome.value


def test_integral_action_takes_out_the_sag_of_a_heavier_plant(scene):
    u, options = 0.05, ValidationOptions()
    plan = standing(scene, seconds=1.0)
    # Hand estimate of the PD's steady-state sag: the plant needs (1 + u) g(q) and the
    # feed-forward gives g(q), so the PD makes up u g(q) = M(q) kp e: e = u M^-1 g / kp
    # (on the tree held at the grounded SI; gravity in that SI's frame).
    validator = Validator(scene, options)
    start = scene.initial
    tree = validator.nominal.rooted(start.grounded_end_effector)
    model = pin.Model(tree.model)
    world_si = mating_frame(scene.supports[start.base_support].pose, start.base_rotation_index)
    model.gravity = pin.Motion(world_si.rotation.T @ scene.gravity, np.zeros(3))
    data = model.createData()
    q = pin.neutral(model)
    q[7:] = start.q[tree.physical_of_model]
    gravity = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))[6:]
    inertia = pin.crba(model, data, q)[6:, 6:]
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    expected = (u * np.linalg.solve(inertia, gravity) / options.kp)[tree.model_of_physical]
    assert np.abs(expected).max() > 1e-4  # a sag worth measuring (rad)

    pd = run(Validator(scene, ValidationOptions(model_uncertainty=u, ki=0.0)), plan, True)
    sag = plan.q[0] - pd.positions[-1]
    # Linearised about the pose and rooted at the SI (the plant's SI holds by a rigid
    # constraint, not exactly): within 10 %.
    assert sag == pytest.approx(expected, rel=0.1, abs=2e-6)

    pid = run(Validator(scene, ValidationOptions(model_uncertainty=u)), plan, True)
    assert np.abs(plan.q[0] - pid.positions[-1]).max() < 1e-3 * np.abs(expected).max()


def double_support_plan(scene, seconds=3.0, latch=0.5, unlatch=2.5):
    """The robot at rest in D3's double support: ee_b latches to servicer/s3 at ``latch``,
    then ee_a lets go of servicer/s1 at ``unlatch`` (the controller's base moves)."""
    start = scene.initial
    return standing(scene, np.array(DOUBLE_SUPPORT), seconds=seconds, latches=[
        command(latch, "ee_b", "servicer/s3", 1, True),
        command(unlatch, start.grounded_end_effector, start.base_support,
                start.base_rotation_index, False)])


def test_a_base_switch_on_a_light_model_has_no_transient(scene):
    plan = double_support_plan(scene)
    nominal = run(Validator(scene, ValidationOptions()), plan)
    assert nominal.valid, nominal.violations[:3]
    light = run(Validator(scene, ValidationOptions(model_uncertainty=0.02)), plan)
    assert light.valid, light.violations[:3]
    # Standing still throughout: only the closed chain's one free motion stirs while the
    # feed-forward blends (about 0.09 of the limit).
    assert light.max_acceleration_ratio < 0.25
    # The old behaviour (transfer_time 0): an instant switch of the feed-forward (here at
    # the latch, where the new base is chosen) and no hand-over at the release. The switch
    # kicks the closed chain's free motion, and at the release the 2 % the released SI
    # carried falls on the joints at once (in D3 and D4: 3.7x on wm_j1, ee_a's joint).
    instant = run(Validator(scene, ValidationOptions(model_uncertainty=0.02,
                                                     transfer_time=0.0)), plan)
    jump = [v for v in instant.violations if v.code == ACCELERATION_LIMIT]
    assert jump and jump[0].time == pytest.approx(0.5, abs=2e-3)
    assert instant.max_acceleration_ratio > 2.0


def test_the_feed_forward_moves_the_load_to_the_new_foot_while_both_hold(scene):
    plan = double_support_plan(scene)
    report = run(Validator(scene, ValidationOptions()), plan, profiles=True)

    def load(interface, t):
        return next(np.linalg.norm(w[:3]) for s, i, w in report.wrenches
                    if i == interface and s >= t - 1e-9)

    weight = 14.0 * np.linalg.norm(scene.gravity)  # the WM's 14 kg
    # Just after ee_b latches, ee_a still carries the robot; once the 0.5 s transfer is
    # over, ee_b does, and ee_a lets go of nothing.
    assert load("ee_a", 0.5) == pytest.approx(weight, rel=1e-3)
    assert load("ee_b", 0.5) < 1e-3 * weight
    assert load("ee_b", 1.1) == pytest.approx(weight, rel=1e-3)
    assert load("ee_a", 1.1) < 1e-3 * weight
    # Gradually: halfway through the smoothstep, half each (the loads are linear in the
    # blended torques while the robot stands still).
    assert load("ee_a", 0.75) == pytest.approx(weight / 2, rel=0.05)
    assert load("ee_b", 0.75) == pytest.approx(weight / 2, rel=0.05)


@pytest.mark.slow
def test_robustness_brackets_the_largest_uncertainty_a_plan_survives(scene):
    # Gravity scaled so that the most loaded limit (a drive's torque or an SI's load, both
    # proportional to the weight at rest) is at 0.9 of itself: with integral action a plant
    # 1 + u heavier needs 0.9 (1 + u), so the plan survives up to u = 1/0.9 - 1 = 0.111.
    start = run(Validator(scene, ValidationOptions()), standing(scene))
    most = max(start.max_torque_ratio, start.max_wrench_ratio)
    heavy = copy.copy(scene)
    heavy.gravity = scene.gravity * 0.9 / most
    validator = Validator(heavy, ValidationOptions())
    plan = standing(heavy, seconds=0.5)
    nominal = run(validator, plan)
    binding_ratio = max(nominal.max_torque_ratio, nominal.max_wrench_ratio)
    assert binding_ratio == pytest.approx(0.9, rel=1e-9)
    outcome = validator.robustness(plan)
    assert outcome.ok, outcome.message
    found = outcome.value
    assert found.robustness <= 1 / binding_ratio - 1 < found.robustness + STEP + 1e-3
    assert run(with_uncertainty(validator, found.robustness), plan).valid
    assert not run(with_uncertainty(validator, found.robustness + STEP), plan).valid
    torque_binds = nominal.max_torque_ratio >= nominal.max_wrench_ratio
    assert found.binding.code == (TORQUE_LIMIT if torque_binds else WRENCH_LIMIT)
    assert f"{100 * found.failing:.1f} % heavier" in found.sentence()
    assert found.sentence().startswith(found.binding.subject)
    # Deterministic: the same answer again.
    again = validator.robustness(plan).value
    assert (again.robustness, again.binding) == (found.robustness, found.binding)


def test_robustness_at_the_ends_and_of_a_plan_that_cannot_be_simulated(scene):
    light = copy.copy(scene)
    light.gravity = scene.gravity * 0.3  # every load well under its limit, even at 1.5x
    found = Validator(light, ValidationOptions()).robustness(standing(light, seconds=0.2)).value
    assert found.robustness == 0.5 and found.binding is None and found.at_least
    assert "at least 50.0 %" in found.sentence()

    heavy = copy.copy(scene)
    heavy.gravity = scene.gravity * 2  # 274 N on the grounded SI, past its 250 N
    found = Validator(heavy, ValidationOptions()).robustness(standing(heavy, seconds=0.2)).value
    assert found.robustness == 0.0 and found.binding.code == WRENCH_LIMIT
    assert "nominal model" in found.sentence()

    plan = standing(scene)
    plan.robot = "mirror_mar"
    outcome = Validator(scene, ValidationOptions()).robustness(plan)
    assert outcome.code == ErrorCode.INVALID_GOAL and "mirror_mar" in outcome.message


def test_robustness_is_cancellable(scene):
    outcome = Validator(scene, ValidationOptions()).robustness(standing(scene),
                                                               should_stop=lambda: True)
    assert outcome.code == ErrorCode.CANCELED


@pytest.mark.parametrize("name, value", [("ki", -1.0), ("transfer_time", -0.1),
                                         ("ki", float("nan"))])
def test_the_new_options_are_checked(name, value):
    with pytest.raises(ValueError, match=name):
        ValidationOptions(**{name: value})
