"""The robots' descriptions and the models rooted at each end effector."""

import importlib.util
import math
import sys

import numpy as np
import pinocchio as pin
import pytest
from project_paths import ROOT

from locoman_common.spatial import mating_frame, pose


def _generator():
    spec = importlib.util.spec_from_file_location("urdf_generate", ROOT / "urdf" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_committed_urdfs_are_what_the_generator_writes():
    for name, text in _generator().generated().items():
        assert (ROOT / "urdf" / name).read_text() == text, f"run python urdf/generate.py ({name})"


@pytest.mark.parametrize("scene_name, mass, joints, roots", [
    ("wm", 14.0, 7, {"ee_a", "ee_b"}),
    ("mar", 50.0, 15, {"ee_l", "ee_r", "torso_ee"}),
])
def test_published_masses_and_structure(wm_scene, mar_scene, scene_name, mass, joints, roots):
    robot = (wm_scene if scene_name == "wm" else mar_scene).robot
    assert robot.total_mass == pytest.approx(mass, rel=1e-12)
    assert robot.nq == joints
    assert set(robot.end_effectors) == roots
    assert np.all(robot.velocity_limit == pytest.approx(0.35))
    assert np.all(robot.acceleration_limit == pytest.approx(0.5))
    assert set(robot.effort_limit) <= {60.0, 150.0, 200.0}


def test_every_link_inertia_is_physical(any_scene):
    for link in any_scene.robot.tree.links.values():
        if link.inertia is not None:
            eigen = np.linalg.eigvalsh(link.inertia.inertia)
            assert eigen.min() > 0, link.name
            # Triangle inequality of principal moments.
            assert eigen[0] + eigen[1] >= eigen[2] - 1e-12, link.name


def test_world_poses_agree_from_every_root(any_scene):
    """The same physical configuration gives the same link poses whichever end effector is
    the root: poses from root A equal A's pose of root B times the poses from root B."""
    robot = any_scene.robot
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(robot.lower, robot.upper)
        poses = {}
        for ee in robot.end_effectors:
            rooted = robot.rooted(ee)
            data = rooted.model.createData()
            pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
            poses[ee] = {link: data.oMf[f].copy() for link, f in rooted.link_frames.items()}
        first, *others = robot.end_effectors
        for other in others:
            other_root = poses[first][robot.end_effectors[other].interface_link]
            for link, seen in poses[first].items():
                assert np.allclose((other_root * poses[other][link]).homogeneous,
                                   seen.homogeneous, atol=1e-12), (other, link)


def test_joint_vectors_map_between_physical_and_model_order(any_scene):
    robot = any_scene.robot
    q = np.arange(robot.nq, dtype=float)
    for ee in robot.end_effectors:
        rooted = robot.rooted(ee)
        assert np.array_equal(rooted.to_physical(rooted.to_model(q)), q)
        names = [rooted.model.names[j] for j in range(1, rooted.model.njoints)]
        assert names == [robot.joint_names[int(i)] for i in rooted.to_model(q)]


def test_straight_wm_is_1_6_m_from_face_to_face(wm_scene):
    """1.6 m along the arm, and 0.10 m aside: the elbow offset along the elbow axis (+y of
    ee_a). Each root SI's frame is its end effector's turned by pi about x (y and z flip),
    and the far SI is +0.10 m along y of the root end effector (ee_b is ee_a seen from the
    other end), so both read (0, -0.10, -1.6)."""
    robot = wm_scene.robot
    for ee, other in (("ee_a", "ee_b_si"), ("ee_b", "ee_a_si")):
        rooted = robot.rooted(ee)
        data = rooted.model.createData()
        pin.framesForwardKinematics(rooted.model, data, np.zeros(robot.nq))
        far = data.oMf[rooted.frame_id(other)]
        # The root SI's z points into the support, so the arm extends along -z.
        assert np.allclose(far.translation, [0, -0.1, -1.6], atol=1e-12)
        assert np.allclose(far.rotation[:, 2], [0, 0, -1], atol=1e-12)


def test_shoulder_pitch_of_90_degrees_lays_the_arm_flat(wm_scene):
    """By hand: ee_a on a floor support, wm_j3 (0.25 m above the face) pitched +90 deg about
    y turns the remaining 1.35 m of arm from +z to +x; the elbow offset lies along the pitch
    axis, so it stays 0.10 m along +y."""
    robot = wm_scene.robot
    rooted = robot.rooted("ee_a")
    base = mating_frame(pose(), 1)
    q = robot.physical_vector({name: 0.0 for name in robot.joint_names})
    q[robot.joint_index("wm_j3")] = math.pi / 2
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    tip = base * data.oMf[rooted.frame_id("ee_b_si")]
    assert np.allclose(tip.translation, [1.35, 0.1, 0.25], atol=1e-12)
    assert np.allclose(tip.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_joint_limits_are_the_urdfs_in_both_orders(any_scene):
    robot = any_scene.robot
    for ee in robot.end_effectors:
        rooted = robot.rooted(ee)
        assert np.array_equal(rooted.to_physical(rooted.model.lowerPositionLimit), robot.lower)
        assert np.array_equal(rooted.to_physical(rooted.model.upperPositionLimit), robot.upper)
        assert np.array_equal(rooted.to_physical(rooted.model.effortLimit), robot.effort_limit)
