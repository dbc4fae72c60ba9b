#!/usr/bin/env python3
"""Benchmark of the validation layer on the paper's WM tasks D1..D5.

Plans each task file of config/tasks/ once, then times the validator's strict simulation of
the plan (its own free-floating plant held by rigid constraints at the latched SIs, 1 kHz,
every check), several runs, and prints the median beside the paper's validation time and
the ratio. Not like for like: the paper's figure is a CoppeliaSim run of the plan, ours is
a forward-dynamics replay without rendering or contact simulation; the paper gives none for
D4 and D5.

A second table plans each task as a goal with ``validate`` does (the planner retries slower
timing, paths planned again, then the next candidate until the validator passes a plan) and
prints what was tried and the margins of the plan returned: torque and SI load as ratios of
their limits, the arm's clearance to the structure and objects in metres.

Usage:  source scripts/env.sh && python bench/validation.py [--runs 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import ROOT, goal_of  # noqa: E402

from locoman_common.errors import Outcome  # noqa: E402
from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.contact.validated import Verdict, plan_validated  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, Validator  # noqa: E402

PAPER = {"D1": 107.9, "D2": 91.4, "D3": 85.6, "D4": None, "D5": None}


def as_input(scene, plan) -> PlanInput:
    t = plan.trajectory
    return PlanInput(list(scene.robot.joint_names), t.t, t.q, t.v, t.a,
                     [LatchCommand(e.time, e.interface_a, e.interface_b, e.rotation_index,
                                   e.latch) for e in plan.latches],
                     plan.start, scene.robot.name, scene.name)


def validated(scene, planner, validator) -> None:
    """Each task as a goal with validate: what was tried, and the returned plan's margins."""
    print(f"\n{'task':5} {'result':18} {'tries':>5} {'torque':>7} {'SI load':>8} "
          f"{'clearance':>10}  returned")
    reports = {}

    def check(plan):
        report = validator.validate(as_input(scene, plan)).value
        reports[id(plan)] = report
        first = report.violations[0].message if report.violations else ""
        return Outcome.success(Verdict(report.valid, report.violations,
                                       "valid" if report.valid else first))

    for name in PAPER:
        goal = goal_of(scene, ROOT / "config" / "tasks" / f"{name}.yaml", 1)
        outcome = plan_validated(planner, goal, Progress(120.0), check)
        tried = len(outcome.value.attempts) if outcome.value is not None else 0
        if not outcome.ok:
            print(f"{name:5} {outcome.code.name:18} {tried:5d}  {outcome.message}")
            continue
        report = reports[id(outcome.value.plan)]
        print(f"{name:5} {'valid':18} {tried:5d} {report.max_torque_ratio:7.3f} "
              f"{report.max_wrench_ratio:8.3f} {report.min_clearance:9.3f}m  "
              f"{outcome.value.attempts[-1].split(':')[0]}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    scene = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
    planner = TaskPlanner(scene, TaskOptions())
    began = time.perf_counter()
    validator = Validator(scene, ValidationOptions())
    print(f"validator built in {time.perf_counter() - began:.2f} s (plant, re-rooted trees, "
          "collision pairs); each figure below is one validation")
    print(f"{'task':5} {'plan [s]':>9} {'locoman [s]':>12} {'paper [s]':>10} {'speed-up':>9} "
          f"{'valid':>6} {'torque':>7} {'SI load':>8} {'clearance':>10}")
    speedups = []
    for name, paper in PAPER.items():
        outcome = planner.plan(goal_of(scene, ROOT / "config" / "tasks" / f"{name}.yaml", 1),
                               Progress(60.0))
        if not outcome.ok:
            print(f"{name:5} planning failed: {outcome.message}")
            continue
        plan = outcome.value.plan
        t = plan.trajectory
        plan_input = as_input(scene, plan)
        times, report = [], None
        for _ in range(args.runs):
            began = time.perf_counter()
            report = validator.validate(plan_input).value
            times.append(time.perf_counter() - began)
        median = statistics.median(times)
        ratio = f"{paper / median:8.0f}x" if paper else f"{'-':>9}"
        if paper:
            speedups.append(paper / median)
        print(f"{name:5} {t.duration:9.1f} {median:12.2f} {paper or float('nan'):10.1f} {ratio} "
              f"{str(report.valid):>6} {report.max_torque_ratio:7.3f} "
              f"{report.max_wrench_ratio:8.3f} {report.min_clearance:9.3f}m")
    if speedups:
        print(f"speed-up over the paper: {min(speedups):.0f}x to {max(speedups):.0f}x "
              "(target: at least 300x on every task)")
    validated(scene, TaskPlanner(scene, TaskOptions()), validator)
    return 0


if __name__ == "__main__":
    sys.exit(main())
