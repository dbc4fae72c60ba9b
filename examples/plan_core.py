"""Plan the paper's task D1 with locoman's core, in this process (no ROS, no nodes):
load the scene, build the goal from config/tasks/D1.yaml, plan, print the result.

    source scripts/env.sh && python examples/plan_core.py
"""
import sys
from pathlib import Path

import yaml

from locoman_common.state import build_contact_state
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]
scene = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
fields = yaml.safe_load((ROOT / "config" / "tasks" / "D1.yaml").read_text())
start = fields.pop("start")  # D1 names the grounded end effector, its support and rotation
state = build_contact_state(scene, start["grounded_end_effector"], start["base_support"],
                            start["base_rotation_index"], [], [])  # [], []: the scene's joints
if not state.ok:
    sys.exit(f"{state.code.name}: {state.message}")
goal = TaskGoal(start=state.value, **fields)
planner = TaskPlanner(scene, TaskOptions())
outcome = planner.plan(goal, Progress(goal.max_planning_time or
                                      planner.options.max_planning_time))
if not outcome.ok:
    sys.exit(f"no plan: {outcome.code.name}: {outcome.message}")
plan = outcome.value.plan
print(f"plan found: {plan.robot} in {plan.scene}, {len(plan.steps)} segments, "
      f"{plan.walking_steps()} walking steps, {len(plan.latches)} latch commands, "
      f"{plan.trajectory.duration:.1f} s of motion")
print(f"cost {plan.cost:.3f}, max torque ratio {plan.max_torque_ratio:.3f}, "
      f"max SI load ratio {plan.max_wrench_ratio:.3f}, "
      f"{len(outcome.value.alternatives)} alternatives")
