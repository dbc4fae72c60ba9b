"""The URDF of a modular robot's assembly, built by the validator at the XML level from the
robot file's modules (``RobotConfig.modular``) and the URDF text, without the planner's
tree: its plant then comes from Pinocchio's own parser.

A module keeps its links and internal joints. Where the assembly latches a module by its
base to an SI other than the URDF's (or the module that held it is off the robot), the
module's root joint hangs from a new link at its base SI, and that link is fixed to the
mated SI's frame: the HOTDOCK mating (z opposed, turned by the rotation index about the
mated SI's z). A mount SI not used by a URDF mate gets a link of its own. A base's
``carried`` share of its parent link leaves that link and rides on the base.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from locoman_common.modules import Assembly, ModularRobot, join_order, urdf_mates
from locoman_validator.rooting import element_origin, set_origin

_HALF_TURN_X = pin.SE3(pin.utils.rotate("x", math.pi), pin.utils.zero(3))


def _mated(rotation_index: int) -> pin.SE3:
    """The frame of an SI latched on another's, in that other's frame."""
    turn = pin.SE3(pin.utils.rotate("z", (rotation_index - 1) * math.pi / 2), pin.utils.zero(3))
    return turn * _HALF_TURN_X


def _inertial(link: ET.Element) -> pin.Inertia:
    """A link's <inertial> as a spatial inertia in the link frame."""
    inertial = link.find("inertial")
    origin = element_origin(inertial.find("origin"))
    i = inertial.find("inertia")
    get = lambda k: float(i.get(k, "0"))  # noqa: E731
    about_com = np.array([[get("ixx"), get("ixy"), get("ixz")],
                          [get("ixy"), get("iyy"), get("iyz")],
                          [get("ixz"), get("iyz"), get("izz")]])
    return origin.act(pin.Inertia(float(inertial.find("mass").get("value")), np.zeros(3),
                                  about_com))


def _set_inertial(link: ET.Element, inertia: pin.Inertia) -> None:
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    inertial = ET.Element("inertial")
    link.insert(0, inertial)
    set_origin(inertial, pin.SE3(np.eye(3), inertia.lever))
    ET.SubElement(inertial, "mass", {"value": repr(float(inertia.mass))})
    i = inertia.inertia
    ET.SubElement(inertial, "inertia", {
        k: repr(float(i[a, b])) for k, (a, b) in {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2),
                                                  "iyy": (1, 1), "iyz": (1, 2),
                                                  "izz": (2, 2)}.items()})


def _fixed(robot: ET.Element, name: str, parent: str, child: str, placement: pin.SE3) -> None:
    joint = ET.SubElement(robot, "joint", {"name": name, "type": "fixed"})
    ET.SubElement(joint, "parent", {"link": parent})
    ET.SubElement(joint, "child", {"link": child})
    set_origin(joint, placement)


def assembled_urdf(text: str, modular: ModularRobot | None, assembly: Assembly | None) -> str:
    """The URDF of ``assembly`` (``text`` itself for the URDF's own, or with no modules)."""
    if modular is None or assembly is None or assembly.id == modular.urdf_assembly:
        return text
    present = set(assembly.modules)
    module_of = modular.module_of_link()
    original = urdf_mates(modular)
    as_in_urdf = {end for m in assembly.mates
                  if original.get(frozenset((m.a, m.b))) == m.rotation_index
                  for end in (m.a, m.b)}
    robot = ET.fromstring(text)
    for link in robot.findall("link"):
        if module_of[link.get("name")] not in present:
            robot.remove(link)
    roots = {m.root_joint: m for m in modular.modules.values() if m.root_joint}
    links = {link.get("name"): link for link in robot.findall("link")}
    for joint in robot.findall("joint"):
        child = module_of[joint.find("child").get("link")]
        parent = module_of[joint.find("parent").get("link")]
        module = roots.get(joint.get("name"))
        carried = modular.interfaces[module.base].carried if module else None
        if carried is not None and parent in present and module.base not in as_in_urdf:
            # The base's share of the parent link leaves it with the module.
            link = links[joint.find("parent").get("link")]
            share = element_origin(joint.find("origin")).act(carried)
            _set_inertial(link, pin.Inertia.FromDynamicParameters(
                _inertial(link).toDynamicParameters() - share.toDynamicParameters()))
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
        link = ET.SubElement(robot, "link", {"name": interface.id})
        if interface.carried is not None:
            _set_inertial(link, interface.pose.actInv(interface.carried))
        frame_of[interface.id] = interface.id
        if interface.link is not None:
            _fixed(robot, f"{interface.id}_joint", interface.link, interface.id, interface.pose)
    for mate, joiner, other in join_order(modular, assembly):
        if joiner not in as_in_urdf:
            _fixed(robot, f"{joiner}_mate", frame_of[other], joiner, _mated(mate.rotation_index))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode") + "\n"

