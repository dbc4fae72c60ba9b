#!/usr/bin/env python3
"""Benchmark of the contact-planning layer on the paper's WM tasks D1..D5.

Plans each task file of config/tasks/ with the core's TaskPlanner (what the contact_planner
node runs), several seeds, and prints the median planning time beside the paper's
(CoppeliaSim, ../shared/design/robots-and-scenes.md) and the ratio, with the plan's shape.

Usage:  source scripts/env.sh && python bench/tasks.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_planner.model.state import build_contact_state  # noqa: E402

# The paper's planning times, s (D3: manipulation check + candidates + locomotion).
PAPER = {"D1": 229.1, "D2": 187.8, "D3": 63.4 + 6605.0 + 38.1, "D4": 2019.4, "D5": 1495.6}
TARGET = {"D1": 2.0, "D2": 2.0, "D3": 10.0, "D4": 3.0, "D5": 2.0}


def goal_of(scene, path: Path, seed: int) -> TaskGoal:
    data = yaml.safe_load(path.read_text())
    start = data.pop("start", {})
    state = build_contact_state(scene, start.get("grounded_end_effector", ""),
                                start.get("base_support", ""),
                                start.get("base_rotation_index", 0), [], [])
    if not state.ok:
        raise SystemExit(f"{path}: {state.message}")
    data["seed"] = seed
    return TaskGoal(start=state.value, **data)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    scene = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
    print(f"{'task':5} {'locoman [s]':>12} {'paper [s]':>10} {'speed-up':>10} {'target [s]':>11} "
          f"{'steps':>6} {'latches':>8} {'cost':>7} {'torque':>7} {'nodes':>6} {'cands':>6}  solved")
    for name in PAPER:
        times, last, solved = [], None, 0
        for seed in range(1, args.seeds + 1):
            planner = TaskPlanner(scene, TaskOptions())  # a fresh planner: no warm caches
            goal = goal_of(scene, ROOT / "config" / "tasks" / f"{name}.yaml", seed)
            began = time.perf_counter()
            outcome = planner.plan(goal, Progress(60.0))
            times.append(time.perf_counter() - began)
            if outcome.ok:
                solved += 1
                last = outcome.value
        t = statistics.median(times)
        shape = (f"{last.plan.walking_steps():6} {len(last.plan.latches):8} {last.plan.cost:7.3f} "
                 f"{last.plan.max_torque_ratio:7.3f} {last.graph_nodes:6} {last.candidates:6}"
                 if last else f"{'-':>6} {'-':>8} {'-':>7} {'-':>7} {'-':>6} {'-':>6}")
        print(f"{name:5} {t:12.2f} {PAPER[name]:10.1f} {PAPER[name] / t:9.0f}x {TARGET[name]:11.1f} "
              f"{shape}  {solved}/{args.seeds}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
