"""`locoman batch`: independent goal files planned on a Dask cluster with the ROS-free core.

    locoman batch GOAL_FILE... [--seeds N] [--scene FILE] [--scheduler ADDR] [--out DIR]
                               [--validate] [--dispersions N]

Each (goal file, seed) is one task on a worker: a fresh TaskPlanner (default options, no
nodes) in the goal's scene (its first line "# scene: <file>", or --scene, else the
demonstrator), the scene's files sent with the work. A plan depends only on its goal and
seed, so the same goals give the same plans on 1 worker or 4. Each plan is written to
DIR/<goal>_seed<S>.yaml; the summary table has one row per (goal, seed).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import yaml
from locoman_msgs.action import PlanTask

from locoman_common.cluster import close_client, open_client
from locoman_common.errors import code_name
from locoman_common.ros.parameters import resolve_config_path
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskOptions, TaskPlanner
from locoman_planner.model.scene import load_scene
from locoman_planner.ros.conversions import plan_msg, task_goal_from_msg
from locoman_planner.ros.exit_codes import BAD_INPUT, NO_PLAN, NO_SERVER, PLANNED, fail
from locoman_planner.ros.fields import FieldError, set_fields, to_data
from locoman_planner.ros.output_files import save_plan
from locoman_planner.ros.report_command import validator_options
from locoman_validator.dispersion import DispersionOptions
from locoman_validator.node import plan_input_from_msg
from locoman_validator.simulate import ValidationOptions, Validator
from locoman_validator.study import SceneFiles, run_study

SCENE_LINE = "# scene:"
DEFAULT_SCENE = "config/scenes/mosar_demonstrator.yaml"

_SCENES: dict[str, object] = {}  # a worker's scenes, by their files' key


def add_parser(commands) -> None:
    batch = commands.add_parser(
        "batch", help="plan goal files on a Dask cluster (no nodes needed)",
        description="Plan each goal file (PlanTask goal YAML) for each seed on a Dask "
                    "cluster with the core planner, write each plan, and print a table: "
                    "outcome, time, steps, cost, validation, dispersion pass rate.")
    batch.add_argument("goal_files", nargs="+", metavar="GOAL_FILE")
    batch.add_argument("--seeds", type=int, default=0, metavar="N",
                       help="plan each goal with seeds 1..N (default: the goal's own seed)")
    batch.add_argument("--scene", metavar="FILE", help="the scene of every goal (default: "
                       "the goal file's '# scene:' line, else the demonstrator)")
    batch.add_argument("--out", metavar="DIR", default="batch_out",
                       help="where the plans go (default batch_out)")
    batch.add_argument("--validate", action="store_true", help="validate each plan")
    batch.add_argument("--dispersions", type=int, default=0, metavar="N",
                       help="with --validate: also a study of N dispersed plants per plan")
    batch.add_argument("--scheduler", default="", metavar="ADDR",
                       help="a Dask scheduler (default: a cluster on this machine)")
    batch.add_argument("--workers", type=int, default=0, metavar="N",
                       help="workers of the cluster on this machine (default: one per core)")
    batch.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                       help="seconds to wait for --scheduler to answer (default 10)")


def batch_command(args) -> int:
    if args.seeds < 0 or args.dispersions < 0 or args.workers < 0:
        return fail("--seeds, --dispersions and --workers must be >= 0", BAD_INPUT, "batch")
    jobs = []
    for path in args.goal_files:
        goal = _read_goal(path)
        if isinstance(goal, str):
            return fail(goal, BAD_INPUT, "batch")
        scene = Path(args.scene) if args.scene else _scene_of(path)
        try:
            files = SceneFiles.of(load_scene(scene, check_start=False))
        except Exception as error:  # a scene file's errors are ConfigError or OSError
            return fail(f"{path}: its scene {scene}: {error}", BAD_INPUT, "batch")
        seeds = range(1, args.seeds + 1) if args.seeds else [None]
        jobs += [(path, files, goal, seed) for seed in seeds]
    options = validator_options() if args.validate else None
    if options is not None and not options.ok:
        return fail(options.message, BAD_INPUT, "batch")
    validation = options.value if options is not None else None
    client = open_client(args.scheduler, args.connect_timeout, args.workers)
    if not client.ok:
        return fail(client.message, NO_SERVER, "batch")
    try:
        futures = [client.value.submit(plan_goal, files, goal, seed, validation,
                                       args.dispersions, pure=False)
                   for _, files, goal, seed in jobs]
        rows = [future.result() for future in futures]
    finally:
        close_client(client.value)
    os.makedirs(args.out, exist_ok=True)
    print(f"{'goal':24} {'seed':>4} {'outcome':22} {'time [s]':>8} {'steps':>5} {'cost':>8} "
          f"{'validation':>10} {'dispersions':>11}  plan")
    planned = 0
    for (path, _, goal, seed), row in zip(jobs, rows):
        name = Path(path).stem
        written = ""
        if row["plan"] is not None:
            planned += 1
            written, _ = save_plan(row["plan"], os.path.join(
                args.out, f"{name}_seed{row['seed']}.yaml"))
        valid = "-" if row["valid"] is None else ("valid" if row["valid"] else "invalid")
        rate = "-" if row["pass_rate"] is None else f"{100 * row['pass_rate']:.1f} %"
        print(f"{name:24} {row['seed']:>4} {row['outcome']:22} {row['time']:8.2f} "
              f"{row['steps']:>5} {row['cost']:8.3f} {valid:>10} {rate:>11}  {written}")
        if row["plan"] is None:
            print(f"  {row['message']}", file=sys.stderr)
    return PLANNED if planned == len(jobs) else NO_PLAN


def plan_goal(files: SceneFiles, goal_data: dict, seed: int | None,
              validation: ValidationOptions | None, dispersions: int) -> dict:
    """A worker's task: one goal planned by the core (and validated, and its dispersion
    study run here, if asked); the summary row and the plan as plain data."""
    if files.key not in _SCENES:
        _SCENES[files.key] = load_scene(files.materialize(), check_start=False)
    scene = _SCENES[files.key]
    goal = PlanTask.Goal()
    set_fields(goal, goal_data)
    if seed is not None:
        goal.seed = seed
    row = {"seed": int(goal.seed), "plan": None, "time": 0.0, "steps": 0, "cost": 0.0,
           "valid": None, "pass_rate": None}
    task = task_goal_from_msg(scene, goal)
    if not task.ok:
        row.update(outcome=code_name(task.code), message=task.message)
        return row
    planner = TaskPlanner(scene, TaskOptions())
    began = time.monotonic()
    outcome = planner.plan(task.value, Progress(task.value.max_planning_time
                                                or planner.options.max_planning_time))
    row["time"] = time.monotonic() - began
    row.update(outcome=code_name(outcome.code), message=outcome.message)
    if not outcome.ok:
        return row
    plan = outcome.value.plan
    message = plan_msg(scene, plan)
    row.update(plan=to_data(message), steps=plan.walking_steps(), cost=float(plan.cost))
    if validation is not None:
        plan_input = plan_input_from_msg(scene, message, validation.max_points, world=None)
        if plan_input.ok:
            validator = Validator(scene, validation)
            verdict = validator.validate(plan_input.value)
            row["valid"] = verdict.ok and verdict.value.valid
            if dispersions:
                study = run_study(validator, plan_input.value, DispersionOptions(), dispersions,
                                  int(goal.seed))
                row["pass_rate"] = study.value.pass_rate if study.ok else None
    return row


def _read_goal(path: str) -> dict | str:
    """The goal file's fields (checked against PlanTask.Goal), or why not."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
        set_fields(PlanTask.Goal(), data)
    except (OSError, yaml.YAMLError) as error:
        return f"{path}: {error}"
    except FieldError as error:
        return f"{path}: {error}"
    if not isinstance(data, dict):
        return f"{path}: a goal file is a mapping of PlanTask goal fields"
    return data


def _scene_of(path: str) -> Path:
    """The scene a goal file names on its first line, else the demonstrator."""
    with open(path) as f:
        first = f.readline()
    name = first[len(SCENE_LINE):].split()[0] if first.startswith(SCENE_LINE) else DEFAULT_SCENE
    return Path(resolve_config_path(name))

