"""Contact states from messages: a ContactState message, a plan's start and latches, a
world state, read into the core's contact state with every id and number checked (what the
planner's and the validator's nodes both read)."""

from __future__ import annotations

from locoman_msgs.msg import ContactState, Latch, ParkedModule, Plan, WorldState
from sensor_msgs.msg import JointState

from locoman_common.config import ConfigError
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Latch as SceneLatch
from locoman_common.scene import ParkedModule as CoreParkedModule
from locoman_common.scene import Scene, rearranged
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


# --- a modular robot's arrangement (issue 26) ----------------------------------------------

def parked_modules_msg(scene: Scene) -> list[ParkedModule]:
    """The modules parked in ``scene``, as ParkedModule messages."""
    return [ParkedModule(module=p.module, latched_to=Latch(
        interface_a=p.latch.interface, interface_b=p.latch.support,
        rotation_index=int(p.latch.rotation_index)),
        joint_state=JointState(name=list(p.positions), position=list(p.positions.values())))
        for p in scene.parked.values()]


def assembly_name(scene: Scene) -> str:
    """The scene's robot's assembly as messages give it: "" for a robot that is its URDF (one
    without modules, or the URDF's own assembly, with no module parked)."""
    return "" if scene.robot.config.urdf_assembly else scene.robot.assembly


def arranged_scene_from_msg(scene: Scene, assembly: str, parked: list[ParkedModule],
                            robot: ContactState, latches: list[Latch]) -> Outcome[Scene]:
    """The scene a message's robot is in (a world state's, a plan's start): ``scene``, the
    scene file's, when ``assembly`` ("" = the URDF's own) and ``parked`` are the file's;
    else the file read again with that assembly and those parked modules, the robot as
    ``robot`` has it and the objects where ``latches`` put them
    (locoman_common.scene.rearranged). INVALID_GOAL and why when they do not fit; a scene
    whose robot has no modules is returned as it is."""
    modules = tuple(CoreParkedModule(
        p.module, SceneLatch(p.latched_to.interface_a, p.latched_to.interface_b,
                             int(p.latched_to.rotation_index)),
        {n: float(v) for n, v in zip(p.joint_state.name, p.joint_state.position)})
        for p in parked)
    # A robot without modules: another robot's message, which the caller's checks name.
    modular = scene.robot.config.modular
    if modular is None or (assembly == assembly_name(scene) and sorted(
            modules, key=_module) == sorted(scene.parked.values(), key=_module)):
        return Outcome.success(scene)
    assembly = assembly or modular.urdf_assembly
    # Only the objects' pairs: the others may name SIs of modules the file has elsewhere.
    owner = scene.interface_owner
    placed = object_latches_from_msg(
        scene, [x for x in latches if x.interface_a in owner or x.interface_b in owner],
        robot.held_object)
    if not placed.ok:
        return placed
    try:
        return Outcome.success(rearranged(
            scene, assembly, modules,
            (robot.grounded_end_effector, robot.base_support, int(robot.base_rotation_index)),
            {n: float(v) for n, v in zip(robot.joint_state.name, robot.joint_state.position)},
            placed.value, type(scene.robot)))
    except ConfigError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"The robot as assembly {assembly!r} "
                               f"with {len(modules)} parked module(s) does not fit "
                               f"{scene.name}: {error}")


def _module(parked: CoreParkedModule) -> str:
    return parked.module


def world_scene_from_msg(scene: Scene, msg: WorldState) -> Outcome[Scene]:
    """The scene a world state message is in (``arranged_scene_from_msg``)."""
    return arranged_scene_from_msg(scene, msg.assembly, list(msg.parked_modules), msg.robot,
                                   list(msg.latches))


def plan_scene_from_msg(scene: Scene, msg: Plan) -> Outcome[Scene]:
    """The scene a Plan message starts in (``arranged_scene_from_msg``)."""
    return arranged_scene_from_msg(scene, msg.assembly, list(msg.parked_modules), msg.start,
                                   list(msg.start_latches))
