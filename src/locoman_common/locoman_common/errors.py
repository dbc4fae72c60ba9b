"""Error codes and the result type that every layer of the core returns.

The codes are the ones of the interface contract (locoman_msgs results); a test checks that
the two stay equal. Failures are values: a function that can fail returns an ``Outcome``
whose message is a sentence a person can act on.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Generic, TypeVar

T = TypeVar("T")


class ErrorCode(IntEnum):
    SUCCESS = 0
    INVALID_GOAL = 1
    UNKNOWN_SUPPORT = 2
    UNKNOWN_OBJECT = 3
    TARGET_OCCUPIED = 4
    START_STATE_INVALID = 5
    NO_IK_SOLUTION = 6
    NO_PATH = 7
    TORQUE_LIMIT = 8
    WRENCH_LIMIT = 9
    PAYLOAD_TOO_HEAVY = 10
    NO_CONTACT_SEQUENCE = 11
    TIMED_OUT = 12
    CANCELED = 13
    VALIDATION_FAILED = 14
    UNKNOWN_END_EFFECTOR = 15
    UNKNOWN_INTERFACE = 16
    TARGET_IN_COLLISION = 17
    NOT_AVAILABLE = 18
    INTERNAL_ERROR = 19
    CONTROLLER_FAILED = 20
    LATCH_FAILED = 21
    UNKNOWN_MODULE = 22
    MODULE_ALREADY_THERE = 23
    ASSEMBLY_NOT_ALLOWED = 24
    UNSUPPORTED = 25


def code_name(code: int) -> str:
    """The name of an error code (e.g. "NO_PATH"), or its number when it is none of ours."""
    try:
        return ErrorCode(code).name
    except ValueError:
        return str(code)


@dataclass(frozen=True)
class Outcome(Generic[T]):
    """A value, or the reason there is none: ``code`` SUCCESS with ``value``, or a failure."""

    code: ErrorCode
    message: str = ""
    value: T | None = None

    @property
    def ok(self) -> bool:
        return self.code == ErrorCode.SUCCESS

    @staticmethod
    def success(value: T) -> Outcome[T]:
        return Outcome(ErrorCode.SUCCESS, "", value)

    @staticmethod
    def failure(code: ErrorCode, message: str) -> Outcome[T]:
        if code == ErrorCode.SUCCESS:
            raise ValueError("a failure needs an error code other than SUCCESS")
        if not message:
            raise ValueError("a failure needs a message a person can act on")
        return Outcome(code, message, None)

