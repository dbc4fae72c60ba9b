"""DUAL_ARM_MANIPULATION (issue 14): the MAR grounded on its torso end effector, each arm
moving its own object in the same plan.

The robot stands on a carrying_base end effector (the torso). From a start on an arm, the
torso first steps onto a support from which both arms reach their objects and places,
after a walk if needed, the support searched by eq. 2's cost (contact/torso_support.py),
and the plan below follows.

Each arm's candidates, and the pairs of them that hold together, come from
contact/two_arms.py. Pairs are planned in bound order: one joint motion of both arms to
both grasps (transfer, both approaches together), both latch, both objects unlatch from
their supports, one carry of both (both retreats along their supports' axes, one
transfer, both approaches), both objects latch onto their places, both grasps unlatch,
both arms retreat.

Latch commands are sequential (first arm, then second), each with its latch rest. The
plan's cost is w_m c_m, c_m the largest torque ratio of the three motions.
"""

from __future__ import annotations

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_planner.contact.goal import DUAL_ARM_TASK, TaskGoal, TaskResult
from locoman_planner.contact.manipulation import check_object_move
from locoman_planner.contact.manipulation_task import plan_in_bound_order
from locoman_planner.contact.plan import MANIPULATION, TaskPlan
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, TaskKind, cost_shares
from locoman_planner.contact.torso_support import plan_onto_carrying_base
from locoman_planner.contact.two_arms import ArmTask, DualCandidate, DualResult, TwoArmPlanner


def plan_dual_arm(services: Services, goal: TaskGoal, progress: Progress,
                  posture: np.ndarray | None = None) -> Outcome[TaskResult]:
    """The DUAL_ARM_MANIPULATION plan of a checked goal (and up to ``max_alternatives``
    others), or why there is none; ``posture`` as TwoArmPlanner's."""
    progress.stage = "dual-arm candidates"
    checked = _check(services, goal)
    if not checked.ok:
        return checked
    if not services.robot.end_effectors[goal.start.grounded_end_effector].carrying_base:
        return plan_onto_carrying_base(services, goal, progress, dual_bound, plan_dual_arm)
    dual = TwoArmPlanner(services, goal, progress, posture)
    failures: list[Outcome] = []
    candidates = _candidates(dual, checked.value, failures)
    if progress.should_stop():
        return progress.stopped()
    progress.stage = "dual-arm planning"
    wanted = goal.max_alternatives + 1
    results: list[DualResult] = plan_in_bound_order(candidates, dual.plan, wanted,
                                                    goal.w_manipulation, progress, failures)
    if not results:
        if progress.should_stop():
            return progress.stopped()
        for object_id, place in ((goal.object_id, goal.place_support),
                                 (goal.second_object_id, goal.second_place_support)):
            if object_id in dual.unreachable:
                reason = dual.unreachable[object_id]
                return Outcome.failure(
                    reason.code,
                    f"No arm can move {object_id} to {place} with the torso on "
                    f"{goal.start.base_support}: {reason.message} Ground the torso on a "
                    f"support nearer both objects and both places, or move {object_id} in a "
                    "task of its own.")
        return _explain(failures, goal)
    plans = [_assemble(services, goal, result) for result in results[:wanted]]
    return Outcome.success(TaskResult(plans[0], plans[1:], 0, progress.candidates_evaluated))


def dual_bound(services: Services, goal: TaskGoal, progress: Progress) -> Outcome[float]:
    """The static bound of c_m of the goal's best pair of candidates from its start on a
    carrying base (the shared joints where they start), or why it has none."""
    checked = _check(services, goal)
    if not checked.ok:
        return checked
    dual = TwoArmPlanner(services, goal, progress)
    failures: list[Outcome] = []
    candidates = _candidates(dual, checked.value, failures)
    if candidates:
        return Outcome.success(candidates[0].bound)
    if progress.should_stop():
        return progress.stopped()
    reasons = [dual.unreachable[o] for o in (goal.object_id, goal.second_object_id)
               if o in dual.unreachable]
    return reasons[0] if reasons else _explain(failures, goal)


def _candidates(dual: TwoArmPlanner, assignments: list[tuple[ArmTask, ArmTask]],
                failures: list[Outcome]) -> list[DualCandidate]:
    """The pairs of candidates of every assignment, by their static bound."""
    candidates: list[DualCandidate] = []
    for tasks in assignments:
        candidates += dual.candidates(tasks, failures)
        if dual.progress.should_stop():
            break
    candidates.sort(key=lambda c: c.bound)
    return candidates


def _check(services: Services, goal: TaskGoal) -> Outcome[list[tuple[ArmTask, ArmTask]]]:
    """The goal's two arm tasks for each assignment of the arms to try, or why the goal is
    wrong (its codes as errors.py's)."""
    scene, robot, start = services.scene, services.robot, goal.start
    if not any(e.carrying_base for e in robot.end_effectors.values()):
        return Outcome.failure(
            ErrorCode.INVALID_GOAL,
            f"DUAL_ARM_MANIPULATION grounds the robot on a carrying_base end effector (the "
            f"MAR's torso), and {robot.name} has none.")
    if start.grasps():
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               "DUAL_ARM_MANIPULATION starts holding nothing; place "
                               f"{start.grasp.object_id} first.")
    if not goal.second_object_id or not goal.second_place_support:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               "A dual-arm goal needs object_id, place_support, "
                               "second_object_id and second_place_support.")
    moves = [(goal.object_id, goal.grasp_interface, goal.place_support),
             (goal.second_object_id, goal.second_grasp_interface, goal.second_place_support)]
    for object_id, grasp_interface, place in moves:
        movable = check_object_move(scene, start, object_id, grasp_interface, place)
        if not movable.ok:
            return movable
    if goal.object_id == goal.second_object_id:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"object_id and second_object_id are both {goal.object_id}; "
                               "a dual-arm goal moves two different objects.")
    if goal.place_support == goal.second_place_support:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"place_support and second_place_support are both "
                               f"{goal.place_support}; give each object its own place.")
    # The arms, free once the robot stands on its torso (it steps there first if need be).
    arms = [e.id for e in robot.end_effectors.values() if e.groundable]
    if len(arms) != 2:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{robot.name} has {len(arms)} arms; a dual-arm goal needs two.")
    if goal.end_effector and goal.end_effector not in arms:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"end_effector must name an arm ({' or '.join(arms)}) for "
                               f"{goal.object_id}, or be empty; not {goal.end_effector}.")
    orders = [(goal.end_effector, next(a for a in arms if a != goal.end_effector))] \
        if goal.end_effector else [tuple(arms), tuple(reversed(arms))]
    first, second = moves
    return Outcome.success([
        (ArmTask(a, first[0], first[1], first[2], goal.place_rotation_index),
         ArmTask(b, second[0], second[1], second[2], goal.second_place_rotation_index))
        for a, b in orders])


def _assemble(services: Services, goal: TaskGoal, result: DualResult) -> TaskPlan:
    """The TaskPlan of one dual result: w_manipulation c_m on the segment where c_m occurs."""
    a, b = result.candidate.arms
    arms = (a.task.end_effector, b.task.end_effector)
    grounded = goal.start.grounded_end_effector
    builder = services.builder(goal.start)
    cost = goal.w_manipulation * result.cost
    shares = cost_shares([result.pick, result.carry, result.release], result.cost, cost)

    for ee, interface, r in result.releases:
        builder.latch(ee, interface, r, False, MANIPULATION, 0, grounded, ee)
    builder.motion(result.pick, MANIPULATION, 0, grounded, moving=arms, **shares[0])
    for c in (a, b):
        builder.latch(c.task.end_effector, c.grasp_interface, c.tip_rotation_index, True,
                      MANIPULATION, 0, grounded, c.task.end_effector)
    for c in (a, b):
        latch = goal.start.object_latches[c.task.object_id]
        builder.latch(latch.interface, latch.support, latch.rotation_index, False,
                      MANIPULATION, 1, grounded, c.task.end_effector)
    builder.motion(result.carry, MANIPULATION, 1, grounded, moving=arms, **shares[1])
    for c in (a, b):
        builder.latch(c.place_interface, c.task.place_support, c.place_rotation_index, True,
                      MANIPULATION, 1, grounded, c.task.end_effector)
    for c in (a, b):
        builder.latch(c.task.end_effector, c.grasp_interface, c.tip_rotation_index, False,
                      MANIPULATION, 1, grounded, c.task.end_effector)
    builder.motion(result.release, MANIPULATION, 1, grounded, moving=arms, **shares[2])
    first, second = (a, b) if a.task.object_id == goal.object_id else (b, a)
    notes = {"arms": [first.task.end_effector, second.task.end_effector],
             "objects": [first.task.object_id, second.task.object_id],
             "grasp_interfaces": [first.grasp_interface, second.grasp_interface],
             "tip_rotation_indices": [first.tip_rotation_index, second.tip_rotation_index],
             "place_supports": [first.task.place_support, second.task.place_support],
             "place_interfaces": [first.place_interface, second.place_interface],
             "place_rotation_indices": [first.place_rotation_index,
                                        second.place_rotation_index],
             # The first object's, under the single-arm names (reports read these).
             "grasp_interface": first.grasp_interface,
             "tip_rotation_index": first.tip_rotation_index,
             "place_interface": first.place_interface,
             "place_rotation_index": first.place_rotation_index,
             "manipulation_cost": result.cost}
    return builder.build(result.end, cost, notes)


def _explain(failures: list[Outcome], goal: TaskGoal) -> Outcome:
    """One failure that says why no pair of candidates worked, the most telling first."""
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No way to move {goal.object_id} to {goal.place_support} and "
                               f"{goal.second_object_id} to {goal.second_place_support} together.")
    codes = [f.code for f in failures]
    for code in (ErrorCode.PAYLOAD_TOO_HEAVY, ErrorCode.NO_PATH, ErrorCode.TARGET_IN_COLLISION,
                 ErrorCode.NO_IK_SOLUTION, ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT):
        if code in codes:
            return failures[codes.index(code)]
    return failures[0]


KIND = TaskKind(DUAL_ARM_TASK, "DUAL_ARM_MANIPULATION", plan_dual_arm)
