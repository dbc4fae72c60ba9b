"""The loads at rest of a modular robot's parts (contact/detach.py, contact/attach.py): a
part (an assembly of some of its modules) standing on one SI, its joints at given
positions, on its own tree (``as_assembly``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.modules import Assembly
from locoman_common.robot import as_assembly
from locoman_common.scene import Scene
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import Robot


def part_loads(robot: Robot, scene: Scene, parts: list[tuple[Assembly, str, pin.SE3]],
               positions: dict[str, float], ceiling: float, when: str
               ) -> Outcome[tuple[float, float]]:
    """The largest joint torque and SI load ratios of ``parts`` (each: its assembly, the end
    effector it stands on, that SI's world pose) at rest at ``positions`` (rad, by joint), or
    TORQUE_LIMIT / WRENCH_LIMIT, naming the part, when one is above ``ceiling``; ``when``
    says when ("After the detach")."""
    torque = wrench = 0.0
    for assembly, ee, pose in parts:
        part = Robot(as_assembly(robot.config, assembly))
        rooted = part.rooted(ee)
        q = np.array([positions[name] for name in part.joint_names])
        dynamics = GroundedDynamics(rooted, replace(scene, robot=part), pose)
        ratio = dynamics.torque_ratio(dynamics.torques(rooted.to_model(q)))
        load = dynamics.si_wrench_ratio()
        what = f"{' + '.join(assembly.modules)} on {ee}"
        if ratio > ceiling:
            return Outcome.failure(ErrorCode.TORQUE_LIMIT, f"{when}, {what} would need "
                                   f"{ratio:.0%} of a joint's torque limit at rest (at most "
                                   f"{ceiling:.0%} with the margin).")
        if load > ceiling:
            return Outcome.failure(ErrorCode.WRENCH_LIMIT, f"{when}, {what} would load its SI "
                                   f"to {load:.0%} of a limit at rest (at most {ceiling:.0%}).")
        torque, wrench = max(torque, ratio), max(wrench, load)
    return Outcome.success((torque, wrench))

