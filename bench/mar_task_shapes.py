#!/usr/bin/env python3
"""The paper's fifteen MAR tasks (L6..L10, M6..M10, LM6..LM10) planned with the core's
TaskPlanner and checked for the shape of their family's plans, as test/test_mar_tasks.py
checks the few the suite plans (the tasks and the checks are test/mar_plans.py's).

Prints one row a task: the check's verdict (ok, or the planner's failure or the first
assertion that failed), the planning time, walking steps, latch commands, graph nodes,
candidates and plans returned; exits 1 if any task is not ok.

Usage:  source scripts/env.sh && python bench/mar_task_shapes.py [--only L8 LM9 ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from mar_plans import CHECKS, SCENE, plan_task  # noqa: E402

from locoman_planner.model.scene import load_scene  # noqa: E402


def row(scene, name: str) -> tuple[bool, str]:
    """Whether task ``name`` plans with its family's shape, and its table row."""
    began = time.perf_counter()
    try:
        goal, result = plan_task(scene, name)
    except AssertionError as failure:
        return False, f"{name:<5} {'-':>7}  planning failed: {failure}"
    seconds = time.perf_counter() - began
    plan = result.plan
    figures = (f"{name:<5} {seconds:7.1f} {plan.walking_steps():5d} {len(plan.latches):7d} "
               f"{result.graph_nodes:5d} {result.candidates:5d} {1 + len(result.alternatives):5d}")
    try:
        CHECKS[name](scene, name, goal, result)
    except AssertionError as failure:
        return False, f"{figures}  FAILED: {str(failure).splitlines()[0] or 'assert'}"
    return True, f"{figures}  ok"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=list(CHECKS), metavar="TASK",
                        help="these tasks only (default: all fifteen)")
    args = parser.parse_args()
    scene = load_scene(SCENE)
    print(f"{'task':<5} {'plan s':>7} {'steps':>5} {'latches':>7} {'nodes':>5} {'cand.':>5} "
          f"{'plans':>5}  shape")
    failed = 0
    for name in args.only or CHECKS:
        ok, line = row(scene, name)
        failed += not ok
        print(line, flush=True)
    print(f"{len(args.only or CHECKS) - failed} ok, {failed} not")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
