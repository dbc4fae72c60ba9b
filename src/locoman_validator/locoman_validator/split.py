"""A module's latch changes (issue 26), which end a RECONFIGURE plan:

- a detach ends with the unlatch of the mate that holds a module by its base;
- an attach ends with the latch of a free SI of the robot to a free SI of a parked module
  (its base or a mount: a mate of another assembly the robot file allows); the module
  stays latched to its support, a second foot of the robot, until its next motion.

The plan's motion is simulated as any other, on the plant of the assembly it starts in;
these commands are checked here, on plants of the validator's own
(``assembly.assembled_urdf``) for what they leave:

- it is the plan's last command, and the robot rests from it to the end (LATCH_STATE,
  NOT_AT_REST);
- an attach's latch closes: the robot's SI is within the latch tolerances of the module
  SI's mating pose (LATCH_MISMATCH);
- each part left keeps an end effector latched to a support (GROUNDING_LOST for the robot,
  OBJECT_UNSUPPORTED for a parked module; a detach's parts are the two sides of its mate,
  the robot the side of more modules);
- each part, held at rest by its latched SI (with several, the first latched), loads that
  SI within its limits (WRENCH_LIMIT) and needs joint torques within the drives' limits
  (TORQUE_LIMIT; a parked module's joints hold by brakes: ASSUMPTION, up to the same
  limits). Both ratios count in the report's maxima. After an attach the robot rests on
  two SIs (a closed chain, statically indeterminate): its loads are computed held by its
  grounded SI alone, as its next motion, which unlatches the module's SI, holds it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from locoman_common.config import read_text
from locoman_common.modules import Assembly, Mate, assembly_problem, join_order
from locoman_common.scene import Scene
from locoman_common.spatial import mating_frame, se3_distance
from locoman_validator.assembly import assembled_urdf
from locoman_validator.checks import (
    GROUNDING_LOST,
    LATCH_MISMATCH,
    LATCH_STATE,
    NOT_AT_REST,
    OBJECT_UNSUPPORTED,
    PRECISION,
    TORQUE_LIMIT,
    WRENCH_LIMIT,
    Recorder,
)
from locoman_validator.plant import RobotPlant


def _pair(command) -> frozenset:
    return frozenset((command.interface_a, command.interface_b))


def split_commands(scene: Scene, commands: list) -> tuple[list, list]:
    """(the commands on modules: on a mate of any assembly of the robot file, or between a
    parked module's SI and its support; the others)."""
    modular = scene.robot.config.modular
    if modular is None:
        return [], list(commands)
    pairs = {frozenset((m.a, m.b)) for a in modular.assemblies.values() for m in a.mates}
    pairs |= {frozenset((p.latch.interface, p.latch.support)) for p in scene.parked.values()}
    on_modules = [c for c in commands if _pair(c) in pairs]
    return on_modules, [c for c in commands if c not in on_modules]


def check_split(scene: Scene, plan, commands: list, options, recorder: Recorder,
                report) -> None:
    """Check the module commands ``commands`` of ``plan`` (PlanInput, joints in the robot's
    order, its other commands in ``plan.latches``) as the module docstring says, adding
    violations to ``recorder`` and the parts' ratios to ``report``. ``options``: the
    validator's (rest and latch tolerances)."""
    config = scene.robot.config
    assembly = config.modular.assemblies[config.assembly]
    mates = {frozenset((m.a, m.b)): m for m in assembly.mates}
    commands = sorted(commands, key=lambda c: c.time)
    first = commands[0]
    subject = " then ".join(f"{c.interface_a}|{c.interface_b}" for c in commands)
    detach = len(commands) == 1 and not first.latch and _pair(first) in mates
    parked = next((p for p in scene.parked.values()
                   if len(commands) == 1 and first.latch
                   and _module_si(config.modular, p.module, first)), None)
    if first.time < max((c.time for c in plan.latches), default=0.0) or \
            (not detach and parked is None):
        recorder.add(LATCH_STATE, first.time, subject, 0.0, 0.0,
                     f"{subject}: a module latches or unlatches only as a RECONFIGURE plan "
                     "ends: a detach's unlatch of a mate, or an attach's latch onto a parked "
                     "module's free SI.")
        return
    after = np.asarray(plan.t) >= first.time - 1e-9
    v = np.gradient(plan.q, plan.t, axis=0) if plan.v is None else np.asarray(plan.v)
    speed = float(np.abs(v[after]).max()) if after.any() else 0.0
    if speed > options.rest_velocity_tolerance:
        recorder.add(NOT_AT_REST, first.time, subject, speed, options.rest_velocity_tolerance,
                     f"{subject}: a module latches or unlatches while a joint moves at "
                     f"{speed:.4f} rad/s.")
    positions = dict(zip(scene.robot.joint_names, np.asarray(plan.q)[-1].tolist()))
    latched = _latched_at(scene, plan)
    text = read_text(config.urdf, "URDF")
    if detach:
        parts = _parts(scene, assembly, mates[_pair(first)])
    else:
        mate = Mate(first.interface_a, first.interface_b, first.rotation_index)
        # The module joins the robot by its base, or the robot joins the module (a base of
        # the robot's on the module's mount): the module is the root of the tree then.
        joined = Assembly("joined", (*assembly.modules, parked.module), (*assembly.mates, mate))
        problem = assembly_problem(config.modular, joined)
        if problem:
            rooted = replace(joined, modules=(parked.module, *assembly.modules))
            if assembly_problem(config.modular, rooted) is None:
                joined, problem = rooted, None
        if problem:
            recorder.add(LATCH_STATE, first.time, subject, 0.0, 0.0,
                         f"{subject}: the robot with {parked.module} would be no assembly of "
                         f"its modules: {problem}.")
            return
        _check_closing(scene, plan, first, parked, assembled_urdf(text, config.modular, assembly),
                       options, recorder)
        positions.update(parked.positions)
        parts = [(joined, GROUNDING_LOST, "the robot")]
    for part, code, what in parts:
        anchors = [x for x in latched if config.modular.interfaces[x[0]].module in part.modules]
        if not anchors:
            recorder.add(code, float(plan.t[-1]), subject, 0.0, 0.0,
                         f"After {subject}, {what} ({' + '.join(part.modules)}) has no SI "
                         "latched to the structure.")
            continue
        _check_held(scene, plan, part, anchors[0], assembled_urdf(text, config.modular, part),
                    positions, recorder, report)


def _parts(scene: Scene, assembly: Assembly, mate: Mate) -> list:
    """The two assemblies ``assembly`` falls into without ``mate`` (the modules that joined
    through it, rooted where they joined; the others), each with the violation code of its
    losing all support: GROUNDING_LOST for the robot (the part of more modules; of as many,
    the one with the root), OBJECT_UNSUPPORTED for the module parked."""
    modular = scene.robot.config.modular
    order = join_order(modular, assembly)
    joiner = next(j for m, j, _ in order if m == mate)
    below = [modular.interfaces[joiner].module]
    for m, j, other in order:
        if m != mate and modular.interfaces[other].module in below:
            below.append(modular.interfaces[j].module)
    rest = [m for m in assembly.modules if m not in below]
    found = []
    for name, modules in (("detached", below), ("rest", rest)):
        inside = tuple(m for m in assembly.mates if m != mate and
                       modular.interfaces[m.a].module in modules)
        robot_side = len(modules) > len(rest if modules is below else below) or \
            (len(below) == len(rest) and modules is rest)
        found.append((Assembly(name, tuple(modules), inside),
                      GROUNDING_LOST if robot_side else OBJECT_UNSUPPORTED,
                      "the robot" if robot_side else " + ".join(modules)))
    return found


def _latched_at(scene: Scene, plan, time: float = float("inf")
                ) -> list[tuple[str, str, int]]:
    """(end effector, support, rotation index) of every end effector of the robot latched
    to a support once the plan's commands before ``time`` (s; all by default) are done,
    first latched first: the start's grounded one and its other feet, then the commands'."""
    ees, supports = scene.robot.end_effectors, scene.supports
    start = plan.start
    latched = [(start.grounded_end_effector, start.base_support, start.base_rotation_index),
               *plan.feet]
    for c in sorted(plan.latches, key=lambda c: c.time):
        if c.time >= time:
            break
        ee, support = (c.interface_a, c.interface_b) if c.interface_a in ees \
            else (c.interface_b, c.interface_a)
        if ee not in ees or support not in supports:
            continue
        latched = [x for x in latched if x[0] != ee]
        if c.latch:
            latched.append((ee, support, c.rotation_index))
    return latched


def _module_si(modular, module: str, command) -> str:
    """The SI of ``module`` that ``command`` latches ("" if none)."""
    return next((name for name in (command.interface_a, command.interface_b)
                 if name in modular.interfaces and modular.interfaces[name].module == module),
                "")


def _check_closing(scene: Scene, plan, command, parked, text: str, options,
                   recorder: Recorder) -> None:
    """An attach's latch: the robot's SI at the base's mating pose, within the tolerances;
    ``text``: the URDF of the robot's assembly."""
    config = scene.robot.config
    base = _module_si(config.modular, parked.module, command)
    mover = command.interface_b if command.interface_a == base else command.interface_a
    # The robot is held by an SI latched then: the start's grounded one, or another foot
    # when the mover, the one it stood on, unlatched first.
    held = _latched_at(scene, plan, command.time)
    if not held:
        return  # held by nothing: the simulation reports the grounding lost
    ground_ee, ground_support, ground_r = held[0]
    model = pin.buildModelFromXML(text)
    data = model.createData()
    k = int(np.searchsorted(plan.t, command.time - 1e-9))
    q = np.array([float(np.asarray(plan.q)[k][scene.robot.joint_index(n)])
                  for n in model.names[1:]])
    pin.framesForwardKinematics(model, data, q)
    ee_link = config.end_effectors[ground_ee].interface_link
    # An end effector's SI is its interface link; a mount is its own link.
    mover_link = config.all_end_effectors[mover].interface_link \
        if mover in config.all_end_effectors else mover
    in_ground = data.oMf[model.getFrameId(ee_link)].actInv(
        data.oMf[model.getFrameId(mover_link)])
    ground = mating_frame(scene.supports[ground_support].pose, ground_r)
    wanted = mating_frame(scene.supports[base].pose, command.rotation_index)
    distance, angle = se3_distance(ground * in_ground, wanted)
    if distance > options.latch_position_tolerance or angle > options.latch_angle_tolerance:
        recorder.add(LATCH_MISMATCH, command.time, f"{mover}|{base}", distance,
                     options.latch_position_tolerance,
                     f"{mover} latches {base} {distance * 1000:.1f} mm and {angle:.3f} rad off "
                     "its mating pose.")


def _check_held(scene: Scene, plan, part: Assembly, anchor, text: str,
                positions: dict[str, float], recorder: Recorder, report) -> None:
    """The SI load and joint torques of ``part`` held at rest by ``anchor``, its joints at
    ``positions`` (rad, by name)."""
    config = scene.robot.config
    modular = config.modular
    ee, support, rotation = anchor
    link = config.all_end_effectors[ee].interface_link if ee in config.all_end_effectors \
        else ee  # a free base is its own SI link
    names = list(pin.buildModelFromXML(text).names[1:])
    plant = RobotPlant(config.urdf, names, {ee: link}, scene.gravity, text=text)
    tree = plant.rooted(ee)
    model = pin.Model(tree.model)
    pose = mating_frame(scene.supports[support].pose, rotation)
    model.gravity = pin.Motion(pose.rotation.T @ scene.gravity, np.zeros(3))
    q = pin.neutral(model)
    order = [names[i] for i in tree.physical_of_model]
    q[7:] = [positions[n] for n in order]
    generalized = pin.rnea(model, model.createData(), q, np.zeros(model.nv), np.zeros(model.nv))
    time = float(plan.t[-1])
    what = " + ".join(part.modules)
    limits = config.si_limits[modular.interfaces[ee].si_type]
    ratios = limits.component_ratios(generalized[:6])
    report.max_wrench_ratio = max(report.max_wrench_ratio, max(ratios))
    for component, ratio in zip(limits.COMPONENTS, ratios):
        if ratio > 1.0 + PRECISION:
            recorder.add(WRENCH_LIMIT, time, f"{ee} ({component})", ratio, 1.0,
                         f"At rest after the reconfiguration, {what} loads {ee} to "
                         f"{ratio:.0%} of its {component} limit.")
    for name, tau, limit in zip(order, generalized[6:], model.effortLimit[6:]):
        report.max_torque_ratio = max(report.max_torque_ratio, abs(tau) / limit)
        if abs(tau) > limit * (1 + PRECISION):
            recorder.add(TORQUE_LIMIT, time, name, float(tau), float(limit),
                         f"At rest after the reconfiguration, {name} must hold "
                         f"{abs(tau):.1f} N m; its limit is {limit:.1f}.")
