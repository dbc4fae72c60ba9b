"""Every task kind on the MAR's other assemblies (issue 26): the one-arm MAR (torso +
arm_l, walking on its arm and its torso) and the in-series walker (arm_r's base on ee_l,
the torso parked), planned by the unchanged planner on the assembly's tree and validated
by the validator's own plant of that assembly. Task files A1..A5 (the gallery), then a
second layout (the telescope) built here."""

from __future__ import annotations

import pytest
from mar_plans import BUDGET, check_timeline, plan_task, scene_of
from ros_harness import ROOT
from validator_plans import as_input

from locoman_common.errors import ErrorCode
from locoman_common.state import build_contact_state
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.controller_rules import trajectory_problems
from locoman_planner.ros.conversions import plan_msg
from locoman_validator.simulate import ValidationOptions, Validator

ASSEMBLY_TASKS = ["A1", "A2", "A3", "A4", "A5", "A6"]
UPRIGHT = "{" + ", ".join(f"arm_{s}_j{i}: 0.0" for s in "lr" for i in range(2, 7)) + "}"


@pytest.fixture(scope="module")
def scenes():
    return {}


def _valid(scene, plan):
    report = Validator(scene, ValidationOptions()).validate(as_input(scene, plan))
    assert report.ok, report.message
    assert report.value.valid, report.value.violations[:3]


def _latched(plan) -> list[tuple[str, str]]:
    return [(e.interface_a, e.interface_b) for e in plan.latches if e.latch]


@pytest.mark.slow
@pytest.mark.parametrize("name", ASSEMBLY_TASKS)
def test_each_assembly_task_is_planned_on_its_assembly_and_validated(name, scenes):
    path = scene_of(name)
    scene = scenes.setdefault(path, load_scene(path))
    goal, result = plan_task(scene, name)
    plan = result.plan
    check_timeline(plan)
    joints = list(scene.robot.joint_names)
    assert len(joints) == {"in_series": 14, "torso_arm_l": 8}[scene.robot.assembly]
    message = plan_msg(scene, plan)
    assert trajectory_problems(message.trajectory, joints) == []
    latched = _latched(plan)
    if goal.task == 1:
        assert latched[-1][1] == goal.target_support
    else:
        assert (f"{goal.object_id}/mount", goal.place_support) in latched
    if name == "A3":  # one arm: the torso's end effector is the other foot
        assert any(a == "torso_ee" for a, _ in latched)
    if name == "A4":  # standing on its only arm, it manipulates with the torso
        assert ("torso_ee", f"{goal.object_id}/grasp") in latched
    if name in ("A1", "A6"):  # the walker stands on arm_l's base at one end
        assert any(a == "arm_l_base" for a, _ in latched)
    _valid(scene, plan)


def _telescope(tmp_path, assembly: str, grounded: str, joints: str):
    text = (ROOT / "config" / "scenes" / "mirror_telescope.yaml").read_text()
    text = text.replace("robot: ../robots/mirror_mar.yaml",
                        f"robot: {(ROOT / 'config' / 'robots' / 'mirror_mar.yaml').as_posix()}"
                        f"\nassembly: {assembly}")
    text = text.replace("grounded_end_effector: ee_l", f"grounded_end_effector: {grounded}")
    text = text.replace("joint_positions: {}", f"joint_positions: {joints}")
    path = tmp_path / f"telescope_{assembly}.yaml"
    path.write_text(text)
    return load_scene(path)


@pytest.mark.slow
@pytest.mark.parametrize("assembly, grounded, joints, goal", [
    ("in_series", "arm_l_base", UPRIGHT, {"task": 1, "target_support": "backplane/pp3m1"}),
    ("torso_arm_l", "ee_l", "{}", {"task": 1, "target_support": "backplane/pp1m1"}),
    ("torso_arm_l", "ee_l", "{}", {"task": 3, "object_id": "tile_19",
                                   "place_support": "backplane/pp4m2"}),
], ids=["walker-walks", "one-arm-walks", "one-arm-loco-manipulates"])
def test_a_second_layout_for_the_assemblies(tmp_path, assembly, grounded, joints, goal):
    scene = _telescope(tmp_path, assembly, grounded, joints)
    start = build_contact_state(scene, "", "", 0, [], [])  # the scene's start
    assert start.ok, start.message
    task = TaskGoal(start=start.value, seed=1, max_planning_time=BUDGET, **goal)
    outcome = TaskPlanner(scene, TaskOptions()).plan(task, Progress(BUDGET))
    assert outcome.ok, outcome.message
    plan = outcome.value.plan
    check_timeline(plan)
    latched = _latched(plan)
    assert latched[-1][1] == goal.get("target_support", goal.get("place_support"))
    _valid(scene, plan)



@pytest.mark.slow
def test_the_portal_stops_the_mar_and_not_the_walker():
    """A6's walk through the portal: the MAR fails it (first), the in-series walker plans it
    (test_each_assembly_task_is_planned_on_its_assembly_and_validated[A6] validates it)."""
    mar = load_scene(ROOT / "config" / "scenes" / "mirror_portal.yaml")
    torso = mar.robot.tree.links["torso"].collisions
    assert [shape.kind for shape, _ in torso] == ["sphere"]
    top = mar.bodies["portal_top"]
    opening = top.pose.translation[2] - top.shape.dims[2] / 2  # the backplane's top is z = 0
    assert opening == pytest.approx(0.85)
    assert 2 * torso[0][0].dims[0] > opening  # by hand: 0.918 m of torso, 0.85 m of opening
    start = build_contact_state(mar, "", "", 0, [], [])
    goal = TaskGoal(start=start.value, task=1, target_support="backplane/pp8p0", seed=1,
                    max_planning_time=10.0)
    outcome = TaskPlanner(mar, TaskOptions()).plan(goal, Progress(10.0))
    assert not outcome.ok
    assert outcome.code in (ErrorCode.TIMED_OUT, ErrorCode.NO_CONTACT_SEQUENCE, ErrorCode.NO_PATH)
