"""LocomanClient against the session's nodes (/locoman): the handles' done(), feedback(),
result(timeout) and cancel(), the short calls, and each failure as its typed error with a
code and a sentence. Nothing here changes the nodes' world (the executing client is
examples/client_d3.py's, tested in test_examples.py on nodes of its own)."""

from __future__ import annotations

import time

import pytest
import yaml
from locoman_msgs.msg import WorldState
from ros_harness import ROOT, wait_for

from locoman_common.errors import ErrorCode
from locoman_planner.ros.client import LocomanClient, LocomanError, NotAvailable, Refused, TimedOut

pytestmark = pytest.mark.ros


def task(name: str, **changes) -> dict:
    return {**yaml.safe_load((ROOT / "config" / "tasks" / f"{name}.yaml").read_text()), **changes}


@pytest.fixture(scope="module")
def client(launched, ros_node):
    return LocomanClient(ros_node, "/locoman", timeout=60.0)


def test_a_plan_handle_reports_feedback_then_its_result(client):
    seen = []
    planning = client.plan_task(task("D3"), on_feedback=seen.append)
    assert wait_for(planning.done, 120, 0.01)
    result = planning.result(timeout=1.0)
    assert result.error_code == ErrorCode.SUCCESS, result.error_message
    assert seen and planning.feedback() is seen[-1]
    assert result.plan.scene == "mosar_demonstrator" and result.plan.trajectory.points


def test_a_short_wait_for_a_result_times_out_and_the_goal_goes_on(client):
    planning = client.plan_task(task("D3", seed=7))
    with pytest.raises(TimedOut) as raised:
        planning.result(timeout=0.05)
    assert raised.value.code == ErrorCode.TIMED_OUT and "within 0.05 s" in raised.value.message
    assert planning.result(timeout=120).error_code == ErrorCode.SUCCESS


def test_cancel_ends_a_plan_as_canceled(client):
    # Three alternatives keep the planner at work for seconds after its first feedback.
    planning = client.plan_task(task("D3", seed=11, max_alternatives=3))
    assert wait_for(planning.feedback, 60, 0.01)
    result = planning.cancel()
    assert result is not None and result.error_code == ErrorCode.CANCELED, result


def test_the_validator_answers_through_a_handle(client):
    plan = client.plan_task(task("D1")).result(120).plan
    verdict = client.validate_plan(plan).result(timeout=300)
    assert verdict.error_code == ErrorCode.SUCCESS and verdict.valid
    assert 0 < verdict.max_torque_ratio <= 1


def test_the_short_calls_answer(client):
    assert client.get_scene().scene == "mosar_demonstrator"
    world = client.world_state()
    assert world.scene == "mosar_demonstrator" and world.robot.base_support


def test_a_world_the_executor_refuses_raises_refused_with_its_code(client):
    before = client.world_state()
    with pytest.raises(Refused) as raised:
        client.set_world_state(WorldState(scene="mosar_demonstrator"))
    assert raised.value.code == ErrorCode.INVALID_GOAL and raised.value.message
    assert client.world_state().revision == before.revision  # nothing changed


def test_a_bad_goal_field_is_named_before_anything_is_sent(client):
    with pytest.raises(ValueError, match="seed"):
        client.plan_task({"task": 1, "seed": "three"})


def test_no_server_raises_not_available_within_the_timeout(ros_node):
    began = time.monotonic()
    with pytest.raises(NotAvailable) as raised:
        LocomanClient(ros_node, "/nobody_here", timeout=1.0).plan_task(task("D1"))
    assert time.monotonic() - began < 10
    assert raised.value.code == ErrorCode.NOT_AVAILABLE and "/nobody_here/plan_task" in str(raised.value)
    with pytest.raises(LocomanError):
        LocomanClient(ros_node, "/nobody_here", timeout=1.0).get_scene()
