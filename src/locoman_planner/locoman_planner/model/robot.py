"""The robot: its description, and Pinocchio models rooted at any of its end effectors.

A relocatable robot's fixed base is whichever end effector is latched to the structure. The
URDF is read once; for each end effector that can be grounded, ``Robot.rooted`` builds a
Pinocchio model whose universe is that end effector's SI frame (z out of the mating face).
Joints on the path from the URDF root are reversed: the joint sits at the old child's
frame, its axis is flipped, and the old parent's inertia and geometry move to the other
side of it. Flipping the axis keeps the joint variable equal to the physical one, so
moving between roots is a permutation of the joint vector, nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_planner.model.config import ConfigError, load_yaml, unique_ids
from locoman_planner.model.urdf import JointSpec, RobotTree, Shape, read_urdf


@dataclass(frozen=True)
class SiLimits:
    """Load limits of a standard interconnect, in its own frame (N, N m)."""
    axial: float
    shear: float
    bending: float
    torsion: float

    COMPONENTS = ("axial", "shear", "bending", "torsion")

    def component_ratios(self, wrench: np.ndarray) -> tuple[float, float, float, float]:
        """Each load component over its limit, in ``COMPONENTS`` order; ``wrench`` (force
        then moment, N and N m) in the SI frame, z along its axis."""
        fx, fy, fz, mx, my, mz = np.asarray(wrench, dtype=float).tolist()
        return (abs(fz) / self.axial, math.hypot(fx, fy) / self.shear,
                math.hypot(mx, my) / self.bending, abs(mz) / self.torsion)

    def ratio(self, wrench: pin.Force) -> float:
        """Largest load component over its limit; wrench in the SI frame, z along its axis."""
        return max(self.component_ratios(wrench.vector))

    def ratios(self, wrenches: np.ndarray) -> np.ndarray:
        """``ratio`` of each row of ``wrenches`` (N, 6: force then moment, SI frame)."""
        w = np.asarray(wrenches, dtype=float).reshape(-1, 6)
        return np.max([np.abs(w[:, 2]) / self.axial, np.hypot(w[:, 0], w[:, 1]) / self.shear,
                       np.hypot(w[:, 3], w[:, 4]) / self.bending, np.abs(w[:, 5]) / self.torsion],
                      axis=0)


@dataclass(frozen=True)
class EndEffector:
    id: str  # also the id of its SI
    link: str  # URDF link of the end effector body
    interface_link: str  # URDF link of its SI frame
    si_type: str
    groundable: bool  # can stand on a support in every mode (a walking foot)
    # Can ground the robot only in the modes where another end effector carries an object
    # (PICK_RELOCATE_PLACE's walk, DUAL_ARM_MANIPULATION): the MAR's torso. Such an end
    # effector never grounds the paper's tasks.
    carrying_base: bool = False

    @property
    def can_ground(self) -> bool:
        return self.groundable or self.carrying_base


@dataclass
class RobotConfig:
    name: str
    urdf: Path
    end_effectors: dict[str, EndEffector]
    acceleration_limits: dict[str, float]  # rad/s^2, by joint name
    si_limits: dict[str, SiLimits]  # by SI type
    home: dict[str, float]  # rad, by joint name
    file: Path


def load_robot_config(path: Path) -> RobotConfig:
    top = load_yaml(path, "robot file")
    name = top.string("name")
    urdf = top.path("urdf")
    end_effectors = []
    for section in top.sections("end_effectors"):
        end_effectors.append(EndEffector(
            section.string("id"), section.string("link"), section.string("interface_link"),
            section.string("si_type"), section.boolean("groundable", True),
            section.boolean("carrying_base", False)))
        section.done()
    unique_ids(end_effectors, "end effector", top, "end_effectors")
    accelerations = top.section("acceleration_limits")
    default_acceleration = accelerations.number("default", low=0.0, strict_low=True)
    per_joint = {k: accelerations.number(k, low=0.0, strict_low=True)
                 for k in accelerations.data if k != "default"}
    accelerations.done()
    si_limits = {}
    limits = top.section("si_load_limits")
    for si_type in list(limits.data):
        entry = limits.section(si_type)
        si_limits[si_type] = SiLimits(*(entry.number(k, low=0.0, strict_low=True)
                                        for k in ("axial", "shear", "bending", "torsion")))
        entry.done()
    limits.done()
    home = top.mapping("home", required=False)
    top.done()
    for ee in end_effectors:
        if ee.si_type not in si_limits:
            top.fail(f"end effector {ee.id!r} has SI type {ee.si_type!r}, which has no "
                     "entry in si_load_limits", "end_effectors")
    config = RobotConfig(name, urdf, {ee.id: ee for ee in end_effectors}, per_joint, si_limits,
                         {}, Path(path))
    config.acceleration_limits["*"] = default_acceleration
    for joint, value in home.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            top.fail(f"home position of {joint!r} must be a finite number, not {value!r}", "home")
        config.home[joint] = float(value)
    return config


@dataclass(frozen=True)
class LinkGeometry:
    link: str
    shape: Shape
    placement: pin.SE3  # in the frame of the model joint the link rides on
    joint_id: int
    frame_id: int


@dataclass
class RootedModel:
    """A Pinocchio model whose universe is one end effector's SI frame.

    ``model`` is a description shared by every user: never mutate it; per call scratch
    is ``model.createData()``. Joint vectors come in two orders: physical (``Robot.joint_names``)
    and model; ``to_model`` and ``to_physical`` convert.
    """
    root: EndEffector
    model: pin.Model
    physical_of_model: np.ndarray  # model q index -> physical index
    model_of_physical: np.ndarray
    link_frames: dict[str, int]  # URDF link name -> frame id (SI links included)
    link_joint: dict[str, int]  # URDF link name -> model joint it rides on
    geometry: list[LinkGeometry]
    root_inertia: pin.Inertia  # everything that rides on the universe, in the SI frame

    def to_model(self, q_physical: np.ndarray) -> np.ndarray:
        return np.asarray(q_physical, dtype=float)[self.physical_of_model]

    def to_physical(self, q_model: np.ndarray) -> np.ndarray:
        return np.asarray(q_model, dtype=float)[self.model_of_physical]

    def frame_id(self, link: str) -> int:
        return self.link_frames[link]

    def chain_joints(self, link: str) -> list[int]:
        """Model joint ids from the root to ``link`` (the joints that move it)."""
        joint = self.link_joint[link]
        return [j for j in self.model.supports[joint].tolist() if j != 0]

    def chain_q_indices(self, link: str) -> np.ndarray:
        return np.array([self.model.joints[j].idx_q for j in self.chain_joints(link)], dtype=int)


class Robot:
    """A robot description: the URDF tree, its configuration, and its rooted models."""

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        self.tree: RobotTree = read_urdf(config.urdf)
        self.name = config.name
        joints = self.tree.revolute_joints()
        self.joint_names: list[str] = [j.name for j in joints]
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.velocity_limit = np.array([j.velocity for j in joints])
        self.effort_limit = np.array([j.effort for j in joints])
        unknown = sorted(set(config.acceleration_limits) - set(self.joint_names) - {"*"})
        if unknown:
            raise ConfigError(f"{config.file}: acceleration_limits: unknown joint {unknown[0]!r}")
        default = config.acceleration_limits["*"]
        self.acceleration_limit = np.array([config.acceleration_limits.get(n, default)
                                            for n in self.joint_names])
        for ee in config.end_effectors.values():
            for link in (ee.link, ee.interface_link):
                if link not in self.tree.links:
                    raise ConfigError(f"{config.file}: end effector {ee.id!r}: link {link!r} "
                                      f"is not in {config.urdf.name}")
        unknown = sorted(set(config.home) - set(self.joint_names))
        if unknown:
            raise ConfigError(f"{config.file}: home: unknown joint {unknown[0]!r}")
        self.home = np.array([config.home.get(n, 0.0) for n in self.joint_names])
        self._rooted: dict[str, RootedModel] = {}

    @property
    def end_effectors(self) -> dict[str, EndEffector]:
        return self.config.end_effectors

    @property
    def nq(self) -> int:
        return len(self.joint_names)

    @cached_property
    def total_mass(self) -> float:
        return sum(link.inertia.mass for link in self.tree.links.values() if link.inertia)

    def si_limits(self, ee_id: str) -> SiLimits:
        return self.config.si_limits[self.end_effectors[ee_id].si_type]

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)

    def physical_vector(self, positions: dict[str, float]) -> np.ndarray:
        """A physical joint vector from named positions; joints not named keep home."""
        q = self.home.copy()
        for name, value in positions.items():
            q[self.joint_index(name)] = value
        return q

    def rooted(self, ee_id: str) -> RootedModel:
        if ee_id not in self._rooted:
            self._rooted[ee_id] = _build_rooted(self, self.end_effectors[ee_id])
        return self._rooted[ee_id]


def _joint_model(axis: np.ndarray):
    for i, make in enumerate((pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)):
        if np.allclose(axis, np.eye(3)[i]):
            return make()
    return pin.JointModelRevoluteUnaligned(axis)


def _build_rooted(robot: Robot, root: EndEffector) -> RootedModel:
    tree = robot.tree
    neighbours: dict[str, list[tuple[JointSpec, bool]]] = {name: [] for name in tree.links}
    for joint in tree.joints:
        neighbours[joint.parent].append((joint, True))  # traversed parent -> child
        neighbours[joint.child].append((joint, False))
    model = pin.Model()
    model.name = f"{robot.name}@{root.id}"
    body_placement: dict[str, pin.SE3] = {}
    link_joint: dict[str, int] = {}
    link_frames: dict[str, int] = {}
    physical_of_model: list[int] = []
    root_inertia = pin.Inertia.Zero()
    # Depth first, each joint added when its child link is reached, so that every subtree
    # is a contiguous range of joints (Pinocchio's algorithms rely on it).
    stack: list[tuple[str, str | None, JointSpec | None, bool]] = [
        (root.interface_link, None, None, True)]
    visited = {root.interface_link}
    while stack:
        link, parent, joint, forward = stack.pop()
        if parent is None:
            jid, placement = 0, pin.SE3.Identity()
        else:
            jid, placement = link_joint[parent], body_placement[parent]
            # forward: link = parent * origin * R(axis, q)
            # reverse: link = parent * R(-axis, q) * origin^-1
            if joint.kind == "fixed":
                placement = placement * (joint.origin if forward else joint.origin.inverse())
            else:
                joint_placement = placement * joint.origin if forward else placement
                axis = joint.axis if forward else -joint.axis
                jid = model.addJoint(jid, _joint_model(axis), joint_placement, joint.name,
                                     np.array([joint.effort]), np.array([joint.velocity]),
                                     np.array([joint.lower]), np.array([joint.upper]))
                model.addJointFrame(jid)
                physical_of_model.append(robot.joint_index(joint.name))
                placement = pin.SE3.Identity() if forward else joint.origin.inverse()
        link_joint[link], body_placement[link] = jid, placement
        parent_frame = model.getFrameId(model.names[jid], pin.FrameType.JOINT) if jid else 0
        link_frames[link] = model.addFrame(
            pin.Frame(link, jid, parent_frame, placement, pin.FrameType.BODY))
        inertia = tree.links[link].inertia
        if inertia is not None:
            if jid == 0:
                root_inertia += placement.act(inertia)
            model.appendBodyToJoint(jid, inertia, placement)
        for next_joint, next_forward in reversed(neighbours[link]):
            other = next_joint.child if next_forward else next_joint.parent
            if other not in visited:
                visited.add(other)
                stack.append((other, link, next_joint, next_forward))
    if len(physical_of_model) != robot.nq or len(visited) != len(tree.links):
        raise ConfigError(f"{robot.config.urdf}: the links do not form one tree")
    physical_of_model_array = np.array(physical_of_model, dtype=int)
    geometry = []
    for name, link in tree.links.items():
        for shape, shape_pose in link.collisions:
            geometry.append(LinkGeometry(name, shape, body_placement[name] * shape_pose,
                                         link_joint[name], link_frames[name]))
    return RootedModel(root, model, physical_of_model_array,
                       np.argsort(physical_of_model_array), link_frames, link_joint, geometry,
                       root_inertia)


def load_robot(path: Path) -> Robot:
    return Robot(load_robot_config(Path(path)))
