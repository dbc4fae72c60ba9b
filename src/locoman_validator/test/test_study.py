"""Dispersion studies in this process: the nominal plant at zero magnitudes, a heavier
payload's weight on the SIs by hand, and a study that repeats sample by sample."""

import numpy as np
import pytest
from test_simulate import WM_MASS, G, run
from validator_hand_plans import standing

from locoman_common.state import ContactState, Grasp
from locoman_validator.dispersion import DispersionOptions, PlantSample, inertial_links
from locoman_validator.stepping import Sensing
from locoman_validator.study import on_plant, run_study, verdict_of, with_sample


def test_zero_magnitudes_are_the_nominal_plant(scene, validator):
    zero = DispersionOptions(0, 0, 0, 0, 0, 0, 0)
    assert with_sample(validator, zero, 5, 3) is validator
    plan = standing(scene, seconds=0.3)
    verdict = verdict_of(validator, plan, zero, 5, 3)
    nominal = run(validator, plan)
    assert verdict.ok and verdict.value.valid == nominal.valid
    assert verdict.value.ratios[0] == nominal.max_torque_ratio


def test_a_payload_10_percent_heavier_loads_the_sis_with_its_extra_weight(scene, validator):
    """The WM holding a module still: with the module 10 % heavier than the model says,
    once the controller has settled, the grasp SI carries 1.1 m g and the grounded SI
    (14 kg + 1.1 m) g: 0.1 m g more than the nominal plant's."""
    start = ContactState.initial(scene)
    module = next(iter(scene.objects.values()))
    holder = next(ee for ee in scene.robot.end_effectors if ee != start.grounded_end_effector)
    start.grasp = Grasp(module.id, holder, next(iter(module.interfaces)), 1)
    del start.object_latches[module.id]
    nj = len(scene.robot.joint_names)
    links = inertial_links(validator.nominal.text)
    heavier = PlantSample(0, 0, np.ones(links), np.zeros((links, 3)), 1.1, np.zeros(nj),
                          np.zeros(nj), 0.0, 0)
    plan = standing(scene, seconds=2.0, start=start)
    report = on_plant(validator, heavier).validate(plan, profiles=True)
    assert report.ok, report.message
    grasp = [w for _, s, w in report.value.wrenches if s == f"{holder}|{start.grasp.interface}"]
    anchor = [w for _, s, w in report.value.wrenches if s == start.grounded_end_effector]
    assert np.linalg.norm(grasp[-1][:3]) == pytest.approx(1.1 * module.mass * G, rel=1e-6)
    assert np.linalg.norm(anchor[-1][:3]) == pytest.approx((WM_MASS + 1.1 * module.mass) * G,
                                                           rel=1e-6)


def test_a_study_in_this_process_repeats_sample_by_sample(scene, validator):
    plan = standing(scene, seconds=0.5)
    options = DispersionOptions()
    first = run_study(validator, plan, options, 4, 11)
    again = run_study(validator, plan, options, 4, 11)
    assert first.ok and again.ok
    assert first.value == again.value and first.value.samples == 4
    alone = verdict_of(validator, plan, options, 11, 2)
    assert alone.value.ratios[0] <= first.value.worst["torque"][0]
    seen = []
    canceled = run_study(validator, plan, options, 4, 11, on_progress=lambda v, d, n: seen.append(d),
                         should_stop=lambda: len(seen) >= 2)
    assert canceled.code.name == "CANCELED" and seen == [1, 2]


def test_a_delay_of_two_samples_applies_each_torque_two_steps_late():
    """Torques asked 1, 2, 3, 4 (one joint): applied 1, 1, 1, 2 (the first acts until the
    delay has passed); the sensor adds noise of the sigma asked to what it reads."""
    order = np.array([0])
    sensing = Sensing(0.0, 2, np.random.default_rng(0))
    applied = [float(sensing.act(np.array([t]), order, order)[0]) for t in (1.0, 2.0, 3.0, 4.0)]
    assert applied == [1.0, 1.0, 1.0, 2.0]
    assert np.array_equal(sensing.read(np.zeros(3)), np.zeros(3))
    noisy = Sensing(1e-3, 0, np.random.default_rng(0))
    readings = np.array([noisy.read(np.zeros(2)) for _ in range(5000)])
    assert abs(readings.std() - 1e-3) < 5e-5 and abs(readings.mean()) < 5e-5
