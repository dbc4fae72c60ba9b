"""Kinetostatic configurations (issue 21): ``least_loaded`` moves an IK solution within the
pose task's null space to the least static load, by the objective ``kinetostatic_key``.

The hand-checked cases use a planar 4R arm built here (``planar_arm``): four unit links in
the vertical x-z plane of its root SI's frame, gravity -z, joints about y, 1 kg at each
link's middle. Its tip is pinned at (1, 0, 1) m, pointing +x: joint 4 sits then at
(0, 0, 1), one link above the root, and links 1-3 with the root-to-joint-4 line form an
equilateral four-bar. On its parallelogram branch link 1 is u = (u_x, u_z), |u| = 1, link 2
is vertical and link 3 is -u: a one-parameter family (u_x), so a 6-D target leaves one
null-space direction with 4 joints (fewer than 7: the chain's length is not its redundancy).
Link midpoints, x: u_x/2, u_x, u_x/2, 1/2, so with g = 9.81 m/s^2 the static torques are
(each joint's load is the weight beyond it times its lever arm):
  tau_1 = g (2 u_x + 1/2),   tau_2 = tau_3 = g (1/2 - 3/2 u_x),   tau_4 = g / 2  (N m),
and the root SI's bending moment is g |2 u_x + 1/2| (its force, 4 g, is the weight).
"""

import math
import types

import numpy as np
import pinocchio as pin
import pytest

from locoman_common.robot import EndEffector, RobotConfig, SiLimits
from locoman_common.spatial import mating_frame
from locoman_common.state import ContactState, Grasp
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import Robot
from locoman_planner.motion.ik import (
    IkOptions,
    kinetostatic_key,
    least_loaded,
    null_space,
    rest_ratios,
)
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest

G = 9.81
TIP = pin.SE3(np.eye(3), np.array([1.0, 0.0, 1.0]))  # the pinned tip, root SI frame
LINK = "ee_b_si"


def _urdf(efforts: tuple[float, ...]) -> str:
    links = ['<link name="ee_a"/>', '<link name="ee_a_si"/>', '<link name="ee_b_si"/>']
    joints = ['<joint name="a_si" type="fixed"><parent link="ee_a"/><child link="ee_a_si"/>'
              '</joint>']
    parent = "ee_a_si"
    for i, effort in enumerate(efforts, start=1):
        # A point-like 1 kg at the link's middle (the rotational inertia plays no part at rest).
        links.append(f'<link name="l{i}"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
                     '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>'
                     '</inertial></link>')
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                      f'<child link="l{i}"/><origin xyz="{0.0 if i == 1 else 1.0} 0 0"/>'
                      '<axis xyz="0 1 0"/>'
                      f'<limit lower="-6" upper="6" velocity="1" effort="{effort}"/></joint>')
        parent = f"l{i}"
    joints.append(f'<joint name="b_si" type="fixed"><parent link="{parent}"/>'
                  '<child link="ee_b_si"/><origin xyz="1 0 0"/></joint>')
    return '<robot name="planar_arm">' + "".join(links + joints) + "</robot>"


def planar_arm(tmp_path, efforts: tuple[float, ...], si: SiLimits):
    """(rooted model at ee_a, its dynamics standing on an upright SI): the smallest honest
    stand-in for a scene, since GroundedDynamics reads only gravity, the robot and the
    objects of one."""
    urdf = tmp_path / "planar_arm.urdf"
    urdf.write_text(_urdf(efforts))
    ends = {"ee_a": EndEffector("ee_a", "ee_a", "ee_a_si", "si", True),
            "ee_b": EndEffector("ee_b", "ee_b_si", "ee_b_si", "si", True)}
    robot = Robot(RobotConfig("planar_arm", urdf, ends, {"*": 1.0}, {"si": si}, {},
                              tmp_path / "planar_arm.yaml"))
    rooted = robot.rooted("ee_a")
    scene = types.SimpleNamespace(gravity=np.array([0.0, 0.0, -G]), robot=robot, objects={})
    return rooted, GroundedDynamics(rooted, scene, pin.SE3.Identity())


def parallelogram(rooted, u_x: float) -> np.ndarray:
    """The model configuration of the family with link 1 along (u_x, u_z > 0)."""
    q1 = -math.atan2(math.sqrt(1.0 - u_x * u_x), u_x)  # a positive turn about y takes x to -z
    vertical, back = -math.pi / 2, q1 + math.pi  # links 2 and 3's directions
    return rooted.to_model(np.array([q1, vertical - q1, back - vertical, -back]))


def u_x_of(rooted, q: np.ndarray) -> float:
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, q)
    return float(data.oMf[rooted.frame_id("l2")].translation[0])


def on_tip(rooted, q: np.ndarray) -> bool:
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, q)
    return bool(np.allclose(data.oMf[rooted.frame_id(LINK)].homogeneous, TIP.homogeneous,
                            atol=1e-6))


HUGE = SiLimits(1e4, 1e4, 1e4, 1e4)
STEPS = IkOptions(null_space_steps=100)


def test_the_four_joint_planar_arm_is_redundant_for_a_6d_target(tmp_path):
    """Rank 3 (x, z, pitch) of 6 rows: one null-space direction, though 4 <= 6 joints."""
    rooted, _ = planar_arm(tmp_path, (1.0, 100.0, 100.0, 100.0), HUGE)
    q = parallelogram(rooted, 0.1)
    data = rooted.model.createData()
    jacobian = pin.computeFrameJacobian(rooted.model, data, q, rooted.frame_id(LINK), pin.LOCAL)
    basis = null_space(jacobian)
    assert basis.shape == (4, 1)
    assert np.allclose(jacobian @ basis, 0.0, atol=1e-9)


def test_least_loaded_finds_the_hand_computed_least_torque_posture(tmp_path):
    """Efforts 1, 100, 100, 100 N m. By the module's formulas the ratios are
    |2 u_x + 1/2| g / 1, (1/2 - 3/2 u_x) g / 100 (twice) and 0.049: joint 1's dominates
    except near u_x = -1/4 (centre of mass over the root, tau_1 = 0, where joints 2-3 have
    0.875 g / 100 = 0.0858). The largest ratio is least where joint 1's rising ratio meets
    joints 2-3's falling one: 2 u_x + 1/2 = (1/2 - 3/2 u_x) / 100, u_x = -0.495 / 2.015 =
    -0.245658, ratio g (1/2 + 3/2 * 0.245658) / 100 = 0.085199. From u_x = 0.1 (ratio 6.87)."""
    rooted, dynamics = planar_arm(tmp_path, (1.0, 100.0, 100.0, 100.0), HUGE)
    start = parallelogram(rooted, 0.1)
    assert on_tip(rooted, start)
    assert dynamics.torque_ratio(dynamics.torques(start)) == pytest.approx(G * 0.7)
    settled = least_loaded(rooted, LINK, TIP, start, dynamics, STEPS)
    assert on_tip(rooted, settled)
    assert u_x_of(rooted, settled) == pytest.approx(-0.495 / 2.015, abs=2e-3)
    assert dynamics.torque_ratio(dynamics.torques(settled)) == pytest.approx(0.085199, abs=2e-4)


def test_least_loaded_lowers_the_grounded_si_bending_by_the_centre_of_mass(tmp_path):
    """Efforts 1e4 N m (torque ratios below 1e-3), SI bending limit 1 N m: the SI's bending
    ratio, g |2 u_x + 1/2| / 1, dominates; it vanishes at u_x = -1/4, the centre of mass
    over the root SI. A descent on the torques alone would stop at u_x = 0, where the
    largest torque ratio is least (tau_1 = tau_2 = g/2) and the bending ratio g/2 = 4.9."""
    rooted, dynamics = planar_arm(tmp_path, (1e4,) * 4, SiLimits(1e4, 1e4, 1.0, 1e4))
    start = parallelogram(rooted, 0.1)
    bending = rooted.model.nv + 2  # rest_ratios: the joints, then axial, shear, bending, torsion
    assert rest_ratios(dynamics, start)[bending] == pytest.approx(G * 0.7)
    settled = least_loaded(rooted, LINK, TIP, start, dynamics, STEPS)
    assert on_tip(rooted, settled)
    assert u_x_of(rooted, settled) == pytest.approx(-0.25, abs=2e-3)
    assert rest_ratios(dynamics, settled)[bending] < 0.05  # g |2 u_x + 1/2| at 2e-3 off


def test_off_returns_the_ik_solution_unchanged(tmp_path):
    rooted, dynamics = planar_arm(tmp_path, (1.0, 100.0, 100.0, 100.0), HUGE)
    start = parallelogram(rooted, 0.1)
    kept = start.copy()
    assert least_loaded(rooted, LINK, TIP, start, dynamics, IkOptions(kinetostatic=False)) \
        is start
    assert np.array_equal(start, kept)
    with pytest.raises(ValueError):
        IkOptions(kinetostatic=1)


def test_same_start_same_configuration(tmp_path):
    rooted, dynamics = planar_arm(tmp_path, (1.0, 100.0, 100.0, 100.0), HUGE)
    start = parallelogram(rooted, 0.3)
    first = least_loaded(rooted, LINK, TIP, start, dynamics, STEPS)
    assert np.array_equal(first, least_loaded(rooted, LINK, TIP, start.copy(), dynamics, STEPS))


def test_where_a_weight_is_the_largest_load_the_torque_ratio_decides(tmp_path):
    """Where the SI's axial load (the weight, 4 g / 10 N = 3.924) is the largest ratio, the
    largest torque ratio decides. Efforts 1e3 N m: at u_x = 0 every joint has g / 2
    (0.004905), at u_x = 0.1 joint 1 has 0.7 g (0.006867): u_x = 0 is lighter, though the
    largest ratio is the same; and least_loaded, from u_x = 0.1, goes there (the torque
    ratios' hand minimum: tau_1 = tau_2, 2 u_x + 1/2 = 1/2 - 3/2 u_x)."""
    rooted, dynamics = planar_arm(tmp_path, (1e3,) * 4, SiLimits(10.0, 1e4, 1e4, 1e4))
    near, far = parallelogram(rooted, 0.0), parallelogram(rooted, 0.1)
    assert kinetostatic_key(dynamics, near) == pytest.approx((4 * G / 10, G / 2e3))
    assert kinetostatic_key(dynamics, far) == pytest.approx((4 * G / 10, 0.7 * G / 1e3))
    assert kinetostatic_key(dynamics, near) < kinetostatic_key(dynamics, far)
    settled = least_loaded(rooted, LINK, TIP, far, dynamics, STEPS)
    assert u_x_of(rooted, settled) == pytest.approx(0.0, abs=2e-3)


def test_rest_derivatives_match_finite_differences(wm_scene):
    """The WM holding module_3 on ee_b: the torques', the grounded SI's and the grasp's
    derivatives by q against central differences."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    base = mating_frame(wm_scene.supports["servicer/s1"].pose, 2)
    grasp = Grasp("module_3", "ee_b", "module_3/top", 2)
    dynamics = GroundedDynamics(rooted, wm_scene, base, grasp)
    q = rooted.to_model(robot.home) + 0.1
    rest = dynamics.rest_derivatives(q)
    eps = 1e-6
    for j in range(rooted.model.nv):
        step = np.zeros(rooted.model.nv)
        step[j] = eps
        ahead, behind = dynamics.rest_derivatives(q + step), dynamics.rest_derivatives(q - step)
        assert np.allclose((ahead.torques - behind.torques) / (2 * eps),
                           rest.torque_slopes[:, j], atol=1e-4)
        assert np.allclose((ahead.si_wrench - behind.si_wrench) / (2 * eps),
                           rest.si_slopes[:, j], atol=1e-4)
        assert np.allclose((ahead.grasp_wrenches[0] - behind.grasp_wrenches[0]) / (2 * eps),
                           rest.grasp_slopes[0][:, j], atol=1e-4)
    assert np.abs(rest.grasp_slopes[0]).max() > 1.0  # the grasp's load does change here


@pytest.mark.parametrize("kinetostatic", [True, False])
def test_rotation_indices_are_ordered_by_the_static_torque_and_repeat(wm_scene, kinetostatic):
    """The path planner's goal candidates for a step (one per rotation index), settled or
    not: least static torque ratio at the latched-ready end first (the plans' cost; the
    kinetostatic key as the order, even as a tie-break only, sent test_step_off's dual-arm
    walk where the arms could not reach). Same request, same goals."""
    planner = PathPlanner(wm_scene, PathOptions(ik=IkOptions(kinetostatic=kinetostatic)))
    request = PathRequest(ContactState.initial(wm_scene), goal_interface="servicer/s3", seed=4)
    context = planner.context(request.start)
    goals = planner.goals.find(request, context, "ee_b", math.inf)
    assert goals.ok and len(goals.value) > 1, goals.message
    torque = [context.dynamics.torque_ratio(context.dynamics.torques(approach[-1]))
              for _, _, _, approach in goals.value]
    assert torque == sorted(torque)
    again = PathPlanner(wm_scene, PathOptions(ik=IkOptions(kinetostatic=kinetostatic)))
    repeat = again.goals.find(request, again.context(request.start), "ee_b", math.inf)
    assert [g[1] for g in repeat.value] == [g[1] for g in goals.value]
    assert all(np.array_equal(a[2], b[2]) for a, b in zip(repeat.value, goals.value))
