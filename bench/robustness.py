#!/usr/bin/env python3
"""Benchmark of the validator's margin figures (issue 21): how much heavier than the
controller's model a plan's plant may be before the plan breaks a limit.

Plans each task (seed 1, the core TaskPlanner on its defaults, as bench/tasks.py), then
validates the plan with the plant 0 %, 2 % and 5 % heavier than the model
(``ValidationOptions.model_uncertainty``) and prints the verdict, the largest ratios and
the first violation; with --robustness also the plan's robustness (the largest
uncertainty it survives, found by bisection to 0.5 %) and the limit that binds first.
Plans can be cached (--cache FILE, a pickle) so that one set of plans is compared across
validator versions.

Usage:  source scripts/env.sh && python bench/robustness.py [--only D1 L8] [--robustness]
        [--cache /tmp/plans.pkl] [--uncertainties 0 0.02 0.05]
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import TASKS, goal_of, scene_file  # noqa: E402
from validation import as_input  # noqa: E402

from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_validator.simulate import PlanInput, ValidationOptions, Validator  # noqa: E402

NAMES = ("D1", "D2", "D3", "D4", "D5", "M6", "L8", "LM7")


def plans(names, cache: Path | None) -> dict[str, PlanInput | str]:
    """Each task's plan as the validator reads it (or the planner's failure, a string)."""
    if cache is not None and cache.is_file():
        found = pickle.loads(cache.read_bytes())
        if all(n in found for n in names):
            return found
    found, scenes = {}, {}
    for name in names:
        path = scene_file(name)
        scene = scenes.setdefault(path, load_scene(path))
        planner = TaskPlanner(scene, TaskOptions())
        goal = goal_of(scene, TASKS / f"{name}.yaml", 1)
        outcome = planner.plan(goal, Progress(goal.max_planning_time
                                              or planner.options.max_planning_time))
        found[name] = as_input(scene, outcome.value.plan) if outcome.ok \
            else f"{outcome.code.name}: {outcome.message}"
    if cache is not None:
        cache.write_bytes(pickle.dumps(found))
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help=f"task names (default: {' '.join(NAMES)})")
    parser.add_argument("--uncertainties", nargs="*", type=float, default=[0.0, 0.02, 0.05])
    parser.add_argument("--robustness", action="store_true")
    parser.add_argument("--cache", type=Path)
    parser.add_argument("--option", nargs="*", default=[],
                        help="ValidationOptions overrides, name=value (e.g. ki=0)")
    args = parser.parse_args()
    names = args.only or list(NAMES)
    overrides = {k: float(v) for k, v in (o.split("=") for o in args.option)}
    found = plans(names, args.cache)
    validators: dict[tuple, Validator] = {}
    print(f"{'task':5} {'u':>5} {'valid':>6} {'torque':>7} {'wrench':>7} {'velocity':>8} "
          f"{'accel':>7} {'time [s]':>8}  first violation")
    for name in names:
        plan = found[name]
        if isinstance(plan, str):
            print(f"{name:5} planning failed: {plan}")
            continue
        scene = load_scene(scene_file(name))
        for u in args.uncertainties:
            key = (scene.name, u)
            if key not in validators:
                validators[key] = Validator(scene, ValidationOptions(model_uncertainty=u,
                                                                     **overrides))
            began = time.perf_counter()
            outcome = validators[key].validate(plan)
            spent = time.perf_counter() - began
            if not outcome.ok:
                print(f"{name:5} {u:5.3f} {outcome.code.name}: {outcome.message}")
                continue
            r = outcome.value
            first = r.violations[0] if r.violations else None
            what = (f"{first.code} {first.subject} {abs(first.value):.4g}/{first.limit:.4g} "
                    f"at {first.time:.2f} s" if first else "")
            print(f"{name:5} {u:5.3f} {str(r.valid):>6} {r.max_torque_ratio:7.3f} "
                  f"{r.max_wrench_ratio:7.3f} {r.max_velocity_ratio:8.3f} "
                  f"{r.max_acceleration_ratio:7.3f} {spent:8.1f}  {what}", flush=True)
        if args.robustness:
            from locoman_validator.robustness import robustness
            began = time.perf_counter()
            validator = validators.get((scene.name, 0.0)) or Validator(
                scene, ValidationOptions(**overrides))
            outcome = robustness(validator, plan)
            spent = time.perf_counter() - began
            if not outcome.ok:
                print(f"{name:5} robustness: {outcome.code.name}: {outcome.message}")
                continue
            print(f"{name:5} robustness {outcome.value.sentence()} ({spent:.0f} s, "
                  f"{outcome.value.evaluations} validations)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
