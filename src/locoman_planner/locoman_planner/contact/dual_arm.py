"""DUAL_ARM_MANIPULATION (issue 14): not built yet."""

from __future__ import annotations

from locoman_planner.contact.progress import Progress
from locoman_planner.errors import ErrorCode, Outcome


def plan_dual_arm(planner, goal, progress: Progress) -> Outcome:
    return Outcome.failure(ErrorCode.NOT_AVAILABLE, "DUAL_ARM_MANIPULATION is not available yet.")
