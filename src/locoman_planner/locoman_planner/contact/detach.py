"""RECONFIGURE's DETACH (contact/reconfigure.py): park a module on a support and release it.

The module's free end effector walks onto the support (the locomotion search, that end
effector being the one that must end there; the robot may walk on it on the way), then the
mate that holds the module by its base unlatches, at rest. The robot goes on standing on an
end effector of the rest of it. Checked before any search, each with its own code: an
unknown module (UNKNOWN_MODULE); a module that is not on the robot (MODULE_ALREADY_THERE);
a module that others hang from, or a rest that the robot file does not allow as an assembly
(ASSEMBLY_NOT_ALLOWED); a robot standing on the module itself (UNSUPPORTED: the rest would
be left with no SI on the structure; walk onto another end effector first).

After the unlatch both parts hold still: the rest of the robot on its grounded SI, the
module on the SI it is parked with (its joints hold by brakes: ASSUMPTION, up to their
drives' torque limits). Their SI loads and joint torques are kept within (1 - margin) of
the limits (contact/module_loads.py); the unlatch rest reports the larger ratios. The plan
ends on that unlatch; its ``notes`` name the assembly after it and where the module is.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.modules import Mate, parked
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.module_loads import part_loads, si_pose
from locoman_planner.contact.plan import LOCOMOTION, RECONFIGURATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, add_releases, add_walk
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


def plan_detach(services: Services, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
    """The DETACH plan of a goal, or why there is none."""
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
    robot, scene = services.robot, services.scene
    loads = part_loads(robot, scene, [
        (robot.config.modular.assemblies[detach.after], end.grounded_end_effector,
         end.base_pose(scene)),
        (parked(detach.module), detach.parking, si_pose(robot, scene, end, detach.parking))],
        dict(zip(robot.joint_names, end.q)), services.paths.ceiling, "After the detach")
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
