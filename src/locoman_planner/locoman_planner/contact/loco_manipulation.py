"""LOCO_MANIPULATION (the paper's third task): choose the base (b, r_b) and the grasp (r_t)
minimising w_l c_l(b) + w_m c_m(b, r_b, r_t) (the paper's eq. 2), then ask the locomotion
planner for each candidate base in cost order until one succeeds, and put the walk and the
manipulation on one timeline.

The plan's cost is w_l c_l(b), on the transfer of the walk's last step (the search's own
step costs are not part of it), plus w_m c_m as MANIPULATION's.
"""

from __future__ import annotations

import copy
import dataclasses
import heapq
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.spatial import ROTATION_INDICES
from locoman_common.state import ContactState
from locoman_planner.contact.goal import LOCO_MANIPULATION_TASK, TaskGoal, TaskResult
from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.latches import Release
from locoman_planner.contact.locomotion import LocomotionResult
from locoman_planner.contact.manipulation import ManipulationResult, Task
from locoman_planner.contact.manipulation_task import explain, manipulate
from locoman_planner.contact.plan import LOCOMOTION, MANIPULATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.services import (
    Services,
    TaskKind,
    add_releases,
    add_walk,
    grounding_of,
    manipulation_notes,
)
from locoman_planner.motion.ik import chain_reach

_STOPS = (ErrorCode.CANCELED, ErrorCode.TIMED_OUT)


@dataclass(order=True, frozen=True)
class Grounding:
    """A way to stand for a loco-manipulation, in the queue of eq. 2: ``key`` is a lower
    bound of its w_l c_l + w_m c_m (``bound``: the static bound of c_m, None until IK has
    costed it); ties go to the base nearer the object and the place (``distance``)."""
    key: float
    distance: float
    support: str
    rotation_index: int
    end_effector: str
    manipulator: str = field(compare=False)
    c_l: float = field(compare=False)
    is_start: bool = field(compare=False)
    bound: float | None = field(compare=False, default=None)


@dataclass
class _Best:
    """The cheapest loco-manipulation found: its eq. 2 cost, the base, the state the
    manipulation starts from, the walk there (None: the robot stays on its base), the
    manipulations (cheapest first) and the releases before the walk and the manipulation."""
    cost: float
    base: str
    start: ContactState
    walk: LocomotionResult | None
    results: list[ManipulationResult]
    pre_releases: list[Release]
    releases: list[Release]


def plan_loco_manipulation(services: Services, goal: TaskGoal, progress: Progress
                           ) -> Outcome[TaskResult]:
    """Best first over the groundings (b, r_b, end effector) of eq. 2, lazily: each
    enters the queue with the bound w_l c_l(b) (c_m >= 0), and only when it comes out
    first is its manipulation costed by IK (the bound becomes w_l c_l + w_m times the
    static bound of its best candidate); an evaluated grounding that comes out first is
    tried: one walk towards any of its base's feasible groundings not tried yet (the
    walk's cheapest), then the manipulation as it stands. The search goes on until no
    grounding left can beat the best plan found; if the budget runs out after a plan
    was found, the best found is returned."""
    task = Task(goal.object_id, goal.place_support, goal.grasp_interface,
                goal.place_rotation_index, goal.end_effector)
    checked = services.manipulation.check(goal.start, task)
    if not checked.ok and checked.code not in (ErrorCode.INVALID_GOAL,):
        return checked
    progress.stage = "manipulation candidates"
    queue = base_candidates(services.scene, goal, task)
    if not queue:
        return _out_of_reach(services, goal)
    return _Search(services, goal, task, progress).run(queue)


def c_l(scene: Scene, goal: TaskGoal, task: Task, base: str, b_start: np.ndarray) -> float:
    """c_l(b) = |b - b_start| / |sigma_m - b_start|, sigma_m between pick and place."""
    pick = scene.object_pose(task.object_id, goal.start.object_latches[task.object_id]).translation
    place = scene.supports[task.place_support].pose.translation
    sigma = (pick + place) / 2
    b = scene.supports[base].pose.translation
    return float(np.linalg.norm(b - b_start) / max(np.linalg.norm(sigma - b_start), 1e-9))


def base_candidates(scene: Scene, goal: TaskGoal, task: Task) -> list[Grounding]:
    """A heap of the groundings (base support, r_b, grounded end effector) whose
    manipulator reaches both the object and the place, each with the cheap bound
    w_l c_l(b) of eq. 2; ties go to the base nearer the object and the place. No IK."""
    robot, start = scene.robot, goal.start
    latch = start.object_latches.get(task.object_id)
    if latch is None:
        return []
    pick = scene.object_pose(task.object_id, latch).translation
    place = scene.supports[task.place_support].pose.translation
    b_start = scene.supports[start.base_support].pose.translation
    walkers = [e.id for e in robot.end_effectors.values() if e.groundable]
    reach: dict[tuple[str, str], float] = {}
    queue = []
    for support in scene.supports.values():
        if support.id in (task.place_support, latch.support):
            continue
        if start.occupant(support.id) and support.id != start.base_support:
            continue
        position = support.pose.translation
        for ee in walkers:
            manipulator = task.end_effector or next(
                (e for e in walkers if e != ee), "")
            if not manipulator or manipulator == ee:
                continue
            if (ee, manipulator) not in reach:
                reach[ee, manipulator] = chain_reach(
                    robot.rooted(ee), robot.end_effectors[manipulator].interface_link)
            distance = max(np.linalg.norm(pick - position), np.linalg.norm(place - position))
            if distance > reach[ee, manipulator]:
                continue
            cost = c_l(scene, goal, task, support.id, b_start)
            for r_b in ROTATION_INDICES:
                is_start = support.id == start.base_support and ee == start.grounded_end_effector
                if support.id == start.base_support and not is_start:
                    continue
                if is_start and r_b != start.base_rotation_index:
                    continue
                queue.append(Grounding(goal.w_locomotion * cost, float(distance), support.id,
                                       r_b, ee, manipulator, cost, is_start))
    heapq.heapify(queue)
    return queue


def search_groundings(queue: list[Grounding], progress: Progress, gap: float,
                      best_cost: Callable[[], float | None],
                      cost: Callable[[Grounding, list[Grounding]], None],
                      attempt: Callable[[Grounding], Outcome | None]) -> Outcome | None:
    """The lazy best-first loop of eq. 2 over a heap of groundings: one whose bound is not
    known yet is costed (``cost`` pushes it back with its bound, or drops it), one that is
    is tried in full (``attempt``: None to go on, or the failure that stops the search).
    It ends when nothing left can beat ``best_cost()`` (the best plan's, None: none yet) by
    more than ``gap``, or the time to improve is over. The failure that ends it before any
    plan was found (canceled, out of time), or None."""
    while queue:
        if best_cost() is not None and progress.done_improving():
            break
        if progress.should_stop():
            return progress.stopped()
        entry = heapq.heappop(queue)
        best = best_cost()
        if best is not None and entry.key >= best / (1.0 + gap):
            break  # nothing left can beat the best plan found (by more than the gap)
        if entry.bound is None:
            cost(entry, queue)
            continue
        stopped = attempt(entry)
        if stopped is not None:
            if best_cost() is not None:
                break
            return stopped
    return None


class _Search:
    """The best-first search of one loco-manipulation over its groundings, and what it has
    learnt: the feasible groundings of each base, those tried, the walks' planned steps
    (shared: one walk seed for all bases) and the cheapest plan found."""

    def __init__(self, services: Services, goal: TaskGoal, task: Task,
                 progress: Progress) -> None:
        self.services, self.goal, self.task, self.progress = services, goal, task, progress
        self.failures: list[Outcome] = []
        self.graph_nodes, self.feasible = 0, 0
        self.best: _Best | None = None
        self.walk_start: Outcome | None = None  # the start freed for walking, once needed
        self.groundings: dict[str, set] = {}  # base -> its feasible (end effector, r_b)
        self.tried: dict[str, set] = {}  # base -> groundings stood on or found unreachable
        self.steps: dict = {}  # the walks' step cache
        self.graph = SearchGraph() if goal.include_graph else None  # shared by every walk

    def run(self, queue: list[Grounding]) -> Outcome[TaskResult]:
        stopped = search_groundings(
            queue, self.progress, self.services.options.optimality_gap,
            lambda: None if self.best is None else self.best.cost, self.cost, self.attempt)
        return stopped if stopped is not None else self.answer()

    def cost(self, entry: Grounding, queue: list[Grounding]) -> None:
        """Cost the grounding's manipulation (IK at grasp and place); back into the queue
        with that bound if it is feasible."""
        self.progress.stage = "manipulation candidates"
        bound = _grounding_bound(self.services, self.goal, self.task, entry, self.progress)
        if bound is not None:
            self.feasible += 1
            self.groundings.setdefault(entry.support, set()).add(
                (entry.end_effector, entry.rotation_index))
            heapq.heappush(queue, dataclasses.replace(
                entry, key=entry.key + self.goal.w_manipulation * bound, bound=bound))

    def attempt(self, entry: Grounding) -> Outcome | None:
        """Walk to the grounding's base (unless the robot stands on it), then plan the
        manipulation from there; kept as ``best`` if it is the cheapest. None to go on, or
        the failure that stops the search (canceled, out of time)."""
        goal, progress = self.goal, self.progress
        done = self.tried.setdefault(entry.support, set())
        if (entry.end_effector, entry.rotation_index) in done:
            return None
        start, walk, pre_releases = goal.start, None, []
        if entry.support != start.base_support:
            arrived = self.walk(entry, done)
            if arrived is None or not arrived.ok:
                return arrived
            start, walk, pre_releases = arrived.value
        done.add((start.grounded_end_effector, start.base_rotation_index))
        progress.stage = "manipulation planning"
        # A walk leaves its trailing end effector latched: unlatch whatever the
        # manipulation would drag before it starts.
        moving = self.services.manipulation.check(start, self.task)
        freed = self.services.freed(start, moving.value) if moving.ok else moving
        if not freed.ok:
            self.failures.append(freed)
            return None
        start, releases = freed.value
        below = None if self.best is None or not goal.w_manipulation else \
            (self.best.cost / (1.0 + self.services.options.optimality_gap)
             - goal.w_locomotion * entry.c_l) / goal.w_manipulation
        moved = manipulate(self.services, start, self.task, goal, progress,
                           goal.max_alternatives + 1, below)
        if not moved.ok:
            if moved.code in _STOPS:
                return moved
            self.failures.append(moved)
            return None
        cost = goal.w_locomotion * entry.c_l + goal.w_manipulation * moved.value[0].cost
        if self.best is None or cost < self.best.cost:
            self.best = _Best(cost, entry.support, start, walk, moved.value, pre_releases,
                              releases)
            progress.best_cost = cost
        return None

    def walk(self, entry: Grounding, done: set
             ) -> Outcome[tuple[ContactState, LocomotionResult, list[Release]]] | None:
        """The walk towards any of the base's feasible groundings not tried yet: (the state
        there, the walk, the releases before it); the failure that stops the search; or
        None when there is no such walk (why, in ``failures``)."""
        goal = self.goal
        if self.walk_start is None:
            self.walk_start = self.services.freed_for_walking(goal.start)
        if not self.walk_start.ok:
            self.failures.append(self.walk_start)
            return None
        start, pre_releases = self.walk_start.value
        self.progress.stage = "locomotion search"
        wanted = self.groundings[entry.support] - done
        walked = self.services.walk_from(goal, start, entry.support, seed_for(goal.seed, "walk"),
                                         self.progress, step_cache=self.steps,
                                         groundings=wanted, graph=self.graph)
        if not walked.ok:
            if walked.code in _STOPS:
                return walked
            self.failures.append(walked)
            done |= wanted
            return None
        self.graph_nodes += walked.value.graph_nodes
        return Outcome.success((walked.value.end, walked.value, pre_releases))

    def answer(self) -> Outcome[TaskResult]:
        """The plans of the best found, or why none was."""
        best = self.best
        if best is not None:
            result = _result(self.services, self.goal, self.task, best, self.graph_nodes,
                             self.progress)
            if self.graph is not None and best.walk is not None:
                self.graph.mark_walk(grounding_of(self.walk_start.value[0]), best.walk.steps)
            result.graph = self.graph
            return Outcome.success(result)
        if not self.feasible and not self.failures:
            return _out_of_reach(self.services, self.goal)
        return explain(self.failures, self.task, self.services.scene)


def _result(services: Services, goal: TaskGoal, task: Task, best: _Best, graph_nodes: int,
            progress: Progress) -> TaskResult:
    """The plan of ``best`` and its alternatives: the walk, then each manipulation."""
    plans = []
    b_start = services.scene.supports[goal.start.base_support].pose.translation
    relocation = c_l(services.scene, goal, task, best.base, b_start)
    for result in best.results:
        builder = services.builder(goal.start)
        index = 0
        if best.walk is not None:
            add_releases(builder, best.pre_releases, LOCOMOTION, 0,
                         goal.start.grounded_end_effector)
            # Eq. 2 costs the relocation as a whole: w_l c_l(b) goes on the step that
            # arrives on b; the search's own step costs are not part of this plan's cost.
            costs = [0.0] * len(best.walk.steps)
            costs[-1] = goal.w_locomotion * relocation
            index = add_walk(builder, best.walk, 0, costs)
        manipulation_cost = goal.w_manipulation * result.cost
        add_releases(builder, best.releases, MANIPULATION, index,
                     best.start.grounded_end_effector)
        services.add_manipulation(builder, best.start, result, index, manipulation_cost)
        notes = manipulation_notes(result)
        notes.update(steps=len(best.walk.steps) if best.walk else 0, base=best.base,
                     base_rotation_index=best.start.base_rotation_index)
        plans.append(builder.build(result.end, goal.w_locomotion * relocation
                                   + manipulation_cost, notes))
    return TaskResult(plans[0], plans[1:], graph_nodes, progress.candidates_evaluated)


def _grounding_bound(services: Services, goal: TaskGoal, task: Task, entry: Grounding,
                     progress: Progress) -> float | None:
    """The static bound of the best manipulation candidate standing as ``entry`` says
    (the robot at home there, or as it starts on its own base), None if there is none."""
    state = copy.copy(goal.start)
    if not entry.is_start:
        state.grounded_end_effector, state.base_support = entry.end_effector, entry.support
        state.base_rotation_index = entry.rotation_index
        state.q = services.robot.home.copy()
        if not services.paths.check_state(state).ok:
            return None
    sub = Task(task.object_id, task.place_support, task.grasp_interface,
               task.place_rotation_index, entry.manipulator)
    if not services.manipulation.check(state, sub).ok:
        return None
    candidates, _ = services.manipulation.candidates(state, sub, entry.manipulator, progress)
    return candidates[0].bound if candidates else None


def _out_of_reach(services: Services, goal: TaskGoal) -> Outcome:
    return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                           f"No support lets {services.robot.name} reach both "
                           f"{goal.object_id} and {goal.place_support} within the limits.")


KIND = TaskKind(LOCO_MANIPULATION_TASK, "LOCO_MANIPULATION", plan_loco_manipulation,
                steps_off_carrying_base=True)
