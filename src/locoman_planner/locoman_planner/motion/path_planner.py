"""The path-planning layer: from a latched state to latched-ready on another SI (or to a
joint goal), collision-free, within limits, timed, and with its torque cost known.

A motion to an SI is: a Cartesian retreat from the SI the moving end effector is at (if
any), a joint-space transfer (RRTConnect, shortcut), and a Cartesian approach of
``approach_distance`` along the target SI's axis. Each piece starts and ends at rest.
Joint vectors are in physical order at this module's boundary.

Every motion returned is certified collision-free between its samples, not only at them
(``motion.certified``): every timed piece, chord by chord with the timing's deviation from
the chords reserved, or, for a transfer timed at rest at each waypoint, its polyline. No
robot or held-object point penetrates anything by more than the 1 mm contact tolerance at
any instant. A transfer is planned first kept ``planning_clearance`` off everything, its
edges checked at the joint resolution, which makes its certificate quick; only if that
fails, with every edge certified as the RRT and the shortcutting make it.

The goals of a motion to an SI are found in ``motion.goals``, its pieces timed, certified
and costed in ``motion.finish``; the options and requests are ``motion.path_request``'s, the
contact state's context ``motion.context``'s (this module gives their names too).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.spatial import rotation_index_of
from locoman_common.state import ContactState
from locoman_planner.model.collision import CollisionModel
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.motion.cartesian import cartesian_line
from locoman_planner.motion.context import StateContext, state_key
from locoman_planner.motion.finish import (
    PlannedPath,
    Segment,
    planned_path,
    sample_window,
    time_within_limits,
)
from locoman_planner.motion.goals import InterfaceGoals
from locoman_planner.motion.ik import inside_limits
from locoman_planner.motion.joint_path import plan_joint_path
from locoman_planner.motion.loads import Loads, load_ratios
from locoman_planner.motion.margin import Floor, refused_for_margin, rest_floor
from locoman_planner.motion.path_request import PathOptions, PathRequest, held_still_joints
from locoman_planner.motion.timing import Trajectory

__all__ = ["REQUEST_SEEDS", "PathOptions", "PathPlanner", "PathRequest", "PlannedPath", "Segment",
           "StateContext"]


class PathPlanner:
    """Plans motions in one scene. Not thread-safe: one planner per thread."""

    def __init__(self, scene: Scene, options: PathOptions) -> None:
        self.scene = scene
        self.robot = scene.robot
        self.options = options
        self._collision_models: dict[str, CollisionModel] = {}
        self._contexts: dict[tuple, StateContext] = {}
        self.goals = InterfaceGoals(scene, options)
        # The least static floor (``motion.margin``) of the motions and candidates dropped
        # only for the margin (above 1 - margin, within the limit) since it was last reset:
        # what a failure names when no plan keeps the margin. A task planner resets it per
        # goal; ``plan`` looks at its own.
        self.blocked: Floor | None = None

    @property
    def ceiling(self) -> float:
        """The fraction of each limit that motions are planned to: 1 - margin."""
        return self.options.ceiling

    def note_floor(self, floor: Floor) -> None:
        """Record a candidate's static floor (kept when the margin alone rules it out)."""
        if self.ceiling < floor.ratio <= 1.0 and (self.blocked is None or floor < self.blocked):
            self.blocked = floor

    def rest_floor(self, state: ContactState, q: np.ndarray) -> Floor:
        """The static floor of holding still at ``q`` (model order, rad) in ``state``."""
        context = self.context(state)
        names = list(context.rooted.model.names[1:])
        return rest_floor(context.dynamics, q, names,
                          tuple(g.object_id for g in state.grasps()))

    # --- contact states ---------------------------------------------------------------

    def context(self, state: ContactState) -> StateContext:
        key = state_key(state)
        if key not in self._contexts:
            if len(self._contexts) > 256:
                self._contexts.clear()
            root = state.grounded_end_effector
            rooted = self.robot.rooted(root)
            if root not in self._collision_models:
                self._collision_models[root] = CollisionModel(rooted, self.scene)
            base = state.base_pose(self.scene)
            self._contexts[key] = StateContext(
                rooted, base,
                self._collision_models[root].context(base, state.object_poses(self.scene),
                                                     state.grasps()),
                GroundedDynamics(rooted, self.scene, base, state.grasps()),
                rooted.to_model(self.robot.velocity_limit),
                rooted.to_model(self.robot.acceleration_limit), self.options.certify)
        return self._contexts[key]

    def check_state(self, state: ContactState, what: str = "start") -> Outcome[StateContext]:
        """The state's context, or why the state is unusable (limits, collision)."""
        robot = self.robot
        if not np.all(np.isfinite(state.q)) or len(state.q) != robot.nq:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"The {what} joint positions must be {robot.nq} finite numbers.")
        outside = (state.q < robot.lower - 1e-9) | (state.q > robot.upper + 1e-9)
        if np.any(outside):
            j = int(np.argmax(outside))
            return Outcome.failure(
                ErrorCode.START_STATE_INVALID if what == "start" else ErrorCode.INVALID_GOAL,
                f"The {what} position of {robot.joint_names[j]} ({state.q[j]:.4f} rad) is "
                f"outside its limits [{robot.lower[j]:.4f}, {robot.upper[j]:.4f}].")
        context = self.context(state)
        hits = context.collision.colliding_pairs(context.rooted.to_model(state.q))
        if hits:
            kind, a, b = hits[0]
            return Outcome.failure(
                ErrorCode.START_STATE_INVALID if what == "start" else ErrorCode.TARGET_IN_COLLISION,
                f"The {what} configuration is in {'self-' if kind == 'self' else ''}collision: "
                f"{a.split('#')[0]} with {b.split('#')[0]}"
                + (f" (and {len(hits) - 1} more pairs)." if len(hits) > 1 else "."))
        return Outcome.success(context)

    def moving_end_effector(self, state: ContactState, requested: str) -> Outcome[str]:
        ees = self.robot.end_effectors
        if requested:
            if requested not in ees:
                return Outcome.failure(ErrorCode.UNKNOWN_END_EFFECTOR,
                                       f"{self.robot.name} has no end effector {requested!r} "
                                       f"(it has {', '.join(ees)}).")
            if requested == state.grounded_end_effector:
                return Outcome.failure(ErrorCode.INVALID_GOAL,
                                       f"{requested} is the grounded end effector; it cannot move.")
            return Outcome.success(requested)
        # A walking foot first (the paper's modes); else any other, such as the torso's of a
        # one-arm MAR, which stands on its arm.
        for ee in sorted(ees.values(), key=lambda e: not e.groundable):
            if ee.id != state.grounded_end_effector:
                return Outcome.success(ee.id)
        return Outcome.failure(ErrorCode.INVALID_GOAL, "No end effector is free to move.")

    def leaving(self, state: ContactState, ee: str,
                q: np.ndarray) -> tuple[str, np.ndarray | None, int]:
        """The SI that ``ee`` (or the object it holds) is latched-ready on at ``q``, that
        SI's axis in world (the way out) and the rotation index; ("", None, 0) when it is
        at none."""
        context = self.context(state)
        rooted = context.rooted
        data = rooted.model.createData()
        pin.framesForwardKinematics(rooted.model, data, rooted.to_model(q))
        ee_pose = context.base_pose * data.oMf[rooted.frame_id(
            self.robot.end_effectors[ee].interface_link)]
        mine = [ee_pose]
        grasp = state.grasp_of(ee)
        if grasp is not None:
            held = self.scene.objects[grasp.object_id]
            placed = ee_pose * grasp.object_in_ee_si(self.scene)
            mine += [placed * i.pose for i in held.interfaces.values()
                     if i.id != grasp.interface]
        candidates = [(s.id, s.pose) for s in self.scene.supports.values()]
        for object_id, placed in state.object_poses(self.scene).items():
            for interface in self.scene.objects[object_id].interfaces.values():
                candidates.append((interface.id, placed * interface.pose))
        tolerance = self.options.at_si_tolerance
        for pose in mine:
            for interface_id, si_pose in candidates:
                if np.linalg.norm(si_pose.translation - pose.translation) > tolerance:
                    continue
                r, distance, angle = rotation_index_of(si_pose, pose)
                if distance <= tolerance and angle <= 10 * tolerance:
                    return interface_id, si_pose.rotation[:, 2].copy(), r
        return "", None, 0

    # --- planning ---------------------------------------------------------------------

    def plan(self, request: PathRequest,
             should_stop: Callable[[], bool] | None = None) -> Outcome[PlannedPath]:
        began = time.monotonic()
        deadline = began + request.max_planning_time
        stop = should_stop or (lambda: False)
        if not 0 <= request.seed < REQUEST_SEEDS:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"seed must be an integer in 0..{REQUEST_SEEDS - 1}, not "
                                   f"{request.seed}.")
        checked = self.check_state(request.start)
        if not checked.ok:
            return checked
        moving = self.moving_end_effector(request.start, request.moving_end_effector)
        if not moving.ok:
            return moving
        outer, self.blocked = self.blocked, None
        outcome = self._plan_checked(request, checked.value, moving.value, deadline, stop)
        outcome = refused_for_margin(outcome, self.options.margin, self.blocked)
        if outer is not None:
            self.note_floor(outer)
        if outcome.ok:
            outcome.value.planning_time = time.monotonic() - began
        return outcome

    def _plan_checked(self, request, context, moving, deadline, stop) -> Outcome[PlannedPath]:
        held = held_still_joints(self.robot, request.start, moving, request.hold_still)
        goal = request.start.q if request.held_posture is None else request.held_posture
        if request.goal_q is not None and np.any(np.asarray(request.goal_q)[held] != goal[held]):
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "goal_q moves a joint that hold_still holds elsewhere.")
        # Joints already where they are held stay still; the others move there on the way.
        locked = context.rooted.model_of_physical[held[goal[held] == request.start.q[held]]]
        if request.goal_q is not None:
            return self._plan_to_joints(request, context, moving, deadline, stop, locked)
        return self._plan_to_interface(request, context, moving, deadline, stop, locked)

    def retreat(self, state: ContactState, moving: str) -> Outcome[PlannedPath]:
        """Only the Cartesian retreat of ``moving`` from the SI it is at (after unlatching)."""
        checked = self.check_state(state)
        if not checked.ok:
            return checked
        context = checked.value
        leaving, way_out, _ = self.leaving(state, moving, state.q)
        if not leaving:
            return Outcome.failure(ErrorCode.INVALID_GOAL, f"{moving} is at no SI to retreat from.")
        link = self.robot.end_effectors[moving].interface_link
        line = self._cartesian(context, link, context.rooted.to_model(state.q),
                               way_out * self.options.approach_distance)
        if not line.ok:
            return line
        return self.finish(context, state, [("retreat", line.value, leaving, "")], moving, 0)

    def _plan_to_joints(self, request, context, moving, deadline, stop,
                        locked) -> Outcome[PlannedPath]:
        goal = np.asarray(request.goal_q, dtype=float)
        goal_state = replace(request.start, q=goal)
        checked = self.check_state(goal_state, "goal")
        if not checked.ok:
            return checked
        rooted = context.rooted
        return self.with_transfer(context, request.start, moving, 0,
                                   rooted.to_model(request.start.q), rooted.to_model(goal),
                                   [], ("", ""), [], request.seed, deadline, stop, locked)

    def _plan_to_interface(self, request, context, moving, deadline, stop,
                           locked) -> Outcome[PlannedPath]:
        state = request.start
        goals = self.goals.find(request, context, moving, deadline)
        if not goals.ok:
            return goals
        rooted = context.rooted
        link = self.robot.end_effectors[moving].interface_link
        q0 = rooted.to_model(state.q)
        pieces = []
        leaving, way_out, _ = (self.leaving(state, moving, state.q) if request.cartesian_approach
                               else ("", None, 0))
        if leaving:
            retreat = self._cartesian(context, link, q0, way_out * self.options.approach_distance)
            if retreat.ok:
                pieces.append(("retreat", retreat.value, leaving, ""))
                q0 = retreat.value[-1]
            elif leaving not in self.scene.parked_interfaces():
                return retreat
            # else: at a parked module's SI it is latched to nothing; the transfer leaves it
        target = request.goal_interface
        failures = []
        for _, r, q_pre, approach in goals.value:
            after = [("approach", approach, "", target)] if approach is not None else []
            planned = self.with_transfer(context, state, moving, r, q0, q_pre, pieces,
                                          (leaving, target), after, request.seed, deadline, stop,
                                          locked)
            if planned.ok or planned.code == ErrorCode.CANCELED:
                return planned
            failures.append(planned)
        worst = failures[0] if failures else Outcome.failure(ErrorCode.NO_PATH, "No path found.")
        return Outcome.failure(worst.code, worst.message)

    def with_transfer(self, context, state, moving, r, q_from, q_to, before, ends, after,
                      seed, deadline, stop, locked=None) -> Outcome[PlannedPath]:
        """The pieces ``before``, a transfer from ``q_from`` to ``q_to`` (model order;
        ``ends``: the SIs it leaves and goes to) and the pieces ``after``, timed and
        certified. For each seed of ``_seeds``: first a path kept planning_clearance off
        everything, then, if its timed motion cannot be certified, a path whose every edge
        is certified as it is made. A path that cannot be found in time ends the search;
        one whose timed motion cannot be certified is tried again with the next seed.
        ``locked``: model q indices the transfer keeps still."""
        kinds = (False, True) if self.options.planning_clearance > 0 else (True,)
        last = Outcome.failure(ErrorCode.NO_PATH, "No path found.")
        for attempt in _seeds(seed):
            for certified in kinds:
                if stop():
                    return Outcome.failure(ErrorCode.CANCELED, "Path planning was canceled.")
                transfer = self._transfer(context, q_from, q_to, attempt, deadline, stop,
                                          certified, locked)
                if not transfer.ok:
                    if transfer.code == ErrorCode.CANCELED or certified:
                        return transfer
                    last = transfer
                    continue
                steps = [*before, ("transfer", transfer.value, *ends), *after]
                planned = self.finish(context, state, steps, moving, r, certified)
                if planned.ok or planned.code != ErrorCode.NO_PATH:
                    return planned  # a limit, not the path: another path will not do
                last = planned
        return last

    def rest_bound(self, request: PathRequest) -> Outcome[float]:
        """A lower bound, from IK alone, on the largest torque ratio the robot needs for the
        motion ``request`` asks for (a goal SI), holding still at its two ends included:
        the larger of the static torque ratio at the start and the least one over the goal
        configurations of every rotation index asked for. Fails as ``plan`` would when the
        start is unusable or no goal configuration exists; ``plan`` then reuses the IK."""
        deadline = time.monotonic() + request.max_planning_time
        checked = self.check_state(request.start)
        if not checked.ok:
            return checked
        context = checked.value
        moving = self.moving_end_effector(request.start, request.moving_end_effector)
        if not moving.ok:
            return moving
        goals = self.goals.find(request, context, moving.value, deadline)
        if not goals.ok:
            return goals
        start = context.static_loads(context.rooted.to_model(request.start.q)).torque
        return Outcome.success(max(start, goals.value[0].torque_ratio))

    def _cartesian(self, context, link, q, shift_world):
        """A straight move of ``link`` by ``shift_world`` (m, world frame), orientation kept."""
        rooted = context.rooted
        data = rooted.model.createData()
        pin.framesForwardKinematics(rooted.model, data, q)
        shift = pin.SE3(np.eye(3), context.base_pose.rotation.T @ shift_world)
        goal = shift * data.oMf[rooted.frame_id(link)]
        return cartesian_line(rooted, link, q, goal, context.is_valid, self.options.cartesian_step)

    def joint_path(self, context: StateContext, q_from: np.ndarray, q_to: np.ndarray,
                   seed: int, max_planning_time: float) -> Outcome[np.ndarray]:
        """A joint path from ``q_from`` to ``q_to`` (model order) whose polyline is
        certified free, planned as a motion's transfer is (``_transfer``: kept
        planning_clearance off everything first, else with every edge certified)."""
        deadline = time.monotonic() + max_planning_time
        kinds = (False, True) if self.options.planning_clearance > 0 else (True,)
        for certified in kinds:
            path = self._transfer(context, q_from, q_to, seed, deadline, lambda: False, certified)
            if path.ok and (certified or context.path_is_free(path.value)):
                return path
        return path

    def _transfer(self, context, q_from, q_to, seed, deadline, stop,
                  certified: bool, locked: np.ndarray | None = None) -> Outcome[np.ndarray]:
        """A joint path (model order). Not ``certified``: kept planning_clearance off every
        moving pair (less where its ends are closer), its edges checked every
        ``resolution`` rad only, for ``finish`` to certify once timed; with room to spare
        that certificate takes few steps, and the planning takes half the time left at most
        (where the clearance closes a passage, the rest is for the other kind).
        ``certified``: every edge certified as it is made."""
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return Outcome.failure(ErrorCode.NO_PATH,
                                   "max_planning_time ran out before the joint path was planned.")
        options = replace(self.options.rrt,
                          max_planning_time=min(remaining, self.options.rrt.max_planning_time))
        # The joint path keeps IK's margin inside the limits, except where an end already
        # lies nearer (a start state the robot is in).
        lower, upper = inside_limits(context.rooted.model.lowerPositionLimit,
                                     context.rooted.model.upperPositionLimit,
                                     self.options.ik.position_margin)
        lower, upper = np.minimum(lower, np.minimum(q_from, q_to)), np.maximum(
            upper, np.maximum(q_from, q_to))
        if certified:
            return plan_joint_path(lower, upper, q_from, q_to, context.is_valid, options, seed,
                                   stop, motion_is_valid=context.motion_is_valid, locked=locked)
        collides = context.collides_keeping(self.options.planning_clearance, q_from, q_to)
        return plan_joint_path(lower, upper, q_from, q_to, lambda q: not collides(q),
                               replace(options, max_planning_time=0.5 * options.max_planning_time),
                               seed, stop, locked=locked)

    def finish(self, context: StateContext, state: ContactState, steps: list, moving: str,
               r: int, transfer_certified: bool = False) -> Outcome[PlannedPath]:
        """The pieces ``steps`` ((kind, model-order waypoints, from SI, to SI)) of a motion of
        ``moving`` in ``state`` timed, certified collision-free between their samples,
        slowed down while a load is over the ceiling, and costed (``motion.finish``); a
        motion over it even at rest notes its static floor. ``transfer_certified``: the
        transfer's polyline is certified free already."""
        timed = time_within_limits(context, steps, self.options, transfer_certified)
        if not timed.ok:
            return timed
        if timed.value.scale <= 0.0:  # holding still somewhere on it is over the ceiling already
            self.note_floor(self._motion_floor(context, state, timed.value.trajectory))
        return planned_path(context, state, timed.value, moving, r, self.options)

    def _motion_floor(self, context, state, trajectory: Trajectory) -> Floor:
        """The static floor of a model-order motion: holding still at its most loaded
        sample."""
        rest = np.zeros_like(trajectory.q)
        torques, wrenches, _ = load_ratios(context.dynamics, trajectory.q, rest, rest)
        k = int(np.argmax(np.maximum(torques, wrenches)))
        return self.rest_floor(state, trajectory.q[k])

    def window_loads(self, state: ContactState, trajectory: Trajectory, start_time: float,
                     end_time: float) -> Loads:
        """Largest loads over the samples of ``trajectory`` (physical order) from
        ``start_time`` to ``end_time`` (s, both included), the robot in ``state``."""
        context = self.context(state)
        window = sample_window(trajectory.t, start_time, end_time)
        rooted = context.rooted
        torques, wrenches, _ = load_ratios(
            context.dynamics, rooted.to_model(trajectory.q[window].T).T,
            rooted.to_model(trajectory.v[window].T).T, rooted.to_model(trajectory.a[window].T).T)
        return Loads(float(torques.max()), float(wrenches.max()))


REQUEST_SEEDS = 2 ** 32  # a request's seed is a uint32 (the messages' type)


def _seeds(seed: int, tries: int = 3):
    """The request's seed, then seed + k 2^32: the paths to try, in order, when a timed
    path collides between the states it was checked at. Distinct for every (seed, k), and
    never another request's own seed, so no two requests share a path attempt."""
    for k in range(tries):
        yield seed + k * REQUEST_SEEDS
