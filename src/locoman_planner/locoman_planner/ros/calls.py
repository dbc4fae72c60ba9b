"""Blocking calls to locoman endpoints from a client node that is not spinning elsewhere.

Each call spins the node only until its own future completes or the timeout passes, and
returns an Outcome: the answer, or why there is none. For client programs and tests, never
for use inside a node's callback (a callback must not spin).
"""

from __future__ import annotations

import rclpy
from rclpy.action import ActionClient
from rclpy.node import Node

from locoman_planner.errors import ErrorCode, Outcome


def call_service(node: Node, srv_type, name: str, request, timeout: float) -> Outcome:
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"No service {name} within {timeout:g} s; are the nodes running "
                                   "(scripts/launch.sh) on this ROS_DOMAIN_ID?")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            return Outcome.failure(ErrorCode.TIMED_OUT,
                                   f"{name} did not answer within {timeout:g} s.")
        return Outcome.success(future.result())
    finally:
        node.destroy_client(client)


def call_action(node: Node, action_type, name: str, goal, timeout: float,
                feedback_callback=None) -> Outcome:
    """Send a goal and wait for its result.

    The Outcome's value is the GetResult response: ``.status`` (action_msgs GoalStatus) and
    ``.result`` (the action's Result).
    """
    client = ActionClient(node, action_type, name)
    try:
        if not client.wait_for_server(timeout_sec=timeout):
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"No action server {name} within {timeout:g} s; are the nodes "
                                   "running (scripts/launch.sh) on this ROS_DOMAIN_ID?")
        sent = client.send_goal_async(goal, feedback_callback=feedback_callback)
        rclpy.spin_until_future_complete(node, sent, timeout_sec=timeout)
        if not sent.done():
            return Outcome.failure(ErrorCode.TIMED_OUT,
                                   f"{name} did not accept or reject the goal within {timeout:g} s.")
        handle = sent.result()
        if not handle.accepted:
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"{name} rejected the goal (it plans one goal at a time).")
        result = handle.get_result_async()
        rclpy.spin_until_future_complete(node, result, timeout_sec=timeout)
        if not result.done():
            handle.cancel_goal_async()
            return Outcome.failure(ErrorCode.TIMED_OUT,
                                   f"{name} returned no result within {timeout:g} s.")
        return Outcome.success(result.result())
    finally:
        client.destroy()
