"""The modular MIRROR: its assemblies' trees (planner) and URDFs (validator), checked against
the URDF, against each other, and against cases computed by hand."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from project_paths import ROOT

from locoman_common.config import ConfigError, read_text
from locoman_common.modules import assembled_tree
from locoman_common.robot import load_robot_config
from locoman_common.urdf import read_urdf
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import Robot
from locoman_planner.model.scene import load_scene
from locoman_validator.assembly import assembled_urdf

MAR_FILE = ROOT / "config" / "robots" / "mirror_mar.yaml"
ARM_LENGTH = 0.15 * 1.125 + (4 * 0.05 + 2 * 0.55 + 0.15) * 1.125  # base SI face to tip, m
ARM_MASS = 7 * 1.0 + 2 * 3.85 + 1.3  # kg: joint housings (J1 carried by its base), booms, HOTDOCK


def _robot(assembly=None) -> Robot:
    return Robot(load_robot_config(MAR_FILE, assembly))


def _monolithic() -> Robot:
    config = load_robot_config(MAR_FILE)
    return Robot(dataclasses.replace(config, modular=None, assembly=None))


def test_the_urdfs_assembly_is_the_urdf_number_for_number():
    urdf = read_urdf(ROOT / "urdf" / "mirror_mar.urdf")
    config = load_robot_config(MAR_FILE)
    tree = assembled_tree(urdf, config.modular, config.modular.assemblies[config.assembly])
    assert list(tree.links) == list(urdf.links)
    for name, link in urdf.links.items():
        other = tree.links[name]
        assert (link.inertia is None) == (other.inertia is None)
        if link.inertia is not None:
            assert np.array_equal(link.inertia.matrix(), other.inertia.matrix())
        assert [(s, p.homogeneous.tolist()) for s, p in link.collisions] == \
            [(s, p.homogeneous.tolist()) for s, p in other.collisions]
    assert len(tree.joints) == len(urdf.joints)
    for a, b in zip(urdf.joints, tree.joints):
        assert (a.name, a.kind, a.parent, a.child, a.lower, a.upper, a.effort, a.velocity) == \
            (b.name, b.kind, b.parent, b.child, b.lower, b.upper, b.effort, b.velocity)
        assert np.array_equal(a.origin.homogeneous, b.origin.homogeneous)
        assert np.array_equal(a.axis, b.axis)


@pytest.mark.parametrize("root", ["ee_l", "ee_r", "torso_ee"])
def test_the_modular_mar_has_the_monolithic_models(root):
    modular, monolithic = _robot().rooted(root), _monolithic().rooted(root)
    a, b = modular.model, monolithic.model
    assert a.njoints == b.njoints and list(a.names) == list(b.names)
    for i in range(a.njoints):
        assert np.array_equal(a.jointPlacements[i].homogeneous, b.jointPlacements[i].homogeneous)
        assert np.array_equal(a.inertias[i].matrix(), b.inertias[i].matrix())
    assert [f.name for f in a.frames] == [f.name for f in b.frames]
    assert all(np.array_equal(f.placement.homogeneous, g.placement.homogeneous)
               for f, g in zip(a.frames, b.frames))
    assert np.array_equal(modular.physical_of_model, monolithic.physical_of_model)
    assert [(g.link, g.shape, g.placement.homogeneous.tolist()) for g in modular.geometry] == \
        [(g.link, g.shape, g.placement.homogeneous.tolist()) for g in monolithic.geometry]


def test_each_assembly_has_its_modules_joints_end_effectors_and_mass():
    mar = _robot()
    assert mar.assembly == "mar" and mar.nq == 15 and mar.total_mass == pytest.approx(50.0)
    one_arm = _robot("torso_arm_l")
    assert set(one_arm.end_effectors) == {"ee_l", "torso_ee"}
    assert one_arm.joint_names == [f"arm_l_j{i}" for i in range(1, 8)] + ["torso_j1"]
    # A parked arm takes its 15 kg away; the torso keeps the shoulder blocks (J1 housings).
    assert mar.total_mass - one_arm.total_mass == pytest.approx(ARM_MASS, abs=1e-12)
    walker = _robot("in_series")
    # arm_l's free base is a foot; ee_l holds arm_r's base.
    assert set(walker.end_effectors) == {"arm_l_base", "ee_r"}
    assert walker.end_effectors["arm_l_base"].link == "arm_l_l1"
    assert walker.nq == 14 and walker.total_mass == pytest.approx(2 * ARM_MASS, abs=1e-12)


def test_the_straight_walker_is_two_arms_long_with_its_end_faces_opposed():
    walker = _robot("in_series")
    rooted = walker.rooted("arm_l_base")
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, np.zeros(walker.nq))
    tip = pin.SE3(data.oMf[rooted.frame_id("ee_r_si")])  # a copy: oMf is overwritten
    # The base SI's z points out of its face, away from its arm: the arms run along -z.
    assert np.allclose(tip.translation, [0.0, 0.0, -2 * ARM_LENGTH], atol=1e-12)
    assert np.allclose(tip.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    # A quarter turn of arm_r's J1 turns ee_r's face a quarter turn about the common axis.
    q = np.zeros(walker.nq)
    q[walker.joint_index("arm_r_j1")] = math.pi / 2
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    turned = data.oMf[rooted.frame_id("ee_r_si")]
    assert np.allclose(turned.translation, tip.translation, atol=1e-12)
    assert abs(abs(turned.rotation[:, 0] @ tip.rotation[:, 1]) - 1.0) < 1e-12


@pytest.mark.parametrize("assembly", ["mar", "torso_arm_l", "torso_arm_r", "in_series"])
def test_the_validators_urdf_of_an_assembly_moves_as_the_planners_tree(assembly):
    robot = _robot(assembly)
    config = robot.config
    text = assembled_urdf(read_text(config.urdf), config.modular,
                          config.modular.assemblies[assembly])
    model = pin.buildModelFromXML(text)
    data = model.createData()
    assert sorted(model.names[1:]) == sorted(robot.joint_names)
    assert sum(i.mass for i in model.inertias) == pytest.approx(robot.total_mass, abs=1e-12)
    root = next(iter(robot.end_effectors))
    rooted = robot.rooted(root)
    ours = rooted.model.createData()
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(robot.lower, robot.upper)
        pin.framesForwardKinematics(rooted.model, ours, rooted.to_model(q))
        pin.framesForwardKinematics(
            model, data, np.array([q[robot.joint_index(n)] for n in model.names[1:]]))
        base = data.oMf[model.getFrameId(robot.end_effectors[root].interface_link)]
        for ee in robot.end_effectors.values():
            theirs = base.actInv(data.oMf[model.getFrameId(ee.interface_link)])
            mine = ours.oMf[rooted.frame_id(ee.interface_link)]
            assert np.allclose(theirs.homogeneous, mine.homogeneous, atol=1e-12)


def test_the_planners_urdf_of_an_assembly_reads_back_as_its_tree(tmp_path):
    walker = _robot("in_series")
    path = tmp_path / "walker.urdf"
    path.write_text(walker.urdf_text)
    tree = read_urdf(path)
    assert list(tree.links) == list(walker.tree.links)
    for a, b in zip(tree.joints, walker.tree.joints):
        assert (a.name, a.parent, a.child) == (b.name, b.parent, b.child)
        assert np.allclose(a.origin.homogeneous, b.origin.homogeneous, atol=1e-15)
    assert _robot().urdf_text == (ROOT / "urdf" / "mirror_mar.urdf").read_text()


def test_the_walkers_grounded_si_carries_both_arms_weight_at_rest(mar_scene):
    walker = _robot("in_series")
    scene = dataclasses.replace(mar_scene, robot=walker)
    rooted = walker.rooted("arm_l_base")
    base = pin.SE3(np.diag([1.0, -1.0, -1.0]), np.zeros(3))  # on a support facing up
    dynamics = GroundedDynamics(rooted, scene, base)
    rng = np.random.default_rng(2)
    weight = 2 * ARM_MASS * np.linalg.norm(scene.gravity)  # 32 kg at g/20: 15.7 N
    for _ in range(3):
        dynamics.torques(rooted.to_model(rng.uniform(walker.lower, walker.upper)))
        force = base.rotation @ dynamics.si_wrench().linear
        assert np.allclose(force, [0.0, 0.0, weight], atol=1e-9)


def _robot_file(tmp_path: Path, change) -> Path:
    data = yaml.safe_load(MAR_FILE.read_text())
    data["urdf"] = str(ROOT / "urdf" / "mirror_mar.urdf")
    change(data)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _assembly(data, name):
    return next(a for a in data["assemblies"] if a["id"] == name)


@pytest.mark.parametrize("change, words", [
    (lambda d: _assembly(d, "in_series")["modules"].append("arm_x"), "unknown module 'arm_x'"),
    (lambda d: _assembly(d, "in_series")["mates"][0].update(b="ee_r"),
     "'arm_r' would join by 'ee_r', which is not its base"),
    (lambda d: _assembly(d, "in_series")["mates"][0].update(a="torso_mount_l"),
     "'torso_mount_l' is on module 'torso', which is not in the assembly"),
    (lambda d: _assembly(d, "torso_arm_l")["mates"].append(
        {"a": "torso_mount_r", "b": "arm_l_base", "rotation_index": 1}),
     "interface 'arm_l_base' is mated twice"),
    (lambda d: _assembly(d, "torso_arm_l").update(mates=[]), "'arm_l' is not mated"),
    (lambda d: _assembly(d, "mar")["mates"][0].update(rotation_index=2),
     "puts 'arm_l_base' 0.000 m and 1.571 rad from where the URDF has it"),
    (lambda d: d["modules"][0]["links"].remove("torso_ee"), "'torso_ee' is in no module"),
    (lambda d: d["modules"][1].pop("base"), "so it needs a base"),
])
def test_a_bad_module_description_is_named(tmp_path, change, words):
    with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
        load_robot_config(_robot_file(tmp_path, change))


def test_an_assembly_the_robot_file_does_not_allow_is_named(tmp_path):
    with pytest.raises(ConfigError, match="no assembly 'arm_l_alone' .it allows: mar, "
                       "torso_arm_l, torso_arm_r, in_series"):
        load_robot_config(MAR_FILE, "arm_l_alone")
    with pytest.raises(ConfigError, match="describes no modules"):
        load_robot_config(ROOT / "config" / "robots" / "mosar_wm.yaml", "mar")


def _scene_file(tmp_path: Path, assembly: str, joints: str = "{}") -> Path:
    text = (ROOT / "config" / "scenes" / "mirror_gallery.yaml").read_text()
    text = text.replace("robot: ../robots/mirror_mar.yaml",
                        f"robot: {MAR_FILE.as_posix()}\nassembly: {assembly}")
    text = text.replace("joint_positions: {}", f"joint_positions: {joints}")
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    return path


def test_a_scene_picks_its_robots_assembly(tmp_path):
    scene = load_scene(_scene_file(tmp_path, "torso_arm_l"))
    assert scene.robot.assembly == "torso_arm_l" and scene.robot.nq == 8
    assert set(scene.robot.end_effectors) == {"ee_l", "torso_ee"}
    with pytest.raises(ConfigError, match="no assembly 'nope'"):
        load_scene(_scene_file(tmp_path, "nope"))
    with pytest.raises(ConfigError, match="has no joint 'arm_r_j2'"):  # the parked arm's
        load_scene(_scene_file(tmp_path, "torso_arm_l", "{arm_r_j2: 0.1}"))
    with pytest.raises(ConfigError, match="has no end effector 'ee_l' .it has ee_r, arm_l_base"):
        load_scene(_scene_file(tmp_path, "in_series"))  # ee_l holds arm_r there
