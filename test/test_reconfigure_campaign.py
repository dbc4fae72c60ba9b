"""A robot that reconfigures itself, through the nodes (issue 26): `locoman campaign
config/campaigns/mirror_reconfigure.yaml` on scripts/launch.sh's nodes, started on the
gallery with arm_r parked. The one-arm MAR takes the arm back (attach), walks as the two-arm
MAR, and parks the arm again where the walk put its foot (detach), each task planned,
validated and executed on the simulated executor from the world the one before left. The
world state follows the assembly: at the end it is the one-arm MAR where the detach left
it, arm_r parked on its support with its joints where the plans left them. Then a resume
after the executor restarted sets a logged world of another assembly again. The tests share
one set of nodes and run in file order."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml
from ros_harness import ROOT, cut_after_first_task, launched_and_ready

from locoman_planner.execution.campaign import COMPLETED
from locoman_planner.ros.campaign_command import DONE

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")
CAMPAIGN = ROOT / "config" / "campaigns" / "mirror_reconfigure.yaml"
NAMESPACE = "reconfigure"
pytestmark = pytest.mark.slow  # a launched set, three motions executed


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    with launched_and_ready(tmp_path_factory.mktemp("reconfigure") / "nodes.log", NAMESPACE,
                            "-p", "scene_file:=config/scenes/mirror_gallery_arm_r_parked.yaml"
                            ) as launched:
        yield launched


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


def locoman(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, "--namespace", f"/{NAMESPACE}", "--timeout", "30", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def tasks_of(log) -> list[dict]:
    return [r for r in map(json.loads, log.read_text().splitlines()) if r["event"] == "task"]


def positions(state: dict) -> dict[str, float]:
    joints = state["joint_state"]
    return dict(zip(joints["name"], joints["position"]))


def pairs(world: dict) -> set[tuple[str, str, int]]:
    return {(x["interface_a"], x["interface_b"], x["rotation_index"]) for x in world["latches"]}


def test_attach_walk_and_detach_leave_the_world_in_the_assembly_they_made(nodes, runs):
    log, plans = runs / "log.jsonl", runs / "plans"
    run = locoman("campaign", str(CAMPAIGN), "--log", str(log), "--plans", str(plans))
    assert run.returncode == DONE, run.stdout + run.stderr
    assert "3 of 3 tasks completed" in run.stdout and "Traceback" not in run.stderr
    attach, walk, detach = tasks_of(log)
    assert all(r["outcome"] == COMPLETED and r["validated"] and r["executed"]
               for r in (attach, walk, detach))
    planned = [yaml.safe_load(p.read_text()) for p in sorted(plans.glob("*.yaml"))]
    # The attach: planned for the one-arm MAR (8 joints); after it the world is the whole
    # MAR (15 joints), arm_r's joints where it was parked, its ee_r still on its support.
    assert planned[0]["assembly"] == "torso_arm_l" and planned[0]["parked_modules"]
    assert len(planned[0]["trajectory"]["joint_names"]) == 8
    world = attach["world"]
    assert (world["assembly"], world["parked_modules"]) == ("", [])  # "": the URDF's own
    parked = planned[0]["parked_modules"][0]
    joints = positions(world["robot"])
    assert len(joints) == 15
    assert all(joints[n] == v for n, v in zip(parked["joint_state"]["name"],
                                              parked["joint_state"]["position"]))
    assert ("ee_r", "backplane/pp4p0", parked["latched_to"]["rotation_index"]) in pairs(world)
    # The walk: planned for the whole MAR from there; it unlatches ee_r first.
    assert planned[1]["assembly"] == "" and len(planned[1]["trajectory"]["joint_names"]) == 15
    assert planned[1]["start"]["joint_state"]["position"] == \
        attach["world"]["robot"]["joint_state"]["position"]
    foot = [c for c in planned[1]["latch_commands"] if c["interface_a"] == "ee_r"]
    assert (foot[0]["interface_b"], foot[0]["latch"]) == ("backplane/pp4p0", False)
    assert foot[-1]["latch"]
    # The detach: the arm stays where the walk put ee_r; ee_l walks onto backplane/pp10p0
    # and the torso's mount lets the arm go. The world is the one-arm MAR, arm_r parked.
    world = detach["world"]
    assert world["assembly"] == "torso_arm_l"
    [module] = world["parked_modules"]
    assert module["module"] == "arm_r"
    assert (module["latched_to"]["interface_a"], module["latched_to"]["interface_b"],
            module["latched_to"]["rotation_index"]) == \
        ("ee_r", foot[-1]["interface_b"], foot[-1]["rotation_index"])
    end = planned[2]["end"]
    assert (world["robot"]["grounded_end_effector"], world["robot"]["base_support"]) == \
        (end["grounded_end_effector"], end["base_support"]) == ("ee_l", "backplane/pp10p0")
    left = positions(end)
    now = positions(world["robot"])
    assert sorted(now) == sorted(n for n in left if not n.startswith("arm_r_"))
    assert max(abs(now[n] - left[n]) for n in now) <= 1e-9
    held = positions(module)
    assert sorted(held) == sorted(n for n in left if n.startswith("arm_r_"))
    assert np.allclose([held[n] for n in held], [left[n] for n in held], atol=1e-9)
    assert pairs(world) == {("ee_l", "backplane/pp10p0", end["base_rotation_index"]),
                            ("tile_01/mount", "backplane/pp0p0", 1)}
    # The executor's world now is the logged one.
    shown = locoman("world", "--output", str(runs / "world.yaml"))
    assert shown.returncode == 0, shown.stderr
    live = yaml.safe_load((runs / "world.yaml").read_text())
    assert live["assembly"] == "torso_arm_l" and positions(live["robot"]) == now
    assert live["parked_modules"][0]["latched_to"] == module["latched_to"]


def test_a_resume_restores_a_logged_world_of_another_assembly(nodes, runs, tmp_path):
    """The executor restarts with the scene file's world (the one-arm MAR, arm_r parked);
    the campaign resumes after the attach: the logged world, the whole MAR, is set again, and
    the walk and the detach end where they ended before."""
    log = cut_after_first_task(runs / "log.jsonl", tmp_path / "after_attach.jsonl")
    nodes.kill_and_respawn(NAMESPACE, "executor")
    run = locoman("campaign", str(CAMPAIGN), "--log", str(log), "--resume")
    assert run.returncode == DONE, run.stdout + run.stderr
    assert "the executor had started afresh" in run.stderr
    before, after = tasks_of(runs / "log.jsonl")[-1]["world"], tasks_of(log)[-1]["world"]
    assert after["revision"] == 3  # restored (1), then the walk (2) and the detach (3)
    assert (after["assembly"], after["parked_modules"], after["latches"]) == \
        (before["assembly"], before["parked_modules"], before["latches"])
    assert after["robot"]["joint_state"] == before["robot"]["joint_state"]
