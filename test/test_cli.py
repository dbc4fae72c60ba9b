"""The installed `locoman` command as an operator runs it: bad input, no server, a busy
server, a server that dies mid-goal, --result-timeout, Ctrl-C, --output, a closed pipe.
Each case ends with its documented exit code and one line, never a traceback or a hang."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from ros_harness import ROOT

from locoman_planner.ros.exit_codes import (
    BAD_INPUT,
    BROKEN_PIPE,
    INTERRUPTED,
    NO_PLAN,
    NO_SERVER,
    PLANNED,
    TERMINATED,
)

BIN = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner"
LOCOMAN = str(BIN / "locoman")
TASKS = ROOT / "config" / "tasks"
MIRROR = ROOT / "config" / "scenes" / "mirror_telescope.yaml"
LONG_TASK = str(TASKS / "L9.yaml")    # 11 s of planning or more: time to act meanwhile
SHORT_TASK = str(TASKS / "L6.yaml")   # well under a second of planning
NAMESPACE = "/cli_test"


def locoman(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def start_locoman(*args: str) -> subprocess.Popen:
    # SIGINT as a terminal gives it, even when the tests run in the background (which starts
    # them with SIGINT ignored, and Python then raises no KeyboardInterrupt).
    return subprocess.Popen([LOCOMAN, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for_feedback(proc: subprocess.Popen, timeout: float = 90.0) -> str:
    """Read the client's stderr until a feedback line shows that its goal is being planned."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if "elapsed" in line:
            return line
        if not line and proc.poll() is not None:
            break
    raise AssertionError(f"no feedback from the client within {timeout} s "
                         f"(exit {proc.poll()})")


def one_line_error(run, code: int) -> str:
    """The run ended with ``code``, one line on stderr, no traceback; that line."""
    assert run.returncode == code, (run.returncode, run.stdout, run.stderr)
    assert "Traceback" not in run.stderr + run.stdout, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    return lines[0]


class Node:
    """One contact_planner from install/, in its own process group, on the MIRROR scene."""

    def __init__(self, namespace: str, log: Path) -> None:
        self._log = open(log, "wb")
        self.proc = subprocess.Popen(
            [str(BIN / "contact_planner"), "--ros-args", "--params-file",
             str(ROOT / "config" / "contact_planner.yaml"), "-p", f"scene_file:={MIRROR}",
             "-r", f"__ns:={namespace}"],
            stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True, cwd=ROOT)

    def kill(self, sig: int = signal.SIGKILL) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self) -> None:
        self.kill(signal.SIGTERM)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.kill(signal.SIGKILL)
            self.proc.wait(10)
        self._log.close()


# Offline: nothing is sent, so no node is needed (a server is not even looked for).

BAD_GOALS = ["{task: one}", "{task: 1.5}", "{target_support: 5}", "{seed: -5}",
             "{seed: 4294967296}", "{validate: 3}", "{start: {base_rotation_index: 256}}",
             "{nope: 1}", "[1, 2]", "{task: 1", "{start: {joint_state: {position: [0, x]}}}"]


@pytest.mark.parametrize("goal", BAD_GOALS)
def test_a_goal_that_does_not_fit_its_type_is_bad_input(goal):
    line = one_line_error(locoman("plan", "--namespace", "/nobody", goal), BAD_INPUT)
    assert "no action server" not in line  # refused before looking for a server


@pytest.mark.parametrize("flags", [
    ["--seed", "-1"], ["--seed", "4294967296"], ["--seed", "1.5"], ["--max-time", "-1"],
    ["--max-time", "nan"], ["--max-time", "inf"], ["--alternatives", "-1"],
    ["--timeout", "0"], ["--result-timeout", "nan"], ["--task", "fly"],
])
def test_bad_flags_are_bad_input(flags):
    line = one_line_error(locoman("plan", "--namespace", "/nobody", *flags), BAD_INPUT)
    assert flags[0] in line


@pytest.mark.parametrize("ros_args", [["-r"], ["--bogus"], ["-p", "x"]])
def test_bad_ros_arguments_are_bad_input(ros_args):
    one_line_error(locoman("status", "--timeout", "1", "--ros-args", *ros_args), BAD_INPUT)


def test_bad_goal_files_are_named(tmp_path):
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("task: 1\ntarget_support: \"sérvicer/s3\"\n".encode("latin-1"))
    for path in (latin1, tmp_path / "missing.yaml", tmp_path):
        line = one_line_error(locoman("plan", "--goal-file", str(path)), BAD_INPUT)
        assert str(path) in line
    typed = tmp_path / "typed.yaml"
    typed.write_text("task: 3\nseed: -1\n")
    assert "seed" in one_line_error(locoman("plan", "--goal-file", str(typed)), BAD_INPUT)


def test_an_output_that_cannot_be_written_is_refused_before_planning(tmp_path):
    # Exit 2, not 3 (no server): the output is checked before a server is looked for.
    for output in (tmp_path / "no" / "such" / "dir" / "plan.yaml", tmp_path / "plan.txt",
                   tmp_path, Path("/proc/locoman_plan.yaml")):
        run = locoman("plan", "--namespace", "/nobody", "--goal-file", SHORT_TASK,
                      "--output", str(output))
        assert str(output) in one_line_error(run, BAD_INPUT)
    assert list(tmp_path.iterdir()) == []


def test_a_scene_read_by_a_closed_pipe_ends_quietly():
    proc = subprocess.Popen([LOCOMAN, "scene", str(MIRROR)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT)
    proc.stdout.close()  # the reader is gone before the first line is written
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == BROKEN_PIPE, stderr
    assert stderr == b""


def test_a_scene_posed_otherwise_prints_the_pose_it_draws(tmp_path):
    run = locoman("scene", str(MIRROR), "--base", "backplane/pp5m2", "--rotation", "2",
                  "--png", str(tmp_path / "posed.png"))
    assert run.returncode == PLANNED, run.stderr
    start = next(line for line in run.stdout.splitlines() if line.startswith("robot start:"))
    drawn = next(line for line in run.stdout.splitlines() if line.startswith("robot drawn:"))
    assert "backplane/pp5m2 (r = 2)" in drawn and "backplane/pp5m2" not in start


def test_a_bad_scene_file_is_one_line_naming_it(tmp_path):
    bad = tmp_path / "scene.yaml"
    bad.write_bytes(b"name: \xff\xfe\n")
    assert str(bad) in one_line_error(locoman("scene", str(bad)), BAD_INPUT)


def test_no_server_is_3_quickly():
    began = time.monotonic()
    line = one_line_error(locoman("plan", "--namespace", "/nobody", "--timeout", "2",
                                  "--goal-file", SHORT_TASK), NO_SERVER)
    assert "no action server /nobody/plan_task" in line
    status = locoman("status", "--namespace", "/nobody", "--timeout", "1")
    assert status.returncode == NO_SERVER and "NO ANSWER" in status.stdout
    # Two client start-ups (a few seconds each when the machine is loaded) and 2 + 4 s of
    # waiting, with a wide margin.
    assert time.monotonic() - began < 60


def test_help_documents_the_exit_codes():
    run = locoman("plan", "--help")
    assert run.returncode == 0
    for code in (PLANNED, NO_PLAN, BAD_INPUT, NO_SERVER, INTERRUPTED, BROKEN_PIPE):
        assert f"\n  {code} " in run.stdout


# The result wait itself, on a fake server and clock (no ROS traffic).

class FakeFuture:
    def __init__(self, value=None):
        self.value = value

    def done(self) -> bool:
        return self.value is not None

    def result(self):
        return self.value


class FakeServer:
    """An action client and goal handle whose server is on the graph until ``gone_at``,
    ends the goal at ``ends_at`` and answers the result requests made from ``answers_from``
    on (earlier ones are lost), on a clock that spin_once advances by 0.1 s."""

    def __init__(self, gone_at=1e9, ends_at=1e9, answers_from=0.0):
        self.now, self.gone_at, self.ends_at, self.answers_from = 0.0, gone_at, ends_at, \
            answers_from
        self.requests, self.canceled = [], False

    # the clock and spinning
    def monotonic(self) -> float:
        return self.now

    def spin_once(self, node, timeout_sec):
        self.now += 0.1
        for asked_at, future in self.requests:
            if self.now >= self.ends_at and asked_at >= self.answers_from:
                future.value = "the result"

    def spin_until_future_complete(self, node, future, timeout_sec):
        self.now += 0.1

    # the client and the goal handle
    def server_is_ready(self) -> bool:
        return self.now < self.gone_at

    @property
    def status(self) -> int:
        from action_msgs.msg import GoalStatus
        return GoalStatus.STATUS_SUCCEEDED if self.now >= self.ends_at else \
            GoalStatus.STATUS_EXECUTING

    def get_result_async(self):
        future = FakeFuture()
        self.requests.append((self.now, future))
        return future

    def cancel_goal_async(self):
        self.canceled = True
        return FakeFuture("canceling")


def wait_on(monkeypatch, server, timeout=100.0):  # fake seconds: a broken wait fails
    from types import SimpleNamespace

    from locoman_planner.ros import calls

    monkeypatch.setattr(calls, "time", SimpleNamespace(monotonic=server.monotonic))
    monkeypatch.setattr(calls, "rclpy", SimpleNamespace(
        spin_once=server.spin_once, spin_until_future_complete=server.spin_until_future_complete))
    return calls.wait_for_result(None, server, server, "/x/plan_task", timeout)


def test_the_result_wait_ends_when_the_server_is_gone(monkeypatch):
    from locoman_common.errors import ErrorCode
    from locoman_planner.ros.calls import GONE_AFTER

    server = FakeServer(gone_at=30.0)
    outcome = wait_on(monkeypatch, server)
    assert outcome.code == ErrorCode.NOT_AVAILABLE and "went away" in outcome.message
    assert 30.0 + GONE_AFTER - 0.2 <= server.now < 30.0 + GONE_AFTER + 1.0  # seen at 29.9 s


def test_the_result_wait_cancels_at_its_timeout(monkeypatch):
    from locoman_common.errors import ErrorCode

    server = FakeServer()
    outcome = wait_on(monkeypatch, server, timeout=12.0)
    assert outcome.code == ErrorCode.TIMED_OUT and server.canceled
    assert 12.0 <= server.now < 13.0


def test_a_lost_result_request_is_made_again(monkeypatch):
    from locoman_planner.ros.calls import RESULT_RESEND

    # The first request (at 0 s) is lost; the goal ends at 20 s.
    server = FakeServer(ends_at=20.0, answers_from=0.05)
    outcome = wait_on(monkeypatch, server)
    assert outcome.ok and outcome.value == "the result"
    assert len(server.requests) == 2 and 20.0 + RESULT_RESEND <= server.now < 20.0 + \
        RESULT_RESEND + 1.0
    # A result that comes is not asked for twice.
    server = FakeServer(ends_at=20.0)
    assert wait_on(monkeypatch, server).ok and len(server.requests) == 1


# With a node: one contact_planner for the module, one more for the test that kills it.

@pytest.fixture(scope="module")
def node(tmp_path_factory):
    started = Node(NAMESPACE, tmp_path_factory.mktemp("cli") / "contact_planner.log")
    yield started
    started.stop()


def plan_when_free(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """`locoman plan` that sends again while the module's node is busy with an earlier
    test's canceled goal."""
    deadline = time.monotonic() + 60
    while True:
        run = locoman("plan", "--namespace", NAMESPACE, "--timeout", "60", *args,
                      timeout=timeout)
        if run.returncode != NO_SERVER or "busy" not in run.stderr or \
                time.monotonic() > deadline:
            return run
        time.sleep(1)


@pytest.mark.ros
def test_a_plan_is_found_and_written(node, tmp_path):
    for output in (tmp_path / "plan.yaml", tmp_path / "plan.json"):
        run = plan_when_free("--goal-file", SHORT_TASK, "--output", str(output))
        assert run.returncode == PLANNED, run.stderr
        assert run.stdout.startswith("SUCCESS") and f"wrote {output}" in run.stdout
        points = yaml.safe_load(output.read_text())["trajectory"]["points"]
        assert f"trajectory: {len(points)} points" in run.stdout


@pytest.mark.ros
def test_no_plan_is_1_with_the_code(node):
    run = plan_when_free("{task: 1, target_support: nowhere/s9, seed: 1}")
    assert run.returncode == NO_PLAN, run.stderr
    assert run.stdout.startswith("UNKNOWN_SUPPORT: ")


@pytest.mark.slow
@pytest.mark.ros
def test_busy_is_3_and_a_plan_that_cannot_be_written_is_saved_elsewhere(node, tmp_path):
    folder = tmp_path / "gone"
    folder.mkdir()
    # A budget far above its 11 s, so that a loaded machine does not turn it into TIMED_OUT.
    first = start_locoman("plan", "--namespace", NAMESPACE, "--timeout", "60", "--goal-file",
                          LONG_TASK, "--max-time", "200", "--output", str(folder / "plan.yaml"))
    try:
        wait_for_feedback(first)
        line = one_line_error(locoman("plan", "--namespace", NAMESPACE, "--timeout", "30",
                                      "--goal-file", SHORT_TASK), NO_SERVER)
        assert "busy" in line
        folder.rmdir()  # the output's directory goes away while the first goal plans
        stdout, stderr = first.communicate(timeout=240)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == NO_PLAN, (stdout, stderr)
    assert stdout.startswith("SUCCESS") and "Traceback" not in stderr
    message = stderr.strip().splitlines()[-1]
    assert f"cannot write {folder / 'plan.yaml'}" in message
    saved = Path(message.split("the plan is saved in ")[1])
    try:
        assert yaml.safe_load(saved.read_text())["trajectory"]["points"]
    finally:
        saved.unlink()


@pytest.mark.ros
def test_the_result_timeout_cancels_the_goal(node):
    began = time.monotonic()
    run = plan_when_free("--goal-file", LONG_TASK, "--result-timeout", "3")
    assert run.returncode == NO_PLAN, run.stderr
    assert run.stdout.startswith("TIMED_OUT") and "canceled" in run.stdout
    assert "Traceback" not in run.stderr
    assert time.monotonic() - began < 60


@pytest.mark.ros
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, INTERRUPTED),
                                       (signal.SIGTERM, TERMINATED)])
def test_ctrl_c_or_sigterm_cancels_the_goal(node, sig, code):
    client = start_locoman("plan", "--namespace", NAMESPACE, "--timeout", "60",
                           "--goal-file", LONG_TASK)
    try:
        wait_for_feedback(client)
        client.send_signal(sig)
        stdout, stderr = client.communicate(timeout=60)
    finally:
        if client.poll() is None:
            client.kill()
    assert client.returncode == code, (stdout, stderr)
    assert "canceling the goal" in stderr and "Traceback" not in stderr
    # The node is free again soon: the cancel reached it.
    run = plan_when_free("{task: 1, target_support: nowhere/s9}")
    assert run.returncode == NO_PLAN, run.stderr


@pytest.mark.slow
@pytest.mark.ros
def test_a_server_killed_mid_goal_ends_the_wait(tmp_path):
    doomed = Node("/cli_doomed", tmp_path / "doomed.log")
    client = None
    try:
        client = start_locoman("plan", "--namespace", "/cli_doomed", "--timeout", "60",
                               "--goal-file", LONG_TASK)
        wait_for_feedback(client)
        doomed.kill(signal.SIGKILL)
        killed = time.monotonic()
        # DDS sees a killed process only when its lease (20 s) runs out; then 5 s more.
        stdout, stderr = client.communicate(timeout=120)
        waited = time.monotonic() - killed
    finally:
        if client is not None and client.poll() is None:
            client.kill()
        doomed.stop()
    assert client.returncode == NO_SERVER, (stdout, stderr)
    assert "went away while planning" in stderr.strip().splitlines()[-1]
    assert "Traceback" not in stderr
    assert waited < 100
