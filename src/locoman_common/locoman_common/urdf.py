"""A minimal URDF reader: the link tree, inertias, joint limits and collision primitives.

The planner re-roots the tree at any end effector, so it needs the URDF as a graph, not as
the single-rooted model a URDF parser builds.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_common.config import ConfigError, read_text
from locoman_common.spatial import pose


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


class UrdfError(ConfigError):
    """A URDF the planner cannot use; the message names the file, the element and the problem."""


def _floats(text: str | None, count: int, where: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in (text or "").split())
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UrdfError(f"{where}: expected {count} finite numbers, got {text!r}")
    return values


def _number(element, attribute: str, where: str, default: str | None = None) -> float:
    """A finite number from ``element``'s ``attribute`` (required unless ``default``)."""
    text = element.get(attribute, default)
    if text is None:
        raise UrdfError(f"{where}: <{element.tag}> needs the attribute {attribute}")
    return _floats(text, 1, f"{where}: <{element.tag} {attribute}>")[0]


def _child(element, tag: str, where: str):
    child = element.find(tag)
    if child is None:
        raise UrdfError(f"{where}: <{element.tag}> needs a <{tag}>")
    return child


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
                dims = _floats(element.get("size"), 3, f"{where}: <box size>")
            else:
                dims = tuple(_number(element, a, where) for a in attributes)
            if min(dims) <= 0:
                raise UrdfError(f"{where}: <{kind}> dimensions must be > 0, not {list(dims)}")
            return Shape(kind, dims)
    raise UrdfError(f"{where}: only box, cylinder and sphere collision geometry is supported")


def read_urdf(path: Path) -> RobotTree:
    """The URDF at ``path`` as a tree; UrdfError (a ConfigError) for a file that cannot be
    read (``read_text``'s checks), is not XML, or lacks what the planner needs."""
    path = Path(path)
    try:
        root = ET.fromstring(read_text(path, "URDF"))
    except ET.ParseError as error:
        raise UrdfError(f"{path}: not valid XML: {error}") from error
    if root.tag != "robot":
        raise UrdfError(f"{path}: the top element must be <robot>, not <{root.tag}>")
    links: dict[str, LinkSpec] = {}
    for element in root.findall("link"):
        name = element.get("name")
        where = f"{path}: link {name}"
        if not name or name in links:
            raise UrdfError(f"{where}: every link needs a name of its own")
        link = LinkSpec(name)
        inertial = element.find("inertial")
        if inertial is not None:
            com = _origin(inertial, where)
            mass = _number(_child(inertial, "mass", where), "value", where)
            if mass < 0:
                raise UrdfError(f"{where}: the mass must be >= 0, not {mass:g}")
            i = _child(inertial, "inertia", where)
            get = lambda k: _number(i, k, where, "0")  # noqa: E731
            rotational = np.array([[get("ixx"), get("ixy"), get("ixz")],
                                   [get("ixy"), get("iyy"), get("iyz")],
                                   [get("ixz"), get("iyz"), get("izz")]])
            # Inertia about the COM in the inertial frame, turned into the link frame.
            rotational = com.rotation @ rotational @ com.rotation.T
            link.inertia = pin.Inertia(mass, com.translation, rotational)
        for collision in element.findall("collision"):
            link.collisions.append((_shape(_child(collision, "geometry", where), where),
                                    _origin(collision, where)))
        links[name] = link
    joints = []
    for element in root.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        where = f"{path}: joint {name}"
        if not name or any(j.name == name for j in joints):
            raise UrdfError(f"{where}: every joint needs a name of its own")
        if kind not in ("revolute", "fixed"):
            raise UrdfError(f"{where}: joint type {kind!r} is not supported (revolute, fixed)")
        ends = []
        for tag in ("parent", "child"):
            end = _child(element, tag, where).get("link")
            if end not in links:
                raise UrdfError(f"{where}: {tag} link {end!r} is not defined")
            ends.append(end)
        joint = JointSpec(name, kind, ends[0], ends[1], _origin(element, where),
                          np.array([1.0, 0.0, 0.0]))
        if kind == "revolute":
            axis = element.find("axis")
            joint.axis = np.array(_floats(axis.get("xyz") if axis is not None else "1 0 0", 3,
                                          where))
            if np.linalg.norm(joint.axis) < 1e-9:
                raise UrdfError(f"{where}: the axis must not be zero")
            joint.axis /= np.linalg.norm(joint.axis)
            limit = element.find("limit")
            if limit is None:
                raise UrdfError(f"{where}: a revolute joint needs <limit>")
            joint.lower, joint.upper = _number(limit, "lower", where), _number(limit, "upper", where)
            joint.effort = _number(limit, "effort", where)
            joint.velocity = _number(limit, "velocity", where)
            if joint.lower > joint.upper or joint.effort <= 0 or joint.velocity <= 0:
                raise UrdfError(f"{where}: <limit> needs lower <= upper, effort > 0 and "
                                "velocity > 0")
        joints.append(joint)
    return RobotTree(root.get("name"), links, joints)


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _origin_xml(placement: pin.SE3) -> str:
    return (f'<origin xyz="{_numbers(placement.translation)}" '
            f'rpy="{_numbers(pin.rpy.matrixToRpy(placement.rotation))}"/>')


def _geometry_xml(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_numbers(shape.dims)}"/>'
    if shape.kind == "cylinder":
        return f'<cylinder radius="{float(shape.dims[0])!r}" length="{float(shape.dims[1])!r}"/>'
    return f'<sphere radius="{float(shape.dims[0])!r}"/>'


def urdf_of_tree(tree: RobotTree) -> str:
    """URDF text of ``tree`` (what ``read_urdf`` reads back): inertials about the link frame's
    axes at the centre of mass, collision primitives (each also its visual)."""
    out = ['<?xml version="1.0"?>', f'<robot name="{tree.name}">']
    for link in tree.links.values():
        out.append(f'  <link name="{link.name}">')
        if link.inertia is not None:
            i = [[float(v) for v in row] for row in link.inertia.inertia]
            out += ["    <inertial>", f'      <origin xyz="{_numbers(link.inertia.lever)}"/>',
                    f'      <mass value="{float(link.inertia.mass)!r}"/>',
                    f'      <inertia ixx="{i[0][0]!r}" ixy="{i[0][1]!r}" ixz="{i[0][2]!r}" '
                    f'iyy="{i[1][1]!r}" iyz="{i[1][2]!r}" izz="{i[2][2]!r}"/>', "    </inertial>"]
        for shape, placement in link.collisions:
            for tag in ("visual", "collision"):
                out += [f"    <{tag}>", f"      {_origin_xml(placement)}",
                        f"      <geometry>{_geometry_xml(shape)}</geometry>", f"    </{tag}>"]
        out.append("  </link>")
    for joint in tree.joints:
        out += [f'  <joint name="{joint.name}" type="{joint.kind}">',
                f'    <parent link="{joint.parent}"/>', f'    <child link="{joint.child}"/>',
                f"    {_origin_xml(joint.origin)}"]
        if joint.kind == "revolute":
            out += [f'    <axis xyz="{_numbers(joint.axis)}"/>',
                    f'    <limit lower="{float(joint.lower)!r}" upper="{float(joint.upper)!r}" '
                    f'effort="{float(joint.effort)!r}" velocity="{float(joint.velocity)!r}"/>']
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def link_poses(tree: RobotTree, root: str, positions: dict[str, float]) -> dict[str, pin.SE3]:
    """Every link's frame in the frame of link ``root``, the revolute joints at
    ``positions`` (rad, by name; 0 where none is given), walking the tree both ways."""
    neighbours: dict[str, list[tuple[JointSpec, bool]]] = {name: [] for name in tree.links}
    for joint in tree.joints:
        neighbours[joint.parent].append((joint, True))
        neighbours[joint.child].append((joint, False))
    poses = {root: pin.SE3.Identity()}
    stack = [root]
    while stack:
        link = stack.pop()
        for joint, forward in neighbours[link]:
            other = joint.child if forward else joint.parent
            if other in poses:
                continue
            motion = joint.origin
            if joint.kind == "revolute":
                turn = pin.exp3(joint.axis * positions.get(joint.name, 0.0))
                motion = joint.origin * pin.SE3(turn, np.zeros(3))
            poses[other] = poses[link] * (motion if forward else motion.inverse())
            stack.append(other)
    return poses
