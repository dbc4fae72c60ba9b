"""Plan the paper's D1 through running nodes (scripts/launch.sh): config/tasks/D1.yaml as a
PlanTask goal by rclpy's ActionClient.  python examples/plan_nodes.py [NAMESPACE (/locoman)]"""
import sys
from pathlib import Path

import rclpy
import yaml
from locoman_msgs.action import PlanTask
from locoman_msgs.msg import ContactState
from rclpy.action import ActionClient


def wait(node, send, seconds):  # a request sent just after discovery can be lost: resend
    futures = []
    while not any(f.done() for f in futures):
        futures.append(send())
        rclpy.spin_until_future_complete(node, futures[-1], timeout_sec=seconds)
    return [f.result() for f in futures if f.done()]


rclpy.init()
try:
    node = rclpy.create_node("plan_d1_example")
    client = ActionClient(node, PlanTask, (sys.argv[1:] or ["/locoman"])[0] + "/plan_task")
    if not client.wait_for_server(timeout_sec=30):
        sys.exit("no PlanTask server within 30 s: start the nodes with scripts/launch.sh")
    task = yaml.safe_load((Path(__file__).parents[1] / "config/tasks/D1.yaml").read_text())
    goal = PlanTask.Goal(**{k: v for k, v in task.items() if k != "start"},
                         start=ContactState(**task["start"]))
    accepted = [h for h in wait(node, lambda: client.send_goal_async(goal), 5) if h.accepted]
    if not accepted:
        sys.exit("the goal was rejected: the planner plans one goal at a time")
    result = wait(node, accepted[0].get_result_async, 60)[0].result
    if result.error_code != PlanTask.Result.SUCCESS:
        sys.exit(f"no plan: error code {result.error_code}: {result.error_message}")
    print(f"plan found: {result.plan.robot} in {result.plan.scene}, {len(result.plan.steps)} "
          f"segments, {len(result.plan.latch_commands)} latch commands, cost "
          f"{result.plan.cost:.3f}, planned in {result.planning_time:.2f} s")
finally:
    rclpy.try_shutdown()
