"""Files that cannot be used (unreadable, not UTF-8, not the right shape) are rejected with
one line that names the file: the scene, the robot file it names and the URDF alike."""

import os

import pytest
import yaml
from project_paths import ROOT, WM_SCENE

import locoman_common.config as config
from locoman_common.config import ConfigError
from locoman_common.urdf import read_urdf
from locoman_planner.model.scene import load_scene

WM_ROBOT = ROOT / "config" / "robots" / "mosar_wm.yaml"
WM_URDF = ROOT / "urdf" / "mosar_wm.urdf"


def _rejected(path, *expected) -> str:
    with pytest.raises(ConfigError) as error:
        load_scene(path)
    message = str(error.value)
    assert "\n" not in message, message
    assert message.startswith(str(path)), message
    for part in expected:
        assert part in message, message
    return message


# name -> (file content as bytes, words the message must hold)
BAD_FILES = {
    "latin-1 byte": (b"name: caf\xe9\n", ["not UTF-8", "0xe9", "line 1"]),
    "byte on a later line": (b"name: x\nrobot: y\n\xff\n", ["not UTF-8", "line 3"]),
    "empty": (b"", ["empty"]),
    "blank lines only": (b"\n  \n\n", ["empty"]),
    "a YAML list": (b"- name: x\n- robot: y\n", ["(top level)", "mapping", "a list"]),
    "a YAML scalar": (b"just words\n", ["(top level)", "mapping", "a string"]),
    "a YAML null": (b"~\n", ["(top level)", "mapping", "null"]),
    "a number as a key": (b"name: x\n3: y\n", ["key 3 must be a string"]),
    "unclosed bracket": (b"name: [x\n", ["not valid YAML", "line 2"]),
    "bad indentation": (b"name: x\n  robot: y\n", ["not valid YAML", "line 2"]),
    "nested too deeply": (b"[" * 20000 + b"]" * 20000, ["not valid YAML"]),
    "a Python tag": (b"name: !!python/object:os.system x\n", ["not valid YAML"]),
    "a key given twice": (b"name: x\ngravity: [0, 0, -9.81]\nname: y\n",
                          ["not valid YAML", "key 'name' appears twice", "line 3"]),
    "a nested key given twice": (b"name: x\ninitial_state: {base_support: a, base_support: b}\n",
                                 ["key 'base_support' appears twice", "line 2"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES), ids=lambda c: c.replace(" ", "_"))
def test_an_unusable_scene_file_is_one_line_naming_it(tmp_path, case):
    content, expected = BAD_FILES[case]
    path = tmp_path / "scene.yaml"
    path.write_bytes(content)
    _rejected(path, *expected)


def test_a_missing_file_and_a_directory(tmp_path):
    _rejected(tmp_path / "nowhere.yaml", "cannot read the scene file: no such file")
    _rejected(tmp_path, "cannot read the scene file: it is a directory")


def test_a_pipe_is_refused_without_reading_it(tmp_path):
    pipe = tmp_path / "scene.yaml"
    os.mkfifo(pipe)  # opening it to read would block until a writer comes
    _rejected(pipe, "cannot read the scene file: it is not a regular file")


def test_a_huge_file_is_refused_before_it_is_parsed(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "MAX_FILE_BYTES", 4096)
    path = tmp_path / "scene.yaml"
    path.write_text("name: x\n" + "# padding\n" * 1000)
    _rejected(path, "MB", "at most")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a file whatever its mode")
def test_an_unreadable_file(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(WM_SCENE.read_text())
    path.chmod(0)
    _rejected(path, "cannot read")


def _scene_with_robot(tmp_path, robot_path) -> object:
    data = yaml.safe_load(WM_SCENE.read_text())
    data["robot"] = str(robot_path)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _robot_with_urdf(tmp_path, urdf_path) -> object:
    robot = yaml.safe_load(WM_ROBOT.read_text())
    robot["urdf"] = str(urdf_path)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot))
    return path


def test_the_robot_file_a_scene_names_is_checked_and_named(tmp_path):
    robot = tmp_path / "robot.yaml"
    robot.write_bytes(WM_ROBOT.read_bytes() + b"# \xe9t\xe9\n")
    with pytest.raises(ConfigError) as error:
        load_scene(_scene_with_robot(tmp_path, robot))
    message = str(error.value)
    assert message.startswith(str(robot)) and "not UTF-8" in message and "\n" not in message
    with pytest.raises(ConfigError, match="robot: .* is a directory"):
        load_scene(_scene_with_robot(tmp_path, tmp_path))
    with pytest.raises(ConfigError, match="robot: file .* does not exist"):
        load_scene(_scene_with_robot(tmp_path, tmp_path / "gone.yaml"))


def test_a_nan_home_position_is_rejected(tmp_path):
    robot = yaml.safe_load(WM_ROBOT.read_text())
    robot["urdf"] = str(WM_URDF)
    robot["home"] = {"wm_j3": float("nan")}
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(robot))
    with pytest.raises(ConfigError, match="robot.yaml: home: home position of 'wm_j3'"):
        load_scene(_scene_with_robot(tmp_path, path))


URDF_EDITS = {
    "not UTF-8": (lambda text: text.replace("<robot", "<!-- \xe9 -->\n<robot", 1).encode("latin-1"),
                  ["not UTF-8"]),
    "not XML": (lambda text: text[: len(text) // 2].encode(), ["not valid XML"]),
    "a mass that is a word": (
        lambda text: text.replace('<mass value="', '<mass value="heavy', 1).encode(),
        ["<mass value>", "finite numbers"]),
    "an inertial without mass": (
        lambda text: _drop_first(text, "<mass ").encode(), ["needs a <mass>"]),
    "a limit without effort": (
        lambda text: text.replace(' effort="', ' strength="', 1).encode(),
        ["needs the attribute effort"]),
    "a zero velocity limit": (
        lambda text: _set_first(text, 'velocity="', "0").encode(), ["velocity > 0"]),
    "a joint to an undefined link": (
        lambda text: _set_first(text, '<child link="', "nowhere").encode(),
        ["child link 'nowhere' is not defined"]),
    "a mesh": (lambda text: _set_first_shape_to_mesh(text).encode(), ["only box, cylinder"]),
    "another top element": (lambda text: text.replace("<robot", "<robut", 1)
                            .replace("</robot>", "</robut>").encode(), ["<robot>"]),
}


def _drop_first(text: str, prefix: str) -> str:
    begin = text.index(prefix)
    return text[:begin] + text[text.index("/>", begin) + 2:]


def _set_first(text: str, attribute: str, value: str) -> str:
    begin = text.index(attribute) + len(attribute)
    return text[:begin] + value + text[text.index('"', begin):]


def _set_first_shape_to_mesh(text: str) -> str:
    begin = text.index("<geometry>", text.index("<collision>")) + len("<geometry>")
    end = text.index("</geometry>", begin)
    return text[:begin] + '<mesh filename="link.stl"/>' + text[end:]


@pytest.mark.parametrize("case", sorted(URDF_EDITS), ids=lambda c: c.replace(" ", "_"))
def test_a_broken_urdf_is_one_line_naming_it(tmp_path, case):
    edit, expected = URDF_EDITS[case]
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(edit(WM_URDF.read_text()))
    for load in (lambda: read_urdf(urdf),
                 lambda: load_scene(_scene_with_robot(tmp_path, _robot_with_urdf(tmp_path, urdf)))):
        with pytest.raises(ConfigError) as error:
            load()
        message = str(error.value)
        assert message.startswith(str(urdf)) and "\n" not in message, message
        for part in expected:
            assert part in message, message


def test_the_committed_files_still_load():
    for scene in ("mosar_demonstrator.yaml", "mirror_telescope.yaml"):
        assert load_scene(ROOT / "config" / "scenes" / scene).file.name == scene


def test_anchors_and_merge_keys_still_load(tmp_path):
    path = tmp_path / "merged.yaml"
    path.write_text("base: &base {si_type: hotdock, body: bench}\n"
                    "one: {<<: *base, id: s1}\n"
                    "two: {<<: *base, body: other, id: s2}\n")  # an override of a merged key
    data = config.load_yaml(path).data
    assert data["one"] == {"si_type": "hotdock", "body": "bench", "id": "s1"}
    assert data["two"]["body"] == "other"
