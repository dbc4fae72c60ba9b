"""The contact-planning layer: a task in, a whole executable plan out.

``TaskPlanner`` checks a goal, answers one its start already meets with an empty plan, and
hands the rest to its task kind (contact/task_kinds.py): LOCOMOTION walks to a support;
MANIPULATION moves an object without relocating; LOCO_MANIPULATION chooses the base and
the grasp of the paper's eq. 2 and puts the walk and the manipulation on one timeline;
beyond the paper, PICK_RELOCATE_PLACE carries the object while walking and
DUAL_ARM_MANIPULATION moves two objects with two arms. A paper task from a start on a
carrying base steps off it first (contact/step_off.py).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.spatial import ROTATION_INDICES
from locoman_planner.contact.goal import (
    DUAL_ARM_TASK,
    LOCO_MANIPULATION_TASK,
    LOCOMOTION_TASK,
    MANIPULATION_TASK,
    PICK_RELOCATE_PLACE_TASK,
    RECONFIGURE_TASK,
    TaskGoal,
    TaskOptions,
    TaskResult,
)
from locoman_planner.contact.latches import latched_end_effectors
from locoman_planner.contact.manipulation import ManipulationPlanner
from locoman_planner.contact.plan import TaskPlan
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services
from locoman_planner.contact.task_kinds import TASK_KINDS, plan_kind
from locoman_planner.motion.margin import margin_error, refused_for_margin
from locoman_planner.motion.path_planner import PathPlanner
from locoman_planner.motion.timing import Trajectory

# The goal's types and the kinds' numbers are contact/goal.py's; the nodes, bench and tests
# import them here, with the planner.
__all__ = ["DUAL_ARM_TASK", "LOCO_MANIPULATION_TASK", "LOCOMOTION_TASK", "MANIPULATION_TASK",
           "PICK_RELOCATE_PLACE_TASK", "TaskGoal", "TaskOptions", "TaskPlanner", "TaskResult"]

log = logging.getLogger(__name__)


class TaskPlanner:
    """Plans tasks in one scene. Not thread-safe: one planner per thread."""

    def __init__(self, scene: Scene, options: TaskOptions) -> None:
        self.scene = scene
        self.robot = scene.robot
        self.options = options
        self.paths = PathPlanner(scene, options.path)
        self.manipulation = ManipulationPlanner(self.paths)
        # One path planner per margin a goal asks for (each keeps its contexts' caches).
        self._path_planners: dict[float, PathPlanner] = {options.path.margin: self.paths}

    def services(self) -> Services:
        """What the task kinds plan with: this planner's scene and options, and the path
        and manipulation planners of the margin last planned with."""
        return Services(self.scene, self.options, self.paths, self.manipulation)

    # --- checks --------------------------------------------------------------------------

    def check_goal(self, goal: TaskGoal) -> Outcome[TaskGoal]:
        """The goal with defaults filled in, or INVALID_GOAL / an UNKNOWN_* code."""
        if goal.task not in TASK_KINDS:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "task must be " + ", ".join(f"{kind.name} ({k})" for k, kind
                                                               in TASK_KINDS.items())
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
        elif goal.task != RECONFIGURE_TASK:  # contact/reconfigure.py checks its own
            if not goal.object_id or not goal.place_support:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       "A manipulation goal needs object_id and place_support.")
        checked = self.paths.check_state(goal.start)
        if not checked.ok:
            return checked
        return Outcome.success(goal)

    # --- planning ------------------------------------------------------------------------

    def plan(self, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
        """The plan of ``goal`` (with up to ``max_alternatives`` others), kept to the goal's
        margin; or why there is none, in errors.py's codes."""
        checked = self.check_goal(goal)
        if not checked.ok:
            return checked
        goal = checked.value
        self._use_margin(goal.margin)
        self.paths.blocked = None
        log.info("planning task %d in %s from %s on %s (seed %d, margin %g)", goal.task,
                 self.scene.name, goal.start.grounded_end_effector, goal.start.base_support,
                 goal.seed, goal.margin)
        outcome = self._plan_checked(goal, progress)
        if outcome.ok:
            for plan in (outcome.value.plan, *outcome.value.alternatives):
                plan.margin = goal.margin
            log.info("planned task %d: cost %.3f, %d steps, %.1f s of motion", goal.task,
                     outcome.value.plan.cost, len(outcome.value.plan.steps),
                     outcome.value.plan.trajectory.duration)
            return outcome
        refused = refused_for_margin(outcome, goal.margin, self.paths.blocked)
        log.info("no plan for task %d: %s: %s", goal.task, refused.code.name, refused.message)
        return refused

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
        return plan_kind(self.services(), goal, progress, self.plan)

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
