"""`locoman`: the command-line client of the locoman nodes, for machines without the ros2 CLI.

    locoman status      check that every endpoint is up and answers
    locoman plan [GOAL] plan a task: GOAL in the YAML syntax of `ros2 action send_goal`,
                        or --goal-file, or flags; --output writes the plan (YAML or JSON)
    locoman scene FILE  print a scene summary; with --png, draw the robot standing in it
    locoman report PLAN --html OUT.html   a plan file's report: 3D replay, plots, graph;
                        --png-dir DIR for the plots as PNG figures
    locoman export PLAN --mcap OUT.mcap   a plan file as a ROS 2 bag (Foxglove, ros2 bag)
    locoman campaign FILE   plan, validate and execute a campaign's tasks one after another
                        (config/campaigns/); --resume continues an interrupted one
    locoman world [--set FILE]  print the executor's world state (YAML), or set it
    locoman validate PLAN [--dispersions N]   a plan file's verdict (the validator node's,
                        or offline when none runs), and how often it holds on N dispersed
                        plants (on a Dask cluster: --scheduler ADDR)
    locoman execute PLAN [--time-scale S]   execute a plan file on the executor; Ctrl-C
                        stops the robot along its path
    locoman batch GOAL... [--seeds N]   plan goal files on a Dask cluster (no nodes needed)

"scene", "report", "export" and "batch" work offline ("report --validate" asks the
validator node); "validate" asks the validator node if it runs (--offline: never);
"status", "plan", "execute", "campaign" and "world" talk to the nodes over ROS 2.

Arguments after --ros-args are ROS arguments (e.g. remappings), as for any ROS 2 program.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from locoman_common.ros.runtime import DEFAULT_NAMESPACE
from locoman_planner.ros import (
    batch_command,
    campaign_command,
    execute_command,
    plan_command,
    report_command,
    scene_command,
    status_command,
    validate_command,
    world_command,
)
from locoman_planner.ros.arguments import WAIT
from locoman_planner.ros.exit_codes import (
    BAD_INPUT,
    BROKEN_PIPE,
    EXIT_CODES,
    Terminated,
    fail,
    interrupted_code,
)


def main(argv: list[str] | None = None) -> int:
    """Run the command line (``argv`` as sys.argv) and return the exit code; a closed
    stdout (``locoman scene ... | head``) ends quietly with 141, as a killed writer would."""
    try:
        code = _main(sys.argv if argv is None else argv)
        sys.stdout.flush()
        return code
    except KeyboardInterrupt as stop:  # before ROS was up
        return interrupted_code(stop)
    except BrokenPipeError:
        # Python flushes stdout again at exit; point it at /dev/null so that no second
        # BrokenPipeError is printed.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return BROKEN_PIPE


def _main(argv: list[str]) -> int:
    try:
        ours = remove_ros_args(argv)[1:]
    except Exception as error:  # rclpy's argument errors have no common base
        print(f"locoman: bad ROS arguments: {str(error).splitlines()[0]}", file=sys.stderr)
        return BAD_INPUT
    args = _parser().parse_args(ours)
    if args.command == "scene":
        return scene_command.scene_command(args)
    if args.command == "export":
        return report_command.export_command(args)
    if args.command == "validate" and validate_command.offline(args):
        return validate_command.validate_command(args)
    if args.command == "batch":
        return batch_command.batch_command(args)
    if args.command == "report" and args.validate != "node":
        return report_command.report_command(args, node_factory=None)
    # Ctrl-C must reach us as KeyboardInterrupt with ROS still up, so that the goal can be
    # canceled: no rclpy signal handler.
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # rclpy's errors for bad --ros-args have no common base
        return fail(f"cannot start ROS: {str(error).splitlines()[0]}", BAD_INPUT, args.command)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        node = Node(f"locoman_cli_{os.getpid()}")
        if args.command == "status":
            return status_command.status_command(node, args)
        if args.command == "plan":
            return plan_command.plan_command(node, args)
        if args.command == "campaign":
            return campaign_command.campaign_command(node, args)
        if args.command == "report":
            return report_command.report_command(args, node_factory=lambda: node)
        if args.command == "world":
            return world_command.world_command(node, args)
        if args.command == "validate":
            return validate_command.validate_command(args, node)
        if args.command == "execute":
            return execute_command.execute_command(node, args)
        return BAD_INPUT
    except KeyboardInterrupt as stop:
        return interrupted_code(stop)
    finally:
        rclpy.try_shutdown()


def _terminate(signum, frame) -> None:
    raise Terminated()


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="locoman", description=__doc__, epilog=EXIT_CODES,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    # --namespace and --timeout may come before or after the command; after it, they are
    # set only when given (SUPPRESS), so that they do not reset what came before it.
    connection = _Parser(add_help=False)
    for target, default in ((parser, True), (connection, False)):
        target.add_argument("--namespace",
                            default=f"/{DEFAULT_NAMESPACE}" if default else argparse.SUPPRESS,
                            help=f"namespace of the locoman nodes (default: /{DEFAULT_NAMESPACE})")
        target.add_argument("--timeout", type=WAIT, default=10.0 if default else argparse.SUPPRESS,
                            help="seconds to wait for each endpoint to appear and to accept a "
                            "goal or answer a call (default: 10)")
    commands = parser.add_subparsers(dest="command", required=True)
    status_command.add_parser(commands, connection)
    plan_command.add_parser(commands, connection)
    scene_command.add_parser(commands)
    report_command.add_parsers(commands, connection)
    campaign_command.add_parser(commands, connection)
    world_command.add_parser(commands, connection)
    validate_command.add_parser(commands, connection)
    execute_command.add_parser(commands, connection)
    batch_command.add_parser(commands)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors are one line (exit status 2 as usual)."""

    def error(self, message: str):
        self.exit(BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


if __name__ == "__main__":
    sys.exit(main())
