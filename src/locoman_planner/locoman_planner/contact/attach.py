"""RECONFIGURE's ATTACH (contact/reconfigure.py): take a parked module back.

The scene has the module parked (its ``parked_modules``): latched to a support by one of
its SIs, its joints locked, its shapes bodies of the scene, its base and mounts supports. A
free SI of the robot (a mount of the torso, a free end effector or base) moves onto one of
those in one motion from where the robot stands (the path-planning layer: transfer and
Cartesian approach; no walk), and latches, at rest. The module's SI stays latched to its
support: the robot stands on two SIs, as after a walk, and its next motion unlatches that
one and retreats it (contact/latches.py), so that it never leaves the structure without a
retreat. Which SI, and with which rotation index, is the mate that the robot file
allows: an assembly of the robot's modules and the module (the goal's ``assembly``, if it
names one) whose mates are the robot's and one more, from a free SI of the robot to the
module's base; with several such assemblies, each way is planned and the cheapest kept
(the motion's largest torque ratio).

Checked before any search, each with its own code: no such module, or not parked in the
scene (UNKNOWN_MODULE); the module already on the robot (MODULE_ALREADY_THERE); no
assembly allowing it (ASSEMBLY_NOT_ALLOWED); the robot standing on the SI that would move
and on no other foot (UNSUPPORTED; with another foot latched it stands on that one). A
moving SI latched elsewhere (a walk's trailing foot) unlatches first and retreats as the
motion starts; what the motion would drag is released before it.

While both latches hold the robot rests: a closed chain, whose loads are statically
indeterminate. What is kept within (1 - margin) of the limits is the robot with the module
held by its grounded SI alone, as it is once its next motion has unlatched the module's SI:
its SI load and joint torques at rest (contact/module_loads.py). The plan ends on the
latch; its ``notes`` name the assembly after it and the module's joint positions, now the
robot's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.modules import Mate
from locoman_common.scene import ParkedModule
from locoman_planner.contact.goal import TaskGoal, TaskResult
from locoman_planner.contact.latches import RobotLatch, latched_end_effectors, mount_planner
from locoman_planner.contact.module_loads import part_loads
from locoman_planner.contact.plan import RECONFIGURATION
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.services import Services, add_releases
from locoman_planner.model.robot import Robot
from locoman_planner.motion.path_request import PathRequest


@dataclass(frozen=True)
class Attach:
    """A checked ATTACH: the module, where it is parked, the mate that will hold it (``a``:
    the robot's SI that moves, ``b``: the module's SI it latches, a support of the scene),
    and the assembly after it."""
    module: str
    parked: ParkedModule
    mate: Mate
    after: str


def check_attach(robot: Robot, scene, goal: TaskGoal, feet: frozenset[str] = frozenset()
                 ) -> Outcome[list[Attach]]:
    """The ways to do the ATTACH of ``goal`` (one per assembly that allows it), checked
    against the robot's assembly and the scene; ``feet``: the groundable end effectors
    latched to supports besides the grounded one (the robot may stand on one instead)."""
    modular, module_id = robot.config.modular, goal.module_id
    if modular is None or module_id not in modular.modules:
        known = f" (its modules: {', '.join(modular.modules)})" if modular else \
            ": its robot file describes no modules"
        return Outcome.failure(ErrorCode.UNKNOWN_MODULE,
                               f"{robot.name} has no module {module_id!r}{known}.")
    assembly = modular.assemblies[robot.assembly]
    if module_id in assembly.modules:
        return Outcome.failure(ErrorCode.MODULE_ALREADY_THERE, f"{module_id} is already on "
                               f"the robot: the assembly {robot.assembly} is "
                               f"{' + '.join(assembly.modules)}.")
    parked = scene.parked.get(module_id)
    if parked is None:
        return Outcome.failure(ErrorCode.UNKNOWN_MODULE, f"{module_id} is not parked in the "
                               f"scene {scene.name} (its parked_modules: "
                               f"{', '.join(scene.parked) or 'none'}).")
    # The module's SIs the robot can latch: those that are supports of the scene (its base
    # and mounts, but the SI it hangs from).
    targets = {i.id for i in modular.interfaces.values()
               if i.module == module_id and i.id in scene.supports}
    ours = {(frozenset((m.a, m.b)), m.rotation_index) for m in assembly.mates}
    found = []
    for after in modular.assemblies.values():
        theirs = {(frozenset((m.a, m.b)), m.rotation_index): m for m in after.mates}
        extra = [m for key, m in theirs.items() if key not in ours]
        if set(after.modules) != set(assembly.modules) | {module_id} or \
                not ours <= set(theirs) or len(extra) != 1 or \
                len({extra[0].a, extra[0].b} & targets) != 1:
            continue
        target = extra[0].a if extra[0].a in targets else extra[0].b
        mover = extra[0].b if target == extra[0].a else extra[0].a
        found.append(Attach(module_id, parked, Mate(mover, target, extra[0].rotation_index),
                            after.id))
    if goal.assembly:
        found = [a for a in found if a.after == goal.assembly]
    if not found:
        wanted = f" as {goal.assembly}" if goal.assembly else ""
        return Outcome.failure(ErrorCode.ASSEMBLY_NOT_ALLOWED, f"{robot.config.file.name} allows "
                               f"no assembly{wanted} of {' + '.join(assembly.modules)} with "
                               f"{module_id} latched by a free SI of its own to a free SI of "
                               "the robot.")
    free = [a for a in found if a.mate.a != goal.start.grounded_end_effector
            or feet - {a.mate.a}]
    if not free:
        return Outcome.failure(ErrorCode.UNSUPPORTED, f"The robot stands on "
                               f"{found[0].mate.a}, which would latch {module_id}, and on no "
                               "other foot: step off it first.")
    return Outcome.success(free)


def plan_attach(services: Services, goal: TaskGoal, progress: Progress) -> Outcome[TaskResult]:
    """The ATTACH plan of a goal (the cheapest of its ways, by the torque ratio of the
    motion), or why there is none (the first way's failure)."""
    latched = {latch.end_effector: latch
               for latch in latched_end_effectors(services.paths, goal.start)}
    feet = frozenset(ee for ee in latched if services.robot.end_effectors[ee].groundable)
    checked = check_attach(services.robot, services.scene, goal, feet)
    if not checked.ok:
        return checked
    best, failures = None, []
    for attach in checked.value:
        progress.candidates_evaluated += 1
        outcome = _plan_one(services, goal, progress, attach, latched)
        if outcome.ok and (best is None or outcome.value.cost < best.cost):
            best = outcome.value
        elif not outcome.ok:
            failures.append(outcome)
        if progress.should_stop():
            break
    if best is None:
        if len(failures) > 1:  # each way's reason, the first way's code
            return Outcome.failure(failures[0].code, "No way to attach it: " + " ".join(
                f"By {a.mate.a}: {f.message}" for a, f in zip(checked.value, failures)))
        return failures[0] if failures else progress.stopped()
    return Outcome.success(TaskResult(best, [], 1, progress.candidates_evaluated))


def _plan_one(services: Services, goal: TaskGoal, progress: Progress, attach: Attach,
              latched: dict[str, RobotLatch]):
    """The plan of one way to attach (Outcome[TaskPlan])."""
    robot, scene, paths = services.robot, services.scene, services.paths
    mover = attach.mate.a
    start, releases = goal.start, []
    if mover == start.grounded_end_effector:
        # It stands on the mover and on another foot: it stands on that one instead.
        other = next(latched[ee] for ee in sorted(latched)
                     if ee != mover and robot.end_effectors[ee].groundable)
        latched = {**latched, mover: RobotLatch(mover, start.base_support,
                                                start.base_rotation_index)}
        start = replace(start, grounded_end_effector=other.end_effector,
                        base_support=other.support, base_rotation_index=other.rotation_index)
    if mover in robot.end_effectors:
        # What the motion would drag is released first; a latched mover unlatches and
        # retreats as the motion's start (a walk's trailing foot).
        freed = services.freed(start, mover)
        if not freed.ok:
            return freed
        start, releases = freed.value
    else:
        paths = mount_planner(paths, mover)  # it moves as an end effector that cannot ground
    progress.stage = "attach motion"
    planned = paths.plan(PathRequest(start, goal_interface=attach.mate.b,
                                     goal_rotation_index=attach.mate.rotation_index,
                                     moving_end_effector=mover,
                                     max_planning_time=progress.remaining(), seed=goal.seed),
                         progress.should_stop)
    if not planned.ok:
        return planned
    end = replace(start, q=planned.value.trajectory.q[-1].copy())
    positions = {**dict(zip(robot.joint_names, end.q)), **attach.parked.positions}
    loads = part_loads(robot, scene, [(robot.config.modular.assemblies[attach.after],
                                       end.grounded_end_effector, end.base_pose(scene))],
                       positions, services.paths.ceiling, "After the attach")
    if not loads.ok:
        return loads
    cost = planned.value.max_torque_ratio
    builder = services.builder(goal.start)
    grounded = end.grounded_end_effector
    if mover in latched:  # unlatched first: no retreat may move a closed chain
        foot = latched[mover]
        builder.latch(mover, foot.support, foot.rotation_index, False, RECONFIGURATION, 0,
                      grounded, mover)
    add_releases(builder, releases, RECONFIGURATION, 0, grounded)
    builder.motion(planned.value, RECONFIGURATION, 0, grounded, cost)
    builder.latch(mover, attach.mate.b, attach.mate.rotation_index, True, RECONFIGURATION, 0,
                  grounded, mover, rest_load=loads.value)
    return Outcome.success(builder.build(end, cost, {
        "assembly": attach.after, "attached_module": attach.module, "attached_by": mover,
        "module_positions": dict(attach.parked.positions)}))
