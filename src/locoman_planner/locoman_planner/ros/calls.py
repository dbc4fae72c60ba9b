"""Blocking calls to locoman endpoints from a client node that is not spinning elsewhere.

Each call spins the node only until its own future completes or the timeout passes, and
returns an Outcome: the answer, or why there is none. For client programs and tests, never
for use inside a node's callback (a callback must not spin).
"""

from __future__ import annotations

import time

import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.node import Node

from locoman_common.errors import ErrorCode, Outcome

# Seconds a server may be missing from the ROS graph before a client stops waiting for it:
# longer than a discovery hiccup on a loaded machine, short enough for a person waiting.
GONE_AFTER = 5.0
# Seconds after the status topic says a goal ended before its result is asked for again.
RESULT_RESEND = 3.0
TERMINAL = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)


def call_service(node: Node, srv_type, name: str, request, timeout: float,
                 answer_timeout: float | None = None) -> Outcome:
    """Call a service and wait at most ``timeout`` s for it to appear, then at most
    ``answer_timeout`` s (default: ``timeout``) for its answer; the Outcome's value is the
    response."""
    client = node.create_client(srv_type, name)
    try:
        call = ServiceCall(node, client, name, request)
        found = call.start(timeout)
        if not found.ok:
            return found
        return call.wait(timeout if answer_timeout is None else answer_timeout)
    finally:
        node.destroy_client(client)


class ServiceCall:
    """One request to a service, sent again while nothing has come back.

    As for goals (see send_goal), a request sent right after discovery can be lost: our
    services are pure (the same request, the same answer), so it is sent again every
    ``max(5 s, a quarter of the wait)``; the first answer wins.
    """

    def __init__(self, node: Node, client, name: str, request) -> None:
        self.node, self.client, self.name, self.request = node, client, name, request
        self.futures: list = []
        self.last_sent = 0.0

    def start(self, timeout: float) -> Outcome:
        """Wait at most ``timeout`` s for the service, then send the request."""
        if not self.client.wait_for_service(timeout_sec=timeout):
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"No service {self.name} within {timeout:g} s; are the "
                                   "nodes running (scripts/launch.sh) on this ROS_DOMAIN_ID?")
        self._send()
        return Outcome.success(None)

    def answer(self):
        """The first answer, or None."""
        return next((f.result() for f in self.futures if f.done()), None)

    def wait(self, timeout: float, resend_every: float | None = None,
             max_sends: int | None = None, gone_after: float = GONE_AFTER) -> Outcome:
        """Spin until an answer comes (its Outcome's value), ``timeout`` s pass, or the
        service has been gone from the ROS graph for ``gone_after`` s. The request is sent
        again every ``resend_every`` s (default: the longer of 5 s and a quarter of the
        wait), ``max_sends`` times in all at most."""
        resend_every = max(5.0, timeout / 4) if resend_every is None else resend_every
        now = time.monotonic()
        deadline, last_seen = now + timeout, now
        while self.answer() is None and now < deadline:
            if self.client.service_is_ready():
                last_seen = now
            elif now - last_seen > gone_after:
                return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                       f"{self.name} went away before it answered (gone from "
                                       f"the ROS graph for {gone_after:g} s); restart the "
                                       "nodes and ask again.")
            if now - self.last_sent > resend_every and (max_sends is None
                                                        or len(self.futures) < max_sends):
                self._send()
            rclpy.spin_once(self.node, timeout_sec=0.05)
            now = time.monotonic()
        answer = self.answer()
        if answer is None:
            return Outcome.failure(ErrorCode.TIMED_OUT,
                                   f"{self.name} did not answer within {timeout:g} s.")
        return Outcome.success(answer)

    def _send(self) -> None:
        self.futures.append(self.client.call_async(self.request))
        self.last_sent = time.monotonic()


def call_action(node: Node, action_type, name: str, goal, timeout: float,
                feedback_callback=None) -> Outcome:
    """Send a goal and wait for its result (at most ``timeout`` s for the server, for
    the goal's acceptance and for the result each; a server that goes away ends the wait).

    The Outcome's value is the GetResult response: ``.status`` (action_msgs GoalStatus) and
    ``.result`` (the action's Result).
    """
    client = ActionClient(node, action_type, name)
    try:
        if not client.wait_for_server(timeout_sec=timeout):
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"No action server {name} within {timeout:g} s; are the nodes "
                                   "running (scripts/launch.sh) on this ROS_DOMAIN_ID?")
        handle = send_goal(node, client, goal, feedback_callback, timeout)
        if handle is None:
            return Outcome.failure(ErrorCode.TIMED_OUT, f"{name} did not accept or reject the "
                                   f"goal within {timeout:g} s.")
        if not handle.accepted:
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"{name} rejected the goal (it plans one goal at a time).")
        return wait_for_result(node, client, handle, name, timeout)
    finally:
        client.destroy()


def wait_for_result(node: Node, client: ActionClient, handle, name: str, timeout: float,
                    gone_after: float = GONE_AFTER, cancel_when=None,
                    cancel_on_timeout: bool = True) -> Outcome:
    """Spin until an accepted goal's result comes, the server is gone, or ``timeout`` (s).

    The Outcome's value is the GetResult response. A server that has been missing from the
    ROS graph for ``gone_after`` s is gone (NOT_AVAILABLE): its goal will never end. DDS
    notices a killed process only when its lease runs out (5 s for locoman's nodes, see
    ros/runtime.py; 20 s with Fast DDS's defaults), so that case ends about ``gone_after`` s
    after that. On TIMED_OUT the goal is canceled (waiting at most 2 s for the server to
    agree) unless ``cancel_on_timeout`` is false. When ``cancel_when()`` becomes true the
    goal is canceled and its result (CANCELED, or whatever it ended with) awaited as usual.
    """
    deadline = time.monotonic() + timeout
    futures = [handle.get_result_async()]
    canceled = False
    last_seen = asked_at = time.monotonic()
    ended_at = None  # when the status topic first said that the goal ended
    while not any(f.done() for f in futures):
        now = time.monotonic()
        if client.server_is_ready():
            last_seen = now
        elif now - last_seen > gone_after:
            return Outcome.failure(ErrorCode.NOT_AVAILABLE,
                                   f"the planner on {name} went away while planning (gone "
                                   f"from the ROS graph for {gone_after:g} s); restart the "
                                   "nodes and send the goal again.")
        if now > deadline:
            if not cancel_on_timeout:
                return Outcome.failure(ErrorCode.TIMED_OUT,
                                       f"{name} returned no result within {timeout:g} s.")
            cancel = handle.cancel_goal_async()
            rclpy.spin_until_future_complete(node, cancel, timeout_sec=2.0)
            return Outcome.failure(ErrorCode.TIMED_OUT,
                                   f"{name} returned no result within {timeout:g} s; the goal "
                                   "was canceled.")
        if cancel_when is not None and not canceled and cancel_when():
            handle.cancel_goal_async()
            canceled = True
        # The status topic says the goal ended but no result came: the result request may
        # have been lost as a goal can be (see send_goal); ask again.
        if handle.status in TERMINAL:
            ended_at = ended_at or now
            if now - max(ended_at, asked_at) > RESULT_RESEND:
                futures.append(handle.get_result_async())
                asked_at = now
        rclpy.spin_once(node, timeout_sec=0.1)
    return Outcome.success(next(f for f in futures if f.done()).result())


def send_goal(node: Node, client: ActionClient, goal, feedback_callback, timeout: float):
    """Send a goal and wait for the server's accept or reject; None if neither came.

    Right after discovery, DDS may not yet have matched the goal service's reader and
    writer, and a request sent then is lost for good. So the goal is sent again if nothing
    came back within a few seconds; the first answer that accepts wins (a late duplicate is
    rejected by a server that plans one goal at a time, and is ignored here).
    """
    deadline = time.monotonic() + timeout
    sent, last_sent = [], 0.0
    while time.monotonic() < deadline:
        if not sent or (time.monotonic() - last_sent > 5.0 and not any(f.done() for f in sent)):
            sent.append(client.send_goal_async(goal, feedback_callback=feedback_callback))
            last_sent = time.monotonic()
        rclpy.spin_once(node, timeout_sec=0.05)
        answers = [f.result() for f in sent if f.done()]
        accepted = [h for h in answers if h.accepted]
        if accepted:
            return accepted[0]
        if answers and len(answers) == len(sent):
            return answers[0]  # every copy was answered, none accepted
    return None
