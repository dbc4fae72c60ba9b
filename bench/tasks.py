#!/usr/bin/env python3
"""Benchmark of the contact-planning layer on the paper's tasks: the WM's D1..D5 and the
MAR's L6..L10, M6..M10 and LM6..LM10; and on issue 14's, beyond the paper: PRP1
(pick-relocate-place) and DA1 (dual-arm manipulation); and issue 26's: A1..A6, the tasks
of the MAR's other assemblies (the in-series walker, the one-arm MAR), and R1 and R2, a
detach and an attach.

Plans each task file of config/tasks/ with the core's TaskPlanner (what the contact_planner
node runs), several seeds, and prints the median planning time beside the paper's
(CoppeliaSim, ../shared/design/robots-and-scenes.md) and the ratio, with the plan's shape.
The paper has no figure for PRP1, DA1, the A and R tasks: "beyond the paper" stands in its
place, and no ratio. A task that fails is printed with the planner's code and message, as it is.

Usage:  source scripts/env.sh && python bench/tasks.py [--seeds 3] [--only L6 M7 PRP1 ...]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

from locoman_common.state import build_contact_state  # noqa: E402
from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402

SCENES = ROOT / "config" / "scenes"
WM_SCENE, MAR_SCENE = SCENES / "mosar_demonstrator.yaml", SCENES / "mirror_telescope.yaml"
# The paper's planning times, s. D3: manipulation check + candidates + locomotion; LM: the
# time to find the candidate manipulation plans + the time to find the locomotion plan.
PAPER = {"D1": 229.1, "D2": 187.8, "D3": 63.4 + 6605.0 + 38.1, "D4": 2019.4, "D5": 1495.6,
         "L6": 30.2, "L7": 412.1, "L8": 581.1, "L9": 837.8, "L10": 1968.0,
         "M6": 146.5, "M7": 161.9, "M8": 186.0, "M9": 204.3, "M10": 197.6,
         "LM6": 3355.6 + 55.5, "LM7": 1959.8 + 266.9, "LM8": 2184.1 + 206.9,
         "LM9": 2245.9 + 480.6, "LM10": 3070.6 + 5101.4}
# Targets on this 2-core machine, s (issue 23's).
TARGET = {"D1": 0.5, "D2": 0.5, "D3": 1.0, "D4": 1.0, "D5": 0.5,
          **{f"L{k}": 2.5 for k in range(6, 11)}, **{f"M{k}": 1.0 for k in range(6, 11)},
          **{f"LM{k}": 5.0 for k in range(6, 11)}, "PRP1": 5.0, "DA1": 5.0}
# The paper's shape: locomotion graph nodes (D4, D5, L, LM) and candidate plans (M).
PAPER_SHAPE = {"D4": "17 nodes", "D5": "11 nodes", "L6": "2 nodes", "L7": "26 nodes",
               "L8": "47 nodes", "L9": "71 nodes", "L10": "112 nodes", "M6": "3 plans",
               "M7": "3 plans", "M8": "4 plans", "M9": "4 plans", "M10": "4 plans",
               "LM6": "2 nodes", "LM7": "22 nodes", "LM8": "19 nodes", "LM9": "23 nodes",
               "LM10": "98 nodes"}
# Issue 14's tasks: no paper figure (their targets are issue 23's).
BEYOND = ("PRP1", "DA1", "A1", "A2", "A3", "A4", "A5", "A6", "R1", "R2")
TASKS = ROOT / "config" / "tasks"
SCENE_LINE = "# scene: "


def scene_file(name: str) -> Path:
    """The scene a task file is planned in: the one its first line names ("# scene:
    config/scenes/<file>.yaml", relative to the repository), else the WM's for D*, the
    MAR's telescope otherwise (the paper's task files that name none)."""
    first = (TASKS / f"{name}.yaml").read_text().splitlines()[:1]
    if first and first[0].startswith(SCENE_LINE):
        # The line goes on with a description in parentheses after the path.
        return ROOT / first[0][len(SCENE_LINE):].split()[0]
    return WM_SCENE if name.startswith("D") else MAR_SCENE


def goal_of(scene, path: Path, seed: int | None = None) -> TaskGoal:
    """The TaskGoal of a task file (the PlanTask goal's YAML), ``seed`` replacing its own."""
    data = yaml.safe_load(path.read_text())
    start = data.pop("start", {})
    joints = start.get("joint_state", {})
    state = build_contact_state(scene, start.get("grounded_end_effector", ""),
                                start.get("base_support", ""),
                                start.get("base_rotation_index", 0), joints.get("name", []),
                                joints.get("position", []))
    if not state.ok:
        raise SystemExit(f"{path}: {state.message}")
    data.pop("validate", None)
    if seed is not None:
        data["seed"] = seed
    return TaskGoal(start=state.value, **data)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--only", nargs="*",
                        help="task names (default: the paper's 20, then PRP1, DA1, A1..A6, R1, R2)")
    args = parser.parse_args()
    names = args.only or [*PAPER, *BEYOND]
    unknown = [n for n in names if not (TASKS / f"{n}.yaml").is_file()]
    if unknown:
        raise SystemExit(f"no task file config/tasks/<name>.yaml for {', '.join(unknown)}")
    scenes = {}
    print(f"{'task':5} {'locoman [s]':>12} {'paper [s]':>10} {'speed-up':>10} {'target [s]':>11} "
          f"{'steps':>6} {'latches':>8} {'cost':>7} {'torque':>7} {'nodes':>6} {'expand':>6} "
          f"{'cands':>6} {'plans':>6} {'paper':>10}  solved  met")
    failures, met = [], 0
    for name in names:
        path = scene_file(name)
        if path not in scenes:
            scenes[path] = load_scene(path)
        scene = scenes[path]
        times, last, solved, expanded = [], None, 0, 0
        for seed in range(1, args.seeds + 1):
            planner = TaskPlanner(scene, TaskOptions())  # a fresh planner: no warm caches
            goal = goal_of(scene, TASKS / f"{name}.yaml", seed)
            progress = Progress(goal.max_planning_time or planner.options.max_planning_time)
            began = time.perf_counter()
            outcome = planner.plan(goal, progress)
            times.append(time.perf_counter() - began)
            if outcome.ok:
                solved += 1
                last, expanded = outcome.value, progress.nodes_expanded
            else:
                failures.append(f"{name} seed {seed}: {outcome.code.name} after {times[-1]:.1f} s "
                                f"in {progress.stage}: {outcome.message}")
        t = statistics.median(times)
        shape = (f"{last.plan.walking_steps():6} {len(last.plan.latches):8} {last.plan.cost:7.3f} "
                 f"{last.plan.max_torque_ratio:7.3f} {last.graph_nodes:6} {expanded:6} "
                 f"{last.candidates:6} {1 + len(last.alternatives):6}"
                 if last else " ".join(f"{'-':>{w}}" for w in (6, 8, 7, 7, 6, 6, 6, 6)))
        if name in PAPER:
            ratio = f"{PAPER[name] / t:9.0f}x" if solved else f"{'-':>10}"  # no plan: no speed-up
            paper = f"{PAPER[name]:10.1f} {ratio}"
        else:
            paper = f"{'beyond the paper':>21}"  # no figure, so no ratio (both columns)
        target = f"{TARGET[name]:11.1f}" if name in TARGET else f"{'-':>11}"
        within = name in TARGET and solved == args.seeds and t <= TARGET[name]
        met += within
        print(f"{name:5} {t:12.2f} {paper} {target} {shape} "
              f"{PAPER_SHAPE.get(name, ''):>10}  {solved}/{args.seeds}  "
              f"{'yes' if within else 'no':>4}", flush=True)
    print(f"within the target: {met} of {sum(n in TARGET for n in names)} tasks "
          "(median time, every seed solved)")
    for failure in failures:
        print("failed:", failure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
