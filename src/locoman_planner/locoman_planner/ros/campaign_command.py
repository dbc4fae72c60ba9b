"""`locoman campaign FILE`: run an assembly campaign against the nodes, task after task.

Each task is planned (/locoman/plan_task, from the world state), validated when asked (the
goal's validate), executed (/locoman/execute_plan), and logged; the next one plans from the
world its execution left. The first failure ends the campaign. Ctrl-C stops it cleanly: a
plan being made is canceled, a motion under way is finished first (a second Ctrl-C, or
SIGTERM, stops the robot along its path at once). `--resume` continues from the log after
its last completed task, checking first that the world is where that task left it.
The campaign file, the log and the summary are execution/campaign.py's.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import time
from pathlib import Path

from locoman_msgs.action import PlanTask
from locoman_msgs.msg import WorldState

from locoman_common.config import ConfigError
from locoman_common.errors import ErrorCode
from locoman_common.ros.durations import seconds
from locoman_planner.execution.campaign import (
    COMPLETED,
    FAILED,
    STOPPED,
    Campaign,
    CampaignLog,
    CampaignLogError,
    TaskRecord,
    last_world,
    load_campaign,
    resume_point,
    summary_table,
)
from locoman_planner.ros.campaign_progress import ProgressBars, record_line
from locoman_planner.ros.client import LocomanClient, LocomanError, Refused, TimedOut
from locoman_planner.ros.exit_codes import (
    BAD_INPUT,
    INTERRUPTED,
    NO_PLAN,
    NO_SERVER,
    PLANNED,
    TERMINATED,
    fail,
    interrupted_code,
)
from locoman_planner.ros.fields import set_fields, to_data
from locoman_planner.ros.output_files import save_plan

# Exit codes: `locoman`'s (ros/exit_codes.py), for a campaign.
DONE, TASK_FAILED = PLANNED, NO_PLAN
EXIT_CODES = """exit codes:
  0    every task completed (or the log says they had)
  1    a task failed (planning, validation or execution): its sentence is printed and
       logged; fix the cause and run again with --resume
  2    bad input: the campaign file (named key), a goal field, the log, a scene mismatch
  3    a node is missing, busy or went away (start them: scripts/launch.sh)
  130  interrupted by Ctrl-C (143: SIGTERM); the log says where: continue with --resume"""


def add_parser(commands, connection) -> None:
    campaign = commands.add_parser(
        "campaign", parents=[connection], help="run an assembly campaign: tasks in order",
        description="Plan, validate and execute a campaign's tasks one after another, each "
        "from the world state the previous one left, with a progress bar per task and for "
        "the campaign, a log to resume from, and a summary table at the end. Ctrl-C stops "
        "after the current motion (a plan being made is canceled); a second Ctrl-C stops "
        "the robot at once.", epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    campaign.add_argument("file", help="campaign YAML, e.g. config/campaigns/mosar_rearrange.yaml")
    campaign.add_argument("--log", metavar="FILE",
                          help="the campaign's log (JSON Lines; default: "
                          "out/campaigns/<name>.jsonl)")
    campaign.add_argument("--resume", action="store_true",
                          help="continue the campaign of --log after its last completed task")
    campaign.add_argument("--time-scale", type=float, metavar="X",
                          help="execute every task at this time scale (plan s per wall s; "
                          "the executor's max_time_scale bounds it)")
    campaign.add_argument("--plans", metavar="DIR",
                          help="write each task's plan to DIR/NN_<task>.yaml (for locoman "
                          "report)")


class _Stop:
    """Ctrl-C once: stop after the current motion. Twice: stop now (SIGTERM stops now too:
    ros/cli.py raises Terminated for it)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = signal.signal(signal.SIGINT, self._on_interrupt)

    def _on_interrupt(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\nlocoman campaign: stopping after the current motion (Ctrl-C again to stop "
              "the robot now)", file=sys.stderr, flush=True)

    def restore(self) -> None:
        signal.signal(signal.SIGINT, self._previous)


def campaign_command(node, args) -> int:
    """Run (or resume) the campaign of ``args.file``; the exit code is one of EXIT_CODES."""
    try:
        campaign = load_campaign(args.file)
        goals = []
        for task in campaign.tasks:
            goal = PlanTask.Goal()
            try:
                set_fields(goal, task.goal)
            except ValueError as error:
                raise ConfigError(f"{campaign.file}: task {task.name!r}: {error}") from None
            goal.validate = task.validate
            goals.append(goal)
    except ConfigError as error:
        return fail(str(error), BAD_INPUT, "campaign")
    if args.time_scale is not None and not 0.0 < args.time_scale <= 1000.0:
        return fail(f"--time-scale {args.time_scale:g} must be in (0, 1000]", BAD_INPUT,
                    "campaign")
    log = CampaignLog(args.log or Path("out") / "campaigns" / f"{campaign.name}.jsonl")
    records: list[TaskRecord] = []
    if log.exists():
        if not args.resume:
            return fail(f"the log {log.path} exists from an earlier run: continue it with "
                        "--resume, or give another --log (or remove it) to start anew",
                        BAD_INPUT, "campaign")
        try:
            records = log.read(campaign)
        except CampaignLogError as error:
            return fail(str(error), BAD_INPUT, "campaign")
    elif args.resume:
        print(f"locoman campaign: no log at {log.path}: starting from the first task",
              file=sys.stderr)
    first = resume_point(campaign, records)
    if first == len(campaign.tasks):
        print(f"campaign {campaign.name}: every task was completed already (log {log.path})")
        print(summary_table(campaign, records))
        return DONE
    runner = _Runner(node, args, campaign, goals, log, records)
    problem, code = runner.check_nodes(first)
    if problem:
        return fail(problem, code, "campaign")
    stop = _Stop()
    try:
        return runner.run(first, stop)
    finally:
        stop.restore()


class _Runner:
    """The campaign's loop, and its talk with the nodes."""

    def __init__(self, node, args, campaign: Campaign, goals: list, log: CampaignLog,
                 records: list[TaskRecord]) -> None:
        self.node, self.args, self.campaign, self.goals = node, args, campaign, goals
        self.log, self.records = log, records
        self.client = LocomanClient(node, args.namespace, args.timeout)
        self.bars = ProgressBars(len(campaign.tasks))
        self.world = None  # the latest WorldState message from the executor
        self.plan = None  # the plan of the task being run
        self.interrupted = 0  # INTERRUPTED or TERMINATED once a task was stopped at once

    # --- before the first task ----------------------------------------------------------

    def check_nodes(self, first: int) -> tuple[str, int]:
        """("", 0) when the nodes plan in the campaign's scene and the world is where the
        log's last completed task left it (restored when the executor started afresh);
        else (why, exit code)."""
        try:
            planned_in = self.client.get_scene().scene
        except LocomanError as error:
            return error.message, NO_SERVER
        if self.campaign.scene and planned_in != self.campaign.scene:
            return (f"the nodes plan in scene {planned_in!r}; campaign {self.campaign.name!r} "
                    f"is for {self.campaign.scene!r}: start them on its scene file (scripts/"
                    f"launch.sh -p scene_file:=config/scenes/{self.campaign.scene}.yaml)",
                    BAD_INPUT)
        logged = last_world(self.records)
        if not any(t.execute for t in self.campaign.tasks[first:]) and logged is None:
            return "", 0
        try:
            self.world = self.client.world_state()
        except LocomanError as error:
            return error.message, NO_SERVER
        if logged is None:
            return "", 0
        return self._check_world(logged, first)

    def _check_world(self, logged: dict, first: int) -> tuple[str, int]:
        expected = WorldState()
        try:
            set_fields(expected, logged)
        except ValueError as error:
            return f"{self.log.path}: the last task's world state cannot be read: {error}", \
                BAD_INPUT
        difference = _world_difference(self.world, expected)
        if not difference:
            return "", 0
        if int(self.world.revision) != 0:
            return (f"the world is not where the log's last motion left it: {difference} "
                    "Something moved the robot or an object since; set the world state as "
                    "it is (locoman world --set) and resume, or start a new log.", BAD_INPUT)
        # A fresh executor (revision 0) has the scene file's world: the log's is restored.
        try:
            self.world = self.client.set_world_state(expected)
        except Refused as error:
            return f"the executor refused the logged world state: {error.message}", BAD_INPUT
        except LocomanError as error:
            return f"cannot restore the logged world state: {error.message}", NO_SERVER
        self.bars.say("locoman campaign: the executor had started afresh; the world state "
                      "the log's last motion left is restored")
        return "", 0

    # --- the tasks ------------------------------------------------------------------------

    def run(self, first: int, stop: _Stop) -> int:
        campaign = self.campaign
        self.log.start(campaign, first)
        began = time.monotonic()
        code = DONE
        try:
            for index in range(first, len(campaign.tasks)):
                record = self._task(index, stop)
                self.log.append(record)
                self.records.append(record)
                self.bars.say(record_line(record, len(campaign.tasks)))
                if record.outcome == FAILED:
                    code = NO_SERVER if record.error_code == ErrorCode.NOT_AVAILABLE \
                        else TASK_FAILED
                    break
                if record.outcome == STOPPED or stop.requested:
                    code = self.interrupted or INTERRUPTED
                    break
        except KeyboardInterrupt as interrupt:  # between two tasks' records
            code = interrupted_code(interrupt)
        self.bars.clear()
        done = sum(1 for r in {r.index: r for r in self.records}.values()
                   if r.outcome == COMPLETED)
        print(f"campaign {campaign.name}: {done} of {len(campaign.tasks)} tasks completed "
              f"({time.monotonic() - began:.1f} s this run; log {self.log.path})")
        print(summary_table(campaign, self.records))
        if code in (INTERRUPTED, TERMINATED):
            print(f"locoman campaign: stopped; continue with: locoman campaign "
                  f"{self.args.file} --resume" + (f" --log {self.args.log}" if self.args.log
                                                   else ""), file=sys.stderr)
        return code

    def _task(self, index: int, stop: _Stop) -> TaskRecord:
        """Plan, validate and execute task ``index``; its record, whatever happens (an
        interrupt while planning cancels the plan, while executing stops the robot: the
        record says so, STOPPED)."""
        task = self.campaign.tasks[index]
        record = TaskRecord(index, task.name, FAILED)
        done = sum(1 for r in {r.index: r for r in self.records}.values()
                   if r.outcome == COMPLETED and r.index < index)

        def show(phase: str, fraction: float = 0.0) -> None:
            self.bars.show(done, index, task.name, phase, fraction)

        if not self._plan(index, record, stop, show):
            return record
        if not task.execute:
            record.outcome = COMPLETED
            return record
        self._execute(index, record, show)
        return record

    def _plan(self, index: int, record: TaskRecord, stop: _Stop, show) -> bool:
        show("planning")
        planning = None
        try:
            if self.world is not None and not self._planner_caught_up():
                return self._failed(record, ErrorCode.TIMED_OUT,
                                    f"the planner did not take up the world state of revision "
                                    f"{self.world.revision} within {self.args.timeout:g} s")
            planning = self.client.plan_task(
                self.goals[index], lambda f: show(f"{f.stage} ({f.elapsed:.1f} s)"))
            result = planning.result(cancel_when=lambda: stop.requested)
        except KeyboardInterrupt as interrupt:
            self._interrupt(interrupt)
            result = planning.cancel(10.0) if planning is not None else None
            if result is None:
                return self._failed(record, ErrorCode.TIMED_OUT,
                                    f"{planning.name} did not end the canceled goal in 10 s")
        except LocomanError as error:
            return self._failed(record, error.code, error.message)
        record.planning_time = float(result.planning_time)
        record.validation_time = float(result.validation_time)
        if result.error_code == ErrorCode.CANCELED and (stop.requested or self.interrupted):
            record.outcome, record.error_code = STOPPED, int(ErrorCode.CANCELED)
            record.message = "planning was canceled (interrupted)"
            return False
        if result.error_code != ErrorCode.SUCCESS:
            return self._failed(record, result.error_code, result.error_message)
        plan = result.plan
        record.steps = len(plan.steps)
        record.motion_time = seconds(plan.trajectory.points[-1].time_from_start)
        record.max_torque_ratio = float(plan.max_torque_ratio)
        record.max_wrench_ratio = float(plan.max_wrench_ratio)
        record.validated = bool(self.goals[index].validate)
        self.plan = plan
        if self.args.plans:
            self._write_plan(index, record)
        return True

    def _planner_caught_up(self) -> bool:
        """Whether the planner plans from the executor's latest world state (its revision),
        waiting up to the client's timeout: it takes a reconfiguration's world up in seconds
        (it builds the new assembly's model), and a goal sent before would plan from the
        world before."""
        deadline = time.monotonic() + self.args.timeout
        while int(self.client.get_scene().world.revision) < int(self.world.revision):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.1)
        return True

    def _write_plan(self, index: int, record: TaskRecord) -> None:
        slug = re.sub(r"[^A-Za-z0-9]+", "_", record.name).strip("_") or "task"
        os.makedirs(self.args.plans, exist_ok=True)
        written, why = save_plan(to_data(self.plan), os.path.join(
            self.args.plans, f"{index + 1:02d}_{slug}.yaml"))
        record.plan_file = written
        if why:
            self.bars.say(f"locoman campaign: {why}" + (f"; written to {written}" if written
                                                        else ""))

    def _execute(self, index: int, record: TaskRecord, show) -> None:
        task = self.campaign.tasks[index]
        scale = self.args.time_scale if self.args.time_scale is not None else task.time_scale
        duration = max(record.motion_time, 1e-9)
        show(f"executing ({record.motion_time:.1f} s of motion, time scale {scale:g})", 0.0)

        def on_feedback(f) -> None:
            show(f"executing {f.plan_time:5.1f}/{duration:.1f} s, step "
                 f"{f.step_index + 1}/{record.steps}", f.plan_time / duration)

        began, execution = time.monotonic(), None
        try:
            execution = self.client.execute_plan(self.plan, scale, task.simulate, on_feedback)
            try:
                result = execution.result()
            except KeyboardInterrupt as interrupt:
                # Stop the robot now, along its path; the world state says where it rests.
                self._interrupt(interrupt)
                self.bars.say("locoman campaign: stopping the robot")
                result = execution.cancel(60.0)
                if result is None:
                    raise TimedOut(ErrorCode.TIMED_OUT, "the executor did not stop the robot "
                                   "within 60 s") from None
        except LocomanError as error:
            record.execution_time = time.monotonic() - began
            self._failed(record, error.code, "the executor went away during the motion"
                         if error.code == ErrorCode.NOT_AVAILABLE and execution is not None
                         else f"the executor: {error.message}")
            return
        record.execution_time = time.monotonic() - began
        self._executed(record, result)
        if self.interrupted and not result.completed:
            record.outcome = STOPPED
            record.message = (f"the robot was stopped at {result.plan_time:.2f} "
                              f"s of {duration:.2f} s")

    def _interrupt(self, interrupt: KeyboardInterrupt) -> None:
        self.interrupted = interrupted_code(interrupt)

    def _executed(self, record: TaskRecord, result) -> None:
        record.executed = True
        record.max_tracking_error = float(result.max_tracking_error)
        record.world = to_data(result.world)
        self.world = result.world
        if result.error_code == ErrorCode.SUCCESS and result.completed:
            record.outcome, record.error_code, record.message = COMPLETED, 0, ""
        else:
            self._failed(record, result.error_code, result.error_message)

    @staticmethod
    def _failed(record: TaskRecord, code, message: str) -> bool:
        record.outcome, record.error_code, record.message = FAILED, int(code), message
        return False


def _world_difference(now, expected) -> str:
    """How the world state message ``now`` differs from ``expected`` (a sentence, "" if
    alike): the robot's assembly and parked modules, grounding, grasp, joints and every
    latched pair."""
    def pairs(w):
        return sorted((latch.interface_a, latch.interface_b, int(latch.rotation_index))
                      for latch in w.latches)

    if now.scene != expected.scene:
        return f"the world is of scene {now.scene!r}, the log's of {expected.scene!r}."
    parked = [sorted((p.module, p.latched_to.interface_b) for p in w.parked_modules)
              for w in (now, expected)]
    if (now.assembly, parked[0]) != (expected.assembly, parked[1]):
        return (f"the robot is assembly {now.assembly!r} with {parked[0] or 'no'} parked "
                f"modules; the log has {expected.assembly!r} with {parked[1] or 'no'}.")
    a, b = now.robot, expected.robot
    if (a.grounded_end_effector, a.base_support, int(a.base_rotation_index), a.held_object) != \
            (b.grounded_end_effector, b.base_support, int(b.base_rotation_index), b.held_object):
        return (f"the robot stands {a.grounded_end_effector} on {a.base_support} holding "
                f"{a.held_object or 'nothing'}; the log has {b.grounded_end_effector} on "
                f"{b.base_support} holding {b.held_object or 'nothing'}.")
    if pairs(now) != pairs(expected):
        extra = sorted(set(pairs(now)) - set(pairs(expected)))
        missing = sorted(set(pairs(expected)) - set(pairs(now)))
        return f"latched now but not in the log: {extra}; in the log but not now: {missing}."
    gap = max((abs(x - y) for x, y in zip(a.joint_state.position, b.joint_state.position)),
              default=0.0)
    if list(a.joint_state.name) != list(b.joint_state.name) or gap > 1e-6:
        return f"the joints are {gap:.3g} rad from the log's."
    return ""

