#!/usr/bin/env python3
"""Fuzzing locoman's endpoints: N random and mutated requests, every answer counted.

Sends N requests to /locoman/plan_path, /locoman/plan_task (the action), /locoman/validate_plan
and /locoman/get_scene, and counts the answers by endpoint and error code, crashes (a node
process died, or left the ROS graph), hangs (no answer within the request's own bound: its
max_planning_time plus a margin), tracebacks in the nodes' output and INTERNAL_ERROR answers.
It exits 1 when any of those four is not 0.

The requests come from Hypothesis strategies over the message types, seeded (``--seed``), so a
seed gives the same sequence of requests; which request meets which answer depends on nothing
but the nodes. Half are (a) random messages: every field a random value of its type (strings
from the scene's ids or random text, floats with NaN, inf, huge and negative values, integers
over their type's full range, sequences of random lengths); the other half (b) mutations of
good requests: the D1 goal of config/tasks/D1.yaml, a plan_path request that plans, and the
plan D1 planned through the action at start-up for validate_plan (a number corrupted, points
dropped, times shuffled, ids unknown, rotation indices 0/5/255, arrays grown to thousands of
points). Every planning request's budget is kept small (at most 1 s, or NaN, inf, 0 and
negative values that must be refused), so that 10,000 requests finish in minutes.

The nodes are started by scripts/launch.sh on a ROS domain and a namespace of their own, their
output in a log file, and started again if they die; ``--namespace NS`` uses running nodes
instead (crashes are then seen in the ROS graph, tracebacks only with ``--log FILE``).

The code is split by what it does: fuzz_strategies.py (Hypothesis strategies over the
message types), fuzz_mutations.py (the mutations of the good requests), fuzz_requests.py (the
seeded sequence of requests), fuzz_nodes.py (the nodes and the client); this file starts the
nodes, sends the requests and counts the answers.

Usage:  source scripts/env.sh && python bench/fuzz.py -n 10000 --seed 1
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import os
import queue
import re
import sys
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml
from locoman_msgs.action import PlanTask
from locoman_msgs.srv import GetScene, PlanPath

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from fuzz_mutations import Goods  # noqa: E402
from fuzz_nodes import ENDPOINTS, NODES, SERVED_BY, Answer, Client, LaunchedNodes  # noqa: E402
from fuzz_requests import Request, requests  # noqa: E402
from fuzz_strategies import MAX_BUDGET, Strategies, short  # noqa: E402

from locoman_planner.ros.fields import set_fields  # noqa: E402

CODE_NAMES = {0: "SUCCESS", 1: "INVALID_GOAL", 2: "UNKNOWN_SUPPORT", 3: "UNKNOWN_OBJECT",
              4: "TARGET_OCCUPIED", 5: "START_STATE_INVALID", 6: "NO_IK_SOLUTION", 7: "NO_PATH",
              8: "TORQUE_LIMIT", 9: "WRENCH_LIMIT", 10: "PAYLOAD_TOO_HEAVY",
              11: "NO_CONTACT_SEQUENCE", 12: "TIMED_OUT", 13: "CANCELED",
              14: "VALIDATION_FAILED", 15: "UNKNOWN_END_EFFECTOR", 16: "UNKNOWN_INTERFACE",
              17: "TARGET_IN_COLLISION", 18: "NOT_AVAILABLE", 19: "INTERNAL_ERROR"}
INTERNAL_ERROR = 19
TRACEBACK = "Traceback (most recent call last)"


# --- Warm-up: the scene's ids and the good requests -------------------------------------------

def scene_ids(scene) -> list[str]:
    ids = [scene.robot, scene.scene, scene.frame_id]
    ids += [s.id for s in scene.supports] + [s.body for s in scene.supports]
    for obj in scene.objects:
        ids += [obj.id, *obj.interfaces]
    ids += list(scene.end_effectors) + list(scene.joints)
    return [i for i in ids if i]


def good_requests(client: Client, log: Callable[[str], None]) -> Goods:
    """The scene's ids, the D1 goal, a plan_path request that plans, and D1's plan."""
    scene = client.call("get_scene", GetScene.Request(), 60.0)
    if scene.code != 0:
        raise SystemExit(f"fuzz: get_scene did not answer at start-up ({scene.outcome}: "
                         f"{scene.message})")
    future = client.services["get_scene"].call_async(GetScene.Request())
    client.wait(future, time.monotonic() + 60, lambda: False)
    ids = scene_ids(future.result())
    goal = PlanTask.Goal()
    set_fields(goal, yaml.safe_load((ROOT / "config" / "tasks" / "D1.yaml").read_text()))
    planned = copy.deepcopy(goal)
    planned.max_planning_time = 60.0
    log("fuzz: planning D1 through the action for the validate_plan mutations ...")
    sent = client.action.send_goal_async(planned)
    client.wait(sent, time.monotonic() + 60, lambda: False)
    result = sent.result().get_result_async()
    client.wait(result, time.monotonic() + 120, lambda: False)
    if not result.done() or result.result().result.error_code != 0:
        raise SystemExit("fuzz: D1 did not plan at start-up; the nodes are not usable")
    plan = result.result().result.plan
    path_request = PlanPath.Request(goal_interface="servicer/s3", cartesian_approach=True,
                                    seed=1, max_planning_time=MAX_BUDGET)
    return Goods(goal, path_request, plan, ids)


# --- The run -----------------------------------------------------------------------------------

@dataclass
class Event:
    kind: str  # crash, hang, traceback, internal_error, client_error
    request: str
    answer: str
    log: str = ""


@dataclass
class Tally:
    codes: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    outcomes: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    events: list[Event] = field(default_factory=list)
    busy: Counter = field(default_factory=Counter)  # seconds waiting on answers, by endpoint
    warnings: Counter = field(default_factory=Counter)  # Python warnings in the nodes' output
    crashes: int = 0
    tracebacks: int = 0
    sent: int = 0
    seconds: float = 0.0
    digest: str = ""

    @property
    def hangs(self) -> int:
        return sum(c["hang"] for c in self.outcomes.values())

    @property
    def internal_errors(self) -> int:
        return sum(c[CODE_NAMES[INTERNAL_ERROR]] for c in self.codes.values())

    @property
    def client_errors(self) -> int:
        return sum(c["client_error"] for c in self.outcomes.values())

    def failed(self) -> bool:
        return bool(self.crashes or self.hangs or self.tracebacks or self.internal_errors)


class LogWatch:
    """Counts tracebacks in the nodes' output and returns the lines written since a mark."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.offset = path.stat().st_size if path and path.exists() else 0
        self.lock = threading.Lock()

    def new_text(self) -> str:
        if self.path is None or not self.path.exists():
            return ""
        with self.lock, open(self.path, "rb") as f:
            f.seek(self.offset)
            text = f.read().decode(errors="replace")
            self.offset += len(text.encode(errors="replace"))
        return text


WARNING = re.compile(r"^(\S+?):(\d+): (\w+Warning): (.*)$")


def warnings_in(text: str) -> Counter:
    """Python warnings in ``text`` (e.g. numpy's RuntimeWarning on a non-finite value), by
    place and kind: not failures, but values that got further than they should."""
    found: Counter = Counter()
    for line in text.splitlines():
        match = WARNING.match(line.strip())
        if match:
            path, number, kind, what = match.groups()
            found[f"{kind} at {Path(path).name}:{number}: {what}"] += 1
    return found


def tracebacks_in(text: str) -> list[str]:
    """Each traceback in ``text`` with up to 30 of its lines."""
    lines = text.splitlines()
    found = []
    for i, line in enumerate(lines):
        if TRACEBACK in line:
            found.append("\n".join(lines[max(0, i - 1):i + 30]))
    return found


class Fuzzing:
    """The requests of one run sent and their answers counted in ``tally``: a worker thread per
    endpoint (each node serves one request at a time), the nodes watched for crashes and, when
    launched here (``nodes``), started again; ``nodes`` None fuzzes running nodes."""

    def __init__(self, client: Client, nodes: LaunchedNodes | None, watch: LogWatch) -> None:
        self.client = client
        self.nodes = nodes
        self.watch = watch
        self.tally = Tally()
        self.known = nodes.pids() if nodes is not None else {}
        self.names_before = client.node_names() if nodes is None else set()
        self.restart_lock = threading.Lock()
        self.tally_lock = threading.Lock()

    def send(self, sequence: Iterator[Request], n: int, progress: Callable[[str], None]) -> None:
        """Queue each request to its endpoint's worker, then wait for every answer."""
        digest = hashlib.sha256()
        queues = {e: queue.Queue(maxsize=8) for e in ENDPOINTS}
        workers = [threading.Thread(target=self.serve, args=(e, queues[e]), daemon=True)
                   for e in ENDPOINTS]
        for w in workers:
            w.start()
        began = time.monotonic()
        last_report = began
        for request in sequence:
            digest.update(f"{request.endpoint}|{request.recipe}\n".encode())
            queues[request.endpoint].put(request)
            self.tally.sent += 1
            if time.monotonic() - last_report > 30:
                last_report = time.monotonic()
                progress(f"fuzz: {self.tally.sent}/{n} requests queued, "
                         f"{self.tally.sent / (last_report - began):.1f}/s")
        for e in ENDPOINTS:
            queues[e].put(None)
        for w in workers:
            w.join()
        self.tally.seconds = time.monotonic() - began
        self.tally.digest = digest.hexdigest()[:16]

    def serve(self, endpoint: str, work: queue.Queue) -> None:
        """The worker of ``endpoint``: sends the requests of ``work`` one by one until None."""
        while True:
            request = work.get()
            if request is None:
                return
            try:
                message = request.build()
            except Exception as error:  # noqa: BLE001 - a mutation that cannot be built
                answer = Answer(None, "client_error", f"{type(error).__name__}: {error}")
            else:
                answer = self.client.call(endpoint, message, request.bound(message),
                                          self.node_died(endpoint))
            detail = request.recipe if request.family == "mutated" else \
                f"random {short(message, 1500)}"
            message = None
            self.count(endpoint, request, answer, detail)
            if answer.outcome in ("hang", "crash") or self.nodes is None and \
                    request.index % 50 == 0:
                self.check_nodes(request)
            elif self.nodes is not None and not all(
                    Path(f"/proc/{pid}").exists() for pid in self.known.values()):
                self.check_nodes(request)

    def count(self, endpoint: str, request: Request, answer: Answer, detail: str) -> None:
        """The answer in the tally; a hang, a crash, a client error or INTERNAL_ERROR as an
        event too."""
        code = CODE_NAMES.get(answer.code, f"code {answer.code}") \
            if answer.outcome == "answer" else None
        with self.tally_lock:
            self.tally.outcomes[endpoint][answer.outcome] += 1
            self.tally.busy[endpoint] += answer.seconds
            if code:
                self.tally.codes[endpoint][code] += 1
            if answer.outcome in ("hang", "crash", "client_error") or \
                    answer.code == INTERNAL_ERROR and answer.outcome == "answer":
                kind = "internal_error" if answer.outcome == "answer" else answer.outcome
                self.tally.events.append(Event(kind, f"#{request.index} {detail}",
                                               f"{code or answer.outcome}: {answer.message} "
                                               f"({answer.seconds:.2f} s)"))

    def node_died(self, endpoint: str) -> Callable[[], bool]:
        """Whether the node serving ``endpoint`` is gone (a launched node only)."""
        name = SERVED_BY[endpoint]

        def died() -> bool:
            if self.nodes is None:
                return False
            pid = self.known.get(name)
            return pid is None or not Path(f"/proc/{pid}").exists() or \
                self.nodes.pids().get(name) != pid
        return died

    def check_nodes(self, request: Request) -> None:
        """Count a node that died (or a new pid: a respawn) as a crash; restart if needed."""
        if self.nodes is None:
            self.check_graph(request)
            return
        with self.restart_lock:
            now = self.nodes.pids()
            changed = [name for name in NODES if now.get(name) != self.known.get(name)]
            if not changed:
                return
            # Today's launch.sh stops every node when one dies: that is one crash.
            launch_ended = self.nodes.proc.poll() is not None
            with self.tally_lock:
                self.tally.crashes += 1 if launch_ended else len(changed)
                self.tally.events.append(Event(
                    "crash", request.recipe,
                    f"node(s) {changed} died (pids {self.known} -> {now})", self.log_tail()))
            if len(now) < len(NODES):
                self.nodes.stop()
                self.nodes.start()
                self.client.wait_for_servers(60)
            self.known = self.nodes.pids()

    def check_graph(self, request: Request) -> None:
        """Count the running nodes that left the ROS graph as crashes."""
        gone = self.names_before - self.client.node_names()
        if gone:
            with self.tally_lock:
                self.tally.crashes += len(gone)
                self.tally.events.append(Event("crash", request.recipe,
                                               f"nodes left the graph: {sorted(gone)}"))
            self.names_before.difference_update(gone)

    def log_tail(self) -> str:
        path = self.watch.path
        text = path.read_text(errors="replace") if path and path.exists() else ""
        return "\n".join(text.splitlines()[-40:])

    def finish(self) -> None:
        """After the last answer: a node that died last, the tracebacks and warnings the nodes
        wrote during the run."""
        if self.nodes is not None:
            self.check_nodes(Request(-1, "", "", "(after the last request)", lambda: None))
        time.sleep(0.5)  # let the nodes flush their last lines
        text = self.watch.new_text()
        found = tracebacks_in(text)
        self.tally.tracebacks = len(found)
        self.tally.warnings = warnings_in(text)
        for excerpt in found[:20]:
            self.tally.events.append(Event("traceback", "(see the log excerpt)", "", excerpt))


def run(n: int, seed: int, namespace: str | None = None, log_file: Path | None = None,
        workdir: Path | None = None, progress: Callable[[str], None] = print) -> Tally:
    """Fuzz the endpoints with n requests of a seed; start the nodes unless ``namespace``."""
    nodes = None
    if namespace is None:
        workdir = workdir or Path(os.environ.get("TMPDIR", "/tmp")) / f"locoman_fuzz_{os.getpid()}"
        workdir.mkdir(parents=True, exist_ok=True)
        log_file = workdir / "nodes.log"
        namespace = f"/locoman_fuzz_{os.getpid()}"
        os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        nodes = LaunchedNodes(log_file, ["-r", f"__ns:={namespace}"])
        progress(f"fuzz: nodes started (domain {os.environ['ROS_DOMAIN_ID']}, namespace "
                 f"{namespace}, log {log_file})")
    watch = LogWatch(log_file)
    client = Client(namespace)
    try:
        missing = client.wait_for_servers(60)
        if missing:
            raise SystemExit(f"fuzz: no server for {', '.join(missing)} within 60 s")
        goods = good_requests(client, progress)
        strategies = Strategies(goods.ids)
        fuzzing = Fuzzing(client, nodes, watch)
        fuzzing.send(requests(strategies, goods, n, seed), n, progress)
        fuzzing.finish()
    finally:
        client.close()
        if nodes is not None:
            nodes.stop()
    return fuzzing.tally


def table(tally: Tally) -> str:
    codes = sorted({c for e in tally.codes.values() for c in e},
                   key=lambda c: [k for k, v in CODE_NAMES.items() if v == c] or [99])
    extra = ["rejected", "hang", "crash", "client_error"]
    head = ["endpoint", *codes, *extra, "requests", "time [s]"]
    rows = [head]
    for e in ENDPOINTS:
        rows.append([e, *[str(tally.codes[e][c]) for c in codes],
                     *[str(tally.outcomes[e][x]) for x in extra],
                     str(sum(tally.outcomes[e].values())), f"{tally.busy[e]:.1f}"])
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(r, widths)))
             for r in rows]
    rate = tally.sent / tally.seconds if tally.seconds else 0.0
    lines += ["",
              f"requests {tally.sent} in {tally.seconds:.1f} s ({rate:.1f}/s); sequence digest "
              f"{tally.digest}",
              f"crashes {tally.crashes}   hangs {tally.hangs}   tracebacks {tally.tracebacks}   "
              f"INTERNAL_ERROR {tally.internal_errors}   (target 0 each)   client errors "
              f"{tally.client_errors}"]
    if tally.warnings:
        lines += ["", f"Python warnings in the nodes' output ({sum(tally.warnings.values())}):"]
        lines += [f"  {count:6d}  {what}" for what, count in tally.warnings.most_common(10)]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=1000, help="number of requests (default 1000)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the request sequence")
    parser.add_argument("--namespace", help="use the running nodes of this namespace "
                        "(e.g. /locoman) instead of starting them")
    parser.add_argument("--log", type=Path, help="with --namespace: the nodes' output file, "
                        "scanned for tracebacks")
    parser.add_argument("--events", type=int, default=20, help="events to print in full")
    args = parser.parse_args()
    tally = run(args.n, args.seed, args.namespace, args.log,
                progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(table(tally))
    for event in tally.events[:args.events]:
        print(f"\n[{event.kind}] request: {event.request}\n  answer: {event.answer}")
        if event.log:
            print("  log:\n    " + event.log.replace("\n", "\n    "))
    if len(tally.events) > args.events:
        print(f"\n... {len(tally.events) - args.events} more events")
    return 1 if tally.failed() else 0


if __name__ == "__main__":
    sys.exit(main())
