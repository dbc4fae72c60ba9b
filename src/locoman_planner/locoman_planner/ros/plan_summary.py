"""What `locoman plan` prints of a PlanTask result: the plan's segments, latch commands,
cost, margins and timings, or the failure's code, sentence and first violations."""

from __future__ import annotations

from locoman_msgs.action import PlanTask

from locoman_common.errors import ErrorCode, code_name
from locoman_common.ros.durations import seconds
from locoman_planner.contact.plan import KINDS, LOCOMOTION, MANIPULATION, RECONFIGURATION

# PlanStep's phases, as the summary names them.
PHASES = {LOCOMOTION: "walk", MANIPULATION: "manipulate", RECONFIGURATION: "reconfigure"}


def describe_result(result: PlanTask.Result, planning_seconds: float) -> str:
    """A plan's summary: steps, latch commands, cost, torque ratio, timings (s);
    ``planning_seconds`` is the client's round trip."""
    tried = [f"  validation: {a}" for a in result.validation_attempts]
    if result.error_code != ErrorCode.SUCCESS:
        violations = [f"    {v.time:7.2f} s {v.subject}: {v.message}"
                      for v in result.violations[:10]]
        return "\n".join([f"{code_name(result.error_code)}: {result.error_message}", *tried,
                          *violations])
    plan = result.plan
    walking = {s.contact_index for s in plan.steps if s.phase == LOCOMOTION}
    kinds = {code: name for name, code in KINDS.items()}
    lines = [f"SUCCESS: {plan.robot} in {plan.scene}",
             f"  walking steps: {len(walking)}; segments: {len(plan.steps)}; "
             f"latch commands: {len(plan.latch_commands)}"]
    for step in plan.steps:
        if step.kind in (KINDS["latch"], KINDS["unlatch"]):
            continue  # its latch command is listed below
        lines.append(f"    {seconds(step.start_time):7.2f}-{seconds(step.end_time):7.2f} s "
                     f"{PHASES.get(step.phase, '?'):10} {kinds[step.kind]:8} "
                     f"{'+'.join(step.moving_end_effectors) or step.moving_end_effector:8} "
                     f"{step.from_interface or '-':16} -> "
                     f"{step.to_interface or '-':16} torque {step.max_torque_ratio:.3f}")
    for command in plan.latch_commands:
        lines.append(f"    {seconds(command.time_from_start):7.2f} s "
                     f"{'latch  ' if command.latch else 'unlatch'} {command.interface_a} "
                     f"<-> {command.interface_b} (r = {command.rotation_index})")
    points = plan.trajectory.points
    motion = seconds(points[-1].time_from_start) if points else 0.0
    lines += [f"  cost {plan.cost:.3f}; max torque ratio {plan.max_torque_ratio:.3f}; "
              f"max SI load ratio {plan.max_wrench_ratio:.3f}",
              f"  margin {plan.margin:g} asked; kept: velocity {plan.velocity_margin:.3f}, "
              f"acceleration {plan.acceleration_margin:.3f}, torque {plan.torque_margin:.3f}, "
              f"SI load {plan.wrench_margin:.3f}",
              f"  trajectory: {len(points)} points, {motion:.2f} s "
              f"of motion; planned in {result.planning_time:.2f} s (round trip "
              f"{planning_seconds:.2f} s); graph nodes {result.graph_nodes}, candidates "
              f"{result.candidates}, alternatives {len(result.alternatives)}"]
    if result.validation_attempts:
        lines += tried + [f"  validated in {result.validation_time:.2f} s"]
    if result.robustness_measured:
        lines.append(f"  robustness: valid with the robot up to {100 * result.robustness:.1f} % "
                     f"heavier than its model; {result.robustness_binding}")
    return "\n".join(lines)
