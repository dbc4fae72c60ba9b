"""IK for "end effector latched-ready on support S with rotation index r"."""

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.errors import ErrorCode
from locoman_common.spatial import mating_frame, pose, se3_distance
from locoman_planner.model.collision import CollisionModel
from locoman_planner.motion.ik import IkOptions, latched_ready_target, solve_ik

# (scene, moving end effector's SI link, a free support in reach, a support out of reach)
CASES = {
    "wm": ("ee_b_si", "servicer/s3", "client/c5"),
    # Every support of the telescope is within the MAR's 4.6 m span: take a point beyond it.
    "mar": ("ee_r_si", "backplane/pm1p1", None),
}


def _setup(scene):
    start = scene.initial
    rooted = scene.robot.rooted(start.grounded_end_effector)
    base = mating_frame(scene.supports[start.base_support].pose, start.base_rotation_index)
    context = CollisionModel(rooted, scene).context(
        base, {o: scene.object_pose(o) for o in scene.objects})
    return rooted, base, context


@pytest.mark.parametrize("name", ["wm", "mar"])
@pytest.mark.parametrize("r", [1, 2, 3, 4])
def test_ik_round_trips_for_a_reachable_support(wm_scene, mar_scene, name, r):
    scene = wm_scene if name == "wm" else mar_scene
    link, reachable, _ = CASES[name]
    rooted, base, context = _setup(scene)
    target = latched_ready_target(base, scene.supports[reachable].pose, r)
    outcome = solve_ik(rooted, link, target, rooted.to_model(scene.initial.q), IkOptions(),
                       np.random.default_rng(r), accept=lambda q: not context.in_collision(q))
    assert outcome.ok, outcome.message
    q = outcome.value
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, q)
    # FK of the answer puts the SI where it was asked, in the world too.
    distance, angle = se3_distance(base * data.oMf[rooted.frame_id(link)],
                                   mating_frame(scene.supports[reachable].pose, r))
    assert distance < 1e-6 and angle < 1e-6
    assert np.all(q >= rooted.model.lowerPositionLimit) and np.all(q <= rooted.model.upperPositionLimit)
    assert not context.in_collision(q)


def test_only_the_chain_to_the_moving_end_effector_moves(mar_scene):
    rooted, base, _ = _setup(mar_scene)
    seed = rooted.to_model(mar_scene.initial.q)
    target = latched_ready_target(base, mar_scene.supports["backplane/pm1p1"].pose, 1)
    outcome = solve_ik(rooted, "ee_r_si", target, seed, IkOptions(), np.random.default_rng(0))
    assert outcome.ok
    torso = mar_scene.robot.joint_index("torso_j1")
    moved = rooted.to_physical(outcome.value) != mar_scene.initial.q
    assert not moved[torso]  # the torso EE's roll is not on the path from ee_l to ee_r


@pytest.mark.parametrize("name", ["wm", "mar"])
def test_a_support_out_of_reach_has_no_ik_solution(wm_scene, mar_scene, name):
    scene = wm_scene if name == "wm" else mar_scene
    link, _, far = CASES[name]
    rooted, base, _ = _setup(scene)
    far_pose = scene.supports[far].pose if far else pose((6.0, 0.0, 0.0))
    target = latched_ready_target(base, far_pose, 1)
    outcome = solve_ik(rooted, link, target, rooted.to_model(scene.initial.q), IkOptions(),
                       np.random.default_rng(0))
    assert outcome.code == ErrorCode.NO_IK_SOLUTION
    assert "beyond" in outcome.message and outcome.value is None


def test_an_occupied_support_has_no_collision_free_solution(wm_scene):
    rooted, base, context = _setup(wm_scene)
    # module_1 sits on servicer/s2: the end effector can reach the spot, but not without
    # being inside the module.
    target = latched_ready_target(base, wm_scene.supports["servicer/s2"].pose, 1)
    outcome = solve_ik(rooted, "ee_b_si", target, rooted.to_model(wm_scene.initial.q),
                       IkOptions(), np.random.default_rng(0),
                       accept=lambda q: not context.in_collision(q))
    assert outcome.code == ErrorCode.NO_IK_SOLUTION and "collides" in outcome.message


def test_same_seed_same_solution(wm_scene):
    rooted, base, _ = _setup(wm_scene)
    target = latched_ready_target(base, wm_scene.supports["servicer/s3"].pose, 3)
    far_seed = np.full(7, 2.0)  # a poor seed, so the random restarts matter
    answers = [solve_ik(rooted, "ee_b_si", target, far_seed, IkOptions(), np.random.default_rng(5))
               for _ in range(2)]
    assert all(a.ok for a in answers)
    assert np.array_equal(answers[0].value, answers[1].value)


def test_solutions_keep_the_position_margin(wm_scene):
    """The WM's elbow angle (wm_j4) alone sets how far ee_b's wrist is from ee_a's: a
    target found by FK with the elbow 0.01 rad from its limit (2.8798 rad) has solutions
    keeping 0.005 rad inside every limit, none keeping 0.02 rad."""
    rooted = wm_scene.robot.rooted("ee_a")
    model, data = rooted.model, rooted.model.createData()
    upper = model.upperPositionLimit
    bent = rooted.to_model(np.array([0.3, 0.4, 0.5, upper[3] - 0.01, 0.6, 0.2, 0.1]))
    pin.framesForwardKinematics(model, data, bent)
    target = data.oMf[rooted.frame_id("ee_b_si")]
    seed = rooted.to_model(np.zeros(7))
    near = solve_ik(rooted, "ee_b_si", target, seed, IkOptions(position_margin=0.005, starts=64),
                    np.random.default_rng(0))
    assert near.ok, near.message
    assert np.all(near.value >= model.lowerPositionLimit + 0.005 - 1e-12)
    assert np.all(near.value <= upper - 0.005 + 1e-12)
    far = solve_ik(rooted, "ee_b_si", target, seed, IkOptions(position_margin=0.02, starts=64),
                   np.random.default_rng(0))
    assert far.code == ErrorCode.NO_IK_SOLUTION


@pytest.mark.parametrize("bad", [{"starts": 0}, {"damping": 0.0}, {"max_iterations": 0},
                                 {"position_margin": -0.01}, {"position_margin": float("nan")}])
def test_options_are_validated(bad):
    with pytest.raises(ValueError):
        IkOptions(**bad)


def _self_motion_neighbours(rooted, link, target, q, options, spread=0.05, count=12):
    """Configurations on ``target`` near ``q`` (IK from small random nudges of q): where
    a redundant chain can go while it keeps its end effector's pose."""
    rng = np.random.default_rng(5)
    found = []
    for _ in range(count):
        seed = q + rng.uniform(-spread, spread, len(q))
        outcome = solve_ik(rooted, link, target, seed, IkOptions(starts=1, null_space_steps=0), rng)
        if outcome.ok:
            found.append(outcome.value)
    return found


@pytest.mark.parametrize("name", ["wm", "mar"])
@pytest.mark.parametrize("r", [1, 4])
def test_least_loaded_keeps_the_pose_and_holds_still_with_less_torque(wm_scene, mar_scene,
                                                                      name, r):
    """The null-space descent: the end effector stays on its target, the configuration
    stays collision-free, the static load never grows, and no nearby configuration on the
    same target (found independently, by IK from nudged starts) holds still with
    noticeably less torque: a local minimum of the largest torque ratio."""
    from locoman_planner.model.dynamics import GroundedDynamics
    from locoman_planner.motion.ik import least_loaded

    scene = wm_scene if name == "wm" else mar_scene
    link, reachable, _ = CASES[name]
    rooted, base, context = _setup(scene)
    dynamics = GroundedDynamics(rooted, scene, base)
    target = latched_ready_target(base, scene.supports[reachable].pose, r)
    valid = lambda q: not context.in_collision(q)  # noqa: E731
    plain = solve_ik(rooted, link, target, rooted.to_model(scene.initial.q),
                     IkOptions(null_space_steps=0), np.random.default_rng(r), accept=valid)
    assert plain.ok, plain.message
    settled = least_loaded(rooted, link, target, plain.value, dynamics, IkOptions(), valid)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, settled)
    distance, angle = se3_distance(data.oMf[rooted.frame_id(link)], target)
    assert distance < 1e-5 and angle < 1e-5 and valid(settled)

    def torque(q):
        return dynamics.torque_ratio(dynamics.torques(q))

    assert torque(settled) < torque(plain.value) - 1e-3  # 7 joints or more: room to move
    # Within 0.5 % of the limit of the best neighbour: the descent minimises a smooth
    # stand-in for the largest ratio, not the largest ratio itself. (The plain IK solution
    # is 0.7 % to 1.6 % above its best neighbour in these four cases.)
    neighbours = [q for q in _self_motion_neighbours(rooted, link, target, settled, IkOptions(),
                                                     spread=0.3, count=24) if valid(q)]
    assert neighbours
    assert min(torque(q) for q in neighbours) >= torque(settled) - 0.005


def test_with_the_first_joints_held_the_reach_is_measured_from_the_first_that_moves(wm_scene):
    """Joints held at the seed (``movable``) fix the origin of the first joint that moves:
    a target whose last joint would be 0.1 m beyond the links after it is refused at once,
    though the whole chain could put the end effector there."""
    rooted, _, _ = _setup(wm_scene)
    model, link = rooted.model, "ee_b_si"
    q = rooted.to_model(wm_scene.initial.q)
    joints = rooted.chain_joints(link)
    held = 3
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    first = data.oMi[joints[held]].translation
    inner = sum(np.linalg.norm(model.jointPlacements[j].translation) for j in joints[held + 1:])
    to_last = model.frames[rooted.frame_id(link)].placement.inverse()
    toward = -first / np.linalg.norm(first)  # back across the grounded SI: within the chain
    target = pin.SE3(np.eye(3), first + toward * (inner + 0.1)) * to_last.inverse()
    movable = np.array([model.joints[j].idx_q for j in joints[held:]])
    refused = solve_ik(rooted, link, target, q, IkOptions(), np.random.default_rng(0),
                       movable=movable)
    assert refused.code == ErrorCode.NO_IK_SOLUTION
    assert f"beyond the {inner:.3f} m" in refused.message
    whole = solve_ik(rooted, link, target, q, IkOptions(), np.random.default_rng(0))
    assert "beyond" not in whole.message
