"""What every task kind plans with, and how a kind registers itself (``TaskKind``).

``Services`` holds what the kinds share for one goal: the scene, the layer's options, the
path and manipulation planners of the goal's margin, and the walks planned with them. The
builders below put what the kinds planned on one plan's timeline: the releases before a
motion, a walk, a manipulation; ``joined`` puts a plan before each plan of a result. The
kinds themselves are contact/locomotion_task.py, manipulation_task.py,
loco_manipulation.py, pick_relocate_place.py, dual_arm.py and step_off.py; their table is
contact/task_kinds.py.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from locoman_common.errors import Outcome
from locoman_common.scene import Scene
from locoman_common.state import ContactState
from locoman_planner.contact.goal import TaskGoal, TaskOptions, TaskResult
from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.latches import Release, latched_end_effectors, release_latches
from locoman_planner.contact.locomotion import (
    LocomotionOptions,
    LocomotionPlanner,
    LocomotionResult,
)
from locoman_planner.contact.manipulation import Candidate, ManipulationPlanner, ManipulationResult
from locoman_planner.contact.plan import (
    LOCOMOTION,
    MANIPULATION,
    PlanBuilder,
    TaskPlan,
    concatenated,
)
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.model.robot import Robot
from locoman_planner.motion.path_planner import PathPlanner, PlannedPath


@dataclass(frozen=True)
class Services:
    """The planners of one goal (``paths`` and ``manipulation`` those of its margin), and
    the walks planned with them. Built by ``TaskPlanner.services``."""
    scene: Scene
    options: TaskOptions
    paths: PathPlanner
    manipulation: ManipulationPlanner

    @property
    def robot(self) -> Robot:
        return self.scene.robot

    def builder(self, start: ContactState) -> PlanBuilder:
        """An empty plan from ``start``, timed by the options (sample period, latch rest,
        settle time)."""
        return PlanBuilder(self.robot.name, self.scene.name, start,
                           self.options.path.timing.sample_period, self.options.latch_duration,
                           self.robot, latched_end_effectors(self.paths, start),
                           frozenset(self.scene.supports), self.options.settle_time)

    # --- walks ---------------------------------------------------------------------------

    def locomotion_options(self, goal: TaskGoal) -> LocomotionOptions:
        """The locomotion options with the goal's weights."""
        return dataclasses.replace(self.options.locomotion, w_vertex=goal.w_vertex,
                                   w_edge=goal.w_edge)

    def locomotion_planner(self, goal: TaskGoal, step_cache: dict | None = None
                           ) -> LocomotionPlanner:
        return LocomotionPlanner(self.paths, self.locomotion_options(goal), step_cache)

    def free_end_effector_latch(self, state: ContactState) -> tuple[str, str, int]:
        """(end effector, support, rotation index) of the walker that steps first from
        ``state`` (the first groundable one not grounded, as the locomotion search takes
        it), with where it is latched ("", 0 if free); ("", "", 0) if there is none."""
        walker = next((e.id for e in self.robot.end_effectors.values()
                       if e.groundable and e.id != state.grounded_end_effector), "")
        if not walker:
            return "", "", 0
        interface, _, r = self.paths.leaving(state, walker, state.q)
        if interface in self.scene.supports and interface not in self.scene.parked_interfaces():
            return walker, interface, r
        return walker, "", 0  # free, or at a parked module's SI: latched to nothing

    def freed(self, state: ContactState, moving: str
              ) -> Outcome[tuple[ContactState, list[Release]]]:
        """``state`` once every latched SI that a motion of ``moving`` would drag is
        unlatched and retreated (contact/latches.py), and those releases."""
        return release_latches(self.paths, state, moving)

    def freed_for_walking(self, state: ContactState
                          ) -> Outcome[tuple[ContactState, list[Release]]]:
        """``state`` once what the walk's first step would drag is released, and those
        releases."""
        walker, _, _ = self.free_end_effector_latch(state)
        return self.freed(state, walker)

    def walk_from(self, goal: TaskGoal, start: ContactState, target: str, seed: int,
                  progress: Progress, target_rotation_index: int = 0,
                  target_end_effector: str = "", step_cache: dict | None = None,
                  groundings: set[tuple[str, int]] | None = None,
                  graph: SearchGraph | None = None) -> Outcome[LocomotionResult]:
        """The locomotion search (``LocomotionPlanner.plan``, the goal's weights) from
        ``start``, freed for walking (``freed_for_walking``), to ``target``."""
        _, support, r = self.free_end_effector_latch(start)
        return self.locomotion_planner(goal, step_cache).plan(
            start, target, target_rotation_index, target_end_effector, seed, progress,
            support, r, groundings=groundings, graph=graph)

    def walk(self, goal: TaskGoal, start: ContactState, target: str, end_effector: str,
             progress: Progress, step_cache: dict | None = None
             ) -> Outcome[tuple[LocomotionResult, list[Release]]]:
        """A walk (the goal's "walk" seed) from ``start`` until ``end_effector`` ("" = any)
        stands on ``target``, and the releases before it (what its first step would drag)."""
        freed = self.freed_for_walking(start)
        if not freed.ok:
            return freed
        start, releases = freed.value
        progress.stage = "locomotion search"
        walked = self.walk_from(goal, start, target, seed_for(goal.seed, "walk"), progress,
                                target_end_effector=end_effector, step_cache=step_cache)
        if not walked.ok:
            return walked
        return Outcome.success((walked.value, releases))

    # --- builders ------------------------------------------------------------------------

    def add_manipulation(self, builder: PlanBuilder, start: ContactState,
                         result: ManipulationResult, index: int, cost: float) -> None:
        """Append the pick, carry and release; ``cost`` (w_m c_m) goes on the segment where
        c_m, the largest torque ratio of the three motions, occurs (the first such)."""
        candidate: Candidate = result.candidate
        shares = cost_shares([result.pick, result.carry, result.release], result.cost, cost)
        grounded = start.grounded_end_effector
        moving = result.pick.moving_end_effector
        interface, _, r = self.paths.leaving(start, moving, start.q)
        if interface:
            builder.latch(moving, interface, r, False, MANIPULATION, index, grounded, moving)
        builder.motion(result.pick, MANIPULATION, index, grounded, **shares[0])
        builder.latch(moving, candidate.grasp_interface, candidate.tip_rotation_index, True,
                      MANIPULATION, index, grounded, moving)
        builder.latch(result.object_start.interface, result.object_start.support,
                      result.object_start.rotation_index, False, MANIPULATION, index + 1,
                      grounded, moving)
        builder.motion(result.carry, MANIPULATION, index + 1, grounded, **shares[1])
        builder.latch(candidate.place_interface, result.place_support,
                      candidate.place_rotation_index, True, MANIPULATION, index + 1, grounded, moving)
        builder.latch(moving, candidate.grasp_interface, candidate.tip_rotation_index, False,
                      MANIPULATION, index + 1, grounded, moving)
        builder.motion(result.release, MANIPULATION, index + 1, grounded, **shares[2])


def add_releases(builder: PlanBuilder, releases: list[Release], phase: int, index: int,
                 grounded: str) -> None:
    """Unlatch every released SI, then retreat each end effector (and free mount) from its
    support."""
    for release in releases:
        latch = release.latch
        if latch is not None:
            builder.latch(latch.end_effector, latch.support, latch.rotation_index, False,
                          phase, index, grounded, latch.end_effector)
    for release in releases:
        builder.motion(release.retreat, phase, index, grounded)


def add_walk(builder: PlanBuilder, walked: LocomotionResult, index: int,
             costs: list[float] | None = None) -> int:
    """Append the walk from contact index ``index``; each step's cost (default: its search
    cost) on its transfer. The contact index after the walk."""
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


def cost_shares(motions: list[PlannedPath], c_m: float, cost: float) -> list[dict]:
    """For each of ``motions``, the cost arguments of its ``PlanBuilder.motion``: ``cost``
    (w_m c_m) on the segment where c_m, the largest torque ratio of them all, occurs (the
    first such), nothing on the others."""
    where = next((m, k) for m, motion in enumerate(motions)
                 for k, segment in enumerate(motion.segments)
                 if segment.max_torque_ratio == c_m)
    return [{"cost": cost if where[0] == m else 0.0,
             "cost_segment": where[1] if where[0] == m else None} for m in range(len(motions))]


def manipulation_notes(result: ManipulationResult) -> dict:
    """What a manipulation plan chose (TaskPlan.notes): the grasp, the place, c_m."""
    c = result.candidate
    return {"grasp_interface": c.grasp_interface, "tip_rotation_index": c.tip_rotation_index,
            "place_interface": c.place_interface, "place_rotation_index": c.place_rotation_index,
            "manipulation_cost": result.cost}


def joined(prefix: TaskPlan, rest: Outcome[TaskResult]) -> Outcome[TaskResult]:
    """``rest`` (a successful Outcome[TaskResult]) with ``prefix``, a step to the state
    ``rest`` starts from, before each plan on one timeline (plan.concatenated); that state
    counts as one graph node more."""
    result = rest.value
    return Outcome(rest.code, rest.message, dataclasses.replace(
        result, plan=concatenated(prefix, result.plan),
        alternatives=[concatenated(prefix, p) for p in result.alternatives],
        graph_nodes=result.graph_nodes + 1))


def grounding_of(state: ContactState) -> tuple[str, str, int]:
    """(grounded end effector, base support, rotation index): a node of the walk's graph."""
    return state.grounded_end_effector, state.base_support, state.base_rotation_index


KindPlan = Callable[[Services, TaskGoal, Progress], Outcome[TaskResult]]


@dataclass(frozen=True)
class TaskKind:
    """A task kind, as it registers itself in contact/task_kinds.py: its number
    (``TaskGoal.task``), its name (the PlanTask action's), and the plan of a goal checked by
    ``TaskPlanner.check_goal`` and not met at its start. ``steps_off_carrying_base``: the
    paper's tasks, planned from an end effector that walks; from a start on a carrying base
    the robot steps off it first (contact/step_off.py)."""
    task: int
    name: str
    plan: KindPlan
    steps_off_carrying_base: bool = False
