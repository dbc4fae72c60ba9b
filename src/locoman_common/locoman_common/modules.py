"""A robot made of modules, and the kinematic tree of any of its assemblies.

A modular robot file splits its URDF's links into modules (for MIRROR: the torso and two
arms). A module that hangs from another in the URDF has one *root joint* (the joint from
the other module into it; an arm's J1) and a *base* SI, given in that joint's frame (at
the joint's zero, on the parent side). A base that no mate holds is an end effector of the
assembly (its body: the root joint's child), so an in-series walker stands on it. Other SIs
of a module (the torso's arm mounts) sit on one of its links. An end effector's SI is an
interface too, under the end effector's id.

An *assembly* names its modules and its *mates*: SI ``a`` latched to SI ``b`` with a
rotation index, so that ``b``'s frame is ``mating_frame(a's frame, rotation_index)`` (z
opposed, faces touching, as an SI on a support). The first module of an assembly is its
root; every other module joins the ones before it by its base. The first assembly of the
file is the URDF's own: its mates must put each base where the URDF puts it.

``assembled_tree`` builds an assembly's tree from the URDF's: the links of its modules,
each module's internal joints as they are, each root joint kept as it is where the
assembly has the URDF's mate, and otherwise hung from a new link at the module's base SI
(the joint's origin becomes the inverse of the base's pose). Each mate that is not the
URDF's own becomes a fixed joint, and each SI that is neither an end effector's nor mated
gets a link of its own (a free mount can be latched later). For the URDF's assembly the
tree is the URDF's, number for number.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from locoman_common.config import Section, unique_ids
from locoman_common.spatial import ROTATION_INDICES, mating_frame, se3_distance, section_pose
from locoman_common.urdf import JointSpec, LinkSpec, RobotTree

_X_AXIS = np.array([1.0, 0.0, 0.0])  # a fixed joint's (unused) axis
MATE_TOLERANCE = 1e-6  # m and rad: the URDF's mates are written to about 12 digits


@dataclass(frozen=True)
class Interface:
    """An SI of a module. ``link`` carries it (None for a module's base, which is given in
    the module's root joint frame); ``pose`` is in that frame, z out of the mating face."""
    id: str
    module: str
    link: str | None
    pose: pin.SE3
    si_type: str
    end_effector: bool = False  # an end effector's SI: its link is the SI frame
    # A base's share of its root joint's parent link (in the URDF's assembly, in that
    # link's inertia): kg, about the root joint frame. It leaves the parent link and rides on
    # the base wherever the module is not on its URDF mate.
    carried: pin.Inertia | None = None


@dataclass(frozen=True)
class Module:
    id: str
    links: tuple[str, ...]
    base: str | None  # its base interface's id (a module with a root joint has one)
    root_joint: str | None  # the URDF joint from another module into this one
    root_link: str | None = None  # that joint's child: the module's first body


@dataclass(frozen=True)
class Mate:
    a: str
    b: str
    rotation_index: int  # 1..4: b's frame is mating_frame(a's frame, rotation_index)


@dataclass(frozen=True)
class Assembly:
    id: str
    modules: tuple[str, ...]  # the first is the root
    mates: tuple[Mate, ...]
    # The end effectors it walks on (None: those the robot file makes groundable): a
    # one-arm MAR walks on its arm and its torso.
    walks_on: tuple[str, ...] | None = None

    def mate_of(self, interface: str) -> Mate | None:
        return next((m for m in self.mates if interface in (m.a, m.b)), None)


@dataclass(frozen=True)
class ModularRobot:
    modules: dict[str, Module]
    interfaces: dict[str, Interface]
    assemblies: dict[str, Assembly]  # the first is the URDF's own

    @property
    def urdf_assembly(self) -> str:
        return next(iter(self.assemblies))

    def module_of_link(self) -> dict[str, str]:
        return {link: m.id for m in self.modules.values() for link in m.links}


def read_modules(top: Section, tree: RobotTree, end_effectors: dict) -> ModularRobot:
    """The ``modules`` and ``assemblies`` sections of a robot file, checked against its URDF
    tree and its end effectors (by id: their ``interface_link`` and ``si_type``)."""
    modules, interfaces = _modules(top, tree)
    module_of = {link: m.id for m in modules.values() for link in m.links}
    for ee in end_effectors.values():
        if ee.id in interfaces:
            top.fail(f"interface id {ee.id!r} is also an end effector's id", "modules")
        interfaces[ee.id] = Interface(ee.id, module_of[ee.interface_link], ee.interface_link,
                                      pin.SE3.Identity(), ee.si_type, True)
    robot = ModularRobot(modules, interfaces, {})
    for section in top.sections("assemblies"):
        assembly = Assembly(section.string("id"), tuple(section.strings("modules")),
                            tuple(_mate(s) for s in section.sections("mates", required=False)),
                            tuple(section.strings("walks_on")) if section.has("walks_on")
                            else None)
        section.done()
        for ee in assembly.walks_on or ():
            if ee not in end_effectors:
                section.fail(f"unknown end effector {ee!r}", "walks_on")
        if assembly.id in robot.assemblies:
            section.fail(f"duplicate assembly id {assembly.id!r}", "id")
        problem = assembly_problem(robot, assembly)
        if problem:
            section.fail(problem)
        robot.assemblies[assembly.id] = assembly
    if not robot.assemblies:
        top.fail("a modular robot needs at least one assembly (the first is the URDF's)",
                 "assemblies")
    _check_urdf_assembly(top, robot, tree)
    return robot


def _interface(section: Section, module: str, link: str | None) -> Interface:
    carried = None
    if link is None and section.has("carried"):
        entry = section.section("carried")
        inertia = entry.section("inertia")
        carried = pin.Inertia(entry.number("mass", low=0.0, strict_low=True),
                              np.array(entry.vector("xyz", 3)),
                              np.diag([inertia.number(k, low=0.0) for k in ("ixx", "iyy", "izz")]))
        inertia.done()
        entry.done()
    interface = Interface(section.string("id"), module, link,
                          section_pose(section.section("pose", required=False)),
                          section.string("si_type"), carried=carried)
    section.done()
    return interface


def without(inertia: pin.Inertia, part: pin.Inertia) -> pin.Inertia:
    """``inertia`` less ``part`` (both about one frame): its dynamic parameters are linear."""
    return pin.Inertia.FromDynamicParameters(inertia.toDynamicParameters()
                                             - part.toDynamicParameters())


def _modules(top: Section, tree: RobotTree) -> tuple[dict[str, Module], dict[str, Interface]]:
    modules: dict[str, Module] = {}
    interfaces: dict[str, Interface] = {}
    owner: dict[str, str] = {}
    sections = top.sections("modules")
    for section in sections:
        module_id = section.string("id")
        links = section.strings("links")
        for link in links:
            if link not in tree.links:
                section.fail(f"link {link!r} is not in the URDF", "links")
            if link in owner:
                section.fail(f"link {link!r} is already in module {owner[link]!r}", "links")
            owner[link] = module_id
        found = []
        for entry in section.sections("interfaces", required=False):
            link = entry.string("link")
            if link not in links:
                entry.fail(f"link {link!r} is not one of module {module_id!r}'s links", "link")
            found.append(_interface(entry, module_id, link))
        base = section.section("base", required=False)
        if base is not None:
            found.append(_interface(base, module_id, None))
        section.done()
        for interface in found:
            if interface.id in interfaces:
                section.fail(f"duplicate interface id {interface.id!r}")
            interfaces[interface.id] = interface
        modules[module_id] = Module(module_id, tuple(links),
                                    found[-1].id if base is not None else None, None)
    unique_ids(list(modules.values()), "module", top, "modules")
    missing = [name for name in tree.links if name not in owner]
    if missing:
        top.fail(f"URDF link {missing[0]!r} is in no module", "modules")
    for module in list(modules.values()):
        into = [j for j in tree.joints if owner[j.child] == module.id
                and owner[j.parent] != module.id]
        if len(into) > 1:
            top.fail(f"module {module.id!r} is entered by {len(into)} URDF joints "
                     f"({', '.join(j.name for j in into)}); a module hangs from one", "modules")
        if into and module.base is None:
            top.fail(f"module {module.id!r} hangs from {into[0].parent!r} by {into[0].name!r}, "
                     "so it needs a base (its SI there, in that joint's frame)", "modules")
        if not into and module.base is not None:
            top.fail(f"module {module.id!r} holds the URDF's root, so it has no root joint for "
                     "a base to be given in", "modules")
        modules[module.id] = replace(module, root_joint=into[0].name if into else None,
                                     root_link=into[0].child if into else None)
    return modules, interfaces


def _mate(section: Section) -> Mate:
    mate = Mate(section.string("a"), section.string("b"),
                section.integer("rotation_index", ROTATION_INDICES))
    section.done()
    return mate


def join_order(robot: ModularRobot, assembly: Assembly) -> list[tuple[Mate, str, str]]:
    """Each mate of ``assembly`` with the interface by which a module joins (its base) and
    the interface it joins, in the order the modules join the root; ValueError (a sentence)
    for an assembly that does not make one tree so."""
    joined = [assembly.modules[0]]
    order = []
    waiting = list(assembly.mates)
    while waiting:
        for mate in waiting:
            modules = [robot.interfaces[mate.a].module, robot.interfaces[mate.b].module]
            if (modules[0] in joined) == (modules[1] in joined):
                continue
            joiner, other = (mate.b, mate.a) if modules[0] in joined else (mate.a, mate.b)
            module = robot.interfaces[joiner].module
            if robot.modules[module].base != joiner:
                raise ValueError(f"module {module!r} would join by {joiner!r}, which is not "
                                 f"its base ({robot.modules[module].base or 'it has none'})")
            joined.append(module)
            order.append((mate, joiner, other))
            waiting.remove(mate)
            break
        else:
            raise ValueError(f"mate {waiting[0].a}-{waiting[0].b} closes a loop or joins "
                             "modules not joined to the first")
    loose = [m for m in assembly.modules if m not in joined]
    if loose:
        raise ValueError(f"module {loose[0]!r} is not mated to the others")
    return order


def assembly_problem(robot: ModularRobot, assembly: Assembly) -> str | None:
    """Why ``assembly`` cannot be built from ``robot``'s modules (a sentence), or None."""
    unknown = [m for m in assembly.modules if m not in robot.modules]
    if unknown:
        return f"unknown module {unknown[0]!r} (the modules: {', '.join(robot.modules)})"
    used: set[str] = set()
    for mate in assembly.mates:
        for end in (mate.a, mate.b):
            if end not in robot.interfaces:
                return f"mate {mate.a}-{mate.b}: unknown interface {end!r}"
            if robot.interfaces[end].module not in assembly.modules:
                return (f"mate {mate.a}-{mate.b}: {end!r} is on module "
                        f"{robot.interfaces[end].module!r}, which is not in the assembly")
            if end in used:
                return f"interface {end!r} is mated twice"
            used.add(end)
        if robot.interfaces[mate.a].si_type != robot.interfaces[mate.b].si_type:
            return f"mate {mate.a}-{mate.b} joins SIs of different types"
    try:
        join_order(robot, assembly)
    except ValueError as error:
        return str(error)
    return None


def base_in_parent(tree: RobotTree, robot: ModularRobot, module: str) -> pin.SE3:
    """A module's base SI frame in its root joint's parent link frame, as the URDF has it."""
    joint = next(j for j in tree.joints if j.name == robot.modules[module].root_joint)
    return joint.origin * robot.interfaces[robot.modules[module].base].pose


def _check_urdf_assembly(top: Section, robot: ModularRobot, tree: RobotTree) -> None:
    first = robot.assemblies[robot.urdf_assembly]
    module_of = robot.module_of_link()
    if sorted(first.modules) != sorted(robot.modules):
        top.fail(f"the first assembly ({first.id!r}) is the URDF's, so it has every module",
                 "assemblies")
    for mate, joiner, other in join_order(robot, first):
        module = robot.interfaces[joiner].module
        joint = next(j for j in tree.joints if j.name == robot.modules[module].root_joint)
        carrier = robot.interfaces[other]
        if carrier.link != joint.parent:
            top.fail(f"assembly {first.id!r}: {joiner!r} joins {other!r} on "
                     f"{carrier.link or robot.modules[carrier.module].base!r}, but the URDF "
                     f"hangs module {module!r} from {joint.parent!r} "
                     f"(module {module_of[joint.parent]!r})", "assemblies")
        placed = mating_frame(carrier.pose, mate.rotation_index)
        distance, angle = se3_distance(placed, base_in_parent(tree, robot, module))
        if distance > MATE_TOLERANCE or angle > MATE_TOLERANCE:
            top.fail(f"assembly {first.id!r} is the URDF's, but its mate {mate.a}-{mate.b} "
                     f"puts {joiner!r} {distance:.3f} m and {angle:.3f} rad from where the URDF "
                     "has it", "assemblies")


def assembly_of(robot: ModularRobot, module: str, mates: dict[frozenset, int]
                ) -> Assembly | None:
    """The robot file's assembly of the modules that ``mates`` (latched pairs of module
    SIs, with their rotation index) hold together with ``module``, with exactly those
    mates; None when the file allows no such assembly."""
    joined, grown = {module}, True
    while grown:
        grown = False
        for pair in mates:
            owners = {robot.interfaces[name].module for name in pair}
            if owners & joined and not owners <= joined:
                joined |= owners
                grown = True
    held = {pair: r for pair, r in mates.items()
            if robot.interfaces[next(iter(pair))].module in joined}
    for assembly in robot.assemblies.values():
        if set(assembly.modules) == joined and held == {
                frozenset((m.a, m.b)): m.rotation_index for m in assembly.mates}:
            return assembly
    return None


def parked(module: str) -> Assembly:
    """A module off the robot, on its own."""
    return Assembly(f"{module} (parked)", (module,), ())


def urdf_mates(robot: ModularRobot) -> dict[frozenset, int]:
    return {frozenset((m.a, m.b)): m.rotation_index
            for m in robot.assemblies[robot.urdf_assembly].mates}


def assembled_tree(tree: RobotTree, robot: ModularRobot, assembly: Assembly) -> RobotTree:
    """The kinematic tree of ``assembly`` (the rules in the module docstring)."""
    present = set(assembly.modules)
    module_of = robot.module_of_link()
    original = urdf_mates(robot)
    kept = [m for m in assembly.mates if original.get(frozenset((m.a, m.b))) == m.rotation_index]
    kept_ends = {end for m in kept for end in (m.a, m.b)}
    hung = {m for m in present
            if robot.modules[m].root_joint and robot.modules[m].base not in kept_ends}
    links = {name: link for name, link in tree.links.items() if module_of[name] in present}
    joints = []
    for joint in tree.joints:
        child = module_of[joint.child]
        module = robot.modules[child]
        base = robot.interfaces[module.base] if module.base else None
        if joint.name == module.root_joint and base.carried is not None \
                and base.id not in kept_ends and module_of[joint.parent] in present:
            parent = links[joint.parent]
            links[joint.parent] = replace(parent, inertia=without(
                parent.inertia, joint.origin.act(base.carried)))
        if child not in present:
            continue
        if child in hung and joint.name == module.root_joint:
            joints.append(replace(joint, parent=base.id, origin=base.pose.inverse()))
        elif module_of[joint.parent] in present:
            joints.append(joint)
    frame_link = {}  # interface id -> the link of its SI frame
    for interface in robot.interfaces.values():
        if interface.module not in present or interface.id in kept_ends:
            continue
        if interface.end_effector:
            frame_link[interface.id] = interface.link
            continue
        links[interface.id] = LinkSpec(interface.id, None if interface.carried is None
                                       else interface.pose.actInv(interface.carried))
        frame_link[interface.id] = interface.id
        if interface.link is not None:
            joints.append(JointSpec(f"{interface.id}_joint", "fixed", interface.link,
                                    interface.id, interface.pose, _X_AXIS.copy()))
    for mate, joiner, other in join_order(robot, assembly):
        if mate not in kept:
            joints.append(JointSpec(f"{joiner}_mate", "fixed", frame_link[other], joiner,
                                    mating_frame(pin.SE3.Identity(), mate.rotation_index),
                                    _X_AXIS.copy()))
    return RobotTree(tree.name, links, joints)
