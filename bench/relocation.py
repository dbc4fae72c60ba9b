#!/usr/bin/env python3
"""Pick-relocate-place (PRP1) against the best chain of plain loco-manipulations for the
same move (issue 14).

Same scene (the task file's: mirror_gallery), same start, same object, same final place.
The chain moves the object by successive LOCO_MANIPULATION tasks (task 3) through
intermediate free supports, each task starting from the previous one's end state
(TaskPlan.end: the robot and the object latches) and the last ending with the object on
the final place (with PRP1's place rotation index; any at the intermediate supports).

"Best" is the fewest hops. A hop p -> q is possible when the planner's own base test
(loco_manipulation.base_candidates: some grounding whose manipulator's chain reaches both; no
IK) finds a base for the object sitting on p and placed on q. A breadth-first search over
the supports free at the start gives the fewest hops; every shortest chain is then ranked
(the intermediate supports nearest the straight line from pick to place first, then the
shortest longest hop, then the support ids) and planned in that order until one plans
completely. Hops shared by chains (the same prefix) are planned once. The output says
how many chains were tried; the chain's planning time is that of its own hops, and the
total with the failed chains and the search is printed beside it.

Printed for both: walking steps, manipulations (pick/place pairs: an end effector latching
on an object's SI), latch commands, time of motion (the trajectories' duration, latch rests
included, s), planning time (s), the largest torque ratio, and the ratios PRP/chain. Every
task is planned by a fresh planner with the same budget: PRP1's max_planning_time (or
--budget), and so each hop of the chain. Each plan is replayed by the strict validator
(locoman_validator, default options); a chain is valid when each of its plans is.

Usage:  source scripts/env.sh && python bench/relocation.py [--seeds 1 2] [--max-chains 20]
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from tasks import TASKS, goal_of, scene_file  # noqa: E402
from validation import as_input  # noqa: E402

from locoman_common.scene import Latch  # noqa: E402
from locoman_common.state import ContactState  # noqa: E402
from locoman_planner.contact.loco_manipulation import base_candidates  # noqa: E402
from locoman_planner.contact.manipulation import Task  # noqa: E402
from locoman_planner.contact.plan import TaskPlan  # noqa: E402
from locoman_planner.contact.progress import Progress  # noqa: E402
from locoman_planner.contact.task_planner import (  # noqa: E402
    LOCO_MANIPULATION_TASK,
    TaskGoal,
    TaskOptions,
    TaskPlanner,
)
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_validator.simulate import ValidationOptions, Validator  # noqa: E402

TASK = "PRP1"


@dataclass
class Run:
    """Plans for one way of doing the move, in order, and what planning them took (s)."""
    plans: list[TaskPlan] = field(default_factory=list)
    planning_time: float = 0.0
    times: list[float] = field(default_factory=list)  # s, each plan's planning
    failure: str = ""  # why it has no complete plan


# --- the chain's search ------------------------------------------------------------------


class Hops:
    """The hop relation p -> q of one object, by the planner's base test, memoised."""

    def __init__(self, planner: TaskPlanner, start: ContactState, object_id: str,
                 template: TaskGoal) -> None:
        self.planner, self.start, self.object_id = planner, start, object_id
        self.template = template
        self.latch = start.object_latches[object_id]
        self.memo: dict[tuple[str, str], bool] = {}

    def possible(self, p: str, q: str) -> bool:
        """Whether some base reaches the object on ``p`` and the place ``q``."""
        if (p, q) not in self.memo:
            state = copy.copy(self.start)
            state.object_latches = dict(self.start.object_latches)
            state.object_latches[self.object_id] = Latch(self.latch.interface, p,
                                                         self.latch.rotation_index)
            goal = copy.copy(self.template)
            goal.start, goal.place_support = state, q
            # base_candidates weighs c_l by w_locomotion: the planner's default, as
            # check_goal would fill it in.
            goal.w_locomotion = goal.w_locomotion or self.planner.options.w_locomotion
            task = Task(self.object_id, q, goal.grasp_interface, 0, goal.end_effector)
            self.memo[p, q] = bool(base_candidates(self.planner.scene, goal, task))
        return self.memo[p, q]


def shortest_chains(scene, hops: Hops, source: str, target: str,
                    free: list[str]) -> list[tuple[str, ...]]:
    """Every chain source -> ... -> target of the fewest hops over the ``free`` supports,
    ranked (see the module's docstring); [] if the target cannot be reached."""
    layers = [[source]]
    seen = {source}
    while not any(hops.possible(p, target) for p in layers[-1]):
        nxt = [q for q in free if q not in seen and any(hops.possible(p, q) for p in layers[-1])]
        if not nxt:
            return []
        seen.update(nxt)
        layers.append(nxt)

    def extend(chain: tuple[str, ...]) -> Iterator[tuple[str, ...]]:
        depth = len(chain)
        if depth == len(layers):
            if hops.possible(chain[-1], target):
                yield chain + (target,)
            return
        for q in layers[depth]:
            if hops.possible(chain[-1], q):
                yield from extend(chain + (q,))

    pick = scene.supports[source].pose.translation
    place = scene.supports[target].pose.translation
    axis = (place - pick) / np.linalg.norm(place - pick)

    def off_line(support: str) -> float:
        d = scene.supports[support].pose.translation - pick
        return float(np.linalg.norm(d - np.dot(d, axis) * axis))

    def rank(chain: tuple[str, ...]) -> tuple:
        points = [scene.supports[s].pose.translation for s in chain]
        longest = max(float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:]))
        return (round(sum(off_line(s) for s in chain[1:-1]), 9), round(longest, 9), chain)

    return sorted(extend((source,)), key=rank)


def plan_chain(scene, prp: TaskGoal, chain: tuple[str, ...], budget: float,
               done: dict[tuple[str, ...], tuple]) -> Run:
    """The chain's LOCO_MANIPULATION tasks, each from the previous plan's end, each by a
    fresh planner (as PRP1 is: no cache warmed by another task). ``done`` keeps every
    prefix planned (its plan or failure, and its time), shared across chains."""
    run = Run()
    start = prp.start
    for k in range(1, len(chain)):
        prefix = chain[:k + 1]
        if prefix not in done:
            last = k == len(chain) - 1
            goal = TaskGoal(LOCO_MANIPULATION_TASK, start, object_id=prp.object_id,
                            grasp_interface=prp.grasp_interface, place_support=chain[k],
                            place_rotation_index=prp.place_rotation_index if last else 0,
                            end_effector=prp.end_effector, seed=prp.seed,
                            max_planning_time=budget)
            planner = TaskPlanner(scene, TaskOptions())
            began = time.perf_counter()
            outcome = planner.plan(goal, Progress(budget))
            done[prefix] = (outcome, time.perf_counter() - began)
        outcome, seconds = done[prefix]
        run.planning_time += seconds
        run.times.append(seconds)
        if not outcome.ok:
            run.failure = (f"hop {k} ({chain[k - 1]} -> {chain[k]}): {outcome.code.name}: "
                           f"{outcome.message}")
            return run
        run.plans.append(outcome.value.plan)
        start = outcome.value.plan.end
    return run


# --- the figures -------------------------------------------------------------------------


def figures(scene, run: Run) -> dict[str, float]:
    """What the plans do, summed over them (the torque ratio: the largest)."""
    plans = run.plans
    objects = {i for o in scene.objects.values() for i in o.interfaces}
    ees = set(scene.robot.end_effectors)
    # A pick is an end effector latching on an object's SI.
    picks = sum(1 for p in plans for e in p.latches
                if e.latch and e.interface_a in ees and e.interface_b in objects)
    return {"steps": sum(p.walking_steps() for p in plans), "manipulations": picks,
            "latches": sum(len(p.latches) for p in plans),
            "motion": sum(p.trajectory.duration for p in plans),
            "planning": run.planning_time,
            "torque": max((p.max_torque_ratio for p in plans), default=0.0)}


def validity(scene, validator: Validator, run: Run) -> tuple[str, float]:
    """"valid", or the first violations (per plan), and the validator's time (s)."""
    words, began = [], time.perf_counter()
    for k, plan in enumerate(run.plans, 1):
        report = validator.validate(as_input(scene, plan))
        label = f"plan {k}: " if len(run.plans) > 1 else ""
        if not report.ok:
            words.append(f"{label}not simulated: {report.code.name}: {report.message}")
        elif not report.value.valid:
            # The message rounds; the figures show by how much a limit is passed.
            first = "; ".join(f"{v.message} [{v.value:.9g} against {v.limit:.9g} at "
                              f"{v.time:.2f} s]" for v in report.value.violations[:3])
            words.append(f"{label}{len(report.value.violations)} violations: {first}")
    return ("; ".join(words) or "valid"), time.perf_counter() - began


COLUMNS = (("steps", "steps", "{:6d}"), ("manipulations", "manips", "{:6d}"),
           ("latches", "latches", "{:7d}"), ("motion", "motion [s]", "{:10.1f}"),
           ("planning", "planning [s]", "{:12.2f}"), ("torque", "torque", "{:7.3f}"))


def row(label: str, values: dict | None) -> str:
    cells = [(fmt.format(values[key]) if values else "-").rjust(len(fmt.format(0)))
             for key, _, fmt in COLUMNS]
    return f"{label:22} " + " ".join(cells)


def compare(scene, seed: int, budget_arg: float, max_chains: int, validator: Validator) -> None:
    """Plan, measure and validate PRP1 and its best chain with one seed; print them."""
    prp = goal_of(scene, TASKS / f"{TASK}.yaml", seed)
    budget = budget_arg or prp.max_planning_time or TaskOptions().max_planning_time
    prp.max_planning_time = budget
    print(f"\nseed {seed}: {prp.object_id} from "
          f"{prp.start.object_latches[prp.object_id].support} to {prp.place_support}, "
          f"budget {budget:g} s per task")
    pick_relocate_place = plan_one(scene, prp, budget)
    direct = TaskGoal(LOCO_MANIPULATION_TASK, prp.start, object_id=prp.object_id,
                      grasp_interface=prp.grasp_interface, place_support=prp.place_support,
                      place_rotation_index=prp.place_rotation_index,
                      end_effector=prp.end_effector, seed=seed, max_planning_time=budget)
    # The direct move, for the record: the planner's own answer to one LOCO_MANIPULATION.
    one = plan_one(scene, direct, budget)
    print("one LOCO_MANIPULATION: " + (one.failure or "planned")
          + f" ({one.planning_time:.2f} s)")
    chain = best_chain(scene, prp, direct, budget, max_chains)

    print(f"{'':22} " + " ".join(h.rjust(len(fmt.format(0))) for _, h, fmt in COLUMNS))
    ours = figures(scene, pick_relocate_place) if not pick_relocate_place.failure else None
    theirs = figures(scene, chain) if not chain.failure else None
    print(row(f"{TASK} (pick-reloc-place)", ours))
    print(row(f"chain of {len(chain.times)} LM", theirs))
    if ours and theirs:
        ratios = " ".join((f"{ours[k] / theirs[k]:.2f}" if theirs[k] else "-")
                          .rjust(len(fmt.format(0))) for k, _, fmt in COLUMNS)
        print(f"{'ratio PRP/chain':22} {ratios}")
    for label, run in ((TASK, pick_relocate_place), ("chain", chain)):
        if run.failure:
            print(f"{label}: no plan: {run.failure}")
            continue
        verdict, seconds = validity(scene, validator, run)
        print(f"{label} validation ({seconds:.1f} s): {verdict}")


def plan_one(scene, goal: TaskGoal, budget: float) -> Run:
    """One task by a fresh planner (no warm caches)."""
    planner = TaskPlanner(scene, TaskOptions())
    began = time.perf_counter()
    outcome = planner.plan(goal, Progress(budget))
    run = Run(planning_time=time.perf_counter() - began)
    run.times.append(run.planning_time)
    if outcome.ok:
        run.plans.append(outcome.value.plan)
    else:
        run.failure = f"{outcome.code.name}: {outcome.message}"
    return run


def best_chain(scene, prp: TaskGoal, direct: TaskGoal, budget: float, max_chains: int) -> Run:
    """The first of the ranked shortest chains that plans completely (the last one tried if
    none does), with what the search found and tried printed."""
    planner = TaskPlanner(scene, TaskOptions())  # for the hop tests only
    began = time.perf_counter()
    source = prp.start.object_latches[prp.object_id].support
    free = [s for s in scene.supports if not prp.start.occupant(s)]
    hops = Hops(planner, prp.start, prp.object_id, direct)
    chains = shortest_chains(scene, hops, source, prp.place_support, free)
    searched = time.perf_counter() - began
    done: dict = {}
    chain, tried = Run(failure="no chain of free supports reaches the place"), 0
    for candidate in chains[:max_chains]:
        tried += 1
        chain = plan_chain(scene, prp, candidate, budget, done)
        if not chain.failure:
            break
        print(f"  chain {tried} {' -> '.join(candidate)}: {chain.failure}")
    total = searched + sum(seconds for _, seconds in done.values())
    print(f"chain: {len(chains)} shortest chains of {len(chains[0]) - 1 if chains else 0} hops "
          f"({len(hops.memo)} hop tests, {searched:.2f} s); tried {tried}"
          + (f", planned: {' -> '.join(candidate)}" if not chain.failure else
             ", none planned completely")
          + f"; planning with the failed chains and the search: {total:.2f} s")
    if not chain.failure:
        for k, plan in enumerate(chain.plans, 1):
            print(f"  hop {k} to {candidate[k]}: base {plan.notes.get('base')}, "
                  f"{plan.walking_steps()} steps, {plan.trajectory.duration:.1f} s of motion, "
                  f"planned in {chain.times[k - 1]:.2f} s")
    return chain


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1], help="seeds (default 1)")
    parser.add_argument("--budget", type=float, default=0.0,
                        help=f"s per task (default: {TASK}.yaml's max_planning_time)")
    parser.add_argument("--max-chains", type=int, default=20,
                        help="shortest chains planned at most, in rank order")
    args = parser.parse_args()
    if args.max_chains < 1:
        parser.error("--max-chains must be at least 1")
    scene = load_scene(scene_file(TASK))
    validator = Validator(scene, ValidationOptions())
    for seed in args.seeds:
        compare(scene, seed, args.budget, args.max_chains, validator)
    return 0


if __name__ == "__main__":
    sys.exit(main())
