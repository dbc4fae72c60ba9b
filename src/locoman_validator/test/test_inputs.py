"""Plans that cannot be simulated are refused as INVALID_GOAL with a sentence that says why;
the options refuse values that make no sense."""

import numpy as np
import pytest
from validator_hand_plans import command, standing

from locoman_common.errors import ErrorCode
from locoman_validator.checks import DISCONTINUITY
from locoman_validator.simulate import ValidationOptions, Validator


def refused(validator, plan, words):
    outcome = validator.validate(plan)
    assert outcome.code == ErrorCode.INVALID_GOAL, outcome
    assert words in outcome.message, outcome.message


@pytest.mark.parametrize("index", [0, 5, 255])
def test_a_rotation_index_outside_1_to_4(scene, validator, index):
    module, latch = next(iter(scene.object_latches.items()))
    plan = standing(scene, latches=[command(0.5, latch.interface, latch.support, index, False)])
    refused(validator, plan, f"rotation index {index}")


@pytest.mark.parametrize("field, value", [("q", np.nan), ("q", np.inf), ("v", np.nan),
                                          ("a", -np.inf), ("t", np.nan)])
def test_nan_or_infinite_values(scene, validator, field, value):
    plan = standing(scene)
    array = getattr(plan, field).copy()
    array[7] = value
    setattr(plan, field, array)
    refused(validator, plan, "Trajectory point 7 has a NaN or infinite")


@pytest.mark.parametrize("field", ["q", "v", "a"])
def test_values_beyond_any_robot_are_refused_and_large_ones_simulated(scene, validator,
                                                                       field):
    import warnings

    from locoman_validator.inputs import MAX_MAGNITUDE

    plan = standing(scene)
    array = getattr(plan, field).copy()
    array[7, 0] = 1e308  # the fuzzer's: it overflowed the dynamics (numpy warnings)
    setattr(plan, field, array)
    refused(validator, plan, "Trajectory point 7 has a")
    # Within the bound, the plan is simulated and its broken limit reported, warning-free.
    array[7, 0] = MAX_MAGNITUDE
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        outcome = validator.validate(plan)
    assert outcome.ok and not outcome.value.valid


def test_unknown_sis_and_latch_times_outside_the_trajectory(scene, validator):
    refused(validator, standing(scene, latches=[command(0.5, "ee_c", "servicer/s1", 1, True)]),
            "'ee_c'")
    support = next(iter(scene.supports))
    refused(validator, standing(scene, latches=[command(1.5, "ee_b", support, 1, True)]),
            "outside the trajectory")
    refused(validator, standing(scene, latches=[command(-1.0, "ee_b", support, 1, True)]),
            "outside the trajectory")


def test_a_plan_for_another_robot_or_scene(scene, validator):
    plan = standing(scene)
    plan.robot = "mirror_mar"
    refused(validator, plan, "for the robot mirror_mar")
    plan = standing(scene)
    plan.scene = "mirror_telescope"
    refused(validator, plan, "in the scene mirror_telescope")
    plan = standing(scene)
    plan.joint_names = [f"other_{i}" for i in range(len(plan.joint_names))]
    refused(validator, plan, "are not mosar_wm's")


def test_plans_longer_than_the_bounds(scene):
    bounded = Validator(scene, ValidationOptions(max_plan_duration=10.0, max_points=500))
    long = standing(scene, seconds=1.0)
    long.t, long.q, long.v, long.a = (np.array([0.0, 20.0]), long.q[:2], long.v[:2], long.a[:2])
    refused(bounded, long, "max_plan_duration")  # two points, but 20 s to simulate
    refused(bounded, standing(scene, seconds=6.0), "max_points")
    assert bounded.validate(standing(scene, seconds=4.0)).ok


def test_a_latch_at_two_to_the_31_seconds_asks_for_nothing(scene, validator):
    # Refused before any memory is taken for it.
    support = next(iter(scene.supports))
    refused(validator, standing(scene, latches=[command(2.0 ** 31, "ee_b", support, 1, True)]),
            "outside the trajectory")


def test_missing_velocities_and_times_that_stall_are_discontinuities(scene, validator):
    plan = standing(scene)
    plan.v = None
    report = validator.validate(plan).value
    assert [(v.code, v.subject) for v in report.violations] == [(DISCONTINUITY, "velocities")]
    plan = standing(scene)
    plan.t = plan.t.copy()
    plan.t[10] = plan.t[9]
    report = validator.validate(plan).value
    assert [(v.code, v.subject, v.time) for v in report.violations] == [
        (DISCONTINUITY, "time_from_start", plan.t[10])]


@pytest.mark.parametrize("name, value", [("rate", 0.0), ("kp", -1.0), ("velocity_tolerance", -0.1),
                                         ("max_points", 0), ("model_uncertainty", float("nan"))])
def test_options_refuse_what_makes_no_sense(name, value):
    with pytest.raises(ValueError, match=name):
        ValidationOptions(**{name: value})
