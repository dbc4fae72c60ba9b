"""The two arms of a DUAL_ARM_MANIPULATION (contact/dual_arm.py), each moving its own object:
their candidates, and the motions of both at once.

For each assignment of the two arms to the two objects, each arm's candidates (grasp SI,
tip rotation index r_t, placed SI, place rotation index r_p) are found by IK of that arm
alone, the torso joint (on both arms' chains) kept where it starts, so that the two arms'
solutions combine joint by joint. A pair of candidates is then checked together: both
arms' goals and Cartesian lines combined sample by sample must be collision-free (arms,
both objects, structure), and holding still at the grasp and at the place with both
payloads must be within the torque and SI-load limits (the static bound of c_m). A pair is
planned as one joint motion of both arms to both grasps (transfer, both approaches
together), one carry of both (both retreats along their supports' axes, one transfer, both
approaches), and both arms' retreats. Each motion is timed, certified collision-free and
checked against every limit with both payloads by the path planner's own machinery
(``PathPlanner.with_transfer`` / ``finish``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch
from locoman_common.spatial import ROTATION_INDICES, mating_frame
from locoman_common.state import ContactState, Grasp
from locoman_planner.contact.goal import TaskGoal
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.contact.services import Services
from locoman_planner.model.collision import object_collides
from locoman_planner.motion.cartesian import cartesian_line
from locoman_planner.motion.ik import latched_ready_target, solve_ik
from locoman_planner.motion.path_planner import PlannedPath, StateContext

MAX_PAIRS = 24  # pairs of arm candidates checked together per assignment, best single bounds first


@dataclass(frozen=True)
class ArmTask:
    """One arm's part of the goal."""
    end_effector: str
    object_id: str
    grasp_interface: str  # "" = any SI of the object but the one latched to its support
    place_support: str
    place_rotation_index: int  # 0 = any


@dataclass
class ArmCandidate:
    """One arm's way to move its object; joint vectors in the rooted model's order, only
    this arm's own joints differing from the start."""
    task: ArmTask
    grasp_interface: str
    tip_rotation_index: int
    place_interface: str
    place_rotation_index: int
    pick_line: np.ndarray  # the approach onto the grasp SI, from its pre-approach pose
    place_line: np.ndarray  # the approach onto the place support, from its pre-approach pose
    bound: float  # static torque / SI-load ratio at grasp and place, this arm alone

    @property
    def grasp(self) -> Grasp:
        return Grasp(self.task.object_id, self.task.end_effector, self.grasp_interface,
                     self.tip_rotation_index)


@dataclass
class DualCandidate:
    arms: tuple[ArmCandidate, ArmCandidate]
    bound: float  # static torque / SI-load ratio with both arms' goals combined


@dataclass
class DualResult:
    candidate: DualCandidate
    releases: list[tuple[str, str, int]]  # arms latched at an SI at the start, unlatched first
    pick: PlannedPath
    carry: PlannedPath
    release: PlannedPath
    cost: float  # c_m: the largest torque ratio over the three motions
    end: ContactState



class TwoArmPlanner:
    """The candidates and plans of one dual-arm goal, from its start on the torso."""

    def __init__(self, services: Services, goal: TaskGoal, progress: Progress,
                 posture: np.ndarray | None = None) -> None:
        """``posture`` (physical order, rad): where the joints shared by the two arms' chains
        (the torso's) stand while the arms pick and place; None: where they start."""
        self.goal, self.progress = goal, progress
        self.paths = services.paths
        self.scene, self.robot = services.scene, services.robot
        self.start = goal.start
        self.free = self.paths.context(self.start)
        self.rooted = self.free.rooted
        self.q0 = self.rooted.to_model(self.start.q)
        self.shared = self._shared_joints()
        self.posture = self.q0[self.shared] if posture is None else \
            self.rooted.to_model(posture)[self.shared]
        self.rng = np.random.default_rng(seed_for(goal.seed, "dual-arm ik"))
        # object -> why no arm found a candidate for it (its first failure), while none has
        self.unreachable: dict[str, Outcome] = {}
        self._reached: set[str] = set()

    # --- joints -----------------------------------------------------------------------

    def _chain(self, ee: str) -> np.ndarray:
        return self.rooted.chain_q_indices(self.robot.end_effectors[ee].interface_link)

    def _shared_joints(self) -> np.ndarray:
        """Model q indices on the chains of two or more of the free end effectors."""
        chains = [self._chain(e) for e in self.robot.end_effectors
                  if e != self.start.grounded_end_effector]
        counts = np.bincount(np.concatenate(chains), minlength=self.rooted.model.nq) \
            if chains else np.zeros(self.rooted.model.nq, dtype=int)
        return np.flatnonzero(counts > 1)

    def own_joints(self, ee: str) -> np.ndarray:
        """Model q indices that move ``ee`` and not the other arm: the joints shared by the
        two chains (the torso's) stay at the posture, so that the arms' solutions combine."""
        others = [self._chain(e) for e in self.robot.end_effectors
                  if e not in (ee, self.start.grounded_end_effector)]
        shared = np.concatenate(others) if others else np.array([], dtype=int)
        return np.setdiff1d(self._chain(ee), shared)

    def posed(self, q: np.ndarray) -> np.ndarray:
        """``q`` (model order) with the shared joints at the posture."""
        out = q.copy()
        out[self.shared] = self.posture
        return out

    def combine(self, q: np.ndarray, *parts: tuple[str, np.ndarray]) -> np.ndarray:
        """``q`` (model order) with each (arm, q') taking that arm's own joints from q'."""
        out = q.copy()
        for ee, other in parts:
            joints = self.own_joints(ee)
            out[joints] = other[joints]
        return out

    def combine_lines(self, q: np.ndarray, lines: list[tuple[str, np.ndarray]]) -> np.ndarray:
        """Two arms' waypoints (K_i, nq) merged sample by sample (the shorter one waits at
        its end), each arm's own joints from its line, the rest from ``q``."""
        count = max(len(line) for _, line in lines)
        return np.array([self.combine(q, *[(ee, line[min(k, len(line) - 1)])
                                           for ee, line in lines]) for k in range(count)])

    # --- targets ----------------------------------------------------------------------

    def _back(self, context: StateContext, axis_world: np.ndarray) -> pin.SE3:
        """The shift (base frame) of the approach distance along a world axis."""
        return pin.SE3(np.eye(3), context.base_pose.rotation.T @ axis_world
                       * self.paths.options.approach_distance)

    def _approach(self, context: StateContext, ee: str, ready: pin.SE3, axis_world: np.ndarray,
                  q_seed: np.ndarray, accept) -> Outcome[np.ndarray]:
        """The Cartesian approach (waypoints, model order) of ``ee`` onto ``ready`` along
        ``axis_world``, from a pre-approach pose found by IK of ``ee``'s own joints;
        ``accept(line)`` can refuse a line."""
        link = self.robot.end_effectors[ee].interface_link
        movable = self.own_joints(ee)
        step = self.paths.options.cartesian_step
        lines = {}

        def reachable(q):
            if not context.is_valid(q):
                return False
            line = cartesian_line(self.rooted, link, q, ready, context.is_valid, step,
                                  movable=movable)
            lines["last"] = line
            return line.ok and accept(line.value)

        ik = solve_ik(self.rooted, link, self._back(context, axis_world) * ready, q_seed,
                      self.paths.options.ik, self.rng, accept=reachable, movable=movable)
        if not ik.ok:
            line = lines.get("last")
            return line if line is not None and not line.ok else ik
        return Outcome.success(lines["last"].value)

    def _place_options(self, task: ArmTask, grasp_interface: str) -> list[tuple[str, int]]:
        """(placed SI, r_p) whose placed object is collision-free with the structure and the
        objects that stay (the other moving object is checked with the pair)."""
        scene = self.scene
        obj = scene.objects[task.object_id]
        support = scene.supports[task.place_support].pose
        others = {k: v for k, v in self.start.object_poses(scene).items() if k != obj.id}
        indices = [task.place_rotation_index] if task.place_rotation_index else ROTATION_INDICES
        return [(i.id, r) for i in obj.interfaces.values() if i.id != grasp_interface
                for r in indices
                if not object_collides(scene, obj.id, mating_frame(support, r) * i.pose.inverse(),
                                       others)]

    # --- candidates -------------------------------------------------------------------

    def arm_candidates(self, task: ArmTask, failures: list[Outcome]) -> list[ArmCandidate]:
        """One arm's candidates (the other arm where it starts), cheapest bound first."""
        scene, paths, start = self.scene, self.paths, self.start
        obj = scene.objects[task.object_id]
        latch = start.object_latches[task.object_id]
        object_pose = scene.object_pose(obj.id, latch)
        grasps = [task.grasp_interface] if task.grasp_interface else \
            [i for i in obj.interfaces if i != latch.interface]
        found, count = [], len(failures)
        for grasp_interface in grasps:
            options = self._place_options(task, grasp_interface)
            if not options:
                failures.append(Outcome.failure(
                    ErrorCode.TARGET_IN_COLLISION,
                    f"{obj.id} on {task.place_support} would collide with the structure or "
                    "another object, whichever way it is placed."))
                continue
            grasp_pose = object_pose * obj.interfaces[grasp_interface].pose
            for r_t in ROTATION_INDICES:
                if self.progress.should_stop():
                    return found
                self.progress.candidates_evaluated += 1
                ready = latched_ready_target(self.free.base_pose, grasp_pose, r_t)
                pick = self._approach(self.free, task.end_effector, ready,
                                      grasp_pose.rotation[:, 2], self.posed(self.q0),
                                      lambda line: True)
                if not pick.ok:
                    failures.append(Outcome.failure(
                        pick.code, f"{task.end_effector} cannot reach {grasp_interface} "
                        f"(r_t {r_t}) from {start.grounded_end_effector} on "
                        f"{start.base_support}: {pick.message}"))
                    continue
                grasp = Grasp(obj.id, task.end_effector, grasp_interface, r_t)
                held = paths.context(start.holding((grasp,)))
                pick_ratio = self.free.static_loads(pick.value[-1]).torque
                for place_interface, r_p in options:
                    support = scene.supports[task.place_support].pose
                    carried = (obj.interfaces[place_interface].pose.inverse()
                               * grasp.object_in_ee_si(scene).inverse())
                    target = latched_ready_target(held.base_pose, support, r_p) * carried
                    place = self._approach(held, task.end_effector, target,
                                           support.rotation[:, 2], pick.value[0],
                                           lambda line: True)
                    if not place.ok:
                        failures.append(Outcome.failure(
                            place.code, f"{task.end_effector} cannot put {obj.id} on "
                            f"{task.place_support} (r_p {r_p}) from "
                            f"{start.grounded_end_effector} on {start.base_support}: "
                            f"{place.message} Ground the torso nearer {task.place_support}."))
                        continue
                    loads = held.static_loads(place.value[-1])
                    found.append(ArmCandidate(task, grasp_interface, r_t, place_interface, r_p,
                                              pick.value, place.value,
                                              max(pick_ratio, loads.torque, loads.wrench)))
        found.sort(key=lambda c: c.bound)
        if found:
            self._reached.add(task.object_id)
            self.unreachable.pop(task.object_id, None)
        elif task.object_id not in self._reached:
            mine = failures[count:]
            # A place's failure says more than a grasp's (that arm reaches the object): it
            # replaces a grasp's failure recorded by the other arm.
            placing = [f for f in mine if "cannot put" in f.message]
            known = self.unreachable.get(task.object_id)
            if known is None or (placing and "cannot put" not in known.message):
                self.unreachable[task.object_id] = (placing or mine or [Outcome.failure(
                    ErrorCode.NO_IK_SOLUTION, f"{task.end_effector} reaches no grasp on it.")])[0]
        return found

    def candidates(self, tasks: tuple[ArmTask, ArmTask],
                   failures: list[Outcome]) -> list[DualCandidate]:
        """Pairs of the two arms' candidates that hold together, by their static bound."""
        first = self.arm_candidates(tasks[0], failures)
        second = self.arm_candidates(tasks[1], failures)
        if not first or not second:
            return []
        pairs = sorted(((a, b) for a in first for b in second),
                       key=lambda p: max(p[0].bound, p[1].bound))[:MAX_PAIRS]
        found = []
        for a, b in pairs:
            if self.progress.should_stop():
                break
            checked = self.check_pair(a, b)
            if checked.ok:
                found.append(DualCandidate((a, b), checked.value))
            else:
                failures.append(checked)
        return found

    def held_state(self, a: ArmCandidate, b: ArmCandidate) -> ContactState:
        return self.start.holding((a.grasp, b.grasp))

    def check_pair(self, a: ArmCandidate, b: ArmCandidate) -> Outcome[float]:
        """The static bound of c_m with both arms' goals combined, or why they do not
        combine: both approaches free together, both placed objects apart, both holds
        within the limits with both payloads."""
        scene = self.scene
        pa, pb = (scene.supports[c.task.place_support].pose for c in (a, b))
        oa, ob = (scene.objects[c.task.object_id] for c in (a, b))
        placed_a = mating_frame(pa, a.place_rotation_index) * oa.interfaces[a.place_interface].pose.inverse()
        placed_b = mating_frame(pb, b.place_rotation_index) * ob.interfaces[b.place_interface].pose.inverse()
        if object_collides(scene, oa.id, placed_a, {ob.id: placed_b}):
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   f"{oa.id} on {a.task.place_support} and {ob.id} on "
                                   f"{b.task.place_support} would collide with each other.")
        pick = self.combine_lines(self.posed(self.q0), [(a.task.end_effector, a.pick_line),
                                            (b.task.end_effector, b.pick_line)])
        if not all(self.free.is_valid(q) for q in pick):
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   f"{a.task.end_effector} and {b.task.end_effector} collide "
                                   f"approaching {a.grasp_interface} and {b.grasp_interface} "
                                   "together.")
        dual = self.paths.context(self.held_state(a, b))
        place = self.combine_lines(pick[-1], [(a.task.end_effector, a.place_line),
                                              (b.task.end_effector, b.place_line)])
        if not all(dual.is_valid(q) for q in place):
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   f"The arms collide placing {oa.id} on {a.task.place_support} "
                                   f"and {ob.id} on {b.task.place_support} together.")
        ratios = [self.free.static_loads(pick[-1]).torque]
        ceiling = self.paths.ceiling
        for q in (pick[-1], place[-1]):
            loads = dual.static_loads(q)
            if loads.torque > ceiling or loads.wrench > ceiling:
                self.paths.note_floor(self.paths.rest_floor(self.held_state(a, b), q))
                return Outcome.failure(
                    ErrorCode.PAYLOAD_TOO_HEAVY,
                    f"Holding {oa.id} ({oa.mass:g} kg) and {ob.id} ({ob.mass:g} kg) needs "
                    f"{loads.torque:.3f} times the torque limit and {loads.wrench:.3f} times "
                    f"the SI load limit (planned to at most {ceiling:g} of each).")
            ratios.append(loads.torque)
        return Outcome.success(max(ratios))

    # --- motions ----------------------------------------------------------------------

    def _retreat_line(self, context: StateContext, ee: str, q: np.ndarray,
                      axis_world: np.ndarray) -> Outcome[np.ndarray]:
        """``ee`` backed off along ``axis_world`` by the approach distance, its own joints."""
        rooted = self.rooted
        link = self.robot.end_effectors[ee].interface_link
        data = rooted.model.createData()
        pin.framesForwardKinematics(rooted.model, data, q)
        goal = self._back(context, axis_world) * data.oMf[rooted.frame_id(link)]
        return cartesian_line(rooted, link, q, goal, context.is_valid,
                              self.paths.options.cartesian_step, movable=self.own_joints(ee))

    def _retreats(self, context: StateContext, state: ContactState, q: np.ndarray,
                  arms: tuple[str, ...]) -> Outcome[tuple[np.ndarray | None, list]]:
        """Both arms' retreats from the SIs they (or their objects) are at, combined; None
        when neither is at one. With the (arm, SI, r) each leaves."""
        lines, left = [], []
        physical = self.rooted.to_physical(q)
        for ee in arms:
            interface, way_out, r = self.paths.leaving(state, ee, physical)
            if not interface:
                continue
            line = self._retreat_line(context, ee, q, way_out)
            if not line.ok:
                return Outcome.failure(line.code, f"{ee} cannot retreat from {interface}: "
                                                  f"{line.message}")
            lines.append((ee, line.value))
            left.append((ee, interface, r))
        if not lines:
            return Outcome.success((None, left))
        combined = self.combine_lines(q, lines)
        if not all(context.is_valid(x) for x in combined):
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   "The two arms' retreats collide when made together.")
        return Outcome.success((combined, left))

    def _joint_motion(self, context: StateContext, state: ContactState, arms: tuple[str, str],
                      before: list, q_from: np.ndarray, q_to: np.ndarray, ends: tuple[str, str],
                      after: list, seed: int) -> Outcome[PlannedPath]:
        """A transfer of every joint from ``q_from`` to ``q_to`` (model order) between the
        pieces ``before`` and ``after``: timed, certified and costed by the path planner."""
        paths, progress = self.paths, self.progress
        goal_state = dataclasses.replace(state, q=self.rooted.to_physical(q_to))
        checked = paths.check_state(goal_state, "goal")
        if not checked.ok:
            return checked
        deadline = time.monotonic() + progress.remaining()
        return paths.with_transfer(context, state, arms[0], 0, q_from, q_to, before, ends,
                                    after, seed, deadline, progress.should_stop)

    def plan(self, candidate: DualCandidate) -> Outcome[DualResult]:
        """The whole dual pick-and-place of one pair of candidates."""
        a, b = candidate.arms
        arms = (a.task.end_effector, b.task.end_effector)
        seed = self.goal.seed
        name = "+".join
        tag = [f"{c.task.end_effector}:{c.grasp_interface}:{c.tip_rotation_index}:"
               f"{c.place_interface}:{c.place_rotation_index}" for c in (a, b)]
        # Pick: off any SI an arm starts at, one transfer, both approaches together.
        retreat = self._retreats(self.free, self.start, self.q0, arms)
        if not retreat.ok:
            return retreat
        back, releases = retreat.value
        before = [("retreat", back, name(i for _, i, _ in releases), "")] if back is not None else []
        q_from = back[-1] if back is not None else self.q0
        approach = self.combine_lines(self.posed(q_from), [(a.task.end_effector, a.pick_line),
                                                           (b.task.end_effector, b.pick_line)])
        start = self.start
        pick = self._joint_motion(self.free, start, arms, before, q_from, approach[0],
                                  (before[0][2] if before else "", ""),
                                  [("approach", approach, "", name((a.grasp_interface,
                                                                     b.grasp_interface)))],
                                  seed_for(seed, "dual pick", *tag))
        if not pick.ok:
            return pick
        # Carry: both objects off their supports, one transfer, both onto their places.
        held = self.held_state(a, b)
        held.q = pick.value.trajectory.q[-1].copy()
        dual = self.paths.context(held)
        q_held = self.rooted.to_model(held.q)
        retreat = self._retreats(dual, held, q_held, arms)
        if not retreat.ok:
            return retreat
        back, left = retreat.value
        if back is None or len(left) != 2:
            return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                                   "The objects are not on their supports after the pick.")
        approach = self.combine_lines(back[-1], [(a.task.end_effector, a.place_line),
                                                 (b.task.end_effector, b.place_line)])
        places = name((a.task.place_support, b.task.place_support))
        carry = self._joint_motion(dual, held, arms,
                                   [("retreat", back, name(i for _, i, _ in left), "")],
                                   back[-1], approach[0], (name(i for _, i, _ in left), places),
                                   [("approach", approach, "", places)],
                                   seed_for(seed, "dual carry", *tag))
        if not carry.ok:
            if carry.code in (ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT):
                return Outcome.failure(ErrorCode.PAYLOAD_TOO_HEAVY, carry.message)
            return carry
        # Release: both objects latched on their places, both grasps unlatched, both back off.
        placed = start.holding(())
        placed.q = carry.value.trajectory.q[-1].copy()
        placed.object_latches = dict(held.object_latches)
        for c in (a, b):
            placed.object_latches[c.task.object_id] = Latch(c.place_interface, c.task.place_support,
                                                            c.place_rotation_index)
        after = self.paths.context(placed)
        retreat = self._retreats(after, placed, self.rooted.to_model(placed.q), arms)
        if not retreat.ok:
            return retreat
        back, left = retreat.value
        if back is None:
            return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                                   "The arms are at no SI after placing the objects.")
        release = self.paths.finish(after, placed, [("retreat", back, name(i for _, i, _ in left),
                                                      "")], arms[0], 0)
        if not release.ok:
            return release
        end = dataclasses.replace(placed, q=release.value.trajectory.q[-1].copy())
        cost = max(pick.value.max_torque_ratio, carry.value.max_torque_ratio,
                   release.value.max_torque_ratio)
        return Outcome.success(DualResult(candidate, releases, pick.value, carry.value,
                                          release.value, cost, end))
