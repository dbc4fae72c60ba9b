"""Issue 14's task kinds through the nodes, as an operator runs them: `locoman plan` sends
DUAL_ARM_MANIPULATION (config/tasks/DA1.yaml) and PICK_RELOCATE_PLACE goals to the action
with validate, the validator node passes both plans, and `locoman report` writes the
dual-arm plan's report, validated by the node, with both tiles moved. The nodes of
scripts/launch.sh run on the telescope under assembly."""

from __future__ import annotations

import subprocess

import pytest
import yaml
from ros_harness import ROOT, launched_and_ready

from locoman_planner.ros.exit_codes import PLANNED

LOCOMAN = str(ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "locoman")
SCENE = ROOT / "config" / "scenes" / "mirror_telescope_assembly.yaml"
NAMESPACE = "beyond"
# Far above what DA1 takes to plan and validate (25 s on a loaded 2-core machine, over the
# node's default 30 s once the check is added), so that load does not turn it into TIMED_OUT.
BUDGET = ("--max-time", "200")
pytestmark = [pytest.mark.ros, pytest.mark.slow]  # DA1 plans in 25 s or more


@pytest.fixture(scope="module")
def nodes(tmp_path_factory):
    with launched_and_ready(tmp_path_factory.mktemp("beyond") / "nodes.log", NAMESPACE,
                            "-p", f"scene_file:={SCENE}") as launched:
        yield launched


def locoman(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([LOCOMAN, *args, "--namespace", f"/{NAMESPACE}", "--timeout", "60"],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def dual_plan(nodes, tmp_path_factory):
    output = tmp_path_factory.mktemp("dual") / "DA1_plan.yaml"
    run = locoman("plan", "--goal-file", str(ROOT / "config" / "tasks" / "DA1.yaml"),
                  "--validate", "--output", str(output), *BUDGET)
    return run, output


def test_a_dual_arm_goal_is_planned_and_validated_through_the_action(dual_plan):
    run, output = dual_plan
    assert run.returncode == PLANNED, run.stdout + run.stderr
    assert run.stdout.startswith("SUCCESS") and "validation: " in run.stdout
    plan = yaml.safe_load(output.read_text())
    moving = {tuple(s["moving_end_effectors"]) for s in plan["steps"]}
    assert ("ee_l", "ee_r") in moving or ("ee_r", "ee_l") in moving
    assert "ee_l+ee_r" in run.stdout or "ee_r+ee_l" in run.stdout
    assert plan["start"]["grounded_end_effector"] == "torso_ee"
    latched = {(c["interface_a"], c["interface_b"]) for c in plan["latch_commands"] if c["latch"]}
    assert {("tile_17/mount", "backplane/pp4m2"), ("tile_19/mount", "backplane/pp2p2")} <= latched


def test_the_dual_arm_plan_has_a_report_validated_by_the_node(dual_plan, tmp_path):
    run, output = dual_plan
    assert run.returncode == PLANNED
    html = tmp_path / "DA1_report.html"
    report = locoman("report", str(output), "--html", str(html), "--validate")
    assert report.returncode == 0, report.stdout + report.stderr
    assert "validation (node): valid" in report.stdout
    text = html.read_text()
    assert "dual-arm manipulation" in text
    assert "ee_l+ee_r" in text or "ee_r+ee_l" in text


def test_a_pick_relocate_place_goal_is_planned_and_validated_through_the_action(nodes):
    """From the scene's start, a base reaches both tile_18 and its slot: the plan picks
    and places without walking (carrying walks are tested without DDS, test_pick_relocate_place)."""
    run = locoman("plan", "{task: 4, object_id: tile_18, place_support: backplane/pp4p0, "
                  "place_rotation_index: 1, seed: 1}", "--validate", *BUDGET)
    assert run.returncode == PLANNED, run.stdout + run.stderr
    assert "validation: " in run.stdout and "latch   tile_18/mount <-> backplane/pp4p0" in run.stdout
