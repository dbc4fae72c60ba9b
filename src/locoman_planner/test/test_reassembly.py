"""The world after latch commands that change MIRROR's assembly (model/reassembly.py):
a detach leaves the one-arm MAR with the arm parked where its plan put it, an attach the
whole MAR with the arm's joints as they were parked, and latch commands that leave an
assembly the robot file does not allow, or a module hanging from nothing, are refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from project_paths import ROOT

from locoman_common.modules import assembly_of
from locoman_common.state import ReplayError
from locoman_planner.contact.goal import ATTACH, DETACH, RECONFIGURE_TASK
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.execution.world import WorldState
from locoman_planner.model.scene import load_scene

SCENES = ROOT / "config" / "scenes"


def _mates(assembly) -> dict[frozenset, int]:
    return {frozenset((m.a, m.b)): m.rotation_index for m in assembly.mates}


def _plan(scene, world: WorldState, **fields):
    goal = TaskGoal(task=RECONFIGURE_TASK, start=world.contact, seed=1, max_planning_time=60.0,
                    **fields)
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60.0))
    assert outcome.ok, outcome.message
    return outcome.value.plan


def _after(scene, world: WorldState, plan) -> WorldState:
    steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
    return world.after(scene, plan.latches, steps, float(plan.trajectory.t[-1]), plan.end)


@pytest.fixture(scope="module")
def gallery():
    return load_scene(SCENES / "mirror_gallery.yaml")


@pytest.fixture(scope="module")
def detached(gallery):
    """R1 on the gallery: the MAR parks arm_r on backplane/pp4p0."""
    world = WorldState.initial(gallery)
    plan = _plan(gallery, world, reconfiguration=DETACH, module_id="arm_r",
                 place_support="backplane/pp4p0")
    return world, plan, _after(gallery, world, plan)


def test_the_assembly_of_some_mates_is_the_robot_files_with_exactly_those(gallery):
    modular = gallery.robot.config.modular
    mar = _mates(modular.assemblies["mar"])
    assert assembly_of(modular, "arm_l", mar).id == "mar"
    one_arm = {k: v for k, v in mar.items() if "arm_r_base" not in k}
    assert assembly_of(modular, "torso", one_arm).id == "torso_arm_l"
    assert assembly_of(modular, "arm_r", one_arm) is None  # an arm alone is no assembly
    assert assembly_of(modular, "arm_l", {**one_arm, frozenset(("torso_mount_r", "arm_r_base")):
                                          2}) is None  # the URDF's mate has index 1
    series = _mates(modular.assemblies["in_series"])
    assert assembly_of(modular, "arm_r", series).id == "in_series"


def test_a_detach_leaves_the_one_arm_mar_and_the_arm_parked_where_its_plan_put_it(
        gallery, detached):
    _, plan, world = detached
    scene = world.scene(gallery)
    assert scene is world.rearranged and scene.robot.assembly == "torso_arm_l"
    [parked] = scene.parked.values()
    foot = next(e for e in plan.latches if e.interface_a == "ee_r" and e.latch)
    assert (parked.module, parked.latch.interface, parked.latch.support,
            parked.latch.rotation_index) == ("arm_r", "ee_r", foot.interface_b,
                                             foot.rotation_index)
    left = dict(zip(gallery.robot.joint_names, plan.end.q))
    assert parked.positions == {n: v for n, v in left.items() if n.startswith("arm_r_")}
    assert dict(zip(scene.robot.joint_names, world.contact.q)) == \
        {n: v for n, v in left.items() if not n.startswith("arm_r_")}
    assert not [x for x in world.latched if "ee_r" in x]  # the arm's latch is the scene's
    # The same arrangement as the committed scene generate_parked.py writes from R1.
    committed = load_scene(SCENES / "mirror_gallery_arm_r_parked.yaml")
    assert set(scene.bodies) == set(committed.bodies)
    for name, body in committed.bodies.items():
        assert np.allclose(scene.bodies[name].pose.homogeneous, body.pose.homogeneous,
                           atol=1e-9), name


@pytest.mark.parametrize("name, module, place, rest", [
    ("mirror_gallery", "arm_r", "backplane/pp4p0", "torso_arm_l"),
    ("mirror_telescope", "arm_r", "backplane/pp0m1", "torso_arm_l"),
    ("mirror_gallery", "arm_l", "backplane/pp4p0", "torso_arm_r"),  # the arm it stands on
])
def test_a_detach_then_an_attach_give_the_whole_mar_with_the_arm_as_it_was_parked(
        name, module, place, rest):
    scene = load_scene(SCENES / f"{name}.yaml")
    world = WorldState.initial(scene)
    plan = _plan(scene, world, reconfiguration=DETACH, module_id=module, place_support=place)
    world = _after(scene, world, plan)
    one_arm = world.scene(scene)
    assert one_arm.robot.assembly == rest and set(one_arm.parked) == {module}
    assert len(world.contact.q) == 8
    plan = _plan(one_arm, world, reconfiguration=ATTACH, module_id=module)
    after = _after(one_arm, world, plan)
    whole = after.scene(scene)
    assert whole.robot.assembly == "mar" and not whole.parked
    q = dict(zip(whole.robot.joint_names, after.contact.q))
    assert len(q) == 15
    parked = one_arm.parked[module]
    assert {n: q[n] for n in parked.positions} == parked.positions
    assert {n: q[n] for n in one_arm.robot.joint_names} == \
        dict(zip(one_arm.robot.joint_names, plan.end.q))
    # The module's SI stays on its support: a foot of the robot now.
    latch = parked.latch
    assert (latch.interface, latch.support, latch.rotation_index) in after.latched


def test_a_stop_before_the_mates_unlatch_keeps_the_assembly(gallery, detached):
    start, plan, _ = detached
    steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
    unlatch = plan.latches[-1].time
    k = int(np.searchsorted(plan.trajectory.t, unlatch)) - 1
    mid = start.at(gallery, plan.latches, steps, float(plan.trajectory.t[k]),
                   plan.trajectory.q[k])
    assert mid.rearranged is None and mid.scene(gallery) is gallery


def test_latch_commands_that_leave_no_allowed_assembly_or_a_hanging_module_are_refused(
        gallery, detached):
    start, plan, _ = detached
    steps = [(s.start_time, s.grounded_end_effector) for s in plan.steps]
    end = float(plan.trajectory.t[-1])
    # The left arm's mate instead: the robot would be arm_l alone.
    wrong = [*plan.latches[:-1], dataclasses.replace(plan.latches[-1], interface_a="torso_mount_l",
                                                     interface_b="arm_l_base")]
    with pytest.raises(ReplayError, match="no assembly of its robot file"):
        start.after(gallery, wrong, steps, end, plan.end)
    # arm_r let go before ee_r latched anywhere: it would hang from nothing.
    hanging = [e for e in plan.latches if not (e.interface_a == "ee_r" and e.latch)]
    with pytest.raises(ReplayError, match="arm_r leaves the robot latched to no support"):
        start.after(gallery, hanging, steps, end, plan.end)
