"""Stopping a plan mid-motion along its path, within the acceleration limits: braking
distances by hand, and a real plan stopped anywhere."""

import numpy as np
import pytest

from locoman_planner.execution.stop import StopOptions, stop_along_path


def test_a_joint_at_constant_speed_brakes_as_by_hand():
    """v0 = 0.2 rad/s, A = 0.5 rad/s^2 (with no margin): it stops in v0 / A = 0.4 s over
    v0^2 / (2 A) = 0.04 rad, decelerating at A all the way."""
    t = np.linspace(0.0, 10.0, 1001)
    v = np.full((len(t), 1), 0.2)
    q, a = 0.2 * t[:, None], np.zeros((len(t), 1))
    stop = stop_along_path(t, q, v, a, 2.0, np.array([0.5]), StopOptions(margin=0.0))
    assert stop.duration == pytest.approx(0.4, abs=1e-3)
    assert stop.q[-1, 0] - 0.4 == pytest.approx(0.04, abs=1e-4)
    assert stop.a[:-1, 0] == pytest.approx(-0.5, abs=1e-9)
    assert stop.max_acceleration_ratio == pytest.approx(1.0, abs=1e-9)
    assert stop.v[-1, 0] == 0.0 and stop.tau[-1] == pytest.approx(2.0 + 0.2, abs=1e-3)


def test_two_joints_brake_for_the_one_that_needs_longest():
    """Joints at 0.2 and -0.4 rad/s, limits 0.5 and 0.5: the second sets the pace, 0.8 s."""
    t = np.linspace(0.0, 10.0, 1001)
    v = np.tile([0.2, -0.4], (len(t), 1))
    q, a = v * t[:, None], np.zeros_like(v)
    stop = stop_along_path(t, q, v, a, 1.0, np.array([0.5, 0.5]), StopOptions(margin=0.0))
    assert stop.duration == pytest.approx(0.8, abs=1e-3)
    # Along the path: the joints keep the plan's ratio of positions.
    moved = stop.q[-1] - q[100]
    assert moved[1] / moved[0] == pytest.approx(-2.0, rel=1e-6)


def test_at_rest_the_stop_is_immediate():
    t = np.linspace(0.0, 1.0, 11)
    zeros = np.zeros((len(t), 2))
    stop = stop_along_path(t, zeros + 1.0, zeros, zeros, 0.5, np.array([1.0, 1.0]),
                           StopOptions())
    assert stop.duration == 0.0 and np.array_equal(stop.q[-1], [1.0, 1.0])


@pytest.mark.parametrize("fraction", [0.1, 0.25, 0.4, 0.55, 0.7])
def test_a_real_walk_stopped_anywhere_stays_within_its_limits(walk, wm_scene, fraction):
    """The stop of a planned step, requested at a fraction of it, keeps every joint within
    its acceleration limit, slows monotonically, stays on the plan's path, and rests."""
    traj = walk.trajectory
    limit = wm_scene.robot.acceleration_limit
    tau0 = fraction * traj.t[-1]
    stop = stop_along_path(traj.t, traj.q, traj.v, traj.a, tau0, limit, StopOptions())
    assert stop.max_acceleration_ratio <= 1.0
    assert np.all(np.abs(stop.a) <= limit)
    assert np.all(np.diff(stop.tau) >= 0) and stop.tau[0] == pytest.approx(tau0)
    speeds = np.abs(stop.v).max(axis=1)
    assert np.all(np.diff(speeds) <= 1e-9 + 1e-3 * speeds.max())
    assert np.all(stop.v[-1] == 0.0)
    # On the path: the stop's last pose is the plan's pose at the plan time where it ended.
    k = int(np.searchsorted(traj.t, stop.tau[-1]))
    assert np.abs(stop.q[-1] - traj.q[k]).max() <= np.abs(traj.v).max() * 0.011
    # The velocities it reports are what its positions do (to the sampling's order).
    finite = np.diff(stop.q, axis=0) / np.diff(stop.t)[:, None] if len(stop.t) > 1 else None
    if finite is not None and len(finite):
        middle = (stop.v[1:] + stop.v[:-1]) / 2
        assert np.abs(finite - middle).max() <= 1e-3
