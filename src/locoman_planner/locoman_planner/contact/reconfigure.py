"""RECONFIGURE (issue 26): a modular robot changes its assembly. The kinds of change, by
``TaskGoal.reconfiguration``: DETACH (contact/detach.py) parks a module and releases it;
ATTACH (contact/attach.py) takes a parked module back. Each checks its goal before any
search and keeps both parts' loads at rest within the margin (contact/module_loads.py)."""

from __future__ import annotations

from locoman_common.errors import ErrorCode, Outcome
from locoman_planner.contact.attach import plan_attach
from locoman_planner.contact.detach import plan_detach
from locoman_planner.contact.goal import ATTACH, DETACH, RECONFIGURE_TASK, TaskGoal, TaskResult
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, TaskKind


def plan_reconfigure(services: Services, goal: TaskGoal, progress: Progress
                     ) -> Outcome[TaskResult]:
    """The RECONFIGURE plan of a checked goal, or why there is none."""
    if goal.reconfiguration == DETACH:
        return plan_detach(services, goal, progress)
    if goal.reconfiguration == ATTACH:
        return plan_attach(services, goal, progress)
    return Outcome.failure(ErrorCode.INVALID_GOAL, f"reconfiguration must be DETACH ({DETACH}) "
                           f"or ATTACH ({ATTACH}), not {goal.reconfiguration}.")


KIND = TaskKind(RECONFIGURE_TASK, "RECONFIGURE", plan_reconfigure)
