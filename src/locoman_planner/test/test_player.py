"""Playing a plan on a robot through the player's small interface, on a fake clock: the
references are the plan at their times, latch commands go out at theirs, a stop slows the
robot along its path within its limits, and the world ends where the robot rests."""

import numpy as np
import pytest

from locoman_common.errors import ErrorCode
from locoman_planner.execution.player import PlayOptions, play
from locoman_planner.execution.world import WorldState


class FakeTime:
    def __init__(self) -> None:
        self.now = 0.0

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


class Recorder:
    """A robot that keeps what it is sent, with the wall time it was sent at."""

    def __init__(self, time: FakeTime) -> None:
        self.time, self.references, self.latches = time, [], []
        self.measured = None

    def send_reference(self, time, q, v, a) -> None:
        self.references.append((time, np.array(q), np.array(v), np.array(a)))

    def send_latch(self, command) -> None:
        self.latches.append((self.time.now, command))

    def joint_positions(self):
        return self.measured


class Offset(Recorder):
    """A real robot's stand-in: it rests 1 mrad off its last reference on every joint."""

    def joint_positions(self):
        return self.references[-1][1] + 1e-3


def _play(scene, plan, scale=1.0, stop_at=None, robot_type=None):
    time = FakeTime()
    robot = (robot_type or Recorder)(time)
    outcome = play(scene, WorldState.initial(scene), plan, robot,
                   PlayOptions(time_scale=scale, max_time_scale=max(1.0, scale)),
                   time.clock, time.sleep,
                   should_stop=lambda: stop_at is not None and time.now * scale >= stop_at)
    assert outcome.ok, outcome.message
    return outcome.value, robot


def test_a_plan_played_whole_is_its_trajectory_and_ends_the_world_at_its_end(wm_scene, walk):
    result, robot = _play(wm_scene, walk)
    traj = walk.trajectory
    assert result.completed and result.world.difference(walk.end) == ""
    assert result.world.revision == 1
    # One reference every 10 ms of wall time; the plan is sampled every 10 ms too. (The
    # clock's sum of periods may fall a rounding short of the end: one more reference, the
    # end itself.)
    assert len(traj.t) <= len(robot.references) <= len(traj.t) + 1
    for (time, q, v, _), t, q_plan, v_plan in zip(robot.references, traj.t, traj.q, traj.v):
        assert time == pytest.approx(t, abs=1e-9)
        assert np.abs(q - q_plan).max() < 1e-9 and np.abs(v - v_plan).max() < 1e-9
    assert np.abs(robot.references[-1][1] - traj.q[-1]).max() < 1e-12
    # Every latch command, in order, none before its time.
    assert [c for _, c in robot.latches] == sorted(walk.latches, key=lambda e: e.time)
    assert all(sent >= c.time - 1e-9 for sent, c in robot.latches)


@pytest.mark.parametrize("stop_at", [None, 0.4])
def test_the_world_rests_where_the_robot_says_it_is(wm_scene, walk, stop_at):
    """At the end, or stopped mid-plan, the world's joints are the robot's measured ones."""
    stop = None if stop_at is None else stop_at * walk.trajectory.t[-1]
    result, robot = _play(wm_scene, walk, stop_at=stop, robot_type=Offset)
    assert result.completed == (stop_at is None)
    assert np.abs(result.world.contact.q - (robot.references[-1][1] + 1e-3)).max() < 1e-12


def test_half_speed_takes_twice_as_long_at_half_the_joint_speed(wm_scene, walk):
    result, robot = _play(wm_scene, walk, scale=0.5)
    assert result.completed
    assert robot.references[-1][0] == pytest.approx(2 * walk.trajectory.t[-1], abs=0.011)
    fastest = max(np.abs(v).max() for _, _, v, _ in robot.references)
    assert fastest == pytest.approx(np.abs(walk.trajectory.v).max() / 2, rel=0.02)


def test_faster_than_planned_only_where_allowed_and_then_in_proportion(wm_scene, walk):
    with pytest.raises(ValueError, match="faster than planned"):
        PlayOptions(time_scale=2.0)
    with pytest.raises(ValueError, match=r"\(0, 5\]"):
        PlayOptions(time_scale=6.0, max_time_scale=5.0)
    result, robot = _play(wm_scene, walk, scale=4.0)
    assert result.completed and result.world.difference(walk.end) == ""
    # The plan's duration, played in a quarter of it (references carry wall time).
    assert robot.references[-1][0] == pytest.approx(walk.trajectory.t[-1] / 4, abs=0.011)
    fastest = max(np.abs(v).max() for _, _, v, _ in robot.references)
    assert fastest == pytest.approx(np.abs(walk.trajectory.v).max() * 4, rel=0.05)


def test_a_stop_mid_motion_slows_down_within_the_limits_and_holds(wm_scene, walk):
    result, robot = _play(wm_scene, walk, stop_at=0.4 * walk.trajectory.t[-1])
    assert not result.completed and result.latch_in_progress == ""
    limit = wm_scene.robot.acceleration_limit
    assert all(np.all(np.abs(a) <= limit) for _, _, _, a in robot.references)
    assert result.stop_acceleration_ratio <= 1.0 and result.stop_duration > 0.1
    last = robot.references[-1]
    assert np.all(last[2] == 0.0)
    # The stop's references carry on the play's timeline, after the plan time asked at.
    assert np.all(np.diff([r[0] for r in robot.references]) > 0)
    # The world rests where the robot does; no latch was commanded before the stop.
    assert np.array_equal(result.world.contact.q, last[1])
    assert robot.latches == [] and result.world.contact.base_support == "servicer/s1"


def test_a_stop_while_latching_says_the_latch_was_executing(wm_scene, walk):
    latch = next(s for s in walk.steps if s.kind == "latch")
    result, robot = _play(wm_scene, walk, stop_at=(latch.start_time + latch.end_time) / 2)
    assert not result.completed and result.stop_duration == 0.0
    assert "latch of ee_b and servicer/s3" in result.latch_in_progress
    assert len(robot.latches) == 1


def test_a_plan_from_elsewhere_is_refused_with_the_difference(wm_scene, walk):
    moved = WorldState.initial(wm_scene).at(wm_scene, walk.latches,
                                            [(s.start_time, s.grounded_end_effector)
                                             for s in walk.steps],
                                            float(walk.trajectory.t[-1]), walk.end.q)
    time = FakeTime()
    outcome = play(wm_scene, moved, walk, Recorder(time), PlayOptions(), time.clock,
                   time.sleep, lambda: False)
    assert outcome.code == ErrorCode.INVALID_GOAL
    assert "does not start where the robot is" in outcome.message
