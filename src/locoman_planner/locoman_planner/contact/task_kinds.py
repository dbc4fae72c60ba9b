"""The table of task kinds that ``TaskPlanner`` dispatches on: each kind's module registers
itself by its ``KIND`` (services.TaskKind), and this module, which imports them all, is the
only one that knows them all. A new kind is a module with a ``KIND`` and a line here."""

from __future__ import annotations

from locoman_planner.contact import (dual_arm, loco_manipulation, locomotion_task,
                                     manipulation_task, pick_relocate_place)
from locoman_planner.contact.services import TaskKind

# By number, in the order of the PlanTask action's constants (messages list them so).
TASK_KINDS: dict[int, TaskKind] = {kind.task: kind for kind in (
    locomotion_task.KIND, manipulation_task.KIND, loco_manipulation.KIND,
    pick_relocate_place.KIND, dual_arm.KIND)}
