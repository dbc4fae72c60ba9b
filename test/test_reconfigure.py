"""RECONFIGURE's DETACH (issue 26): the MAR parks an arm on a support and releases it,
planned and validated on two layouts, with the loads after the split checked by hand, and
each bad goal refused with its own code before any search."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from mar_plans import BUDGET
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common.errors import ErrorCode
from locoman_common.robot import as_assembly
from locoman_common.state import build_contact_state
from locoman_planner.contact.goal import DETACH, RECONFIGURE_TASK
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.reconfigure import parked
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
     ErrorCode.ASSEMBLY_NOT_ALLOWED, "arm_r hang from arm_l"),
    ("mirror_gallery", {"module_id": "arm_l", "place_support": "backplane/pp4p0"},
     ErrorCode.UNSUPPORTED, "stands on ee_l, on arm_l"),
    ("mirror_gallery", {"module_id": "arm_r", "place_support": "backplane/nowhere"},
     ErrorCode.UNKNOWN_SUPPORT, "No support 'backplane/nowhere'"),
    ("mirror_gallery", {"module_id": "arm_r", "place_support": "backplane/pp0p0"},
     ErrorCode.TARGET_OCCUPIED, "already latched to tile_01/mount"),
])
def test_a_bad_detach_is_refused_before_any_search(scenes, scene_name, fields, code, words):
    scene = _scene(scenes, scene_name)
    outcome = _plan(scene, reconfiguration=DETACH, **fields)
    assert outcome.code == code and words in outcome.message, outcome.message
    assert outcome.value is None


def test_a_reconfiguration_other_than_detach_is_refused(scenes):
    outcome = _plan(_scene(scenes, "mirror_gallery"), reconfiguration=2, module_id="arm_r",
                    place_support="backplane/pp4p0")
    assert outcome.code == ErrorCode.INVALID_GOAL and "DETACH (1)" in outcome.message
