"""The nodes start from scripts/launch.sh, every endpoint is discoverable with its contract
type and answers over DDS, and the script stops everything it started."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
from action_msgs.msg import GoalStatus
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan
from rclpy.action import get_action_names_and_types
from ros_harness import NODES, ROOT, Launched, wait_for

from locoman_common.errors import ErrorCode
from locoman_planner.ros.calls import call_action, call_service

pytestmark = pytest.mark.ros

SERVICES = {
    "/locoman/plan_path": "locoman_msgs/srv/PlanPath",
    "/locoman/validate_plan": "locoman_msgs/srv/ValidatePlan",
    "/locoman/get_scene": "locoman_msgs/srv/GetScene",
}
ACTIONS = {"/locoman/plan_task": "locoman_msgs/action/PlanTask",
           "/locoman/execute_plan": "locoman_msgs/action/ExecutePlan"}


def _graph(node):
    services = dict((name, types) for name, types in node.get_service_names_and_types())
    actions = dict((name, types) for name, types in get_action_names_and_types(node))
    return services, actions


def _all_discovered(node, services, actions):
    found_services, found_actions = _graph(node)
    return (all(types in found_services.get(name, []) for name, types in services.items())
            and all(types in found_actions.get(name, []) for name, types in actions.items()))


def test_every_endpoint_is_discoverable_with_its_contract_type(launched, ros_node):
    assert wait_for(lambda: _all_discovered(ros_node, SERVICES, ACTIONS), timeout=30), (
        f"discovered {_graph(ros_node)}; node output:\n{launched.output()}")


# The layers behind these endpoints are not built yet. Until they are, each endpoint must
# answer with NOT_AVAILABLE and a message that says so: never a fake plan.
def test_plan_path_answers_an_empty_request_with_invalid_goal(launched, ros_node):
    outcome = call_service(ros_node, PlanPath, "/locoman/plan_path", PlanPath.Request(), 30)
    assert outcome.ok and outcome.value.error_code == ErrorCode.INVALID_GOAL


def test_get_scene_describes_the_configured_scene(launched, ros_node):
    outcome = call_service(ros_node, GetScene, "/locoman/get_scene", GetScene.Request(), 30)
    assert outcome.ok, outcome.message
    scene = outcome.value
    assert scene.error_code == ErrorCode.SUCCESS
    assert (scene.robot, scene.scene, scene.frame_id) == ("mosar_wm", "mosar_demonstrator", "world")
    assert len(scene.supports) == 15 and len(scene.objects) == 6
    assert scene.gravity.z == pytest.approx(-9.81)
    s1 = next(s for s in scene.supports if s.id == "servicer/s1")
    assert s1.latched_to == "ee_a" and s1.pose.position.z == pytest.approx(0.2)
    assert ("module_3/bottom", "servicer/s6", 1) in [
        (latch.interface_a, latch.interface_b, latch.rotation_index) for latch in scene.latches]
    assert scene.end_effectors == ["ee_a", "ee_b"] and len(scene.joints) == 7
    assert scene.initial_state.base_support == "servicer/s1"
    assert list(scene.initial_state.joint_state.name) == list(scene.joints)


def test_validate_plan_does_not_claim_validity_it_did_not_check(launched, ros_node):
    outcome = call_service(ros_node, ValidatePlan, "/locoman/validate_plan",
                           ValidatePlan.Request(), timeout=30)
    assert outcome.ok and outcome.value.valid is False
    assert outcome.value.error_code == ErrorCode.INVALID_GOAL


def test_plan_task_answers_an_empty_goal_with_invalid_goal(launched, ros_node):
    outcome = call_action(ros_node, PlanTask, "/locoman/plan_task", PlanTask.Goal(), timeout=30)
    assert outcome.ok, outcome.message
    assert outcome.value.status == GoalStatus.STATUS_ABORTED
    result = outcome.value.result
    assert result.error_code == ErrorCode.INVALID_GOAL and "task must be" in result.error_message
    assert len(result.plan.trajectory.points) == 0


def _expect_clean_stop(nodes: Launched, sig: int, expected_status: int, ns: str) -> None:
    status = nodes.stop(sig)
    assert status == expected_status, nodes.output()
    assert not nodes.group_alive(), "a node outlived the launch script"
    log = nodes.output()
    for node in NODES:
        assert f"[{ns}.{node}]: ready" in log, log


def _all_ready(nodes: Launched, ns: str) -> bool:
    return all(nodes.ready_count(ns, node) for node in NODES)


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=["SIGINT", "SIGTERM"])
@pytest.mark.slow
def test_launch_script_stops_every_node(tmp_path, sig, status):
    # Readiness from this launch's own log, in a namespace of its own: the graph may still
    # list the endpoints of the previous parametrization's nodes, and a signal sent on that
    # evidence once reached the script before it had started (exit -15, not 143).
    ns = f"stoptest_{signal.Signals(sig).name.lower()}"
    nodes = Launched(tmp_path / "nodes.log", "-r", f"__ns:=/{ns}")
    try:
        assert wait_for(lambda: _all_ready(nodes, ns), timeout=60), nodes.output()
    finally:
        _expect_clean_stop(nodes, sig, status, ns)


def _catches(pid: int, sig: int) -> bool:
    """True once the process has a handler for ``sig`` (a bash trap)."""
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    except OSError:
        pass
    return False


def test_launch_script_signaled_while_it_starts_exits_143_and_leaves_nothing(tmp_path):
    """The traps are the script's first commands: a SIGTERM while it sets up, checks the
    graph or starts the nodes ends it with 143 and every process it started."""
    nodes = Launched(tmp_path / "nodes.log", "-r", "__ns:=/earlystop")
    assert wait_for(lambda: _catches(nodes.proc.pid, signal.SIGTERM), timeout=10, period=0.005)
    began = time.monotonic()
    status = nodes.stop(signal.SIGTERM)
    assert status == 143, nodes.output()
    assert time.monotonic() - began < 10, "the trap waited for a command to finish"
    assert not nodes.group_alive()
    assert "]: ready" not in nodes.output()  # it stopped before any node was up


@pytest.mark.slow
def test_namespace_remap_moves_every_endpoint(tmp_path, ros_node):
    nodes = Launched(tmp_path / "nodes.log", "-r", "__ns:=/other")
    try:
        # Ready by the log first: the graph alone can show a service that only has clients
        # (the launcher's own check for servers makes some, for a moment).
        assert wait_for(lambda: _all_ready(nodes, "other"), timeout=60), nodes.output()
        services = {name.replace("/locoman/", "/other/"): t for name, t in SERVICES.items()}
        actions = {name.replace("/locoman/", "/other/"): t for name, t in ACTIONS.items()}
        assert wait_for(lambda: _all_discovered(ros_node, services, actions), timeout=30), (
            f"discovered {_graph(ros_node)}; node output:\n{nodes.output()}")
        outcome = call_service(ros_node, GetScene, "/other/get_scene", GetScene.Request(), 30)
        assert outcome.ok, outcome.message
    finally:
        _expect_clean_stop(nodes, signal.SIGTERM, 143, "other")


@pytest.mark.slow
def test_launch_script_without_respawn_stops_the_others_when_one_node_dies(tmp_path):
    nodes = Launched(tmp_path / "nodes.log", "--no-respawn", "-r", "__ns:=/dietest")
    try:
        assert wait_for(lambda: _all_ready(nodes, "dietest"), timeout=60), nodes.output()
        children = nodes.nodes()
        assert set(children) == set(NODES), children
        os.kill(children["path_planner"], signal.SIGKILL)
        status = nodes.proc.wait(timeout=15)
        assert status == 128 + signal.SIGKILL, nodes.output()  # the dead node's status
        assert wait_for(lambda: not nodes.group_alive(), timeout=10), "nodes left running"
        assert "path_planner exited (status 137); stopping the others" in nodes.output()
    finally:
        nodes.stop()


def test_a_node_with_a_bad_scene_file_stops_with_the_reason(tmp_path):
    bad = tmp_path / "scene.yaml"
    bad.write_text("name: x\ncolour: red\n")
    exe = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "contact_planner"
    done = subprocess.run([str(exe), "--ros-args", "-p", f"scene_file:={bad}"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert f"parameter scene_file: {bad}" in done.stderr and "Traceback" not in done.stderr
