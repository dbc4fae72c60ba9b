"""Validation of a planned task, and what to try when it fails (the paper's conclusion):
slower timing, then paths planned again, then the next candidate contact plan.

The validator is any callable from plan to verdict; the contact_planner node passes one
that asks the validator node over ROS. ROS-free.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass

from locoman_planner.contact.locomotion import seed_for
from locoman_planner.contact.plan import TaskPlan, slowed
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskResult
from locoman_common.errors import ErrorCode, Outcome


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


def plan_validated(planner, goal: TaskGoal, progress: Progress, validator: Validator,
                   slow_factor: float = 2.0, validation_reserve: float = 0.2
                   ) -> Outcome[TaskResult]:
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
    found_after = progress.elapsed
    attempts, spent, last = [], 0.0, None
    checked: set[int] = set()  # ids of the alternatives the loop took up

    def check(label: str, plan: TaskPlan) -> Outcome | None:
        nonlocal spent, last
        progress.stage = "validation"
        began = time.monotonic()
        verdict = validator(plan)
        spent += time.monotonic() - began
        if not verdict.ok:
            return verdict
        attempts.append(f"{label}: {verdict.value.summary}")
        last = verdict.value
        return Outcome.success(plan) if verdict.value.valid else None

    def out_of_time(reason: str) -> Outcome:
        done = "; ".join(attempts) if attempts else "none finished"
        return Outcome(ErrorCode.TIMED_OUT,
                       f"A plan was found after {found_after:.1f} s, but {reason} before a plan "
                       f"passed validation (tries: {done}). Allow more time (max_planning_time) "
                       "or plan without validate.",
                       TaskResult(first.value.plan, [], first.value.graph_nodes,
                                  first.value.candidates, attempts,
                                  last.violations if last is not None else [], spent))

    def budget_reason() -> str:
        return f"max_planning_time ({progress.max_planning_time:g} s) ran out"

    def tries(result: TaskResult, label: str):
        yield label, result.plan
        yield f"{label}, timing slowed {slow_factor:g}x", slowed(result.plan, slow_factor,
                                                                 planner.paths)

    replanned = copy.copy(wanted)
    replanned.seed = seed_for(goal.seed, "replan")
    queue = list(tries(first.value, "plan as planned"))
    queue_more = [("paths planned again", replanned)]
    alternatives = first.value.alternatives
    while queue or queue_more or alternatives:
        if progress.should_stop():
            stopped = progress.stopped()
            return stopped if stopped.code == ErrorCode.CANCELED else out_of_time(budget_reason())
        if not queue and queue_more:
            label, again = queue_more.pop(0)
            other = planner.plan(again, progress)
            if other.ok:
                queue = list(tries(other.value, label))
            continue
        if not queue and alternatives:
            rank = len(first.value.alternatives) - len(alternatives) + 2
            alternative = alternatives[0]
            alternatives = alternatives[1:]
            checked.add(id(alternative))
            holder = TaskResult(alternative, [], first.value.graph_nodes, first.value.candidates)
            queue = list(tries(holder, f"candidate plan {rank}"))
            continue
        label, plan = queue.pop(0)
        outcome = check(label, plan)
        if outcome is None:
            continue
        if outcome.code == ErrorCode.TIMED_OUT:  # the validator ran out of time
            return out_of_time(budget_reason() if progress.should_stop()
                               else f"validation ran out of time ({outcome.message})")
        if not outcome.ok:
            return outcome
        result = first.value
        unchecked = [p for p in result.alternatives if id(p) not in checked]
        unchecked = unchecked[:goal.max_alternatives]
        return Outcome.success(TaskResult(outcome.value, unchecked, result.graph_nodes,
                                          result.candidates, attempts, [], spent,
                                          [False] * len(unchecked), result.graph,
                                          last.robustness))
    code, reason = _failure_code(last)
    failure = Outcome.failure(
        code, f"No plan passed validation after {len(attempts)} tries{reason} ("
        + "; ".join(attempts) + ").")
    return failure if last is None else Outcome(code, failure.message,
                                                TaskResult(first.value.plan, [],
                                                           first.value.graph_nodes,
                                                           first.value.candidates, attempts,
                                                           last.violations, spent))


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
