"""The MAR rebuilds itself in series and crosses the portal, through the nodes (issue 26):
`locoman campaign config/campaigns/mirror_in_series.yaml` on scripts/launch.sh's nodes,
started on the portal scene, where the two-arm MAR cannot pass the wall (its torso does
not fit the opening: its walk beyond the wall is planned and fails first). It parks arm_r, stands
on its torso, takes arm_r back by its base on ee_l, parks the torso, and walks in series
beyond the wall; each task planned, validated and executed on the simulated executor from
the world the one before left, the world following each assembly. Back through the
portal, the walker takes the torso again."""

from __future__ import annotations

import json
import subprocess

import pytest
import yaml
from ros_harness import ROOT, launched_and_ready

from locoman_planner.execution.campaign import COMPLETED
from locoman_planner.ros.campaign_command import DONE
from locoman_planner.ros.exit_codes import NO_PLAN

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")
CAMPAIGN = ROOT / "config" / "campaigns" / "mirror_in_series.yaml"
NAMESPACE = "in_series"
WALL_X = -2.8  # m: the portal's plane (config/scenes/mirror_portal.yaml)
pytestmark = pytest.mark.slow  # a launched set, five motions executed


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    with launched_and_ready(tmp_path_factory.mktemp("in_series") / "nodes.log", NAMESPACE,
                            "-p", "scene_file:=config/scenes/mirror_portal.yaml") as launched:
        yield launched


def locoman(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, "--namespace", f"/{NAMESPACE}", "--timeout", "30", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def test_the_two_arm_mar_does_not_walk_through_the_portal(nodes, tmp_path):
    goal = tmp_path / "walk.yaml"
    goal.write_text(yaml.safe_dump({"task": 1, "target_support": "backplane/pp7p0", "seed": 1,
                                    "max_planning_time": 10.0}))
    run = locoman("plan", "--goal-file", str(goal))
    assert run.returncode == NO_PLAN, run.stdout + run.stderr
    said = run.stdout + run.stderr
    assert "TIMED_OUT" in said or "NO_CONTACT_SEQUENCE" in said, said


def test_the_mar_rebuilds_itself_in_series_and_walks_through_the_portal(nodes, tmp_path):
    log, plans = tmp_path / "log.jsonl", tmp_path / "plans"
    run = locoman("campaign", str(CAMPAIGN), "--log", str(log), "--plans", str(plans))
    assert run.returncode == DONE, run.stdout + run.stderr
    assert "7 of 7 tasks completed" in run.stdout and "Traceback" not in run.stderr
    records = [r for r in map(json.loads, log.read_text().splitlines()) if r["event"] == "task"]
    assert all(r["outcome"] == COMPLETED and r["validated"] and r["executed"] for r in records)
    planned = [yaml.safe_load(p.read_text()) for p in sorted(plans.glob("*.yaml"))]
    # Each plan drives the assembly the world had when it was planned.
    assert [p["assembly"] for p in planned] == \
        ["", "torso_arm_l", "torso_arm_l", "torso_in_series", "in_series", "in_series",
         "in_series"]
    assert [len(p["trajectory"]["joint_names"]) for p in planned] == [15, 8, 8, 15, 14, 14, 14]
    worlds = [r["world"] for r in records]
    assert [w["assembly"] for w in worlds] == \
        ["torso_arm_l", "torso_arm_l", "torso_in_series", "in_series", "in_series",
         "in_series", "torso_in_series"]
    assert [sorted(m["module"] for m in w["parked_modules"]) for w in worlds] == \
        [["arm_r"], ["arm_r"], [], ["torso"], ["torso"], ["torso"], []]
    # The attach took arm_r by its base on ee_l; arm_r's ee_r stays on its support.
    latches = [(c["interface_a"], c["interface_b"], c["latch"]) for c in planned[2]["latch_commands"]]
    assert latches[-1] == ("ee_l", "arm_r_base", True)
    pairs = {(x["interface_a"], x["interface_b"]) for x in worlds[2]["latches"]}
    assert ("ee_r", "backplane/pp4p0") in pairs
    # The torso stays where the robot stood on it.
    [torso] = worlds[3]["parked_modules"]
    assert (torso["latched_to"]["interface_a"], torso["latched_to"]["interface_b"]) == \
        ("torso_ee", "backplane/pp2p1")
    # The walker ends beyond the wall, on one of its feet.
    end = worlds[4]["robot"]
    assert end["base_support"] == "backplane/pp7p0"
    assert end["grounded_end_effector"] in ("arm_l_base", "ee_r")
    scene = yaml.safe_load((ROOT / "config" / "scenes" / "mirror_portal.yaml").read_text())
    x = {s["id"]: s["pose"]["xyz"][0] for s in scene["supports"]}
    assert x["backplane/pp2p0"] < WALL_X < x["backplane/pp7p0"]
    # Back on the torso's side, it takes the torso again by arm_l's base, standing on ee_r
    # (arm_l's base was the foot it stood on: it stands on its other foot first). The
    # torso's torso_ee stays on its support.
    assert x["backplane/pp3m1"] < WALL_X
    latches = [(c["interface_a"], c["interface_b"], c["latch"]) for c in planned[6]["latch_commands"]]
    assert latches[0] == ("arm_l_base", "backplane/pp3m1", False)
    assert latches[-1] == ("arm_l_base", "torso_mount_l", True)
    assert worlds[6]["robot"]["grounded_end_effector"] == "ee_r"
    pairs = {(x["interface_a"], x["interface_b"]) for x in worlds[6]["latches"]}
    assert ("torso_ee", "backplane/pp2p1") in pairs
