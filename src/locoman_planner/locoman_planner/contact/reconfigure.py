"""RECONFIGURE (issue 26): a modular robot changes its assembly. DETACH parks a module on a
support and releases it: the module's free end effector walks onto the support (the
locomotion search, that end effector being the one that must end there; the robot may walk
on it on the way), then the mate that holds the module by its base unlatches, at rest. The
robot goes on standing on an end effector of the rest of it.

Checked before any search, each with its own code: an unknown module (UNKNOWN_MODULE); a
module that is not on the robot (MODULE_ALREADY_THERE); a module that others hang from, or
a rest that the robot file does not allow as an assembly (ASSEMBLY_NOT_ALLOWED); a robot
standing on the module itself (UNSUPPORTED: the rest would be left with no SI on the
structure; walk onto another end effector first).

After the unlatch both parts hold still: the rest of the robot on its grounded SI, the
module on the SI it is parked with (a module off the robot keeps its joints where it left
them: ASSUMPTION, its joints hold by brakes up to their drives' torque limits). Their SI
loads and joint torques are kept within (1 - margin) of the limits, computed on each part's
own tree (``as_assembly``); the unlatch rest reports the larger ratios. The plan ends on
that unlatch; its ``notes`` name the assembly after it and where the module is parked.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.modules import Assembly, Mate
from locoman_common.robot import as_assembly
from locoman_common.state import ContactState
from locoman_planner.contact.goal import DETACH, RECONFIGURE_TASK, TaskGoal, TaskResult
from locoman_planner.contact.plan import LOCOMOTION, RECONFIGURATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, TaskKind, add_releases, add_walk
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.robot import Robot


@dataclass(frozen=True)
class Detach:
    """A checked DETACH: the module, the mate that holds it, the assembly the rest is, and
    the module's end effector that parks it."""
    module: str
    mate: Mate
    after: str
    parking: str


def _fail(code: ErrorCode, message: str) -> Outcome:
    return Outcome.failure(code, message)


def check_detach(robot: Robot, scene, goal: TaskGoal) -> Outcome[Detach]:
    """The DETACH of ``goal`` checked against the robot's assembly (the module docstring's
    codes), before any search."""
    modular, module_id = robot.config.modular, goal.module_id
    if modular is None:
        return _fail(ErrorCode.UNKNOWN_MODULE, f"{robot.name}'s robot file describes no "
                     f"modules, so it has no module {module_id!r} to detach.")
    if module_id not in modular.modules:
        return _fail(ErrorCode.UNKNOWN_MODULE, f"{robot.name} has no module {module_id!r} "
                     f"(its modules: {', '.join(modular.modules)}).")
    assembly = modular.assemblies[robot.assembly]
    if module_id not in assembly.modules:
        return _fail(ErrorCode.MODULE_ALREADY_THERE, f"{module_id} is already off the robot: "
                     f"the assembly {robot.assembly} is {' + '.join(assembly.modules)}.")
    module = modular.modules[module_id]
    mate = assembly.mate_of(module.base) if module.base else None
    holding = [m for m in assembly.mates if m != mate and module_id in
               (modular.interfaces[m.a].module, modular.interfaces[m.b].module)]
    if mate is None or holding:
        others = sorted({modular.interfaces[e].module for m in holding for e in (m.a, m.b)}
                        - {module_id}) or [m for m in assembly.modules if m != module_id]
        return _fail(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"{', '.join(others)} hang from "
                     f"{module_id}: without it they would not be one robot.")
    rest = {m for m in assembly.modules if m != module_id}
    mates = {(frozenset((m.a, m.b)), m.rotation_index) for m in assembly.mates if m != mate}
    after = next((a for a in modular.assemblies.values() if set(a.modules) == rest and
                  {(frozenset((m.a, m.b)), m.rotation_index) for m in a.mates} == mates), None)
    if after is None:
        return _fail(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"Without {module_id} the robot would be "
                     f"{' + '.join(sorted(rest))}, which {robot.config.file.name} does not "
                     f"allow (its assemblies: {', '.join(modular.assemblies)}).")
    grounded = goal.start.grounded_end_effector
    if modular.interfaces[grounded].module == module_id:
        return _fail(ErrorCode.UNSUPPORTED, f"The robot stands on {grounded}, on {module_id}: "
                     f"detaching {module_id} would leave {' + '.join(sorted(rest))} with no "
                     "SI on the structure. Walk onto an end effector of the rest first.")
    parking = [ee for ee in robot.end_effectors
               if modular.interfaces[ee].module == module_id and ee != grounded]
    if not parking:
        return _fail(ErrorCode.INVALID_GOAL, f"{module_id} has no free end effector to be "
                     "parked by.")
    if goal.place_support not in scene.supports:
        return _fail(ErrorCode.UNKNOWN_SUPPORT, f"No support {goal.place_support!r} in the "
                     f"scene {scene.name}." if goal.place_support else
                     "A DETACH needs a place_support to park the module on.")
    occupant = goal.start.occupant(goal.place_support)
    if occupant and occupant not in parking:
        return _fail(ErrorCode.TARGET_OCCUPIED, f"The support {goal.place_support} is already "
                     f"latched to {occupant}.")
    return Outcome.success(Detach(module_id, mate, after.id, parking[0]))


def plan_reconfigure(services: Services, goal: TaskGoal, progress: Progress
                     ) -> Outcome[TaskResult]:
    """The RECONFIGURE plan of a checked goal, or why there is none."""
    if goal.reconfiguration != DETACH:
        return _fail(ErrorCode.INVALID_GOAL, f"reconfiguration must be DETACH ({DETACH}), "
                     f"not {goal.reconfiguration}.")
    checked = check_detach(services.robot, services.scene, goal)
    if not checked.ok:
        return checked
    detach = checked.value
    progress.stage = "locomotion search"
    freed = services.freed_for_walking(goal.start)
    if not freed.ok:
        return freed
    start, releases = freed.value
    walked = services.walk_from(goal, start, goal.place_support, goal.seed, progress,
                                goal.place_rotation_index, detach.parking)
    if not walked.ok:
        return walked
    # After the walk both feet are latched; the rest of the robot stands on the one that
    # did not move last (the module's end effector moved last, onto the support).
    steps = walked.value.steps
    end = replace(steps[-1].path.state if steps else start, q=walked.value.end.q.copy())
    loads = split_loads(services, end, detach)
    if not loads.ok:
        return loads
    builder = services.builder(goal.start)
    add_releases(builder, releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
    index = add_walk(builder, walked.value, 0)
    mate = detach.mate
    builder.latch(mate.a, mate.b, mate.rotation_index, False, RECONFIGURATION, index,
                  end.grounded_end_effector, rest_load=loads.value)
    plan = builder.build(end, walked.value.cost, {
        "steps": len(walked.value.steps), "assembly": detach.after,
        "parked_module": detach.module, "parked_by": detach.parking,
        "parked_on": goal.place_support})
    return Outcome.success(TaskResult(plan, [], walked.value.graph_nodes,
                                      progress.candidates_evaluated))


def parked(module: str) -> Assembly:
    """A module off the robot, on its own."""
    return Assembly(f"{module} (parked)", (module,), ())


def split_loads(services: Services, end: ContactState, detach: Detach
                ) -> Outcome[tuple[float, float]]:
    """The largest torque and SI load ratios of both parts at rest after the unlatch, or
    TORQUE_LIMIT / WRENCH_LIMIT when one is above 1 - margin."""
    robot, scene = services.robot, services.scene
    ceiling = services.paths.options.ceiling
    parts = [(robot.config.modular.assemblies[detach.after], end.grounded_end_effector,
              end.base_pose(scene)),
             (parked(detach.module), detach.parking,
              parking_pose(robot, scene, end, detach.parking))]
    torque = wrench = 0.0
    for assembly, ee, pose in parts:
        part = Robot(as_assembly(robot.config, assembly))
        rooted = part.rooted(ee)
        q = np.array([end.q[robot.joint_index(name)] for name in part.joint_names])
        dynamics = GroundedDynamics(rooted, replace(scene, robot=part), pose)
        ratio = dynamics.torque_ratio(dynamics.torques(rooted.to_model(q)))
        load = dynamics.si_wrench_ratio()
        what = f"{' + '.join(part.config.modular.assemblies[part.assembly].modules)} on {ee}"
        if ratio > ceiling:
            return _fail(ErrorCode.TORQUE_LIMIT, f"After the detach, {what} would need "
                         f"{ratio:.0%} of a joint's torque limit at rest (at most "
                         f"{ceiling:.0%} with the margin).")
        if load > ceiling:
            return _fail(ErrorCode.WRENCH_LIMIT, f"After the detach, {what} would load its SI "
                         f"to {load:.0%} of a limit at rest (at most {ceiling:.0%}).")
        torque, wrench = max(torque, ratio), max(wrench, load)
    return Outcome.success((torque, wrench))


def parking_pose(robot: Robot, scene, end: ContactState, parking: str) -> pin.SE3:
    """World pose of the parking end effector's SI at the plan's end."""
    rooted = robot.rooted(end.grounded_end_effector)
    data = rooted.model.createData()
    pin.framesForwardKinematics(rooted.model, data, rooted.to_model(end.q))
    return end.base_pose(scene) * data.oMf[rooted.frame_id(
        robot.end_effectors[parking].interface_link)]


KIND = TaskKind(RECONFIGURE_TASK, "RECONFIGURE", plan_reconfigure)
