"""Joint torques and the load on the grounded SI, against cases computed by hand."""

import math

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.spatial import mating_frame, pose
from locoman_common.state import Grasp
from locoman_planner.model.dynamics import GroundedDynamics

G = 9.81


def _arm_flat(robot):
    """WM standing on ee_a with wm_j3 at +90 deg: the arm beyond the shoulder lies along +x."""
    q = np.zeros(robot.nq)
    q[robot.joint_index("wm_j3")] = math.pi / 2
    return q


@pytest.mark.parametrize("support_rpy", [(0, 0, 0), (0, -math.pi / 2, 0), (0.3, 0.2, -1.0)],
                         ids=["floor", "wall", "tilted"])
@pytest.mark.parametrize("r", [1, 3])
def test_static_si_wrench_balances_the_robots_weight(any_scene, support_rpy, r):
    robot = any_scene.robot
    base = mating_frame(pose((0.2, -0.1, 0.4), support_rpy), r)
    rng = np.random.default_rng(3)
    for ee in [e for e in robot.end_effectors.values() if e.groundable]:
        rooted = robot.rooted(ee.id)
        dynamics = GroundedDynamics(rooted, any_scene, base)
        q = rng.uniform(robot.lower, robot.upper)
        dynamics.torques(rooted.to_model(q))
        wrench = dynamics.si_wrench()
        force_world = base.rotation @ wrench.linear
        expected = -robot.total_mass * any_scene.gravity
        assert np.linalg.norm(force_world - expected) <= 1e-9 * np.linalg.norm(expected)
        # The moment about the SI is that of the weight at the centre of mass.
        data = rooted.model.createData()
        com = pin.centerOfMass(rooted.model, data, rooted.to_model(q))
        rest = robot.total_mass - rooted.root_inertia.mass
        com = (rest * com + rooted.root_inertia.mass * rooted.root_inertia.lever) / robot.total_mass
        assert np.allclose(wrench.angular, np.cross(com, wrench.linear), atol=1e-9)


def test_si_wrench_balances_robot_and_payload(wm_scene):
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    base = mating_frame(wm_scene.supports["servicer/s1"].pose, 2)
    grasp = Grasp("module_3", "ee_b", "module_3/top", 2)
    dynamics = GroundedDynamics(rooted, wm_scene, base, grasp)
    dynamics.torques(rooted.to_model(_arm_flat(robot)))
    force = base.rotation @ dynamics.si_wrench().linear
    total = robot.total_mass + wm_scene.objects["module_3"].mass
    assert force == pytest.approx([0.0, 0.0, total * G], rel=1e-9, abs=1e-9)


def test_shoulder_torque_of_the_flat_arm_is_the_sum_of_weights_times_lever_arms(wm_scene):
    """By hand, masses of urdf/generate.py at their distances from wm_j3 along the flat arm:
    booms 2.725 kg at 0.275 and 0.825 m, the elbow housing's halves 0.425 kg at 0.55 m,
    J5 and J6 housings 0.85 kg at 1.10 and 1.15 m, J7 housing 0.85 kg at 1.23 m and
    ee_b's HOTDOCK 1.3 kg at 1.32 m."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    dynamics = GroundedDynamics(rooted, wm_scene, mating_frame(pose(), 1))
    tau = robot.rooted("ee_a").to_physical(dynamics.torques(rooted.to_model(_arm_flat(robot))))
    by_hand = G * (2.725 * 0.275 + 0.425 * 0.55 + 2.725 * 0.825 + 0.425 * 0.55
                   + 0.85 * 1.10 + 0.85 * 1.15 + 0.85 * 1.23 + 1.3 * 1.32)
    # The weight's moment about +y is r x F = (x, 0, 0) x (0, 0, -m g) = +x m g (a turn
    # about +y takes +x down to -z), so the drive holds the arm with the opposite torque.
    assert tau[robot.joint_index("wm_j3")] == pytest.approx(-by_hand, rel=1e-12)
    # wm_j1 (roll, vertical axis) carries no gravity torque. (The elbow offset lies along y,
    # the pitch axis, so it changes none of the lever arms above.)
    assert tau[robot.joint_index("wm_j1")] == pytest.approx(0.0, abs=1e-9)
    # wm_j2 (yaw, axis +x) carries the B half's weight 0.10 m off its axis (the elbow offset
    # along +y): the elbow housing's half 0.425 kg, the boom 2.725 kg, J5, J6 and J7 housings
    # 0.85 kg each and the HOTDOCK 1.3 kg, 7.0 kg in all. Their moment about +x is
    # (x, 0.1, z) x (0, 0, -m g) = -0.1 m g, so the drive holds +0.1 m g.
    b_half = 0.425 + 2.725 + 3 * 0.85 + 1.3
    assert tau[robot.joint_index("wm_j2")] == pytest.approx(G * 0.1 * b_half, rel=1e-12)


def test_a_held_module_adds_its_weight_times_its_lever_arm(wm_scene):
    """module_1 (10 kg) held by its top SI at the tip of the flat arm: its centre is 0.175 m
    beyond ee_b's face, 1.35 + 0.175 = 1.525 m from wm_j3."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    base = mating_frame(pose(), 1)
    q = rooted.to_model(_arm_flat(robot))
    empty = GroundedDynamics(rooted, wm_scene, base).torques(q)
    loaded = GroundedDynamics(rooted, wm_scene, base,
                              Grasp("module_1", "ee_b", "module_1/top", 1)).torques(q)
    j3 = robot.joint_index("wm_j3")
    difference = rooted.to_physical(loaded - empty)[j3]
    assert difference == pytest.approx(-10.0 * G * 1.525, rel=1e-12)  # sign: see above


def test_torque_ratio_is_torque_over_limit(wm_scene):
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    dynamics = GroundedDynamics(rooted, wm_scene, mating_frame(pose(), 1))
    tau = np.zeros(robot.nq)
    tau[3] = -100.0  # model order = physical order for ee_a; wm_j4 is limited to 200 N m
    assert dynamics.torque_ratio(tau) == pytest.approx(0.5)


def test_dynamic_torque_adds_inertia_times_acceleration(wm_scene):
    """Accelerating wm_j1 alone, the arm straight up and no gravity torque on it: the
    torque is the moment of inertia about the vertical axis times the acceleration. The links
    beyond the elbow ride 0.10 m off that axis (the elbow offset, +y)."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    dynamics = GroundedDynamics(rooted, wm_scene, mating_frame(pose(), 1))
    q, v, a = np.zeros(7), np.zeros(7), np.zeros(7)
    a[0] = 0.5
    tau = dynamics.torques(q, v, a)
    axis_inertia = 0.0
    for link in ["wm_l1", "wm_l2", "wm_l3", "wm_l4", "wm_l5", "wm_l6", "ee_b"]:
        inertia = robot.tree.links[link].inertia
        # When straight, every link frame beyond wm_j1 is parallel to ee_a's; those beyond
        # the elbow sit 0.10 m along y from the axis. Izz about the link's COM plus m d^2,
        # d the COM's distance from the axis (parallel axis theorem).
        side = 0.1 if link in ("wm_l4", "wm_l5", "wm_l6", "ee_b") else 0.0
        d2 = inertia.lever[0] ** 2 + (inertia.lever[1] + side) ** 2
        axis_inertia += inertia.inertia[2, 2] + inertia.mass * float(d2)
    assert tau[0] == pytest.approx(axis_inertia * 0.5, rel=1e-9)


def test_si_load_ratio_uses_the_published_hotdock_limits(wm_scene):
    limits = wm_scene.robot.si_limits("ee_a")
    assert (limits.axial, limits.shear, limits.bending, limits.torsion) == (250, 250, 204, 100)
    wrench = pin.Force(np.array([30.0, 40.0, 125.0]), np.array([0.0, 102.0, 10.0]))
    # shear 50/250, axial 125/250, bending 102/204, torsion 10/100 -> 0.5
    assert limits.ratio(wrench) == pytest.approx(0.5)


def test_the_grasp_si_carries_the_held_objects_weight(wm_scene):
    """By hand: held still, the end effector pushes the object up with its weight, m g; the
    moment about the grasp SI is that weight times the lever from the SI to the object's
    centre (0.175 m along the SI axis for module_1's top SI: no moment when the axis is
    vertical)."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    base = mating_frame(pose(), 1)
    dynamics = GroundedDynamics(rooted, wm_scene, base, Grasp("module_1", "ee_b", "module_1/top", 1))
    assert GroundedDynamics(rooted, wm_scene, base).grasp_wrench() is None
    straight = np.zeros(robot.nq)  # arm straight up: ee_b's SI axis points up
    dynamics.torques(rooted.to_model(straight))
    wrench = dynamics.grasp_wrench()
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(straight))
    si_world = base * data.oMf[rooted.frame_id("ee_b_si")]
    force_world = si_world.rotation @ wrench.linear
    assert force_world == pytest.approx([0.0, 0.0, 10.0 * G], abs=1e-9)
    assert np.linalg.norm(wrench.angular) == pytest.approx(0.0, abs=1e-9)
    # Arm flat along +x: the SI axis is horizontal, the weight acts 0.175 m out along it.
    dynamics.torques(rooted.to_model(_arm_flat(robot)))
    moment = np.linalg.norm(dynamics.grasp_wrench().angular)
    assert moment == pytest.approx(10.0 * G * 0.175, rel=1e-9)
