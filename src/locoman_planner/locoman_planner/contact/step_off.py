"""Moving between standing on an arm and standing on a carrying base (the MAR's torso).

- A paper task from a start on the torso (as a dual-arm task leaves the robot): an arm steps
  onto a free support within its reach (not the task's place), the one nearest the task's
  goal (the target support, or midway between the object and its place) that it can latch
  on, and the robot then stands on that arm. The task is planned from there as usual: its
  first motion releases the torso (unlatched, then retreated along its support's axis), as
  any trailing foot that a motion would drag. The step costs as a walking step
  (w_v c_v + w_e c_e).
- A dual-arm task from a start on an arm: the torso steps onto a support from which both
  arms reach their objects and places (after a walk on the arms if it cannot reach it from
  where the robot stands), then the task is planned from the torso.

Either way the plan is the step followed by the task's own plan, on one timeline.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.state import ContactState
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.locomotion import LocomotionResult, WalkStep
from locoman_planner.contact.plan import LOCOMOTION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.services import KindPlan, Services, add_releases, add_walk, joined
from locoman_planner.motion.ik import chain_reach
from locoman_planner.motion.path_planner import PathRequest


def plan_from_carrying_base(services: Services, goal: TaskGoal, progress: Progress,
                            plan_again: Callable[[TaskGoal, Progress], Outcome[TaskResult]]
                            ) -> Outcome[TaskResult]:
    """The plan of a paper task (``goal``, checked) whose start stands on a carrying base:
    a step off it onto an arm, then the task from there, planned by ``plan_again`` as a
    goal of its own (TaskPlanner.plan)."""
    stepped = _step_off(services, goal, progress)
    if not stepped.ok:
        return stepped
    prefix, end = stepped.value
    rest = plan_again(dataclasses.replace(goal, start=end), progress)
    if not rest.ok:
        return rest
    return joined(prefix, rest)


def _step(services: Services, goal: TaskGoal, state: ContactState, moving: str, support: str,
          tag: str, progress: Progress):
    """(releases, the motion, the state after it, its c_e): ``moving`` onto ``support`` from
    ``state``, once what the motion would drag is released; or why not."""
    paths = services.paths
    freed = services.freed(state, moving)
    if not freed.ok:
        return freed
    state, releases = freed.value
    path = paths.plan(PathRequest(
        state, goal_interface=support, moving_end_effector=moving, cartesian_approach=True,
        max_planning_time=min(services.locomotion_options(goal).step_planning_time,
                              progress.remaining()),
        seed=seed_for(goal.seed, tag, state.base_support, support, moving)),
        should_stop=progress.should_stop)
    progress.candidates_evaluated += 1
    if not path.ok:
        return path
    planned = path.value
    end = dataclasses.replace(state, grounded_end_effector=moving, base_support=support,
                              base_rotation_index=planned.goal_rotation_index,
                              q=planned.trajectory.q[-1].copy())
    # Holding still before and after the motion is part of the step's torque (as a walk's).
    c_e = max(planned.max_torque_ratio, planned.start_rest.torque, planned.end_rest.torque)
    return Outcome.success((state, releases, planned, end, c_e))


def _goal_point(services: Services, goal: TaskGoal) -> np.ndarray:
    """Where the task leads (world, m): its target support, or midway between the object
    and its place."""
    scene = services.scene
    if goal.target_support:
        return scene.supports[goal.target_support].pose.translation
    latch = goal.start.object_latches[goal.object_id]
    pick = scene.object_pose(goal.object_id, latch).translation
    return (pick + scene.supports[goal.place_support].pose.translation) / 2


def _step_off(services: Services, goal: TaskGoal, progress: Progress):
    """(the plan of the step, the state after it) or why no arm can step off."""
    robot, scene, paths = services.robot, services.scene, services.paths
    start = goal.start
    base = scene.supports[start.base_support].pose.translation
    towards = _goal_point(services, goal)
    arms = [e.id for e in robot.end_effectors.values() if e.groundable]
    options = services.locomotion_options(goal)
    candidates = []
    for arm in arms:
        reach = chain_reach(robot.rooted(start.grounded_end_effector),
                            robot.end_effectors[arm].interface_link)
        for support in scene.supports.values():
            position = support.pose.translation
            if start.occupant(support.id) or support.id == goal.place_support \
                    or np.linalg.norm(position - base) > reach:
                continue
            candidates.append((float(np.linalg.norm(position - towards)), support.id, arm))
    candidates.sort()
    failures = []
    for _, support, arm in candidates:
        if progress.should_stop():
            return progress.stopped()
        progress.stage = "step off the torso"
        stepped = _step(services, goal, start, arm, support, "step off", progress)
        if not stepped.ok:
            failures.append(stepped)
            continue
        state, releases, planned, end, c_e = stepped.value
        leaving, _, r_from = paths.leaving(state, arm, state.q)
        from_support = leaving if leaving in scene.supports else ""
        c_v = float(np.linalg.norm(scene.supports[support].pose.translation - towards)
                    / max(np.linalg.norm(base - towards), 1e-9))
        cost = options.w_vertex * c_v + options.w_edge * c_e
        step = WalkStep(start.grounded_end_effector, arm, from_support, r_from if from_support
                        else 0, support, planned.goal_rotation_index, planned, cost)
        builder = services.builder(start)
        add_releases(builder, releases, LOCOMOTION, 0, start.grounded_end_effector)
        add_walk(builder, LocomotionResult([step], end, cost, 2), 0)
        notes = {"steps": 1, "stepped_off": start.grounded_end_effector}
        return Outcome.success((builder.build(copy.deepcopy(end), cost, notes), end))
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No free support is within reach of an arm of {robot.name} "
                               f"standing on {start.grounded_end_effector}: it cannot step off.")
    first = failures[0]
    return Outcome.failure(first.code, f"No arm can step off {start.grounded_end_effector}: "
                                       f"{first.message}")


def plan_onto_carrying_base(services: Services, goal: TaskGoal, progress: Progress,
                            plan_there: KindPlan) -> Outcome[TaskResult]:
    """The plan of a DUAL_ARM_MANIPULATION goal whose start stands on an arm:
    the carrying base (the torso) steps onto a free support first, the one nearest the
    farthest of the two objects and two places (from which both arms reach them, by the
    chains' length bounds), after a walk on the arms (as LOCOMOTION) to the free support
    nearest it that the torso can step from (the next nearest when it cannot), if the
    torso does not reach it from the start base; then
    ``plan_there`` plans the goal from the torso (releasing the arm it stood on). The next
    support is tried when that fails."""
    robot, scene = services.robot, services.scene
    start = goal.start
    arms = [e.id for e in robot.end_effectors.values() if e.groundable]
    points = []
    for object_id, place in ((goal.object_id, goal.place_support),
                             (goal.second_object_id, goal.second_place_support)):
        latch = start.object_latches[object_id]  # (the goal is checked)
        points += [scene.object_pose(object_id, latch).translation,
                   scene.supports[place].pose.translation]
    places = {goal.place_support, goal.second_place_support}
    candidates = []
    for torso in (e.id for e in robot.end_effectors.values() if e.carrying_base):
        arm_reach = min(chain_reach(robot.rooted(torso), robot.end_effectors[a].interface_link)
                        for a in arms)
        for support in scene.supports.values():
            if start.occupant(support.id) or support.id in places:
                continue
            farthest = max(float(np.linalg.norm(support.pose.translation - p)) for p in points)
            if farthest <= arm_reach:
                candidates.append((farthest, support.id, torso))
    candidates.sort()
    failures = []
    step_cache: dict = {}
    for _, support, torso in candidates:
        if progress.should_stop():
            return progress.stopped()
        reached = _onto(services, goal, support, torso, step_cache, progress)
        if not reached.ok:
            if reached.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                return reached
            failures.append(reached)
            continue
        prefix, end = reached.value
        rest = plan_there(services, dataclasses.replace(goal, start=end), progress)
        if not rest.ok:
            if rest.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
                return rest
            failures.append(rest)
            continue
        return joined(prefix, rest)
    if not failures:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No free support lets both arms of {robot.name}, standing on "
                               "its torso there, reach both objects and both places.")
    first = failures[0]
    return Outcome.failure(first.code, f"The torso cannot stand where the two arms do the "
                                       f"task: {first.message}")


def _onto(services: Services, goal: TaskGoal, support: str, torso: str, step_cache: dict,
          progress: Progress):
    """(the plan that ends with ``torso`` latched on ``support``, the state there): a walk
    on the arms first when the torso cannot reach it from the start base."""
    robot, scene = services.robot, services.scene
    start = goal.start
    target = scene.supports[support].pose.translation
    step = {a: chain_reach(robot.rooted(a), robot.end_effectors[torso].interface_link)
            for a in (e.id for e in robot.end_effectors.values() if e.groundable)}
    if np.linalg.norm(scene.supports[start.base_support].pose.translation - target) <= \
            step[start.grounded_end_effector]:
        return _step_onto(services, goal, start, None, [], support, torso, progress)
    # The bases the torso's support is within reach of, nearest first (the reach bound is
    # loose, a close base is not): the walk to each and the step from there, until one works.
    bases = sorted((float(np.linalg.norm(s.pose.translation - target)), s.id)
                   for s in scene.supports.values()
                   if s.id != support and not start.occupant(s.id)
                   and s.id not in (goal.place_support, goal.second_place_support)
                   and np.linalg.norm(s.pose.translation - target) <= min(step.values()))
    if not bases:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No support lets the torso reach {support}.")
    first = None
    for _, base in bases:
        walked = services.walk(goal, start, base, "", progress, step_cache)
        if walked.ok:
            walk, pre_releases = walked.value
            reached = _step_onto(services, goal, walk.end, walk, pre_releases, support, torso,
                                 progress)
        else:
            reached = walked
        if reached.ok or reached.code in (ErrorCode.CANCELED, ErrorCode.TIMED_OUT):
            return reached
        if first is None:
            first = reached  # the nearest base's failure says the most
    return first


def _step_onto(services: Services, goal: TaskGoal, state: ContactState,
               walk: LocomotionResult | None, pre_releases: list, support: str, torso: str,
               progress: Progress):
    """``_onto``'s plan from ``state``, where ``walk`` (None: none) and the releases before
    it have taken the robot: the step of ``torso`` onto ``support``."""
    builder = services.builder(goal.start)
    cost = 0.0
    if walk is not None:
        add_releases(builder, pre_releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
        add_walk(builder, walk, 0)
        cost = walk.cost
    progress.stage = "step onto the torso"
    stepped = _step(services, goal, state, torso, support, "step on", progress)
    if not stepped.ok:
        return stepped
    state, releases, planned, end, c_e = stepped.value
    options = services.locomotion_options(goal)
    index = len(walk.steps) if walk is not None else 0
    add_releases(builder, releases, LOCOMOTION, index, state.grounded_end_effector)
    onto = WalkStep(state.grounded_end_effector, torso, "", 0, support,
                    planned.goal_rotation_index, planned, options.w_edge * c_e)
    add_walk(builder, LocomotionResult([onto], end, onto.cost, 2), index)
    notes = {"steps": index + 1, "stepped_on": torso}
    return Outcome.success((builder.build(copy.deepcopy(end), cost + onto.cost, notes), end))
