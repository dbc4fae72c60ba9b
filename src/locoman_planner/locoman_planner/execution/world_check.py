"""An operator's world state, checked in full before the executor takes it: every id and
rotation index, each SI latched once, each object on one support or in a hand, the robot's
grounding and grasp among the latches, and the robot's pose usable as the planner's start
(joints within limits, no collision: motion.path_planner.PathPlanner.check_state).
A refusal is INVALID_GOAL with one sentence naming the first problem. ROS-free.
Units: rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch, Scene
from locoman_common.spatial import ROTATION_INDICES
from locoman_common.state import ContactState, Grasp, build_contact_state
from locoman_planner.execution.world import WorldState

EE, OBJECT_SI, SUPPORT = "end effector", "object SI", "support"
# Which kinds of SI may be latched together: a foot on the structure, a grasp, a module on
# the structure. Two end effectors, or two objects, never are.
PAIRS = {frozenset((EE, SUPPORT)), frozenset((EE, OBJECT_SI)), frozenset((OBJECT_SI, SUPPORT))}


@dataclass
class RobotFields:
    """The robot's part of a world state, as a message gives it (ContactState's fields)."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    joint_names: list[str]
    positions: list[float]
    held_object: str = ""
    holding_end_effector: str = ""
    grasp_interface: str = ""
    tip_rotation_index: int = 0


@dataclass
class _Latches:
    """The latched pairs, each as (an end effector's or object's SI, the other, r)."""
    pairs: list[tuple[str, str, int]] = field(default_factory=list)
    mate: dict[str, str] = field(default_factory=dict)  # SI -> the SI it is latched to


def checked_world(scene: Scene, robot: RobotFields, latches: list[tuple[str, str, int]],
                  revision: int, check_start: Callable[[ContactState], Outcome]
                  ) -> Outcome[WorldState]:
    """The world state these values describe, at ``revision``, or INVALID_GOAL and why.
    ``check_start`` checks the robot's contact state as the planner checks a start."""
    pairs = _check_latches(scene, latches)
    if not pairs.ok:
        return pairs
    contact = _contact(scene, robot, pairs.value)
    if not contact.ok:
        return contact
    usable = check_start(contact.value)
    if not usable.ok:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"The robot cannot be there: "
                                                       f"{usable.message}")
    return Outcome.success(WorldState(contact.value, tuple(sorted(pairs.value.pairs)),
                                      revision))


def _kind(scene: Scene, interface: str) -> str:
    if interface in scene.robot.end_effectors:
        return EE
    if interface in scene.interface_owner:
        return OBJECT_SI
    return SUPPORT if interface in scene.supports else ""


def _check_latches(scene: Scene, latches: list[tuple[str, str, int]]) -> Outcome[_Latches]:
    result = _Latches()
    for a, b, r in latches:
        kinds = [_kind(scene, a), _kind(scene, b)]
        for name, kind in zip((a, b), kinds):
            if not kind:
                return _refuse(f"The latch {a}-{b} names {name!r}, which is no SI of "
                               f"{scene.name} or of {scene.robot.name}.")
        if r not in ROTATION_INDICES:
            return _refuse(f"The latch {a}-{b} has rotation index {r}; it must be 1..4.")
        if frozenset(kinds) not in PAIRS:
            return _refuse(f"{a} and {b} cannot be latched together ({kinds[0]} with "
                           f"{kinds[1]}): a latch joins an end effector to a support or an "
                           "object, or an object to a support.")
        for name in (a, b):
            if name in result.mate:
                return _refuse(f"{name} is latched twice, to {result.mate[name]} and to "
                               f"{b if name == a else a}; an SI holds one thing.")
        result.mate[a], result.mate[b] = b, a
        # (end effector or object SI, the other): as the world state lists its pairs
        first = a if kinds[0] == EE or kinds[1] == SUPPORT else b
        result.pairs.append((first, b if first == a else a, int(r)))
    for object_id, obj in scene.objects.items():
        on = [(i, result.mate[i]) for i in obj.interfaces if i in result.mate]
        supports = [(i, m) for i, m in on if m in scene.supports]
        if len(supports) > 1:
            return _refuse(f"{object_id} is latched to {supports[0][1]} and to "
                           f"{supports[1][1]}; an object is on one support at a time.")
        if len(on) > 1 and not supports:
            return _refuse(f"{object_id} is held by {on[0][1]} and by {on[1][1]}; one hand "
                           "at a time.")
        if not on:
            return _refuse(f"{object_id} is latched to nothing: it would float free; latch "
                           "it to a support or to an end effector.")
    return Outcome.success(result)


def _contact(scene: Scene, robot: RobotFields, latches: _Latches) -> Outcome[ContactState]:
    ees, ground = scene.robot.end_effectors, robot.grounded_end_effector
    if ground not in ees or not ees[ground].can_ground:
        return _refuse(f"{ground!r} is not an end effector of {scene.robot.name} that can be "
                       f"grounded (it has {', '.join(ees)}).")
    if robot.base_support not in scene.supports:
        return _refuse(f"No support {robot.base_support!r} in the scene {scene.name}.")
    if robot.base_rotation_index not in ROTATION_INDICES:
        return _refuse(f"base_rotation_index must be 1..4, not {robot.base_rotation_index}.")
    if latches.mate.get(ground) != robot.base_support or \
            (ground, robot.base_support, robot.base_rotation_index) not in latches.pairs:
        return _refuse(f"The robot stands {ground} on {robot.base_support} "
                       f"(r = {robot.base_rotation_index}), but the latches do not latch them "
                       "so; list that latch.")
    if not robot.joint_names:
        return _refuse("The robot's joint_state must give every joint's position.")
    joints = build_contact_state(scene, "", "", 0, robot.joint_names, robot.positions)
    if not joints.ok:
        return _refuse(joints.message)
    on_support = {scene.interface_owner[a]: Latch(a, b, r) for a, b, r in latches.pairs
                  if a in scene.interface_owner}
    grasp = None
    if robot.held_object:
        grasp = Grasp(robot.held_object, robot.holding_end_effector, robot.grasp_interface,
                      int(robot.tip_rotation_index))
        if scene.interface_owner.get(grasp.interface) != grasp.object_id:
            return _refuse(f"{grasp.interface!r} is no SI of {grasp.object_id!r}.")
        if (grasp.end_effector, grasp.interface, grasp.rotation_index) not in latches.pairs:
            return _refuse(f"The robot holds {grasp.object_id} by {grasp.interface} with "
                           f"{grasp.end_effector} (r = {grasp.rotation_index}), but the latches "
                           "do not latch them so; list that latch.")
        if grasp.object_id in on_support:
            return _refuse(f"{grasp.object_id} is held and latched to "
                           f"{on_support[grasp.object_id].support}: a grasp not yet released "
                           "leaves held_object empty (the object counts as on its support).")
    for a, b, _ in latches.pairs:
        if a in ees and b in scene.interface_owner:
            object_id = scene.interface_owner[b]
            if object_id not in on_support and (grasp is None or grasp.object_id != object_id):
                return _refuse(f"{a} is latched to {b}, so the robot holds {object_id}: say "
                               "so in held_object, holding_end_effector, grasp_interface and "
                               "tip_rotation_index.")
    contact = ContactState(ground, robot.base_support, int(robot.base_rotation_index),
                           np.asarray(joints.value.q, dtype=float), grasp,
                           {o: on_support[o] for o in scene.objects if o in on_support})
    return Outcome.success(contact)


def _refuse(sentence: str) -> Outcome:
    return Outcome.failure(ErrorCode.INVALID_GOAL, sentence)


def same_world(a: WorldState, b: WorldState) -> bool:
    """Whether two world states describe the same world (their revisions aside): the same
    arrangement (a reconfiguration's scene, or the file's), grounding, grasp and object
    latches, joints within world.JOINT_TOLERANCE, the same latched pairs (in either order)."""
    def pairs(world: WorldState) -> set:
        return {(frozenset((x, y)), r) for x, y, r in world.latched}

    return a.rearranged is b.rearranged and not a.difference(b.contact) and pairs(a) == pairs(b)
