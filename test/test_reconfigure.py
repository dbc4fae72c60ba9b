"""RECONFIGURE (issue 26). DETACH: the MAR parks an arm on a support and releases it,
planned and validated on two layouts. ATTACH: the one-arm MAR takes the parked arm back.
The loads after each are checked by hand, each bad goal is refused with its own code before
any search, and the validator catches broken reconfiguration plans."""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pinocchio as pin
import pytest
import yaml
from mar_plans import BUDGET, plan_task
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common.errors import ErrorCode
from locoman_common.modules import parked
from locoman_common.robot import as_assembly
from locoman_common.state import build_contact_state
from locoman_planner.contact.goal import ATTACH, DETACH, RECONFIGURE_TASK
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import Robot
from locoman_planner.model.scene import load_scene
from locoman_validator.simulate import ValidationOptions, Validator

SCENES = ROOT / "config" / "scenes"
ARM_MASS = 16.0  # kg: 7 joint housings of 1.0 kg (J1's, the shoulder block, with it), two
# booms of 3.85 kg, one HOTDOCK of 1.3 kg


@pytest.fixture(scope="module")
def scenes():
    return {}


def _scene(scenes, name):
    return scenes.setdefault(name, load_scene(SCENES / f"{name}.yaml"))


def _plan(scene, **fields):
    start = build_contact_state(scene, "", "", 0, [], [])
    assert start.ok, start.message
    goal = TaskGoal(task=RECONFIGURE_TASK, start=start.value, seed=1, max_planning_time=BUDGET,
                    **fields)
    return TaskPlanner(scene, TaskOptions()).plan(goal, Progress(BUDGET))


def _weight_on(robot, scene, ee, pose, q_of) -> np.ndarray:
    """The force (world, N) the structure gives ``robot`` through ``ee``'s SI at ``pose``,
    at rest with the joints ``q_of`` gives by name."""
    rooted = robot.rooted(ee)
    dynamics = GroundedDynamics(rooted, dataclasses.replace(scene, robot=robot), pose)
    q = np.array([q_of[n] for n in robot.joint_names])
    dynamics.torques(rooted.to_model(q))
    return pose.rotation @ dynamics.si_wrench().linear


@pytest.mark.slow
@pytest.mark.parametrize("scene_name, place", [("mirror_gallery", "backplane/pp4p0"),
                                               ("mirror_telescope", "backplane/pp0m1")])
def test_a_detach_parks_the_arm_and_releases_it(scenes, scene_name, place):
    scene = _scene(scenes, scene_name)
    outcome = _plan(scene, reconfiguration=DETACH, module_id="arm_r", place_support=place)
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    latches = [(e.interface_a, e.interface_b, e.latch) for e in plan.latches]
    assert latches[-2:] == [("ee_r", place, True), ("torso_mount_r", "arm_r_base", False)]
    assert plan.notes["assembly"] == "torso_arm_l" and plan.notes["parked_on"] == place
    assert plan.end.grounded_end_effector == "ee_l"  # the rest stands on its own arm
    assert plan.steps[-1].kind == "unlatch" and plan.steps[-1].phase == 3
    report = Validator(scene, ValidationOptions()).validate(as_input(scene, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]
    # By hand: the structure carries the whole robot's weight through ee_l before the
    # unlatch; after it, the arm's 16 kg less, which ee_r carries on the support.
    robot = scene.robot
    q_of = dict(zip(robot.joint_names, plan.end.q))
    g = scene.gravity
    pose = plan.end.base_pose(scene)
    assert np.allclose(_weight_on(robot, scene, "ee_l", pose, q_of), -50.0 * g, atol=1e-9)
    rest = Robot(as_assembly(robot.config, robot.config.modular.assemblies["torso_arm_l"]))
    assert rest.total_mass == pytest.approx(50.0 - ARM_MASS, abs=1e-12)
    assert np.allclose(_weight_on(rest, scene, "ee_l", pose, q_of), -(50.0 - ARM_MASS) * g,
                       atol=1e-9)
    arm = Robot(as_assembly(robot.config, parked("arm_r")))
    rooted = robot.rooted("ee_l")
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(plan.end.q))
    parked_pose = pose * data.oMf[rooted.frame_id("ee_r_si")]
    assert np.allclose(_weight_on(arm, scene, "ee_r", parked_pose, q_of), -ARM_MASS * g,
                       atol=1e-9)


@pytest.mark.slow
def test_a_detach_of_the_arm_the_robot_stands_on_grounds_the_rest_first(scenes):
    scene = _scene(scenes, "mirror_gallery")
    outcome = _plan(scene, reconfiguration=DETACH, module_id="arm_l",
                    place_support="backplane/pp4p0")
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    latches = [(e.interface_a, e.interface_b, e.latch) for e in plan.latches]
    assert latches[-2:] == [("ee_r", "backplane/pp4p0", True),
                            ("torso_mount_l", "arm_l_base", False)]
    assert plan.notes["assembly"] == "torso_arm_r"
    assert (plan.notes["parked_by"], plan.notes["parked_on"]) == ("ee_l", "backplane/pp2p0")
    assert plan.end.grounded_end_effector == "ee_r"
    report = Validator(scene, ValidationOptions()).validate(as_input(scene, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]
    # By hand: arm_l stays on ee_l with its 16 kg, the rest's 34 kg stand on ee_r.
    robot, g = scene.robot, scene.gravity
    q_of = dict(zip(robot.joint_names, plan.end.q))
    rest = Robot(as_assembly(robot.config, robot.config.modular.assemblies["torso_arm_r"]))
    assert np.allclose(_weight_on(rest, scene, "ee_r", plan.end.base_pose(scene), q_of),
                       -(50.0 - ARM_MASS) * g, atol=1e-9)
    arm = Robot(as_assembly(robot.config, parked("arm_l")))
    on_ee_l = plan.start.base_pose(scene)
    assert np.allclose(_weight_on(arm, scene, "ee_l", on_ee_l, q_of), -ARM_MASS * g, atol=1e-9)


def test_a_detach_that_would_leave_the_rest_unsupported_is_refused(tmp_path):
    """With ee_r not a foot of the MAR, the robot standing on ee_l has nothing to stand on
    without arm_l."""
    data = yaml.safe_load((ROOT / "config" / "robots" / "mirror_mar.yaml").read_text())
    data["urdf"] = str(ROOT / "urdf" / "mirror_mar.urdf")
    data["assemblies"][0]["walks_on"] = ["ee_l"]
    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump(data))
    text = (SCENES / "mirror_gallery.yaml").read_text().replace(
        "robot: ../robots/mirror_mar.yaml", f"robot: {robot.as_posix()}")
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    outcome = _plan(load_scene(path), reconfiguration=DETACH, module_id="arm_l",
                    place_support="backplane/pp4p0")
    assert outcome.code == ErrorCode.UNSUPPORTED, outcome.message
    assert "stands on ee_l, on arm_l, and arm_r + torso has no free end effector" in \
        outcome.message


@pytest.mark.parametrize("scene_name, fields, code, words", [
    ("mirror_gallery", {"module_id": "arm_x", "place_support": "backplane/pp4p0"},
     ErrorCode.UNKNOWN_MODULE, "no module 'arm_x'"),
    ("mosar_demonstrator", {"module_id": "arm_r", "place_support": "servicer/s3"},
     ErrorCode.UNKNOWN_MODULE, "describes no modules"),
    ("mirror_gallery_one_arm", {"module_id": "arm_r", "place_support": "backplane/pp4p0"},
     ErrorCode.MODULE_ALREADY_THERE, "arm_r is already off the robot"),
    ("mirror_gallery", {"module_id": "torso", "place_support": "backplane/pp4p0"},
     ErrorCode.ASSEMBLY_NOT_ALLOWED, "arm_l, arm_r hang from torso"),
    ("mirror_gallery_in_series", {"module_id": "arm_l", "place_support": "backplane/pp4p0"},
     ErrorCode.ASSEMBLY_NOT_ALLOWED, "Without arm_l the robot would be arm_r, which "
     "mirror_mar.yaml does not allow"),
    ("mirror_gallery", {"module_id": "arm_r", "place_support": "backplane/nowhere"},
     ErrorCode.UNKNOWN_SUPPORT, "No support 'backplane/nowhere'"),
    ("mirror_gallery", {"module_id": "arm_r", "place_support": "backplane/pp0p0"},
     ErrorCode.TARGET_OCCUPIED, "already latched to tile_01/mount"),
    ("mirror_gallery", {"module_id": "arm_r", "place_support": "backplane/pp4p0",
                        "assembly": "in_series"},
     ErrorCode.ASSEMBLY_NOT_ALLOWED, "Without arm_r the robot is torso_arm_l, not in_series"),
])
def test_a_bad_detach_is_refused_before_any_search(scenes, scene_name, fields, code, words):
    scene = _scene(scenes, scene_name)
    outcome = _plan(scene, reconfiguration=DETACH, **fields)
    assert outcome.code == code and words in outcome.message, outcome.message
    assert outcome.value is None


def test_a_reconfiguration_other_than_detach_or_attach_is_refused(scenes):
    outcome = _plan(_scene(scenes, "mirror_gallery"), reconfiguration=3, module_id="arm_r",
                    place_support="backplane/pp4p0")
    assert outcome.code == ErrorCode.INVALID_GOAL and "DETACH (1) or ATTACH (2)" in \
        outcome.message


def _generator():
    spec = importlib.util.spec_from_file_location("generate_parked",
                                                  SCENES / "generate_parked.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def detached(scenes):
    """R1's detach on the gallery, and the scene it leaves (mirror_gallery_arm_r_parked:
    the one-arm MAR where the plan ends, arm_r parked on backplane/pp4p0 with its joints
    where the plan left them)."""
    outcome = _plan(_scene(scenes, "mirror_gallery"), reconfiguration=DETACH,
                    module_id="arm_r", place_support="backplane/pp4p0")
    assert outcome.ok, outcome.message
    return outcome.value.plan, _scene(scenes, "mirror_gallery_arm_r_parked")


def test_the_parked_scene_is_what_r1_leaves():
    assert (SCENES / "mirror_gallery_arm_r_parked.yaml").read_text() == \
        _generator().parked_scene_text(), "run python config/scenes/generate_parked.py"


def test_a_parked_module_is_bodies_and_a_support_of_the_scene(detached):
    _, scene = detached
    assert set(scene.parked) == {"arm_r"}
    shapes = [b for b in scene.bodies if b.startswith("arm_r:")]
    assert len(shapes) == 10  # arm_r's collision primitives: links l1..l6 and ee_r
    assert scene.supports["arm_r_base"].si_type == "hotdock"
    # The base faces away from the arm's first link: its SI is 0.16875 m from J1.
    j1 = scene.bodies["arm_r:arm_r_l1:0"].pose  # the shoulder block's cylinder, centred
    assert np.linalg.norm(scene.supports["arm_r_base"].pose.translation - j1.translation) == \
        pytest.approx(0.16875 / 2, abs=1e-9)


@pytest.mark.slow
def test_an_attach_takes_the_parked_arm_back(detached):
    detach_plan, scene = detached
    outcome = _plan(scene, reconfiguration=ATTACH, module_id="arm_r")
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    latches = [(e.interface_a, e.interface_b, e.latch) for e in plan.latches]
    assert latches == [("torso_mount_r", "arm_r_base", True)]  # ee_r stays on its support
    assert plan.notes["assembly"] == "mar"
    report = Validator(scene, ValidationOptions()).validate(as_input(scene, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]
    # By hand: the one-arm MAR's 34 kg on ee_l before; the whole MAR's 50 kg after.
    robot = scene.robot
    q_of = {**dict(zip(robot.joint_names, plan.end.q)), **scene.parked["arm_r"].positions}
    pose = plan.end.base_pose(scene)
    g = scene.gravity
    assert np.allclose(_weight_on(robot, scene, "ee_l", pose, q_of), -(50.0 - ARM_MASS) * g,
                       atol=1e-9)
    whole = Robot(as_assembly(robot.config, robot.config.modular.assemblies["mar"]))
    assert np.allclose(_weight_on(whole, scene, "ee_l", pose, q_of), -50.0 * g, atol=1e-9)
    # Broken: the arm's SI unlatched from its support too is no reconfiguration the
    # validator knows; latched 5 cm off the base, the latch does not close.
    extra = as_input(scene, plan)
    extra.latches = [*extra.latches, dataclasses.replace(
        extra.latches[0], time=extra.latches[0].time + 2.0, interface_a="ee_r",
        interface_b="backplane/pp4p0", rotation_index=scene.parked["arm_r"].latch.rotation_index,
        latch=False)]
    report = Validator(scene, ValidationOptions()).validate(extra)
    assert [v.code for v in report.value.violations] == [12]  # LATCH_STATE
    wrong = as_input(scene, plan)
    wrong.latches = [dataclasses.replace(wrong.latches[0], interface_a="ee_l"),
                     *wrong.latches[1:]]
    report = Validator(scene, ValidationOptions()).validate(wrong)  # the robot's own foot
    assert report.ok and 10 in [v.code for v in report.value.violations]  # LATCH_MISMATCH
    wrong.latches = [dataclasses.replace(wrong.latches[0], interface_a="ee_r"),
                     *wrong.latches[1:]]
    report = Validator(scene, ValidationOptions()).validate(wrong)  # the arm's own SI: no mate
    assert report.code == ErrorCode.INVALID_GOAL and "names 'ee_r'" in report.message
    moved = dataclasses.replace(scene, supports={**scene.supports, "arm_r_base": dataclasses.replace(
        scene.supports["arm_r_base"], pose=pin.SE3(np.eye(3), np.array([0.0, 0.05, 0.0]))
        * scene.supports["arm_r_base"].pose)})
    report = Validator(moved, ValidationOptions()).validate(as_input(moved, plan))
    assert 10 in [v.code for v in report.value.violations]  # LATCH_MISMATCH


def test_a_detach_whose_arm_never_latches_leaves_it_unsupported(detached):
    plan, _ = detached
    scene = load_scene(SCENES / "mirror_gallery.yaml")
    broken = as_input(scene, plan)
    broken.latches = [c for c in broken.latches if c.interface_a != "ee_r"]
    report = Validator(scene, ValidationOptions()).validate(broken)
    assert report.ok, report.message
    assert 13 in [v.code for v in report.value.violations]  # OBJECT_UNSUPPORTED


@pytest.mark.parametrize("fields, code, words", [
    ({"module_id": "arm_l"}, ErrorCode.MODULE_ALREADY_THERE, "arm_l is already on the robot"),
    ({"module_id": "torso"}, ErrorCode.MODULE_ALREADY_THERE, "torso is already on the robot"),
    ({"module_id": "arm_x"}, ErrorCode.UNKNOWN_MODULE, "no module 'arm_x'"),
    ({"module_id": "arm_r", "assembly": "in_series"}, ErrorCode.ASSEMBLY_NOT_ALLOWED,
     "allows no assembly as in_series of torso + arm_l with arm_r"),
])
def test_a_bad_attach_is_refused_before_any_search(detached, fields, code, words):
    _, scene = detached
    outcome = _plan(scene, reconfiguration=ATTACH, **fields)
    assert outcome.code == code and words in outcome.message, outcome.message


def test_an_attach_of_a_module_not_parked_in_the_scene_is_refused(scenes):
    outcome = _plan(_scene(scenes, "mirror_gallery_one_arm"), reconfiguration=ATTACH,
                    module_id="arm_r")
    assert outcome.code == ErrorCode.UNKNOWN_MODULE
    assert "arm_r is not parked in the scene mirror_gallery_one_arm" in outcome.message


def test_an_attach_tries_every_way_the_robot_file_allows_and_says_why_each_failed(tmp_path):
    """A robot file that also lets torso_ee take arm_r's base: from A3's end (standing on
    ee_l, torso_ee still latched on backplane/pp5p0) with arm_r parked far away, neither way
    works, and the answer gives each one's reason."""
    _, walked = plan_task(load_scene(SCENES / "mirror_gallery_one_arm.yaml"), "A3")
    data = yaml.safe_load((ROOT / "config" / "robots" / "mirror_mar.yaml").read_text())
    data["urdf"] = str(ROOT / "urdf" / "mirror_mar.urdf")
    data["assemblies"].append({"id": "arm_r_on_torso_ee", "modules": ["torso", "arm_l", "arm_r"],
                               "mates": [{"a": "torso_mount_l", "b": "arm_l_base",
                                          "rotation_index": 1},
                                         {"a": "torso_ee", "b": "arm_r_base",
                                          "rotation_index": 1}]})
    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump(data))
    text = (SCENES / "mirror_gallery_one_arm.yaml").read_text().replace(
        "robot: ../robots/mirror_mar.yaml", f"robot: {robot.as_posix()}").replace(
        "initial_state:", "parked_modules:\n  - {module: arm_r, latched_to: {interface: ee_r, "
        "support: backplane/pp15p0, rotation_index: 1}}\n\ninitial_state:")
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    scene = load_scene(path)
    goal = TaskGoal(task=RECONFIGURE_TASK, start=walked.plan.end, reconfiguration=ATTACH,
                    module_id="arm_r", seed=1)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(30.0))
    assert outcome.code == ErrorCode.NO_IK_SOLUTION, outcome.message
    assert "By torso_mount_r: No way onto arm_r_base" in outcome.message
    # torso_ee, the walk's trailing foot, would be unlatched first; it cannot reach either.
    assert "By torso_ee: No way onto arm_r_base" in outcome.message
    assert "that torso_ee_si can reach" in outcome.message


def test_a_detach_that_would_leave_the_rest_touching_the_module_is_refused(scenes):
    """On backplane/pp1p0 the parked arm's shoulder block would overlap the torso's collision
    sphere where the detach leaves it: the next goal could not start there."""
    outcome = _plan(_scene(scenes, "mirror_gallery"), reconfiguration=DETACH, module_id="arm_r",
                    place_support="backplane/pp1p0")
    assert outcome.code == ErrorCode.TARGET_IN_COLLISION, outcome.message
    assert "torso with body:arm_r:arm_r_l1:0" in outcome.message
    assert "Park it on another support" in outcome.message


@pytest.mark.slow
def test_a_walk_right_after_a_detach_first_backs_the_free_mount_off_the_arm(detached):
    """After R1 the torso's mount touches the parked arm's base, latched to nothing: the
    walk's first motion is the mount's retreat (no unlatch command for it), then the walk."""
    _, scene = detached
    start = build_contact_state(scene, "", "", 0, [], [])
    goal = TaskGoal(task=1, start=start.value, target_support="backplane/pp2p1",
                    target_end_effector="torso_ee", seed=1, max_planning_time=BUDGET)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(BUDGET))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    first = plan.steps[0]
    assert (first.kind, first.moving_end_effector) == ("retreat", "torso_mount_r")
    assert not [e for e in plan.latches if "torso_mount_r" in (e.interface_a, e.interface_b)]
    report = Validator(scene, ValidationOptions()).validate(as_input(scene, plan))
    assert report.ok and report.value.valid, report.message or report.value.violations[:3]
