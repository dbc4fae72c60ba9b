"""What `locoman campaign` shows while it runs: the campaign's and the task's progress bars
on stderr (redrawn in place on a terminal; elsewhere a line as each phase starts), and the
line that stays for each task as it ends."""

from __future__ import annotations

import sys

from locoman_common.errors import code_name
from locoman_planner.execution.campaign import COMPLETED, TaskRecord


class ProgressBars:
    """Two progress lines on stderr: the campaign's and the task's (redrawn in place on a
    terminal; elsewhere a line per phase)."""

    WIDTH = 24

    def __init__(self, total: int) -> None:
        self.total, self.live, self.drawn = total, sys.stderr.isatty(), False
        self.lines, self.phase = ("", ""), ""

    @classmethod
    def bar(cls, fraction: float) -> str:
        filled = int(round(max(0.0, min(1.0, fraction)) * cls.WIDTH))
        return "#" * filled + "-" * (cls.WIDTH - filled)

    def show(self, done: int, index: int, name: str, phase: str, fraction: float) -> None:
        top = (f"campaign [{self.bar((done + fraction) / self.total)}] "
               f"{done}/{self.total} tasks done")
        task = f"task {index + 1}/{self.total} {name}: [{self.bar(fraction)}] {phase}"
        if self.live:
            self.lines = (top, task)
            self._draw()
        elif phase.split()[0] != self.phase:  # elsewhere, a line as each phase starts
            print(f"task {index + 1}/{self.total} {name}: {phase}", file=sys.stderr, flush=True)
        self.phase = phase.split()[0]

    def say(self, text: str) -> None:
        """A line that stays (above the bars on a terminal)."""
        sys.stdout.flush()
        self.clear()
        print(text, file=sys.stderr, flush=True)
        if self.live and self.lines[0]:
            self._draw()

    def clear(self) -> None:
        if self.drawn:
            sys.stderr.write("\r\x1b[2K\n\x1b[2K\x1b[1A\r")
            sys.stderr.flush()
            self.drawn = False

    def _draw(self) -> None:
        top, task = self.lines
        sys.stderr.write(f"\r\x1b[2K{top[:160]}\n\x1b[2K{task[:160]}\x1b[1A\r")
        sys.stderr.flush()
        self.drawn = True


def record_line(record: TaskRecord, total: int) -> str:
    head = f"task {record.index + 1}/{total} {record.name}: {record.outcome}"
    if record.outcome != COMPLETED:
        return f"{head}: {code_name(record.error_code)}: {record.message}"
    parts = [f"{record.steps} steps", f"planned in {record.planning_time:.1f} s"]
    if record.validated:
        parts.append(f"validated in {record.validation_time:.1f} s")
    if record.executed:
        parts.append(f"{record.motion_time:.1f} s of motion executed in "
                     f"{record.execution_time:.1f} s")
    return f"{head} ({', '.join(parts)})"
