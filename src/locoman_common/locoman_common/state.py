"""Contact states: where the robot stands, how it is posed, and what it holds."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.robot import RobotDescription
from locoman_common.scene import Latch, Scene
from locoman_common.spatial import ROTATION_INDICES, mating_frame


@dataclass(frozen=True)
class Grasp:
    """An object held by an end effector: its SI ``interface`` latched to the end effector's
    SI with ``rotation_index``."""
    object_id: str
    end_effector: str
    interface: str
    rotation_index: int

    def object_in_ee_si(self, scene: Scene) -> pin.SE3:
        """Pose of the object's frame in the holding end effector's SI frame."""
        obj = scene.objects[self.object_id]
        return mating_frame(obj.interfaces[self.interface].pose, self.rotation_index).inverse()


def grasps_of(grasp: Grasp | tuple[Grasp, ...] | None) -> tuple[Grasp, ...]:
    """One held object, every held object or none, as a tuple."""
    return () if grasp is None else (grasp,) if isinstance(grasp, Grasp) else tuple(grasp)


@dataclass
class ContactState:
    """The robot latched by ``grounded_end_effector`` on ``base_support`` with
    ``base_rotation_index``, at joint positions ``q`` (physical order, rad), holding
    ``grasp`` (or nothing) and, in a dual-arm motion, the ``further_grasps`` of other end
    effectors (``grasps()`` lists them all; ``grasp`` is the first, so that code that knows
    one held object keeps working); ``object_latches`` says where every object that is not
    held is."""
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    q: np.ndarray
    grasp: Grasp | None = None
    object_latches: dict[str, Latch] = field(default_factory=dict)
    further_grasps: tuple[Grasp, ...] = ()

    def __post_init__(self) -> None:
        if self.further_grasps and self.grasp is None:
            raise ValueError("further_grasps need a first grasp")
        grasps = self.grasps()
        if len({g.end_effector for g in grasps}) != len(grasps) \
                or len({g.object_id for g in grasps}) != len(grasps):
            raise ValueError("each end effector holds one object, each object one end effector")

    def grasps(self) -> tuple[Grasp, ...]:
        """Every object held, the first grasp first."""
        return () if self.grasp is None else (self.grasp, *self.further_grasps)

    def held_objects(self) -> frozenset[str]:
        return frozenset(g.object_id for g in self.grasps())

    def grasp_of(self, end_effector: str) -> Grasp | None:
        """What ``end_effector`` holds, or None."""
        return next((g for g in self.grasps() if g.end_effector == end_effector), None)

    def holding(self, grasps: tuple[Grasp, ...]) -> ContactState:
        """A copy that holds ``grasps`` (first as ``grasp``), their objects off their supports."""
        held = {g.object_id for g in grasps}
        return dataclasses.replace(
            self, q=self.q.copy(), grasp=grasps[0] if grasps else None,
            further_grasps=tuple(grasps[1:]),
            object_latches={k: v for k, v in self.object_latches.items() if k not in held})

    @staticmethod
    def initial(scene: Scene) -> ContactState:
        start = scene.initial
        return ContactState(start.grounded_end_effector, start.base_support,
                            start.base_rotation_index, start.q.copy(), None,
                            dict(scene.object_latches))

    def base_pose(self, scene: Scene) -> pin.SE3:
        """World pose of the grounded end effector's SI (the rooted model's universe)."""
        return mating_frame(scene.supports[self.base_support].pose, self.base_rotation_index)

    def object_poses(self, scene: Scene) -> dict[str, pin.SE3]:
        """World poses of the objects that are not held."""
        held = self.held_objects()
        return {object_id: scene.object_pose(object_id, latch)
                for object_id, latch in self.object_latches.items() if object_id not in held}

    def latched_pairs(self, feet=()) -> tuple[tuple[str, str, int], ...]:
        """Every pair of SIs latched in this state, sorted, as (SI, SI, rotation index): the
        grounded end effector on its base, ``feet`` (other end effectors latched to
        supports: items with end_effector, support, rotation_index, such as a walk's
        trailing foot), every grasp, and each object that is not held on its support."""
        pairs = [(self.grounded_end_effector, self.base_support, self.base_rotation_index)]
        pairs += [(f.end_effector, f.support, f.rotation_index) for f in feet]
        held = self.held_objects()
        pairs += [(latch.interface, latch.support, latch.rotation_index)
                  for o, latch in self.object_latches.items() if o not in held]
        pairs += [(g.end_effector, g.interface, g.rotation_index) for g in self.grasps()]
        return tuple(sorted((a, b, int(r)) for a, b, r in pairs))

    def occupant(self, support_id: str) -> str:
        """What is latched to a support in this state: an end effector, an object's SI, or ""."""
        if support_id == self.base_support:
            return self.grounded_end_effector
        for latch in self.object_latches.values():
            if latch.support == support_id:
                return latch.interface
        return ""


def held_object_poses(scene: Scene, base_pose: pin.SE3, grasps, rooted, data
                      ) -> dict[str, pin.SE3]:
    """World pose of each object in ``grasps``, from ``data`` with the rooted model's
    frames placed (framesForwardKinematics) and ``base_pose``, the grounded SI's world pose."""
    poses = {}
    for grasp in grasps:
        hand = scene.robot.end_effectors[grasp.end_effector].interface_link
        poses[grasp.object_id] = (base_pose * data.oMf[rooted.frame_id(hand)]
                                  * grasp.object_in_ee_si(scene))
    return poses


def build_contact_state(scene: Scene, grounded_end_effector: str, base_support: str,
                        base_rotation_index: int, joint_names: list[str],
                        positions: list[float], held_object: str = "",
                        holding_end_effector: str = "", grasp_interface: str = "",
                        tip_rotation_index: int = 0,
                        object_latches: dict[str, Latch] | None = None
                        ) -> Outcome[ContactState]:
    """A contact state from plain values, as a request gives them; every id and number is
    checked. An empty ``base_support`` means the scene's initial state; empty
    ``joint_names`` mean the initial joint positions. Objects not held are where
    ``object_latches`` (object id -> latch) has them, by default where the scene starts
    them; the base support must be free of them."""
    placed = dict(scene.object_latches if object_latches is None else object_latches)
    based = _based_state(scene, grounded_end_effector, base_support, base_rotation_index,
                         placed)
    if not based.ok:
        return based
    state = based.value
    if joint_names:
        q = _joint_positions(scene.robot, joint_names, positions)
        if not q.ok:
            return q
        state.q = q.value
    if held_object:
        grasp = _grasp(scene, state, held_object, holding_end_effector, grasp_interface,
                       tip_rotation_index)
        if not grasp.ok:
            return grasp
        state.grasp = grasp.value
        state.object_latches.pop(held_object, None)  # held: its support is free
    return Outcome.success(state)


def _based_state(scene: Scene, grounded_end_effector: str, base_support: str,
                 base_rotation_index: int, placed: dict[str, Latch]) -> Outcome[ContactState]:
    """The state of the base (the scene's initial one where ``base_support`` is empty) at
    the initial joint positions, the objects ``placed``, holding nothing."""
    robot = scene.robot
    if not base_support:
        state = ContactState.initial(scene)
        state.object_latches = placed
        if grounded_end_effector and grounded_end_effector != state.grounded_end_effector:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"In the scene's initial state the grounded end effector is "
                                   f"{state.grounded_end_effector}, not {grounded_end_effector}; "
                                   "give base_support too.")
        return Outcome.success(state)
    if grounded_end_effector not in robot.end_effectors:
        return Outcome.failure(ErrorCode.UNKNOWN_END_EFFECTOR,
                               f"{robot.name} has no end effector {grounded_end_effector!r} "
                               f"(it has {', '.join(robot.end_effectors)}).")
    if not robot.end_effectors[grounded_end_effector].can_ground:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{grounded_end_effector} cannot be grounded.")
    if base_support not in scene.supports:
        return Outcome.failure(ErrorCode.UNKNOWN_SUPPORT,
                               f"No support {base_support!r} in the scene {scene.name}.")
    if base_rotation_index not in ROTATION_INDICES:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"base_rotation_index must be 1..4, not {base_rotation_index}.")
    for latch in placed.values():
        if latch.support == base_support:
            return Outcome.failure(ErrorCode.START_STATE_INVALID,
                                   f"The base support {base_support} is occupied by "
                                   f"{latch.interface}.")
    return Outcome.success(ContactState(grounded_end_effector, base_support,
                                        base_rotation_index, scene.initial.q.copy(), None,
                                        placed))


def _joint_positions(robot: RobotDescription, joint_names: list[str], positions: list[float]
                     ) -> Outcome[np.ndarray]:
    """Every joint's position (physical order, rad) from names and values."""
    q = robot.home.copy()
    if len(positions) != len(joint_names):
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"joint_state has {len(joint_names)} names but "
                               f"{len(positions)} positions.")
    unknown = [n for n in joint_names if n not in robot.joint_names]
    if unknown:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{robot.name} has no joint {unknown[0]!r}.")
    missing = sorted(set(robot.joint_names) - set(joint_names))
    if missing:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"joint_state must give every joint; {missing[0]} is missing.")
    for name, value in zip(joint_names, positions):
        q[robot.joint_index(name)] = value
    if not np.all(np.isfinite(q)):
        return Outcome.failure(ErrorCode.INVALID_GOAL, "joint_state has a NaN or infinite position.")
    return Outcome.success(q)


def _grasp(scene: Scene, state: ContactState, held_object: str, holding_end_effector: str,
           grasp_interface: str, tip_rotation_index: int) -> Outcome[Grasp]:
    """The grasp of ``held_object`` by an end effector other than ``state``'s grounded one."""
    robot = scene.robot
    if held_object not in scene.objects:
        return Outcome.failure(ErrorCode.UNKNOWN_OBJECT,
                               f"No object {held_object!r} in the scene {scene.name}.")
    if holding_end_effector not in robot.end_effectors or \
            holding_end_effector == state.grounded_end_effector:
        return Outcome.failure(ErrorCode.UNKNOWN_END_EFFECTOR,
                               f"holding_end_effector must be one of {robot.name}'s end "
                               f"effectors other than the grounded one, not "
                               f"{holding_end_effector!r}.")
    if grasp_interface not in scene.objects[held_object].interfaces:
        return Outcome.failure(ErrorCode.UNKNOWN_INTERFACE,
                               f"{held_object} has no SI {grasp_interface!r} (it has "
                               f"{', '.join(scene.objects[held_object].interfaces)}).")
    if tip_rotation_index not in ROTATION_INDICES:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"tip_rotation_index must be 1..4, not {tip_rotation_index}.")
    return Outcome.success(Grasp(held_object, holding_end_effector, grasp_interface,
                                 tip_rotation_index))


class ReplayError(ValueError):
    """The plan's latch commands or steps do not fit the scene or each other."""


def object_latches_of(scene: Scene, pairs, held: str = "") -> dict[str, Latch]:
    """Where the objects are, from latched pairs ((a, b, rotation index), either way round):
    each pair of an object's SI with a support places that object; the object ``held`` (by
    the robot, "" = none) and pairs of other SIs (feet, grasps) place nothing. In the
    scene's order of objects. Raises ReplayError for an SI the scene and the robot do not
    have, or an object placed twice."""
    owner = scene.interface_owner
    known = set(owner) | set(scene.supports) | set(scene.robot.end_effectors)
    found: dict[str, Latch] = {}
    for a, b, r in pairs:
        for name in (a, b):
            if name not in known:
                raise ReplayError(f"the latched pair {a}|{b} names {name!r}, which is no SI "
                                  f"of {scene.name} or of the robot")
        for interface, support in ((a, b), (b, a)):
            if interface in owner and support in scene.supports:
                object_id = owner[interface]
                if object_id in found:
                    raise ReplayError(f"{object_id} is latched twice ({found[object_id].support} "
                                      f"and {support})")
                found[object_id] = Latch(interface, support, int(r))
    found.pop(held, None)
    # In the scene's order, as ContactState.initial has them (the search visits them so).
    return {o: found[o] for o in scene.objects if o in found}
