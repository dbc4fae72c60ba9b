"""PICK_RELOCATE_PLACE (issue 14): not built yet."""

from __future__ import annotations

from locoman_planner.contact.progress import Progress
from locoman_planner.errors import ErrorCode, Outcome


def plan_pick_relocate_place(planner, goal, progress: Progress) -> Outcome:
    return Outcome.failure(ErrorCode.NOT_AVAILABLE, "PICK_RELOCATE_PLACE is not available yet.")
