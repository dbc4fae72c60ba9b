"""A minimal URDF reader: the link tree, inertias, joint limits and collision primitives.

The planner re-roots the tree at any end effector, so it needs the URDF as a graph, not as
the single-rooted model a URDF parser builds.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_planner.model.spatial import pose


@dataclass(frozen=True)
class Shape:
    """A collision primitive in its own frame: cylinders along z, boxes centred."""
    kind: str  # "box" (lx, ly, lz), "cylinder" (radius, length), "sphere" (radius,)
    dims: tuple[float, ...]


@dataclass
class LinkSpec:
    name: str
    inertia: pin.Inertia | None = None  # in the link frame
    collisions: list[tuple[Shape, pin.SE3]] = field(default_factory=list)


@dataclass
class JointSpec:
    name: str
    kind: str  # "revolute" or "fixed"
    parent: str
    child: str
    origin: pin.SE3  # child frame at q = 0, in the parent frame
    axis: np.ndarray  # unit, in the child frame
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0


@dataclass
class RobotTree:
    name: str
    links: dict[str, LinkSpec]
    joints: list[JointSpec]

    def revolute_joints(self) -> list[JointSpec]:
        return [j for j in self.joints if j.kind == "revolute"]


class UrdfError(ValueError):
    pass


def _floats(text: str | None, count: int, where: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in (text or "").split())
    if len(values) != count:
        raise UrdfError(f"{where}: expected {count} numbers, got {text!r}")
    return values


def _origin(element, where: str) -> pin.SE3:
    origin = element.find("origin")
    if origin is None:
        return pin.SE3.Identity()
    return pose(_floats(origin.get("xyz", "0 0 0"), 3, where),
                _floats(origin.get("rpy", "0 0 0"), 3, where))


def _shape(geometry, where: str) -> Shape:
    for kind, attributes in (("box", ("size",)), ("cylinder", ("radius", "length")),
                             ("sphere", ("radius",))):
        element = geometry.find(kind)
        if element is not None:
            if kind == "box":
                return Shape("box", _floats(element.get("size"), 3, where))
            return Shape(kind, tuple(float(element.get(a)) for a in attributes))
    raise UrdfError(f"{where}: only box, cylinder and sphere collision geometry is supported")


def read_urdf(path: Path) -> RobotTree:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        raise UrdfError(f"{path}: cannot read the URDF: {error}") from error
    links: dict[str, LinkSpec] = {}
    for element in root.findall("link"):
        name = element.get("name")
        where = f"{path}: link {name}"
        link = LinkSpec(name)
        inertial = element.find("inertial")
        if inertial is not None:
            com = _origin(inertial, where)
            mass = float(inertial.find("mass").get("value"))
            i = inertial.find("inertia")
            get = lambda k: float(i.get(k, "0"))  # noqa: E731
            rotational = np.array([[get("ixx"), get("ixy"), get("ixz")],
                                   [get("ixy"), get("iyy"), get("iyz")],
                                   [get("ixz"), get("iyz"), get("izz")]])
            # Inertia about the COM in the inertial frame, turned into the link frame.
            rotational = com.rotation @ rotational @ com.rotation.T
            link.inertia = pin.Inertia(mass, com.translation, rotational)
        for collision in element.findall("collision"):
            link.collisions.append((_shape(collision.find("geometry"), where),
                                    _origin(collision, where)))
        links[name] = link
    joints = []
    for element in root.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        where = f"{path}: joint {name}"
        if kind not in ("revolute", "fixed"):
            raise UrdfError(f"{where}: joint type {kind!r} is not supported (revolute, fixed)")
        joint = JointSpec(name, kind, element.find("parent").get("link"),
                          element.find("child").get("link"), _origin(element, where),
                          np.array([1.0, 0.0, 0.0]))
        if kind == "revolute":
            axis = element.find("axis")
            joint.axis = np.array(_floats(axis.get("xyz") if axis is not None else "1 0 0", 3,
                                          where))
            joint.axis /= np.linalg.norm(joint.axis)
            limit = element.find("limit")
            if limit is None:
                raise UrdfError(f"{where}: a revolute joint needs <limit>")
            joint.lower, joint.upper = float(limit.get("lower")), float(limit.get("upper"))
            joint.effort, joint.velocity = float(limit.get("effort")), float(limit.get("velocity"))
        for end in (joint.parent, joint.child):
            if end not in links:
                raise UrdfError(f"{where}: link {end!r} is not defined")
        joints.append(joint)
    return RobotTree(root.get("name"), links, joints)
