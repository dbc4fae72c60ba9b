"""The URDF of a modular robot's assembly, built by the validator at the XML level from the
robot file's modules (``RobotConfig.modular``) and the URDF text, without the planner's
tree: its plant then comes from Pinocchio's own parser.

A module keeps its links and internal joints. Where the assembly latches a module by its
base to an SI other than the URDF's (or the module that held it is off the robot), the
module's root joint hangs from a new link at its base SI, and that link is fixed to the
mated SI's frame: the HOTDOCK mating (z opposed, turned by the rotation index about the
mated SI's z). A mount SI not used by a URDF mate gets a link of its own.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pinocchio as pin

from locoman_common.modules import ModularRobot, join_order
from locoman_validator.rooting import set_origin

_HALF_TURN_X = pin.SE3(pin.utils.rotate("x", math.pi), pin.utils.zero(3))


def _mated(rotation_index: int) -> pin.SE3:
    """The frame of an SI latched on another's, in that other's frame."""
    turn = pin.SE3(pin.utils.rotate("z", (rotation_index - 1) * math.pi / 2), pin.utils.zero(3))
    return turn * _HALF_TURN_X


def _fixed(robot: ET.Element, name: str, parent: str, child: str, placement: pin.SE3) -> None:
    joint = ET.SubElement(robot, "joint", {"name": name, "type": "fixed"})
    ET.SubElement(joint, "parent", {"link": parent})
    ET.SubElement(joint, "child", {"link": child})
    set_origin(joint, placement)


def assembled_urdf(text: str, modular: ModularRobot | None, assembly_id: str | None) -> str:
    """The URDF of assembly ``assembly_id`` (``text`` itself for the URDF's own)."""
    if modular is None or assembly_id == modular.urdf_assembly:
        return text
    assembly = modular.assemblies[assembly_id]
    present = set(assembly.modules)
    module_of = {link: m.id for m in modular.modules.values() for link in m.links}
    original = {frozenset((m.a, m.b)): m.rotation_index
                for m in modular.assemblies[modular.urdf_assembly].mates}
    as_in_urdf = {end for m in assembly.mates
                  if original.get(frozenset((m.a, m.b))) == m.rotation_index
                  for end in (m.a, m.b)}
    robot = ET.fromstring(text)
    for link in robot.findall("link"):
        if module_of[link.get("name")] not in present:
            robot.remove(link)
    roots = {m.root_joint: m for m in modular.modules.values() if m.root_joint}
    for joint in robot.findall("joint"):
        child = module_of[joint.find("child").get("link")]
        parent = module_of[joint.find("parent").get("link")]
        module = roots.get(joint.get("name"))
        if child not in present:
            robot.remove(joint)
        elif module is not None and module.base not in as_in_urdf:
            base = modular.interfaces[module.base]
            joint.find("parent").set("link", base.id)
            set_origin(joint, base.pose.inverse())
        elif parent not in present:
            robot.remove(joint)
    frame_of = {}
    for interface in modular.interfaces.values():
        if interface.module not in present or interface.id in as_in_urdf:
            continue
        if interface.end_effector:
            frame_of[interface.id] = interface.link
            continue
        ET.SubElement(robot, "link", {"name": interface.id})
        frame_of[interface.id] = interface.id
        if interface.link is not None:
            _fixed(robot, f"{interface.id}_joint", interface.link, interface.id, interface.pose)
    for mate, joiner, other in join_order(modular, assembly):
        if joiner not in as_in_urdf:
            _fixed(robot, f"{joiner}_mate", frame_of[other], joiner, _mated(mate.rotation_index))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"

