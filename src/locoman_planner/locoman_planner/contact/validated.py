"""Validation of a planned task, and what to try when it fails (the paper's conclusion):
slower timing, then paths planned again, then the next candidate contact plan.

The validator is any callable from plan to verdict; the contact_planner node passes one
that asks the validator node over ROS. ROS-free.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from locoman_common.errors import ErrorCode, Outcome
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.plan import TaskPlan, slowed
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.task_planner import TaskPlanner

log = logging.getLogger(__name__)


@dataclass
class Verdict:
    """What a validator said of a plan. ``violations`` are the validator's own records;
    ``robustness``, when it was measured: the largest model uncertainty (fraction) the plan
    stays valid under, and the limit that binds first."""
    valid: bool
    violations: list
    summary: str
    robustness: tuple[float, str] | None = None


Validator = Callable[[TaskPlan], Outcome[Verdict]]


def plan_validated(planner: TaskPlanner, goal: TaskGoal, progress: Progress,
                   validator: Validator, slow_factor: float = 2.0,
                   validation_reserve: float = 0.2) -> Outcome[TaskResult]:
    """Plan, then have ``validator`` check the plan; when it fails, try as the paper's
    conclusion says: (i) the same plan with slower timing, (ii) the paths planned again
    (another seed), (iii) the next candidate contact plan. The result lists what was
    tried; VALIDATION_FAILED when nothing passed. TIMED_OUT only in two ways: no plan was
    found in time (the planner's own answer), or a plan was found but the budget ran out
    before one passed validation, which the message says (with the record of the tries).

    The alternatives returned are the first search's other candidates that were not
    checked: the one that passed (it is the plan) and those that failed are left out, so
    none of them has been validated (``alternatives_validated`` all False).

    ``validation_reserve``: the fraction of the budget kept for validation once a plan is
    found: the search stops improving its plan then (it still looks for a first plan until
    the deadline)."""
    if not 0 <= validation_reserve < 1:
        raise ValueError("validation_reserve must be in [0, 1)")
    wanted = copy.copy(goal)
    wanted.max_alternatives = max(goal.max_alternatives, 2)
    progress.improve_until = progress.started + (1 - validation_reserve) * progress.max_planning_time
    first = planner.plan(wanted, progress)
    if not first.ok:
        return first
    return _Validation(planner, goal, progress, validator, slow_factor, first.value).run(wanted)


class _Validation:
    """The tries of one ``plan_validated`` after its first plan (``first``), and their
    record: what was tried, the time validation took, the last verdict."""

    def __init__(self, planner: TaskPlanner, goal: TaskGoal, progress: Progress,
                 validator: Validator, slow_factor: float, first: TaskResult) -> None:
        self.planner, self.goal, self.progress = planner, goal, progress
        self.validator, self.slow_factor, self.first = validator, slow_factor, first
        self.found_after = progress.elapsed
        self.attempts: list[str] = []
        self.spent = 0.0  # s in the validator
        self.last: Verdict | None = None
        self.checked: set[int] = set()  # ids of the alternatives the tries took up

    def run(self, wanted: TaskGoal) -> Outcome[TaskResult]:
        """Try the first plan, slowed, then the paths planned again (and slowed), then each
        alternative (and slowed), until one passes or the budget runs out."""
        progress = self.progress
        replanned = copy.copy(wanted)
        replanned.seed = seed_for(self.goal.seed, "replan")
        queue = list(self.tries(self.first, "plan as planned"))
        queue_more = [("paths planned again", replanned)]
        alternatives = self.first.alternatives
        while queue or queue_more or alternatives:
            if progress.should_stop():
                stopped = progress.stopped()
                return stopped if stopped.code == ErrorCode.CANCELED \
                    else self.out_of_time(self.budget_reason())
            if not queue and queue_more:
                label, again = queue_more.pop(0)
                other = self.planner.plan(again, progress)
                if other.ok:
                    queue = list(self.tries(other.value, label))
                continue
            if not queue and alternatives:
                rank = len(self.first.alternatives) - len(alternatives) + 2
                alternative = alternatives[0]
                alternatives = alternatives[1:]
                self.checked.add(id(alternative))
                holder = TaskResult(alternative, [], self.first.graph_nodes,
                                    self.first.candidates)
                queue = list(self.tries(holder, f"candidate plan {rank}"))
                continue
            label, plan = queue.pop(0)
            outcome = self.check(label, plan)
            if outcome is None:
                continue
            if outcome.code == ErrorCode.TIMED_OUT:  # the validator ran out of time
                return self.out_of_time(self.budget_reason() if progress.should_stop()
                                        else f"validation ran out of time ({outcome.message})")
            if not outcome.ok:
                return outcome
            return self.passed(outcome.value)
        return self.failed()

    def tries(self, result: TaskResult, label: str):
        """(label, plan) of a result's plan as planned, then with slower timing."""
        yield label, result.plan
        yield f"{label}, timing slowed {self.slow_factor:g}x", slowed(
            result.plan, self.slow_factor, self.planner.paths)

    def check(self, label: str, plan: TaskPlan) -> Outcome | None:
        """The plan if it passed, None if it failed, or the validator's own failure."""
        self.progress.stage = "validation"
        began = time.monotonic()
        verdict = self.validator(plan)
        self.spent += time.monotonic() - began
        if not verdict.ok:
            return verdict
        self.attempts.append(f"{label}: {verdict.value.summary}")
        log.info("validation of %s: %s", label, verdict.value.summary)
        self.last = verdict.value
        return Outcome.success(plan) if verdict.value.valid else None

    def passed(self, plan: TaskPlan) -> Outcome[TaskResult]:
        """The result of a plan that passed, with the alternatives no try took up."""
        result = self.first
        unchecked = [p for p in result.alternatives if id(p) not in self.checked]
        unchecked = unchecked[:self.goal.max_alternatives]
        return Outcome.success(TaskResult(plan, unchecked, result.graph_nodes,
                                          result.candidates, self.attempts, [], self.spent,
                                          [False] * len(unchecked), result.graph,
                                          self.last.robustness))

    def failed(self) -> Outcome[TaskResult]:
        """VALIDATION_FAILED (or the one limit every plan broke) once nothing passed."""
        last, first = self.last, self.first
        code, reason = _failure_code(last)
        failure = Outcome.failure(
            code, f"No plan passed validation after {len(self.attempts)} tries{reason} ("
            + "; ".join(self.attempts) + ").")
        return failure if last is None else Outcome(code, failure.message,
                                                    TaskResult(first.plan, [], first.graph_nodes,
                                                               first.candidates, self.attempts,
                                                               last.violations, self.spent))

    def out_of_time(self, reason: str) -> Outcome:
        done = "; ".join(self.attempts) if self.attempts else "none finished"
        first, last = self.first, self.last
        return Outcome(ErrorCode.TIMED_OUT,
                       f"A plan was found after {self.found_after:.1f} s, but {reason} before a "
                       f"plan passed validation (tries: {done}). Allow more time "
                       "(max_planning_time) or plan without validate.",
                       TaskResult(first.plan, [], first.graph_nodes, first.candidates,
                                  self.attempts, last.violations if last is not None else [],
                                  self.spent))

    def budget_reason(self) -> str:
        return f"max_planning_time ({self.progress.max_planning_time:g} s) ran out"


# Violation codes (locoman_msgs/Violation) of the limits that a failure is named after.
_TORQUE_VIOLATION, _WRENCH_VIOLATION = 6, 7


def _failure_code(last: Verdict | None) -> tuple[ErrorCode, str]:
    """The failure's code: TORQUE_LIMIT or WRENCH_LIMIT when the last plan tried broke
    nothing but that limit (slower timing did not bring it within), else VALIDATION_FAILED."""
    codes = {getattr(v, "code", None) for v in last.violations} if last is not None else set()
    if codes == {_WRENCH_VIOLATION}:
        return ErrorCode.WRENCH_LIMIT, ": every plan tried overloads an SI"
    if codes == {_TORQUE_VIOLATION}:
        return ErrorCode.TORQUE_LIMIT, ": every plan tried needs more torque than a drive gives"
    return ErrorCode.VALIDATION_FAILED, ""
