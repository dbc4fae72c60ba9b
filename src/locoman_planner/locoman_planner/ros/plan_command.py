"""`locoman plan [GOAL]`: send a PlanTask goal (YAML, a goal file or flags), show its
progress on one line, print the result's summary and write the plan (--output) and the
locomotion graph (--graph). Ctrl-C or SIGTERM cancels the goal."""

from __future__ import annotations

import argparse
import os
import sys
import time

import yaml
from locoman_msgs.action import PlanTask
from rclpy.node import Node

from locoman_common.config import read_text, yaml_problem
from locoman_common.errors import ErrorCode, code_name
from locoman_planner.ros.arguments import BUDGET, COUNT, MARGIN, SEED, UINT32_MAX, WAIT
from locoman_planner.ros.client import GoalHandle, LocomanClient, LocomanError, TimedOut
from locoman_planner.ros.exit_codes import (
    BAD_INPUT,
    EXIT_CODES,
    NO_PLAN,
    NO_SERVER,
    PLANNED,
    fail,
    interrupted_code,
)
from locoman_planner.ros.fields import set_fields, to_data
from locoman_planner.ros.output_files import check_output, save_plan
from locoman_planner.ros.plan_summary import describe_result

TASKS = {"locomotion": 1, "manipulation": 2, "loco_manipulation": 3, "pick_relocate_place": 4,
         "dual_arm_manipulation": 5}


def add_parser(commands, connection) -> None:
    """The `plan` subcommand; ``connection``: the parser of --namespace and --timeout."""
    plan = commands.add_parser(
        "plan", parents=[connection], help="plan a task and print the plan's summary",
        description="Send a PlanTask goal and show its progress on one line; Ctrl-C cancels it. "
        "Every field is checked against its type before anything is sent. While it waits, "
        "the server is watched: if it disappears, the command ends (exit 3).",
        epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    plan.add_argument("goal", nargs="?", default="",
                      help='the goal as YAML, e.g. "{task: 1, target_support: servicer/s3}"')
    plan.add_argument("--goal-file", help="a YAML file holding the goal (see config/tasks/)")
    plan.add_argument("--task", choices=sorted(TASKS), help="the kind of task")
    plan.add_argument("--target-support", help="locomotion: the support to walk to")
    plan.add_argument("--object", dest="object_id", help="the object to move")
    plan.add_argument("--place", dest="place_support", help="the support to put it on")
    plan.add_argument("--end-effector", help="the end effector that manipulates")
    plan.add_argument("--second-object", dest="second_object_id",
                      help="dual_arm_manipulation: the object the other arm moves")
    plan.add_argument("--second-place", dest="second_place_support",
                      help="dual_arm_manipulation: the support to put the second object on")
    plan.add_argument("--seed", type=SEED, metavar="N",
                      help=f"seed of every random choice, 0..{UINT32_MAX}")
    plan.add_argument("--max-time", type=BUDGET, dest="max_planning_time", metavar="S",
                      help="planning budget, s (0: the node's default)")
    plan.add_argument("--alternatives", type=COUNT, dest="max_alternatives", metavar="N",
                      help="how many alternative plans to return")
    plan.add_argument("--result-timeout", type=WAIT, metavar="S",
                      help="wait at most S seconds for the result once the goal is accepted, "
                      "then cancel it (exit 1, TIMED_OUT); default: as long as the server "
                      "lives")
    plan.add_argument("--validate", action="store_true",
                      help="have the validation layer check the plan before it is returned")
    plan.add_argument("--margin", type=MARGIN, metavar="F",
                      help="headroom: the fraction of every limit the plan keeps free, in "
                      "[0, 0.5) (default: the node's margin parameter)")
    plan.add_argument("--robustness", action="store_true",
                      help="--validate, and have the validator measure the largest model "
                      "uncertainty (the robot heavier than its model) the plan stays valid "
                      "under")
    plan.add_argument("--output", metavar="FILE",
                      help="write the plan to this file (.yaml, .yml or .json); checked "
                      "before planning")
    plan.add_argument("--graph", metavar="FILE",
                      help="ask for the locomotion graph and write it to this file (.yaml, "
                      ".yml or .json), for `locoman report --graph`")


def plan_command(node: Node, args: argparse.Namespace) -> int:
    """Send the goal, show its feedback, wait for its result (watching the server) and print
    it; the exit code is one of EXIT_CODES."""
    problems = [check_output(path, flag) for flag, path in (("--output", args.output),
                                                            ("--graph", args.graph)) if path]
    if args.output and args.graph and os.path.abspath(args.output) == os.path.abspath(args.graph):
        problems.append("--graph and --output name the same file")
    problem = next((p for p in problems if p), "")
    if problem:
        return fail(problem, BAD_INPUT)
    try:
        goal = build_goal(args)
    except ValueError as error:  # FieldError included
        return fail(str(error), BAD_INPUT)
    client = LocomanClient(node, args.namespace, args.timeout)
    live = sys.stderr.isatty()
    last = [0.0]

    def on_feedback(f) -> None:
        text = (f"{f.stage:24} nodes {f.nodes_expanded:4}  candidates {f.candidates_evaluated:4}"
                f"  best cost {f.best_cost:7.3f}  elapsed {f.elapsed:6.1f} s")
        if live:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
        elif f.elapsed - last[0] >= 1.0:
            last[0] = f.elapsed
            print(text, file=sys.stderr, flush=True)

    began = time.monotonic()
    planning = None
    try:
        planning = client.plan_task(goal, on_feedback)
        result = planning.result(args.result_timeout)
    except TimedOut:
        planning.cancel()
        print(f"TIMED_OUT: no result within --result-timeout {args.result_timeout:g} s; "
              "the goal was canceled")
        return NO_PLAN
    except LocomanError as error:
        return fail(error.message, NO_SERVER)
    except KeyboardInterrupt as stop:
        if planning is not None:
            _cancel(planning)
        return interrupted_code(stop)
    if live:
        print(file=sys.stderr)
    print(describe_result(result, time.monotonic() - began))
    if result.error_code != ErrorCode.SUCCESS:
        return NO_SERVER if result.error_code == ErrorCode.NOT_AVAILABLE else NO_PLAN
    return _write(result, args)


def build_goal(args: argparse.Namespace) -> PlanTask.Goal:
    """A PlanTask goal from the command line: YAML first (string or file), flags on top.
    Raises FieldError (ValueError) with one line that names the field or the file."""
    goal = PlanTask.Goal()
    source, text = "the goal", args.goal
    if args.goal_file:
        source, text = args.goal_file, read_text(args.goal_file, "goal file")
    if text:
        try:
            values = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"{source} is not valid YAML: {yaml_problem(error)}") from error
        set_fields(goal, {} if values is None else values)
    flags = {name: getattr(args, name) for name in (
        "target_support", "object_id", "place_support", "end_effector", "second_object_id",
        "second_place_support", "seed", "max_planning_time", "max_alternatives", "margin")
        if getattr(args, name) is not None}
    if args.task:
        flags["task"] = TASKS[args.task]
    if args.validate:
        flags["validate"] = True
    if args.robustness:
        flags["validate"] = flags["measure_robustness"] = True
    if args.graph:
        flags["include_graph"] = True
    set_fields(goal, flags)
    return goal


def _cancel(planning: GoalHandle) -> None:
    """After Ctrl-C: cancel the goal and wait a little for it to end (a second Ctrl-C stops
    waiting)."""
    print(f"\nlocoman plan: canceling the goal on {planning.name}", file=sys.stderr)
    try:
        result = planning.cancel()
        print("locoman plan: " + (f"the goal ended: {code_name(result.error_code)}" if result
                                  else "the goal did not end within 5 s"), file=sys.stderr)
    except KeyboardInterrupt:
        pass


def _write(result: PlanTask.Result, args: argparse.Namespace) -> int:
    """Write the plan (--output) and the graph (--graph) of a successful result; PLANNED,
    or NO_PLAN when one could be written only elsewhere, or not at all."""
    for path, value, what in ((args.output, result.plan, "plan"),
                              (args.graph, result.graph, "graph")):
        if not path:
            continue
        written, why = save_plan(to_data(value), path)
        if why:
            saved = f"; the {what} is saved in {written}" if written else f"; the {what} is lost"
            return fail(f"{why}{saved}", NO_PLAN)
        print(f"wrote {written}")
    return PLANNED
