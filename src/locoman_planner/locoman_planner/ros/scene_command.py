"""`locoman scene FILE`: a scene's summary, offline; with --png, the robot drawn standing in
it (in the scene's start pose, or the one the flags give)."""

from __future__ import annotations

import argparse
import math
import sys

from locoman_common.config import ConfigError
from locoman_planner.model.scene import load_scene, start_problem
from locoman_planner.ros.exit_codes import BAD_INPUT, PLANNED, fail
from locoman_planner.view import RobotPose, describe_scene, render_png


def add_parser(commands) -> None:
    """The `scene` subcommand (it needs no connection to the nodes)."""
    scene = commands.add_parser("scene", help="print a scene summary, optionally draw it (PNG)")
    scene.add_argument("file", help="scene YAML, e.g. config/scenes/mosar_demonstrator.yaml")
    scene.add_argument("--png", help="write a picture of the robot in the scene to this file")
    scene.add_argument("--grounded", help="grounded end effector (default: the scene's start)")
    scene.add_argument("--base", help="support it stands on (default: the scene's start)")
    scene.add_argument("--rotation", type=int, choices=(1, 2, 3, 4),
                       help="rotation index on the base support (default: the scene's start)")
    scene.add_argument("--joint", action="append", default=[], metavar="NAME=RAD",
                       help="a joint position in rad; repeat for several (others: the start's)")


def scene_command(args: argparse.Namespace) -> int:
    """Load a scene, print its summary (with the pose asked for, if any), and draw it when
    asked; the exit code is `locoman`'s."""
    try:
        # A start in collision is drawn (to see it) but still reported, as the nodes refuse it.
        scene = load_scene(args.file, check_start=False)
    except (ConfigError, ValueError, OSError) as error:
        # One line, whatever the loader's message spans (YAML errors span several).
        text = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
        return fail(text or repr(error), BAD_INPUT, "scene")
    problem = start_problem(scene)
    if problem:
        print(f"locoman scene: {problem} (the nodes refuse this scene)", file=sys.stderr)
    pose = RobotPose.initial(scene)
    robot = scene.robot
    if args.grounded:
        if args.grounded not in robot.end_effectors:
            return fail(f"{robot.name} has no end effector {args.grounded!r} (it has "
                        f"{', '.join(robot.end_effectors)})", BAD_INPUT, "scene")
        pose.grounded_end_effector = args.grounded
    if args.base:
        if args.base not in scene.supports:
            return fail(f"no support {args.base!r} in {scene.name}", BAD_INPUT, "scene")
        pose.base_support = args.base
    pose.base_rotation_index = args.rotation or pose.base_rotation_index
    for item in args.joint:
        name, _, value = item.partition("=")
        if name not in robot.joint_names:
            return fail(f"{robot.name} has no joint {name!r}", BAD_INPUT, "scene")
        try:
            position = float(value)
        except ValueError:
            position = math.nan
        if not math.isfinite(position):
            return fail(f"--joint {item!r}: the position must be a finite number in "
                        "rad", BAD_INPUT, "scene")
        pose.q[robot.joint_index(name)] = position
    posed = bool(args.grounded or args.base or args.rotation or args.joint)
    print(describe_scene(scene, pose if posed else None, drawn=bool(args.png)))
    if args.png:
        print(f"wrote {render_png(scene, pose, args.png)}")
    return BAD_INPUT if problem else PLANNED
