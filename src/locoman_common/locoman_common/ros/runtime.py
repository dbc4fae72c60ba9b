"""What every locoman node shares: start-up, spinning, a bounded shutdown, and an answer
for every request (parameters: ros/parameters.py).

Shutdown: SIGINT or SIGTERM (or the launcher's death, when scripts/launch.sh started the
node) sets the node's ``stopping`` event. Work in progress sees it (a goal's Progress, the
path planner's and the validator's stop callbacks) and ends with NOT_AVAILABLE "shutting
down"; requests that arrive meanwhile are answered the same way. Once nothing is running,
or after ``SHUTDOWN_GRACE`` s at most, the answers are given a moment to reach their
clients, the executor stops and the process exits 0: within 2 s of the signal.

Logging: the core logs with Python's ``logging`` (loggers named after its modules); a node
bridges the records of locoman's packages to its rclpy logger, at their level.
"""

from __future__ import annotations

import ctypes
import faulthandler
import hashlib
import logging
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import rclpy
from locoman_msgs.msg import WorldState
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.parameters import ConfigurationError
from locoman_common.ros.state_messages import world_contact_from_msg, world_scene_from_msg

DEFAULT_NAMESPACE = "locoman"

# s from the stop request until the executor stops, whatever is still running; then
# SHUTDOWN_LINGER s for the last answers to reach their clients. Together under 2 s.
SHUTDOWN_GRACE = 1.2
SHUTDOWN_LINGER = 0.3

SHUTTING_DOWN = ("the {what} is shutting down; send the request again when it is back "
                 "(scripts/launch.sh restarts it).")

# Set by scripts/launch.sh to its own pid: the node exits when that process dies.
LAUNCHER_PID_VARIABLE = "LOCOMAN_LAUNCHER_PID"

# A participant's liveliness lease: how long after a node is killed (SIGKILL, no goodbye)
# the others see its endpoints gone. Fast DDS's default is 20 s, so that a client waiting
# on a dead validator would wait that long; 5 s with a 1 s announcement still allows for a
# loaded machine. Used only when the caller set no Fast DDS profile of their own.
_FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com"><profiles>
  <participant profile_name="locoman_participant" is_default_profile="true"><rtps><builtin>
    <discovery_config>
      <leaseDuration><sec>5</sec></leaseDuration>
      <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
    </discovery_config>
  </builtin></rtps></participant>
</profiles></dds>
"""


class _StopRequested(Exception):
    """A signal arrived while the node was still being built."""


CORE_LOGGERS = ("locoman_common", "locoman_planner", "locoman_validator")


class RclpyLogHandler(logging.Handler):
    """Forwards ``logging`` records to an rclpy logger at the same level (DEBUG, INFO,
    WARNING, ERROR and above)."""

    def __init__(self, ros_logger) -> None:
        super().__init__()
        self.ros_logger = ros_logger

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = f"{record.name}: {record.getMessage()}"
            if record.levelno >= logging.ERROR:
                self.ros_logger.error(message)
            elif record.levelno >= logging.WARNING:
                self.ros_logger.warning(message)
            elif record.levelno >= logging.INFO:
                self.ros_logger.info(message)
            else:
                self.ros_logger.debug(message)
        except Exception:  # a log record must never break the work that logs it
            self.handleError(record)


def bridge_core_logging(ros_logger) -> None:
    """Send the core's ``logging`` records (INFO and above) to ``ros_logger``, once per
    process: a node's process holds one node."""
    for name in CORE_LOGGERS:
        logger = logging.getLogger(name)
        logger.handlers = [RclpyLogHandler(ros_logger)]
        logger.setLevel(logging.INFO)
        logger.propagate = False


class LocomanNode(Node):
    """A node that can be asked to stop while it works, and knows when it is idle."""

    def __init__(self, name: str) -> None:
        super().__init__(name, namespace=DEFAULT_NAMESPACE)
        bridge_core_logging(self.get_logger())
        self.stopping = threading.Event()
        self._work_lock = threading.Lock()
        self._work = 0

    @contextmanager
    def working(self) -> Iterator[None]:
        """Marks a callback's work, so that shutdown waits for it (up to its grace)."""
        with self._work_lock:
            self._work += 1
        try:
            yield
        finally:
            with self._work_lock:
                self._work -= 1

    def busy(self) -> bool:
        with self._work_lock:
            return self._work > 0

    def shutting_down(self, what: str) -> Outcome:
        return Outcome.failure(ErrorCode.NOT_AVAILABLE, SHUTTING_DOWN.format(what=what))

    def follow_world_state(self, scene, take: Callable) -> None:
        """Subscribe to world_state (transient local: the latest one comes at once). Each one
        of ``scene`` (the scene file's) goes to ``take(state, message, now)``, ``now`` the
        scene it is in (``scene``, or ``scene`` as a reconfiguration left it) and ``state``
        the core's contact state in it, with the objects where it has them; another scene's,
        or one that does not fit the scene, is ignored with the reason logged."""
        def on_world(message: WorldState) -> None:
            now = world_scene_from_msg(scene, message) if message.scene == scene.name \
                else Outcome.success(scene)  # another scene's: world_contact_from_msg says so
            state = world_contact_from_msg(now.value, message) if now.ok else now
            if not state.ok:
                self.get_logger().warning(f"world state ignored: {state.message}")
                return
            take(state.value, message, now.value)

        self._world_subscription = self.create_subscription(
            WorldState, "world_state", on_world,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
            callback_group=MutuallyExclusiveCallbackGroup())


def run_node(make_node: Callable[[], LocomanNode], args: list[str] | None = None) -> int:
    """Create the node and spin it on a multi-threaded executor until SIGINT/SIGTERM (or the
    launcher's death), then stop within 2 s, answering the work in progress.

    Returns the process exit code: 0 on a requested stop, 1 when the node failed to start
    (bad parameters; the message says why), 70 on an unexpected error.
    """
    stop = threading.Event()
    started = threading.Event()

    def on_signal(_number, _frame) -> None:
        stop.set()
        if not started.is_set():
            raise _StopRequested  # interrupt the construction; there is nothing to answer yet

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, on_signal)
    node, executor, spinner = None, None, None
    try:
        _use_short_dds_lease()
        launcher = _die_with_launcher()
        # Our handlers, not rclpy's: rclpy's would shut the context down at once, and no
        # goal in flight could be answered.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        # The main thread only waits, so that the signal handlers run at once.
        spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
        spinner.start()
        started.set()
        while not stop.wait(0.1):
            if not spinner.is_alive():
                return 70
            if launcher is not None and os.getppid() != launcher:
                node.get_logger().warning("the launcher is gone; stopping")
                stop.set()
        return _stop(node, executor)
    except (_StopRequested, KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ConfigurationError as error:
        print(f"{error}", file=sys.stderr)
        return 1
    finally:
        started.set()  # a late signal must not raise inside the clean-up
        _exit_if_stuck()
        if executor is not None:
            executor.shutdown(timeout_sec=0)
        if spinner is not None:
            # Its wait must end before the node and the context go, or the process aborts
            # ("terminate called without an active exception") as it exits.
            spinner.join(timeout=0.5)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


# s the clean-up after a node's end may take before the process exits anyway: the DDS
# teardown has been seen to hang (once in several runs, after a node that could not start).
CLEANUP_GRACE = 5.0


def _exit_if_stuck() -> None:
    """If the clean-up and the interpreter's exit have not ended the process CLEANUP_GRACE s
    from now, print where every thread is and exit with status 1. faulthandler's watchdog is
    a thread of its own that needs no Python lock, so a hang inside C code cannot hold it."""
    faulthandler.dump_traceback_later(CLEANUP_GRACE, exit=True)


def _spin(executor: MultiThreadedExecutor) -> None:
    try:
        executor.spin()
    except ExternalShutdownException:
        pass


def _stop(node: LocomanNode, executor: MultiThreadedExecutor) -> int:
    began = time.monotonic()
    node.get_logger().info("stopping: answering the work in progress")
    node.stopping.set()
    while node.busy() and time.monotonic() - began < SHUTDOWN_GRACE:
        time.sleep(0.02)
    still_busy = node.busy()
    # The answers were handed to DDS; give them a moment on the wire before the node goes.
    time.sleep(SHUTDOWN_LINGER)
    if still_busy:
        # A callback that did not see the stop in time: exit without it (its thread would
        # hold the interpreter's exit until it ends).
        node.get_logger().warning("stopped with a request unanswered (it did not end within "
                                  f"{SHUTDOWN_GRACE:g} s)")
        executor.shutdown(timeout_sec=0)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    node.get_logger().info("stopped")
    return 0


def _die_with_launcher() -> int | None:
    """When scripts/launch.sh started this node, have the kernel send SIGTERM when the
    launcher dies, even by SIGKILL. Returns the launcher's pid (also polled, since the
    kernel's request is lost if the launcher died before it was made)."""
    value = os.environ.pop(LAUNCHER_PID_VARIABLE, "")  # not for our own children
    if not value.isdigit():
        return None
    try:
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the poll in run_node still stops the node
    return int(value)


def _use_short_dds_lease() -> None:
    """Point Fast DDS at a profile with a short liveliness lease, unless the caller chose
    a profile or another middleware. The file is shared by every node of this user (one
    per content; a killed node leaves nothing behind)."""
    if os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return
    if os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or \
            os.environ.get("FASTDDS_DEFAULT_PROFILES_FILE"):
        return
    digest = hashlib.sha256(_FASTDDS_PROFILE.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"locoman-fastdds-{os.getuid()}-{digest}.xml"
    if not path.exists():
        handle, name = tempfile.mkstemp(prefix="locoman-fastdds-", suffix=".tmp")
        with os.fdopen(handle, "w") as file:
            file.write(_FASTDDS_PROFILE)
        os.replace(name, path)  # whole, even with another node writing it at once
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)


def guarded(node: Node, work: Callable[[], Outcome]) -> Outcome:
    """Run a request's work; a bug becomes an INTERNAL_ERROR answer, not a dead callback."""
    try:
        return work()
    except Exception as error:  # noqa: BLE001 - the caller must always get an answer
        node.get_logger().error(f"internal error: {traceback.format_exc()}")
        return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                               f"locoman failed on this request ({type(error).__name__}: "
                               f"{error}); please report it with the node's log.")
