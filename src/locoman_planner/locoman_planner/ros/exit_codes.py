"""The exit codes of `locoman`, shared by its commands, and the one line a failing command
prints on stderr."""

from __future__ import annotations

import sys

# Exit codes, distinct so that scripts can tell what happened.
PLANNED = 0       # plan found (status: every endpoint answered; scene: done)
NO_PLAN = 1       # the planner answered without a plan (its error code is printed), the
#                   --result-timeout ran out, or the plan could not be written to --output
BAD_INPUT = 2     # the command line, the goal or a file is wrong (nothing was sent)
NO_SERVER = 3     # no server, busy (goal rejected), gone while planning, or NOT_AVAILABLE
INTERRUPTED = 130  # Ctrl-C (the goal is canceled)
TERMINATED = 143   # SIGTERM (the goal is canceled)
BROKEN_PIPE = 141  # stdout closed by the reader (e.g. `| head`), as a writer killed by SIGPIPE
EXIT_CODES = f"""exit codes:
  {PLANNED}    plan found; status: every endpoint answered; scene: done
  {NO_PLAN}    no plan: the planner's error code and sentence are printed (also: TIMED_OUT
       after --result-timeout, the goal canceled; or the plan could not be written to
       --output, then it is saved in the temporary directory and the line says where)
  {BAD_INPUT}    bad input: an argument, a goal field (named), an unreadable or non-UTF-8
       file, an --output that cannot be written; nothing was sent
  {NO_SERVER}    no server within --timeout, busy (the goal was rejected: one goal at a time),
       the server went away while planning, or it answered NOT_AVAILABLE (a node it needs
       is missing, or it is shutting down); status: an endpoint did not answer.
       Start the nodes, or try again later
  {INTERRUPTED}  interrupted (Ctrl-C; {TERMINATED} for SIGTERM); the goal is canceled
  {BROKEN_PIPE}  the output's reader went away (e.g. `locoman scene FILE | head`)"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C is (the goal is canceled), with its own exit code."""


def interrupted_code(stop: KeyboardInterrupt) -> int:
    """The exit code of a command stopped by Ctrl-C (INTERRUPTED) or SIGTERM (TERMINATED)."""
    return TERMINATED if isinstance(stop, Terminated) else INTERRUPTED


def fail(message: str, code: int, command: str = "plan") -> int:
    """Print ``locoman COMMAND: message`` on stderr and return ``code`` (the exit code)."""
    print(f"locoman {command}: {message}", file=sys.stderr)
    return code
