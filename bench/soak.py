#!/usr/bin/env python3
"""Soak: many D1 goals and plan_path requests, and each node's memory as they go.

Starts the nodes with scripts/launch.sh (a ROS domain and a namespace of their own), then
sends ``--goals`` D1 goals (config/tasks/D1.yaml) through /locoman/plan_task, one after the
other, then ``--requests`` plan_path requests (the WM to latched-ready on
servicer/s3 with a Cartesian approach, seeds 1..10 in turn). It prints the resident memory
(VmRSS of /proc/PID/status) of every node at the start, after every 100 goals or requests,
and at the end, then each node's growth after warm-up (from the sample after the first 100
of the stream it serves to the end) beside the target (< 10 %).

The contact planner keeps every finished goal's result for result_keep_time (60 s by
default; rclpy's own default is 900 s), so its memory grows by a D1 result per goal until
the first results expire: the default warm-up (100 goals, about 2 minutes) covers that.

Usage:  source scripts/env.sh && python bench/soak.py [--goals 500] [--requests 2000]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import threading
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from fuzz import NODES, ROOT, Client, LaunchedNodes  # noqa: E402

TARGET = 10.0  # % growth after warm-up
WARM_UP = 100


def rss_mb(pid: int) -> float | None:
    """Resident set size of a process in MB (VmRSS), None if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class Samples:
    """RSS rows: (label, stream, count, {node: MB})."""

    def __init__(self, nodes: LaunchedNodes) -> None:
        self.nodes = nodes
        self.rows: list[tuple[str, str, int, dict[str, float | None]]] = []
        self.lock = threading.Lock()

    def take(self, label: str, stream: str, count: int) -> dict[str, float | None]:
        pids = self.nodes.pids()
        row = {name: rss_mb(pids[name]) if name in pids else None for name in NODES}
        with self.lock:
            self.rows.append((label, stream, count, row))
            cells = "  ".join(f"{name} {_mb(row[name])}" for name in NODES)
            print(f"{label:>6} {stream:>9} {count:>5}  {cells}", flush=True)
        return row


def _mb(value: float | None) -> str:
    return f"{value:8.1f} MB" if value is not None else "    gone   "


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--goals", type=int, default=500, help="D1 goals (default 500)")
    parser.add_argument("--requests", type=int, default=2000,
                        help="plan_path requests (default 2000)")
    parser.add_argument("--validate", action="store_true",
                        help="send the D1 goals with validate (the validator is exercised too)")
    parser.add_argument("--every", type=int, default=100, help="sample RSS every N (default 100)")
    parser.add_argument("--warm-up", type=int, default=WARM_UP,
                        help=f"growth is measured from the sample after this many of a node's "
                        f"stream (default {WARM_UP})")
    parser.add_argument("--max-rss", type=float, default=4000.0,
                        help="stop when a node's RSS passes this many MB (default 4000)")
    parser.add_argument("--ros-args", nargs=argparse.REMAINDER, default=[],
                        help="further arguments for scripts/launch.sh (e.g. -p ...)")
    args = parser.parse_args()

    from locoman_msgs.action import PlanTask
    from locoman_msgs.srv import PlanPath

    from locoman_planner.ros.fields import set_fields

    namespace = f"/locoman_soak_{os.getpid()}"
    os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    log = Path(os.environ.get("TMPDIR", "/tmp")) / f"locoman_soak_{os.getpid()}.log"
    nodes = LaunchedNodes(log, ["-r", f"__ns:={namespace}", *args.ros_args])
    print(f"soak: nodes on domain {os.environ['ROS_DOMAIN_ID']}, namespace {namespace}, "
          f"log {log}; pids {nodes.pids()}", flush=True)
    client = Client(namespace)
    samples = Samples(nodes)
    failures: list[str] = []
    stop = threading.Event()
    counts = {"goals": 0, "requests": 0}
    try:
        missing = client.wait_for_servers(60)
        if missing:
            print(f"soak: no server for {', '.join(missing)}", file=sys.stderr)
            return 1
        goal = PlanTask.Goal()
        set_fields(goal, yaml.safe_load((ROOT / "config" / "tasks" / "D1.yaml").read_text()))
        goal.validate = args.validate
        samples.take("start", "-", 0)
        began = time.monotonic()

        def too_big() -> bool:
            row = samples.rows[-1][3]
            big = [n for n, v in row.items() if v is not None and v > args.max_rss]
            if big:
                failures.append(f"stopped: {big} over {args.max_rss:g} MB")
                stop.set()
            return bool(big)

        def stream(name: str, total: int, endpoint: str, make, bound: float) -> None:
            for i in range(total):
                if stop.is_set():
                    return
                answer = client.call(endpoint, make(i), bound)
                counts[name] = i + 1
                if answer.outcome != "answer" or answer.code != 0:
                    failures.append(f"{name} {i + 1}: {answer.outcome} {answer.code} "
                                    f"{answer.message}")
                if (i + 1) % args.every == 0 or i + 1 == total:
                    samples.take("after", name, i + 1)
                    if too_big():
                        return
                if len(nodes.pids()) < len(NODES):
                    failures.append(f"a node died after {name} {i + 1}")
                    stop.set()
                    return

        def path_request(i: int):
            return PlanPath.Request(goal_interface="servicer/s3", cartesian_approach=True,
                                    seed=i % 10 + 1)

        threads = [
            threading.Thread(target=stream, args=("goals", args.goals, "plan_task",
                                                  lambda i: copy.deepcopy(goal), 200.0)),
            threading.Thread(target=stream, args=("requests", args.requests, "plan_path",
                                                  path_request, 60.0)),
        ]
        # One stream after the other: each node's load is steady while it is measured (the
        # contact_planner keeps each result result_keep_time s, so its memory follows the
        # goal rate, which a parallel stream would change halfway).
        for t in threads:
            t.start()
            t.join()
        elapsed = time.monotonic() - began
        samples.take("end", "-", counts["goals"] + counts["requests"])
    finally:
        client.close()
        nodes.stop()

    print(f"\n{counts['goals']} goals and {counts['requests']} plan_path requests in "
          f"{elapsed:.0f} s; {len(failures)} not SUCCESS")
    for line in failures[:10]:
        print(f"  {line}")
    serves = {"contact_planner": "goals", "path_planner": "requests",
              "validator": "goals" if args.validate else None}
    print(f"\nRSS growth after warm-up (from the sample after {args.warm_up} of the node's stream to "
          f"the end; target < {TARGET:g} %):")
    ok = True
    end = samples.rows[-1][3]
    start = samples.rows[0][3]
    for name in NODES:
        stream_name = serves[name]
        warm = next((row for label, s, count, row in samples.rows
                     if s == stream_name and count >= args.warm_up), None)
        base = warm[name] if warm else None
        if base is None or end[name] is None:
            print(f"  {name:16} start {_mb(start[name])}  end {_mb(end[name])}  "
                  f"(no warm-up sample: its stream was shorter than {args.warm_up} or idle)")
            continue
        growth = 100.0 * (end[name] - base) / base
        ok &= growth < TARGET
        print(f"  {name:16} start {_mb(start[name])}  after warm-up {_mb(base)}  end "
              f"{_mb(end[name])}  growth {growth:+6.1f} %  {'ok' if growth < TARGET else 'OVER'}")
    return 0 if ok and not stop.is_set() else 1


if __name__ == "__main__":
    sys.exit(main())
