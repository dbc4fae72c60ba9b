"""The path-planning layer end to end in the core, on both robots, and each of its failures."""

import copy

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame, se3_distance
from locoman_common.state import ContactState, Grasp, build_contact_state
from locoman_planner.motion.joint_path import segment_is_valid
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest
from locoman_planner.motion.timing import TimingOptions


@pytest.fixture(scope="module")
def wm(wm_scene):
    return PathPlanner(wm_scene, PathOptions())


@pytest.fixture(scope="module")
def mar(mar_scene):
    return PathPlanner(mar_scene, PathOptions())


def _si_pose(planner, state, ee, q):
    context = planner.context(state)
    rooted = context.rooted
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    link = planner.robot.end_effectors[ee].interface_link
    return context.base_pose * data.oMf[rooted.frame_id(link)]


@pytest.fixture(scope="module")
def wm_step(wm, wm_scene):
    """ee_b from its start to latched-ready on servicer/s3."""
    state = ContactState.initial(wm_scene)
    outcome = wm.plan(PathRequest(state, goal_interface="servicer/s3", seed=4))
    assert outcome.ok, outcome.message
    return state, outcome.value


def test_the_motion_ends_latched_ready_on_the_target(wm, wm_scene, wm_step):
    state, planned = wm_step
    trajectory = planned.trajectory
    assert np.allclose(trajectory.q[0], state.q)
    end = _si_pose(wm, state, "ee_b", trajectory.q[-1])
    distance, angle = se3_distance(end, mating_frame(wm_scene.supports["servicer/s3"].pose,
                                                     planned.goal_rotation_index))
    assert distance < 1e-5 and angle < 1e-5
    assert [s.kind for s in planned.segments] == ["transfer", "approach"]
    assert planned.segments[-1].to_interface == "servicer/s3"


def test_the_approach_is_a_straight_line_along_the_si_axis(wm, wm_scene, wm_step):
    state, planned = wm_step
    approach = planned.segments[-1]
    trajectory = planned.trajectory
    inside = (trajectory.t >= approach.start_time) & (trajectory.t <= approach.end_time)
    points = np.array([_si_pose(wm, state, "ee_b", q).translation for q in trajectory.q[inside]])
    axis = wm_scene.supports["servicer/s3"].pose.rotation[:, 2]
    travel = points - points[-1]
    assert np.linalg.norm(travel[0]) == pytest.approx(0.05, abs=1e-4)
    off_axis = travel - np.outer(travel @ axis, axis)
    assert np.max(np.linalg.norm(off_axis, axis=1)) < 5e-4
    assert np.all(np.diff(travel @ axis) <= 1e-9)  # always closing in


def test_the_timed_motion_is_free_within_limits_and_correctly_costed(wm, wm_scene, wm_step):
    state, planned = wm_step
    trajectory = planned.trajectory
    robot = wm_scene.robot
    assert np.allclose(np.diff(trajectory.t), 0.01)
    assert np.all(np.abs(trajectory.v) <= robot.velocity_limit + 1e-9)
    assert np.all(np.abs(trajectory.a) <= robot.acceleration_limit + 1e-9)
    assert not trajectory.v[0].any() and not trajectory.v[-1].any()
    for boundary in planned.segments:  # at rest where a piece ends (latching happens there)
        k = int(np.argmin(np.abs(trajectory.t - boundary.end_time)))
        assert np.allclose(trajectory.v[k], 0.0)
    context = wm.context(state)
    rooted = context.rooted
    assert not any(context.collision.in_collision(rooted.to_model(q)) for q in trajectory.q)
    # Torques by RNEA sample by sample, independently of load_ratios.
    dynamics = context.dynamics
    torque = np.array([np.max(np.abs(dynamics.torques(rooted.to_model(q), rooted.to_model(v),
                                                       rooted.to_model(a))) / dynamics.effort_limit)
                       for q, v, a in zip(trajectory.q, trajectory.v, trajectory.a)])
    assert planned.max_torque_ratio == pytest.approx(torque.max())
    assert 0 < planned.max_torque_ratio < 1 and 0 < planned.max_wrench_ratio < 1
    # Each segment reports its own window: they differ, and the motion's is their max.
    for segment in planned.segments:
        inside = (trajectory.t >= segment.start_time - 1e-9) & (trajectory.t <= segment.end_time + 1e-9)
        assert segment.max_torque_ratio == pytest.approx(torque[inside].max())
    assert planned.max_torque_ratio == max(s.max_torque_ratio for s in planned.segments)
    assert planned.max_wrench_ratio == max(s.max_wrench_ratio for s in planned.segments)
    assert len({s.max_torque_ratio for s in planned.segments}) == len(planned.segments)
    # Holding still at the end: gravity alone, v = a = 0.
    end = rooted.to_model(trajectory.q[-1])
    assert planned.end_rest.torque == pytest.approx(
        np.max(np.abs(dynamics.torques(end)) / dynamics.effort_limit))


def test_same_seed_same_trajectory(wm, wm_scene):
    state = ContactState.initial(wm_scene)
    request = PathRequest(state, goal_interface="servicer/s3", goal_rotation_index=2, seed=9)
    first, second = wm.plan(request), wm.plan(copy.deepcopy(request))
    assert first.ok and second.ok
    assert np.array_equal(first.value.trajectory.q, second.value.trajectory.q)


def test_leaving_a_support_starts_with_a_retreat(wm, wm_scene, wm_step):
    _, planned = wm_step
    latched = ContactState.initial(wm_scene)
    latched.q = planned.trajectory.q[-1].copy()  # ee_b on servicer/s3
    outcome = wm.plan(PathRequest(latched, goal_interface="module_4/top", seed=1))
    assert outcome.ok, outcome.message
    kinds = [s.kind for s in outcome.value.segments]
    assert kinds == ["retreat", "transfer", "approach"]
    assert outcome.value.segments[0].from_interface == "servicer/s3"


def test_grasping_a_module_and_carrying_it(wm, wm_scene):
    state = ContactState.initial(wm_scene)
    to_module = wm.plan(PathRequest(state, goal_interface="module_2/top", seed=2))
    assert to_module.ok, to_module.message
    held = build_contact_state(wm_scene, "ee_a", "servicer/s1", 1, list(wm_scene.robot.joint_names),
                               list(to_module.value.trajectory.q[-1]), "module_2", "ee_b",
                               "module_2/top", to_module.value.goal_rotation_index)
    assert held.ok, held.message
    assert held.value.occupant("servicer/s4") == ""  # module_2's support is free once held
    carry = wm.plan(PathRequest(held.value, goal_interface="servicer/s3", seed=2))
    assert carry.ok, carry.message
    assert carry.value.max_torque_ratio > to_module.value.max_torque_ratio  # 8.6 kg more


def test_mar_arm_reaches_a_support_with_the_other_arm_grounded(mar, mar_scene):
    state = ContactState.initial(mar_scene)
    outcome = mar.plan(PathRequest(state, goal_interface="backplane/pm1p1", seed=1,
                                   max_planning_time=20.0))
    assert outcome.ok, outcome.message
    assert outcome.value.moving_end_effector == "ee_r"
    end = _si_pose(mar, state, "ee_r", outcome.value.trajectory.q[-1])
    distance, _ = se3_distance(end, mating_frame(mar_scene.supports["backplane/pm1p1"].pose,
                                                 outcome.value.goal_rotation_index))
    assert distance < 1e-5


def test_a_joint_goal(wm, wm_scene):
    state = ContactState.initial(wm_scene)
    goal = state.q.copy()
    goal[0] += 0.8  # swing about the vertical roll joint
    outcome = wm.plan(PathRequest(state, goal_q=goal, seed=0))
    assert outcome.ok, outcome.message
    assert np.allclose(outcome.value.trajectory.q[-1], goal)


def test_jerk_limited_timing(wm_scene):
    planner = PathPlanner(wm_scene, PathOptions(timing=TimingOptions(jerk_limited=True)))
    outcome = planner.plan(PathRequest(ContactState.initial(wm_scene),
                                       goal_interface="servicer/s3", seed=4))
    assert outcome.ok, outcome.message
    trajectory = outcome.value.trajectory
    jerk = np.diff(trajectory.a, axis=0) / np.diff(trajectory.t)[:, None]
    assert np.max(np.abs(jerk)) <= 2.0 + 1e-6


# --- failures, each with its own code and a sentence -----------------------------------------

def _start(scene, **changes):
    state = ContactState.initial(scene)
    for key, value in changes.items():
        setattr(state, key, value)
    return state


def test_target_occupied(wm, wm_scene):
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_interface="servicer/s2"))
    assert outcome.code == ErrorCode.TARGET_OCCUPIED and "module_1" in outcome.message


def test_unknown_interface(wm, wm_scene):
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_interface="servicer/s99"))
    assert outcome.code == ErrorCode.UNKNOWN_INTERFACE and "servicer/s99" in outcome.message


def test_unknown_end_effector(wm, wm_scene):
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_interface="servicer/s3",
                                  moving_end_effector="ee_z"))
    assert outcome.code == ErrorCode.UNKNOWN_END_EFFECTOR


def test_out_of_reach_is_no_ik_solution(wm, wm_scene):
    # client/c5 is 2.0 m along x and 0.1 m up from servicer/s1, beyond the chain's bound of
    # 0.15 + 0.05 + 0.05 + sqrt(0.55^2 + 0.10^2) + 0.55 + 0.05 + 0.05 + 0.15 = 1.609 m.
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_interface="client/c5"))
    assert outcome.code == ErrorCode.NO_IK_SOLUTION and "beyond" in outcome.message


def test_start_in_collision(wm, wm_scene):
    q = wm_scene.initial.q.copy()
    q[2] = 1.5  # the arm swung into the modules
    outcome = wm.plan(PathRequest(_start(wm_scene, q=q), goal_interface="servicer/s3"))
    assert outcome.code == ErrorCode.START_STATE_INVALID and "collision" in outcome.message


def test_start_outside_the_joint_limits(wm, wm_scene):
    q = wm_scene.initial.q.copy()
    q[3] = 3.1
    outcome = wm.plan(PathRequest(_start(wm_scene, q=q), goal_interface="servicer/s3"))
    assert outcome.code == ErrorCode.START_STATE_INVALID and "wm_j4" in outcome.message


def test_nan_in_the_goal(wm, wm_scene):
    goal = wm_scene.initial.q.copy()
    goal[1] = float("nan")
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_q=goal))
    assert outcome.code == ErrorCode.INVALID_GOAL and "finite" in outcome.message


def test_goal_in_collision(wm, wm_scene):
    goal = wm_scene.initial.q.copy()
    goal[2] = 1.5
    outcome = wm.plan(PathRequest(_start(wm_scene), goal_q=goal))
    assert outcome.code == ErrorCode.TARGET_IN_COLLISION


def test_no_path_in_the_time_given(wm, wm_scene):
    state = _start(wm_scene)
    context = wm.context(state)
    rooted = context.rooted
    # A goal whose straight line from the start is blocked, so the search must run; it has
    # a millisecond. A lower arch (shoulder at 0.9 rad) turned about the base's roll joint
    # sweeps through the modules beside the base on the way.
    blocked = None
    for roll in np.linspace(1.0, 3.0, 5):
        goal = state.q.copy()
        goal[0], goal[2] = roll, 0.9
        q_goal = rooted.to_model(goal)
        if context.is_valid(q_goal) and not segment_is_valid(
                rooted.to_model(state.q), q_goal, context.is_valid, 0.02):
            blocked = goal
            break
    assert blocked is not None
    outcome = wm.plan(PathRequest(state, goal_q=blocked, max_planning_time=1e-3))
    assert outcome.code == ErrorCode.NO_PATH


def test_a_payload_too_heavy_breaks_the_torque_limit(wm_scene):
    heavy_scene = copy.copy(wm_scene)
    heavy_scene.objects = dict(wm_scene.objects)
    module = wm_scene.objects["module_4"]
    heavy_scene.objects["module_4"] = type(module)(module.id, 400.0, module.inertia * 40,
                                                   module.shape, module.interfaces)
    planner = PathPlanner(heavy_scene, PathOptions())
    state = _start(heavy_scene)
    to_module = PathPlanner(wm_scene, PathOptions()).plan(
        PathRequest(state, goal_interface="module_4/top", seed=2))
    held = build_contact_state(heavy_scene, "ee_a", "servicer/s1", 1,
                               list(wm_scene.robot.joint_names),
                               list(to_module.value.trajectory.q[-1]), "module_4", "ee_b",
                               "module_4/top", to_module.value.goal_rotation_index)
    outcome = planner.plan(PathRequest(held.value, goal_interface="servicer/s3", seed=2,
                                       goal_rotation_index=1))
    assert outcome.code in (ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT)
    assert "times" in outcome.message


def test_bad_start_states_from_plain_values(wm_scene):
    names = list(wm_scene.robot.joint_names)
    q = list(wm_scene.initial.q)
    cases = [
        (dict(grounded_end_effector="ee_q", base_support="servicer/s1"), ErrorCode.UNKNOWN_END_EFFECTOR),
        (dict(grounded_end_effector="ee_a", base_support="moon/s1"), ErrorCode.UNKNOWN_SUPPORT),
        (dict(grounded_end_effector="ee_a", base_support="servicer/s1", base_rotation_index=7),
         ErrorCode.INVALID_GOAL),
        (dict(grounded_end_effector="ee_a", base_support="servicer/s2"), ErrorCode.START_STATE_INVALID),
        (dict(joint_names=names[:3], positions=q[:3]), ErrorCode.INVALID_GOAL),
        (dict(joint_names=names, positions=q[:3]), ErrorCode.INVALID_GOAL),
        (dict(joint_names=names, positions=[float("nan")] * 7), ErrorCode.INVALID_GOAL),
        (dict(held_object="module_9", holding_end_effector="ee_b"), ErrorCode.UNKNOWN_OBJECT),
        (dict(held_object="module_4", holding_end_effector="ee_a", grasp_interface="module_4/top",
              tip_rotation_index=1), ErrorCode.UNKNOWN_END_EFFECTOR),
        (dict(held_object="module_4", holding_end_effector="ee_b", grasp_interface="module_4/side",
              tip_rotation_index=1), ErrorCode.UNKNOWN_INTERFACE),
        (dict(held_object="module_4", holding_end_effector="ee_b", grasp_interface="module_4/top",
              tip_rotation_index=0), ErrorCode.INVALID_GOAL),
    ]
    for values, code in cases:
        arguments = dict(grounded_end_effector="", base_support="", base_rotation_index=1,
                         joint_names=[], positions=[])
        arguments.update(values)
        outcome = build_contact_state(wm_scene, **arguments)
        assert outcome.code == code, (values, outcome)
        assert outcome.message.endswith("."), outcome.message
    good = build_contact_state(wm_scene, "", "", 0, [], [])
    assert good.ok and good.value.base_support == "servicer/s1"
    assert isinstance(Grasp("m", "e", "i", 1), Grasp)


def test_rnea_torques_are_affine_in_the_square_of_the_time_scale(wm, wm_scene, wm_step):
    """What slowing a motion down rests on: at the same positions, with velocities v / s
    and accelerations a / s^2, every torque is its static value plus 1/s^2 times the rest."""
    state, planned = wm_step
    context = wm.context(state)
    rooted, dynamics = context.rooted, context.dynamics
    k = int(np.argmax(np.abs(planned.trajectory.a).sum(axis=1)))  # a sample in full swing
    q, v, a = (rooted.to_model(x[k]) for x in (planned.trajectory.q, planned.trajectory.v,
                                                planned.trajectory.a))
    full, still = dynamics.torques(q, v, a), dynamics.torques(q)
    s = 3.0
    assert np.allclose(dynamics.torques(q, v / s, a / s ** 2), still + (full - still) / s ** 2)
    assert not np.allclose(full, still)  # the sample does move


def test_a_motion_over_the_torque_limit_at_full_speed_is_slowed_down(mar_scene):
    """Lower the effort limits until the nominal motion needs more than them while holding
    still along it does not (the MAR at g/20: its torques are mostly dynamic): the same
    request then comes back slower and within them."""
    planner = PathPlanner(mar_scene, PathOptions())
    state = ContactState.initial(mar_scene)
    request = PathRequest(state, goal_interface="backplane/pm1p1", seed=1, max_planning_time=20.0)
    nominal = planner.plan(request)
    assert nominal.ok, nominal.message
    context = planner.context(state)
    rooted, dynamics = context.rooted, context.dynamics
    samples = [tuple(rooted.to_model(x[k]) for x in (nominal.value.trajectory.q,
                                                      nominal.value.trajectory.v,
                                                      nominal.value.trajectory.a))
               for k in range(len(nominal.value.trajectory.t))]
    moving = max(np.max(np.abs(dynamics.torques(q, v, a)) / dynamics.effort_limit)
                 for q, v, a in samples)
    still = max(np.max(np.abs(dynamics.torques(q)) / dynamics.effort_limit) for q, _, _ in samples)
    assert still < 0.8 * moving  # room between the two for a limit to fall in
    factor = 0.9 * moving  # the limits scaled so that full speed needs 1/0.9 of them
    dynamics.effort_limit = dynamics.effort_limit * factor
    slowed = planner.plan(request)
    assert slowed.ok, slowed.message
    trajectory = slowed.value.trajectory
    assert trajectory.duration > nominal.value.trajectory.duration
    # Checked here sample by sample with RNEA, against the lowered limits.
    worst = max(np.max(np.abs(dynamics.torques(*(rooted.to_model(x[k]) for x in
                                                 (trajectory.q, trajectory.v, trajectory.a))))
                       / dynamics.effort_limit) for k in range(len(trajectory.t)))
    assert worst <= 1.0
    assert slowed.value.max_torque_ratio == pytest.approx(worst)
    assert np.array_equal(np.unique(np.round(np.diff(trajectory.t), 12)), [0.01])


def test_joint_path_is_certified_free_between_its_ends(wm, wm_scene, wm_step):
    state, planned = wm_step
    context = wm.context(state)
    rooted = context.rooted
    transfer = planned.segments[1] if planned.segments[0].kind == "retreat" else planned.segments[0]
    k = int(np.argmin(np.abs(planned.trajectory.t - transfer.end_time)))
    start, goal = rooted.to_model(state.q), rooted.to_model(planned.trajectory.q[k])
    path = wm.joint_path(context, start, goal, seed=3, max_planning_time=10.0)
    assert path.ok, path.message
    assert np.array_equal(path.value[0], start) and np.array_equal(path.value[-1], goal)
    assert context.path_is_free(path.value)
    assert not segment_is_valid(start, goal, context.is_valid, 0.02)  # not a straight line
