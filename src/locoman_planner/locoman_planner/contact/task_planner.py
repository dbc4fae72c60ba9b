"""The contact-planning layer: a task in, a whole executable plan out.

LOCOMOTION walks to a support; MANIPULATION moves an object without relocating; and
LOCO_MANIPULATION chooses the base (b, r_b) and the grasp (r_t) minimising
w_l c_l(b) + w_m c_m(b, r_b, r_t) (the paper's eq. 2), then asks the locomotion planner
for each candidate base in cost order until one succeeds, and puts the walk and the
manipulation on one timeline.
"""

from __future__ import annotations

import copy
import dataclasses
import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.latches import Release, latched_end_effectors, release_latches
from locoman_planner.contact.locomotion import (LocomotionOptions, LocomotionPlanner,
                                                LocomotionResult, seed_for)
from locoman_planner.contact.manipulation import (Candidate, ManipulationPlanner,
                                                  ManipulationResult, Task)
from locoman_planner.contact.plan import LOCOMOTION, MANIPULATION, PlanBuilder, TaskPlan
from locoman_planner.contact.progress import Progress
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.spatial import ROTATION_INDICES
from locoman_common.state import ContactState
from locoman_planner.motion.ik import chain_reach
from locoman_planner.motion.margin import margin_error, refused_for_margin
from locoman_planner.motion.path_planner import PathOptions, PathPlanner
from locoman_planner.motion.timing import Trajectory

LOCOMOTION_TASK, MANIPULATION_TASK, LOCO_MANIPULATION_TASK = 1, 2, 3
# Beyond the paper (issue 14): carry the object while walking; two arms, two objects.
PICK_RELOCATE_PLACE_TASK, DUAL_ARM_TASK = 4, 5
PAPER_TASKS = (LOCOMOTION_TASK, MANIPULATION_TASK, LOCO_MANIPULATION_TASK)
TASK_NAMES = {LOCOMOTION_TASK: "LOCOMOTION", MANIPULATION_TASK: "MANIPULATION",
              LOCO_MANIPULATION_TASK: "LOCO_MANIPULATION",
              PICK_RELOCATE_PLACE_TASK: "PICK_RELOCATE_PLACE", DUAL_ARM_TASK: "DUAL_ARM_MANIPULATION"}


@dataclass(order=True, frozen=True)
class _Grounding:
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
class TaskGoal:
    """A task, as the PlanTask action's goal gives it (weights: 0 = the default)."""
    task: int
    start: ContactState
    target_support: str = ""
    target_rotation_index: int = 0
    target_end_effector: str = ""
    object_id: str = ""
    grasp_interface: str = ""
    place_support: str = ""
    place_rotation_index: int = 0
    end_effector: str = ""
    # DUAL_ARM_MANIPULATION's second object, moved by the other arm at the same time.
    second_object_id: str = ""
    second_grasp_interface: str = ""
    second_place_support: str = ""
    second_place_rotation_index: int = 0
    w_vertex: float = 0.0
    w_edge: float = 0.0
    w_locomotion: float = 0.0
    w_manipulation: float = 0.0
    max_planning_time: float = 0.0
    seed: int = 0
    max_alternatives: int = 0
    include_graph: bool = False  # record the locomotion graph (TaskResult.graph)
    # The fraction of every limit to keep free, in [0, 0.5); None = the path options' margin.
    margin: float | None = None


@dataclass
class TaskOptions:
    """Defaults and fixed settings of the contact-planning layer."""
    path: PathOptions = field(default_factory=PathOptions)
    locomotion: LocomotionOptions = field(default_factory=LocomotionOptions)
    w_locomotion: float = 1.0
    w_manipulation: float = 1.0
    max_planning_time: float = 30.0  # s, for a goal that gives 0
    latch_duration: float = 2.0  # s the robot rests while an SI latches or unlatches
    # s the robot rests at latched-ready before a latch command: a robot whose model is not
    # exact lags its reference a little, and a latch closes only on an SI at rest (the
    # validator's rest_velocity_tolerance, 1e-3 rad/s). 0.5 s is about two time constants of
    # the validator controller's slowest pole (0.26 s); D4 with the plant 5 % heavier still
    # moved at 1.4e-3 rad/s after 0.25 s. 0 = latch as the motion ends.
    settle_time: float = 0.5
    # Loco-manipulation: once a plan of eq. 2 cost C is found, the search goes on only with
    # groundings whose lower bound is below C / (1 + optimality_gap): 0 = until nothing left
    # can beat the best plan at all; inf = the first plan found (the paper's loop). The
    # default, 1, goes on while a grounding could halve the cost: the static bound of c_m
    # is well below the planned c_m, so 0 tries many groundings that cannot win.
    optimality_gap: float = 1.0

    def __post_init__(self) -> None:
        if min(self.w_locomotion, self.w_manipulation) < 0 or self.max_planning_time <= 0 \
                or self.latch_duration <= 0:
            raise ValueError("weights must be >= 0, max_planning_time and latch_duration > 0")
        if not 0 <= self.settle_time <= 60:
            raise ValueError("settle_time must be in [0, 60] s")
        if not self.optimality_gap >= 0:
            raise ValueError("optimality_gap must be >= 0 (inf: the first plan found)")


@dataclass
class TaskResult:
    plan: TaskPlan
    alternatives: list[TaskPlan]
    graph_nodes: int
    candidates: int
    attempts: list[str] = field(default_factory=list)  # what validation tried, in order
    violations: list = field(default_factory=list)  # the last failed validation's
    validation_time: float = 0.0
    # One per alternative: True only where the validator passed that plan. Empty = none
    # of them was validated.
    alternatives_validated: list[bool] = field(default_factory=list)
    graph: SearchGraph | None = None  # when the goal's include_graph: the locomotion graph
    # When validation measured it: the plan's robustness (the largest model uncertainty it
    # stays valid under, a fraction) and the limit that binds first.
    robustness: tuple[float, str] | None = None

    def alternative_flags(self) -> list[bool]:
        """``alternatives_validated`` with one entry per alternative."""
        flags = list(self.alternatives_validated)
        return flags + [False] * (len(self.alternatives) - len(flags))


class TaskPlanner:
    """Plans tasks in one scene. Not thread-safe: one planner per thread."""

    def __init__(self, scene, options: TaskOptions) -> None:
        self.scene = scene
        self.robot = scene.robot
        self.options = options
        self.paths = PathPlanner(scene, options.path)
        self.manipulation = ManipulationPlanner(self.paths)
        # One path planner per margin a goal asks for (each keeps its contexts' caches).
        self._path_planners: dict[float, PathPlanner] = {options.path.margin: self.paths}

    # --- checks --------------------------------------------------------------------------

    def check_goal(self, goal: TaskGoal) -> Outcome[TaskGoal]:
        """The goal with defaults filled in, or INVALID_GOAL / an UNKNOWN_* code."""
        if goal.task not in TASK_NAMES:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "task must be " + ", ".join(f"{n} ({k})" for k, n in
                                                               TASK_NAMES.items())
                                   + f", not {goal.task}.")
        for name in ("target_rotation_index", "place_rotation_index",
                     "second_place_rotation_index"):
            if getattr(goal, name) not in (0, *ROTATION_INDICES):
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       f"{name} must be 0 (any) or 1..4, not {getattr(goal, name)}.")
        for name in ("w_vertex", "w_edge", "w_locomotion", "w_manipulation", "max_planning_time"):
            value = getattr(goal, name)
            if not math.isfinite(value) or value < 0:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       f"{name} must be a finite number >= 0, not {value}.")
        if goal.max_alternatives < 0:
            return Outcome.failure(ErrorCode.INVALID_GOAL, "max_alternatives must be >= 0.")
        if goal.margin is not None and margin_error(goal.margin):
            return Outcome.failure(ErrorCode.INVALID_GOAL, margin_error(goal.margin))
        goal = copy.copy(goal)
        if goal.margin is None:
            goal.margin = self.options.path.margin
        locomotion = self.options.locomotion
        goal.w_vertex = goal.w_vertex or locomotion.w_vertex
        goal.w_edge = goal.w_edge or locomotion.w_edge
        goal.w_locomotion = goal.w_locomotion or self.options.w_locomotion
        goal.w_manipulation = goal.w_manipulation or self.options.w_manipulation
        goal.max_planning_time = goal.max_planning_time or self.options.max_planning_time
        ees = self.robot.end_effectors
        for name in ("target_end_effector", "end_effector"):
            ee = getattr(goal, name)
            if ee and ee not in ees:
                return Outcome.failure(ErrorCode.UNKNOWN_END_EFFECTOR,
                                       f"{self.robot.name} has no end effector {ee!r} (it has "
                                       f"{', '.join(ees)}).")
        if goal.task == LOCOMOTION_TASK:
            if goal.target_support not in self.scene.supports:
                return Outcome.failure(ErrorCode.UNKNOWN_SUPPORT,
                                       f"No support {goal.target_support!r} in the scene "
                                       f"{self.scene.name}." if goal.target_support else
                                       "A locomotion goal needs a target_support.")
            if goal.target_end_effector and not ees[goal.target_end_effector].groundable:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       f"{goal.target_end_effector} cannot stand on a support.")
            occupant = goal.start.occupant(goal.target_support)
            if occupant and occupant not in ees:
                return Outcome.failure(ErrorCode.TARGET_OCCUPIED,
                                       f"The support {goal.target_support} is already latched to "
                                       f"{occupant}.")
        else:
            if not goal.object_id or not goal.place_support:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       "A manipulation goal needs object_id and place_support.")
        checked = self.paths.check_state(goal.start)
        if not checked.ok:
            return checked
        return Outcome.success(goal)

    # --- planning ------------------------------------------------------------------------

    def plan(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
        checked = self.check_goal(goal)
        if not checked.ok:
            return checked
        goal = checked.value
        self._use_margin(goal.margin)
        self.paths.blocked = None
        outcome = self._plan_checked(goal, progress)
        if outcome.ok:
            for plan in (outcome.value.plan, *outcome.value.alternatives):
                plan.margin = goal.margin
            return outcome
        return refused_for_margin(outcome, goal.margin, self.paths.blocked)

    def _use_margin(self, margin: float) -> None:
        """Plan the next motions with the path planner of ``margin``."""
        if margin not in self._path_planners:
            self._path_planners[margin] = PathPlanner(
                self.scene, dataclasses.replace(self.options.path, margin=margin))
        if self.paths is not self._path_planners[margin]:
            self.paths = self._path_planners[margin]
            self.manipulation = ManipulationPlanner(self.paths)

    def _plan_checked(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
        done = self._already_done(goal)
        if done:
            return Outcome(ErrorCode.SUCCESS, done, self._empty_result(goal))
        # The modes beyond the paper build on this planner's parts (imported here: they
        # import this module).
        if goal.task in PAPER_TASKS and \
                not self.robot.end_effectors[goal.start.grounded_end_effector].groundable:
            from locoman_planner.contact.step_off import plan_from_carrying_base
            return plan_from_carrying_base(self, goal, progress)
        if goal.task == LOCOMOTION_TASK:
            return self._locomotion(goal, progress)
        if goal.task == MANIPULATION_TASK:
            return self._manipulation(goal, progress)
        if goal.task == PICK_RELOCATE_PLACE_TASK:
            from locoman_planner.contact.carry import plan_pick_relocate_place
            return plan_pick_relocate_place(self, goal, progress)
        if goal.task == DUAL_ARM_TASK:
            from locoman_planner.contact.dual_arm import plan_dual_arm
            return plan_dual_arm(self, goal, progress)
        return self._loco_manipulation(goal, progress)

    # --- a goal the start already meets ------------------------------------------------

    def _already_done(self, goal: TaskGoal) -> str:
        """Why the (checked) start already meets the goal, or "" if it does not: a
        locomotion to the support it stands on, with the grounded end effector (or any)
        and the rotation index it stands with (or any); a manipulation or
        loco-manipulation of an object already latched to its place support with the
        place rotation index (or any). The answer is then SUCCESS with an empty plan
        (``_empty_result``), not INVALID_GOAL: a campaign runner that sends one task after
        another can go on, and the empty plan validates (the validator simulates its one
        point held still). Anything else to do, such as turning an object on its support
        or standing there on the other end effector, is planned as usual."""
        start = goal.start
        if goal.task == LOCOMOTION_TASK:
            if start.base_support == goal.target_support \
                    and goal.target_end_effector in ("", start.grounded_end_effector) \
                    and goal.target_rotation_index in (0, start.base_rotation_index):
                return (f"Nothing to do: {start.grounded_end_effector} already stands on "
                        f"{goal.target_support} (rotation index {start.base_rotation_index}); "
                        "the plan is empty.")
            return ""
        moves = [(goal.object_id, goal.place_support, goal.place_rotation_index,
                  goal.grasp_interface)]
        if goal.task == DUAL_ARM_TASK:
            moves.append((goal.second_object_id, goal.second_place_support,
                          goal.second_place_rotation_index, goal.second_grasp_interface))
        placed = []
        for object_id, place_support, place_rotation_index, grasp_interface in moves:
            latch = start.object_latches.get(object_id)
            obj = self.scene.objects.get(object_id)
            if latch is None or obj is None or latch.support != place_support \
                    or place_rotation_index not in (0, latch.rotation_index) \
                    or (grasp_interface and grasp_interface not in obj.interfaces):
                return ""  # (an unknown grasp SI is reported as usual)
            placed.append(f"{object_id} is already on {place_support} (rotation index "
                          f"{latch.rotation_index})")
        return f"Nothing to do: {' and '.join(placed)}; the plan is empty."

    def _empty_result(self, goal: TaskGoal) -> TaskResult:
        """The plan of doing nothing: no steps, no latch commands, and a trajectory of one
        point, the start at rest at 0 s; cost and load ratios 0 (no step carries any)."""
        start = copy.deepcopy(goal.start)
        rest = np.zeros((1, self.robot.nq))
        trajectory = Trajectory(np.array([0.0]), start.q[None, :].copy(), rest, rest.copy())
        plan = TaskPlan(self.robot.name, self.scene.name, trajectory, [], [], start,
                        copy.deepcopy(start), 0.0, 0.0, 0.0, {"steps": 0, "empty": True},
                        start.latched_pairs(latched_end_effectors(self.paths, start)))
        return TaskResult(plan, [], 1 if goal.task == LOCOMOTION_TASK else 0, 0)

    def _locomotion_options(self, goal: TaskGoal) -> LocomotionOptions:
        """The locomotion options with the goal's weights."""
        return dataclasses.replace(self.options.locomotion, w_vertex=goal.w_vertex,
                                   w_edge=goal.w_edge)

    def _locomotion_planner(self, goal: TaskGoal, step_cache: dict | None = None
                            ) -> LocomotionPlanner:
        return LocomotionPlanner(self.paths, self._locomotion_options(goal), step_cache)

    def _free_end_effector_latch(self, state: ContactState) -> tuple[str, str, int]:
        """(end effector, support, rotation index) of the walker that steps first from
        ``state`` (the first groundable one not grounded, as the locomotion search takes
        it), with where it is latched ("", 0 if free); ("", "", 0) if there is none."""
        walker = next((e.id for e in self.robot.end_effectors.values()
                       if e.groundable and e.id != state.grounded_end_effector), "")
        if not walker:
            return "", "", 0
        interface, _, r = self.paths.leaving(state, walker, state.q)
        if interface in self.scene.supports:
            return walker, interface, r
        return walker, "", 0

    def _freed(self, state: ContactState, moving: str
               ) -> Outcome[tuple[ContactState, list[Release]]]:
        """``state`` once every latched SI that a motion of ``moving`` would drag is
        unlatched and retreated (contact/latches.py), and those releases."""
        return release_latches(self.paths, state, moving)

    def _walk(self, goal: TaskGoal, start: ContactState, target: str, end_effector: str,
              progress: Progress, step_cache: dict | None = None
              ) -> Outcome[tuple[LocomotionResult, list[Release]]]:
        """A walk (the goal's "walk" seed) from ``start`` until ``end_effector`` ("" = any)
        stands on ``target``, and the releases before it (what its first step would drag)."""
        walker, _, _ = self._free_end_effector_latch(start)
        freed = self._freed(start, walker)
        if not freed.ok:
            return freed
        start, releases = freed.value
        _, other_support, r = self._free_end_effector_latch(start)
        progress.stage = "locomotion search"
        walked = self._locomotion_planner(goal, step_cache).plan(
            start, target, 0, end_effector, seed_for(goal.seed, "walk"), progress,
            other_support, r)
        if not walked.ok:
            return walked
        return Outcome.success((walked.value, releases))

    def _locomotion(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
        progress.stage = "locomotion search"
        walker, _, _ = self._free_end_effector_latch(goal.start)
        freed = self._freed(goal.start, walker)
        if not freed.ok:
            return freed
        start, releases = freed.value
        _, support, r = self._free_end_effector_latch(start)
        graph = SearchGraph() if goal.include_graph else None
        walked = self._locomotion_planner(goal).plan(
            start, goal.target_support, goal.target_rotation_index, goal.target_end_effector,
            goal.seed, progress, support, r, graph=graph)
        if not walked.ok:
            return walked
        if graph is not None:
            graph.mark_walk(_grounding_of(start), walked.value.steps)
        builder = self._builder(goal.start)
        self._add_releases(builder, releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
        self._add_walk(builder, walked.value, 0)
        plan = builder.build(walked.value.end, walked.value.cost,
                             {"steps": len(walked.value.steps)})
        return Outcome.success(TaskResult(plan, [], walked.value.graph_nodes,
                                          progress.candidates_evaluated, graph=graph))

    def _manipulation(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
        progress.stage = "manipulation candidates"
        task = Task(goal.object_id, goal.place_support, goal.grasp_interface,
                    goal.place_rotation_index, goal.end_effector)
        moving = self.manipulation.check(goal.start, task)
        if not moving.ok:
            return moving
        freed = self._freed(goal.start, moving.value)
        if not freed.ok:
            return freed
        start, releases = freed.value
        results = self._manipulate(start, task, goal, progress, goal.max_alternatives + 1)
        if not results.ok:
            return results
        plans = []
        for result in results.value:
            builder = self._builder(goal.start)
            cost = goal.w_manipulation * result.cost
            self._add_releases(builder, releases, MANIPULATION, 0, start.grounded_end_effector)
            self._add_manipulation(builder, start, result, 0, cost)
            plans.append(builder.build(result.end, cost, self._notes(result)))
        return Outcome.success(TaskResult(plans[0], plans[1:], 0, progress.candidates_evaluated))

    def _manipulate(self, state: ContactState, task: Task, goal: TaskGoal, progress: Progress,
                    wanted: int, below: float | None = None) -> Outcome[list[ManipulationResult]]:
        """Up to ``wanted`` full manipulation plans from ``state``, cheapest first; with
        ``below``, only candidates whose bound of c_m is below it are planned."""
        moving = self.manipulation.check(state, task)
        if not moving.ok:
            return moving
        candidates, failures = self.manipulation.candidates(state, task, moving.value, progress)
        if progress.should_stop():
            return progress.stopped()
        results = []
        for candidate in candidates:
            if progress.should_stop() or (results and progress.done_improving()):
                break
            if results and len(results) >= wanted and candidate.bound >= results[-1].cost:
                break
            if below is not None and candidate.bound >= below:
                break
            outcome = self.manipulation.plan(state, task, moving.value, candidate, goal.seed,
                                             progress)
            if not outcome.ok:
                if outcome.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                    break
                failures.append(outcome)
                continue
            results.append(outcome.value)
            results.sort(key=lambda r: r.cost)
            progress.best_cost = results[0].cost * goal.w_manipulation
        if not results:
            if progress.should_stop():
                return progress.stopped()
            return _explain(failures, task, self.scene)
        return Outcome.success(results[:wanted])

    def _loco_manipulation(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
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
        checked = self.manipulation.check(goal.start, task)
        if not checked.ok and checked.code not in (ErrorCode.INVALID_GOAL,):
            return checked
        progress.stage = "manipulation candidates"
        queue = self._base_candidates(goal, task)
        if not queue:
            return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                                   f"No support lets {self.robot.name} reach both "
                                   f"{goal.object_id} and {goal.place_support} within the limits.")
        failures: list[Outcome] = []
        graph_nodes, best, feasible = 0, None, 0
        walk_start: Outcome | None = None  # the start freed for walking, once needed
        groundings: dict[str, set] = {}  # base -> its feasible (end effector, r_b)
        tried: dict[str, set] = {}  # base -> groundings stood on or found unreachable
        steps: dict = {}  # the walks' planned steps, shared (one walk seed for all bases)
        graph = SearchGraph() if goal.include_graph else None  # shared by every walk
        while queue:
            if best is not None and progress.done_improving():
                break
            if progress.should_stop():
                return progress.stopped()
            entry = heapq.heappop(queue)
            if best is not None and entry.key >= best[0] / (1.0 + self.options.optimality_gap):
                break  # nothing left can beat the best plan found (by more than the gap)
            if entry.bound is None:  # cost its manipulation: IK at grasp and place
                progress.stage = "manipulation candidates"
                bound = self._grounding_bound(goal, task, entry, progress)
                if bound is not None:
                    feasible += 1
                    groundings.setdefault(entry.support, set()).add(
                        (entry.end_effector, entry.rotation_index))
                    heapq.heappush(queue, dataclasses.replace(
                        entry, key=entry.key + goal.w_manipulation * bound, bound=bound))
                continue
            done = tried.setdefault(entry.support, set())
            if (entry.end_effector, entry.rotation_index) in done:
                continue
            start, walked, pre_releases = goal.start, None, []
            if entry.support != start.base_support:
                if walk_start is None:
                    walker, _, _ = self._free_end_effector_latch(goal.start)
                    walk_start = self._freed(goal.start, walker)
                if not walk_start.ok:
                    failures.append(walk_start)
                    continue
                start, pre_releases = walk_start.value
                progress.stage = "locomotion search"
                _, support, r = self._free_end_effector_latch(start)
                wanted = groundings[entry.support] - done
                walked = self._locomotion_planner(goal, steps).plan(
                    start, entry.support, 0, "", seed_for(goal.seed, "walk"),
                    progress, support, r, groundings=wanted, graph=graph)
                if not walked.ok:
                    if walked.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                        if best is not None:
                            break
                        return walked
                    failures.append(walked)
                    done |= wanted
                    continue
                graph_nodes += walked.value.graph_nodes
                start = walked.value.end
            done.add((start.grounded_end_effector, start.base_rotation_index))
            progress.stage = "manipulation planning"
            # A walk leaves its trailing end effector latched: unlatch whatever the
            # manipulation would drag before it starts.
            moving = self.manipulation.check(start, task)
            freed = self._freed(start, moving.value) if moving.ok else moving
            if not freed.ok:
                failures.append(freed)
                continue
            start, releases = freed.value
            below = None if best is None or not goal.w_manipulation else \
                (best[0] / (1.0 + self.options.optimality_gap)
                 - goal.w_locomotion * entry.c_l) / goal.w_manipulation
            moved = self._manipulate(start, task, goal, progress, goal.max_alternatives + 1, below)
            if not moved.ok:
                if moved.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                    if best is not None:
                        break
                    return moved
                failures.append(moved)
                continue
            cost = goal.w_locomotion * entry.c_l + goal.w_manipulation * moved.value[0].cost
            if best is None or cost < best[0]:
                best = (cost, entry.support, start, walked, moved.value, pre_releases, releases)
                progress.best_cost = cost
        if best is not None:
            _, base, start, walked, results, pre_releases, releases = best
            result = self._loco_manipulation_result(goal, task, base, start, walked, results,
                                                    graph_nodes, progress, pre_releases, releases)
            if graph is not None and walked is not None:
                graph.mark_walk(_grounding_of(walk_start.value[0]), walked.value.steps)
            result.graph = graph
            return Outcome.success(result)
        if not feasible and not failures:
            return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                                   f"No support lets {self.robot.name} reach both "
                                   f"{goal.object_id} and {goal.place_support} within the limits.")
        return _explain(failures, task, self.scene)

    def _loco_manipulation_result(self, goal, task, base, start, walked, results, graph_nodes,
                                  progress, pre_releases=(), releases=()) -> TaskResult:
        plans = []
        b_start = self.scene.supports[goal.start.base_support].pose.translation
        c_l = self._c_l(goal, task, base, b_start)
        for result in results:
            builder = self._builder(goal.start)
            index = 0
            if walked is not None:
                self._add_releases(builder, pre_releases, LOCOMOTION, 0,
                                   goal.start.grounded_end_effector)
                # Eq. 2 costs the relocation as a whole: w_l c_l(b) goes on the step that
                # arrives on b; the search's own step costs are not part of this plan's cost.
                costs = [0.0] * len(walked.value.steps)
                costs[-1] = goal.w_locomotion * c_l
                index = self._add_walk(builder, walked.value, 0, costs)
            manipulation_cost = goal.w_manipulation * result.cost
            self._add_releases(builder, releases, MANIPULATION, index, start.grounded_end_effector)
            self._add_manipulation(builder, start, result, index, manipulation_cost)
            notes = self._notes(result)
            notes.update(steps=len(walked.value.steps) if walked else 0, base=base,
                         base_rotation_index=start.base_rotation_index)
            plans.append(builder.build(result.end, goal.w_locomotion * c_l + manipulation_cost,
                                       notes))
        return TaskResult(plans[0], plans[1:], graph_nodes, progress.candidates_evaluated)

    def _c_l(self, goal: TaskGoal, task: Task, base: str, b_start: np.ndarray) -> float:
        """c_l(b) = |b - b_start| / |sigma_m - b_start|, sigma_m between pick and place."""
        scene = self.scene
        pick = scene.object_pose(task.object_id, goal.start.object_latches[task.object_id]).translation
        place = scene.supports[task.place_support].pose.translation
        sigma = (pick + place) / 2
        b = scene.supports[base].pose.translation
        return float(np.linalg.norm(b - b_start) / max(np.linalg.norm(sigma - b_start), 1e-9))

    def _base_candidates(self, goal: TaskGoal, task: Task) -> list[_Grounding]:
        """A heap of the groundings (base support, r_b, grounded end effector) whose
        manipulator reaches both the object and the place, each with the cheap bound
        w_l c_l(b) of eq. 2; ties go to the base nearer the object and the place. No IK."""
        scene = self.scene
        start = goal.start
        latch = start.object_latches.get(task.object_id)
        if latch is None:
            return []
        pick = scene.object_pose(task.object_id, latch).translation
        place = scene.supports[task.place_support].pose.translation
        b_start = scene.supports[start.base_support].pose.translation
        walkers = [e.id for e in self.robot.end_effectors.values() if e.groundable]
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
                        self.robot.rooted(ee), self.robot.end_effectors[manipulator].interface_link)
                distance = max(np.linalg.norm(pick - position), np.linalg.norm(place - position))
                if distance > reach[ee, manipulator]:
                    continue
                c_l = self._c_l(goal, task, support.id, b_start)
                for r_b in ROTATION_INDICES:
                    is_start = support.id == start.base_support and ee == start.grounded_end_effector
                    if support.id == start.base_support and not is_start:
                        continue
                    if is_start and r_b != start.base_rotation_index:
                        continue
                    queue.append(_Grounding(goal.w_locomotion * c_l, float(distance), support.id,
                                            r_b, ee, manipulator, c_l, is_start))
        heapq.heapify(queue)
        return queue

    def _grounding_bound(self, goal: TaskGoal, task: Task, entry: _Grounding,
                         progress: Progress) -> float | None:
        """The static bound of the best manipulation candidate standing as ``entry`` says
        (the robot at home there, or as it starts on its own base), None if there is none."""
        state = copy.copy(goal.start)
        if not entry.is_start:
            state.grounded_end_effector, state.base_support = entry.end_effector, entry.support
            state.base_rotation_index = entry.rotation_index
            state.q = self.robot.home.copy()
            if not self.paths.check_state(state).ok:
                return None
        sub = Task(task.object_id, task.place_support, task.grasp_interface,
                   task.place_rotation_index, entry.manipulator)
        if not self.manipulation.check(state, sub).ok:
            return None
        candidates, _ = self.manipulation.candidates(state, sub, entry.manipulator, progress)
        return candidates[0].bound if candidates else None

    # --- assembling plans ------------------------------------------------------------------

    def _builder(self, start: ContactState) -> PlanBuilder:
        return PlanBuilder(self.robot.name, self.scene.name, start,
                           self.options.path.timing.sample_period, self.options.latch_duration,
                           self.robot, latched_end_effectors(self.paths, start),
                           frozenset(self.scene.supports), self.options.settle_time)

    @staticmethod
    def _add_releases(builder: PlanBuilder, releases: list[Release], phase: int, index: int,
                      grounded: str) -> None:
        """Unlatch every released SI, then retreat each end effector from its support."""
        for release in releases:
            latch = release.latch
            builder.latch(latch.end_effector, latch.support, latch.rotation_index, False, phase,
                          index, grounded, latch.end_effector)
        for release in releases:
            builder.motion(release.retreat, phase, index, grounded)

    def _add_walk(self, builder: PlanBuilder, walked: LocomotionResult, index: int,
                  costs: list[float] | None = None) -> int:
        """Append the walk; each step's cost (default: its search cost) on its transfer."""
        for k, step in enumerate(walked.steps):
            if step.from_support:
                builder.latch(step.moving, step.from_support, step.from_rotation_index, False,
                              LOCOMOTION, index, step.grounded, step.moving)
            builder.motion(step.path, LOCOMOTION, index, step.grounded,
                           step.cost if costs is None else costs[k])
            builder.latch(step.moving, step.to_support, step.rotation_index, True, LOCOMOTION,
                          index, step.grounded, step.moving)
            index += 1
        return index

    def _add_manipulation(self, builder: PlanBuilder, start: ContactState,
                          result: ManipulationResult, index: int, cost: float) -> None:
        """Append the pick, carry and release; ``cost`` (w_m c_m) goes on the segment where
        c_m, the largest torque ratio of the three motions, occurs (the first such)."""
        candidate: Candidate = result.candidate
        motions = [result.pick, result.carry, result.release]
        where = next((m, k) for m, motion in enumerate(motions)
                     for k, segment in enumerate(motion.segments)
                     if segment.max_torque_ratio == result.cost)

        def share(m: int) -> dict:
            return {"cost": cost if where[0] == m else 0.0,
                    "cost_segment": where[1] if where[0] == m else None}

        grounded = start.grounded_end_effector
        moving = result.pick.moving_end_effector
        interface, _, r = self.paths.leaving(start, moving, start.q)
        if interface:
            builder.latch(moving, interface, r, False, MANIPULATION, index, grounded, moving)
        builder.motion(result.pick, MANIPULATION, index, grounded, **share(0))
        builder.latch(moving, candidate.grasp_interface, candidate.tip_rotation_index, True,
                      MANIPULATION, index, grounded, moving)
        builder.latch(result.object_start.interface, result.object_start.support,
                      result.object_start.rotation_index, False, MANIPULATION, index + 1,
                      grounded, moving)
        builder.motion(result.carry, MANIPULATION, index + 1, grounded, **share(1))
        builder.latch(candidate.place_interface, result.place_support,
                      candidate.place_rotation_index, True, MANIPULATION, index + 1, grounded, moving)
        builder.latch(moving, candidate.grasp_interface, candidate.tip_rotation_index, False,
                      MANIPULATION, index + 1, grounded, moving)
        builder.motion(result.release, MANIPULATION, index + 1, grounded, **share(2))

    @staticmethod
    def _notes(result: ManipulationResult) -> dict:
        c = result.candidate
        return {"grasp_interface": c.grasp_interface, "tip_rotation_index": c.tip_rotation_index,
                "place_interface": c.place_interface, "place_rotation_index": c.place_rotation_index,
                "manipulation_cost": result.cost}


def _grounding_of(state: ContactState) -> tuple[str, str, int]:
    return state.grounded_end_effector, state.base_support, state.base_rotation_index


def _explain(failures: list[Outcome], task: Task, scene) -> Outcome:
    """One failure that says why no candidate worked, the most telling first."""
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No way to move {task.object_id} to {task.place_support}.")
    codes = [f.code for f in failures]
    for code in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.TARGET_IN_COLLISION, ErrorCode.NO_PATH,
                 ErrorCode.NO_CONTACT_SEQUENCE, ErrorCode.NO_IK_SOLUTION):
        if code in codes:
            failure = failures[codes.index(code)]
            if code == ErrorCode.PAYLOAD_TOO_HEAVY and not all(
                    c in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT,
                          ErrorCode.NO_IK_SOLUTION) for c in codes):
                continue
            if code == ErrorCode.PAYLOAD_TOO_HEAVY and "too heavy" not in failure.message:
                return Outcome.failure(code, f"{task.object_id} is too heavy: even the best "
                                             f"grasp breaks a limit. {failure.message}")
            return Outcome.failure(code, failure.message)
    return Outcome.failure(failures[0].code, failures[0].message)
