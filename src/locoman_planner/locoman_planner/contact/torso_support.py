"""The torso's support for a DUAL_ARM_MANIPULATION from a start on an arm (the MAR).

The torso (a carrying_base end effector) steps onto a support first, after a walk on the
arms when it cannot reach it from where the robot stands. The support is chosen as
loco-manipulation chooses its base (the paper's eq. 2): best first over the torso's
groundings (support b, rotation index r_b), minimising w_l c_l(b) + w_m c_m, with
c_l(b) = |b - b_start| / |sigma - b_start| (sigma: the centroid of both objects and both
places). Each grounding enters the queue with the bound w_l c_l(b), and when it comes out
first the two arms' candidates are found by IK with the torso standing there at home (the
bound becomes w_l c_l + w_m times the best pair's static bound of c_m). An evaluated
grounding that comes out first is tried in full: the walk, the torso's step at r_b, then
the dual-arm plan with the torso joint at home (the posture the bound assumed). The search
stops once no grounding left can beat the best plan found by more than the optimality
gap, or when the time to improve is over.

The plan's cost is eq. 2's: w_l c_l(b) on the torso's step (the walk's own step costs are
not part of it), plus the dual-arm plan's w_m c_m.
"""

from __future__ import annotations

import copy
import dataclasses
import heapq
from collections.abc import Callable

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.spatial import ROTATION_INDICES
from locoman_common.state import ContactState
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.loco_manipulation import Grounding, search_groundings
from locoman_planner.contact.locomotion import LocomotionResult, WalkStep
from locoman_planner.contact.plan import LOCOMOTION, TaskPlan
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, add_releases, add_walk, joined
from locoman_planner.contact.step_off import step_to
from locoman_planner.motion.ik import chain_reach

_STOPS = (ErrorCode.CANCELED, ErrorCode.TIMED_OUT)

BoundThere = Callable[[Services, TaskGoal, Progress], Outcome[float]]
PlanThere = Callable[[Services, TaskGoal, Progress, np.ndarray], Outcome[TaskResult]]


def plan_onto_carrying_base(services: Services, goal: TaskGoal, progress: Progress,
                            bound_there: BoundThere, plan_there: PlanThere
                            ) -> Outcome[TaskResult]:
    """The plan of a dual-arm goal whose start stands on an arm: the torso onto the support
    of least eq. 2 cost, then ``plan_there`` (with the shared joints at home) from there.
    ``bound_there``: the static bound of c_m from a start on the torso."""
    queue = _groundings(services, goal)
    if not queue:
        return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                               f"No free support lets both arms of {services.robot.name}, "
                               "standing on its torso there, reach both objects and both "
                               "places.")
    return _Search(services, goal, progress, bound_there, plan_there).run(queue)


def _points(services: Services, goal: TaskGoal) -> list[np.ndarray]:
    """Both objects and both places (world, m)."""
    scene, points = services.scene, []
    for object_id, place in ((goal.object_id, goal.place_support),
                             (goal.second_object_id, goal.second_place_support)):
        latch = goal.start.object_latches[object_id]  # (the goal is checked)
        points += [scene.object_pose(object_id, latch).translation,
                   scene.supports[place].pose.translation]
    return points


def _groundings(services: Services, goal: TaskGoal) -> list[Grounding]:
    """A heap of the torso's groundings on free supports (not a place) from which both
    arms' chains are long enough for both objects and both places, each with the bound
    w_l c_l(b); ties go to the support nearer the farthest of them. No IK."""
    robot, scene, start = services.robot, services.scene, goal.start
    arms = [e.id for e in robot.end_effectors.values() if e.groundable]
    points = _points(services, goal)
    sigma = np.mean(points, axis=0)
    b_start = scene.supports[start.base_support].pose.translation
    places = {goal.place_support, goal.second_place_support}
    queue = []
    for torso in (e.id for e in robot.end_effectors.values() if e.carrying_base):
        arm_reach = min(chain_reach(robot.rooted(torso), robot.end_effectors[a].interface_link)
                        for a in arms)
        for support in scene.supports.values():
            if start.occupant(support.id) or support.id in places:
                continue
            position = support.pose.translation
            farthest = max(float(np.linalg.norm(position - p)) for p in points)
            if farthest > arm_reach:
                continue
            c_l = float(np.linalg.norm(position - b_start)
                        / max(np.linalg.norm(sigma - b_start), 1e-9))
            for r_b in ROTATION_INDICES:
                queue.append(Grounding(goal.w_locomotion * c_l, farthest, support.id, r_b,
                                       torso, "", c_l, False))
    heapq.heapify(queue)
    return queue


class _Search:
    """The best-first search over the torso's groundings and what it has learnt: the
    walks' planned steps, the failures and the cheapest plan found (its eq. 2 cost)."""

    def __init__(self, services: Services, goal: TaskGoal, progress: Progress,
                 bound_there: BoundThere, plan_there: PlanThere) -> None:
        self.services, self.goal, self.progress = services, goal, progress
        self.bound_there, self.plan_there = bound_there, plan_there
        self.failures: list[Outcome] = []  # of the groundings costed, then of those tried
        self.tried: list[Outcome] = []
        self.steps: dict = {}
        self.best: tuple[float, Outcome[TaskResult]] | None = None

    def run(self, queue: list[Grounding]) -> Outcome[TaskResult]:
        stopped = search_groundings(
            queue, self.progress, self.services.options.optimality_gap,
            lambda: None if self.best is None else self.best[0], self.cost, self.attempt)
        return stopped if stopped is not None else self.answer()

    def standing(self, entry: Grounding) -> ContactState:
        """The start as if the torso stood as ``entry`` says, the robot at home."""
        state = copy.copy(self.goal.start)
        state.grounded_end_effector, state.base_support = entry.end_effector, entry.support
        state.base_rotation_index = entry.rotation_index
        state.q = self.services.robot.home.copy()
        return state

    def cost(self, entry: Grounding, queue: list[Grounding]) -> None:
        """Cost the grounding's dual-arm candidates (IK at the grasps and places); back into
        the queue with that bound if it has any."""
        self.progress.stage = "dual-arm candidates"
        state = self.standing(entry)
        checked = self.services.paths.check_state(state)
        bound = self.bound_there(self.services, dataclasses.replace(self.goal, start=state),
                                 self.progress) if checked.ok else checked
        if not bound.ok:
            if bound.code not in _STOPS:
                self.failures.append(bound)
            return
        heapq.heappush(queue, dataclasses.replace(
            entry, key=entry.key + self.goal.w_manipulation * bound.value, bound=bound.value))

    def attempt(self, entry: Grounding) -> Outcome | None:
        """The torso onto the grounding (after a walk if need be), then the dual-arm plan;
        kept as ``best`` if it is the cheapest. None to go on, or the failure that stops
        the search (canceled, out of time)."""
        services, goal = self.services, self.goal
        relocation = goal.w_locomotion * entry.c_l
        reached = self.onto(entry, relocation)
        if reached.ok:
            prefix, end = reached.value
            rest = self.plan_there(services, dataclasses.replace(goal, start=end),
                                   self.progress, services.robot.home)
            planned = joined(prefix, rest) if rest.ok else rest
        else:
            planned = reached
        if not planned.ok:
            if planned.code in _STOPS:
                return planned
            self.tried.append(planned)
            return None
        cost = planned.value.plan.cost
        if self.best is None or cost < self.best[0]:
            self.best = (cost, planned)
            self.progress.best_cost = cost
        return None

    def onto(self, entry: Grounding, cost: float) -> Outcome[tuple[TaskPlan, ContactState]]:
        """(the plan that ends with the torso latched as ``entry`` says, costing ``cost``,
        the state there): from where the robot stands if the torso's chain is long enough,
        else (or if that fails) after a walk on the arms to the nearest base within the
        torso's reach that works."""
        services, goal = self.services, self.goal
        robot, scene, start = services.robot, services.scene, goal.start
        target = scene.supports[entry.support].pose.translation
        step = {a: chain_reach(robot.rooted(a), robot.end_effectors[entry.end_effector]
                               .interface_link)
                for a in (e.id for e in robot.end_effectors.values() if e.groundable)}
        first = None
        if np.linalg.norm(scene.supports[start.base_support].pose.translation - target) <= \
                step[start.grounded_end_effector]:
            first = self.step_onto(start, None, [], entry, cost)
            if first.ok or first.code in _STOPS:
                return first
        # The bases the torso's support is within reach of, nearest first (the reach bound is
        # loose, a close base is not).
        places = (goal.place_support, goal.second_place_support)
        bases = sorted((float(np.linalg.norm(s.pose.translation - target)), s.id)
                       for s in scene.supports.values()
                       if s.id != entry.support and not start.occupant(s.id)
                       and s.id not in places
                       and np.linalg.norm(s.pose.translation - target) <= min(step.values()))
        for _, base in bases:
            walked = services.walk(goal, start, base, "", self.progress, self.steps)
            if walked.ok:
                walk, pre_releases = walked.value
                reached = self.step_onto(walk.end, walk, pre_releases, entry, cost)
            else:
                reached = walked
            if reached.ok or reached.code in _STOPS:
                return reached
            if first is None:
                first = reached  # the nearest base's failure says the most
        return first or Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                                        f"No support lets the torso reach {entry.support}.")

    def step_onto(self, state: ContactState, walk: LocomotionResult | None,
                  pre_releases: list, entry: Grounding, cost: float
                  ) -> Outcome[tuple[TaskPlan, ContactState]]:
        """``onto``'s plan from ``state``, where ``walk`` (None: none) and the releases before
        it have taken the robot: the torso's step onto its support, ``cost`` on it."""
        goal, torso = self.goal, entry.end_effector
        builder = self.services.builder(goal.start)
        index = 0
        if walk is not None:
            add_releases(builder, pre_releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
            index = add_walk(builder, walk, 0, [0.0] * len(walk.steps))
        self.progress.stage = "step onto the torso"
        stepped = step_to(self.services, goal, state, torso, entry.support, "step on",
                          self.progress, entry.rotation_index)
        if not stepped.ok:
            return stepped
        state, releases, planned, end, _ = stepped.value
        add_releases(builder, releases, LOCOMOTION, index, state.grounded_end_effector)
        onto = WalkStep(state.grounded_end_effector, torso, "", 0, entry.support,
                        planned.goal_rotation_index, planned, cost)
        add_walk(builder, LocomotionResult([onto], end, cost, 2), index)
        notes = {"steps": index + 1, "stepped_on": torso}
        return Outcome.success((builder.build(copy.deepcopy(end), cost, notes), end))

    def answer(self) -> Outcome[TaskResult]:
        """The best plan found, or why none was."""
        if self.best is not None:
            return self.best[1]
        failures = self.tried or self.failures  # a tried grounding's failure says the most
        if not failures:
            return Outcome.failure(ErrorCode.NO_CONTACT_SEQUENCE,
                                   f"No free support lets both arms of "
                                   f"{self.services.robot.name}, standing on its torso there, "
                                   "reach both objects and both places.")
        first = failures[0]
        return Outcome.failure(first.code, f"The torso cannot stand where the two arms do "
                                           f"the task: {first.message}")
