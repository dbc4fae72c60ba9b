"""Plans made by the planner, as the validator reads them (cross-package tests only: the
validator itself never imports the planner's search or motion)."""

from locoman_validator.simulate import LatchCommand, PlanInput


def as_input(scene, plan) -> PlanInput:
    t = plan.trajectory
    return PlanInput(list(scene.robot.joint_names), t.t.copy(), t.q.copy(), t.v.copy(),
                     t.a.copy(), [LatchCommand(e.time, e.interface_a, e.interface_b,
                                               e.rotation_index, e.latch) for e in plan.latches],
                     plan.start, plan.robot, plan.scene)
