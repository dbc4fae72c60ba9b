"""Export a rooted model and its obstacles as a URDF, so that a peer planner plans for the
very same kinematics, geometry and obstacles as locoman (benchmarks only).

The URDF's root link is the grounded SI's frame. Each collision primitive gets a link of
its own (fixed to the body it moves with), named after locoman's geometry, so that collision
pairs can be given by name. Obstacles are shrunk by ``allowed_penetration`` on every side,
which matches locoman's allowed contact (a peer checks with no margin).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def _n(value) -> str:
    return repr(float(value))


def _xyz_rpy(placement: pin.SE3) -> str:
    xyz = " ".join(repr(float(v)) for v in placement.translation)
    rpy = " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(placement.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _geometry(shape, shrink: float = 0.0) -> str:
    if shape.kind == "box":
        size = " ".join(repr(max(float(d) - 2 * shrink, 1e-4)) for d in shape.dims)
        return f'<box size="{size}"/>'
    if shape.kind == "cylinder":
        return (f'<cylinder radius="{_n(max(shape.dims[0] - shrink, 1e-4))}" '
                f'length="{_n(max(shape.dims[1] - 2 * shrink, 1e-4))}"/>')
    return f'<sphere radius="{_n(max(shape.dims[0] - shrink, 1e-4))}"/>'


def geometry_link(name: str) -> str:
    return "g_" + name.replace("#", "_").replace("/", "_").replace(":", "_")


def rooted_urdf(context) -> str:
    """URDF text for a StateContext (robot rooted at its grounded SI, obstacles placed)."""
    rooted = context.rooted
    model = rooted.model
    collision = context.collision
    link_of_joint = ["root"] + [f"{model.names[j]}_link" for j in range(1, model.njoints)]
    out = ['<?xml version="1.0"?>', f'<robot name="{model.name.replace("@", "_at_")}">']
    for j, link in enumerate(link_of_joint):
        out.append(f'  <link name="{link}">')
        inertia = model.inertias[j] if j else rooted.root_inertia
        if inertia.mass > 0:
            i = inertia.inertia
            out += ["    <inertial>",
                    f'      <origin xyz="{" ".join(repr(float(v)) for v in inertia.lever)}" rpy="0 0 0"/>',
                    f'      <mass value="{_n(inertia.mass)}"/>',
                    f'      <inertia ixx="{_n(i[0, 0])}" ixy="{_n(i[0, 1])}" ixz="{_n(i[0, 2])}" '
                    f'iyy="{_n(i[1, 1])}" iyz="{_n(i[1, 2])}" izz="{_n(i[2, 2])}"/>',
                    "    </inertial>"]
        out.append("  </link>")
    for j in range(1, model.njoints):
        joint = model.joints[j]
        axis = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}.get(
            joint.shortname())
        if axis is None:
            axis = tuple(np.asarray(joint.extract().axis, dtype=float))
        q = joint.idx_q
        out += [f'  <joint name="{model.names[j]}" type="revolute">',
                f'    <parent link="{link_of_joint[model.parents[j]]}"/>',
                f'    <child link="{link_of_joint[j]}"/>',
                f"    {_xyz_rpy(model.jointPlacements[j])}",
                f'    <axis xyz="{" ".join(repr(float(a)) for a in axis)}"/>',
                f'    <limit lower="{_n(model.lowerPositionLimit[q])}" '
                f'upper="{_n(model.upperPositionLimit[q])}" effort="{_n(model.effortLimit[q])}" '
                f'velocity="{_n(model.velocityLimit[q])}"/>',
                "  </joint>"]
    shrink = collision.owner.allowed_penetration
    for k, name in enumerate(collision.names):
        placed = collision.geometry.geometryObjects[k]
        shape = _shape_of(collision, k)
        parent = link_of_joint[placed.parentJoint]
        amount = shrink if collision.kinds[k] in ("body", "object") else 0.0
        link = geometry_link(name)
        out += [f'  <link name="{link}"><collision><origin xyz="0 0 0" rpy="0 0 0"/>'
                f"<geometry>{_geometry(shape, amount)}</geometry></collision></link>",
                f'  <joint name="{link}_mount" type="fixed"><parent link="{parent}"/>'
                f'<child link="{link}"/>{_xyz_rpy(placed.placement)}</joint>']
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _shape_of(collision, k):
    owner = collision.owner
    kind = collision.kinds[k]
    name = collision.names[k]
    if kind == "robot":
        return owner.robot_geometry[k][1].shape
    if kind == "body":
        return owner.scene.bodies[name.split(":", 1)[1]].shape
    return owner.scene.objects[name.split(":", 1)[1]].shape


def collision_pairs(context) -> list[tuple[str, str]]:
    collision = context.collision
    return [(geometry_link(collision.names[i]), geometry_link(collision.names[j]))
            for i, j in collision.pairs]
