"""Starting locoman's nodes for a test, and waiting on the ROS graph."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODES = ("contact_planner", "path_planner", "validator", "executor")  # scripts/launch.sh's


class Launched:
    """scripts/launch.sh running in its own process group, with its output in a log file."""

    def __init__(self, log_path: Path, *ros_args: str) -> None:
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(
            [str(ROOT / "scripts" / "launch.sh"), *ros_args],
            stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)

    def group_alive(self) -> bool:
        try:
            os.killpg(self.proc.pid, 0)
        except ProcessLookupError:
            return False
        return True

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        """Signal the launch script only; it must stop its nodes. Returns its exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            status = self.proc.wait(timeout)
        finally:
            # Whatever the script did, leave nothing behind for the next test.
            deadline = time.monotonic() + 5
            while self.group_alive() and time.monotonic() < deadline:
                time.sleep(0.1)
            if self.group_alive():
                os.killpg(self.proc.pid, signal.SIGKILL)
            self._log.close()
        return status

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def nodes(self) -> dict[str, int]:
        """The launch script's nodes now running: executable name -> pid."""
        return node_children(self.proc.pid)

    def ready_count(self, namespace: str, node: str) -> int:
        """How many times ``node`` said it is ready (once more after each restart)."""
        return self.output().count(f"[{namespace}.{node}]: ready")

    def kill_and_respawn(self, namespace: str, node: str) -> None:
        """Kill ``node`` (SIGKILL) and wait until the launch script has it ready again."""
        ready = self.ready_count(namespace, node)
        os.kill(self.nodes()[node], signal.SIGKILL)
        assert wait_for(lambda: self.ready_count(namespace, node) > ready, 60), self.output()


def cut_after_first_task(log: Path, to: Path) -> Path:
    """A copy at ``to`` of the campaign log ``log`` that ends after its first task record,
    as a run stopped there leaves it."""
    lines = log.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if json.loads(line)["event"] == "task")
    to.write_text("\n".join(lines[:first + 1]) + "\n")
    return to


def node_children(pid: int) -> dict[str, int]:
    """The locoman nodes among a process's children: executable name -> pid."""
    found = {}
    try:
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return found
    for child in children:
        try:
            argv = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for arg in argv[:2]:
            name = Path(arg.decode(errors="replace")).name
            if name in NODES:
                found[name] = int(child)
    return found


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by its parent) is not running.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except OSError:
        return False


def stop_process(process: subprocess.Popen, timeout: float = 15.0) -> None:
    """SIGTERM, then SIGKILL if it still runs ``timeout`` s later."""
    process.terminate()
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def wait_for(predicate, timeout: float, period: float = 0.2):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(period)


@contextlib.contextmanager
def launched_and_ready(log_path: Path, namespace: str, *ros_args: str):
    """scripts/launch.sh with ``ros_args`` and the namespace ``namespace``, once every node
    said it is ready (within 90 s); stopped on the way out."""
    launched = Launched(log_path, *ros_args, "-r", f"__ns:=/{namespace}")
    try:
        assert wait_for(lambda: all(launched.ready_count(namespace, n) for n in NODES), 90), \
            launched.output()
        yield launched
    finally:
        launched.stop()
