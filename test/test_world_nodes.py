"""Every node plans and checks in the latest world state over DDS: after a world in which
module_2 moved (published on world_state, transient local, as the executor would), a
validated goal for that module succeeds from there, get_scene shows the world and the
module's new pose, and plan_path checks its start against the module where it now is.

The contact planner, path planner and validator run in a namespace of their own, with no
executor: the test is the world state's only publisher."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
from locoman_msgs.action import PlanTask
from locoman_msgs.msg import WorldState
from locoman_msgs.srv import GetScene, PlanPath
from rclpy.qos import DurabilityPolicy, QoSProfile
from ros_harness import ROOT, wait_for

from locoman_common.errors import ErrorCode
from locoman_common.ros.durations import seconds
from locoman_common.scene import Latch
from locoman_common.state import ContactState
from locoman_planner.execution.world import WorldState as CoreWorldState
from locoman_planner.motion.path_planner import PathOptions, PathPlanner
from locoman_planner.ros.calls import call_action, call_service
from locoman_planner.ros.conversions import contact_state_msg, world_state_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]  # three nodes of its own, a validated goal

NS = "/world_nodes"
MODULE = "module_2"
EXECUTABLES = {"contact_planner": ROOT / "install/locoman_planner/lib/locoman_planner",
               "path_planner": ROOT / "install/locoman_planner/lib/locoman_planner",
               "validator": ROOT / "install/locoman_validator/lib/locoman_validator"}


@pytest.fixture(scope="module")
def nodes(ros_node, tmp_path_factory):
    """The three nodes in NS, with the project's parameters; stopped at the end."""
    logs = tmp_path_factory.mktemp("world_nodes")
    processes = []
    try:
        for name, directory in EXECUTABLES.items():
            log = open(logs / f"{name}.log", "wb")
            processes.append((subprocess.Popen(
                [str(directory / name), "--ros-args", "-r", f"__ns:={NS}", "--params-file",
                 str(ROOT / "config" / f"{name}.yaml")], cwd=ROOT, stdout=log,
                stderr=subprocess.STDOUT), log))
        services = (f"{NS}/get_scene", f"{NS}/plan_path", f"{NS}/validate_plan")
        assert wait_for(lambda: all(s in dict(ros_node.get_service_names_and_types())
                                    for s in services), 60), \
            "; ".join((logs / f"{n}.log").read_text(errors="replace") for n in EXECUTABLES)
        yield logs
    finally:
        for process, log in processes:
            process.terminate()
        for process, log in processes:
            try:
                process.wait(15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()


@pytest.fixture(scope="module")
def moved(scene):
    """The world after D1: the WM on servicer/s3, module_2 moved from servicer/s4 onto
    client/c2."""
    contact = ContactState.initial(scene)
    contact.base_support = "servicer/s3"
    contact.object_latches[MODULE] = Latch(f"{MODULE}/bottom", "client/c2", 1)
    return CoreWorldState(contact, contact.latched_pairs(), revision=1)


def _touching_start(scene, world: CoreWorldState, q: np.ndarray) -> np.ndarray | None:
    """A joint position near ``q`` (ee_b latched-ready on the moved module's top) where the
    robot, standing as in ``world``, collides with the moved module and with nothing else,
    and is free where the scene file has the module; None if the search finds none."""
    planner = PathPlanner(scene, PathOptions())
    in_file = ContactState(**{**world.contact.__dict__,
                              "object_latches": dict(scene.object_latches)})
    for step in np.linspace(0.01, 0.2, 20):
        for j in range(scene.robot.nq):
            for sign in (1.0, -1.0):
                candidate = q.copy()
                candidate[j] += sign * step
                state = ContactState(**{**world.contact.__dict__, "q": candidate})
                context = planner.context(state)
                hits = context.collision.colliding_pairs(context.rooted.to_model(candidate))
                if not hits or any(f"object:{MODULE}" not in (a, b) for _, a, b in hits):
                    continue
                state_file = ContactState(**{**in_file.__dict__, "q": candidate})
                free = planner.context(state_file)
                if not free.collision.colliding_pairs(free.rooted.to_model(candidate)):
                    return candidate
    return None


def test_the_nodes_plan_and_check_in_the_latest_world_state(nodes, ros_node, scene, moved):
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = ros_node.create_publisher(WorldState, f"{NS}/world_state", latched)
    try:
        # Before any world state: get_scene has the scene file's, revision 0.
        before = call_service(ros_node, GetScene, f"{NS}/get_scene", GetScene.Request(), 30)
        assert before.ok and before.value.world.revision == 0
        assert before.value.world.scene == scene.name
        i = list(scene.objects).index(MODULE)
        file_pose = scene.object_pose(MODULE).translation
        got = before.value.object_poses[i].position
        assert np.allclose([got.x, got.y, got.z], file_pose, atol=1e-9)

        publisher.publish(world_state_msg(scene, moved, Time(sec=1)))
        assert wait_for(lambda: call_service(ros_node, GetScene, f"{NS}/get_scene",
                                             GetScene.Request(), 10).value.world.revision == 1,
                        30), "the contact planner never got the world state"

        # get_scene: the world, the module's new pose and latch; the scene file's initial
        # latches stay in latches.
        now = call_service(ros_node, GetScene, f"{NS}/get_scene", GetScene.Request(), 30).value
        pairs = {(latch.interface_a, latch.interface_b, latch.rotation_index) for latch in now.world.latches}
        assert (f"{MODULE}/bottom", "client/c2", 1) in pairs
        assert now.world.robot.base_support == "servicer/s3"
        got = now.object_poses[i].position
        new_pose = scene.object_pose(MODULE, moved.contact.object_latches[MODULE]).translation
        assert np.allclose([got.x, got.y, got.z], new_pose, atol=1e-9)
        assert now.objects[i].latched_to == ["client/c2" if n == f"{MODULE}/bottom" else ""
                                             for n in now.objects[i].interfaces]
        supports = {s.id: s.latched_to for s in now.supports}
        assert supports["client/c2"] == f"{MODULE}/bottom"
        assert supports[scene.object_latches[MODULE].support] == ""
        got = now.objects[i].pose.position
        assert np.allclose([got.x, got.y, got.z], new_pose, atol=1e-9)
        initially = {(latch.interface_a, latch.interface_b) for latch in now.latches}
        assert (scene.object_latches[MODULE].interface,
                scene.object_latches[MODULE].support) in initially

        # A validated goal for the moved module, from the world (no start): back to its
        # scene-file support. Checked in the scene file's world, its start would mismatch.
        goal = PlanTask.Goal(task=PlanTask.Goal.MANIPULATION, object_id=MODULE,
                             place_support=scene.object_latches[MODULE].support,
                             place_rotation_index=1, validate=True, seed=1,
                             max_planning_time=60.0)
        outcome = call_action(ros_node, PlanTask, f"{NS}/plan_task", goal, 120)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert outcome.value.status == GoalStatus.STATUS_SUCCEEDED, (
            result.error_message, list(result.validation_attempts),
            [v.message for v in result.violations])
        assert result.error_code == ErrorCode.SUCCESS and result.validation_attempts
        assert not result.violations
        starts = {(latch.interface_a, latch.interface_b, latch.rotation_index)
                  for latch in result.plan.start_latches}
        assert (f"{MODULE}/bottom", "client/c2", 1) in starts
        assert result.plan.start.base_support == "servicer/s3"

        # plan_path: a start that is free where the scene file has the module but in
        # collision with it where it now is, is START_STATE_INVALID naming it.
        grasp = next(c for c in result.plan.latch_commands
                     if c.latch and f"{MODULE}/top" in (c.interface_a, c.interface_b))
        names = list(result.plan.trajectory.joint_names)
        point = min(result.plan.trajectory.points,
                    key=lambda p: abs(seconds(p.time_from_start) - seconds(grasp.time_from_start)))
        q = np.array([point.positions[names.index(n)] for n in scene.robot.joint_names])
        start_q = _touching_start(scene, moved, q)
        assert start_q is not None, "no start in collision with the moved module near the grasp"
        start = ContactState(**{**moved.contact.__dict__, "q": start_q})
        request = PlanPath.Request(start=contact_state_msg(scene, start),
                                   goal_joint_positions=[float(v) for v in scene.initial.q],
                                   max_planning_time=5.0, seed=1)
        answer = call_service(ros_node, PlanPath, f"{NS}/plan_path", request, 30, 60)
        assert answer.ok, answer.message
        assert answer.value.error_code == ErrorCode.START_STATE_INVALID, \
            answer.value.error_message
        assert MODULE in answer.value.error_message

        # Another scene's world state is ignored, with the reason in each node's log.
        other = world_state_msg(scene, moved, Time(sec=2))
        other.scene, other.revision = "another_scene", 7
        publisher.publish(other)
        logs = [nodes / f"{name}.log" for name in EXECUTABLES]
        assert wait_for(lambda: all("world state ignored" in log.read_text(errors="replace")
                                    and "another_scene" in log.read_text(errors="replace")
                                    for log in logs), 30), \
            [log.read_text(errors="replace") for log in logs]
        now = call_service(ros_node, GetScene, f"{NS}/get_scene", GetScene.Request(), 30).value
        assert now.world.revision == 1
    finally:
        ros_node.destroy_publisher(publisher)
