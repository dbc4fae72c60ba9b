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

Usage:  source scripts/env.sh && python bench/fuzz.py -n 10000 --seed 1
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import importlib
import math
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]

ENDPOINTS = ("plan_path", "plan_task", "validate_plan", "get_scene")
CODE_NAMES = {0: "SUCCESS", 1: "INVALID_GOAL", 2: "UNKNOWN_SUPPORT", 3: "UNKNOWN_OBJECT",
              4: "TARGET_OCCUPIED", 5: "START_STATE_INVALID", 6: "NO_IK_SOLUTION", 7: "NO_PATH",
              8: "TORQUE_LIMIT", 9: "WRENCH_LIMIT", 10: "PAYLOAD_TOO_HEAVY",
              11: "NO_CONTACT_SEQUENCE", 12: "TIMED_OUT", 13: "CANCELED",
              14: "VALIDATION_FAILED", 15: "UNKNOWN_END_EFFECTOR", 16: "UNKNOWN_INTERFACE",
              17: "TARGET_IN_COLLISION", 18: "NOT_AVAILABLE", 19: "INTERNAL_ERROR"}
INTERNAL_ERROR = 19
TRACEBACK = "Traceback (most recent call last)"
NODES = ("contact_planner", "path_planner", "validator")
SERVED_BY = {"plan_path": "path_planner", "plan_task": "contact_planner",
             "validate_plan": "validator", "get_scene": "contact_planner"}
# Default budgets of the nodes (config/*.yaml) for a request whose max_planning_time is 0.
DEFAULT_BUDGET = {"plan_path": 5.0, "plan_task": 30.0}
# The largest planning budget a fuzz request asks for, s.
MAX_BUDGET = 1.0


# --- Strategies over the message types ---------------------------------------------------------

INT_RANGES = {"int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "octet": (0, 2**8 - 1),
              "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
              "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
              "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}
# Values every integer field is tried with besides its full range: rotation indices 0..5 and
# 255, the task constants, the type's bounds.
SMALL_INTS = (-1, 0, 1, 2, 3, 4, 5, 255, 256, 65535)
EDGE_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, -1.0, -0.0, 0.0, 5e-324,
               1e-9, 1.0, 3.14159, 1e6)
SEQUENCE = re.compile(r"sequence<(.+?)(?:, ?\d+)?>$")
ARRAY = re.compile(r"(.+)\[(\d+)\]$")


def integers(kind: str) -> st.SearchStrategy[int]:
    low, high = INT_RANGES[kind]
    return st.one_of(st.integers(low, high),
                     st.sampled_from([v for v in (*SMALL_INTS, low, high) if low <= v <= high]))


def floats(width: int = 64) -> st.SearchStrategy[float]:
    edges = [v for v in EDGE_FLOATS if width == 64 or abs(v) < 3e38 or math.isinf(v)
             or math.isnan(v)]
    return st.one_of(st.floats(width=width), st.sampled_from(edges))


def budgets(zero_allowed: bool) -> st.SearchStrategy[float]:
    """A planning budget, s: mostly small and positive (at most MAX_BUDGET), else a value the
    node must refuse (NaN, inf, negative), or 0 (the node's default) when allowed."""
    refused = [math.nan, math.inf, -math.inf, -1.0, -1e308, -0.0 if not zero_allowed else -5e-324]
    return st.one_of(st.floats(0.02, MAX_BUDGET), st.floats(0.02, MAX_BUDGET),
                     st.floats(0.02, MAX_BUDGET), st.sampled_from(refused),
                     st.sampled_from([1e-300, 1e-9] + ([0.0] if zero_allowed else [])))


def message_class(type_name: str):
    """The Python class of a ROS type named as rosidl does, e.g. ``trajectory_msgs/JointTrajectory``."""
    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class Strategies:
    """Hypothesis strategies for the fields of locoman's request types.

    ``ids`` are the strings that mean something to the nodes (the scene's supports, objects,
    SIs, end effectors, joints, robot and scene names); a random string field draws from
    them half the time, else random text (without NUL: a ROS string is a C string, and
    rclpy cuts it at the first NUL before it is sent).
    """

    def __init__(self, ids: list[str]) -> None:
        self.ids = sorted(set(ids))
        near_misses = [i.upper() for i in self.ids[:8]] + [i + " " for i in self.ids[:8]]
        self.strings = st.one_of(st.sampled_from(self.ids), st.sampled_from(self.ids),
                                 st.sampled_from(near_misses + ["", " ", "/", "..", "\t"]),
                                 st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=40))
        self._cache: dict[str, st.SearchStrategy] = {}

    def of_kind(self, kind: str, name: str = "") -> st.SearchStrategy:
        """A value for a field of rosidl kind ``kind`` (e.g. 'double', 'sequence<string>',
        'locoman_msgs/ContactState', 'double[36]')."""
        if name == "max_planning_time":
            return budgets(zero_allowed=True)
        if name == "start" and kind == "locoman_msgs/ContactState":
            # Half the time the scene's initial state, so that the rest of the request is
            # checked too (a random start is refused first).
            from locoman_msgs.msg import ContactState
            return st.one_of(st.builds(ContactState), self.message(ContactState))
        if kind == "boolean":
            return st.booleans()
        if kind in ("double", "float"):
            return floats(64 if kind == "double" else 32)
        if kind in INT_RANGES:
            return integers(kind)
        if kind.startswith("string") or kind.startswith("wstring"):
            return self.strings
        found = SEQUENCE.match(kind)
        if found:
            return self.sequences(found.group(1), name)
        found = ARRAY.match(kind)
        if found:
            return st.lists(self.of_kind(found.group(1)), min_size=int(found.group(2)),
                            max_size=int(found.group(2)))
        return self.message(message_class(kind))

    def sequences(self, kind: str, name: str) -> st.SearchStrategy[list]:
        element = self.of_kind(kind, name)
        small = st.lists(element, max_size=8)
        if "/" in kind:
            return small
        # Long sequences are made of one drawn value repeated, so that a long array costs
        # Hypothesis no more than a short one.
        long = st.tuples(element, st.integers(9, 5000)).map(lambda vn: [vn[0]] * vn[1])
        return st.one_of(small, small, small, long)

    def message(self, cls) -> st.SearchStrategy:
        """Messages of type ``cls`` with every field random."""
        key = f"{cls.__module__}.{cls.__name__}"
        if key not in self._cache:
            self._cache[key] = st.deferred(lambda: st.builds(cls, **{
                name: self.of_kind(kind, name)
                for name, kind in cls.get_fields_and_field_types().items()}))
        return self._cache[key]


@dataclass
class Request:
    """One fuzz request: the endpoint, how it was made (for the report), and the message."""

    index: int
    endpoint: str
    family: str  # "random" or "mutated"
    recipe: str
    build: Callable[[], Any]  # makes the message when it is sent (long ones stay unbuilt)

    def bound(self, message) -> float:
        """Seconds after which no answer is a hang: the request's own budget (or the node's
        default for 0) with a margin of 3x plus 20 s; for a validation 60 s plus 0.1 s per
        second of plan (the validator simulates it at 1 kHz, about 50x faster than real time)."""
        if self.endpoint == "get_scene":
            return 20.0
        if self.endpoint == "validate_plan":
            last = 0.0
            points = message.plan.trajectory.points
            if len(points):
                t = points[-1].time_from_start
                last = t.sec + t.nanosec * 1e-9
            return 60.0 + 0.1 * min(max(last, 0.0), 3600.0)
        budget = message.max_planning_time
        if budget == 0.0:
            budget = DEFAULT_BUDGET[self.endpoint]
        if not math.isfinite(budget) or budget < 0:
            budget = 0.0  # must be refused at once
        return 3.0 * min(budget, 60.0) + 20.0


# --- Good requests and their mutations ---------------------------------------------------------

def scalar_paths(message, prefix: tuple = ()) -> list[tuple[tuple, str]]:
    """Every scalar or sequence field below ``message``: (path, rosidl kind), nested messages
    walked, sequences of messages not."""
    out = []
    for name, kind in message.get_fields_and_field_types().items():
        value = getattr(message, name)
        if hasattr(value, "get_fields_and_field_types"):
            out += scalar_paths(value, prefix + (name,))
        elif not (SEQUENCE.match(kind) and "/" in SEQUENCE.match(kind).group(1)):
            out.append((prefix + (name,), kind))
    return out


def get_path(message, path: tuple):
    for part in path:
        message = message[part] if isinstance(part, int) else getattr(message, part)
    return message


def set_path(message, path: tuple, value) -> None:
    parent = get_path(message, path[:-1])
    if isinstance(path[-1], int):
        parent[path[-1]] = value
    else:
        setattr(parent, path[-1], value)


def short(value, limit: int = 60) -> str:
    text = repr(value)
    if isinstance(value, list) and len(value) > 4:
        text = f"[{value[0]!r}, ... {len(value)} items]"
    return text if len(text) <= limit else text[:limit] + "..."


@dataclass
class Goods:
    """The good requests the mutations start from, and the ids of the scene."""

    goal: Any          # PlanTask.Goal of config/tasks/D1.yaml
    path_request: Any  # PlanPath.Request that plans
    plan: Any          # locoman_msgs/Plan planned for D1
    ids: list[str]


def field_mutations(strategies: Strategies, good):
    """Strategy: (recipe, apply) where apply sets 1..3 scalar fields of a copy of ``good``."""
    paths = scalar_paths(good)

    @st.composite
    def changes(draw):
        out = []
        for _ in range(draw(st.integers(1, 3))):
            path, kind = draw(st.sampled_from(paths))
            out.append((path, draw(strategies.of_kind(kind, path[-1]))))
        return out

    return changes()


def plan_mutations(plan):
    """Strategy: a list of (description, function) mutations of a planned Plan."""
    n = len(plan.trajectory.points)
    joints = len(plan.trajectory.joint_names)
    commands = len(plan.latch_commands)
    point = st.integers(0, n - 1)
    value = floats()

    def corrupt(i, what, j, v):
        def apply(p):
            if what == "time_sec":
                p.trajectory.points[i].time_from_start.sec = int(v)
            elif what == "time_nanosec":
                p.trajectory.points[i].time_from_start.nanosec = int(v)
            else:
                getattr(p.trajectory.points[i], what)[j] = v
        return apply

    def drop(i, k):
        def apply(p):
            del p.trajectory.points[i:i + k]
        return apply

    def shuffle(i, k, order):
        def apply(p):
            times = [p.trajectory.points[m].time_from_start for m in range(i, min(i + k, n))]
            perm = sorted(range(len(times)), key=lambda m: order[m % len(order)])
            for m, src in zip(range(i, i + len(times)), perm):
                p.trajectory.points[m].time_from_start = copy.copy(times[src])
        return apply

    def rotation(c, r):
        def apply(p):
            p.latch_commands[c].rotation_index = r
        return apply

    def command_id(c, side, text):
        def apply(p):
            setattr(p.latch_commands[c], side, text)
        return apply

    def command_time(c, sec):
        def apply(p):
            p.latch_commands[c].time_from_start.sec = sec
        return apply

    def drop_command(c):
        def apply(p):
            del p.latch_commands[c]
        return apply

    def flip_latch(c):
        def apply(p):
            p.latch_commands[c].latch = not p.latch_commands[c].latch
        return apply

    def grow(times):
        def apply(p):
            points = list(p.trajectory.points)
            step = points[-1].time_from_start
            span = step.sec + step.nanosec * 1e-9 + 0.01
            from builtin_interfaces.msg import Duration
            grown = list(points)
            for k in range(1, times):
                for q in points:
                    q = copy.copy(q)
                    t = q.time_from_start.sec + q.time_from_start.nanosec * 1e-9 + k * span
                    q.time_from_start = Duration(sec=int(t), nanosec=int((t % 1) * 1e9))
                    grown.append(q)
            p.trajectory.points = grown
        return apply

    def pad(count):
        def apply(p):
            last = p.trajectory.points[-1]
            p.trajectory.points = list(p.trajectory.points) + [copy.copy(last)] * count
        return apply

    def short_row(i):
        def apply(p):
            p.trajectory.points[i].positions = list(p.trajectory.points[i].positions)[:-1]
        return apply

    def joint_names(kind):
        def apply(p):
            names = list(p.trajectory.joint_names)
            if kind == "drop":
                names = names[:-1]
            elif kind == "rename":
                names[0] = "no_such_joint"
            elif kind == "reverse":
                names = names[::-1]
            else:
                names = names + names[:1]
            p.trajectory.joint_names = names
        return apply

    def empty(p):
        p.trajectory.points = []

    options = [
        st.builds(lambda i, w, j, v: (f"point {i}.{w}[{j}] = {v!r}", corrupt(i, w, j, v)),
                  point, st.sampled_from(["positions", "velocities", "accelerations"]),
                  st.integers(0, joints - 1), value),
        st.builds(lambda i, v: (f"point {i}.time_from_start.sec = {v}", corrupt(i, "time_sec", 0, v)),
                  point, integers("int32")),
        st.builds(lambda i, v: (f"point {i}.time_from_start.nanosec = {v}",
                                corrupt(i, "time_nanosec", 0, v)), point, integers("uint32")),
        st.builds(lambda i, k: (f"drop points {i}..{i + k - 1}", drop(i, k)), point,
                  st.integers(1, max(1, n // 2))),
        st.builds(lambda i, k, o: (f"shuffle the times of points {i}..{i + k - 1}", shuffle(i, k, o)),
                  point, st.integers(2, 50), st.lists(st.integers(0, 99), min_size=2, max_size=8)),
        st.builds(lambda i: (f"point {i} one position short", short_row(i)), point),
        st.builds(lambda k: (f"joint_names {k}", joint_names(k)),
                  st.sampled_from(["drop", "rename", "reverse", "extra"])),
        st.builds(lambda t: (f"trajectory repeated {t}x", grow(t)), st.integers(2, 6)),
        st.builds(lambda c: (f"{c} copies of the last point appended", pad(c)),
                  st.integers(1, 20000)),
        st.just(("no trajectory points", empty)),
    ]
    if commands:
        command = st.integers(0, commands - 1)
        options += [
            st.builds(lambda c, r: (f"latch command {c} rotation_index = {r}", rotation(c, r)),
                      command, st.sampled_from([0, 5, 255, 1, 2, 3, 4])),
            st.builds(lambda c, s, text: (f"latch command {c}.{s} = {text!r}", command_id(c, s, text)),
                      command, st.sampled_from(["interface_a", "interface_b"]),
                      st.sampled_from(["", "client/c9", "wm/ee_z", "module_9/top", "servicer/s3",
                                       "module_2/top", "ee_b"])),
            st.builds(lambda c, s: (f"latch command {c} at {s} s", command_time(c, s)), command,
                      st.sampled_from([-1, 0, 10**6, 2**31 - 1, -2**31])),
            st.builds(lambda c: (f"latch command {c} dropped", drop_command(c)), command),
            st.builds(lambda c: (f"latch command {c} latch flipped", flip_latch(c)), command),
        ]
    return st.lists(st.one_of(options), min_size=1, max_size=3)


def request_strategies(strategies: Strategies, goods: Goods) -> list[st.SearchStrategy]:
    """Strategies of (endpoint, family, recipe, build), one request each, to be picked from
    uniformly (``requests`` picks by a seeded generator)."""
    from locoman_msgs.action import PlanTask
    from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan

    def random_of(endpoint, cls, fix=None):
        def wrap(message):
            if fix:
                fix(message)
            return (endpoint, "random", f"random {short(message, 300)}", lambda: message)
        return strategies.message(cls).map(wrap)

    def mutated_fields(endpoint, good, zero_allowed):
        def wrap(args):
            changes, budget = args
            text = ", ".join(f"{'.'.join(map(str, p))}={short(v)}" for p, v in changes)

            def build():
                message = copy.deepcopy(good)
                for path, v in changes:
                    set_path(message, path, v)
                if not any(p[-1] == "max_planning_time" for p, _ in changes):
                    message.max_planning_time = budget
                return message
            return (endpoint, "mutated", f"{endpoint} good request with {text} "
                    f"(budget {budget!r})", build)
        return st.tuples(field_mutations(strategies, good),
                         budgets(zero_allowed)).map(wrap)

    def mutated_plan(args):
        mutations, profiles = args
        text = "; ".join(d for d, _ in mutations)

        def build():
            plan = copy.deepcopy(goods.plan)
            for _, apply in mutations:
                try:
                    apply(plan)
                except IndexError:
                    pass  # an earlier mutation dropped what this one changes
            return ValidatePlan.Request(plan=plan, include_profiles=profiles)
        return ("validate_plan", "mutated", f"D1 plan with {text} (profiles {profiles})", build)

    plan_mutated = st.one_of(
        st.tuples(plan_mutations(goods.plan), st.booleans()).map(mutated_plan),
        st.builds(lambda changes: ("validate_plan", "mutated",
                                   "D1 plan with " + ", ".join(
                                       f"{'.'.join(map(str, p))}={short(v)}" for p, v in changes),
                                   lambda: _with_fields(ValidatePlan.Request(plan=goods.plan),
                                                        changes, prefix=("plan",))),
                  field_mutations(strategies, goods.plan)))
    # Each planning endpoint a random and a mutated request, equally often. (get_scene's
    # request has no fields: requests() adds one every 13th, since Hypothesis, which never
    # draws the same choices twice, runs dry on it: a one_of with it gave it 2 in 10,000.)
    return [random_of("plan_path", PlanPath.Request),
            mutated_fields("plan_path", goods.path_request, True),
            random_of("plan_task", PlanTask.Goal),
            mutated_fields("plan_task", goods.goal, False),
            random_of("validate_plan", ValidatePlan.Request),
            plan_mutated]


def _with_fields(request, changes, prefix: tuple):
    request = copy.deepcopy(request)
    for path, value in changes:
        set_path(request, prefix + path, value)
    return request


def requests(strategies: Strategies, goods: Goods, n: int, seed: int):
    """The n requests of a seed, in order (a generator; Hypothesis draws them one by one)."""
    out: queue.Queue = queue.Queue(maxsize=64)
    done = object()
    from locoman_msgs.srv import GetScene

    cycle = request_strategies(strategies, goods)
    count = [0]

    def produce():
        try:
            attempt = 0
            while count[0] < n:
                @hypothesis_seed(seed * 1000 + attempt)
                @settings(max_examples=n - count[0], database=None, deadline=None,
                          phases=[Phase.generate], suppress_health_check=list(HealthCheck),
                          derandomize=False)
                @given(st.data())
                def one(data):
                    # sampled_from draws its index uniformly; a wide integer mod the count
                    # leaned to the first strategies, more or less as the messages' fields
                    # moved Hypothesis's draws.
                    slot = data.draw(st.sampled_from(range(len(cycle))), label="strategy")
                    endpoint, family, recipe, build = data.draw(cycle[slot], label="request")
                    if count[0] >= n:
                        return  # drawn all the same: Hypothesis checks that draws repeat
                    out.put(Request(count[0], endpoint, family, recipe, build))
                    count[0] += 1
                    if count[0] % 13 == 12 and count[0] < n:
                        out.put(Request(count[0], "get_scene", "random", "get_scene",
                                        GetScene.Request))
                        count[0] += 1
                one()
                attempt += 1
        except BaseException as error:  # noqa: BLE001 - handed to the consumer, raised there
            out.put(error)
        finally:
            out.put(done)

    threading.Thread(target=produce, daemon=True).start()
    while True:
        item = out.get()
        if item is done:
            return
        if isinstance(item, BaseException):
            raise item
        yield item


# --- The nodes ---------------------------------------------------------------------------------

def children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def node_pids(launch_pid: int) -> dict[str, int]:
    """The node processes launch.sh started, by node name (from their command lines)."""
    pids = {}
    for child in children(launch_pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        for part in command[:2]:
            name = os.path.basename(part.decode(errors="replace"))
            if name in NODES:
                pids[name] = child
    return pids


class LaunchedNodes:
    """scripts/launch.sh in a process group of its own, its output in ``log``."""

    def __init__(self, log: Path, ros_args: list[str]) -> None:
        self.log_path = log
        self.ros_args = ros_args
        self.proc: subprocess.Popen | None = None
        self.starts = 0
        self.start()

    def start(self) -> None:
        log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([str(ROOT / "scripts" / "launch.sh"), *self.ros_args],
                                     stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.starts += 1
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(self.pids()) < len(NODES):
            time.sleep(0.1)

    def pids(self) -> dict[str, int]:
        if self.proc is None or self.proc.poll() is not None:
            return {}
        return node_pids(self.proc.pid)

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()


# --- The client --------------------------------------------------------------------------------

@dataclass
class Answer:
    code: int | None = None  # the result's error_code; None when no answer came
    outcome: str = "answer"  # answer, hang, crash, rejected, client_error
    message: str = ""
    seconds: float = 0.0


def locked_action_client(base):
    """An ActionClient class whose requests are registered before their answers are handled.

    rclpy 7.1's ActionClient sends a goal (or result) request and only then records its
    sequence number; with the executor spinning in another thread the answer can be handled
    in between, and is dropped ("Ignoring unexpected goal response"), which would look like
    a hang of the server. Sending and handling answers under one lock closes that window.
    """

    class Locked(base):
        def __init__(self, *args, **kwargs) -> None:
            self._answer_lock = threading.RLock()
            super().__init__(*args, **kwargs)

        async def execute(self, taken_data):
            with self._answer_lock:
                return await super().execute(taken_data)

        def send_goal_async(self, *args, **kwargs):
            with self._answer_lock:
                return super().send_goal_async(*args, **kwargs)

        def _get_result_async(self, goal_handle):
            with self._answer_lock:
                return super()._get_result_async(goal_handle)

        def _cancel_goal_async(self, goal_handle):
            with self._answer_lock:
                return super()._cancel_goal_async(goal_handle)

    return Locked


class Client:
    """One rclpy node, spun by its own executor thread, with a client per endpoint."""

    def __init__(self, namespace: str) -> None:
        import rclpy
        from locoman_msgs.action import PlanTask
        from locoman_msgs.srv import GetScene, PlanPath, ValidatePlan
        from rclpy.action import ActionClient
        from rclpy.callback_groups import ReentrantCallbackGroup
        from rclpy.executors import MultiThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"locoman_fuzz_{os.getpid()}", context=self.context)
        group = ReentrantCallbackGroup()
        ns = namespace.rstrip("/")
        self.services = {
            "plan_path": self.node.create_client(PlanPath, f"{ns}/plan_path", callback_group=group),
            "validate_plan": self.node.create_client(ValidatePlan, f"{ns}/validate_plan",
                                                     callback_group=group),
            "get_scene": self.node.create_client(GetScene, f"{ns}/get_scene", callback_group=group),
        }
        self.action = locked_action_client(ActionClient)(self.node, PlanTask, f"{ns}/plan_task",
                                                         callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.executor.add_node(self.node)
        self._spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self._spinner.start()

    def wait_for_servers(self, timeout: float) -> list[str]:
        """Endpoints with no server after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        missing = list(ENDPOINTS)
        while missing and time.monotonic() < deadline:
            missing = [e for e in missing if not (
                self.action.server_is_ready() if e == "plan_task" else
                self.services[e].service_is_ready())]
            time.sleep(0.1)
        return missing

    def call(self, endpoint: str, message, bound: float,
             died: Callable[[], bool] = lambda: False) -> Answer:
        """Send one request and wait for its answer, at most ``bound`` s; ``died`` tells
        whether the answering node is gone (then the answer is a crash, not a hang)."""
        began = time.monotonic()
        try:
            if endpoint == "plan_task":
                answer = self._goal(message, bound, died, began)
            else:
                future = self.services[endpoint].call_async(message)
                answer = self._wait(future, began + bound, died)
                if answer is not None and answer.outcome == "hang":
                    # The node serves one request at a time: let this one end before the
                    # next is sent, so that one hang is not counted for those behind it.
                    self._wait(future, time.monotonic() + 120.0, died)
                elif answer is None:
                    answer = Answer(future.result().error_code, "answer",
                                    future.result().error_message)
        except Exception as error:  # noqa: BLE001 - a message this client cannot send
            answer = Answer(None, "client_error", f"{type(error).__name__}: {error}")
        answer.seconds = time.monotonic() - began
        return answer

    def _wait(self, future, deadline: float, died) -> Answer | None:
        """None once the future is done; else a hang or a crash."""
        event = threading.Event()
        future.add_done_callback(lambda _: event.set())
        while not event.wait(0.05):
            if died():
                return Answer(None, "crash", "the answering node died with the request in flight")
            if time.monotonic() > deadline:
                return Answer(None, "hang", "no answer within the bound")
        return None

    def _goal(self, goal, bound: float, died, began: float) -> Answer:
        sent = self.action.send_goal_async(goal)
        answer = self._wait(sent, began + 20.0, died)
        if answer is not None:
            return answer
        handle = sent.result()
        if not handle.accepted:
            return Answer(None, "rejected", "the action server rejected the goal (busy)")
        result = handle.get_result_async()
        answer = self._wait(result, began + bound, died)
        if answer is not None:
            if answer.outcome == "hang":
                handle.cancel_goal_async()
                # Let the goal end before the next is sent, so that a hang is counted once.
                self._wait(result, time.monotonic() + 60.0, died)
            return answer
        response = result.result().result
        return Answer(response.error_code, "answer", response.error_message)

    def node_names(self) -> set[str]:
        return {name for name, _ in self.node.get_node_names_and_namespaces()}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2)
        self.action.destroy()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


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
    from locoman_msgs.action import PlanTask
    from locoman_msgs.srv import GetScene, PlanPath

    from locoman_planner.ros.fields import set_fields

    scene = client.call("get_scene", GetScene.Request(), 60.0)
    if scene.code != 0:
        raise SystemExit(f"fuzz: get_scene did not answer at start-up ({scene.outcome}: "
                         f"{scene.message})")
    future = client.services["get_scene"].call_async(GetScene.Request())
    client._wait(future, time.monotonic() + 60, lambda: False)
    ids = scene_ids(future.result())
    goal = PlanTask.Goal()
    set_fields(goal, yaml.safe_load((ROOT / "config" / "tasks" / "D1.yaml").read_text()))
    planned = copy.deepcopy(goal)
    planned.max_planning_time = 60.0
    log("fuzz: planning D1 through the action for the validate_plan mutations ...")
    sent = client.action.send_goal_async(planned)
    client._wait(sent, time.monotonic() + 60, lambda: False)
    result = sent.result().get_result_async()
    client._wait(result, time.monotonic() + 120, lambda: False)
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


def run(n: int, seed: int, namespace: str | None = None, log_file: Path | None = None,
        workdir: Path | None = None, progress: Callable[[str], None] = print) -> Tally:
    """Fuzz the endpoints with n requests of a seed; start the nodes unless ``namespace``."""
    tally = Tally()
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
        known = nodes.pids() if nodes else {}
        names_before = client.node_names() if nodes is None else set()
        restart_lock = threading.Lock()
        tally_lock = threading.Lock()
        digest = hashlib.sha256()

        def node_died(endpoint: str) -> Callable[[], bool]:
            name = SERVED_BY[endpoint]

            def died() -> bool:
                if nodes is None:
                    return False
                pid = known.get(name)
                return pid is None or not Path(f"/proc/{pid}").exists() or \
                    nodes.pids().get(name) != pid
            return died

        def check_nodes(request: Request) -> None:
            """Count a node that died (or a new pid: a respawn) as a crash; restart if needed."""
            nonlocal known
            if nodes is None:
                gone = names_before - client.node_names()
                if gone:
                    with tally_lock:
                        tally.crashes += len(gone)
                        tally.events.append(Event("crash", request.recipe,
                                                  f"nodes left the graph: {sorted(gone)}"))
                    names_before.difference_update(gone)
                return
            with restart_lock:
                now = nodes.pids()
                changed = [name for name in NODES if now.get(name) != known.get(name)]
                if not changed:
                    return
                # Today's launch.sh stops every node when one dies: that is one crash.
                launch_ended = nodes.proc.poll() is not None
                with tally_lock:
                    tally.crashes += 1 if launch_ended else len(changed)
                    tally.events.append(Event("crash", request.recipe,
                                              f"node(s) {changed} died (pids {known} -> {now})",
                                              watch_tail()))
                if len(now) < len(NODES):
                    nodes.stop()
                    nodes.start()
                    client.wait_for_servers(60)
                known = nodes.pids()

        def watch_tail() -> str:
            text = log_file.read_text(errors="replace") if log_file and log_file.exists() else ""
            return "\n".join(text.splitlines()[-40:])

        def serve(endpoint: str, work: queue.Queue) -> None:
            while True:
                request = work.get()
                if request is None:
                    return
                try:
                    message = request.build()
                except Exception as error:  # noqa: BLE001 - a mutation that cannot be built
                    answer = Answer(None, "client_error", f"{type(error).__name__}: {error}")
                else:
                    answer = client.call(endpoint, message, request.bound(message),
                                         node_died(endpoint))
                detail = request.recipe if request.family == "mutated" else \
                    f"random {short(message, 1500)}"
                message = None
                code = CODE_NAMES.get(answer.code, f"code {answer.code}") \
                    if answer.outcome == "answer" else None
                with tally_lock:
                    tally.outcomes[endpoint][answer.outcome] += 1
                    tally.busy[endpoint] += answer.seconds
                    if code:
                        tally.codes[endpoint][code] += 1
                    if answer.outcome in ("hang", "crash", "client_error") or \
                            answer.code == INTERNAL_ERROR and answer.outcome == "answer":
                        kind = "internal_error" if answer.outcome == "answer" else answer.outcome
                        tally.events.append(Event(kind, f"#{request.index} {detail}",
                                                  f"{code or answer.outcome}: {answer.message} "
                                                  f"({answer.seconds:.2f} s)"))
                if answer.outcome in ("hang", "crash") or nodes is None and \
                        request.index % 50 == 0:
                    check_nodes(request)
                elif nodes is not None and not all(
                        Path(f"/proc/{pid}").exists() for pid in known.values()):
                    check_nodes(request)

        queues = {e: queue.Queue(maxsize=8) for e in ENDPOINTS}
        workers = [threading.Thread(target=serve, args=(e, queues[e]), daemon=True)
                   for e in ENDPOINTS]
        for w in workers:
            w.start()
        began = time.monotonic()
        last_report = began
        for request in requests(strategies, goods, n, seed):
            digest.update(f"{request.endpoint}|{request.recipe}\n".encode())
            queues[request.endpoint].put(request)
            tally.sent += 1
            if time.monotonic() - last_report > 30:
                last_report = time.monotonic()
                progress(f"fuzz: {tally.sent}/{n} requests queued, "
                         f"{tally.sent / (last_report - began):.1f}/s")
        for e in ENDPOINTS:
            queues[e].put(None)
        for w in workers:
            w.join()
        tally.seconds = time.monotonic() - began
        tally.digest = digest.hexdigest()[:16]
        if nodes is not None:
            check_nodes(Request(-1, "", "", "(after the last request)", lambda: None))
        time.sleep(0.5)  # let the nodes flush their last lines
        text = watch.new_text()
        found = tracebacks_in(text)
        tally.tracebacks = len(found)
        tally.warnings = warnings_in(text)
        for excerpt in found[:20]:
            tally.events.append(Event("traceback", "(see the log excerpt)", "", excerpt))
    finally:
        client.close()
        if nodes is not None:
            nodes.stop()
    return tally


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
