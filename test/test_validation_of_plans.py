"""The validation layer catches plans that break exactly one constraint, built by perturbing
good plans, with the right code at the right time; good plans validate clean."""

import copy

import numpy as np
import pytest
from validator_plans import as_input

from locoman_validator.simulate import (COLLISION, DISCONTINUITY, LATCH_MISMATCH, TORQUE_LIMIT,
                                        VELOCITY_LIMIT, WRENCH_LIMIT, ValidationOptions,
                                        validate)


def run(scene, plan_input):
    outcome = validate(scene, plan_input, ValidationOptions())
    assert outcome.ok, outcome.message
    return outcome.value


def codes(report):
    return {v.code for v in report.violations}


@pytest.mark.parametrize("name", ["d1", "d4"])
def test_good_plans_validate_clean(scene, request, name):
    plan = request.getfixturevalue(name)
    report = run(scene, as_input(scene, plan))
    assert report.valid, report.violations[:3]
    assert report.simulated_duration == pytest.approx(plan.trajectory.duration)
    # The simulated loads agree with the planner's to within the controller's transients.
    assert report.max_torque_ratio == pytest.approx(plan.max_torque_ratio, rel=0.05)


def test_time_scaled_too_fast_breaks_the_velocity_limit(scene, d4):
    fast = as_input(scene, d4)
    fast.t, fast.v, fast.a = fast.t / 2, fast.v * 2, fast.a * 4
    fast.latches = [type(e)(e.time / 2, e.interface_a, e.interface_b, e.rotation_index, e.latch)
                    for e in fast.latches]
    report = run(scene, fast)
    violation = next(v for v in report.violations if v.code == VELOCITY_LIMIT)
    assert abs(violation.value) > 0.35 * 1.5 and violation.limit == pytest.approx(0.35)
    # The first transfer starts at rest and reaches the limit after its blend (0.7 s / 2).
    assert violation.time < d4.steps[0].end_time / 2


def test_a_position_jump_is_a_discontinuity_where_it_is(scene, d4):
    jumped = as_input(scene, d4)
    k = len(jumped.t) // 3
    jumped.q[k:, 1] += 0.3
    report = run(scene, jumped)
    found = [v for v in report.violations if v.code == DISCONTINUITY]
    assert found and found[0].subject == "wm_j2"
    assert found[0].time == pytest.approx(jumped.t[k])


def test_a_shifted_rotation_index_is_a_latch_mismatch(scene, d4):
    shifted = as_input(scene, d4)
    first = shifted.latches[0]
    shifted.latches[0] = type(first)(first.time, first.interface_a, first.interface_b,
                                     first.rotation_index % 4 + 1, first.latch)
    report = run(scene, shifted)
    found = [v for v in report.violations if v.code == LATCH_MISMATCH]
    assert found and found[0].time == pytest.approx(first.time)
    assert found[0].subject == f"{first.interface_a}|{first.interface_b}"


def test_a_waypoint_moved_into_the_structure_is_a_collision(scene, d4):
    dipped = as_input(scene, d4)
    transfer = d4.steps[0]
    middle = (transfer.start_time + transfer.end_time) / 2
    # A smooth dip of the shoulder (raised cosine, 3 s wide) towards the bench and modules,
    # with its velocity and acceleration, so that nothing but the geometry changes.
    width, depth = 3.0, 1.2
    s = np.clip((dipped.t - middle) / width + 0.5, 0.0, 1.0)
    bump = depth * 0.5 * (1 - np.cos(2 * np.pi * s))
    dbump = depth * 0.5 * 2 * np.pi / width * np.sin(2 * np.pi * s) * ((s > 0) & (s < 1))
    ddbump = depth * 0.5 * (2 * np.pi / width) ** 2 * np.cos(2 * np.pi * s) * ((s > 0) & (s < 1))
    j3 = scene.robot.joint_index("wm_j3")
    dipped.q[:, j3] += bump
    dipped.v[:, j3] += dbump
    dipped.a[:, j3] += ddbump
    report = run(scene, dipped)
    found = [v for v in report.violations if v.code == COLLISION]
    assert found, report.violations[:5]
    assert middle - width / 2 <= found[0].time <= middle + width / 2


def test_a_payload_past_the_torque_limits_is_caught(scene, d1):
    heavy = copy.copy(scene)
    heavy.objects = dict(scene.objects)
    module = scene.objects["module_2"]
    heavy.objects["module_2"] = type(module)(module.id, 60.0, module.inertia * 7, module.shape,
                                             module.interfaces)
    report = run(heavy, as_input(heavy, d1))
    found = [v for v in report.violations if v.code == TORQUE_LIMIT]
    assert found
    carry = next(s for s in d1.steps if s.kind == "transfer" and s.contact_index == 1)
    # Not before the module is picked (no payload then), and during the carry at the latest.
    assert found[0].time >= d1.latches[1].time - 1e-9
    assert found[0].time <= carry.end_time
    # 60 kg hang on the grasp SI: 589 N along its axis, past HOTDOCK's 250 N.
    grasp = [v for v in report.violations if v.code == WRENCH_LIMIT and "module_2/top (axial)" in v.subject]
    assert grasp and abs(grasp[0].value) >= 0.95 * 60.0 * 9.81  # at least its weight
    assert grasp[0].time >= d1.latches[1].time - 1e-9


def test_times_that_do_not_increase_and_missing_velocities_are_discontinuities(scene, d4):
    stalled = as_input(scene, d4)
    stalled.t = stalled.t.copy()
    stalled.t[10] = stalled.t[9]
    report = run(scene, stalled)
    assert [(v.code, v.subject) for v in report.violations] == [(DISCONTINUITY, "time_from_start")]
    assert report.violations[0].time == pytest.approx(stalled.t[10])
    bare = as_input(scene, d4)
    bare.v = None
    report = run(scene, bare)
    assert any(v.code == DISCONTINUITY and v.subject == "velocities" for v in report.violations)


def test_joints_in_another_order_are_read_by_name(scene, d4):
    shuffled = as_input(scene, d4)
    order = list(reversed(range(len(shuffled.joint_names))))
    shuffled.joint_names = [shuffled.joint_names[i] for i in order]
    shuffled.q, shuffled.v, shuffled.a = shuffled.q[:, order], shuffled.v[:, order], shuffled.a[:, order]
    assert run(scene, shuffled).valid
