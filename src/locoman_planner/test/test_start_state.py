"""A scene whose initial state collides or is out of joint limits is rejected at load,
naming the pair (or the joint, its value and limits); what touches by design does not
count: the grounded end effector on its support, the objects on theirs."""

import copy
import dataclasses

import numpy as np
import pytest
import yaml
from project_paths import MAR_SCENE, ROOT, WM_SCENE

import locoman_planner.model.collision as collision
from locoman_common.config import ConfigError
from locoman_common.spatial import mating_frame
from locoman_common.state import ContactState
from locoman_planner.model.collision import CollisionModel, object_collides, start_collisions
from locoman_planner.model.scene import load_scene
from locoman_planner.motion.path_planner import PathOptions, PathPlanner


@pytest.fixture
def wm_data():
    data = yaml.safe_load(WM_SCENE.read_text())
    data["robot"] = str(ROOT / "config" / "robots" / "mosar_wm.yaml")
    return data


def _load(tmp_path, data):
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_scene(path)


def _rejected(tmp_path, data) -> str:
    with pytest.raises(ConfigError) as error:
        _load(tmp_path, data)
    message = str(error.value)
    assert message.startswith(str(tmp_path / "scene.yaml")) and "\n" not in message
    assert "initial_state" in message
    return message


def _joints(data, **positions):
    data = copy.deepcopy(data)
    data["initial_state"]["joint_positions"].update(positions)
    return data


def test_an_arm_lying_on_the_modules_is_named(tmp_path, wm_data, wm_scene):
    # wm_j3 at 90 deg lays the arm flat 0.25 m above the bench: the modules are 0.35 m tall.
    message = _rejected(tmp_path, _joints(wm_data, wm_j3=1.57, wm_j4=0.0, wm_j5=0.0))
    assert "in collision: " in message and " with object:module_" in message
    link = message.split("in collision: ")[1].split(" with ")[0]
    assert link in wm_scene.robot.tree.links


def test_an_arm_folded_into_the_bench_is_named(tmp_path, wm_data):
    message = _rejected(tmp_path, _joints(wm_data, wm_j3=2.0, wm_j4=0.0, wm_j5=0.0))
    assert " with body:servicer" in message and "more pair" in message


def test_a_wrist_folded_onto_its_arm_is_a_self_collision(tmp_path, wm_data):
    message = _rejected(tmp_path, _joints(wm_data, wm_j6=2.5))
    assert "in self-collision: " in message and "ee_b" in message


def test_two_objects_that_overlap(tmp_path, wm_data):
    data = copy.deepcopy(wm_data)
    first = data["objects"][0]
    first["shape"] = {"box": [0.5, 0.5, 0.35]}  # wider than the 0.4 m pitch to module_2
    assert first["latched_to"]["support"] == "servicer/s2"
    assert data["objects"][1]["latched_to"]["support"] == "servicer/s4"
    message = _rejected(tmp_path, data)
    assert "object:module_1 with object:module_2" in message


def test_an_object_latched_into_the_structure(tmp_path, wm_data):
    data = copy.deepcopy(wm_data)
    # client/v3 faces the servicer 0.1 m away: a 0.35 m module there sits in the bench.
    data["objects"][0]["latched_to"]["support"] = "client/v3"
    message = _rejected(tmp_path, data)
    assert "object:module_1 with body:servicer" in message


def test_a_colliding_scene_loads_when_asked_not_to_check(tmp_path, wm_data):
    data = _joints(wm_data, wm_j6=2.5)
    _rejected(tmp_path, data)
    scene = load_scene(tmp_path / "scene.yaml", check_start=False)
    assert start_collisions(scene)


def test_a_joint_out_of_its_limits_names_its_value_and_limits(tmp_path, wm_data, wm_scene):
    robot = wm_scene.robot
    j = robot.joint_index("wm_j4")
    message = _rejected(tmp_path, _joints(wm_data, wm_j4=3.0))
    assert f"wm_j4 at 3.0000 rad is outside its limits [{robot.lower[j]:.4f}, " \
           f"{robot.upper[j]:.4f}]" in message


def test_what_touches_by_design_is_touching_and_allowed(any_scene):
    """The shipped scenes load; their contacts are real (within 0.1 mm), so the check
    passes them by the contact rule, not by being far apart."""
    scene = any_scene
    assert start_collisions(scene) == []
    start = scene.initial
    rooted = scene.robot.rooted(start.grounded_end_effector)
    base = mating_frame(scene.supports[start.base_support].pose, start.base_rotation_index)
    poses = {o: scene.object_pose(o) for o in scene.objects}
    # A negative allowance is a margin: pairs within 0.1 mm count as colliding.
    near = CollisionModel(rooted, scene, allowed_penetration=-1e-4).context(base, poses)
    pairs = near.colliding_pairs(rooted.to_model(start.q))
    support_body = f"body:{scene.supports[start.base_support].body}"
    assert any(b == support_body for _, _, b in pairs), pairs
    for object_id, latch in scene.object_latches.items():
        body = scene.supports[latch.support].body
        only_body = dataclasses.replace(scene, bodies={body: scene.bodies[body]})
        assert object_collides(only_body, object_id, poses[object_id], {},
                               allowed_penetration=-1e-4), object_id
        assert not object_collides(only_body, object_id, poses[object_id], {}), object_id


def test_the_load_check_is_the_start_check_of_every_goal(tmp_path, wm_data):
    """Bypassing the load check, the planner's own start check rejects the same start,
    naming the same pair."""
    data = _joints(wm_data, wm_j3=1.57, wm_j4=0.0, wm_j5=0.0)
    message = _rejected(tmp_path, data)
    scene = load_scene(tmp_path / "scene.yaml", check_start=False)
    checked = PathPlanner(scene, PathOptions()).check_state(ContactState.initial(scene))
    assert not checked.ok and "collision" in checked.message
    pair = message.split("collision: ")[1].split(" (and")[0].split(";")[0]
    assert pair in checked.message, (pair, checked.message)


def test_the_load_check_is_one_collision_query(monkeypatch):
    calls = []
    original = collision.CollisionContext.colliding_pairs

    def counted(self, q):
        calls.append(1)
        return original(self, q)

    monkeypatch.setattr(collision.CollisionContext, "colliding_pairs", counted)
    for path in (WM_SCENE, MAR_SCENE):
        calls.clear()
        load_scene(path)
        assert len(calls) == 1


def test_the_generated_scene_families_load(tmp_path):
    import sys
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import scenes  # bench/scenes.py
    finally:
        sys.path.remove(str(ROOT / "bench"))
    for k, generated in enumerate([scenes.beam(4), scenes.u_benches(3), scenes.wall_gap(2),
                                   scenes.lattice(20, seed=2), scenes.lattice(50, seed=5),
                                   scenes.beam(3, pitch=1.2, robot="mar")]):
        scene = load_scene(generated.write(tmp_path / str(k)))
        assert np.all(scene.initial.q >= scene.robot.lower)


def test_a_base_support_is_free_or_occupied_where_the_objects_are_now(wm_scene):
    """servicer/s4 holds module_2 in the scene file; once module_2 is on client/c2, the robot
    may stand on s4, and not on c2."""
    from locoman_common.errors import ErrorCode
    from locoman_common.scene import Latch
    from locoman_common.state import build_contact_state

    def stand(support, placement=None):
        return build_contact_state(wm_scene, "ee_a", support, 1, [], [],
                                   object_latches=placement)

    refused = stand("servicer/s4")
    assert refused.code == ErrorCode.START_STATE_INVALID and "module_2/bottom" in refused.message
    moved = dict(wm_scene.object_latches, module_2=Latch("module_2/bottom", "client/c2", 1))
    standing = stand("servicer/s4", moved)
    assert standing.ok and standing.value.object_latches["module_2"].support == "client/c2"
    assert stand("client/c2", moved).code == ErrorCode.START_STATE_INVALID
