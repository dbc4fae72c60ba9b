"""Nodes that end every goal with a result, survive their neighbours and die with their
launcher: signals with a goal in flight, a killed neighbour, a missing and a dying
validator, a second launch, parameters set at run time, and how long results are kept.

One launched set (namespace /life) is shared by most tests, in this file's order; the
signal tests start a contact_planner of their own, since they stop it."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
import rclpy
import yaml
from action_msgs.msg import GoalStatus
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import PlanPath, ValidatePlan
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.action import ActionClient
from rclpy.parameter import Parameter, parameter_value_to_python
from ros_harness import NODES, ROOT, Launched, pid_alive, wait_for

from locoman_common.errors import ErrorCode
from locoman_planner.ros.calls import call_action, call_service
from locoman_planner.ros.conversions import plan_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]  # goals planned, nodes killed and restarted

NS = "life"
KEEP = 3.0  # result_keep_time of the shared set, s
CONTACT_PLANNER = (ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner"
                   / "contact_planner")


def _goal(task_file: str, **fields) -> PlanTask.Goal:
    goal = PlanTask.Goal()
    values = yaml.safe_load((ROOT / "config" / "tasks" / task_file).read_text())
    values.pop("start", None)
    values.update(fields)
    for name, value in values.items():
        setattr(goal, name, value)
    return goal


def _set(ros_node, node: str, name: str, value):
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    outcome = call_service(ros_node, SetParameters, f"/{NS}/{node}/set_parameters", request, 30)
    assert outcome.ok, outcome.message
    return outcome.value.results[0]


def _get(ros_node, node: str, name: str):
    outcome = call_service(ros_node, GetParameters, f"/{NS}/{node}/get_parameters",
                           GetParameters.Request(names=[name]), 30)
    assert outcome.ok, outcome.message
    return parameter_value_to_python(outcome.value.values[0])


# --- a contact_planner of its own: signals, and no validator ------------------------------

class _LonePlanner:
    def __init__(self, log_path, namespace: str) -> None:
        self.namespace = namespace
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(
            [str(CONTACT_PLANNER), "--ros-args", "--params-file",
             str(ROOT / "config" / "contact_planner.yaml"), "-r", f"__ns:=/{namespace}"],
            stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)
        self._log.close()


@pytest.fixture
def lone(tmp_path, request, ros_node):
    """A contact_planner of its own, once it has answered a goal of this client: right after
    discovery a goal's response can be lost (the server had not matched our reader yet), and
    the goals these tests send must not be the first."""
    planner = _LonePlanner(tmp_path / "contact_planner.log", f"lone_{request.node.callspec.id}")
    try:
        first = call_action(ros_node, PlanTask, f"/{planner.namespace}/plan_task",
                            PlanTask.Goal(), 60)  # empty: INVALID_GOAL at once
        assert first.ok, f"{first.message}\n{planner.output()}"
        yield planner
    finally:
        planner.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_aborts_the_goal_in_flight_and_the_node_exits_0(ros_node, lone, sig):
    action = f"/{lone.namespace}/plan_task"
    if sig == signal.SIGTERM:
        # No validator on this domain's namespace: a goal with validate fails before planning.
        began = time.monotonic()
        outcome = call_action(ros_node, PlanTask, action, _goal("D3.yaml", validate=True), 60)
        assert outcome.ok, f"{outcome.message}\n{lone.output()}"
        result = outcome.value.result
        assert result.error_code == ErrorCode.NOT_AVAILABLE, result.error_message
        assert f"/{lone.namespace}/validate_plan" in result.error_message
        # Discovery took its time before the goal was sent; from then on, about 1.5 s.
        assert result.planning_time < 2.0 and time.monotonic() - began < 60
    signaled = {}

    def on_feedback(message):
        if not signaled and message.feedback.stage != "starting":
            signaled["at"] = time.monotonic()
            lone.proc.send_signal(sig)

    outcome = call_action(ros_node, PlanTask, action, _goal("D3.yaml"), 60,
                          feedback_callback=on_feedback)
    answered = time.monotonic()
    assert outcome.ok, f"{outcome.message}\n{lone.output()}"
    assert signaled, "D3 ended before its first feedback"
    assert outcome.value.status == GoalStatus.STATUS_ABORTED
    result = outcome.value.result
    assert result.error_code == ErrorCode.NOT_AVAILABLE, result.error_message
    assert "shutting down" in result.error_message
    assert len(result.plan.trajectory.points) == 0
    status = lone.proc.wait(10)
    exited = time.monotonic()
    log = lone.output()
    assert status == 0, log
    assert "Traceback" not in log and "terminate called" not in log, log
    # The node's bound is 2 s; allow for this loaded machine's scheduling and the feedback's
    # delay (the signal is sent from the client's spin).
    assert answered - signaled["at"] < 5.0 and exited - signaled["at"] < 6.0, (
        answered - signaled["at"], exited - signaled["at"])


# --- the shared launched set ---------------------------------------------------------------

@pytest.fixture(scope="module")
def life(tmp_path_factory):
    nodes = Launched(tmp_path_factory.mktemp("life") / "nodes.log", "-r", f"__ns:=/{NS}",
                     "-p", f"result_keep_time:={KEEP}")
    ready = wait_for(lambda: all(nodes.ready_count(NS, n) for n in NODES), timeout=90)
    assert ready, nodes.output()
    yield nodes
    nodes.stop()


def test_a_second_launch_on_the_same_domain_is_refused_naming_the_endpoints(life, tmp_path):
    second = Launched(tmp_path / "second.log", "-r", f"__ns:=/{NS}")
    try:
        status = second.proc.wait(60)
    finally:
        second.stop()
    output = second.output()
    assert status == 3, output
    for name in ("plan_task", "plan_path", "validate_plan", "get_scene"):
        assert f"/{NS}/{name}" in output, output
    assert "]: ready" not in output, output  # nothing was started


def test_a_read_only_parameter_is_refused(life, ros_node):
    for node, name, value in [("contact_planner", "scene_file", "config/scenes/other.yaml"),
                              ("contact_planner", "sample_period", 0.02),
                              ("contact_planner", "result_keep_time", 10.0),
                              ("path_planner", "sample_period", 0.02),
                              ("validator", "model_uncertainty", 0.1)]:
        result = _set(ros_node, node, name, value)
        assert not result.successful, (node, name)
        assert _get(ros_node, node, name) != value


def test_a_value_out_of_range_is_refused(life, ros_node):
    result = _set(ros_node, "contact_planner", "max_planning_time", -1.0)
    assert not result.successful
    assert _get(ros_node, "contact_planner", "max_planning_time") == 30.0


def test_a_dynamic_parameter_is_applied_to_the_next_goal(life, ros_node):
    assert _set(ros_node, "contact_planner", "max_planning_time", 0.5).successful
    try:
        began = time.monotonic()
        outcome = call_action(ros_node, PlanTask, f"/{NS}/plan_task", _goal("D3.yaml"), 60)
        assert outcome.ok, outcome.message
        result = outcome.value.result
        # D3 takes seconds to plan: within 0.5 s there is no plan, and the budget is named.
        assert result.error_code == ErrorCode.TIMED_OUT, result.error_message
        assert "max_planning_time (0.5 s)" in result.error_message, result.error_message
        assert result.planning_time < 3.0 and time.monotonic() - began < 60
    finally:
        assert _set(ros_node, "contact_planner", "max_planning_time", 30.0).successful


def test_results_are_kept_for_result_keep_time(life, ros_node):
    # A goal of our own client, so that its id is known (an empty goal ends at once).
    client = ActionClient(ros_node, PlanTask, f"/{NS}/plan_task")
    try:
        assert client.wait_for_server(timeout_sec=30)
        sent = client.send_goal_async(PlanTask.Goal())
        rclpy.spin_until_future_complete(ros_node, sent, timeout_sec=30)
        handle = sent.result()
        assert handle is not None and handle.accepted
        result = handle.get_result_async()
        rclpy.spin_until_future_complete(ros_node, result, timeout_sec=30)
        assert result.done() and result.result().status == GoalStatus.STATUS_ABORTED
        finished = time.monotonic()
        kind = PlanTask.Impl.GetResultService

        def status_now() -> int:
            asked = call_service(ros_node, kind, f"/{NS}/plan_task/_action/get_result",
                                 kind.Request(goal_id=handle.goal_id), 30)
            assert asked.ok, asked.message
            return asked.value.status

        assert status_now() == GoalStatus.STATUS_ABORTED  # kept for now
        # Forgotten once result_keep_time has passed, not after rclpy's default 900 s.
        assert wait_for(lambda: status_now() == GoalStatus.STATUS_UNKNOWN, timeout=5 * KEEP + 10)
        assert time.monotonic() - finished >= KEEP - 0.5
    finally:
        client.destroy()


def test_a_killed_neighbour_is_restarted_and_the_goal_in_flight_is_unharmed(life, ros_node):
    before = life.nodes()
    assert set(before) == set(NODES), before
    ready = life.ready_count(NS, "path_planner")
    killed = []

    def on_feedback(_message):
        if not killed:
            os.kill(before["path_planner"], signal.SIGKILL)
            killed.append(time.monotonic())

    outcome = call_action(ros_node, PlanTask, f"/{NS}/plan_task", _goal("D3.yaml"), 90,
                          feedback_callback=on_feedback)
    assert outcome.ok, outcome.message
    assert killed
    result = outcome.value.result
    assert outcome.value.status == GoalStatus.STATUS_SUCCEEDED, result.error_message
    assert len(result.plan.trajectory.points) > 0
    assert wait_for(lambda: life.ready_count(NS, "path_planner") > ready, timeout=60), \
        life.output()
    assert "path_planner exited (status 137); restarting it" in life.output()
    after = life.nodes()
    assert after["contact_planner"] == before["contact_planner"]
    assert after["validator"] == before["validator"]
    assert after["path_planner"] != before["path_planner"]
    answered = call_service(ros_node, PlanPath, f"/{NS}/plan_path", PlanPath.Request(), 30)
    assert answered.ok and answered.value.error_code == ErrorCode.INVALID_GOAL


def test_a_validator_killed_mid_check_gives_not_available_naming_it(life, ros_node):
    # A simulation 20x finer than configured: the check lasts long enough to be killed in.
    assert _set(ros_node, "validator", "rate", 20000.0).successful
    victim = life.nodes()["validator"]
    ready = life.ready_count(NS, "validator")
    killed = []

    def on_feedback(message):
        if not killed and message.feedback.stage == "validation":
            os.kill(victim, signal.SIGKILL)
            killed.append(time.monotonic())

    goal = _goal("D4.yaml", validate=True, max_planning_time=300.0)
    outcome = call_action(ros_node, PlanTask, f"/{NS}/plan_task", goal, 300,
                          feedback_callback=on_feedback)
    answered = time.monotonic()
    assert outcome.ok, outcome.message
    result = outcome.value.result
    assert killed, f"validation ended before it could be killed: {result.error_message}"
    assert result.error_code == ErrorCode.NOT_AVAILABLE, result.error_message
    assert f"/{NS}/validate_plan" in result.error_message
    # DDS sees a killed process go when its 5 s lease ends (ros/runtime.py).
    assert answered - killed[0] < 20.0
    assert wait_for(lambda: life.ready_count(NS, "validator") > ready, timeout=60), life.output()


def test_a_validation_in_progress_is_answered_when_the_validator_stops(life, ros_node,
                                                                      scene, d4):
    assert wait_for(lambda: "validator" in life.nodes(), timeout=60), life.output()
    assert _set(ros_node, "validator", "rate", 20000.0).successful  # a check of seconds
    victim = life.nodes()["validator"]
    ready = life.ready_count(NS, "validator")
    client = ros_node.create_client(ValidatePlan, f"/{NS}/validate_plan")
    try:
        assert client.wait_for_service(timeout_sec=30)
        time.sleep(1.0)  # a request sent at the moment of discovery can be lost
        future = client.call_async(ValidatePlan.Request(plan=plan_msg(scene, d4)))
        rclpy.spin_until_future_complete(ros_node, future, timeout_sec=1.0)
        assert not future.done(), "the check ended before the validator was stopped"
        os.kill(victim, signal.SIGTERM)
        stopped = time.monotonic()
        rclpy.spin_until_future_complete(ros_node, future, timeout_sec=15)
        assert future.done(), life.output()
        assert time.monotonic() - stopped < 5.0
        response = future.result()
        assert response.error_code == ErrorCode.NOT_AVAILABLE and not response.valid
        assert "validator is shutting down" in response.error_message
    finally:
        ros_node.destroy_client(client)
    # It exited 0 and, as any node that ends, was started again.
    assert wait_for(lambda: life.ready_count(NS, "validator") > ready, timeout=60), life.output()
    assert "validator exited (status 0); restarting it" in life.output()


def test_the_nodes_exit_when_the_launcher_is_killed(life):
    """Last of the shared set's tests: it ends the set."""
    nodes = life.nodes()
    assert set(nodes) == set(NODES), nodes
    life.proc.send_signal(signal.SIGKILL)
    life.proc.wait(10)
    gone = wait_for(lambda: not any(pid_alive(p) for p in nodes.values()), timeout=15)
    assert gone, {name: pid_alive(p) for name, p in nodes.items()}
    assert "Traceback" not in life.output()
