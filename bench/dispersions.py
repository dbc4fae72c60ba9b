#!/usr/bin/env python3
"""Benchmark of dispersion studies (issue 24) on Dask LocalClusters of this machine.

1. D3 and LM7: ``--samples`` dispersions (default 200) of each plan at the default
   magnitudes, on 1 and on 2 local workers in the same run: samples per second on each, and
   the speed-up of 2 workers over 1 (the same verdicts, checked).
2. The pass rate of every paper task at the default magnitudes, ``--pass-samples`` samples
   each (default 20), on all the machine's cores.

Usage:  source scripts/env.sh && python bench/dispersions.py [--samples 200] [--pass-samples 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import PAPER, TASKS, goal_of, scene_file  # noqa: E402
from validation import as_input  # noqa: E402

from locoman_common.cluster import close_client, open_client  # noqa: E402
from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_validator.dispersion import DispersionOptions  # noqa: E402
from locoman_validator.simulate import ValidationOptions, Validator  # noqa: E402
from locoman_validator.study import run_study  # noqa: E402


def planned(name: str):
    """(validator, the plan's PlanInput) of a task file, planned with seed 1."""
    scene = load_scene(scene_file(name))
    planner = TaskPlanner(scene, TaskOptions())
    goal = goal_of(scene, TASKS / f"{name}.yaml", 1)
    outcome = planner.plan(goal, Progress(goal.max_planning_time
                                          or planner.options.max_planning_time))
    if not outcome.ok:
        raise SystemExit(f"{name}: {outcome.message}")
    return Validator(scene, ValidationOptions()), as_input(scene, outcome.value.plan)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--pass-samples", type=int, default=20)
    parser.add_argument("--only", nargs="*", help="tasks of the pass-rate table (default: all 20)")
    args = parser.parse_args()
    options = DispersionOptions()
    print(f"dispersions at the default magnitudes: {options}")
    print(f"\n{'task':5} {'samples':>7} {'1 worker [samples/s]':>21} "
          f"{'2 workers [samples/s]':>22} {'speed-up':>9} {'same':>5} {'valid':>6}")
    for name in ("D3", "LM7"):
        validator, plan = planned(name)
        rates, results = [], []
        for workers in (1, 2):
            client = open_client("", 10.0, workers).value
            try:
                began = time.monotonic()
                study = run_study(validator, plan, options, args.samples, 1, client)
                took = time.monotonic() - began
            finally:
                close_client(client)
            if not study.ok:
                raise SystemExit(f"{name}: {study.message}")
            rates.append(args.samples / took)
            results.append(study.value)
        print(f"{name:5} {args.samples:>7} {rates[0]:21.2f} {rates[1]:22.2f} "
              f"{rates[1] / rates[0]:8.2f}x {str(results[0] == results[1]):>5} "
              f"{results[0].valid:>6}")
    print(f"\n{'task':5} {'samples':>7} {'valid':>6} {'pass rate':>9}  most frequent violation")
    client = open_client("", 10.0).value
    try:
        for name in args.only or PAPER:
            validator, plan = planned(name)
            study = run_study(validator, plan, options, args.pass_samples, 1, client)
            if not study.ok:
                print(f"{name:5} {study.message}")
                continue
            result = study.value
            common = max(result.by_code.items(), key=lambda item: item[1], default=None)
            print(f"{name:5} {result.samples:>7} {result.valid:>6} "
                  f"{100 * result.pass_rate:8.1f} %  "
                  + (f"code {common[0]} in {common[1]} samples" if common else "-"))
    finally:
        close_client(client)
    return 0


if __name__ == "__main__":
    sys.exit(main())
