#!/usr/bin/env python3
"""How the contact-planning layer scales with the work: walks of 5, 10, 20 and 40 steps on
a straight beam, and loco-manipulations on cluttered lattices of 20, 50 and 100 supports
(scenes from bench/scenes.py, written to a temporary directory).

Plans each with the core's TaskPlanner (a fresh planner per run) and prints, per size, the
time, the nodes expanded, the graph nodes and candidates, and the plan's cost and shape. A
run that fails is printed as it is, with the planner's code, the stage it was in and its
message: a fixed limit of the search shows up here rather than being hidden.

Usage:  source scripts/env.sh && python bench/scaling.py [--budget 120] [--walks 5 10 20 40]
        [--lattices 20 50 100] [--families]   (--families: one walk in a U and through a wall)
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import scenes  # noqa: E402  (bench/scenes.py)

from locoman_common.state import ContactState  # noqa: E402
from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import (  # noqa: E402
    LOCO_MANIPULATION_TASK,
    LOCOMOTION_TASK,
    TaskGoal,
    TaskOptions,
    TaskPlanner,
)
from locoman_planner.model.scene import load_scene  # noqa: E402


@dataclass
class Run:
    """One planned problem: what was asked, how long it took and what came back."""
    label: str
    size: int
    supports: int
    seconds: float
    expanded: int
    ok: bool
    graph_nodes: int = 0
    candidates: int = 0
    steps: int = 0
    latches: int = 0
    cost: float = 0.0
    message: str = ""


def plan(generated: scenes.Generated, directory: Path, label: str, size: int, budget: float,
         seed: int) -> Run:
    """Write the scene, load it and plan its walk (``target``) or loco-manipulation."""
    scene = load_scene(generated.write(directory))
    start = ContactState.initial(scene)
    if generated.object_id:
        goal = TaskGoal(LOCO_MANIPULATION_TASK, start, object_id=generated.object_id,
                        place_support=generated.place, seed=seed, max_planning_time=budget)
    else:
        goal = TaskGoal(LOCOMOTION_TASK, start, target_support=generated.target, seed=seed,
                        max_planning_time=budget)
    progress = Progress(budget)
    began = time.perf_counter()
    outcome = TaskPlanner(scene, TaskOptions()).plan(goal, progress)
    seconds = time.perf_counter() - began
    run = Run(label, size, len(scene.supports), seconds, progress.nodes_expanded, outcome.ok)
    if outcome.ok:
        result = outcome.value
        run.graph_nodes, run.candidates = result.graph_nodes, result.candidates
        run.steps, run.latches = result.plan.walking_steps(), len(result.plan.latches)
        run.cost = result.plan.cost
    else:
        run.candidates = progress.candidates_evaluated
        run.message = f"{outcome.code.name} in {progress.stage}: {outcome.message}"
    return run


def print_header(title: str, size_name: str) -> None:
    print(f"\n{title}")
    print(f"{size_name:>8} {'supports':>8} {'time [s]':>9} {'expanded':>8} {'nodes':>6} "
          f"{'cands':>6} {'steps':>6} {'latches':>7} {'cost':>7}  result")


# Targets on this 2-core machine, s: issue 10's walk of 20 steps, issue 23's walk of 40
# steps and loco-manipulation on a lattice of 100 supports.
TARGET = {("beam", 20): 20.0, ("beam", 40): 10.0, ("lattice", 100): 30.0}


def print_run(r: Run) -> None:
    shape = (f"{r.graph_nodes:6} {r.candidates:6} {r.steps:6} {r.latches:7} {r.cost:7.3f}"
             if r.ok else f"{'-':>6} {r.candidates:6} {'-':>6} {'-':>7} {'-':>7}")
    target = TARGET.get((r.label, r.size))
    target = f"(target < {target:g} s) " if target else ""
    print(f"{r.size:8} {r.supports:8} {r.seconds:9.2f} {r.expanded:8} {shape}  "
          f"{target}{'ok' if r.ok else r.message}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", type=float, default=120.0,
                        help="max_planning_time of every goal, s (default 120)")
    parser.add_argument("--walks", type=int, nargs="*", default=[5, 10, 20, 40])
    parser.add_argument("--lattices", type=int, nargs="*", default=[20, 50, 100])
    parser.add_argument("--families", action="store_true",
                        help="also walk around benches in a U and through a wall's gap")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    directory = Path(tempfile.mkdtemp(prefix="locoman_scaling_"))
    print(f"scenes in {directory}; budget {args.budget:g} s per goal; seed {args.seed}; "
          "robot MOSAR WM (1 g), support pitch 0.6 m (one step per pitch)")
    print_header("walks along a beam (locomotion from one end to the other)", "steps")
    for k in args.walks:
        print_run(plan(scenes.beam(k + 1), directory, "beam", k, args.budget, args.seed))
    print_header("loco-manipulations on a cluttered lattice (module_1 two pitches along its row)",
                 "supports")
    for n in args.lattices:
        print_run(plan(scenes.lattice(n), directory, "lattice", n, args.budget, args.seed))
    if args.families:
        print_header("other families: U of benches (3 per arm), wall with a 0.8 m gap "
                     "(3 per side)", "size")
        print_run(plan(scenes.u_benches(3), directory, "u_benches", 3, args.budget, args.seed))
        print_run(plan(scenes.wall_gap(3), directory, "wall_gap", 3, args.budget, args.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
