"""The latch state along a plan: the latch commands replayed against the latch graph and
the plant's geometry, and every rule they break recorded (latches that do not match the
geometry or the graph, lost grounding, unsupported objects, joint motion in a closed chain,
latching while moving, a start that does not match).

An SI becomes an anchor, and a carried object takes its place in the hand, where it
actually is when the latch happens: the simulated robot's pose, not the plan's ideal one.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoman_common.scene import Latch, Scene
from locoman_validator.checks import (
    CLOSED_CHAIN_MOTION,
    GROUNDING_LOST,
    LATCH_MISMATCH,
    LATCH_STATE,
    NOT_AT_REST,
    OBJECT_UNSUPPORTED,
    START_MISMATCH,
    Recorder,
)
from locoman_validator.inputs import LatchCommand, PlanInput, ValidationOptions
from locoman_validator.latches import LatchGraph
from locoman_validator.mating import mated_pose, nearest_rotation_index
from locoman_validator.plant import Anchor, RobotPlant
from locoman_validator.reference import interpolate


@dataclass
class World:
    """The latch state between two commands, with where everything is."""
    graph: LatchGraph
    anchors: list[Anchor]
    fixed: dict[str, pin.SE3]  # world poses of objects that do not move
    carried: dict[str, tuple[str, pin.SE3]]  # object -> (end effector, pose in its SI frame)
    controller: Anchor  # the SI the controller takes as its fixed base
    grounded: bool = True
    # A bumpless transfer in progress: the controller's previous base (still latched) and
    # the plan time (s) its feed-forward began to move from that base's model to the new.
    transfer: tuple[Anchor, float] | None = None


class Replay:
    """Replays one plan's latch commands; positions ``q`` are the plant's (free-flyer)."""

    def __init__(self, scene: Scene, plant: RobotPlant, plan: PlanInput, v_ref: np.ndarray,
                 options: ValidationOptions, recorder: Recorder) -> None:
        self.scene, self.plant, self.plan, self.v_ref = scene, plant, plan, v_ref
        self.options, self.recorder = options, recorder
        self.names = plant.joint_names
        self.data = plant.model.createData()

    def si_pose(self, q: np.ndarray, interface: str) -> pin.SE3:
        model = self.plant.model
        frame = self.plant.si_frame[interface]
        pin.framesForwardKinematics(model, self.data, q)
        return pin.SE3(self.data.oMf[frame])

    def object_pose(self, world: World, q: np.ndarray, object_id: str) -> pin.SE3:
        if object_id in world.carried:
            ee, in_si = world.carried[object_id]
            return self.si_pose(q, ee) * in_si
        return world.fixed[object_id]

    def interface_pose(self, world: World, q: np.ndarray, interface: str) -> pin.SE3:
        scene = self.scene
        if interface in scene.robot.end_effectors:
            return self.si_pose(q, interface)
        if interface in scene.supports:
            return scene.supports[interface].pose
        owner = scene.interface_owner[interface]
        return self.object_pose(world, q, owner) * scene.objects[owner].interfaces[interface].pose

    # --- the start ----------------------------------------------------------------------

    def start(self) -> tuple[World, np.ndarray]:
        scene, start, recorder = self.scene, self.plan.start, self.recorder
        if np.max(np.abs(self.plan.q[0] - start.q)) > 1e-9:
            j = int(np.argmax(np.abs(self.plan.q[0] - start.q)))
            recorder.add(START_MISMATCH, 0.0, self.names[j],
                         float(self.plan.q[0, j]), float(start.q[j]),
                         f"The first trajectory point puts {self.names[j]} at "
                         f"{self.plan.q[0, j]:.6f} rad; the plan's start state has "
                         f"{start.q[j]:.6f} rad.")
        grasps = start.grasps()
        held = {g.object_id for g in grasps}
        # The world the plan is checked in: where the objects are now, as the caller says
        # (PlanInput.world), else the one the plan records.
        world = self.plan.world if self.plan.world is not None else start.object_latches
        for object_id in scene.objects:
            planned, latch = start.object_latches.get(object_id), world.get(object_id)
            if object_id in held or planned == latch:
                continue
            recorder.add(START_MISMATCH, 0.0, object_id, 0.0, 0.0,
                         f"The plan starts with {object_id} latched by {_placed(planned)}; in "
                         f"the world it is checked in, {object_id} is latched by "
                         f"{_placed(latch)}.")
        graph = LatchGraph(scene)
        base = mated_pose(scene.supports[start.base_support].pose, start.base_rotation_index)
        anchor = Anchor(start.grounded_end_effector, base)
        q, _ = self.plant.held_state(self.plan.q[0], np.zeros(len(start.q)), anchor)
        latches = [(start.grounded_end_effector, start.base_support, start.base_rotation_index)]
        latches += [(latch.interface, latch.support, latch.rotation_index)
                    for object_id, latch in start.object_latches.items() if object_id not in held]
        latches += [(g.end_effector, g.interface, g.rotation_index) for g in grasps]
        latches += list(self.plan.feet)
        for a, b, r in latches:
            problem = graph.latch(a, b, r)
            if problem:
                recorder.add(START_MISMATCH, 0.0, f"{a}|{b}", 0.0, 0.0,
                             f"The plan's start state cannot hold: {problem}")
        anchors = [anchor] + [self.foot_anchor(q, foot) for foot in self.plan.feet]
        fixed = {object_id: placed_object(scene, object_id, latch)
                 for object_id, latch in start.object_latches.items() if object_id not in held}
        carried = {}
        for g in grasps:  # one object per end effector (two in a dual-arm start)
            obj = scene.objects[g.object_id]
            in_si = mated_pose(obj.interfaces[g.interface].pose, g.rotation_index).inverse()
            carried[g.object_id] = (g.end_effector, in_si)
        world = World(graph, anchors, fixed, carried, anchor)
        self._anchoring = self._anchored_after_each_command(graph)
        self._applied = 0
        return world, q

    def _anchored_after_each_command(self, graph: LatchGraph) -> list[tuple[float, set[str]]]:
        """The end effectors anchored after each latch command, in the order the simulation
        applies them (the latch graph alone, as ``apply`` changes it): what the controller
        knows of the plan ahead when it chooses its base."""
        ahead = copy.deepcopy(graph)
        found = []
        for event in sorted(self.plan.latches, key=lambda e: e.time):
            a, b, r = event.interface_a, event.interface_b, event.rotation_index
            (ahead.latch if event.latch else ahead.unlatch)(a, b, r)
            found.append((event.time, set(ahead.anchored_end_effectors())))
        return found

    def _anchored_until(self, interface: str) -> float:
        """Plan time (s) at which ``interface``, anchored now, stops being anchored (inf:
        never in this plan)."""
        for time, anchored in self._anchoring[self._applied:]:
            if interface not in anchored:
                return time
        return math.inf

    def _controller(self, world: World, anchors: list[Anchor], t: float
                    ) -> tuple[Anchor, tuple[Anchor, float] | None]:
        """The controller's base after a latch command, and the transfer to it in progress.

        Its base is the anchored SI that stays latched longest (the plan's latch commands
        are the controller's to execute): a walk's new foot as soon as it latches, so that
        the load moves to it while both feet hold, with ``transfer_time`` to blend the
        feed-forward; the current base while it lasts as long as any (an object grasped on
        its support is not a base). An instant switch is left only where the base lets go
        before any transfer (no other SI to hand over to while it holds)."""
        if not anchors:
            return world.controller, None
        until = {anchor.interface: self._anchored_until(anchor.interface) for anchor in anchors}
        longest = max(until.values())
        current = next((a for a in anchors if a.interface == world.controller.interface), None)
        if current is not None and until[current.interface] >= longest:
            controller = current
        else:
            controller = next(a for a in anchors if until[a.interface] == longest)
        held = {anchor.interface for anchor in anchors}
        if controller is current:
            transfer = world.transfer  # one under way goes on while its old base holds
            if transfer is not None and (transfer[0].interface not in held or
                                         t >= transfer[1] + self.options.transfer_time):
                transfer = None
        elif current is not None and self.options.transfer_time > 0:
            transfer = (current, t)  # the old base still holds: hand the load over
        else:
            transfer = None
        return controller, transfer

    def foot_anchor(self, q: np.ndarray, foot: tuple[str, str, int]) -> Anchor:
        """Another foot latched at the start, held where it is; START_MISMATCH when it is
        not latched-ready on its support there."""
        ee, support, r = foot
        pose = self.si_pose(q, ee)
        distance, angle = _distance(pose, mated_pose(self.scene.supports[support].pose, r))
        if distance > self.options.latch_position_tolerance \
                or angle > self.options.latch_angle_tolerance:
            self.recorder.add(START_MISMATCH, 0.0, f"{ee}|{support}", distance,
                              self.options.latch_position_tolerance,
                              f"The plan starts with {ee} latched to {support} (rotation index "
                              f"{r}), but at its first point {ee} is {distance * 1000:.1f} mm "
                              f"and {np.degrees(angle):.1f} deg away from it.")
        return Anchor(ee, pose)

    # --- latch commands -----------------------------------------------------------------

    def apply(self, world: World, q: np.ndarray, v: np.ndarray, event: LatchCommand) -> World:
        """The world after one latch command, every rule it breaks recorded."""
        recorder, options = self.recorder, self.options
        a, b, r, t = event.interface_a, event.interface_b, event.rotation_index, event.time
        subject = f"{a}|{b}"
        self._applied += 1  # as _anchored_after_each_command counts them
        moving = float(np.max(np.abs(v[6:])))
        commanded = float(np.max(np.abs(interpolate(self.plan.t, self.v_ref, np.array([t]))[0])))
        if max(moving, commanded) > options.rest_velocity_tolerance:
            recorder.add(NOT_AT_REST, t, subject, max(moving, commanded),
                         options.rest_velocity_tolerance,
                         f"{'Latching' if event.latch else 'Unlatching'} {a} and {b} while the "
                         f"robot moves ({max(moving, commanded):.4f} rad/s).")
        if event.latch:
            pose_a = self.interface_pose(world, q, a)
            pose_b = self.interface_pose(world, q, b)
            problem = world.graph.latch(a, b, r)
            if problem is None:
                error = mated_pose(pose_b, r).actInv(pose_a)
                distance = float(np.linalg.norm(error.translation))
                angle = float(np.linalg.norm(pin.log3(error.rotation)))
                if distance > options.latch_position_tolerance \
                        or angle > options.latch_angle_tolerance:
                    found = nearest_rotation_index(pose_b, pose_a)
                    recorder.add(LATCH_MISMATCH, t, subject, distance,
                                 options.latch_position_tolerance,
                                 f"{a} is not latched-ready on {b} with rotation index {r}: it "
                                 f"is {distance * 1000:.1f} mm and {np.degrees(angle):.1f} deg "
                                 f"away (nearest index {found}).")
        else:
            problem = world.graph.unlatch(a, b, r)
        if problem:
            recorder.add(LATCH_STATE, t, subject, 0.0, 0.0,
                         f"{'Latch' if event.latch else 'Unlatch'} of {a} and {b} does not "
                         f"match the latch state: {problem}")
            return world
        return self.settle(world, q, t, a)

    def settle(self, world: World, q: np.ndarray, t: float, cause: str) -> World:
        """What the latch graph now implies: anchors, fixed and carried objects; new ones
        are taken where they actually are."""
        graph, scene, recorder = world.graph, self.scene, self.recorder
        fixed_ids, carried_ids = graph.fixed_objects(), graph.carried()
        poses = {o: self.object_pose(world, q, o) for o in scene.objects
                 if o in world.fixed or o in world.carried}
        fixed = {o: poses[o] for o in fixed_ids}
        carried = {}
        for o in carried_ids:
            ee = graph.holder(o)
            if o in world.carried and world.carried[o][0] == ee:
                carried[o] = world.carried[o]
            else:
                carried[o] = (ee, self.si_pose(q, ee).actInv(poses[o]))
        for o in carried_ids:
            hands = graph.robot_latches(o)
            if len(hands) > 1:
                # A closed chain through an object that floats with the robot: the plant
                # hangs the object on one hand only, and no plan of the planner holds one
                # object with two hands.
                recorder.add(LATCH_STATE, t, o, float(len(hands)), 1.0,
                             f"{o} is held by {' and '.join(hands)} at once; an object is "
                             "held by one end effector.")
        for o in graph.unsupported():
            recorder.add(OBJECT_UNSUPPORTED, t, o, 0.0, 0.0,
                         f"{o} is left with neither a support nor a grasp (in gravity it "
                         "falls, in microgravity it drifts).")
            fixed[o] = poses[o]  # where it was let go, for the collision checks
        kept = {anchor.interface: anchor for anchor in world.anchors}
        anchors = [kept.get(ee) or Anchor(ee, self.si_pose(q, ee))
                   for ee in graph.anchored_end_effectors()]
        grounded = graph.grounded()
        if not grounded:
            recorder.add(GROUNDING_LOST, t, cause, 0.0, 0.0,
                         f"After {cause} lets go, no SI ties the robot to the structure: it "
                         "floats away.")
        controller, transfer = self._controller(world, anchors, t)
        return World(graph, anchors, fixed, carried, controller, grounded, transfer)

    def check_closed_chain(self, world: World, begin: float, end: float) -> None:
        """Joint motion while two or more SIs tie the robot to the structure is allowed only
        if the reference keeps every anchored SI on its pose (within the latch tolerance)."""
        if len(world.anchors) < 2:
            return
        plan, options = self.plan, self.options
        inside = np.nonzero((plan.t >= begin) & (plan.t <= end))[0]
        primary = world.anchors[0]
        for k in inside:
            q, _ = self.plant.held_state(plan.q[k], np.zeros(len(plan.q[k])), primary)
            for anchor in world.anchors[1:]:
                distance, angle = _distance(self.si_pose(q, anchor.interface), anchor.pose)
                if distance > options.latch_position_tolerance \
                        or angle > options.latch_angle_tolerance:
                    self.recorder.add(CLOSED_CHAIN_MOTION, float(plan.t[k]), anchor.interface,
                                      distance, options.latch_position_tolerance,
                                      f"The joints move while {primary.interface} and "
                                      f"{anchor.interface} are both latched to the structure, "
                                      f"pulling {anchor.interface} {distance * 1000:.1f} mm off "
                                      "its support.")
                    return


def _placed(latch) -> str:
    return (f"{latch.interface} to {latch.support} (rotation index {latch.rotation_index})"
            if latch else "nothing (held, or free)")


def _distance(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    error = a.actInv(b)
    return float(np.linalg.norm(error.translation)), float(np.linalg.norm(pin.log3(error.rotation)))


def placed_object(scene: Scene, object_id: str, latch: Latch) -> pin.SE3:
    """The world pose of an object latched to a support (the validator's own mating)."""
    si = mated_pose(scene.supports[latch.support].pose, latch.rotation_index)
    return si * scene.objects[object_id].interfaces[latch.interface].pose.inverse()
