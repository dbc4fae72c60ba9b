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
"""

from __future__ import annotations

import dataclasses

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from locoman_planner.errors import ErrorCode, Outcome
from locoman_planner.model.collision import CollisionContext, CollisionModel
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import RootedModel
from locoman_planner.model.scene import Scene
from locoman_planner.model.spatial import ROTATION_INDICES, rotation_index_of
from locoman_planner.model.state import ContactState
from locoman_planner.motion.cartesian import cartesian_line
from locoman_planner.motion.certified import (CertifyOptions, certify_polyline,
                                              trajectory_reserve)
from locoman_planner.motion.ik import (IkOptions, inside_limits, latched_ready_target,
                                      least_loaded, solve_ik)
from locoman_planner.motion.joint_path import RrtOptions, plan_joint_path
from locoman_planner.motion.loads import SLOWDOWNS, Loads, load_ratios, loads_and_scale
from locoman_planner.motion.margin import (DEFAULT_MARGIN, Floor, margin_error,
                                           refused_for_margin, rest_floor)
from locoman_planner.motion.timing import TimingOptions, Trajectory, time_path


@dataclass
class PathOptions:
    """Options of the path-planning layer."""
    rrt: RrtOptions = field(default_factory=RrtOptions)
    ik: IkOptions = field(default_factory=IkOptions)
    timing: TimingOptions = field(default_factory=TimingOptions)
    certify: CertifyOptions = field(default_factory=CertifyOptions)
    approach_distance: float = 0.05  # m, Cartesian approach and retreat along the SI axis
    cartesian_step: float = 0.005  # m between IK solutions on a Cartesian line
    at_si_tolerance: float = 2e-3  # m (and 10x that in rad): an end effector this close to
    # an SI's mating pose is taken to be at that SI
    planning_clearance: float = 0.01  # m: a transfer is first planned keeping every moving
    # pair this far apart (less where its start or goal is closer), so that its certificate
    # is quick; a preference, not a limit: if that fails, the transfer is planned without
    # it. 0 = plan without it straight away.
    # Headroom, in [0, 0.5): every joint velocity, acceleration and torque and every SI load
    # component is planned to at most (1 - margin) of its limit (``motion.margin``). The
    # timing's own scales apply when they are lower.
    margin: float = DEFAULT_MARGIN

    def __post_init__(self) -> None:
        if margin_error(self.margin):
            raise ValueError(margin_error(self.margin))
        if self.approach_distance <= 0 or self.cartesian_step <= 0 or self.at_si_tolerance <= 0:
            raise ValueError("approach_distance, cartesian_step and at_si_tolerance must be > 0")
        if self.planning_clearance < 0:
            raise ValueError("planning_clearance must be >= 0")


@dataclass
class PathRequest:
    """One motion. The goal is ``goal_q`` (physical order, rad) or ``goal_interface``."""
    start: ContactState
    goal_q: np.ndarray | None = None
    goal_interface: str = ""
    goal_rotation_index: int = 0  # 1..4; 0 = the least static torque at the goal
    placed_interface: str = ""  # holding an object: its SI that goes onto goal_interface;
    # "" = its first SI other than the grasp
    moving_end_effector: str = ""  # "" = the first groundable end effector not grounded
    cartesian_approach: bool = True
    max_planning_time: float = 5.0  # s, the whole request
    seed: int = 0
    # End effectors whose posture is held (an arm carrying an object while the robot walks):
    # the joints that move them but not the moving end effector (``held_still_joints``) keep
    # their start values, or, with ``held_posture`` (physical order, rad; only those joints
    # are read), go there at the goal and stay there from then on.
    hold_still: tuple[str, ...] = ()
    held_posture: np.ndarray | None = None


@dataclass
class Segment:
    """One piece of a motion, on the motion's own timeline (s), with the largest torque and
    SI load ratios over its own samples (start and end included)."""
    kind: str  # "retreat", "transfer" or "approach"
    start_time: float
    end_time: float
    from_interface: str = ""
    to_interface: str = ""
    max_torque_ratio: float = 0.0  # max over time and joints of |tau_i| / tau_limit_i
    max_wrench_ratio: float = 0.0  # max over the latched SIs and load components


@dataclass
class PlannedPath:
    trajectory: Trajectory  # physical joint order
    segments: list[Segment]
    moving_end_effector: str
    goal_rotation_index: int  # 0 for a joint goal
    max_torque_ratio: float  # over the whole motion (the max over its segments)
    max_wrench_ratio: float
    margin: float = 0.0  # the margin it was planned to keep (PathOptions.margin)
    planning_time: float = 0.0
    state: ContactState | None = None  # the contact state the motion runs in (q: its start)
    start_rest: Loads = Loads(0.0, 0.0)  # static loads holding still at its first sample
    end_rest: Loads = Loads(0.0, 0.0)  # ... and at its last


@dataclass
class StateContext:
    """Everything planning needs for one contact state, built once and cached."""
    rooted: RootedModel
    base_pose: pin.SE3
    collision: CollisionContext
    dynamics: GroundedDynamics
    max_velocity: np.ndarray  # model order
    max_acceleration: np.ndarray
    certify: CertifyOptions = field(default_factory=CertifyOptions)

    def is_valid(self, q: np.ndarray) -> bool:
        """The sample check at ``q`` (model order, rad)."""
        return not self.collision.in_collision(q)

    def motion_is_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The straight joint-space line from ``a`` to ``b`` (model order, both passed
        ``is_valid``) is certified free at every point (``motion.certified``)."""
        return certify_polyline(self.collision, np.array([a, b]), self.certify).free

    def path_is_free(self, waypoints: np.ndarray) -> bool:
        """The joint-space polyline through ``waypoints`` (model order) is certified free."""
        return certify_polyline(self.collision, waypoints, self.certify).free

    def trajectory_is_free(self, q: np.ndarray, period: float) -> bool:
        """Every sample of a timed trajectory (samples, joints; model order) ``period`` s
        apart passes the sample check, and the motion between them is certified free."""
        if not all(self.is_valid(x) for x in q):
            return False
        reserve = trajectory_reserve(self.collision, self.max_acceleration, period)
        return certify_polyline(self.collision, q, self.certify, reserve).free

    def static_loads(self, q: np.ndarray) -> Loads:
        """Loads of holding still at ``q`` (model order, rad) in this contact state."""
        ratios = load_ratios(self.dynamics, q[None, :], np.zeros((1, len(q))), np.zeros((1, len(q))))
        return Loads(float(ratios[0][0]), float(ratios[1][0]))


class PathPlanner:
    """Plans motions in one scene. Not thread-safe: one planner per thread."""

    def __init__(self, scene: Scene, options: PathOptions) -> None:
        self.scene = scene
        self.robot = scene.robot
        self.options = options
        self._collision_models: dict[str, CollisionModel] = {}
        self._contexts: dict[tuple, StateContext] = {}
        self._goals: dict[tuple, Outcome[list]] = {}  # goal candidates per request
        # The least static floor (``motion.margin``) of the motions and candidates dropped
        # only for the margin (above 1 - margin, within the limit) since it was last reset:
        # what a failure names when no plan keeps the margin. A task planner resets it per
        # goal; ``plan`` looks at its own.
        self.blocked: Floor | None = None

    @property
    def ceiling(self) -> float:
        """The fraction of each limit that motions are planned to: 1 - margin."""
        return 1.0 - self.options.margin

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
        key = _state_key(state)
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
        for ee in ees.values():
            if ee.groundable and ee.id != state.grounded_end_effector:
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
        held = self.held_still_joints(request.start, moving, request.hold_still)
        goal = request.start.q if request.held_posture is None else request.held_posture
        if request.goal_q is not None and np.any(np.asarray(request.goal_q)[held] != goal[held]):
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "goal_q moves a joint that hold_still holds elsewhere.")
        # Joints already where they are held stay still; the others move there on the way.
        locked = context.rooted.model_of_physical[held[goal[held] == request.start.q[held]]]
        if request.goal_q is not None:
            return self._plan_to_joints(request, context, moving, deadline, stop, locked)
        return self._plan_to_interface(request, context, moving, deadline, stop, locked)

    def held_still_joints(self, state: ContactState, moving: str,
                          hold_still: tuple[str, ...]) -> np.ndarray:
        """Physical indices of the joints that move an end effector of ``hold_still``
        relative to the grounded SI but do not move ``moving``'s SI."""
        robot, grounded = self.robot, state.grounded_end_effector
        rooted = robot.rooted(grounded)

        def joints(ee: str) -> np.ndarray:
            link = robot.end_effectors[ee].interface_link
            return rooted.physical_of_model[rooted.chain_q_indices(link)]

        held = [joints(ee) for ee in hold_still if ee != grounded]
        if not held:
            return np.zeros(0, dtype=int)
        return np.setdiff1d(np.concatenate(held), joints(moving))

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
        goal_state = dataclasses.replace(request.start, q=goal)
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
        goals = self._interface_goals(request, context, moving, deadline)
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
            if not retreat.ok:
                return retreat
            pieces.append(("retreat", retreat.value, leaving, ""))
            q0 = retreat.value[-1]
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
        goals = self._interface_goals(request, context, moving.value, deadline)
        if not goals.ok:
            return goals
        start = context.static_loads(context.rooted.to_model(request.start.q)).torque
        return Outcome.success(max(start, goals.value[0][0]))

    def _interface_goals(self, request, context, moving, deadline) -> Outcome[list]:
        """The goal candidates of a motion to an SI (``_goal_candidates``), once the request
        is checked; kept per request (IK is seeded, so the same request finds the same)."""
        scene, state = self.scene, request.start
        target = request.goal_interface
        if target not in scene.supports and target not in scene.interface_owner:
            return Outcome.failure(ErrorCode.UNKNOWN_INTERFACE,
                                   f"No SI {target!r} in the scene {scene.name}.")
        if target in scene.interface_owner and scene.interface_owner[target] in state.held_objects():
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"{target} belongs to an object the robot holds.")
        occupant = state.occupant(target) if target in scene.supports else ""
        if occupant:
            return Outcome.failure(ErrorCode.TARGET_OCCUPIED,
                                   f"The support {target} is already latched to {occupant}.")
        if request.goal_rotation_index not in (0, *ROTATION_INDICES):
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"goal_rotation_index must be 0..4, not {request.goal_rotation_index}.")
        placed = ""
        grasp = state.grasp_of(moving)
        if grasp is not None:
            obj = scene.objects[grasp.object_id]
            others = [i for i in obj.interfaces if i != grasp.interface]
            placed = request.placed_interface or (others[0] if others else "")
            if placed not in obj.interfaces or placed == grasp.interface:
                return Outcome.failure(ErrorCode.UNKNOWN_INTERFACE,
                                       f"{obj.id} has no free SI {placed!r} to place it by.")
        key = (_state_key(state), state.q.tobytes(), moving, target, placed, request.goal_rotation_index,
               request.cartesian_approach, request.seed, request.hold_still,
               None if request.held_posture is None else request.held_posture.tobytes())
        if key in self._goals:
            return self._goals[key]
        link = self.robot.end_effectors[moving].interface_link
        goals = self._goal_candidates(context, state, moving, link, target, placed, request,
                                      deadline)
        if time.monotonic() <= deadline:  # complete: no rotation index was skipped for time
            if len(self._goals) > 1024:
                self._goals.clear()
            self._goals[key] = goals
        return goals

    def _goal_candidates(self, context, state, moving, link, target, placed, request, deadline):
        """(static torque ratio at the end, rotation index, joint goal of the transfer,
        approach waypoints or None) for each rotation index that has a collision-free goal,
        least static torque first.

        The end effector's SI goes latched-ready on ``target``, or, when ``placed`` names an
        SI of the held object, that SI does. The approach runs along the target's axis."""
        rooted = context.rooted
        interface_pose = self.scene.interface_pose(target, state.object_poses(self.scene))
        normal = interface_pose.rotation[:, 2]
        carried = pin.SE3.Identity()  # the placed SI's frame -> the end effector's SI frame
        if placed:
            grasp = state.grasp_of(moving)
            obj = self.scene.objects[grasp.object_id]
            carried = obj.interfaces[placed].pose.inverse() * grasp.object_in_ee_si(
                self.scene).inverse()
        indices = [request.goal_rotation_index] if request.goal_rotation_index else list(ROTATION_INDICES)
        seed_q = state.q.copy()  # the IK moves the chain only: held joints go where held
        if request.held_posture is not None:
            held = self.held_still_joints(state, moving, request.hold_still)
            seed_q[held] = request.held_posture[held]
        seed_q = rooted.to_model(seed_q)
        # The whole seed is the generator's entropy (no reduction), so distinct seeds differ.
        rng = np.random.default_rng(request.seed)
        found, reasons = [], []
        for r in indices:
            if time.monotonic() > deadline:
                break
            ready = latched_ready_target(context.base_pose, interface_pose, r) * carried
            back = pin.SE3(np.eye(3), context.base_pose.rotation.T @ normal
                           * self.options.approach_distance)
            goal = back * ready if request.cartesian_approach else ready
            lines = {}

            def reachable(q, ready=ready):
                # A goal only counts if the straight approach from it is free as well.
                if not context.is_valid(q):
                    return False
                if not request.cartesian_approach:
                    return True
                line = cartesian_line(rooted, link, q, ready, context.is_valid,
                                      self.options.cartesian_step)
                lines["last"] = line
                return line.ok

            ik = solve_ik(rooted, link, goal, seed_q, self.options.ik, rng,
                          accept=reachable)
            if not ik.ok:
                line = lines.get("last")
                reasons.append(line if line is not None and not line.ok and "collides" in ik.message
                               else ik)
                continue
            # A redundant chain: among the configurations on the goal, the one that holds
            # still with the least load (the paper's "optimal kinetostatic configuration").
            # It keeps the clearance the transfers keep (less where the IK's solution is
            # closer): a posture folded against the structure would save torque at rest
            # and cost far more to plan a way into.
            collides = context.collision.keeping(self._margins(context, ik.value))
            settled = least_loaded(rooted, link, goal, ik.value, context.dynamics, self.options.ik,
                                   lambda q: not collides(q))
            if settled is not ik.value:
                kept = lines.get("last")
                if reachable(settled):
                    ik = Outcome.success(settled)
                else:
                    lines["last"] = kept
            approach = lines["last"].value if request.cartesian_approach else None
            end = approach[-1] if approach is not None else ik.value
            ratio = context.dynamics.torque_ratio(context.dynamics.torques(end))
            found.append((ratio, r, ik.value, approach))
        if not found:
            if time.monotonic() > deadline and not reasons:
                return Outcome.failure(ErrorCode.NO_PATH,
                                       f"max_planning_time ({request.max_planning_time:g} s) ran "
                                       "out before a goal configuration was found.")
            first = reasons[0]
            which = f"rotation index {indices[0]}" if len(indices) == 1 else "any rotation index"
            return Outcome.failure(first.code, f"No way onto {target} with {which}: {first.message}")
        found.sort(key=lambda item: item[0])
        return Outcome.success(found)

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
        collides = context.collision.keeping(self._margins(context, q_from, q_to))
        return plan_joint_path(lower, upper, q_from, q_to, lambda q: not collides(q),
                               replace(options, max_planning_time=0.5 * options.max_planning_time),
                               seed, stop, locked=locked)

    def _margins(self, context, *ends: np.ndarray) -> np.ndarray:
        """Per moving pair, the clearance to keep (m): ``planning_clearance``, or half the
        pair's clearance at the closest of ``ends`` (model order) where that is less."""
        clearances = np.min([context.collision.clearances(q) for q in ends], axis=0)
        return np.minimum(self.options.planning_clearance, 0.5 * np.maximum(clearances, 0.0))

    def finish(self, context, state, steps, moving, r,
               transfer_certified: bool = False) -> Outcome[PlannedPath]:
        """Time each piece, certify the timed motion collision-free between its samples,
        and cost it: loads per segment, over the segment's own samples. A motion whose
        torques or SI loads pass a limit at full speed is slowed down (the same path, its
        velocity limits scaled by s and its accelerations by s^2) until none does, if
        holding still along it is within the limits.
        ``transfer_certified``: the transfer's polyline is certified free already."""
        ceiling = self.ceiling
        timing = self.options.timing
        timing = replace(timing, velocity_scale=min(timing.velocity_scale, ceiling),
                         acceleration_scale=min(timing.acceleration_scale, ceiling))
        timed = self._time_pieces(context, steps, timing, transfer_certified)
        for attempt in range(SLOWDOWNS + 1):
            if not timed.ok:
                return timed
            trajectory, segments, transfer_certified = timed.value
            torques, wrenches, joints, scale = loads_and_scale(context.dynamics, trajectory,
                                                               ceiling)
            if scale <= 0.0:  # holding still somewhere on it is over the ceiling already
                self.note_floor(self._motion_floor(context, state, trajectory))
            if scale >= 1.0 or scale <= 0.0 or attempt == SLOWDOWNS:
                break  # within the limits, over them even at rest, or given up
            # The torques and loads are affine in 1/s^2 (RNEA's velocity terms are quadratic
            # in v): at ``scale`` every sample is within the limits. The samples of the
            # slower motion fall elsewhere on the path: a little slower still, and checked.
            scale *= 0.99
            timing = replace(timing, velocity_scale=timing.velocity_scale * np.sqrt(scale),
                             acceleration_scale=timing.acceleration_scale * scale,
                             jerk_limit=timing.jerk_limit * scale ** 1.5)
            timed = self._time_pieces(context, steps, timing, transfer_certified)
        for segment in segments:
            window = _window(trajectory.t, segment.start_time, segment.end_time)
            segment.max_torque_ratio = float(torques[window].max())
            segment.max_wrench_ratio = float(wrenches[window].max())
        torque, wrench = float(torques.max()), float(wrenches.max())
        kept = f" (a {self.options.margin:g} margin keeps it to {ceiling:g})" \
            if self.options.margin else ""
        if torque > ceiling:
            worst = context.rooted.model.names[int(joints[int(np.argmax(torques))]) + 1]
            return Outcome.failure(ErrorCode.TORQUE_LIMIT,
                                   f"The motion needs {torque:.3f} times the torque limit of "
                                   f"{worst}{kept}; move less load or choose another goal.")
        if wrench > ceiling:
            return Outcome.failure(ErrorCode.WRENCH_LIMIT,
                                   f"The motion loads a latched SI to {wrench:.3f} times its "
                                   f"limit{kept}; choose another goal or base.")
        rooted = context.rooted
        physical = Trajectory(trajectory.t, rooted.to_physical(trajectory.q.T).T,
                              rooted.to_physical(trajectory.v.T).T,
                              rooted.to_physical(trajectory.a.T).T)
        return Outcome.success(PlannedPath(
            physical, segments, moving, r, torque, wrench, self.options.margin, state=state,
            start_rest=context.static_loads(trajectory.q[0]),
            end_rest=context.static_loads(trajectory.q[-1])))

    def _motion_floor(self, context, state, trajectory: Trajectory) -> Floor:
        """The static floor of a model-order motion: holding still at its most loaded
        sample."""
        rest = np.zeros_like(trajectory.q)
        torques, wrenches, _ = load_ratios(context.dynamics, trajectory.q, rest, rest)
        k = int(np.argmax(np.maximum(torques, wrenches)))
        return self.rest_floor(state, trajectory.q[k])

    def _time_pieces(self, context, steps, timing: TimingOptions, transfer_certified: bool
                     ) -> Outcome[tuple[Trajectory, list[Segment], bool]]:
        """The pieces timed by ``timing`` one after the other, each certified free between
        its samples; with the segments, and whether the transfer's polyline is certified."""
        period = timing.sample_period
        trajectory, segments = None, []
        for kind, waypoints, source, target in steps:
            piece = time_path(waypoints, context.max_velocity, context.max_acceleration, timing)
            free = context.trajectory_is_free(piece.q, period)
            if not free and kind == "transfer" and (transfer_certified
                                                    or context.path_is_free(waypoints)):
                # The blends cut a corner into an obstacle: keep to the certified polyline,
                # at rest at each waypoint. That motion runs straight along each segment,
                # and so do the chords between its samples (every waypoint is a sample):
                # the polyline's certificate covers it.
                transfer_certified = True
                piece = time_path(waypoints, context.max_velocity, context.max_acceleration,
                                  timing, stop_at_waypoints=True)
                free = True
            if not free:
                # Never return a motion that is not certified free.
                return Outcome.failure(ErrorCode.NO_PATH,
                                       f"The timed {kind} could not be certified collision-free "
                                       "between its samples; plan it again with another seed.")
            begin = 0.0 if trajectory is None else trajectory.duration
            trajectory = piece if trajectory is None else trajectory.then(piece)
            segments.append(Segment(kind, begin, trajectory.duration, source, target))
        return Outcome.success((trajectory, segments, transfer_certified))

    def window_loads(self, state: ContactState, trajectory: Trajectory, start_time: float,
                     end_time: float) -> Loads:
        """Largest loads over the samples of ``trajectory`` (physical order) from
        ``start_time`` to ``end_time`` (s, both included), the robot in ``state``."""
        context = self.context(state)
        window = _window(trajectory.t, start_time, end_time)
        rooted = context.rooted
        torques, wrenches, _ = load_ratios(
            context.dynamics, rooted.to_model(trajectory.q[window].T).T,
            rooted.to_model(trajectory.v[window].T).T, rooted.to_model(trajectory.a[window].T).T)
        return Loads(float(torques.max()), float(wrenches.max()))


def _state_key(state: ContactState) -> tuple:
    """What a contact state's planning context depends on (not its joint positions)."""
    return (state.grounded_end_effector, state.base_support, state.base_rotation_index,
            state.grasps(), tuple(sorted(state.object_latches.items())))


REQUEST_SEEDS = 2 ** 32  # a request's seed is a uint32 (the messages' type)


def _seeds(seed: int, tries: int = 3):
    """The request's seed, then seed + k 2^32: the paths to try, in order, when a timed
    path collides between the states it was checked at. Distinct for every (seed, k), and
    never another request's own seed, so no two requests share a path attempt."""
    for k in range(tries):
        yield seed + k * REQUEST_SEEDS


def _window(t: np.ndarray, start_time: float, end_time: float) -> np.ndarray:
    """Indices of the samples from ``start_time`` to ``end_time`` (s), both included; the
    tolerance absorbs the rounding of times summed along a plan."""
    tolerance = 1e-9 * max(1.0, abs(end_time))
    window = np.flatnonzero((t >= start_time - tolerance) & (t <= end_time + tolerance))
    if len(window) == 0:
        raise ValueError(f"no trajectory sample between {start_time} s and {end_time} s")
    return window
