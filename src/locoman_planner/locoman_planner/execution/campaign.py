"""An assembly campaign: tasks planned, validated and executed one after another, each from
the world state the previous one left, with a log from which an interrupted campaign resumes.

ROS-free: the campaign file, its log and the summary table. ros/campaign_command.py runs a
campaign against the nodes. A campaign file (YAML, see config/campaigns/):

    name: mosar_rearrange
    scene: mosar_demonstrator      # optional: the nodes must plan in this scene
    defaults:                      # optional: each task's options unless it sets its own
      validate: true               # the validation layer checks the plan before it is run
      execute: true                # false: plan (and validate) only; the world stays
      time_scale: 1.0              # plan seconds per wall second when executed
      simulate: false              # true: the joints follow the validator's physics
      goal: {seed: 1}              # PlanTask goal fields under every task's own
    tasks:
      - name: module_4 to client/c1
        goal: {task: 3, object_id: module_4, place_support: client/c1}

A task's goal has no start: it plans from the world state. The log is JSON Lines, appended
to and synced record by record, so that a crash loses at most the record being written.
Times in s.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from locoman_common.config import load_yaml

COMPLETED, FAILED, STOPPED = "completed", "failed", "stopped"  # a task record's outcome


@dataclass(frozen=True)
class CampaignTask:
    """One task: ``goal`` holds PlanTask goal fields (as in config/tasks/, without start)."""
    name: str
    goal: dict[str, Any]
    validate: bool = True
    execute: bool = True
    time_scale: float = 1.0
    simulate: bool = False


@dataclass(frozen=True)
class Campaign:
    name: str
    scene: str  # "" = whatever scene the nodes plan in
    tasks: tuple[CampaignTask, ...]
    file: Path

    @property
    def digest(self) -> str:
        """What the log is checked against on resume: the tasks, their goals and options."""
        # Options at their defaults are left out: a log outlives the options added since.
        defaults = CampaignTask("", {})
        text = json.dumps([{k: v for k, v in asdict(t).items()
                            if k in ("name", "goal") or v != getattr(defaults, k)}
                           for t in self.tasks], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_campaign(path: Path | str) -> Campaign:
    """Read and check a campaign file; ConfigError naming the file and key otherwise. The
    goals' fields are checked against the PlanTask goal by the caller (ROS side)."""
    top = load_yaml(Path(path), "campaign file")
    name = top.string("name")
    scene = top.string("scene", "") if top.has("scene") else ""
    defaults = top.section("defaults", required=False)
    base = {"validate": True, "execute": True, "time_scale": 1.0, "simulate": False}
    base_goal: dict[str, Any] = {}
    if defaults is not None:
        base = _options(defaults, base)
        base_goal = defaults.mapping("goal") if defaults.has("goal") else {}
        defaults.done()
    sections = top.sections("tasks")
    top.done()
    if not sections:
        top.fail("has no task", "tasks")
    tasks, names = [], set()
    for section in sections:
        task_name = section.string("name")
        if task_name in names:
            section.fail(f"{task_name!r} names two tasks; give each its own name", "name")
        names.add(task_name)
        options = _options(section, base)
        goal = {**base_goal, **section.mapping("goal")}
        section.done()
        if "start" in goal:
            section.fail("a campaign task plans from the world state the previous task left: "
                         "remove its start", "goal")
        tasks.append(CampaignTask(task_name, goal, **options))
    return Campaign(name, scene, tuple(tasks), Path(path).resolve())


def _options(section, base: dict[str, Any]) -> dict[str, Any]:
    """validate, execute, simulate and time_scale as ``section`` sets them, else as in
    ``base``."""
    options = {key: section.boolean(key) if section.has(key) else base[key]
               for key in ("validate", "execute", "simulate")}
    options["time_scale"] = (section.number("time_scale", low=0.0, high=1000.0, strict_low=True)
                             if section.has("time_scale") else base["time_scale"])
    return options


@dataclass
class TaskRecord:
    """What became of one task. ``world``: the world state after it (as plain data, a
    WorldState message's fields), or None when it did not execute. Ratios: largest joint
    torque and SI load over their limits along the plan; times: planning (the search, as
    the planner reports it), validation, execution (wall time of the motion), motion (the
    plan's duration); ``max_tracking_error``: rad, when executed with simulate."""
    index: int
    name: str
    outcome: str
    error_code: int = 0
    message: str = ""
    steps: int = 0
    planning_time: float = 0.0
    validation_time: float = 0.0
    execution_time: float = 0.0
    motion_time: float = 0.0
    max_torque_ratio: float = 0.0
    max_wrench_ratio: float = 0.0
    max_tracking_error: float = 0.0
    validated: bool = False
    executed: bool = False
    plan_file: str = ""
    world: dict | None = None
    finished: str = field(default_factory=lambda: _now())


class CampaignLogError(ValueError):
    """A log that does not belong to the campaign, or cannot be read; the message says why."""


class CampaignLog:
    """The campaign's log: one JSON object per line, a "start" event for each run and a
    "task" event per task ended; appended to, never rewritten."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)

    def exists(self) -> bool:
        return self.path.exists() and self.path.stat().st_size > 0

    def read(self, campaign: Campaign) -> list[TaskRecord]:
        """The task records of this campaign's log, oldest first; CampaignLogError when the
        log is another campaign's, or the campaign's tasks changed since it was written. A
        last line cut short (a crash while writing it) is ignored."""
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as error:
            raise CampaignLogError(f"cannot read the log {self.path}: {error}") from error
        events = []
        for number, line in enumerate(lines, start=1):
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                if number == len(lines):
                    break  # cut short while it was written: that task is done again
                raise CampaignLogError(f"{self.path}: line {number} is not a log record; "
                                       "is it a campaign log?") from None
        starts = [e for e in events if isinstance(e, dict) and e.get("event") == "start"]
        if not starts:
            raise CampaignLogError(f"{self.path} is not a campaign log (no start record).")
        first = starts[0]
        if first.get("campaign") != campaign.name or first.get("digest") != campaign.digest:
            raise CampaignLogError(
                f"{self.path} is the log of campaign {first.get('campaign')!r} with other "
                f"tasks (digest {first.get('digest')}, this file's {campaign.digest}): the "
                "campaign file changed since, or it is another's log. Resume with the file "
                "it was written for, or start anew with another --log.")
        known = {f.name for f in TaskRecord.__dataclass_fields__.values()}
        try:
            return [TaskRecord(**{k: v for k, v in e.items() if k in known})
                    for e in events if isinstance(e, dict) and e.get("event") == "task"]
        except TypeError as error:
            raise CampaignLogError(f"{self.path}: a task record is incomplete ({error}).") \
                from None

    def start(self, campaign: Campaign, first_task: int) -> None:
        self._append({"event": "start", "campaign": campaign.name, "digest": campaign.digest,
                      "file": str(campaign.file), "tasks": len(campaign.tasks),
                      "from_task": first_task, "time": _now()})

    def append(self, record: TaskRecord) -> None:
        self._append({"event": "task", **asdict(record)})

    def _append(self, event: dict) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(event) + "\n")
            f.flush()
            os.fsync(f.fileno())


def resume_point(campaign: Campaign, records: list[TaskRecord]) -> int:
    """The index of the first task to run: after the longest run of tasks, from the first,
    whose latest record says completed."""
    latest = {r.index: r for r in records}
    index = 0
    while index < len(campaign.tasks) and index in latest \
            and latest[index].outcome == COMPLETED:
        index += 1
    return index


def last_world(records: list[TaskRecord]) -> dict | None:
    """The world state the latest execution in the log left (a task stopped mid-motion
    included): where the robot and the objects must be for the campaign to go on."""
    for record in reversed(records):
        if record.world is not None:
            return record.world
    return None


COLUMNS = ("#", "task", "outcome", "steps", "plan s", "valid. s", "exec s", "motion s",
           "torque", "SI load")


def summary_table(campaign: Campaign, records: list[TaskRecord]) -> str:
    """One row per task (its latest record; tasks not reached are "not run"): outcome,
    steps, planning, validation and execution time, the plan's duration, and the largest
    joint torque and SI load over their limits (the margins: 1.000 or below is within)."""
    latest = {r.index: r for r in records}
    rows = []
    for index, task in enumerate(campaign.tasks):
        r = latest.get(index)
        if r is None:
            rows.append((str(index + 1), task.name, "not run", "", "", "", "", "", "", ""))
            continue
        outcome = r.outcome if r.outcome == COMPLETED or not r.message else \
            f"{r.outcome}: {r.message}"
        rows.append((str(index + 1), task.name, outcome, str(r.steps) if r.steps else "",
                     f"{r.planning_time:.1f}", f"{r.validation_time:.1f}" if r.validated else "",
                     f"{r.execution_time:.1f}" if r.executed else "",
                     f"{r.motion_time:.1f}" if r.steps else "",
                     _ratio(r.max_torque_ratio) if r.steps else "",
                     _ratio(r.max_wrench_ratio) if r.steps else ""))
    done = [latest[i] for i in range(len(campaign.tasks))
            if i in latest and latest[i].outcome == COMPLETED]
    rows.append(("", "total", f"{len(done)}/{len(campaign.tasks)} completed",
                 str(sum(r.steps for r in done)), f"{sum(r.planning_time for r in done):.1f}",
                 f"{sum(r.validation_time for r in done):.1f}",
                 f"{sum(r.execution_time for r in done):.1f}",
                 f"{sum(r.motion_time for r in done):.1f}",
                 _ratio(max((r.max_torque_ratio for r in done), default=0.0)),
                 _ratio(max((r.max_wrench_ratio for r in done), default=0.0))))
    # The outcome column is the last free-text one: wide messages wrap the row, not the table.
    widths = [max(len(COLUMNS[i]), *(len(row[i]) for row in rows if i != 2 or len(row[i]) < 40))
              for i in range(len(COLUMNS))]
    numeric = set(range(3, len(COLUMNS))) | {0}

    def line(cells) -> str:
        return "  ".join(c.rjust(w) if i in numeric else c.ljust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    rule = "  ".join("-" * w for w in widths)
    body = [line(row) for row in rows[:-1]]
    return "\n".join([line(COLUMNS), rule, *body, rule, line(rows[-1]),
                      "torque, SI load: the largest joint torque and SI load over their limits "
                      "along the plan (within the limits at 1.000 or below)."])


def _ratio(value: float) -> str:
    """A ratio to its limit, 3 decimals; 4 where 3 would round it onto the limit (0.9998 is
    within, 1.0004 is not)."""
    text = f"{value:.3f}"
    return f"{value:.4f}" if text == "1.000" and value != 1.0 else text


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")
