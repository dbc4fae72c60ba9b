"""Scenes: the structure, its supports, the movable objects, gravity and the robot's start.

The schema is documented in config/scenes/README.md. Poses are in metres and radians; the
world frame is the scene's; every SI frame has z out of its mating face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_planner.model.config import ConfigError, Section, load_yaml, unique_ids
from locoman_planner.model.robot import Robot, load_robot
from locoman_planner.model.spatial import ROTATION_INDICES, mating_frame, pose
from locoman_planner.model.urdf import Shape


@dataclass(frozen=True)
class Body:
    """A fixed part of the structure."""
    id: str
    pose: pin.SE3  # body frame in world
    shape: Shape  # centred on the body frame


@dataclass(frozen=True)
class Support:
    """An SI fixed on the structure."""
    id: str
    body: str
    pose: pin.SE3  # SI frame in world
    si_type: str


@dataclass(frozen=True)
class ObjectInterface:
    id: str
    pose: pin.SE3  # SI frame in the object's frame
    si_type: str


@dataclass(frozen=True)
class SceneObject:
    """A movable object (a module, a tile). Its frame is at its centre of mass."""
    id: str
    mass: float
    inertia: np.ndarray  # 3x3 about the centre of mass, object frame, kg m^2
    shape: Shape
    interfaces: dict[str, ObjectInterface]

    def spatial_inertia(self) -> pin.Inertia:
        return pin.Inertia(self.mass, np.zeros(3), self.inertia)


@dataclass(frozen=True)
class Latch:
    """Two SIs latched together: an object's SI (or an end effector's) on a support's."""
    interface: str
    support: str
    rotation_index: int


@dataclass(frozen=True)
class InitialState:
    grounded_end_effector: str
    base_support: str
    base_rotation_index: int
    q: np.ndarray  # physical joint order, rad


@dataclass
class Scene:
    name: str
    file: Path
    robot: Robot
    gravity: np.ndarray  # world frame, m/s^2
    bodies: dict[str, Body]
    supports: dict[str, Support]
    objects: dict[str, SceneObject]
    object_latches: dict[str, Latch]  # object id -> its latch in the initial state
    initial: InitialState
    frame_id: str = "world"
    interface_owner: dict[str, str] = field(default_factory=dict)  # object SI id -> object

    def object_pose(self, object_id: str, latch: Latch | None = None) -> pin.SE3:
        """World pose of an object latched by ``latch`` (default: its initial latch)."""
        latch = latch or self.object_latches[object_id]
        obj = self.objects[object_id]
        si = mating_frame(self.supports[latch.support].pose, latch.rotation_index)
        return si * obj.interfaces[latch.interface].pose.inverse()

    def interface_pose(self, interface_id: str, object_poses: dict[str, pin.SE3] | None = None
                       ) -> pin.SE3:
        """World pose of a support's SI or of an object's SI (objects where given, else
        where the initial state puts them)."""
        if interface_id in self.supports:
            return self.supports[interface_id].pose
        owner = self.interface_owner[interface_id]
        placed = (object_poses or {}).get(owner) or self.object_pose(owner)
        return placed * self.objects[owner].interfaces[interface_id].pose

    def occupant(self, support_id: str) -> str:
        """What is latched to a support in the initial state: an object's SI, an end
        effector, or ""."""
        if self.initial.base_support == support_id:
            return self.initial.grounded_end_effector
        for latch in self.object_latches.values():
            if latch.support == support_id:
                return latch.interface
        return ""


def _pose(section: Section | None) -> pin.SE3:
    if section is None:
        return pin.SE3.Identity()
    result = pose(section.vector("xyz", 3, (0.0, 0.0, 0.0)),
                  section.vector("rpy", 3, (0.0, 0.0, 0.0)))
    section.done()
    return result


def _shape(section: Section) -> Shape:
    kinds = [k for k in ("box", "cylinder", "sphere") if section.has(k)]
    if len(kinds) != 1:
        section.fail("must give exactly one of box: [lx, ly, lz], cylinder: [radius, length], "
                     "sphere: [radius]")
    kind = kinds[0]
    dims = section.vector(kind, {"box": 3, "cylinder": 2, "sphere": 1}[kind])
    if min(dims) <= 0:
        section.fail(f"dimensions must be > 0, not {list(dims)}", kind)
    section.done()
    return Shape(kind, dims)


def solid_inertia(shape: Shape, mass: float) -> np.ndarray:
    """Inertia about the centre of a uniform solid, kg m^2."""
    if shape.kind == "box":
        lx, ly, lz = shape.dims
        return np.diag([ly * ly + lz * lz, lx * lx + lz * lz, lx * lx + ly * ly]) * mass / 12
    if shape.kind == "cylinder":
        r, h = shape.dims
        side = mass * (3 * r * r + h * h) / 12
        return np.diag([side, side, mass * r * r / 2])
    return np.eye(3) * 0.4 * mass * shape.dims[0] ** 2


def load_scene(path: Path | str, check_start: bool = True) -> Scene:
    """Read and check a scene file, and the robot configuration it names. The initial
    state must be within the joint limits and, unless ``check_start`` is False (to draw a
    broken scene, say), free of collisions."""
    path = Path(path)
    top = load_yaml(path, "scene file")
    name = top.string("name")
    robot_file = top.path("robot")
    gravity = np.array(top.vector("gravity", 3))
    frame_id = top.string("frame_id", "world")
    robot = load_robot(robot_file)

    bodies = []
    for section in top.sections("bodies"):
        bodies.append(Body(section.string("id"), _pose(section.section("pose", False)),
                           _shape(section.section("shape"))))
        section.done()
    unique_ids(bodies, "body", top, "bodies")
    body_ids = {b.id: b for b in bodies}

    supports = []
    for section in top.sections("supports"):
        body = section.string("body")
        if body not in body_ids:
            section.fail(f"body {body!r} is not among the scene's bodies", "body")
        local = _pose(section.section("pose", False))
        supports.append(Support(section.string("id"), body, body_ids[body].pose * local,
                                section.string("si_type")))
        section.done()
    unique_ids(supports, "support", top, "supports")
    support_ids = {s.id: s for s in supports}

    objects, latches, owner = [], {}, {}
    for section in top.sections("objects", required=False):
        object_id = section.string("id")
        mass = section.number("mass", low=0.0, strict_low=True)
        shape = _shape(section.section("shape"))
        if section.has("inertia"):
            inertia = np.diag(section.vector("inertia", 3))
            if min(np.diag(inertia)) <= 0:
                section.fail("principal moments must be > 0", "inertia")
        else:
            inertia = solid_inertia(shape, mass)
        interfaces = {}
        for entry in section.sections("interfaces"):
            interface = ObjectInterface(entry.string("id"), _pose(entry.section("pose", False)),
                                        entry.string("si_type"))
            if interface.id in interfaces or interface.id in owner or interface.id in support_ids:
                entry.fail(f"duplicate interface id {interface.id!r}", "id")
            interfaces[interface.id] = interface
            owner[interface.id] = object_id
            entry.done()
        if not interfaces:
            section.fail("an object needs at least one interface", "interfaces")
        latch_section = section.section("latched_to")
        latch = Latch(latch_section.string("interface"), latch_section.string("support"),
                      latch_section.integer("rotation_index", ROTATION_INDICES))
        if latch.interface not in interfaces:
            latch_section.fail(f"interface {latch.interface!r} is not one of {object_id}'s",
                               "interface")
        if latch.support not in support_ids:
            latch_section.fail(f"support {latch.support!r} is not among the scene's supports",
                               "support")
        latch_section.done()
        section.done()
        objects.append(SceneObject(object_id, mass, inertia, shape, interfaces))
        latches[object_id] = latch
    unique_ids(objects, "object", top, "objects")
    clashing = set(o.id for o in objects) & (set(support_ids) | set(body_ids))
    if clashing:
        top.fail(f"id {sorted(clashing)[0]!r} names both an object and a body or support",
                 "objects")

    start = top.section("initial_state")
    ee = start.string("grounded_end_effector")
    if ee not in robot.end_effectors:
        start.fail(f"{robot.name} has no end effector {ee!r} (it has "
                   f"{', '.join(robot.end_effectors)})", "grounded_end_effector")
    if not robot.end_effectors[ee].can_ground:
        start.fail(f"end effector {ee!r} cannot be grounded", "grounded_end_effector")
    base = start.string("base_support")
    if base not in support_ids:
        start.fail(f"support {base!r} is not among the scene's supports", "base_support")
    rotation = start.integer("base_rotation_index", ROTATION_INDICES)
    positions = start.mapping("joint_positions", required=False)
    for joint, value in positions.items():
        if joint not in robot.joint_names:
            start.fail(f"{robot.name} has no joint {joint!r}", "joint_positions")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            start.fail(f"position of {joint!r} must be a finite number, not {value!r}",
                       "joint_positions")
    start.done()
    top.done()
    q = robot.physical_vector({k: float(v) for k, v in positions.items()})
    outside = (q < robot.lower) | (q > robot.upper)
    if np.any(outside):
        j = int(np.argmax(outside))
        given = "" if robot.joint_names[j] in positions else " (its home position)"
        raise ConfigError(f"{path}: initial_state.joint_positions: {robot.joint_names[j]} at "
                          f"{q[j]:.4f} rad{given} is outside its limits [{robot.lower[j]:.4f}, "
                          f"{robot.upper[j]:.4f}]")

    taken: dict[str, str] = {base: ee}
    for object_id, latch in latches.items():
        if latch.support in taken:
            raise ConfigError(f"{path}: objects: {object_id} is latched to {latch.support}, "
                              f"which {taken[latch.support]} already occupies")
        taken[latch.support] = object_id
    scene = Scene(name, path, robot, gravity, body_ids, support_ids,
                  {o.id: o for o in objects}, latches, InitialState(ee, base, rotation, q),
                  frame_id, owner)
    # The check every goal's start gets, made once at load: a scene that cannot start
    # would fail every goal.
    problem = start_problem(scene) if check_start else ""
    if problem:
        raise ConfigError(f"{path}: {problem}")
    return scene


def start_problem(scene: Scene) -> str:
    """What is wrong with the initial state, naming the first colliding pair; "" if it is
    free."""
    # collision.py builds on this module's Scene, hence the import here.
    from locoman_planner.model.collision import start_collisions

    hits = start_collisions(scene)
    if not hits:
        return ""
    (a, b), more = hits[0], len(hits) - 1
    kind = "self-collision" if ":" not in a and ":" not in b else "collision"
    return (f"initial_state: the start is in {kind}: {a} with {b}"
            + (f" (and {more} more pair{'s' if more > 1 else ''})" if more else "")
            + "; change initial_state.joint_positions, the base, or the objects' latches")
