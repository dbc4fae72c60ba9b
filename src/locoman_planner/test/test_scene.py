"""Scenes load, and a bad file is rejected with the file, the key and the problem named."""

import copy

import numpy as np
import pytest
import yaml
from project_paths import ROOT, WM_SCENE

from locoman_common.config import ConfigError
from locoman_planner.model.scene import load_scene


def test_mosar_demonstrator(wm_scene):
    assert wm_scene.robot.name == "mosar_wm"
    assert len(wm_scene.objects) == 6
    assert np.allclose(wm_scene.gravity, [0, 0, -9.81])
    masses = [o.mass for o in wm_scene.objects.values()]
    assert min(masses) >= 8.6 and max(masses) <= 12.7
    on_servicer = [o for o, latch in wm_scene.object_latches.items()
                   if latch.support.startswith("servicer/")]
    assert len(on_servicer) == 4
    normals = {tuple(np.round(s.pose.rotation[:, 2], 6)) for s in wm_scene.supports.values()}
    assert (0.0, 0.0, 1.0) in normals and (-1.0, 0.0, 0.0) in normals  # horizontal and vertical


def test_mirror_telescope(mar_scene):
    assert mar_scene.robot.name == "mirror_mar"
    assert len(mar_scene.objects) == 19
    assert np.allclose(mar_scene.gravity, [0, 0, -9.81 / 20])
    assert all(o.mass == 12.0 for o in mar_scene.objects.values())


def test_modules_sit_on_their_supports(any_scene):
    for object_id, latch in any_scene.object_latches.items():
        obj = any_scene.objects[object_id]
        placed = any_scene.object_pose(object_id)
        si = placed * obj.interfaces[latch.interface].pose
        support = any_scene.supports[latch.support].pose
        assert np.allclose(si.translation, support.translation, atol=1e-12)
        # The object lies on the support's outer side: its centre is along the normal.
        offset = placed.translation - support.translation
        assert offset @ support.rotation[:, 2] > 0


def test_occupants_in_the_initial_state(wm_scene):
    assert wm_scene.occupant("servicer/s1") == "ee_a"
    assert wm_scene.occupant(wm_scene.object_latches["module_4"].support) == "module_4/bottom"
    assert wm_scene.occupant("client/c1") == ""


def _write(tmp_path, data):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture
def wm_data():
    data = yaml.safe_load(WM_SCENE.read_text())
    data["robot"] = str(ROOT / "config" / "robots" / "mosar_wm.yaml")
    return data


def _edit(data, change):
    data = copy.deepcopy(data)
    change(data)
    return data


BAD = {
    "unknown top-level key": (lambda d: d.update(colour="red"),
                              ["colour: unknown key", "known here: bodies"]),
    "unknown nested key": (lambda d: d["supports"][2].update(sitype="hotdock"),
                           ["supports[2]", "sitype", "unknown key"]),
    "gravity of two numbers": (lambda d: d.update(gravity=[0, -9.81]),
                               ["gravity", "list of 3 finite numbers"]),
    "negative mass": (lambda d: d["objects"][1].update(mass=-3),
                      ["objects[1].mass", "> 0"]),
    "rotation index 5": (lambda d: d["objects"][0]["latched_to"].update(rotation_index=5),
                         ["objects[0].latched_to.rotation_index", "one of 1, 2, 3, 4"]),
    "a string for a number": (lambda d: d["objects"][0].update(mass="heavy"),
                              ["objects[0].mass", "finite number"]),
    "duplicate support id": (lambda d: d["supports"][3].update(id=d["supports"][0]["id"]),
                             ["supports", "duplicate support id 'servicer/s1'"]),
    "duplicate object id": (lambda d: d["objects"][2].update(id="module_1"),
                            ["objects", "duplicate object id 'module_1'"]),
    "support on a missing body": (lambda d: d["supports"][0].update(body="hangar"),
                                  ["supports[0].body", "'hangar'"]),
    "latch to a missing support": (lambda d: d["objects"][0]["latched_to"].update(support="x/9"),
                                   ["objects[0].latched_to.support", "'x/9'"]),
    "latch by a foreign interface": (
        lambda d: d["objects"][0]["latched_to"].update(interface="module_2/top"),
        ["objects[0].latched_to.interface", "'module_2/top'"]),
    "base on a missing support": (lambda d: d["initial_state"].update(base_support="nowhere"),
                                  ["initial_state.base_support", "'nowhere'"]),
    "unknown end effector": (lambda d: d["initial_state"].update(grounded_end_effector="ee_c"),
                             ["initial_state.grounded_end_effector", "'ee_c'"]),
    "unknown joint": (lambda d: d["initial_state"]["joint_positions"].update(wm_j9=0.1),
                      ["initial_state.joint_positions", "'wm_j9'"]),
    "joint beyond its limit": (lambda d: d["initial_state"]["joint_positions"].update(wm_j4=3.0),
                               ["initial_state.joint_positions", "wm_j4", "outside its limits"]),
    "two objects on one support": (
        lambda d: d["objects"][1]["latched_to"].update(support=d["objects"][0]["latched_to"]["support"]),
        ["module_2", "already occupies"]),
    "missing required key": (lambda d: d.pop("gravity"), ["gravity", "required but missing"]),
    "missing robot file": (lambda d: d.update(robot="nope.yaml"), ["robot", "does not exist"]),
}


@pytest.mark.parametrize("case", sorted(BAD), ids=lambda c: c.replace(" ", "_"))
def test_bad_scene_is_rejected_naming_file_key_and_problem(tmp_path, wm_data, case):
    change, expected = BAD[case]
    path = _write(tmp_path, _edit(wm_data, change))
    with pytest.raises(ConfigError) as error:
        load_scene(path)
    message = str(error.value)
    assert message.startswith(str(path)), message
    for part in expected:
        assert part in message, message


def test_not_yaml_at_all(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="broken.yaml: not valid YAML"):
        load_scene(path)


def test_bad_robot_configuration_names_its_own_file(tmp_path, wm_data):
    robot = yaml.safe_load((ROOT / "config" / "robots" / "mosar_wm.yaml").read_text())
    robot["urdf"] = str(ROOT / "urdf" / "mosar_wm.urdf")
    robot["acceleration_limits"]["wm_j8"] = 0.4
    robot_path = tmp_path / "robot.yaml"
    robot_path.write_text(yaml.safe_dump(robot))
    wm_data["robot"] = str(robot_path)
    with pytest.raises(ConfigError, match=r"robot.yaml: acceleration_limits: unknown joint 'wm_j8'"):
        load_scene(_write(tmp_path, wm_data))


def test_the_committed_telescope_is_what_its_generator_writes(tmp_path):
    import runpy
    import shutil

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    shutil.copy(ROOT / "config" / "scenes" / "generate_telescope.py", scenes)
    runpy.run_path(str(scenes / "generate_telescope.py"), run_name="__main__")
    assert ((scenes / "mirror_telescope.yaml").read_text()
            == (ROOT / "config" / "scenes" / "mirror_telescope.yaml").read_text())
