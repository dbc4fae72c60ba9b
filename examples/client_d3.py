"""Plan, validate and execute the paper's D3 through LocomanClient, against nodes started
by scripts/launch.sh.   python examples/client_d3.py [NAMESPACE (/locoman)]"""
import sys
from pathlib import Path

import rclpy
import yaml

from locoman_planner.ros.client import LocomanClient, LocomanError

rclpy.init()
try:
    with LocomanClient(namespace=(sys.argv[1:] or ["/locoman"])[0], timeout=30) as client:
        goal = yaml.safe_load((Path(__file__).parents[1] / "config/tasks/D3.yaml").read_text())
        planned = client.plan_task(goal).result()
        if planned.error_code != 0:
            sys.exit(f"no plan: {planned.error_code}: {planned.error_message}")
        plan = planned.plan
        print(f"planned: {len(plan.steps)} steps, {len(plan.latch_commands)} latch commands, "
              f"cost {plan.cost:.3f}")
        verdict = client.validate_plan(plan).result(timeout=300)
        print(f"validated: {'valid' if verdict.valid else 'not valid'}, torque "
              f"{verdict.max_torque_ratio:.2f} and SI load {verdict.max_wrench_ratio:.2f} "
              "of their limits")
        if not verdict.valid:
            sys.exit(1)
        executing = client.execute_plan(plan, time_scale=10.0)
        done = executing.result(timeout=60)
        robot = client.world_state().robot
        print(f"executed: completed {done.completed}; the robot stands "
              f"{robot.grounded_end_effector} on {robot.base_support}")
        sys.exit(0 if done.completed else 1)
except LocomanError as error:  # no nodes, busy or gone: its code and sentence
    sys.exit(f"locoman: {error}")
finally:
    rclpy.try_shutdown()
