"""locoman's nodes and a client of their endpoints, for bench/fuzz.py: scripts/launch.sh run
in a process group of its own (its nodes found by their command lines), and one rclpy node
with a client per endpoint that tells an answer from a hang and from a crash.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import rclpy
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan
from rclpy.action import ActionClient
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor

ROOT = Path(__file__).resolve().parents[1]

ENDPOINTS = ("plan_path", "plan_task", "validate_plan", "get_scene")
NODES = ("contact_planner", "path_planner", "validator")
SERVED_BY = {"plan_path": "path_planner", "plan_task": "contact_planner",
             "validate_plan": "validator", "get_scene": "contact_planner"}


# --- The nodes ---------------------------------------------------------------------------------

def children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def node_pids(launch_pid: int) -> dict[str, int]:
    """The node processes launch.sh started, by node name (from their command lines)."""
    pids = {}
    for child in children(launch_pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for part in command[:2]:
            name = os.path.basename(part.decode(errors="replace"))
            if name in NODES:
                pids[name] = child
    return pids


class LaunchedNodes:
    """scripts/launch.sh in a process group of its own, its output in ``log``."""

    def __init__(self, log: Path, ros_args: list[str]) -> None:
        self.log_path = log
        self.ros_args = ros_args
        self.proc: subprocess.Popen | None = None
        self.starts = 0
        self.start()

    def start(self) -> None:
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([str(ROOT / "scripts" / "launch.sh"), *self.ros_args],
                                     stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.starts += 1
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(self.pids()) < len(NODES):
            time.sleep(0.1)

    def pids(self) -> dict[str, int]:
        if self.proc is None or self.proc.poll() is not None:
            return {}
        return node_pids(self.proc.pid)

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()


# --- The client --------------------------------------------------------------------------------

@dataclass
class Answer:
    code: int | None = None  # the result's error_code; None when no answer came
    outcome: str = "answer"  # answer, hang, crash, rejected, client_error
    message: str = ""
    seconds: float = 0.0


def locked_action_client(base):
    """An ActionClient class whose requests are registered before their answers are handled.

    rclpy 7.1's ActionClient sends a goal (or result) request and only then records its
    sequence number; with the executor spinning in another thread the answer can be handled
    in between, and is dropped ("Ignoring unexpected goal response"), which would look like
    a hang of the server. Sending and handling answers under one lock closes that window.
    """

    class Locked(base):
        def __init__(self, *args, **kwargs) -> None:
            self._answer_lock = threading.RLock()
            super().__init__(*args, **kwargs)

        async def execute(self, taken_data):
            with self._answer_lock:
                return await super().execute(taken_data)

        def send_goal_async(self, *args, **kwargs):
            with self._answer_lock:
                return super().send_goal_async(*args, **kwargs)

        def _get_result_async(self, goal_handle):
            with self._answer_lock:
                return super()._get_result_async(goal_handle)

        def _cancel_goal_async(self, goal_handle):
            with self._answer_lock:
                return super()._cancel_goal_async(goal_handle)

    return Locked


class Client:
    """One rclpy node, spun by its own executor thread, with a client per endpoint."""

    def __init__(self, namespace: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"locoman_fuzz_{os.getpid()}", context=self.context)
        group = ReentrantCallbackGroup()
        ns = namespace.rstrip("/")
        self.services = {
            "plan_path": self.node.create_client(PlanPath, f"{ns}/plan_path", callback_group=group),
            "validate_plan": self.node.create_client(ValidatePlan, f"{ns}/validate_plan",
                                                     callback_group=group),
            "get_scene": self.node.create_client(GetScene, f"{ns}/get_scene", callback_group=group),
        }
        self.action = locked_action_client(ActionClient)(self.node, PlanTask, f"{ns}/plan_task",
                                                         callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self._spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self._spinner.start()

    def wait_for_servers(self, timeout: float) -> list[str]:
        """Endpoints with no server after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        missing = list(ENDPOINTS)
        while missing and time.monotonic() < deadline:
            missing = [e for e in missing if not (
                self.action.server_is_ready() if e == "plan_task" else
                self.services[e].service_is_ready())]
            time.sleep(0.1)
        return missing

    def call(self, endpoint: str, message, bound: float,
             died: Callable[[], bool] = lambda: False) -> Answer:
        """Send one request and wait for its answer, at most ``bound`` s; ``died`` tells
        whether the answering node is gone (then the answer is a crash, not a hang)."""
        began = time.monotonic()
        try:
            if endpoint == "plan_task":
                answer = self._goal(message, bound, died, began)
            else:
                future = self.services[endpoint].call_async(message)
                answer = self.wait(future, began + bound, died)
                if answer is not None and answer.outcome == "hang":
                    # The node serves one request at a time: let this one end before the
                    # next is sent, so that one hang is not counted for those behind it.
                    self.wait(future, time.monotonic() + 120.0, died)
                elif answer is None:
                    answer = Answer(future.result().error_code, "answer",
                                    future.result().error_message)
        except Exception as error:  # noqa: BLE001 - a message this client cannot send
            answer = Answer(None, "client_error", f"{type(error).__name__}: {error}")
        answer.seconds = time.monotonic() - began
        return answer

    def wait(self, future, deadline: float, died: Callable[[], bool]) -> Answer | None:
        """None once the future is done; else a hang (past ``deadline``, monotonic s) or a
        crash."""
        event = threading.Event()
        future.add_done_callback(lambda _: event.set())
        while not event.wait(0.05):
            if died():
                return Answer(None, "crash", "the answering node died with the request in flight")
            if time.monotonic() > deadline:
                return Answer(None, "hang", "no answer within the bound")
        return None

    def _goal(self, goal, bound: float, died, began: float) -> Answer:
        sent = self.action.send_goal_async(goal)
        answer = self.wait(sent, began + 20.0, died)
        if answer is not None:
            return answer
        handle = sent.result()
        if not handle.accepted:
            return Answer(None, "rejected", "the action server rejected the goal (busy)")
        result = handle.get_result_async()
        answer = self.wait(result, began + bound, died)
        if answer is not None:
            if answer.outcome == "hang":
                handle.cancel_goal_async()
                # Let the goal end before the next is sent, so that a hang is counted once.
                self.wait(result, time.monotonic() + 60.0, died)
            return answer
        response = result.result().result
        return Answer(response.error_code, "answer", response.error_message)

    def node_names(self) -> set[str]:
        return {name for name, _ in self.node.get_node_names_and_namespaces()}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2)
        self.action.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
