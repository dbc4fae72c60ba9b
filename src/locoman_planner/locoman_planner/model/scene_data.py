"""The scene's parts: the structure (bodies and the supports fixed on them), the movable
objects and their SIs, the latches, gravity and the robot's start (``model.scene`` reads
them from a scene file).

Poses are in metres and radians; the world frame is the scene's; every SI frame has z out
of its mating face.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from locoman_planner.model.robot import Robot
from locoman_planner.model.spatial import mating_frame
from locoman_planner.model.urdf import Shape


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


@dataclass
class Scene:
    name: str
    file: Path
    robot: Robot
    gravity: np.ndarray  # world frame, m/s^2
    bodies: dict[str, Body]
    supports: dict[str, Support]
    objects: dict[str, SceneObject]
    object_latches: dict[str, Latch]  # object id -> its latch in the initial state
    initial: InitialState
    frame_id: str = "world"
    interface_owner: dict[str, str] = field(default_factory=dict)  # object SI id -> object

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

    def occupant(self, support_id: str) -> str:
        """What is latched to a support in the initial state: an object's SI, an end
        effector, or ""."""
        if self.initial.base_support == support_id:
            return self.initial.grounded_end_effector
        for latch in self.object_latches.values():
            if latch.support == support_id:
                return latch.interface
        return ""
