#!/usr/bin/env python3
"""Are the plans the same? Plans every shipped task (config/tasks/, each file's own seed)
with the core's TaskPlanner and either saves the plans or compares them with saved ones,
exactly: every trajectory sample (time, position, velocity, acceleration), every latch
command, every step and the plan's cost and ratios.

Run it with ``--save DIR`` before a change that must not change behaviour (a refactor),
and with ``--against DIR`` after it. Exit status 1 if any plan differs or fails.

Usage:  source scripts/env.sh && python bench/same_plans.py --save /tmp/plans [--only D1 ...]
        source scripts/env.sh && python bench/same_plans.py --against /tmp/plans
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import BEYOND, PAPER, TASKS, goal_of, scene_file  # noqa: E402

from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402

BUDGET = 300.0  # s per task: far above any shipped task's, so that no plan is cut short


def plain(value):
    """JSON for what json does not know: arrays as lists (exact), the rest by repr."""
    return value.tolist() if isinstance(value, np.ndarray) else repr(value)


def record(plan) -> tuple[dict, dict]:
    """A plan as (arrays, plain data): what two equal plans share exactly."""
    t = plan.trajectory
    arrays = {"t": t.t, "q": t.q, "v": t.v, "a": t.a}
    data = {"robot": plan.robot, "scene": plan.scene, "cost": plan.cost,
            "max_torque_ratio": plan.max_torque_ratio,
            "max_wrench_ratio": plan.max_wrench_ratio,
            "latches": [dataclasses.astuple(e) for e in plan.latches],
            "steps": [dataclasses.asdict(s) for s in plan.steps],
            "start": dataclasses.asdict(plan.start), "end": dataclasses.asdict(plan.end),
            "notes": plan.notes, "margin": plan.margin}
    return arrays, json.loads(json.dumps(data, default=plain))


def first_difference(saved: tuple[dict, dict], now: tuple[dict, dict]) -> str:
    """'' if equal, else what differs first."""
    for key, value in saved[0].items():
        if value.shape != now[0][key].shape:
            return f"trajectory {key}: shape {value.shape} -> {now[0][key].shape}"
        if not np.array_equal(value, now[0][key]):
            where = np.argwhere(value != now[0][key])[0]
            return f"trajectory {key}{list(where)}: {value[tuple(where)]!r} -> " \
                   f"{now[0][key][tuple(where)]!r}"
    for key, value in saved[1].items():
        if value != now[1].get(key):
            return f"{key}: {str(value)[:120]} -> {str(now[1].get(key))[:120]}"
    return ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--save", type=Path, help="directory to save the plans in")
    where.add_argument("--against", type=Path, help="directory of plans saved before")
    parser.add_argument("--only", nargs="*", help="task names (default: every task with "
                        "--save; with --against, those saved there)")
    args = parser.parse_args()
    saved = sorted({p.stem for p in args.against.glob("*.json")}) if args.against else []
    names = args.only or saved or [*PAPER, *BEYOND]
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
    scenes, failed = {}, 0
    for name in names:
        path = scene_file(name)
        scene = scenes.setdefault(path, load_scene(path))
        outcome = TaskPlanner(scene, TaskOptions()).plan(goal_of(scene, TASKS / f"{name}.yaml"),
                                                         Progress(BUDGET))
        if not outcome.ok:
            print(f"{name:5} planning failed: {outcome.code.name}: {outcome.message}")
            failed += 1
            continue
        arrays, data = record(outcome.value.plan)
        if args.save:
            np.savez(args.save / f"{name}.npz", **arrays)
            (args.save / f"{name}.json").write_text(json.dumps(data))
            print(f"{name:5} saved")
            continue
        saved = (dict(np.load(args.against / f"{name}.npz")),
                 json.loads((args.against / f"{name}.json").read_text()))
        difference = first_difference(saved, (arrays, data))
        failed += bool(difference)
        print(f"{name:5} {'differs: ' + difference if difference else 'same'}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
