"""The scripts in examples/ run as the README shows them and say that a plan was found: the
core one in a process of its own, the nodes one against nodes started by scripts/launch.sh
(this session's isolated ROS domain, localhost discovery, a namespace of its own; always
stopped)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from ros_harness import ROOT, launched_and_ready

EXAMPLES = ROOT / "examples"
NAMESPACE = "examples_test"
MAX_LINES = 40  # issue 22: each example is short enough to read at a glance


def run_example(name: str, *args: str, timeout: float = 180.0) -> subprocess.CompletedProcess:
    # The test session's environment: its ROS_DOMAIN_ID and localhost discovery (conftest.py).
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout)


@pytest.mark.parametrize("name", ["plan_core.py", "plan_nodes.py", "client_d3.py"])
def test_each_example_is_at_most_40_lines(name):
    assert len((EXAMPLES / name).read_text().splitlines()) <= MAX_LINES


@pytest.mark.slow
def test_the_core_example_plans_d1():
    run = run_example("plan_core.py")
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("plan found: mosar_wm in mosar_demonstrator"), run.stdout
    assert "4 latch commands" in run.stdout and "Traceback" not in run.stderr


@pytest.mark.ros
@pytest.mark.slow
def test_the_nodes_examples_plan_d1_and_plan_validate_and_execute_d3(tmp_path):
    with launched_and_ready(tmp_path / "nodes.log", NAMESPACE):
        run = run_example("plan_nodes.py", f"/{NAMESPACE}")
        client = run_example("client_d3.py", f"/{NAMESPACE}")
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("plan found: mosar_wm in mosar_demonstrator"), run.stdout
    assert "4 latch commands" in run.stdout and "Traceback" not in run.stderr
    # The client example: D3's plan (one step, then the manipulation), valid, executed.
    assert client.returncode == 0, client.stdout + client.stderr
    lines = client.stdout.splitlines()
    assert lines[0].startswith("planned: ") and "6 latch commands" in lines[0], lines
    assert lines[1].startswith("validated: valid"), lines
    assert lines[2] == "executed: completed True; the robot stands ee_b on servicer/s3", lines
