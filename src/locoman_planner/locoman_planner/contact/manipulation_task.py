"""MANIPULATION (the paper's second task): move an object to a support without relocating,
by the manipulation planner's candidates (contact/manipulation.py), cheapest bound first,
once what the manipulating end effector would drag is released.

The plan's cost is w_m c_m, c_m the largest torque ratio of the pick, carry and release.
"""

from __future__ import annotations

from collections.abc import Callable

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.state import ContactState
from locoman_planner.contact.goal import MANIPULATION_TASK, TaskGoal, TaskResult
from locoman_planner.contact.manipulation import ManipulationResult, Task
from locoman_planner.contact.plan import MANIPULATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, TaskKind, add_releases, manipulation_notes


def plan_manipulation(services: Services, goal: TaskGoal, progress: Progress
                      ) -> Outcome[TaskResult]:
    """The MANIPULATION plan of a checked goal (and up to ``max_alternatives`` others), or
    why there is none."""
    progress.stage = "manipulation candidates"
    task = Task(goal.object_id, goal.place_support, goal.grasp_interface,
                goal.place_rotation_index, goal.end_effector)
    moving = services.manipulation.check(goal.start, task)
    if not moving.ok:
        return moving
    freed = services.freed(goal.start, moving.value)
    if not freed.ok:
        return freed
    start, releases = freed.value
    results = manipulate(services, start, task, goal, progress, goal.max_alternatives + 1)
    if not results.ok:
        return results
    plans = []
    for result in results.value:
        builder = services.builder(goal.start)
        cost = goal.w_manipulation * result.cost
        add_releases(builder, releases, MANIPULATION, 0, start.grounded_end_effector)
        services.add_manipulation(builder, start, result, 0, cost)
        plans.append(builder.build(result.end, cost, manipulation_notes(result)))
    return Outcome.success(TaskResult(plans[0], plans[1:], 0, progress.candidates_evaluated))


def manipulate(services: Services, state: ContactState, task: Task, goal: TaskGoal,
               progress: Progress, wanted: int, below: float | None = None
               ) -> Outcome[list[ManipulationResult]]:
    """Up to ``wanted`` full manipulation plans from ``state``, cheapest first; with
    ``below``, only candidates whose bound of c_m is below it are planned."""
    manipulation = services.manipulation
    moving = manipulation.check(state, task)
    if not moving.ok:
        return moving
    candidates, failures = manipulation.candidates(state, task, moving.value, progress)
    if progress.should_stop():
        return progress.stopped()
    results = plan_in_bound_order(
        candidates, lambda c: manipulation.plan(state, task, moving.value, c, goal.seed, progress),
        wanted, goal.w_manipulation, progress, failures, below)
    if not results:
        if progress.should_stop():
            return progress.stopped()
        return explain(failures, task, services.scene)
    return Outcome.success(results[:wanted])


def plan_in_bound_order(candidates: list, plan: Callable[[object], Outcome], wanted: int,
                        w_manipulation: float, progress: Progress, failures: list[Outcome],
                        below: float | None = None) -> list:
    """The results of planning ``candidates`` (each with a ``bound`` of c_m, cheapest
    first) by ``plan``, cheapest first: until ``wanted`` are found and the next bound cannot
    beat the dearest of them, a bound reaches ``below``, or the search is told to stop
    (improving, once it has a result). The failures are added to ``failures``."""
    results = []
    for candidate in candidates:
        if progress.should_stop() or (results and progress.done_improving()):
            break
        if results and len(results) >= wanted and candidate.bound >= results[-1].cost:
            break
        if below is not None and candidate.bound >= below:
            break
        outcome = plan(candidate)
        if not outcome.ok:
            if outcome.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                break
            failures.append(outcome)
            continue
        results.append(outcome.value)
        results.sort(key=lambda r: r.cost)
        progress.best_cost = results[0].cost * w_manipulation
    return results


def explain(failures: list[Outcome], task: Task, scene: Scene) -> Outcome:
    """One failure that says why no candidate worked, the most telling first."""
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No way to move {task.object_id} to {task.place_support}.")
    codes = [f.code for f in failures]
    for code in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.TARGET_IN_COLLISION, ErrorCode.NO_PATH,
                 ErrorCode.NO_CONTACT_SEQUENCE, ErrorCode.NO_IK_SOLUTION):
        if code in codes:
            failure = failures[codes.index(code)]
            if code == ErrorCode.PAYLOAD_TOO_HEAVY and not all(
                    c in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT,
                          ErrorCode.NO_IK_SOLUTION) for c in codes):
                continue
            if code == ErrorCode.PAYLOAD_TOO_HEAVY and "too heavy" not in failure.message:
                return Outcome.failure(code, f"{task.object_id} is too heavy: even the best "
                                             f"grasp breaks a limit. {failure.message}")
            return Outcome.failure(code, failure.message)
    return Outcome.failure(failures[0].code, failures[0].message)


KIND = TaskKind(MANIPULATION_TASK, "MANIPULATION", plan_manipulation,
                steps_off_carrying_base=True)
