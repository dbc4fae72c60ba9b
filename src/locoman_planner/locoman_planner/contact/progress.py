"""Progress of a contact-planning search: what it is doing, how far it got, and whether it
must stop (canceled, or out of time). Read by the node's feedback timer from another thread:
plain attributes, each written whole."""

from __future__ import annotations

import time
from collections.abc import Callable

from locoman_common.errors import ErrorCode, Outcome


class Progress:
    def __init__(self, max_planning_time: float, canceled: Callable[[], bool] | None = None):
        self.started = time.monotonic()
        self.deadline = self.started + max_planning_time
        self.max_planning_time = max_planning_time
        self._canceled = canceled or (lambda: False)
        self.stage = "starting"
        self.nodes_expanded = 0
        self.candidates_evaluated = 0
        self.best_cost = 0.0
        # A search that has a plan already stops improving it from here on: the deadline,
        # or earlier when time is kept for validating the plan (contact/validated.py).
        self.improve_until = self.deadline

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.started

    def remaining(self) -> float:
        """Seconds left before the deadline (at least a little, so that a call can fail)."""
        return max(self.deadline - time.monotonic(), 0.01)

    def should_stop(self) -> bool:
        return self._canceled() or time.monotonic() > self.deadline

    def done_improving(self) -> bool:
        """True once a search that already has a plan should return it."""
        return self.should_stop() or time.monotonic() > self.improve_until

    def stopped(self) -> Outcome:
        """The failure to return once ``should_stop`` said yes."""
        if self._canceled():
            return Outcome.failure(ErrorCode.CANCELED, "The goal was canceled.")
        return Outcome.failure(ErrorCode.TIMED_OUT,
                               f"No plan within max_planning_time ({self.max_planning_time:g} s); "
                               "allow more time or simplify the task.")
