"""A module's latch change (issue 26): a plan that detaches a module ends with the unlatch of
the mate that holds the module by its base (RECONFIGURE's DETACH). The plan's motion is
simulated as any other, on the plant of the assembly it starts in; the mate's unlatch is
checked here, on plants of the validator's own (``assembly.assembled_urdf``) for the two
parts it leaves:

- it is an unlatch, the plan's last command and its only one on a module, and the robot
  rests from it to the end (LATCH_STATE, NOT_AT_REST);
- the rest of the robot still has an end effector latched to a support (GROUNDING_LOST),
  and so has the module (OBJECT_UNSUPPORTED);
- each part, held at rest by its latched SI (with several, the first: the one the plan's
  commands latched first), loads that SI within its limits (WRENCH_LIMIT) and needs joint
  torques within the drives' limits (TORQUE_LIMIT; a parked module's joints hold by brakes:
  ASSUMPTION, up to the same limits). Both ratios count in the report's maxima.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from locoman_common.config import read_text
from locoman_common.modules import Assembly, Mate, ModularRobot, join_order
from locoman_common.robot import RobotConfig
from locoman_common.scene import Scene
from locoman_common.spatial import mating_frame
from locoman_validator.assembly import assembled_urdf
from locoman_validator.checks import (
    GROUNDING_LOST,
    LATCH_STATE,
    NOT_AT_REST,
    OBJECT_UNSUPPORTED,
    PRECISION,
    TORQUE_LIMIT,
    WRENCH_LIMIT,
    Recorder,
)
from locoman_validator.plant import RobotPlant


def module_mates(config: RobotConfig) -> dict[frozenset, Mate]:
    """The mates of the robot's assembly, by their two SIs (none for a robot of one URDF)."""
    if config.modular is None:
        return {}
    return {frozenset((m.a, m.b)): m for m in config.modular.assemblies[config.assembly].mates}


def split_commands(config: RobotConfig, commands: list) -> tuple[list, list]:
    """(the commands on a mate of the assembly, the others)."""
    mates = module_mates(config)
    on_mates = [c for c in commands if frozenset((c.interface_a, c.interface_b)) in mates]
    return on_mates, [c for c in commands if c not in on_mates]


def check_split(scene: Scene, plan, commands: list, rest_tolerance: float, recorder: Recorder,
                report) -> None:
    """Check the mate commands ``commands`` of ``plan`` (PlanInput, joints in the robot's
    order) as the module docstring says, adding violations to ``recorder`` and the parts'
    ratios to ``report``. ``rest_tolerance`` (rad/s): the fastest joint at rest."""
    mates = module_mates(scene.robot.config)
    last = max((c.time for c in plan.latches), default=0.0)
    for command in commands:
        pair = f"{command.interface_a}|{command.interface_b}"
        if command.latch or command.time < last or len(commands) > 1:
            recorder.add(LATCH_STATE, command.time, pair, 0.0, 0.0,
                         f"{pair}: a module's SI changes only by the unlatch that ends a "
                         "detach (the plan's last command, the only one on a module).")
            continue
        after = np.asarray(plan.t) >= command.time - 1e-9
        v = np.gradient(plan.q, plan.t, axis=0) if plan.v is None else np.asarray(plan.v)
        speed = float(np.abs(v[after]).max()) if after.any() else 0.0
        if speed > rest_tolerance:
            recorder.add(NOT_AT_REST, command.time, pair, speed, rest_tolerance,
                         f"{pair} unlatches while a joint moves at {speed:.4f} rad/s.")
        mate = mates[frozenset((command.interface_a, command.interface_b))]
        _check_parts(scene, plan, mate, recorder, report)


def _latched_at_end(scene: Scene, plan) -> list[tuple[str, str, int]]:
    """(end effector, support, rotation index) of every end effector latched to a support
    after the plan's commands, first latched first."""
    ees, supports = scene.robot.end_effectors, scene.supports
    start = plan.start
    latched = [(start.grounded_end_effector, start.base_support, start.base_rotation_index)]
    for c in sorted(plan.latches, key=lambda c: c.time):
        ee, support = (c.interface_a, c.interface_b) if c.interface_a in ees \
            else (c.interface_b, c.interface_a)
        if ee not in ees or support not in supports:
            continue
        latched = [x for x in latched if x[0] != ee]
        if c.latch:
            latched.append((ee, support, c.rotation_index))
    return latched


def _check_parts(scene: Scene, plan, mate: Mate, recorder: Recorder, report) -> None:
    config = scene.robot.config
    modular = config.modular
    assembly = modular.assemblies[config.assembly]
    joiner = next(j for m, j, _ in join_order(modular, assembly) if m == mate)
    module = modular.interfaces[joiner].module
    rest = Assembly("rest", tuple(m for m in assembly.modules if m != module),
                    tuple(m for m in assembly.mates if m != mate))
    latched = _latched_at_end(scene, plan)
    time = float(plan.t[-1])
    text = read_text(config.urdf, "URDF")
    for part, code, what in ((rest, GROUNDING_LOST, "the rest of the robot"),
                             (Assembly("parked", (module,), ()), OBJECT_UNSUPPORTED, module)):
        anchors = [x for x in latched if modular.interfaces[x[0]].module in part.modules]
        if not anchors:
            recorder.add(code, time, f"{mate.a}|{mate.b}", 0.0, 0.0,
                         f"After {mate.a} unlatches from {mate.b}, {what} "
                         f"({' + '.join(part.modules)}) has no SI latched to the structure.")
            continue
        _check_held(scene, plan, modular, part, anchors[0], assembled_urdf(text, modular, part),
                    recorder, report)


def _check_held(scene: Scene, plan, modular: ModularRobot, part: Assembly, anchor,
                text: str, recorder: Recorder, report) -> None:
    """The SI load and joint torques of ``part`` held at rest by ``anchor`` at the plan's
    last positions."""
    config = scene.robot.config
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
    final = {n: float(plan.q[-1][scene.robot.joint_index(n)]) for n in names}
    order = [names[i] for i in tree.physical_of_model]
    q[7:] = [final[n] for n in order]
    generalized = pin.rnea(model, model.createData(), q, np.zeros(model.nv), np.zeros(model.nv))
    time = float(plan.t[-1])
    limits = config.si_limits[modular.interfaces[ee].si_type]
    ratios = limits.component_ratios(generalized[:6])
    report.max_wrench_ratio = max(report.max_wrench_ratio, max(ratios))
    for component, ratio in zip(limits.COMPONENTS, ratios):
        if ratio > 1.0 + PRECISION:
            recorder.add(WRENCH_LIMIT, time, f"{ee} ({component})", ratio, 1.0,
                         f"Parked after the detach, {' + '.join(part.modules)} loads {ee} to "
                         f"{ratio:.0%} of its {component} limit.")
    effort = model.effortLimit[6:]
    for name, tau, limit in zip(order, generalized[6:], effort):
        report.max_torque_ratio = max(report.max_torque_ratio, abs(tau) / limit)
        if abs(tau) > limit * (1 + PRECISION):
            recorder.add(TORQUE_LIMIT, time, name, float(tau), float(limit),
                         f"After the detach, {name} must hold {abs(tau):.1f} N m at rest; its "
                         f"limit is {limit:.1f}.")
