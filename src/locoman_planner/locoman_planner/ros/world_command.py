"""`locoman world`: the executor's world state, printed or set.

    locoman world                    print the world state now, as YAML
    locoman world --output FILE      write it to FILE (.yaml, .yml or .json)
    locoman world --set FILE.yaml    set it (a world state as `locoman world` prints it)

The world comes from the executor's world_state topic (transient local: the latest one);
--set calls its set_world_state service, which checks the world in full and answers with
the world now, printed (or written with --output) as without --set. Print, edit, set: the
file round-trips (its stamp and revision are the executor's to count, and ignored).
"""

from __future__ import annotations

import argparse
import sys

import yaml
from locoman_msgs.msg import WorldState
from rclpy.node import Node

from locoman_common.errors import ErrorCode, code_name
from locoman_planner.report.timeline import load_data_file
from locoman_planner.ros.client import LocomanClient, LocomanError, Refused
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_PLAN, NO_SERVER, PLANNED, fail
from locoman_planner.ros.fields import FieldError, set_fields, to_data
from locoman_planner.ros.output_files import check_output, write_plan


def add_parser(commands, connection) -> None:
    """The `world` subcommand; ``connection``: the parser of --namespace and --timeout."""
    world = commands.add_parser(
        "world", parents=[connection], help="print the executor's world state, or set it",
        description="Print the executor's world state (the robot's grounding, joints and "
                    "grasp, and every latched pair) as YAML, write it with --output, or set "
                    "it with --set FILE (a world state as this command prints it).")
    world.add_argument("--set", dest="set_file", metavar="FILE.yaml",
                       help="set the world state to this file's (YAML or JSON)")
    world.add_argument("--output", metavar="FILE",
                       help="write the world state to this file (.yaml, .yml or .json)")


def world_command(node: Node, args: argparse.Namespace) -> int:
    """Print, write or set the world state; the exit codes are `locoman`'s."""
    if args.output:
        problem = check_output(args.output)
        if problem:
            return fail(problem, BAD_INPUT, "world")
    client = LocomanClient(node, args.namespace, args.timeout)
    try:
        if not args.set_file:
            return _show(to_data(client.world_state()), args.output, PLANNED, BAD_INPUT)
        data = load_data_file(args.set_file, "world state file", "robot",
                              "locoman world --output FILE")
        if not data.ok:
            return fail(data.message, BAD_INPUT, "world")
        world = WorldState()
        try:
            set_fields(world, data.value)
        except FieldError as error:
            return fail(f"{args.set_file}: {error}", BAD_INPUT, "world")
        return _show(to_data(client.set_world_state(world)), args.output, PLANNED, BAD_INPUT)
    except Refused as error:
        code = NO_SERVER if error.code == ErrorCode.NOT_AVAILABLE else NO_PLAN
        return fail(f"{code_name(error.code)}: {error.message}", code, "world")
    except LocomanError as error:
        return fail(error.message, NO_SERVER, "world")


def _show(data: dict, output: str | None, done: int, bad: int) -> int:
    if not output:
        yaml.dump(data, sys.stdout, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                  sort_keys=False)
        return done
    try:
        write_plan(data, output)
    except OSError as error:
        return fail(f"--output {output}: {error.strerror or error}", bad, "world")
    print(f"locoman world: wrote {output} (revision {data['revision']})")
    return done
