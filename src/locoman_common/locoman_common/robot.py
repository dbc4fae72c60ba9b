"""A robot's files read into plain data: its configuration (end effectors and their SIs,
SI load limits, acceleration limits, home) and its URDF's joints and links
(``RobotDescription``). The planner's ``model.robot.Robot`` adds the kinematic models
rooted at each end effector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_common.config import ConfigError, load_yaml, read_text, unique_ids
from locoman_common.modules import Assembly, ModularRobot, assembled_tree, read_modules
from locoman_common.urdf import RobotTree, read_urdf, urdf_of_tree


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
    modular: ModularRobot | None = None  # its modules, if the file describes them
    assembly: str | None = None  # which of modular's assemblies this robot is
    # Every end effector of every module, on the robot or not (end_effectors: the free ones
    # of this assembly).
    all_end_effectors: dict[str, EndEffector] | None = None
    urdf_tree: RobotTree | None = None  # the URDF as read for the modules (read once)

    @property
    def urdf_assembly(self) -> bool:
        """Whether the robot is its URDF as it is (not modular, or the URDF's assembly)."""
        return self.modular is None or self.assembly == self.modular.urdf_assembly


def load_robot_config(path: Path, assembly: str | None = None) -> RobotConfig:
    """A robot file; for a modular robot, as ``assembly`` (default: the URDF's)."""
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
    modular = tree = None
    if top.has("modules") or top.has("assemblies"):
        tree = read_urdf(urdf)
        modular = read_modules(top, tree, {ee.id: ee for ee in end_effectors})
    top.done()
    for ee in end_effectors:
        if ee.si_type not in si_limits:
            top.fail(f"end effector {ee.id!r} has SI type {ee.si_type!r}, which has no "
                     "entry in si_load_limits", "end_effectors")
    everything = {ee.id: ee for ee in end_effectors}
    config = RobotConfig(name, urdf, everything, per_joint, si_limits, {}, Path(path), modular,
                         None, everything, tree)
    if modular is None and assembly is not None:
        raise ConfigError(f"{path}: robot {name!r} describes no modules, so it has no "
                          f"assembly {assembly!r}")
    if modular is not None:
        chosen = assembly or modular.urdf_assembly
        if chosen not in modular.assemblies:
            raise ConfigError(f"{path}: robot {name!r} has no assembly {chosen!r} "
                              f"(it allows: {', '.join(modular.assemblies)})")
        config = as_assembly(config, modular.assemblies[chosen])
        if not any(ee.can_ground for ee in config.end_effectors.values()):
            raise ConfigError(f"{path}: assembly {config.assembly!r} has no free end effector "
                              "that can ground it")
    config.acceleration_limits["*"] = default_acceleration
    for joint, value in home.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            top.fail(f"home position of {joint!r} must be a finite number, not {value!r}", "home")
        config.home[joint] = float(value)
    return config



def as_assembly(config: RobotConfig, assembly: Assembly) -> RobotConfig:
    """``config`` as another assembly of its modules: one of the file's, or one made here
    (a parked module on its own); its end effectors are the assembly's free SIs that are
    end effectors or bases (``walks_on`` decides which walk)."""
    modular = config.modular
    if assembly.id not in modular.assemblies:
        modular = replace(modular, assemblies={**modular.assemblies, assembly.id: assembly})
    free = [ee for ee in config.all_end_effectors.values()
            if modular.interfaces[ee.id].module in assembly.modules and not assembly.mate_of(ee.id)]
    for module_id in assembly.modules:
        module = modular.modules[module_id]
        if module.base and not assembly.mate_of(module.base):
            free.append(EndEffector(module.base, module.root_link, module.base,
                                    modular.interfaces[module.base].si_type, True))
    walks_on = assembly.walks_on
    return replace(config, modular=modular, assembly=assembly.id, end_effectors={
        ee.id: ee if walks_on is None else replace(ee, groundable=ee.id in walks_on)
        for ee in free})


class RobotDescription:
    """A robot as its files describe it: the URDF tree, its configuration, its joints' names
    and limits (physical order; rad, rad/s, rad/s^2, N m) and its end effectors."""

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        urdf_tree = config.urdf_tree or read_urdf(config.urdf)
        self.full_tree = urdf_tree  # every module's links, as the URDF has them
        self.tree: RobotTree = urdf_tree if config.modular is None else assembled_tree(
            urdf_tree, config.modular, config.modular.assemblies[config.assembly])
        self.name = config.name
        every_joint = {j.name for j in urdf_tree.revolute_joints()}
        joints = self.tree.revolute_joints()
        self.joint_names: list[str] = [j.name for j in joints]
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.velocity_limit = np.array([j.velocity for j in joints])
        self.effort_limit = np.array([j.effort for j in joints])
        unknown = sorted(set(config.acceleration_limits) - every_joint - {"*"})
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
        unknown = sorted(set(config.home) - every_joint)
        if unknown:
            raise ConfigError(f"{config.file}: home: unknown joint {unknown[0]!r}")
        self.home = np.array([config.home.get(n, 0.0) for n in self.joint_names])

    @property
    def assembly(self) -> str | None:
        return self.config.assembly

    @cached_property
    def urdf_text(self) -> str:
        """The robot's URDF: the file's, or for another assembly its tree's."""
        if self.config.urdf_assembly:
            return read_text(self.config.urdf, "URDF")
        return urdf_of_tree(self.tree)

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
