"""Scenes: the structure (bodies and the supports fixed on them), the movable objects and
their SIs, the latches, gravity and the robot's start, read from a scene file
(``read_scene``; the schema is documented in config/scenes/README.md). The planner's
``model.scene.load_scene`` also checks that the start is free of collisions.

Poses are in metres and radians; the world frame is the scene's; every SI frame has z out
of its mating face.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_common.config import ConfigError, Section, load_yaml, unique_ids
from locoman_common.modules import assembled_tree, parked
from locoman_common.robot import RobotConfig, RobotDescription, load_robot_config
from locoman_common.spatial import ROTATION_INDICES, mating_frame, section_pose
from locoman_common.urdf import Shape, link_poses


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


@dataclass(frozen=True)
class ParkedModule:
    """A module of a modular robot off the robot: latched to a support by one of its SIs
    (``latch.interface``), its joints locked at ``positions`` (rad, by name). Its collision
    shapes are bodies of the scene ("<module>:<link>:<k>"), its base and mounts supports (by
    their ids)."""
    module: str
    latch: Latch
    positions: dict[str, float]


@dataclass
class Scene:
    name: str
    file: Path
    robot: RobotDescription  # the planner's scenes carry its Robot, which has rooted models
    gravity: np.ndarray  # world frame, m/s^2
    bodies: dict[str, Body]
    supports: dict[str, Support]
    objects: dict[str, SceneObject]
    object_latches: dict[str, Latch]  # object id -> its latch in the initial state
    initial: InitialState
    frame_id: str = "world"
    interface_owner: dict[str, str] = field(default_factory=dict)  # object SI id -> object
    parked: dict[str, ParkedModule] = field(default_factory=dict)  # by module id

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

    def parked_interfaces(self) -> set[str]:
        """The supports that are SIs of parked modules (a base, a mount): an SI of the robot
        there is latched to nothing (a latch would make the module the robot's)."""
        return {s.id for s in self.supports.values() if s.body.split(":")[0] in self.parked}

    def occupant(self, support_id: str) -> str:
        """What is latched to a support in the initial state: an object's SI, an end
        effector, or ""."""
        if self.initial.base_support == support_id:
            return self.initial.grounded_end_effector
        for latch in self.object_latches.values():
            if latch.support == support_id:
                return latch.interface
        return ""


def read_scene(path: Path | str,
               make_robot: Callable[[RobotConfig], RobotDescription] = RobotDescription,
               changes: dict | None = None) -> Scene:
    """Read and check a scene file, and the robot configuration it names (its robot made
    by ``make_robot``). ``changes``: top-level keys, in the file's schema, that replace the
    file's (``rearranged``). The initial state must be within the joint limits; whether it
    is free of collisions is not checked here."""
    path = Path(path)
    top = load_yaml(path, "scene file")
    if changes:
        top.data = {**{k: v for k, v in top.data.items() if k not in changes},
                    **{k: v for k, v in changes.items() if v is not None}}
    name = top.string("name")
    robot_file = top.path("robot")
    gravity = np.array(top.vector("gravity", 3))
    frame_id = top.string("frame_id", "world")
    # A modular robot's assembly (default: its URDF's).
    assembly = top.string("assembly") if top.has("assembly") else None
    robot = make_robot(load_robot_config(robot_file, assembly))
    bodies = _bodies(top)
    supports = _supports(top, bodies)
    objects, latches, owner = _objects(top, bodies, supports)
    parked = _parked_modules(top, robot, bodies, supports)
    ee, base, rotation, positions = _initial_state(top, robot, supports)
    top.done()
    q = _start_positions(path, robot, positions)
    _check_occupancy(path, base, ee, latches)
    return Scene(name, path, robot, gravity, bodies, supports, objects, latches,
                 InitialState(ee, base, rotation, q), frame_id, owner, parked)


def rearranged(scene: Scene, assembly: str, parked_modules: tuple[ParkedModule, ...],
               grounding: tuple[str, str, int], positions: dict[str, float],
               object_latches: dict[str, Latch],
               make_robot: Callable[[RobotConfig], RobotDescription] = RobotDescription
               ) -> Scene:
    """``scene``'s file read again as a reconfiguration left it (issue 26): its modular
    robot in ``assembly``, the modules ``parked_modules`` off it, the robot starting
    grounded as ``grounding`` says (end effector, support, rotation index) at joint
    ``positions`` (rad, by name) and the objects on the supports of ``object_latches`` (a
    held object stays where the file has it). ConfigError when they do not fit the file.
    Each arrangement (file, assembly, parked modules, kind of robot) is read once, with
    the start and object latches of the first time: a goal and a world state give their
    own."""
    key = (scene.file, assembly, make_robot, tuple(sorted(
        (p.module, p.latch, tuple(sorted(p.positions.items()))) for p in parked_modules)))
    if key not in _ARRANGED:
        _ARRANGED[key] = _read_arranged(scene, assembly, parked_modules, grounding, positions,
                                        object_latches, make_robot)
    return _ARRANGED[key]


_ARRANGED: dict[tuple, Scene] = {}


def _read_arranged(scene, assembly, parked_modules, grounding, positions, object_latches,
                   make_robot) -> Scene:
    top = load_yaml(scene.file, "scene file")
    objects = [{**entry, "latched_to": _latch_data(object_latches[entry.get("id")])}
               if isinstance(entry, dict) and entry.get("id") in object_latches else entry
               for entry in top.data.get("objects") or []]
    changes = {
        "assembly": assembly,
        "parked_modules": [{"module": p.module, "latched_to": _latch_data(p.latch),
                            "joint_positions": dict(p.positions)} for p in parked_modules]
        or None,
        "objects": objects or None,
        "initial_state": {"grounded_end_effector": grounding[0], "base_support": grounding[1],
                          "base_rotation_index": grounding[2],
                          "joint_positions": dict(positions)}}
    return read_scene(scene.file, make_robot, changes)


def _latch_data(latch: Latch) -> dict:
    return {"interface": latch.interface, "support": latch.support,
            "rotation_index": latch.rotation_index}


def _bodies(top: Section) -> dict[str, Body]:
    bodies = []
    for section in top.sections("bodies"):
        bodies.append(Body(section.string("id"), section_pose(section.section("pose", False)),
                           _shape(section.section("shape"))))
        section.done()
    unique_ids(bodies, "body", top, "bodies")
    return {b.id: b for b in bodies}


def _supports(top: Section, bodies: dict[str, Body]) -> dict[str, Support]:
    supports = []
    for section in top.sections("supports"):
        body = section.string("body")
        if body not in bodies:
            section.fail(f"body {body!r} is not among the scene's bodies", "body")
        local = section_pose(section.section("pose", False))
        supports.append(Support(section.string("id"), body, bodies[body].pose * local,
                                section.string("si_type")))
        section.done()
    unique_ids(supports, "support", top, "supports")
    return {s.id: s for s in supports}


def _parked_modules(top: Section, robot: RobotDescription, bodies: dict[str, Body],
                    supports: dict[str, Support]) -> dict[str, ParkedModule]:
    """The ``parked_modules`` of a modular robot's scene; each one's shapes join ``bodies``
    and its base SI ``supports``."""
    found = {}
    modular = robot.config.modular
    for section in top.sections("parked_modules", required=False):
        module = section.string("module")
        if modular is None or module not in modular.modules:
            section.fail(f"{robot.name} has no module {module!r}", "module")
        if module in modular.assemblies[robot.assembly].modules or module in found:
            section.fail(f"module {module!r} is on the robot (assembly {robot.assembly}) or "
                         "parked twice", "module")
        entry = section.section("latched_to")
        latch = Latch(entry.string("interface"), entry.string("support"),
                      entry.integer("rotation_index", ROTATION_INDICES))
        entry.done()
        sis = {i.id: i for i in modular.interfaces.values()
               if i.module == module and (i.end_effector or i.link is None)}
        if latch.interface not in sis:
            section.fail(f"{latch.interface!r} is no SI of module {module!r} (its SIs: "
                         f"{', '.join(sis)})", "latched_to")
        if latch.support not in supports:
            section.fail(f"support {latch.support!r} is not among the scene's supports",
                         "latched_to")
        positions = {k: float(v) for k, v in section.mapping("joint_positions", False).items()}
        tree = assembled_tree(robot.full_tree, modular, parked(module))
        joints = {j.name for j in tree.revolute_joints()}
        unknown = sorted(set(positions) - joints)
        if unknown:
            section.fail(f"module {module!r} has no joint {unknown[0]!r}", "joint_positions")
        positions = {n: positions.get(n, robot.config.home.get(n, 0.0)) for n in sorted(joints)}
        section.done()
        root = sis[latch.interface].link if sis[latch.interface].end_effector else latch.interface
        placed = mating_frame(supports[latch.support].pose, latch.rotation_index)
        poses = link_poses(tree, root, positions)
        for name, link in tree.links.items():
            for k, (shape, shape_pose) in enumerate(link.collisions):
                body = f"{module}:{name}:{k}"
                bodies[body] = Body(body, placed * poses[name] * shape_pose, shape)
        # Its base and mounts (each SI but the one it hangs from) are supports: the robot
        # may latch an SI there (an attach).
        for si in modular.interfaces.values():
            if si.module != module or si.end_effector or si.id == latch.interface:
                continue
            link = si.link or modular.modules[module].root_link
            supports[si.id] = Support(si.id, f"{module}:{link}:0", placed * poses[si.id],
                                      si.si_type)
        found[module] = ParkedModule(module, latch, positions)
    return found


def _objects(top: Section, bodies: dict[str, Body], supports: dict[str, Support]
             ) -> tuple[dict[str, SceneObject], dict[str, Latch], dict[str, str]]:
    """The movable objects, where each is latched, and the object each SI belongs to."""
    objects, latches, owner = [], {}, {}
    for section in top.sections("objects", required=False):
        obj, latch = _object(section, supports, owner)
        objects.append(obj)
        latches[obj.id] = latch
    unique_ids(objects, "object", top, "objects")
    clashing = set(o.id for o in objects) & (set(supports) | set(bodies))
    if clashing:
        top.fail(f"id {sorted(clashing)[0]!r} names both an object and a body or support",
                 "objects")
    return {o.id: o for o in objects}, latches, owner


def _object(section: Section, supports: dict[str, Support], owner: dict[str, str]
            ) -> tuple[SceneObject, Latch]:
    """One object and its latch; its SIs are added to ``owner``."""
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
        interface = ObjectInterface(entry.string("id"), section_pose(entry.section("pose", False)),
                                    entry.string("si_type"))
        if interface.id in interfaces or interface.id in owner or interface.id in supports:
            entry.fail(f"duplicate interface id {interface.id!r}", "id")
        interfaces[interface.id] = interface
        owner[interface.id] = object_id
        entry.done()
    if not interfaces:
        section.fail("an object needs at least one interface", "interfaces")
    latch = _latched_to(section.section("latched_to"), object_id, interfaces, supports)
    section.done()
    return SceneObject(object_id, mass, inertia, shape, interfaces), latch


def _latched_to(section: Section, object_id: str, interfaces: dict[str, ObjectInterface],
                supports: dict[str, Support]) -> Latch:
    latch = Latch(section.string("interface"), section.string("support"),
                  section.integer("rotation_index", ROTATION_INDICES))
    if latch.interface not in interfaces:
        section.fail(f"interface {latch.interface!r} is not one of {object_id}'s", "interface")
    if latch.support not in supports:
        section.fail(f"support {latch.support!r} is not among the scene's supports", "support")
    section.done()
    return latch


def _initial_state(top: Section, robot: RobotDescription, supports: dict[str, Support]
                   ) -> tuple[str, str, int, dict]:
    """The grounded end effector, its support, its rotation index and the joint positions
    given (name -> rad)."""
    start = top.section("initial_state")
    ee = start.string("grounded_end_effector")
    if ee not in robot.end_effectors:
        start.fail(f"{robot.name} has no end effector {ee!r} (it has "
                   f"{', '.join(robot.end_effectors)})", "grounded_end_effector")
    if not robot.end_effectors[ee].can_ground:
        start.fail(f"end effector {ee!r} cannot be grounded", "grounded_end_effector")
    base = start.string("base_support")
    if base not in supports:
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
    return ee, base, rotation, positions


def _start_positions(path: Path, robot: RobotDescription, positions: dict) -> np.ndarray:
    """The start's joint positions (physical order, rad): those given, the others at home;
    all within the limits."""
    q = robot.physical_vector({k: float(v) for k, v in positions.items()})
    outside = (q < robot.lower) | (q > robot.upper)
    if np.any(outside):
        j = int(np.argmax(outside))
        given = "" if robot.joint_names[j] in positions else " (its home position)"
        raise ConfigError(f"{path}: initial_state.joint_positions: {robot.joint_names[j]} at "
                          f"{q[j]:.4f} rad{given} is outside its limits [{robot.lower[j]:.4f}, "
                          f"{robot.upper[j]:.4f}]")
    return q


def _check_occupancy(path: Path, base: str, ee: str, latches: dict[str, Latch]) -> None:
    """No support holds two things: the grounded end effector and the objects."""
    taken: dict[str, str] = {base: ee}
    for object_id, latch in latches.items():
        if latch.support in taken:
            raise ConfigError(f"{path}: objects: {object_id} is latched to {latch.support}, "
                              f"which {taken[latch.support]} already occupies")
        taken[latch.support] = object_id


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
