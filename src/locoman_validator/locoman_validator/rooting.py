"""A URDF described from another link: the validator's own re-rooting, at the XML level,
so that Pinocchio's parser builds a fixed-base model whose universe is a latched SI.

Walking the tree from the new root, a joint met from its child is reversed: it becomes a
joint from the old child to the old parent, placed at the old child's frame, about the
opposite axis (the joint variable and its limits stay the same), and the old parent's frame
is moved to that joint's frame. Everything a moved frame carries (inertial, visual and
collision origins, the origins of its other joints) is re-expressed in the new frame.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin


def element_origin(element: ET.Element | None) -> pin.SE3:
    if element is None:
        return pin.SE3.Identity()
    xyz = [float(x) for x in element.get("xyz", "0 0 0").split()]
    rpy = [float(x) for x in element.get("rpy", "0 0 0").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def set_origin(parent: ET.Element, placement: pin.SE3) -> None:
    element = parent.find("origin")
    if element is None:
        element = ET.SubElement(parent, "origin")
    element.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
    element.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(placement.rotation)))


def rooted_urdf(text: str, root: str) -> str:
    """The URDF ``text`` re-rooted at the link ``root`` (same links, joints and limits)."""
    robot = ET.fromstring(text)
    links = {link.get("name"): link for link in robot.findall("link")}
    if root not in links:
        raise ValueError(f"the URDF has no link {root!r}")
    joints = robot.findall("joint")
    touching: dict[str, list[ET.Element]] = {name: [] for name in links}
    for joint in joints:
        touching[joint.find("parent").get("link")].append(joint)
        touching[joint.find("child").get("link")].append(joint)
    shift = {root: pin.SE3.Identity()}  # new frame of a link in its old frame
    frontier = [root]
    while frontier:
        link = frontier.pop()
        to_new = shift[link].inverse()  # old frame of ``link`` -> its new frame
        for joint in touching[link]:
            parent, child = joint.find("parent"), joint.find("child")
            if parent.get("link") == link and child.get("link") not in shift:
                set_origin(joint, to_new * element_origin(joint.find("origin")))
                shift[child.get("link")] = pin.SE3.Identity()
                frontier.append(child.get("link"))
            elif child.get("link") == link and parent.get("link") not in shift:
                other = parent.get("link")
                origin = element_origin(joint.find("origin"))
                if joint.get("type") == "fixed":
                    set_origin(joint, to_new * origin.inverse())
                    shift[other] = pin.SE3.Identity()
                else:
                    set_origin(joint, to_new)
                    axis = joint.find("axis")
                    u = np.array([float(x) for x in (axis.get("xyz") if axis is not None
                                                     else "1 0 0").split()])
                    if axis is None:
                        axis = ET.SubElement(joint, "axis")
                    axis.set("xyz", " ".join(repr(float(x)) for x in -u))
                    shift[other] = origin
                parent.set("link", link)
                child.set("link", other)
                frontier.append(other)
    if len(shift) != len(links):
        raise ValueError("the URDF's links do not form one tree")
    for name, link in links.items():
        if shift[name].isIdentity():
            continue
        to_new = shift[name].inverse()
        for part in ("inertial", "visual", "collision"):
            for element in link.findall(part):
                set_origin(element, to_new * element_origin(element.find("origin")))
    return ET.tostring(robot, encoding="unicode")
