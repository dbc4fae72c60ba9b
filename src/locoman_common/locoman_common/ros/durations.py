"""builtin_interfaces/Duration to and from seconds (the planner's and the validator's nodes)."""

from builtin_interfaces.msg import Duration


def duration_msg(seconds: float) -> Duration:
    nanoseconds = int(round(seconds * 1e9))
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def seconds(duration: Duration) -> float:
    return duration.sec + duration.nanosec * 1e-9
