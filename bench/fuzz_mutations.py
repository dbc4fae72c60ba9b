"""Mutations of good requests, for bench/fuzz.py: the D1 goal, a plan_path request that plans
and D1's plan, each with scalar fields set to random values of their types, and the plan also
corrupted as a whole (a number corrupted, points dropped, times shuffled, unknown ids,
rotation indices 0/5/255, a trajectory grown to thousands of points).

A mutation is drawn as a recipe (its text, for the report) and a function that applies it to a
copy of the good request when the request is sent, so that long plans are built only then.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Callable

from builtin_interfaces.msg import Duration
from fuzz_strategies import SEQUENCE, Strategies, budgets, floats, integers, short
from hypothesis import strategies as st
from locoman_msgs.srv import ValidatePlan


@dataclass
class Goods:
    """The good requests the mutations start from, and the ids of the scene."""

    goal: Any          # PlanTask.Goal of config/tasks/D1.yaml
    path_request: Any  # PlanPath.Request that plans
    plan: Any          # locoman_msgs/Plan planned for D1
    ids: list[str]


# --- Fields of a message -----------------------------------------------------------------------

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


def with_fields(message, changes, prefix: tuple = ()):
    """A copy of ``message`` with the (path, value) ``changes`` made below ``prefix``."""
    message = copy.deepcopy(message)
    for path, value in changes:
        set_path(message, prefix + path, value)
    return message


def field_mutations(strategies: Strategies, good) -> st.SearchStrategy[list]:
    """Strategy: the (path, value) changes of 1..3 scalar fields of ``good``."""
    paths = scalar_paths(good)

    @st.composite
    def changes(draw):
        out = []
        for _ in range(draw(st.integers(1, 3))):
            path, kind = draw(st.sampled_from(paths))
            out.append((path, draw(strategies.of_kind(kind, path[-1]))))
        return out

    return changes()


def changes_text(changes) -> str:
    return ", ".join(f"{'.'.join(map(str, p))}={short(v)}" for p, v in changes)


def mutated_requests(strategies: Strategies, endpoint: str, good,
                     zero_allowed: bool) -> st.SearchStrategy[tuple]:
    """Strategy: (endpoint, "mutated", recipe, build) of ``good`` with fields changed and a
    small budget (unless max_planning_time is among the changes); 0 is the node's default
    budget, allowed or not by ``zero_allowed``."""
    def wrap(args):
        changes, budget = args

        def build():
            message = with_fields(good, changes)
            if not any(p[-1] == "max_planning_time" for p, _ in changes):
                message.max_planning_time = budget
            return message
        return (endpoint, "mutated", f"{endpoint} good request with {changes_text(changes)} "
                f"(budget {budget!r})", build)
    return st.tuples(field_mutations(strategies, good), budgets(zero_allowed)).map(wrap)


# --- Corruptions of a plan: each makes the function that applies it to a copy -----------------

Mutation = Callable[[Any], None]


def corrupt(i: int, what: str, j: int, v) -> Mutation:
    def apply(p):
        if what == "time_sec":
            p.trajectory.points[i].time_from_start.sec = int(v)
        elif what == "time_nanosec":
            p.trajectory.points[i].time_from_start.nanosec = int(v)
        else:
            getattr(p.trajectory.points[i], what)[j] = v
    return apply


def drop(i: int, k: int) -> Mutation:
    def apply(p):
        del p.trajectory.points[i:i + k]
    return apply


def shuffle(n: int, i: int, k: int, order: list[int]) -> Mutation:
    """The times of points i..i+k-1 (of the good plan's n) permuted by ``order``."""
    def apply(p):
        times = [p.trajectory.points[m].time_from_start for m in range(i, min(i + k, n))]
        perm = sorted(range(len(times)), key=lambda m: order[m % len(order)])
        for m, src in zip(range(i, i + len(times)), perm):
            p.trajectory.points[m].time_from_start = copy.copy(times[src])
    return apply


def rotation(c: int, r: int) -> Mutation:
    def apply(p):
        p.latch_commands[c].rotation_index = r
    return apply


def command_id(c: int, side: str, text: str) -> Mutation:
    def apply(p):
        setattr(p.latch_commands[c], side, text)
    return apply


def command_time(c: int, sec: int) -> Mutation:
    def apply(p):
        p.latch_commands[c].time_from_start.sec = sec
    return apply


def drop_command(c: int) -> Mutation:
    def apply(p):
        del p.latch_commands[c]
    return apply


def flip_latch(c: int) -> Mutation:
    def apply(p):
        p.latch_commands[c].latch = not p.latch_commands[c].latch
    return apply


def grow(times: int) -> Mutation:
    """The trajectory repeated ``times`` times, each copy after the previous one's end."""
    def apply(p):
        points = list(p.trajectory.points)
        step = points[-1].time_from_start
        span = step.sec + step.nanosec * 1e-9 + 0.01
        grown = list(points)
        for k in range(1, times):
            for q in points:
                q = copy.copy(q)
                t = q.time_from_start.sec + q.time_from_start.nanosec * 1e-9 + k * span
                q.time_from_start = Duration(sec=int(t), nanosec=int((t % 1) * 1e9))
                grown.append(q)
        p.trajectory.points = grown
    return apply


def pad(count: int) -> Mutation:
    def apply(p):
        last = p.trajectory.points[-1]
        p.trajectory.points = list(p.trajectory.points) + [copy.copy(last)] * count
    return apply


def short_row(i: int) -> Mutation:
    def apply(p):
        p.trajectory.points[i].positions = list(p.trajectory.points[i].positions)[:-1]
    return apply


def joint_names(kind: str) -> Mutation:
    """The joint names with the last dropped, the first renamed, reversed or one extra."""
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


def empty(p) -> None:
    p.trajectory.points = []


def plan_mutations(plan) -> st.SearchStrategy[list[tuple[str, Mutation]]]:
    """Strategy: a list of (description, function) mutations of a planned Plan."""
    n = len(plan.trajectory.points)
    joints = len(plan.trajectory.joint_names)
    commands = len(plan.latch_commands)
    point = st.integers(0, n - 1)
    value = floats()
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
        st.builds(lambda i, k, o: (f"shuffle the times of points {i}..{i + k - 1}",
                                   shuffle(n, i, k, o)),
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


def mutated_plan_requests(strategies: Strategies, plan) -> st.SearchStrategy[tuple]:
    """Strategy: ("validate_plan", "mutated", recipe, build) of ``plan`` corrupted (with
    profiles or not), or with scalar fields changed."""
    def corrupted(args):
        mutations, profiles = args
        text = "; ".join(d for d, _ in mutations)

        def build():
            corrupted_plan = copy.deepcopy(plan)
            for _, apply in mutations:
                try:
                    apply(corrupted_plan)
                except IndexError:
                    pass  # an earlier mutation dropped what this one changes
            return ValidatePlan.Request(plan=corrupted_plan, include_profiles=profiles)
        return ("validate_plan", "mutated", f"D1 plan with {text} (profiles {profiles})", build)

    return st.one_of(
        st.tuples(plan_mutations(plan), st.booleans()).map(corrupted),
        st.builds(lambda changes: ("validate_plan", "mutated",
                                   "D1 plan with " + changes_text(changes),
                                   lambda: with_fields(ValidatePlan.Request(plan=plan),
                                                       changes, prefix=("plan",))),
                  field_mutations(strategies, plan)))
