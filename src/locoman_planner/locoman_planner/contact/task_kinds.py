"""The table of task kinds that ``TaskPlanner`` dispatches on: each kind's module registers
itself by its ``KIND`` (services.TaskKind), and this module, which imports them all, is the
only one that knows them all. A new kind is a module with a ``KIND`` and a line here."""

from __future__ import annotations

from collections.abc import Callable

from locoman_common.errors import Outcome
from locoman_planner.contact import (
    dual_arm,
    loco_manipulation,
    locomotion_task,
    manipulation_task,
    pick_relocate_place,
    reconfigure,
)
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, TaskKind
from locoman_planner.contact.step_off import plan_from_carrying_base

# By number, in the order of the PlanTask action's constants (messages list them so).
TASK_KINDS: dict[int, TaskKind] = {kind.task: kind for kind in (
    locomotion_task.KIND, manipulation_task.KIND, loco_manipulation.KIND,
    pick_relocate_place.KIND, dual_arm.KIND, reconfigure.KIND)}


def plan_kind(services: Services, goal: TaskGoal, progress: Progress,
              plan_again: Callable[[TaskGoal, Progress], Outcome[TaskResult]]
              ) -> Outcome[TaskResult]:
    """The plan of a checked goal not met at its start, by its kind. A paper task from a
    start on a carrying base steps off it first, then is planned from there by
    ``plan_again`` (TaskPlanner.plan) as a goal of its own."""
    kind = TASK_KINDS[goal.task]
    if kind.steps_off_carrying_base and \
            not services.robot.end_effectors[goal.start.grounded_end_effector].groundable:
        return plan_from_carrying_base(services, goal, progress, plan_again)
    return kind.plan(services, goal, progress)
