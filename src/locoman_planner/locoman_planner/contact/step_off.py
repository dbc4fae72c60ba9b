"""Stepping off a carrying base (the MAR's torso) onto an arm.

A paper task from a start on the torso (as a dual-arm task leaves the robot): an arm steps
onto a free support within its reach (not the task's place), the one nearest the task's
goal (the target support, or midway between the object and its place) that it can latch
on, and the robot then stands on that arm. The task is planned from there as usual: its
first motion releases the torso (unlatched, then retreated along its support's axis), as
any trailing foot that a motion would drag. The step costs as a walking step
(w_v c_v + w_e c_e).

The plan is the step followed by the task's own plan, on one timeline. The other way, onto
the torso for a dual-arm task from an arm, is contact/torso_support.py.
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
from locoman_planner.contact.services import Services, add_releases, add_walk, joined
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


def step_to(services: Services, goal: TaskGoal, state: ContactState, moving: str,
            support: str, tag: str, progress: Progress, rotation_index: int = 0):
    """(the state once what the motion would drag is released, the releases, the motion,
    the state after it, its c_e): ``moving`` onto ``support`` from ``state`` at
    ``rotation_index`` (0: the least static torque); or why not."""
    paths = services.paths
    freed = services.freed(state, moving)
    if not freed.ok:
        return freed
    state, releases = freed.value
    path = paths.plan(PathRequest(
        state, goal_interface=support, moving_end_effector=moving, cartesian_approach=True,
        goal_rotation_index=rotation_index,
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
        stepped = step_to(services, goal, start, arm, support, "step off", progress)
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
