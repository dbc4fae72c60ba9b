"""Every latched end effector accounted for: which of the robot's SIs tie it to the
structure besides the grounded one, and, before a motion, whether each stays latched or
is unlatched (and retreated) first.

A motion may only move a joint that does not move a latched SI relative to the grounded
one: otherwise the robot moves a closed chain, which no plan may contain. The path-planning
layer plans in every joint of the robot (the unused arm is free, as the paper's section 5.2
says), so today an SI that shares no joint with the motion is the only one that can stay;
the decision is made per SI from the joints, so a path planner that freezes joints keeps
more SIs latched without a change here.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.robot import EndEffector
from locoman_common.state import ContactState
from locoman_planner.model.robot import Robot
from locoman_planner.motion.path_planner import PathPlanner, PlannedPath


@dataclass(frozen=True)
class RobotLatch:
    """An end effector latched to a support (other than the grounded one)."""
    end_effector: str
    support: str
    rotation_index: int


@dataclass
class Release:
    """An SI unlatched before a motion, and the Cartesian retreat that frees it; ``latch``
    None for a free mount of a modular robot that only retreats (it is latched to nothing,
    but touches the base of the module a detach just let go)."""
    latch: RobotLatch | None
    retreat: PlannedPath


def mount_planner(paths: PathPlanner, mount: str) -> PathPlanner:
    """A path planner whose robot also has the free mount SI ``mount`` of its modular
    robot as an end effector, one that cannot ground it, so that a motion can move it."""
    robot = paths.robot
    interface = robot.config.modular.interfaces[mount]
    variant = Robot(replace(robot.config, end_effectors={
        **robot.config.end_effectors,
        mount: EndEffector(mount, interface.link, mount, interface.si_type, False)}))
    return PathPlanner(replace(paths.scene, robot=variant), paths.options)


def _retreat_failure(code: ErrorCode) -> ErrorCode:
    """A retreat that cannot be planned is no bad goal: there is no path."""
    return ErrorCode.NO_PATH if code == ErrorCode.INVALID_GOAL else code


def _free_mounts(robot) -> list[str]:
    """The SIs on links of a modular robot's modules that are no end effector's and on no
    mate of its assembly (the torso's mount an arm has left)."""
    modular = robot.config.modular
    if modular is None:
        return []
    assembly = modular.assemblies[robot.assembly]
    mated = {name for m in assembly.mates for name in (m.a, m.b)}
    return [i.id for i in modular.interfaces.values()
            if i.module in assembly.modules and i.link is not None and not i.end_effector
            and i.id not in mated]


def moving_joints(robot, grounded: str, end_effector: str) -> np.ndarray:
    """Physical indices of the joints that move ``end_effector``'s SI relative to the SI
    of ``grounded`` (the joints on the tree path between them)."""
    rooted = robot.rooted(grounded)
    link = robot.end_effectors[end_effector].interface_link
    return np.sort(rooted.physical_of_model[rooted.chain_q_indices(link)])


def latched_end_effectors(paths: PathPlanner, state: ContactState,
                          exclude: tuple[str, ...] = ()) -> list[RobotLatch]:
    """The end effectors, besides the grounded one, the holders of the grasps and those in
    ``exclude``, that are latched-ready on a support at ``state.q`` (taken as latched: a
    walk leaves its trailing end effector latched so; on a parked module's SI, not: a
    latch there would be a mate), in the robot's order."""
    found = []
    for ee in paths.robot.end_effectors:
        if ee == state.grounded_end_effector or ee in exclude:
            continue
        if state.grasp_of(ee) is not None:
            continue
        interface, _, r = paths.leaving(state, ee, state.q)
        if interface in paths.scene.supports and \
                interface not in paths.scene.parked_interfaces():
            found.append(RobotLatch(ee, interface, r))
    return found


def stays_latched(robot, grounded: str, latch: RobotLatch, movable: np.ndarray) -> bool:
    """Whether ``latch`` can stay latched through a motion that may move the joints
    ``movable`` (physical indices): only if none of them moves its SI."""
    return not np.intersect1d(moving_joints(robot, grounded, latch.end_effector),
                              movable).size


def release_latches(paths: PathPlanner, state: ContactState, moving: str
                    ) -> Outcome[tuple[ContactState, list[Release]]]:
    """Before a motion of ``moving`` from ``state``: every other latched end effector that
    the motion would drag is unlatched and retreated along its support's axis (all
    unlatched first, so that no retreat moves a closed chain). ``moving``'s own SI is left
    to the motion (it retreats first). The state after the retreats, and what was done."""
    robot = paths.robot
    movable = np.arange(robot.nq)  # the path planner plans in every joint
    latched = latched_end_effectors(paths, state, exclude=(moving,))
    released = [latch for latch in latched
                if not stays_latched(robot, state.grounded_end_effector, latch, movable)]
    releases = []
    current = state
    # A free mount at a parked module's SI (a detach just let it go there) backs off first,
    # the robot otherwise latched as it is: it is latched to nothing, nothing unlatches.
    parked = paths.scene.parked_interfaces()
    for mount in _free_mounts(robot) if parked else []:
        planner = mount_planner(paths, mount)
        if planner.leaving(current, mount, current.q)[0] not in parked:
            continue
        retreat = planner.retreat(current, mount)
        if not retreat.ok:
            return Outcome.failure(_retreat_failure(retreat.code),
                                   f"{mount} touches a parked module's base and must back off "
                                   f"before {moving} moves, but it cannot: {retreat.message}")
        releases.append(Release(None, retreat.value))
        current = copy.copy(current)
        current.q = retreat.value.trajectory.q[-1].copy()
    for latch in released:
        retreat = paths.retreat(current, latch.end_effector)
        if not retreat.ok:
            return Outcome.failure(_retreat_failure(retreat.code),
                                   f"{latch.end_effector} is latched on {latch.support} and must "
                                   f"be unlatched before {moving} moves, but it cannot retreat: "
                                   f"{retreat.message}")
        releases.append(Release(latch, retreat.value))
        current = copy.copy(current)
        current.q = retreat.value.trajectory.q[-1].copy()
    return Outcome.success((current, releases))
