"""ros2_control's joint_trajectory_controller (Jazzy), as a goal meets it: the rules by which
it accepts a JointTrajectory, and a plan's motion segments as its goals.

The rules are those of the controller's validate_trajectory_msg, with its defaults
(allow_partial_joints_goal false, allow_nonzero_velocity_at_trajectory_end false):
- joint names given, none twice, each one of the controller's, and (no partial goals) all
  of them;
- at least one point; time_from_start strictly increasing from point to point;
- positions on every point, one per joint;
- velocities and accelerations each empty or one per joint;
- no effort (the controller does not take it);
- zero velocity at the last point.
A trajectory whose header stamp is set and whose end is already past is refused
(OLD_HEADER_TIMESTAMP); a stamp of zero means "start now", as locoman sends it.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory

from locoman_common.ros.durations import seconds
from locoman_planner.execution.segments import MotionSegment


def trajectory_problems(msg: JointTrajectory, controller_joints: list[str]) -> list[str]:
    """Why the controller of ``controller_joints`` would refuse ``msg`` (sentences; empty:
    it accepts it)."""
    names = list(msg.joint_names)
    problems = []
    if not names:
        problems.append("the trajectory names no joints")
    if len(set(names)) != len(names):
        problems.append(f"joints named twice: {sorted({n for n in names if names.count(n) > 1})}")
    unknown = [n for n in names if n not in controller_joints]
    if unknown:
        problems.append(f"joints the controller does not have: {unknown}")
    missing = [n for n in controller_joints if n not in names]
    if missing:
        problems.append(f"the controller's joints {missing} are missing (it takes no partial "
                        "goals)")
    if not msg.points:
        problems.append("the trajectory has no points")
    times = [seconds(p.time_from_start) for p in msg.points]
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            problems.append(f"time_from_start is not strictly increasing at point {i}: "
                            f"{times[i - 1]:.9f} s then {times[i]:.9f} s")
            break
    for i, point in enumerate(msg.points):
        if len(point.positions) != len(names):
            problems.append(f"point {i} has {len(point.positions)} positions for "
                            f"{len(names)} joints")
            break
        wrong = [field for field in ("velocities", "accelerations")
                 if len(getattr(point, field)) not in (0, len(names))]
        if wrong:
            problems.append(f"point {i}'s {wrong[0]} are neither empty nor one per joint")
            break
        if len(point.effort):
            problems.append(f"point {i} has effort values (the controller takes none)")
            break
    if msg.points and any(v != 0.0 for v in msg.points[-1].velocities):
        moving = [n for n, v in zip(names, msg.points[-1].velocities) if v != 0.0]
        problems.append(f"the last point's velocity is not zero for {moving}")
    return problems


def segment_msg(trajectory: JointTrajectory, segment: MotionSegment,
                scale: float = 1.0) -> JointTrajectory:
    """The controller goal of one motion segment of a plan's trajectory: its points, with
    time_from_start counted from the segment's start; header stamp zero (start now). At
    ``scale`` (plan s per wall s) times are divided by it, velocities multiplied by it and
    accelerations by its square."""
    msg = JointTrajectory(joint_names=list(trajectory.joint_names))
    points = trajectory.points[segment.first:segment.last + 1]
    start_ns = _ns(points[0].time_from_start)
    for point in points:
        since = round((_ns(point.time_from_start) - start_ns) / scale)
        msg.points.append(type(point)(
            positions=list(point.positions),
            velocities=[v * scale for v in point.velocities],
            accelerations=[a * scale * scale for a in point.accelerations],
            time_from_start=Duration(sec=since // 10**9, nanosec=since % 10**9)))
    return msg


def _ns(duration: Duration) -> int:
    return duration.sec * 10**9 + duration.nanosec
