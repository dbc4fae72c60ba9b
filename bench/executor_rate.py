#!/usr/bin/env python3
"""The executor's publishing rate: /joint_states (and /tf) as a subscriber receives them.

Starts an executor of its own (a ROS domain and a namespace of its own, stopped at the end),
plans the WM's walk from its start to servicer/s3 with the core, executes it ``--runs``
times (the world set back to the scene's start between runs, with set_world_state) and
receives /joint_states and /tf over DDS. Prints, per run and over all runs, beside the
configured rate: messages per second of stamp time and of receive time, and the jitter of
the intervals between messages (median, p99, max) of stamp time and of receive time, each
as a ratio to the configured period. The rate is the executor's ``rate`` parameter
(``--rate``, default that of config/executor.yaml).

Usage:  source scripts/env.sh && python bench/executor_rate.py [--runs 3] [--rate 100]
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXECUTOR = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "executor"
NS = "/bench_rate"


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="executions of the walk (default 3)")
    parser.add_argument("--rate", type=float, default=None,
                        help="the executor's rate, Hz (default: config/executor.yaml's)")
    parser.add_argument("--domain", type=int, default=None,
                        help="ROS_DOMAIN_ID to use (default: a random one in 150..229)")
    return parser.parse_args()


def _intervals(times: np.ndarray, period: float) -> str:
    d = np.diff(np.sort(times))
    return (f"median {np.median(d) / period:5.3f}  p99 {np.percentile(d, 99) / period:5.3f}  "
            f"max {d.max() / period:6.3f}")


def _row(label: str, stamps: np.ndarray, received: np.ndarray, rate: float) -> str:
    period = 1.0 / rate
    span_stamp, span_received = stamps.max() - stamps.min(), received.max() - received.min()
    return (f"{label:12} {len(stamps):6d}  stamp {(len(stamps) - 1) / span_stamp:7.2f} Hz "
            f"({(len(stamps) - 1) / span_stamp / rate:5.3f})  receive "
            f"{(len(received) - 1) / span_received:7.2f} Hz "
            f"({(len(received) - 1) / span_received / rate:5.3f})\n"
            f"{'':12} intervals / period: stamp {_intervals(stamps, period)};  receive "
            f"{_intervals(received, period)}")


def main() -> int:
    args = _arguments()
    domain = args.domain if args.domain is not None else random.randint(150, 229)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    import rclpy
    import yaml
    from builtin_interfaces.msg import Time
    from locoman_msgs.action import ExecutePlan
    from locoman_msgs.srv import SetWorldState
    from rclpy.action import get_action_names_and_types
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from locoman_common.state import ContactState
    from locoman_planner.contact.progress import Progress
    from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
    from locoman_planner.execution.world import WorldState
    from locoman_planner.model.scene import load_scene
    from locoman_planner.ros.calls import call_action, call_service
    from locoman_planner.ros.conversions import plan_msg, world_state_msg
    from tf2_msgs.msg import TFMessage

    config = yaml.safe_load((ROOT / "config" / "executor.yaml").read_text())
    rate = args.rate or float(config["/**/executor"]["ros__parameters"]["rate"])
    scene = load_scene(ROOT / "config" / "scenes" / "mosar_demonstrator.yaml")
    goal = TaskGoal(1, ContactState.initial(scene), target_support="servicer/s3", seed=1)
    planned = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    if not planned.ok:
        print(f"the walk could not be planned: {planned.message}")
        return 1
    plan = planned.value.plan
    print(f"executor rate {rate:g} Hz, ROS_DOMAIN_ID {domain}, the walk to servicer/s3: "
          f"{plan.trajectory.t[-1]:.2f} s, {len(plan.trajectory.t)} points, {args.runs} runs")
    process = subprocess.Popen([str(EXECUTOR), "--ros-args", "-r", f"__ns:={NS}",
                                "--params-file", str(ROOT / "config" / "executor.yaml"),
                                "-p", f"rate:={rate}"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = Node("bench_executor_rate")
    got: dict[str, list[tuple[float, float]]] = {"/joint_states": [], "/tf": []}

    def on_joints(message) -> None:
        s = message.header.stamp
        got["/joint_states"].append((s.sec + s.nanosec * 1e-9, time.time()))

    def on_tf(message) -> None:
        s = message.transforms[0].header.stamp
        got["/tf"].append((s.sec + s.nanosec * 1e-9, time.time()))

    node.create_subscription(JointState, "/joint_states", on_joints, 1000)
    node.create_subscription(TFMessage, "/tf", on_tf, 1000)
    try:
        deadline = time.monotonic() + 60
        while not any(n == f"{NS}/execute_plan" for n, _ in get_action_names_and_types(node)):
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() > deadline:
                print("the executor did not come up within 60 s")
                return 1
        totals: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {t: [] for t in got}
        start = world_state_msg(scene, WorldState.initial(scene), Time())
        for run in range(args.runs):
            if run:
                reset = call_service(node, SetWorldState, f"{NS}/set_world_state",
                                     SetWorldState.Request(world=start), 30)
                if not reset.ok or reset.value.error_code:
                    print(f"could not set the world back: {reset.message or reset.value}")
                    return 1
            for samples in got.values():
                samples.clear()
            outcome = call_action(node, ExecutePlan, f"{NS}/execute_plan",
                                  ExecutePlan.Goal(plan=plan_msg(scene, plan)), 120)
            if not outcome.ok or not outcome.value.result.completed:
                print(f"run {run + 1}: {outcome.message or outcome.value.result.error_message}")
                return 1
            end = time.monotonic() + 1.0
            while time.monotonic() < end:  # the last messages in flight
                rclpy.spin_once(node, timeout_sec=0.05)
            result = outcome.value.result
            began = result.started.sec + result.started.nanosec * 1e-9
            for topic, samples in got.items():
                data = np.array([s for s in samples if s[0] >= began - 1e-6])
                totals[topic].append((data[:, 0], data[:, 1]))
                print(_row(f"run {run + 1} {topic.split('/')[-1]}", data[:, 0], data[:, 1],
                           rate))
        print("over all runs (each run's intervals; the gaps between runs left out):")
        for topic, runs in totals.items():
            stamps = np.concatenate([np.diff(s) for s, _ in runs])
            received = np.concatenate([np.diff(r) for _, r in runs])
            count = sum(len(s) - 1 for s, _ in runs)
            span_s = sum(s.max() - s.min() for s, _ in runs)
            span_r = sum(r.max() - r.min() for _, r in runs)
            period = 1.0 / rate
            print(f"{topic:14} configured {rate:g} Hz; stamp {count / span_s:7.2f} Hz "
                  f"({count / span_s / rate:5.3f}), receive {count / span_r:7.2f} Hz "
                  f"({count / span_r / rate:5.3f}); intervals / period: stamp median "
                  f"{np.median(stamps) / period:5.3f} p99 {np.percentile(stamps, 99) / period:5.3f} "
                  f"max {stamps.max() / period:6.3f}; receive median "
                  f"{np.median(received) / period:5.3f} p99 "
                  f"{np.percentile(received, 99) / period:5.3f} max {received.max() / period:6.3f}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        process.terminate()
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


if __name__ == "__main__":
    sys.exit(main())
