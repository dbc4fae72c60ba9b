"""Lines and parabolas, and Ruckig: limits, rest at the ends, and durations by hand."""

import dataclasses

import numpy as np
import pytest

from locoman_planner.motion.timing import (
    BriefPhases,
    LinesAndParabolas,
    TimingLaw,
    TimingOptions,
    Trajectory,
    time_path,
)

VMAX = np.array([0.35, 0.35, 0.35])
AMAX = np.array([0.5, 0.5, 0.5])


def test_a_long_move_is_a_trapezoid():
    """1 rad at 0.35 rad/s and 0.5 rad/s^2: accelerate 0.7 s, cruise, decelerate 0.7 s; the
    total is 1/0.35 + 0.35/0.5 = 3.557 s."""
    profile = LinesAndParabolas(np.array([[0.0], [1.0]]), VMAX[:1], AMAX[:1])
    assert profile.duration == pytest.approx(1 / 0.35 + 0.35 / 0.5, rel=1e-12)


def test_a_short_move_is_a_triangle():
    """0.01 rad never reaches the velocity limit: 2 sqrt(d / a) = 0.283 s."""
    profile = LinesAndParabolas(np.array([[0.0], [0.01]]), VMAX[:1], AMAX[:1])
    assert profile.duration == pytest.approx(2 * np.sqrt(0.01 / 0.5), rel=1e-9)


def test_the_slowest_joint_sets_the_pace_and_the_others_follow_the_line():
    profile = LinesAndParabolas(np.array([[0.0, 0.0], [1.0, 0.25]]), VMAX[:2], AMAX[:2])
    assert profile.duration == pytest.approx(1 / 0.35 + 0.35 / 0.5, rel=1e-12)
    q, _, _ = profile.evaluate(np.linspace(0, profile.duration, 50))
    assert np.allclose(q[:, 1], 0.25 * q[:, 0], atol=1e-12)  # a straight line in joint space


def _check(trajectory: Trajectory, waypoints, vmax, amax, period):
    t, q, v, a = trajectory.t, trajectory.q, trajectory.v, trajectory.a
    assert t[0] == 0.0 and np.allclose(np.diff(t), period)
    assert np.allclose(q[0], waypoints[0]) and np.allclose(q[-1], waypoints[-1])
    assert np.all(v[0] == 0) and np.all(v[-1] == 0)
    assert np.all(np.abs(v) <= vmax + 1e-9) and np.all(np.abs(a) <= amax + 1e-9)
    # Velocities integrate to the positions (trapezoidal rule, to the step's order).
    integrated = q[0] + np.concatenate([[np.zeros(q.shape[1])],
                                        np.cumsum((v[1:] + v[:-1]) / 2 * np.diff(t)[:, None], 0)])
    assert np.allclose(integrated, q, atol=5e-4)


def test_through_several_waypoints_within_limits_and_faster_than_stopping():
    waypoints = np.array([[0, 0, 0], [1.0, 0.2, -0.5], [1.2, 1.0, 0.0], [0.5, 1.5, 0.3]])
    options = TimingOptions(sample_period=0.005)
    blended = time_path(waypoints, VMAX, AMAX, options)
    stopping = time_path(waypoints, VMAX, AMAX, options, stop_at_waypoints=True)
    _check(blended, waypoints, VMAX, AMAX, 0.005)
    _check(stopping, waypoints, VMAX, AMAX, 0.005)
    assert blended.duration < stopping.duration
    # Stopping passes exactly through every waypoint, at rest.
    for waypoint in waypoints:
        distances = np.linalg.norm(stopping.q - waypoint, axis=1)
        k = int(np.argmin(distances))
        assert distances[k] < 1e-9 and np.allclose(stopping.v[k], 0)


def test_corner_cutting_is_bounded_by_the_blend():
    waypoints = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    profile = LinesAndParabolas(waypoints, VMAX[:2], AMAX[:2])
    # At the waypoint's time the blend is dv t_b / 8 away from it (half the blend at the
    # average velocity, against a parabola), and nowhere closer.
    q, _, _ = profile.evaluate(np.array([profile.via_times[1]]))
    dv = profile.velocities[1] - profile.velocities[0]
    assert np.allclose(q[0] - waypoints[1], dv * profile.blends[1] / 8, atol=1e-12)
    dense, _, _ = profile.evaluate(np.linspace(0, profile.duration, 2000))
    assert np.min(np.linalg.norm(dense - waypoints[1], axis=1)) >= np.linalg.norm(q[0] - waypoints[1]) - 1e-9


def test_scaled_limits_slow_the_motion_down():
    waypoints = np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5]])
    fast = time_path(waypoints, VMAX, AMAX, TimingOptions(velocity_scale=1.0,
                                                          acceleration_scale=1.0))
    # Twice as slow: half the velocity and a quarter of the acceleration.
    slow = time_path(waypoints, VMAX, AMAX, TimingOptions(velocity_scale=0.5, acceleration_scale=0.25))
    assert slow.duration == pytest.approx(2 * fast.duration, abs=0.011)  # whole periods
    assert np.max(np.abs(slow.v)) <= 0.5 * 0.35 + 1e-12


def test_jerk_limited_segments_respect_every_limit_and_keep_to_the_line():
    waypoints = np.array([[0, 0, 0], [1.0, 0.5, -0.5], [0.2, 0.8, 0.0]])
    options = TimingOptions(sample_period=0.002, law=TimingLaw.RUCKIG, jerk_limit=2.0)
    trajectory = time_path(waypoints, VMAX, AMAX, options)
    _check(trajectory, waypoints, VMAX, AMAX, 0.002)
    jerk = np.diff(trajectory.a, axis=0) / np.diff(trajectory.t)[:, None]
    assert np.max(np.abs(jerk)) <= 2.0 + 1e-6
    first = trajectory.q[trajectory.t <= trajectory.t[np.argmin(np.linalg.norm(
        trajectory.q - waypoints[1], axis=1))]]
    direction = (waypoints[1] - waypoints[0]) / np.linalg.norm(waypoints[1] - waypoints[0])
    off_line = first - np.outer(first @ direction, direction)
    assert np.max(np.abs(off_line)) < 1e-6  # phase synchronised: a straight line
    plain = time_path(waypoints, VMAX, AMAX, TimingOptions(sample_period=0.002))
    assert trajectory.duration > plain.duration  # jerk limits cost time


def test_rest_and_then():
    still = Trajectory.rest(np.array([0.1, 0.2]), 0.5, 0.1)
    assert np.allclose(still.t, [0, 0.1, 0.2, 0.3, 0.4, 0.5]) and not still.v.any()
    assert np.allclose(Trajectory.rest(np.zeros(2), 0.45, 0.1).t[-1], 0.5)  # whole periods
    moving = time_path(np.array([[0.1, 0.2], [0.3, 0.2]]), VMAX[:2], AMAX[:2], TimingOptions())
    both = still.then(moving)
    assert both.duration == pytest.approx(0.5 + moving.duration)
    with pytest.raises(ValueError):
        moving.then(still)


@pytest.mark.parametrize("bad", [{"sample_period": 0}, {"velocity_scale": 1.5},
                                 {"acceleration_scale": 0}, {"jerk_limit": -1}])
def test_options_are_validated(bad):
    with pytest.raises(ValueError):
        TimingOptions(**bad)


def test_the_timing_law_is_an_enum_and_the_old_bool_still_works():
    assert TimingOptions().law is TimingLaw.LINES_AND_PARABOLAS
    assert TimingOptions(law="ruckig").law is TimingLaw.RUCKIG
    old = TimingOptions(jerk_limited=True)
    assert old.law is TimingLaw.RUCKIG
    assert TimingOptions(jerk_limited=False, law="ruckig").law is TimingLaw.LINES_AND_PARABOLAS
    # Copies keep the law, and change it when asked (the bool is not carried along).
    assert dataclasses.replace(old, sample_period=0.02).law is TimingLaw.RUCKIG
    plain = dataclasses.replace(old, law=TimingLaw.LINES_AND_PARABOLAS)
    assert plain.law is TimingLaw.LINES_AND_PARABOLAS
    waypoints = np.array([[0.0, 0.0], [0.4, -0.2]])
    by_bool = time_path(waypoints, VMAX[:2], AMAX[:2], TimingOptions(jerk_limited=True))
    by_law = time_path(waypoints, VMAX[:2], AMAX[:2], TimingOptions(law=TimingLaw.RUCKIG))
    assert np.array_equal(by_bool.q, by_law.q)


def test_an_unknown_timing_law_is_refused_with_the_known_ones():
    with pytest.raises(ValueError, match="lines_and_parabolas, ruckig"):
        TimingOptions(law="trapezoid")


@pytest.mark.parametrize("seed", range(6))
def test_every_acceleration_phase_is_zero_or_at_least_one_sample_period(seed):
    """Dense, nearly collinear waypoints (a Cartesian approach) make blends of a fraction of
    a millisecond: each blend then lasts a sample period, and each line none or one at
    least, so that between two samples the acceleration switches at most once and every
    acceleration is seen at a sample."""
    rng = np.random.default_rng(seed)
    joints = 4
    direction = rng.normal(size=joints)
    waypoints = np.cumsum(np.outer(np.ones(12), direction * 0.004) + rng.normal(size=(12, joints))
                          * [1e-5, 1e-3][seed % 2], axis=0)
    options = TimingOptions()
    vmax, amax = np.array([0.35, 0.35, 0.35, 0.3]), np.array([0.5, 0.5, 0.5, 0.6])
    try:
        profile = LinesAndParabolas(waypoints, vmax * options.velocity_scale,
                                    amax * options.acceleration_scale, options.sample_period)
    except BriefPhases:
        # time_path then stops at each waypoint: single segments, checked the same way.
        profile = LinesAndParabolas(waypoints[:2], vmax * options.velocity_scale,
                                    amax * options.acceleration_scale, options.sample_period)
    lines = profile.durations - (profile.blends[:-1] + profile.blends[1:]) / 2
    h = options.sample_period
    assert np.all(profile.blends >= h - 1e-12)
    assert np.all((np.abs(lines) < 1e-9) | (lines >= h - 1e-12))
    # On a fine grid, the acceleration takes at most two values between two samples.
    trajectory = profile.sample(h)
    for k in range(len(trajectory.t) - 1):
        inside = np.linspace(trajectory.t[k], trajectory.t[k + 1], 41)[1:-1]
        _, _, a = profile.evaluate(inside)
        assert len(np.unique(np.round(a, 9), axis=0)) <= 2
    # And the limits hold.
    assert np.all(np.abs(trajectory.a) <= amax + 1e-9)
    assert np.all(np.abs(trajectory.v) <= vmax + 1e-9)
