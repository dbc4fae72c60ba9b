"""Manipulation: move an object to a support without relocating (the paper's section 4.2.2).

A candidate is a way to do it: which SI of the object to grasp, the tip rotation index r_t
on it, and the rotation index r_p of the object on the place support. Candidates are first
costed cheaply: IK at the grasp and at the place, collision-free, and the static torque
and SI load there with the payload (a lower bound on eq. 1's cost, the largest torque
saturation along the motion). Full plans are then made in that order: approach and latch
on the grasp SI, unlatch the object, carry it (retreat along its support's axis,
transfer, approach along the place support's axis), latch it, release it, retreat.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch
from locoman_common.spatial import ROTATION_INDICES, mating_frame
from locoman_common.state import ContactState, Grasp
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.seeds import seed_for
from locoman_planner.model.collision import object_collides
from locoman_planner.motion.ik import kinetostatic_key, latched_ready_target, least_loaded, solve_ik
from locoman_planner.motion.path_planner import PathPlanner, PathRequest, PlannedPath


@dataclass(frozen=True)
class Candidate:
    grasp_interface: str
    tip_rotation_index: int
    place_interface: str
    place_rotation_index: int
    bound: float  # static torque / SI-load saturation at grasp and place (<= the cost)


@dataclass
class ManipulationResult:
    candidate: Candidate
    pick: PlannedPath
    carry: PlannedPath
    release: PlannedPath
    cost: float  # eq. 1: the largest torque saturation along pick, carry and release
    end: ContactState
    object_start: Latch  # where the object was
    place_support: str


@dataclass
class Task:
    object_id: str
    place_support: str
    grasp_interface: str = ""  # "" = any free SI of the object
    place_rotation_index: int = 0  # 0 = any
    end_effector: str = ""  # "" = the first groundable end effector not grounded


def check_object_move(scene, state: ContactState, object_id: str, grasp_interface: str,
                      place_support: str) -> Outcome[Latch]:
    """Where the object is latched, or why it cannot be moved from ``state`` to
    ``place_support`` by ``grasp_interface`` ("" = any): an unknown id or SI, an object
    latched nowhere or already there, a place taken, a grasp on the SI that holds it."""
    if object_id not in scene.objects:
        return Outcome.failure(ErrorCode.UNKNOWN_OBJECT,
                               f"No object {object_id!r} in the scene {scene.name}.")
    if place_support not in scene.supports:
        return Outcome.failure(ErrorCode.UNKNOWN_SUPPORT,
                               f"No support {place_support!r} in the scene {scene.name}.")
    obj = scene.objects[object_id]
    if grasp_interface and grasp_interface not in obj.interfaces:
        return Outcome.failure(ErrorCode.UNKNOWN_INTERFACE,
                               f"{obj.id} has no SI {grasp_interface!r} (it has "
                               f"{', '.join(obj.interfaces)}).")
    latch = state.object_latches.get(object_id)
    if latch is None:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"{obj.id} is not latched anywhere.")
    if latch.support == place_support:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"{obj.id} is already on {place_support}.")
    occupant = state.occupant(place_support)
    if occupant:
        return Outcome.failure(ErrorCode.TARGET_OCCUPIED,
                               f"The support {place_support} is already latched to {occupant}.")
    if grasp_interface == latch.interface:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{grasp_interface} is the SI latched to {latch.support}; "
                               "grasp another SI.")
    return Outcome.success(latch)


class ManipulationPlanner:
    def __init__(self, paths: PathPlanner) -> None:
        self.paths = paths
        self.scene = paths.scene
        self.robot = paths.robot

    def check(self, state: ContactState, task: Task) -> Outcome[str]:
        """The manipulating end effector, or why the task cannot be done from any base."""
        movable = check_object_move(self.scene, state, task.object_id, task.grasp_interface,
                                    task.place_support)
        if not movable.ok:
            return movable
        moving = self.paths.moving_end_effector(state, task.end_effector)
        if not moving.ok:
            return moving
        placements = self._place_options(state, task)
        if not placements:
            return Outcome.failure(ErrorCode.TARGET_IN_COLLISION,
                                   f"{task.object_id} on {task.place_support} would collide with the "
                                   "structure or another object, whichever way it is placed.")
        return moving

    def _place_options(self, state: ContactState, task: Task) -> list[tuple[str, int]]:
        """(object SI that goes on the support, r_p) whose placed object is collision-free."""
        scene = self.scene
        obj = scene.objects[task.object_id]
        support = scene.supports[task.place_support].pose
        others = {k: v for k, v in state.object_poses(scene).items() if k != obj.id}
        indices = [task.place_rotation_index] if task.place_rotation_index else ROTATION_INDICES
        options = []
        for interface in obj.interfaces.values():
            if interface.id == task.grasp_interface:
                continue
            for r in indices:
                placed = mating_frame(support, r) * interface.pose.inverse()
                if not object_collides(scene, obj.id, placed, others):
                    options.append((interface.id, r))
        return options

    def candidates(self, state: ContactState, task: Task, moving: str,
                   progress: Progress) -> tuple[list[Candidate], list[Outcome]]:
        """Feasible candidates, cheapest bound first, and the reasons the others failed."""
        scene, paths = self.scene, self.paths
        context = paths.context(state)
        rooted = context.rooted
        obj = scene.objects[task.object_id]
        latch = state.object_latches[task.object_id]
        object_pose = scene.object_pose(obj.id, latch)
        link = self.robot.end_effectors[moving].interface_link
        grasps = [task.grasp_interface] if task.grasp_interface else \
            [i for i in obj.interfaces if i != latch.interface]
        rng = np.random.default_rng(0)
        found, failures, keys = [], [], []
        q0 = rooted.to_model(state.q)
        for grasp_interface in grasps:
            grasp_pose = object_pose * obj.interfaces[grasp_interface].pose
            for r_t in ROTATION_INDICES:
                if progress.should_stop():
                    return found, failures
                progress.candidates_evaluated += 1
                pick_target = latched_ready_target(context.base_pose, grasp_pose, r_t)
                reach = solve_ik(rooted, link, pick_target, q0, paths.options.ik, rng,
                                 accept=context.is_valid)
                if not reach.ok:
                    failures.append(reach)
                    continue
                # As the path planner settles its goals: the least loaded posture.
                reach = Outcome.success(least_loaded(rooted, link, pick_target, reach.value,
                                                     context.dynamics, paths.options.ik,
                                                     context.is_valid))
                grasp = Grasp(obj.id, moving, grasp_interface, r_t)
                held = self._held(state, grasp)
                held_context = paths.context(held)
                pick_ratio = context.dynamics.torque_ratio(context.dynamics.torques(reach.value))
                pick_key = kinetostatic_key(context.dynamics, reach.value)
                sub_task = Task(task.object_id, task.place_support, grasp_interface,
                                task.place_rotation_index, moving)
                for place_interface, r_p in self._place_options(state, sub_task):
                    carried = (obj.interfaces[place_interface].pose.inverse()
                               * grasp.object_in_ee_si(scene).inverse())
                    target = latched_ready_target(context.base_pose,
                                                  scene.supports[task.place_support].pose,
                                                  r_p) * carried
                    place = solve_ik(rooted, link, target, reach.value, paths.options.ik, rng,
                                     accept=held_context.is_valid)
                    if not place.ok:
                        failures.append(place)
                        continue
                    place = Outcome.success(least_loaded(rooted, link, target, place.value,
                                                         held_context.dynamics, paths.options.ik,
                                                         held_context.is_valid))
                    dynamics = held_context.dynamics
                    torque = dynamics.torque_ratio(dynamics.torques(place.value))
                    wrench = dynamics.si_wrench_ratio()
                    if torque > paths.ceiling or wrench > paths.ceiling:
                        paths.note_floor(paths.rest_floor(held, place.value))
                        failures.append(Outcome.failure(
                            ErrorCode.PAYLOAD_TOO_HEAVY,
                            f"Holding {obj.id} ({obj.mass:g} kg) on {task.place_support} needs "
                            f"{torque:.3f} times the torque limit and {wrench:.3f} times the "
                            f"SI load limit (planned to at most {paths.ceiling:g} of each)."))
                        continue
                    found.append(Candidate(grasp_interface, r_t, place_interface, r_p,
                                           max(pick_ratio, torque)))
                    keys.append(max(pick_key, kinetostatic_key(dynamics, place.value)))
        # Cheapest bound first (the task planner stops at the first bound above a plan's
        # cost); among equal bounds, the lighter of the two rest poses (the heavier one's
        # kinetostatic key) first.
        order = sorted(range(len(found)), key=lambda k: (round(found[k].bound, 9), keys[k]))
        return [found[k] for k in order], failures

    def _held(self, state: ContactState, grasp: Grasp) -> ContactState:
        held = copy.copy(state)
        held.grasp = grasp
        held.object_latches = {k: v for k, v in state.object_latches.items()
                               if k != grasp.object_id}
        return held

    def plan(self, state: ContactState, task: Task, moving: str, candidate: Candidate,
             seed: int, progress: Progress) -> Outcome[ManipulationResult]:
        """The whole pick-and-place for one candidate."""
        paths = self.paths
        latch = state.object_latches[task.object_id]
        pick = paths.plan(PathRequest(
            state, goal_interface=candidate.grasp_interface,
            goal_rotation_index=candidate.tip_rotation_index, moving_end_effector=moving,
            cartesian_approach=True, max_planning_time=progress.remaining(),
            seed=seed_for(seed, "pick", candidate.grasp_interface, str(candidate.tip_rotation_index))),
            should_stop=progress.should_stop)
        if not pick.ok:
            return pick
        grasp = Grasp(task.object_id, moving, candidate.grasp_interface, candidate.tip_rotation_index)
        held = self._held(state, grasp)
        held.q = pick.value.trajectory.q[-1].copy()
        carry = paths.plan(PathRequest(
            held, goal_interface=task.place_support,
            goal_rotation_index=candidate.place_rotation_index,
            placed_interface=candidate.place_interface, moving_end_effector=moving,
            cartesian_approach=True, max_planning_time=progress.remaining(),
            seed=seed_for(seed, "carry", task.place_support, str(candidate.place_rotation_index))),
            should_stop=progress.should_stop)
        if not carry.ok:
            if carry.code in (ErrorCode.TORQUE_LIMIT, ErrorCode.WRENCH_LIMIT):
                return Outcome.failure(ErrorCode.PAYLOAD_TOO_HEAVY, carry.message)
            return carry
        placed = copy.copy(held)
        placed.q = carry.value.trajectory.q[-1].copy()
        placed.grasp = None
        placed.object_latches = dict(held.object_latches)
        placed.object_latches[task.object_id] = Latch(candidate.place_interface,
                                                      task.place_support,
                                                      candidate.place_rotation_index)
        release = paths.retreat(placed, moving)
        if not release.ok:
            return release
        end = copy.copy(placed)
        end.q = release.value.trajectory.q[-1].copy()
        cost = max(pick.value.max_torque_ratio, carry.value.max_torque_ratio,
                   release.value.max_torque_ratio)
        return Outcome.success(ManipulationResult(candidate, pick.value, carry.value,
                                                  release.value, cost, end, latch,
                                                  task.place_support))
