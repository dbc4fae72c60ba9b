"""`locoman execute PLAN [--time-scale S]`: execute a plan file on the executor, with its
progress on one line. Ctrl-C (or SIGTERM) stops the robot along its path; the world state
then says where it rests."""

from __future__ import annotations

import argparse
import math
import sys

from locoman_common.errors import ErrorCode, code_name
from locoman_common.ros.durations import seconds
from locoman_planner.ros.client import LocomanClient, LocomanError
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_PLAN, NO_SERVER, PLANNED, fail, interrupted_code
from locoman_planner.ros.report_command import plan_for_nodes

STOP_WAIT = 60.0  # s the robot is given to stop along its path after Ctrl-C


def add_parser(commands, connection) -> None:
    """The `execute` subcommand; ``connection``: the parser of --namespace and --timeout."""
    execute = commands.add_parser(
        "execute", parents=[connection], help="execute a plan file on the executor",
        description="Send a plan file to the executor (/locoman/execute_plan) and show its "
                    "progress; Ctrl-C stops the robot along its path. The plan must start "
                    "where the world state is, in the scene the nodes plan in.",
        epilog="exit codes: 0 executed to its end, 1 the executor stopped it (its error code "
               "and sentence are printed), 2 bad input (an unreadable plan file, one for "
               "another scene, a bad --time-scale), 3 no executor, busy or gone, "
               "130 interrupted (143: SIGTERM), the robot stopped along its path")
    execute.add_argument("plan_file", metavar="PLAN", help="a plan file (locoman plan --output)")
    execute.add_argument("--time-scale", type=float, default=1.0, metavar="S",
                         help="plan seconds per wall second (default 1; the executor's "
                              "max_time_scale bounds it)")
    execute.add_argument("--simulate", action="store_true",
                         help="the simulated robot follows the plan through its dynamics")


def execute_command(node, args: argparse.Namespace) -> int:
    """Execute the plan file; the exit code is as the epilog says."""
    if not 0.0 < args.time_scale <= 1000.0:
        return fail(f"--time-scale {args.time_scale:g} must be in (0, 1000]", BAD_INPUT,
                    "execute")
    client = LocomanClient(node, args.namespace, args.timeout)
    # The executor's scene: its world state says it (no other node is needed).
    plan = plan_for_nodes(args.plan_file, lambda: client.world_state().scene)
    if not plan.ok:
        code = NO_SERVER if plan.code == ErrorCode.NOT_AVAILABLE else BAD_INPUT
        return fail(plan.message, code, "execute")
    duration = seconds(plan.value.trajectory.points[-1].time_from_start) \
        if plan.value.trajectory.points else 0.0
    steps, live, last = len(plan.value.steps), sys.stderr.isatty(), [-math.inf]

    def on_feedback(f) -> None:
        text = (f"executing {f.plan_time:6.2f}/{duration:.2f} s, step {f.step_index + 1}/"
                f"{steps}, latch commands sent {f.latch_commands_sent}")
        if live:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
        elif f.plan_time - last[0] >= 5.0:  # a line per 5 s of plan in a log
            last[0] = f.plan_time
            print(text, file=sys.stderr, flush=True)

    execution, stopped = None, None
    try:
        try:
            execution = client.execute_plan(plan.value, args.time_scale, args.simulate,
                                            on_feedback)
            result = execution.result()
        except KeyboardInterrupt as interrupt:
            stopped = interrupted_code(interrupt)
            if execution is None:
                return stopped
            print("\nlocoman execute: stopping the robot along its path", file=sys.stderr)
            result = execution.cancel(STOP_WAIT)
            if result is None:
                return fail(f"the executor did not stop the robot within {STOP_WAIT:g} s",
                            NO_SERVER, "execute")
    except LocomanError as error:
        return fail(error.message, NO_SERVER, "execute")
    if live:
        print(file=sys.stderr)
    robot = result.world.robot
    where = (f"the robot stands {robot.grounded_end_effector} on {robot.base_support}"
             f"{', holding ' + robot.held_object if robot.held_object else ''} (world "
             f"revision {result.world.revision})")
    if result.error_code == ErrorCode.SUCCESS and result.completed:
        print(f"SUCCESS: executed {duration:.2f} s of motion; {where}; max tracking error "
              f"{result.max_tracking_error:.2g} rad")
    else:
        print(f"{code_name(result.error_code)}: {result.error_message or 'stopped'}")
        print(f"  stopped at {result.plan_time:.2f} of {duration:.2f} s; {where}")
    if stopped is not None:
        return stopped
    if result.error_code != ErrorCode.SUCCESS or not result.completed:
        return NO_SERVER if result.error_code == ErrorCode.NOT_AVAILABLE else NO_PLAN
    return PLANNED
