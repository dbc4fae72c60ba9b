"""The goals of a motion to an SI: the request's goal SI checked, then, per rotation index,
a collision-free joint goal latched-ready on it (``approach_distance`` back along its axis)
from which the straight approach is free, settled to the least static load. Joint vectors
are in model order; poses in the rooted model's frame unless named world."""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.spatial import ROTATION_INDICES
from locoman_common.state import ContactState
from locoman_planner.motion.cartesian import cartesian_line
from locoman_planner.motion.context import StateContext, state_key
from locoman_planner.motion.ik import latched_ready_target, least_loaded, solve_ik
from locoman_planner.motion.path_request import PathOptions, PathRequest, held_still_joints


class GoalCandidate(NamedTuple):
    """One rotation index's goal of a motion to an SI."""
    torque_ratio: float  # static, at the motion's end (latched-ready)
    rotation_index: int
    q: np.ndarray  # the transfer's joint goal (model order, rad)
    approach: np.ndarray | None  # the approach's waypoints (model order); None without one


class InterfaceGoals:
    """The goal candidates of motions to SIs in one scene, kept per request (IK is seeded,
    so the same request finds the same)."""

    def __init__(self, scene: Scene, options: PathOptions) -> None:
        self.scene, self.robot, self.options = scene, scene.robot, options
        self._found: dict[tuple, Outcome[list[GoalCandidate]]] = {}

    def find(self, request: PathRequest, context: StateContext, moving: str,
             deadline: float) -> Outcome[list[GoalCandidate]]:
        """The goal candidates of ``request`` for the end effector ``moving``, least static
        torque first, once the request is checked; rotation indices not tried by the
        ``deadline`` (time.monotonic(), s) are left out."""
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
        key = (state_key(state), state.q.tobytes(), moving, target, placed, request.goal_rotation_index,
               request.cartesian_approach, request.seed, request.hold_still,
               None if request.held_posture is None else request.held_posture.tobytes())
        if key in self._found:
            return self._found[key]
        goals = self._candidates(context, state, moving, target, placed, request, deadline)
        if time.monotonic() <= deadline:  # complete: no rotation index was skipped for time
            if len(self._found) > 1024:
                self._found.clear()
            self._found[key] = goals
        return goals

    def _candidates(self, context: StateContext, state: ContactState, moving: str, target: str,
                    placed: str, request: PathRequest, deadline: float
                    ) -> Outcome[list[GoalCandidate]]:
        """A candidate for each rotation index that has a collision-free goal, least static
        torque first.

        The end effector's SI goes latched-ready on ``target``, or, when ``placed`` names an
        SI of the held object, that SI does. The approach runs along the target's axis."""
        rooted = context.rooted
        link = self.robot.end_effectors[moving].interface_link
        interface_pose = self.scene.interface_pose(target, state.object_poses(self.scene))
        normal = interface_pose.rotation[:, 2]
        carried = self._carried(state, moving, placed)
        indices = [request.goal_rotation_index] if request.goal_rotation_index else list(ROTATION_INDICES)
        seed_q = rooted.to_model(self._ik_seed(state, moving, request))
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
            collides = context.collides_keeping(self.options.planning_clearance, ik.value)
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
            found.append(GoalCandidate(ratio, r, ik.value, approach))
        if not found:
            if time.monotonic() > deadline and not reasons:
                return Outcome.failure(ErrorCode.NO_PATH,
                                       f"max_planning_time ({request.max_planning_time:g} s) ran "
                                       "out before a goal configuration was found.")
            first = reasons[0]
            which = f"rotation index {indices[0]}" if len(indices) == 1 else "any rotation index"
            return Outcome.failure(first.code, f"No way onto {target} with {which}: {first.message}")
        found.sort(key=lambda candidate: candidate.torque_ratio)
        return Outcome.success(found)

    def _carried(self, state: ContactState, moving: str, placed: str) -> pin.SE3:
        """The placed SI's frame -> the end effector's SI frame (identity when nothing is
        placed: the end effector's own SI goes onto the target)."""
        if not placed:
            return pin.SE3.Identity()
        grasp = state.grasp_of(moving)
        obj = self.scene.objects[grasp.object_id]
        return obj.interfaces[placed].pose.inverse() * grasp.object_in_ee_si(self.scene).inverse()

    def _ik_seed(self, state: ContactState, moving: str, request: PathRequest) -> np.ndarray:
        """The IK's start (physical order, rad): the IK moves the chain only, so held joints
        start where they are held."""
        seed_q = state.q.copy()
        if request.held_posture is not None:
            held = held_still_joints(self.robot, state, moving, request.hold_still)
            seed_q[held] = request.held_posture[held]
        return seed_q
