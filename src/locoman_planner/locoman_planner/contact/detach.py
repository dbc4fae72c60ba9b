"""RECONFIGURE's DETACH (contact/reconfigure.py): park a module on a support and release it.

First the robot grounds so that both parts will be held. If it does not stand on the module,
the module's free end effector walks onto the support and parks it there. If it stands on
the module, the module stays where it stands, and an end effector of the rest walks onto
the support. Either is the locomotion search, with that end effector as the one that must
end there (the robot may walk on others on the way). Then the mate that holds the module
unlatches, at rest. Checked before any search, each with its own code: an unknown module
(UNKNOWN_MODULE); a module that is not on the robot (MODULE_ALREADY_THERE); a module with
more than one mate (others hang from it), or a rest that the robot file does not allow as
an assembly (ASSEMBLY_NOT_ALLOWED); a robot standing on the module whose rest has no free
end effector that can ground it (UNSUPPORTED: the rest would be left with no SI on the
structure).

After the unlatch both parts hold still, each on its SI: the rest of the robot, and the
module with its joints held by brakes (ASSUMPTION: up to their drives' torque limits).
Their SI loads and joint torques are kept within (1 - margin) of the limits
(contact/module_loads.py); the unlatch rest reports the larger ratios. The plan ends on
that unlatch; its ``notes`` name the assembly after it and where the module is. The rest,
where the plan leaves it, must be free of collisions with the module parked there (the next
goal's start): else TARGET_IN_COLLISION, park it on another support. A goal's ``assembly``
names the rest's assembly it wants (ASSEMBLY_NOT_ALLOWED when it is another).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.modules import Mate, parked
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.module_loads import part_loads
from locoman_planner.contact.plan import LOCOMOTION, RECONFIGURATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, add_releases, add_walk
from locoman_planner.model.reassembly import reassembled
from locoman_planner.model.robot import Robot
from locoman_planner.motion.path_planner import PathPlanner


@dataclass(frozen=True)
class Detach:
    """A checked DETACH: the module, the mate that holds it, the assembly the rest is, and
    the end effector that walks onto the support: the module's (it parks there), or, when
    the robot stands on the module, the rest's (it grounds there first)."""
    module: str
    mate: Mate
    after: str
    walker: str
    parks: bool  # the walker is the module's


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
    held = [m for m in assembly.mates
            if module_id in (modular.interfaces[m.a].module, modular.interfaces[m.b].module)]
    if len(held) != 1:
        others = sorted({modular.interfaces[e].module for m in held for e in (m.a, m.b)}
                        - {module_id})
        return _fail(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"{', '.join(others)} hang from "
                     f"{module_id}: without it they would not be one robot.")
    mate = held[0]
    rest = {m for m in assembly.modules if m != module_id}
    mates = {(frozenset((m.a, m.b)), m.rotation_index) for m in assembly.mates if m != mate}
    after = next((a for a in modular.assemblies.values() if set(a.modules) == rest and
                  {(frozenset((m.a, m.b)), m.rotation_index) for m in a.mates} == mates), None)
    if after is None:
        return _fail(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"Without {module_id} the robot would be "
                     f"{' + '.join(sorted(rest))}, which {robot.config.file.name} does not "
                     f"allow (its assemblies: {', '.join(modular.assemblies)}).")
    if goal.assembly and goal.assembly != after.id:
        return _fail(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"Without {module_id} the robot is "
                     f"{after.id}, not {goal.assembly}.")
    grounded = goal.start.grounded_end_effector
    on_module = modular.interfaces[grounded].module == module_id
    walkers = [ee.id for ee in robot.end_effectors.values() if ee.id != grounded
               and (modular.interfaces[ee.id].module == module_id) != on_module
               and (ee.groundable or not on_module)]
    if not walkers:
        if on_module:
            return _fail(ErrorCode.UNSUPPORTED, f"The robot stands on {grounded}, on "
                         f"{module_id}, and {' + '.join(sorted(rest))} has no free end "
                         f"effector to stand on: detaching {module_id} would leave it with no "
                         "SI on the structure.")
        return _fail(ErrorCode.INVALID_GOAL, f"{module_id} has no free end effector to be "
                     "parked by.")
    if goal.place_support not in scene.supports:
        return _fail(ErrorCode.UNKNOWN_SUPPORT, f"No support {goal.place_support!r} in the "
                     f"scene {scene.name}." if goal.place_support else
                     f"A DETACH needs a place_support (where {module_id} is parked, or, with "
                     f"the robot standing on it, where the rest stands).")
    occupant = goal.start.occupant(goal.place_support)
    if occupant and occupant not in walkers:
        return _fail(ErrorCode.TARGET_OCCUPIED, f"The support {goal.place_support} is already "
                     f"latched to {occupant}.")
    return Outcome.success(Detach(module_id, mate, after.id, walkers[0], not on_module))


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
                                goal.place_rotation_index, detach.walker)
    if not walked.ok:
        return walked
    # After the walk both feet are latched: the walker on the support, the other foot where
    # it stood for the last step. One holds the module, the other the rest.
    steps = walked.value.steps
    last = walked.value.end
    other = replace(steps[-1].path.state if steps else start, q=last.q.copy())
    module_side, rest_side = (last, other) if detach.parks else (other, last)
    robot, scene = services.robot, services.scene
    modules_of = robot.config.modular.interfaces
    if modules_of[module_side.grounded_end_effector].module != detach.module or \
            modules_of[rest_side.grounded_end_effector].module == detach.module:
        return _fail(ErrorCode.NO_CONTACT_SEQUENCE, f"The walk to {goal.place_support} ends "
                     f"with no foot on {detach.module} and one on the rest.")
    loads = part_loads(robot, scene, [
        (robot.config.modular.assemblies[detach.after], rest_side.grounded_end_effector,
         rest_side.base_pose(scene)),
        (parked(detach.module), module_side.grounded_end_effector,
         module_side.base_pose(scene))],
        dict(zip(robot.joint_names, last.q)), services.paths.ceiling, "After the detach")
    if not loads.ok:
        return loads
    end = rest_side
    clear = _clear_of_module(services, end, module_side, detach)
    if not clear.ok:
        return clear
    builder = services.builder(goal.start)
    add_releases(builder, releases, LOCOMOTION, 0, goal.start.grounded_end_effector)
    index = add_walk(builder, walked.value, 0)
    mate = detach.mate
    builder.latch(mate.a, mate.b, mate.rotation_index, False, RECONFIGURATION, index,
                  end.grounded_end_effector, rest_load=loads.value)
    plan = builder.build(end, walked.value.cost, {
        "steps": len(walked.value.steps), "assembly": detach.after,
        "parked_module": detach.module, "parked_by": module_side.grounded_end_effector,
        "parked_on": module_side.base_support})
    return Outcome.success(TaskResult(plan, [], walked.value.graph_nodes,
                                      progress.candidates_evaluated))


def _clear_of_module(services: Services, end, module_side, detach: Detach) -> Outcome[None]:
    """Whether the rest, where the detach leaves it, is a start the planner can plan from:
    free of collisions with the module parked there (model.reassembly's arrangement)."""
    scene, modular = services.scene, services.robot.config.modular
    mates = {frozenset((m.a, m.b)): m.rotation_index
             for m in modular.assemblies[services.robot.assembly].mates if m != detach.mate}
    foot = (module_side.grounded_end_effector, module_side.base_support,
            module_side.base_rotation_index)
    arranged, rest, _ = reassembled(scene, end, (*end.latched_pairs(), foot), mates)
    checked = PathPlanner(arranged, services.paths.options).check_state(rest, "end")
    if checked.ok:
        return Outcome.success(None)
    return _fail(ErrorCode.TARGET_IN_COLLISION, f"Parked on {module_side.base_support}, "
                 f"{detach.module} would leave the rest of the robot where it cannot move: "
                 f"{checked.message} Park it on another support.")
