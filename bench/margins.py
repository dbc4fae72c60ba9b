#!/usr/bin/env python3
"""Benchmark of plans with margin (issue 21) on every shipped task, in one run.

For each task file of config/tasks/ (seed 1), with the core's TaskPlanner and the
validator's core:
- the static peaks: the largest load ratio (joint torque or SI load component, of its
  limit) and the largest torque ratio of holding still at the plan's latch and unlatch
  rests, with the kinetostatic configurations off and on (at the default margin; where a
  weight no posture changes is the largest load, as on the WM's grounded SI, the torque is
  what a posture can lower);
- the planning time with margin 0 and with the default margin;
- the robustness of the default-margin plan: the largest model uncertainty (the plant that
  much heavier than the model) under which it stays valid, by bisection to 0.5 %, and the
  limit that binds first;
- the plan with margin 0.05: refused (the binding constraint and its static floor), or
  planned and then valid or not under a plant 5 % heavier.

Usage:  source scripts/env.sh && python bench/margins.py [--only D1 L8 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import BEYOND, PAPER, TASKS, goal_of, scene_file  # noqa: E402
from validation import as_input  # noqa: E402

from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_planner.motion.ik import IkOptions  # noqa: E402
from locoman_planner.motion.margin import DEFAULT_MARGIN  # noqa: E402
from locoman_planner.motion.path_planner import PathOptions  # noqa: E402
from locoman_validator.simulate import ValidationOptions, Validator  # noqa: E402

FLIGHT_MARGIN, HEAVIER = 0.05, 0.05
BUDGET = 120.0  # s per planning


def plan(scene, name: str, margin: float, kinetostatic: bool = True):
    """(outcome, planning time in s) of a task file at ``margin``, with a fresh planner."""
    options = TaskOptions(path=PathOptions(ik=IkOptions(kinetostatic=kinetostatic)))
    planner = TaskPlanner(scene, options)
    goal = dataclasses.replace(goal_of(scene, TASKS / f"{name}.yaml"), margin=margin)
    began = time.perf_counter()
    outcome = planner.plan(goal, Progress(BUDGET))
    return outcome, time.perf_counter() - began


def static_peaks(plan) -> str:
    """The largest load ratio (joint torque or SI load) and the largest torque ratio of
    holding still at the plan's latch and unlatch rests, as "load/torque"."""
    rests = [s for s in plan.steps if s.kind in ("latch", "unlatch")]
    torque = max((s.max_torque_ratio for s in rests), default=0.0)
    load = max((s.max_wrench_ratio for s in rests), default=0.0)
    return f"{max(load, torque):.3f}/{torque:.3f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="task names (default: all 22)")
    args = parser.parse_args()
    names = args.only or [*PAPER, *BEYOND]
    scenes, nominal, heavier = {}, {}, {}
    print(f"{'task':5} {'static load/torque: off, on':>27} {'time m=0 [s]':>12} "
          f"{f'm={DEFAULT_MARGIN:g} [s]':>12} {'robustness':>10}  binds first  |  "
          f"margin {FLIGHT_MARGIN:g}: plant {100 * HEAVIER:g} % heavier")
    for name in names:
        path = scene_file(name)
        if path not in scenes:
            scenes[path] = load_scene(path)
            nominal[path] = Validator(scenes[path], ValidationOptions())
            heavier[path] = Validator(scenes[path], ValidationOptions(model_uncertainty=HEAVIER))
        scene = scenes[path]
        bare, bare_time = plan(scene, name, 0.0)
        default, default_time = plan(scene, name, DEFAULT_MARGIN)
        plain, _ = plan(scene, name, DEFAULT_MARGIN, kinetostatic=False)
        if not default.ok:
            print(f"{name:5} default margin: {default.code.name}: {default.message}")
            continue
        peaks = f"{static_peaks(plain.value.plan) if plain.ok else '-'} " \
            f"{static_peaks(default.value.plan)}"
        robust = nominal[path].robustness(as_input(scene, default.value.plan))
        robustness, binding = ((f"{100 * robust.value.robustness:9.1f}%",
                                robust.value.sentence()) if robust.ok else ("-", robust.message))
        flight, _ = plan(scene, name, FLIGHT_MARGIN)
        if flight.ok:
            report = heavier[path].validate(as_input(scene, flight.value.plan))
            first = report.value.violations[0] if report.ok and report.value.violations else None
            verdict = ("valid" if report.ok and report.value.valid else
                       f"invalid at {first.time:.2f} s: {first.message}"
                       if first else f"not simulated: {report.message}")
        else:
            verdict = f"refused, {flight.code.name}: {flight.message.split(' (')[0]}"
        print(f"{name:5} {peaks:>27} {bare_time if bare.ok else float('nan'):12.2f} "
              f"{default_time:12.2f} {robustness:>10}  {binding}  |  {verdict}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
