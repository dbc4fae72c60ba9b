"""Contact states from messages: a ContactState message, a plan's start and latches, a
world state, read into the core's contact state with every id and number checked (what the
planner's and the validator's nodes both read)."""

from __future__ import annotations

from locoman_msgs.msg import ContactState, Latch, Plan, WorldState

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch as SceneLatch
from locoman_common.scene import Scene
from locoman_common.state import ContactState as CoreContactState
from locoman_common.state import ReplayError, build_contact_state, object_latches_of


def contact_state_from_msg(scene: Scene, msg: ContactState,
                           objects: dict[str, SceneLatch] | None = None) -> Outcome:
    """The core's contact state from a message, every id and number checked, with the
    objects at ``objects`` (object id -> latch; None = the scene file's initial placement)
    but for the one it holds; its base support must be free of them."""
    return build_contact_state(
        scene, msg.grounded_end_effector, msg.base_support, int(msg.base_rotation_index),
        list(msg.joint_state.name), list(msg.joint_state.position), msg.held_object,
        msg.holding_end_effector, msg.grasp_interface, int(msg.tip_rotation_index), objects)


def object_latches_from_msg(scene: Scene, latches: list[Latch],
                            held: str = "") -> Outcome[dict[str, SceneLatch]]:
    """Where a Latch[] (a plan's start_latches, a world state's latches) puts the objects,
    every SI checked; ``held`` (the robot's held object, "" = none) stays off its support.
    INVALID_GOAL with the reason when a pair names an unknown SI or places an object twice."""
    try:
        return Outcome.success(object_latches_of(
            scene, [(latch.interface_a, latch.interface_b, int(latch.rotation_index)) for latch in latches],
            held))
    except ReplayError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"The latched pairs do not fit "
                               f"{scene.name}: {error}.")


def plan_start_from_msg(scene: Scene, msg: Plan,
                        world: dict[str, SceneLatch] | None = None) -> Outcome[CoreContactState]:
    """A Plan message's start state: the robot as its start says, the objects where its
    start_latches put them; a plan without start_latches (made before the field) starts
    with them at ``world`` (object id -> latch), or the scene file's initial placement when
    None."""
    objects = world
    if msg.start_latches:
        placed = object_latches_from_msg(scene, msg.start_latches, msg.start.held_object)
        if not placed.ok:
            return Outcome.failure(placed.code, f"The plan's start_latches: {placed.message}")
        objects = placed.value
    return contact_state_from_msg(scene, msg.start, objects)


def world_contact_from_msg(scene: Scene, msg: WorldState) -> Outcome[CoreContactState]:
    """The robot's contact state in a world state message, with the objects where its
    latches put them (an object latched to nothing but a hand is held); INVALID_GOAL with
    the reason for another scene's or one that does not fit the scene."""
    if msg.scene != scene.name:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"it is a state of the scene "
                               f"{msg.scene!r}, not {scene.name!r}")
    placed = object_latches_from_msg(scene, msg.latches, msg.robot.held_object)
    if not placed.ok:
        return placed
    return contact_state_from_msg(scene, msg.robot, placed.value)
