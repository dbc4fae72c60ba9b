"""`locoman campaign` against the nodes of scripts/launch.sh: the demo's two chained tasks
interrupted by Ctrl-C after the first one's motion, then resumed to the end from the log
(the second planned from exactly where the first left the robot);
a resume refused when the world moved since, and one after the executor restarted that
sets the logged world again; a campaign for another scene, and a task that
fails, end with their exit codes and a logged sentence. The tests share one set of nodes
and run in file order (the world state moves on from one to the next)."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest
import yaml
from ros_harness import ROOT, cut_after_first_task, launched_and_ready

from locoman_planner.execution.campaign import COMPLETED, FAILED
from locoman_planner.ros.campaign_command import BAD_INPUT, DONE, INTERRUPTED, TASK_FAILED

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")
CAMPAIGNS = ROOT / "config" / "campaigns"
NAMESPACE = "campaign"
pytestmark = pytest.mark.slow  # a launched set, motions executed in real time


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    with launched_and_ready(tmp_path_factory.mktemp("campaign") / "nodes.log",
                            NAMESPACE) as launched:
        yield launched


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Where the demo campaign's log is kept, for the tests after the one that writes it."""
    return tmp_path_factory.mktemp("runs")


def campaign(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, "--namespace", f"/{NAMESPACE}", "--timeout", "30",
                           "campaign", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def records(log) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines()]


def tasks_of(log) -> list[dict]:
    return [r for r in records(log) if r["event"] == "task"]


def test_a_campaign_for_another_scene_is_refused_before_anything_moves(nodes, tmp_path):
    run = campaign(str(CAMPAIGNS / "mirror_tiles.yaml"), "--log", str(tmp_path / "log.jsonl"))
    assert run.returncode == BAD_INPUT, run.stderr
    assert "plan in scene 'mosar_demonstrator'" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "log.jsonl").exists()


def test_a_task_that_fails_ends_the_campaign_with_its_sentence_logged(nodes, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "tasks": [
        {"name": "move a ghost", "goal": {"task": 2, "object_id": "module_99",
                                          "place_support": "client/c2"}},
        {"name": "never run", "goal": {"task": 1, "target_support": "servicer/s3"}}]}))
    log = tmp_path / "bad.jsonl"
    run = campaign(str(path), "--log", str(log))
    assert run.returncode == TASK_FAILED, run.stderr
    [record] = tasks_of(log)
    assert record["outcome"] == FAILED and "module_99" in record["message"]
    assert "UNKNOWN_OBJECT" in run.stderr and "not run" in run.stdout


def test_an_interrupted_campaign_resumes_from_its_log_and_completes(nodes, runs):
    log, plans = runs / "demo.jsonl", runs / "plans"
    args = [str(CAMPAIGNS / "mosar_walk_and_place.yaml"), "--log", str(log), "--plans", str(plans)]
    proc = subprocess.Popen([LOCOMAN, "--namespace", f"/{NAMESPACE}", "--timeout", "30",
                             "campaign", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    try:
        seen = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            seen.append(line)
            if line.startswith("task 1/2 walk to servicer/s3: executing"):
                break
            assert line or proc.poll() is None, "".join(seen)
        proc.send_signal(signal.SIGINT)  # once: stop after the current motion
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = "".join(seen) + err
    assert proc.returncode == INTERRUPTED, err
    assert "stopping after the current motion" in err and "--resume" in err
    assert "Traceback" not in err
    logged = tasks_of(log)
    assert logged[0]["index"] == 0 and logged[0]["outcome"] == COMPLETED, logged
    assert all(r["outcome"] != COMPLETED for r in logged[1:])  # the place was not done
    after_walk = logged[0]["world"]["robot"]
    assert (after_walk["grounded_end_effector"], after_walk["base_support"]) == \
        ("ee_b", "servicer/s3")
    # The same log without --resume would mix two runs: refused.
    again = campaign(*args)
    assert again.returncode == BAD_INPUT and "--resume" in again.stderr
    resumed = campaign(*args, "--resume")
    assert resumed.returncode == DONE, resumed.stderr
    assert "2 of 2 tasks completed" in resumed.stdout
    starts = [r for r in records(log) if r["event"] == "start"]
    assert [s["from_task"] for s in starts] == [0, 1]
    final = tasks_of(log)[-1]
    assert final["index"] == 1 and final["outcome"] == COMPLETED and final["validated"]
    latches = {(latch["interface_a"], latch["interface_b"]) for latch in final["world"]["latches"]}
    assert ("module_2/bottom", "client/c2") in latches
    # The second task was planned from where the first left the robot.
    second = yaml.safe_load(sorted(plans.glob("02_*.yaml"))[0].read_text())
    assert (second["start"]["grounded_end_effector"], second["start"]["base_support"]) == \
        ("ee_b", "servicer/s3")
    assert second["start"]["joint_state"]["position"] == after_walk["joint_state"]["position"]


def test_a_resume_is_refused_when_the_world_moved_since_the_log(nodes, runs, tmp_path):
    """A log that stops after the walk, while the world has the module placed since."""
    log = cut_after_first_task(runs / "demo.jsonl", tmp_path / "old.jsonl")
    run = campaign(str(CAMPAIGNS / "mosar_walk_and_place.yaml"), "--log", str(log), "--resume")
    assert run.returncode == BAD_INPUT, run.stderr
    assert "the world is not where the log's last motion left it" in run.stderr
    assert len(tasks_of(log)) == 1  # nothing was run or logged


def test_a_resume_after_the_executor_restarted_restores_the_logged_world(nodes, runs, tmp_path):
    """The executor dies and is started again (scripts/launch.sh respawns it) with the scene
    file's world; the campaign resumes after the walk: the world the log's last motion left
    is set again, and the place is planned and executed from there."""
    log = cut_after_first_task(runs / "demo.jsonl", tmp_path / "after_walk.jsonl")
    nodes.kill_and_respawn(NAMESPACE, "executor")
    run = campaign(str(CAMPAIGNS / "mosar_walk_and_place.yaml"), "--log", str(log), "--resume")
    assert run.returncode == DONE, run.stderr
    assert "the executor had started afresh" in run.stderr
    assert "2 of 2 tasks completed" in run.stdout
    placed = tasks_of(log)[-1]
    assert placed["index"] == 1 and placed["outcome"] == COMPLETED
    assert placed["world"]["revision"] == 2  # restored (1), then the place executed (2)
