"""The executor's outputs for viewers, the operator's world state and simulate, over DDS:
/robot_description is the URDF and latched; /tf chained gives the plan's link poses at a
joint state's stamp; set_world_state is checked, moves the markers and the next execute
checks against it, and is refused while a plan executes; with simulate the joint states
are the validator's motion, off the reference by at most the reported tracking error, and
a cancel stops on it within the acceleration limits, where the world state says it rests.

One executor serves the module's tests, in order (each leaves the world the next starts
from); one validator serves simulate."""

from __future__ import annotations

import subprocess
import time

import numpy as np
import pinocchio as pin
import pytest
import rclpy
from locoman_msgs.action import ExecutePlan
from locoman_msgs.msg import Latch, WorldState
from locoman_msgs.srv import SetWorldState
from rclpy.qos import DurabilityPolicy, QoSProfile
from ros_harness import ROOT, stop_process, wait_for
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from locoman_common.errors import ErrorCode
from locoman_common.scene import Latch as SceneLatch
from locoman_common.spatial import mating_frame
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.replay import replay_states
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.execution.stop import position_at
from locoman_planner.execution.world import WorldState as CoreWorldState
from locoman_planner.ros.calls import call_action, call_service, send_goal, wait_for_result
from locoman_planner.ros.conversions import plan_msg, world_state_msg
from tf2_msgs.msg import TFMessage

BIN = ROOT / "install" / "{0}" / "lib" / "{0}"
NS, VALIDATOR_NS = "/exec_outputs", "/val_outputs"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
pytestmark = pytest.mark.slow  # motions executed in real time, in file order


def _start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def executor(ros_node):
    process = _start([str(BIN).format("locoman_planner") + "/executor", "--ros-args",
                      "-r", f"__ns:={NS}", "--params-file", str(ROOT / "config" / "executor.yaml"),
                      "-p", f"validator_service:={VALIDATOR_NS}/validate_plan"])
    try:
        from rclpy.action import get_action_names_and_types

        assert wait_for(lambda: any(n == f"{NS}/execute_plan"
                                    for n, _ in get_action_names_and_types(ros_node)), 60)
        yield NS
    finally:
        stop_process(process)


@pytest.fixture(scope="module")
def validator(ros_node):
    process = _start([str(BIN).format("locoman_validator") + "/validator", "--ros-args",
                      "-r", f"__ns:={VALIDATOR_NS}", "--params-file",
                      str(ROOT / "config" / "validator.yaml")])
    try:
        assert wait_for(lambda: f"{VALIDATOR_NS}/validate_plan" in
                        dict(ros_node.get_service_names_and_types()), 60)
        yield VALIDATOR_NS
    finally:
        stop_process(process)


class Recorder:
    """Every message of some topics, as the test's node receives them."""

    def __init__(self, node, topics: dict[str, tuple[type, object]]) -> None:
        self.node, self.got = node, {topic: [] for topic in topics}
        self.subscriptions = [node.create_subscription(kind, topic, self.got[topic].append, qos)
                              for topic, (kind, qos) in topics.items()]

    def spin_until(self, predicate, timeout: float) -> bool:
        return wait_for(lambda: (rclpy.spin_once(self.node, timeout_sec=0.05), predicate())[1],
                        timeout, period=0.0)

    def close(self) -> None:
        for s in self.subscriptions:
            self.node.destroy_subscription(s)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _since(stamp, started) -> float:
    """Seconds from ``started`` to ``stamp``, exact to the ns (epoch seconds as one float
    resolve only 0.24 us)."""
    return (stamp.sec - started.sec) + (stamp.nanosec - started.nanosec) * 1e-9


def _world_now(ros_node) -> WorldState:
    recorder = Recorder(ros_node, {f"{NS}/world_state": (WorldState, LATCHED)})
    try:
        assert recorder.spin_until(lambda: recorder.got[f"{NS}/world_state"], 30)
        return recorder.got[f"{NS}/world_state"][-1]
    finally:
        recorder.close()


def _set(ros_node, world: WorldState) -> SetWorldState.Response:
    outcome = call_service(ros_node, SetWorldState, f"{NS}/set_world_state",
                           SetWorldState.Request(world=world), 30)
    assert outcome.ok, outcome.message
    return outcome.value


def _planner_pose(scene, contact, q, link) -> np.ndarray:
    rooted = scene.robot.rooted(contact.grounded_end_effector)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
    base = mating_frame(scene.supports[contact.base_support].pose, contact.base_rotation_index)
    return (base * data.oMf[rooted.frame_id(link)]).homogeneous


def _chain(transforms: dict, frame: str, root: str) -> np.ndarray:
    h = np.eye(4)
    while frame != root:
        t = transforms[frame]
        r, p = t.transform.rotation, t.transform.translation
        h = pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, r.x, r.y, r.z, r.w])).homogeneous @ h
        frame = t.header.frame_id
    return h


def test_robot_description_is_the_urdf_and_latched(executor, ros_node, scene):
    time.sleep(1.0)  # subscribed well after the executor published it
    recorder = Recorder(ros_node, {"/robot_description": (String, LATCHED),
                                   "/tf_static": (TFMessage, LATCHED)})
    try:
        assert recorder.spin_until(lambda: recorder.got["/robot_description"]
                                   and recorder.got["/tf_static"], 30)
        assert recorder.got["/robot_description"][-1].data == \
            scene.robot.config.urdf.read_text()
        children = {t.child_frame_id for t in recorder.got["/tf_static"][-1].transforms}
        assert {f"support/{s}" for s in scene.supports} <= children
    finally:
        recorder.close()


def test_tf_chained_gives_the_plans_link_poses_at_a_joint_states_stamp(
        executor, ros_node, scene, walk):
    recorder = Recorder(ros_node, {"/joint_states": (JointState, 1000),
                                   "/tf": (TFMessage, 1000), "/tf_static": (TFMessage, LATCHED)})
    try:
        goal = ExecutePlan.Goal(plan=plan_msg(scene, walk))
        outcome = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan", goal, 120)
        assert outcome.ok and outcome.value.result.completed, outcome.value.result.error_message
        started = _seconds(outcome.value.result.started)  # to select this play's messages
        assert recorder.spin_until(lambda: recorder.got["/tf_static"], 10)
        recorder.spin_until(lambda: False, 1.0)  # the last messages in flight
        static = {t.child_frame_id: t for t in recorder.got["/tf_static"][-1].transforms}
        by_stamp: dict[tuple, dict] = {}
        for message in recorder.got["/tf"]:
            for t in message.transforms:
                key = (t.header.stamp.sec, t.header.stamp.nanosec)
                by_stamp.setdefault(key, {})[t.child_frame_id] = t
        states = [s for s in recorder.got["/joint_states"]
                  if _seconds(s.header.stamp) >= started - 1e-6]
        assert len(states) > 100
        traj, steps = walk.trajectory, [(s.start_time, s.grounded_end_effector)
                                        for s in walk.steps]
        checked, worst = 0, 0.0
        for state in states[:: max(1, len(states) // 40)] + [states[-1]]:
            key = (state.header.stamp.sec, state.header.stamp.nanosec)
            assert key in by_stamp, "a joint state without /tf at its stamp"
            tau = min(_since(state.header.stamp, outcome.value.result.started),
                      float(traj.t[-1]))
            contact = replay_states(scene, walk.start, walk.latches, steps, np.array([tau]))[0]
            q = position_at(traj.t, traj.q, traj.v, tau)
            transforms = {**static, **by_stamp[key]}
            for link in scene.robot.tree.links:
                gap = _chain(transforms, link, scene.frame_id)[:3, 3] - \
                    _planner_pose(scene, contact, q, link)[:3, 3]
                worst = max(worst, float(np.abs(gap).max()))
            checked += 1
        assert checked > 20
        assert worst < 1e-6
    finally:
        recorder.close()


def _moved(world: WorldState, object_si: str, support: str, rotation_index: int) -> WorldState:
    """``world`` with the object of ``object_si`` latched there instead."""
    owner = object_si.split("/")[0] + "/"
    world.latches = [latch for latch in world.latches if not (latch.interface_a.startswith(owner)
                                                      or latch.interface_b.startswith(owner))]
    world.latches.append(Latch(interface_a=object_si, interface_b=support,
                               rotation_index=rotation_index))
    return world


def test_set_world_state_moves_the_markers_and_the_next_execute_checks_against_it(
        executor, ros_node, scene, walk):
    before = _world_now(ros_node)
    assert before.robot.base_support == "servicer/s3"  # where the walk left it
    # Refused: module_1 on two supports; the world is unchanged.
    bad = _world_now(ros_node)
    bad.latches.append(Latch(interface_a="module_1/top", interface_b="client/c1",
                             rotation_index=1))
    refused = _set(ros_node, bad)
    assert refused.error_code == ErrorCode.INVALID_GOAL
    assert "module_1" in refused.error_message and "one support" in refused.error_message
    assert refused.world.revision == before.revision
    # Accepted: the robot back at the scene's start, module_1 moved to client/c5.
    wanted = _moved(world_state_msg(scene, CoreWorldState.initial(scene), before.stamp),
                    "module_1/bottom", "client/c5", 2)
    accepted = _set(ros_node, wanted)
    assert accepted.error_code == ErrorCode.SUCCESS, accepted.error_message
    assert accepted.world.revision == before.revision + 1
    again = _set(ros_node, wanted)  # the same world again changes nothing
    assert again.error_code == ErrorCode.SUCCESS and again.world.revision == before.revision + 1
    now = _world_now(ros_node)
    assert now.revision == before.revision + 1 and now.robot.base_support == "servicer/s1"
    recorder = Recorder(ros_node, {f"{NS}/scene_markers": (MarkerArray, LATCHED)})
    try:
        assert recorder.spin_until(lambda: recorder.got[f"{NS}/scene_markers"], 30)
        markers = recorder.got[f"{NS}/scene_markers"][-1].markers
        index = list(scene.objects).index("module_1")
        marker = next(m for m in markers if m.ns == "objects" and m.id == index)
        moved = next(latch for latch in now.latches if "module_1/bottom" in (latch.interface_a,
                                                                     latch.interface_b))
        assert moved.rotation_index == 2
        expected = scene.object_pose("module_1", SceneLatch("module_1/bottom", "client/c5", 2))
        p = marker.pose.position
        assert marker.header.frame_id == scene.frame_id
        assert np.abs(np.array([p.x, p.y, p.z]) - expected.translation).max() < 1e-9
    finally:
        recorder.close()
    # The walk planned in the scene file's world (module_1 on servicer/s2) is refused now,
    # naming module_1; the same walk planned in the world as set is executed, and while it
    # executes the world cannot be set.
    stale = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan",
                        ExecutePlan.Goal(plan=plan_msg(scene, walk)), 60)
    assert stale.ok and stale.value.result.error_code == ErrorCode.INVALID_GOAL
    assert "module_1" in stale.value.result.error_message
    start = ContactState.initial(scene)
    start.object_latches["module_1"] = SceneLatch("module_1/bottom", "client/c5", 2)
    replanned = TaskPlanner(scene, TaskOptions()).plan(
        TaskGoal(1, start, target_support="servicer/s3", seed=1), Progress(60))
    assert replanned.ok, replanned.message
    walk = replanned.value.plan
    from rclpy.action import ActionClient

    client = ActionClient(ros_node, ExecutePlan, f"{executor}/execute_plan")
    try:
        handle = send_goal(ros_node, client, ExecutePlan.Goal(plan=plan_msg(scene, walk)),
                           None, 30)
        assert handle is not None and handle.accepted
        busy = _set(ros_node, wanted)
        assert busy.error_code == ErrorCode.NOT_AVAILABLE and "executing" in busy.error_message
        result = wait_for_result(ros_node, client, handle, f"{executor}/execute_plan", 120)
        assert result.ok, result.message
        final = result.value.result
        assert final.completed, final.error_message
        assert final.world.robot.base_support == "servicer/s3"
        assert any("client/c5" in (latch.interface_a, latch.interface_b)
                   for latch in final.world.latches)  # module_1 stayed where it was set
    finally:
        client.destroy()


def test_simulate_with_no_validator_is_not_available(executor, ros_node, scene, walk):
    start = world_state_msg(scene, CoreWorldState.initial(scene), _world_now(ros_node).stamp)
    assert _set(ros_node, start).error_code == ErrorCode.SUCCESS
    goal = ExecutePlan.Goal(plan=plan_msg(scene, walk), simulate=True)
    outcome = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan", goal, 60)
    assert outcome.ok, outcome.message
    result = outcome.value.result
    assert result.error_code == ErrorCode.NOT_AVAILABLE
    assert f"{VALIDATOR_NS}/validate_plan" in result.error_message
    assert _world_now(ros_node).robot.base_support == "servicer/s1"  # it did not move


def test_simulate_plays_the_validators_motion_within_the_reported_tracking_error(
        executor, validator, ros_node, scene, walk):
    assert _world_now(ros_node).robot.base_support == "servicer/s1"
    recorder = Recorder(ros_node, {"/joint_states": (JointState, 1000)})
    try:
        goal = ExecutePlan.Goal(plan=plan_msg(scene, walk), simulate=True)
        outcome = call_action(ros_node, ExecutePlan, f"{executor}/execute_plan", goal, 180)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert result.completed and result.error_code == ErrorCode.SUCCESS, result.error_message
        assert result.max_tracking_error > 0 and result.tracking_joint in scene.robot.joint_names
        recorder.spin_until(lambda: False, 1.0)
        started = _seconds(result.started)
        states = [s for s in recorder.got["/joint_states"]
                  if _seconds(s.header.stamp) >= started - 1e-6]
        assert len(states) > 100
        order = [list(states[0].name).index(n) for n in scene.robot.joint_names]
        traj, worst = walk.trajectory, 0.0
        for state in states:
            tau = min(_since(state.header.stamp, result.started), float(traj.t[-1]))
            expected = position_at(traj.t, traj.q, traj.v, tau)
            worst = max(worst, float(np.abs(np.array(state.position)[order] - expected).max()))
        # (stamps are whole ns: the reference moves by less than 1e-8 rad within one)
        assert 0 < worst <= result.max_tracking_error + 1e-8
        # The world rests where the simulated robot does, not at the plan's end.
        rest = np.array(states[-1].position)[order]
        world = np.array(result.world.robot.joint_state.position)
        assert np.abs(world - rest).max() < 1e-12
        assert np.abs(world - walk.end.q).max() > 0
        assert result.world.robot.base_support == "servicer/s3"
    finally:
        recorder.close()


def test_simulate_canceled_stops_along_the_simulated_path(executor, validator, ros_node,
                                                           scene, walk):
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionClient

    start = world_state_msg(scene, CoreWorldState.initial(scene), _world_now(ros_node).stamp)
    assert _set(ros_node, start).error_code == ErrorCode.SUCCESS
    recorder = Recorder(ros_node, {"/joint_states": (JointState, 1000)})
    client = ActionClient(ros_node, ExecutePlan, f"{executor}/execute_plan")
    try:
        handle = send_goal(ros_node, client,
                           ExecutePlan.Goal(plan=plan_msg(scene, walk), simulate=True), None, 30)
        assert handle is not None and handle.accepted
        # Cancel mid-transfer: the first joint state of the play, then 3 s of it.
        assert recorder.spin_until(lambda: recorder.got["/joint_states"], 60)
        recorder.spin_until(lambda: False, 3.0)
        cancel = handle.cancel_goal_async()
        rclpy.spin_until_future_complete(ros_node, cancel, timeout_sec=10)
        outcome = wait_for_result(ros_node, client, handle, f"{executor}/execute_plan", 60)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        assert outcome.value.status == GoalStatus.STATUS_CANCELED, result.error_message
        assert result.error_code == ErrorCode.CANCELED and not result.completed
        assert 0 < result.plan_time < walk.trajectory.t[-1]
        assert 0 < result.stop_acceleration_ratio <= 1.0
        recorder.spin_until(lambda: False, 1.0)
        order = [list(recorder.got["/joint_states"][0].name).index(n)
                 for n in scene.robot.joint_names]
        rest = np.array(recorder.got["/joint_states"][-1].position)[order]
        world = np.array(result.world.robot.joint_state.position)
        assert np.abs(world - rest).max() < 1e-12
        assert np.abs(world - walk.end.q).max() > 1e-3  # stopped short of the end
        assert np.abs(np.array(recorder.got["/joint_states"][-1].velocity)).max() == 0.0
    finally:
        client.destroy()
        recorder.close()
