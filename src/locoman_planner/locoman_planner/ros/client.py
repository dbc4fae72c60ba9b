"""LocomanClient: locoman's nodes from a Python program, in the manner of nav2's
BasicNavigator.

    client = LocomanClient(namespace="/locoman")
    planning = client.plan_task({"task": 3, "object_id": "module_4", ...})
    result = planning.result()            # PlanTask.Result; error_code 0 is a plan
    client.execute_plan(result.plan).result()
    client.close()

The long calls (plan_task, validate_plan, execute_plan) return a handle at once: done(),
feedback(), result(timeout) and cancel(). A planning or execution failure is a value: the
Result's error_code and error_message. A failure to talk to the nodes raises a LocomanError
(its code is an ErrorCode, its message a sentence): NotAvailable when a server is missing,
busy or gone; TimedOut when a wait runs out; Refused when a service says no. No call waits
without a bound except result() with no timeout, which waits as long as the server lives.

Call rclpy.init() first. The client spins its node inside its calls: give it a node that
nothing else spins (by default it makes its own, and close() destroys it). Not for use
inside a node's callback.
"""

from __future__ import annotations

import math
import time
from typing import Any

import rclpy
from locoman_msgs.action import ExecutePlan, PlanTask
from locoman_msgs.msg import Plan, WorldState
from locoman_msgs.srv import GetScene, SetWorldState, ValidatePlan
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from locoman_common.errors import ErrorCode, Outcome, code_name
from locoman_common.ros.runtime import DEFAULT_NAMESPACE
from locoman_planner.ros.calls import ServiceCall, send_goal, wait_for_result
from locoman_planner.ros.fields import set_fields

CANCEL_WAIT = 5.0  # s a cancel waits for the server to agree
_SERVICE_TYPES = {"get_scene": GetScene, "set_world_state": SetWorldState,
                  "validate_plan": ValidatePlan}


class LocomanError(RuntimeError):
    """A call that could not be made or answered: ``code`` (ErrorCode) and ``message``."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(f"{code_name(code)}: {message}")
        self.code, self.message = int(code), message


class NotAvailable(LocomanError):
    """The server is not there, is busy with another goal, or went away."""


class TimedOut(LocomanError):
    """A wait ran out before the answer came."""


class Refused(LocomanError):
    """A service answered, and its answer is no (error_code and error_message)."""


def raise_for(outcome: Outcome):
    """The Outcome's value, or its failure raised as the LocomanError of its code."""
    if outcome.ok:
        return outcome.value
    kind = {ErrorCode.NOT_AVAILABLE: NotAvailable, ErrorCode.TIMED_OUT: TimedOut}.get(
        outcome.code, LocomanError)
    raise kind(outcome.code, outcome.message)


class GoalHandle:
    """A goal sent to an action server: its feedback as it comes, its result once it ends."""

    def __init__(self, node: Node, client: ActionClient, name: str, on_feedback=None) -> None:
        self.node, self.name, self._client = node, name, client
        self._on_feedback = on_feedback
        self._handle = None
        self._feedback = None
        self._result = None
        self._result_future = None

    def send(self, goal, timeout: float) -> GoalHandle:
        """Send ``goal``; raises NotAvailable if the server is missing or rejects it."""
        if not self._client.wait_for_server(timeout_sec=timeout):
            raise NotAvailable(ErrorCode.NOT_AVAILABLE,
                               f"no action server {self.name} within {timeout:g} s; are the "
                               "nodes running (scripts/launch.sh) on this ROS_DOMAIN_ID?")
        self._handle = send_goal(self.node, self._client, goal, self._got_feedback, timeout)
        if self._handle is None:
            raise NotAvailable(ErrorCode.NOT_AVAILABLE,
                               f"{self.name} neither accepted nor rejected the goal within "
                               f"{timeout:g} s; is the node overloaded or stuck?")
        if not self._handle.accepted:
            raise NotAvailable(ErrorCode.NOT_AVAILABLE,
                               f"{self.name} is busy: it rejected the goal because it takes "
                               "one goal at a time; send it again when the running one is done")
        self._result_future = self._handle.get_result_async()
        return self

    def done(self) -> bool:
        """Whether the goal has ended and its result is here (spins the node once)."""
        rclpy.spin_once(self.node, timeout_sec=0.0)
        return self._result is not None or self._result_future.done()

    def feedback(self):
        """The latest feedback (the action's Feedback), or None before the first."""
        rclpy.spin_once(self.node, timeout_sec=0.0)
        return self._feedback

    def status(self) -> int:
        """The goal's action_msgs GoalStatus code as last heard."""
        return int(self._handle.status)

    def result(self, timeout: float | None = None, cancel_when=None):
        """The action's Result once the goal ends; waits at most ``timeout`` s (None: as
        long as the server lives). When ``cancel_when()`` turns true, the goal is canceled
        and its end awaited. Raises TimedOut (the goal goes on: cancel() it if it should
        not) or NotAvailable (the server went away: the goal will never end)."""
        if self._result is None:
            if self._result_future.done():
                self._result = self._result_future.result().result
            else:
                wait = math.inf if timeout is None else timeout
                answer = raise_for(wait_for_result(self.node, self._client, self._handle,
                                                   self.name, wait, cancel_when=cancel_when,
                                                   cancel_on_timeout=False))
                self._result = answer.result
        return self._result

    def cancel(self, timeout: float = CANCEL_WAIT):
        """Ask the server to cancel the goal and wait at most ``timeout`` s for it to end;
        the Result (CANCELED, or whatever the goal ended with), or None if none came."""
        if self._result is None and not self._result_future.done():
            future = self._handle.cancel_goal_async()
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        try:
            return self.result(timeout)
        except LocomanError:
            return None

    def _got_feedback(self, message) -> None:
        self._feedback = message.feedback
        if self._on_feedback is not None:
            self._on_feedback(message.feedback)


class ServiceHandle:
    """A long service call (a validation): its answer once it comes. cancel() stops waiting;
    the server finishes the request (a service cannot be canceled)."""

    def __init__(self, node: Node, srv_type, name: str, request, timeout: float) -> None:
        self.node, self.name = node, name
        self._client = node.create_client(srv_type, name)
        self._call = ServiceCall(node, self._client, name, request)
        try:
            raise_for(self._call.start(timeout))
        except LocomanError:
            self.destroy()
            raise

    def done(self) -> bool:
        rclpy.spin_once(self.node, timeout_sec=0.0)
        return self._call.answer() is not None

    def feedback(self):
        return None  # a service has none

    def result(self, timeout: float | None = None):
        """The response; waits at most ``timeout`` s (None: without a bound)."""
        # A request lost right after discovery is sent once more; more copies would make
        # the server do a long job again and again.
        answer = raise_for(self._call.wait(math.inf if timeout is None else timeout,
                                           resend_every=5.0, max_sends=2))
        self.destroy()
        return answer

    def cancel(self) -> None:
        self.destroy()

    def destroy(self) -> None:
        if self._client is not None:
            self.node.destroy_client(self._client)
            self._client = None


class LocomanClient:
    """locoman's action and services under ``namespace``; ``timeout`` (s) bounds each wait
    for a server to appear, for a goal's acceptance and for a short call's answer."""

    def __init__(self, node: Node | None = None, namespace: str = f"/{DEFAULT_NAMESPACE}",
                 timeout: float = 10.0) -> None:
        if not timeout > 0:
            raise ValueError(f"timeout {timeout!r} must be > 0 s")
        self._owned = node is None
        self.node = node if node is not None else rclpy.create_node(
            f"locoman_client_{time.monotonic_ns() % 10**9}")
        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
        self.timeout = timeout
        self._actions: dict[str, ActionClient] = {}

    def close(self) -> None:
        """Destroy the action clients, and the node if the client made it."""
        for action in self._actions.values():
            action.destroy()
        self._actions.clear()
        if self._owned:
            self.node.destroy_node()

    def __enter__(self) -> LocomanClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def name(self, endpoint: str) -> str:
        return f"{self.namespace}/{endpoint}"

    def has_service(self, endpoint: str, timeout: float) -> bool:
        """Whether the service ``endpoint`` is on the ROS graph within ``timeout`` s."""
        client = self.node.create_client(_SERVICE_TYPES[endpoint], self.name(endpoint))
        try:
            return client.wait_for_service(timeout_sec=timeout)
        finally:
            self.node.destroy_client(client)

    # --- the long calls -------------------------------------------------------------------

    def plan_task(self, goal: PlanTask.Goal | dict[str, Any], on_feedback=None) -> GoalHandle:
        """Send a PlanTask goal (a message, or a dict of its fields as in config/tasks/);
        ``on_feedback(feedback)`` is called with each feedback. Raises ValueError (a bad
        field, named) or NotAvailable."""
        return self._send(PlanTask, "plan_task", as_message(PlanTask.Goal, goal), on_feedback)

    def execute_plan(self, plan: Plan, time_scale: float = 1.0, simulate: bool = False,
                     on_feedback=None) -> GoalHandle:
        """Send a plan to the executor (``time_scale``: plan s per wall s)."""
        goal = ExecutePlan.Goal(plan=plan, time_scale=float(time_scale), simulate=simulate)
        return self._send(ExecutePlan, "execute_plan", goal, on_feedback)

    def validate_plan(self, plan: Plan, **fields) -> ServiceHandle:
        """Ask the validator for its verdict on ``plan``; ``fields``: the request's other
        fields (include_profiles, measure_robustness, dispersions, dispersion_seed, ...)."""
        request = as_message(ValidatePlan.Request, {**fields})
        request.plan = plan
        return ServiceHandle(self.node, ValidatePlan, self.name("validate_plan"), request,
                             self.timeout)

    # --- the short calls ------------------------------------------------------------------

    def get_scene(self) -> GetScene.Response:
        """The scene the nodes plan in, as it is now (latches and object poses current)."""
        return self._call(GetScene, "get_scene", GetScene.Request())

    def world_state(self, timeout: float | None = None) -> WorldState:
        """The executor's latest world state (its transient-local topic)."""
        timeout = self.timeout if timeout is None else timeout
        box: list = []
        subscription = self.node.create_subscription(
            WorldState, self.name("world_state"), box.append,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        try:
            deadline = time.monotonic() + timeout
            while not box and time.monotonic() < deadline:
                rclpy.spin_once(self.node, timeout_sec=0.05)
        finally:
            self.node.destroy_subscription(subscription)
        if not box:
            raise NotAvailable(ErrorCode.NOT_AVAILABLE,
                               f"no world state on {self.name('world_state')} within "
                               f"{timeout:g} s; is the executor running (scripts/launch.sh) "
                               "on this ROS_DOMAIN_ID?")
        return box[-1]

    def set_world_state(self, world: WorldState | dict[str, Any]) -> WorldState:
        """Set the executor's world state; the world now. Raises Refused with the
        executor's code and sentence when it does not take it."""
        request = SetWorldState.Request(world=as_message(WorldState, world))
        response = self._call(SetWorldState, "set_world_state", request)
        if response.error_code != ErrorCode.SUCCESS:
            raise Refused(response.error_code, response.error_message)
        return response.world

    # --- plumbing -------------------------------------------------------------------------

    def _send(self, action_type, endpoint: str, goal, on_feedback) -> GoalHandle:
        name = self.name(endpoint)
        if name not in self._actions:
            self._actions[name] = ActionClient(self.node, action_type, name)
        return GoalHandle(self.node, self._actions[name], name, on_feedback).send(goal,
                                                                                  self.timeout)

    def _call(self, srv_type, endpoint: str, request):
        return ServiceHandle(self.node, srv_type, self.name(endpoint), request,
                             self.timeout).result(self.timeout)


def as_message(message_type, value):
    """``value`` if it is a ``message_type``, else a new one with the dict's fields set
    (raises FieldError, a ValueError that names the field)."""
    if isinstance(value, message_type):
        return value
    message = message_type()
    set_fields(message, value or {})
    return message
