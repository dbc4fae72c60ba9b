"""Stopping a plan mid-motion: slow down along the plan's own path until the robot rests,
within the joints' velocity and acceleration limits, and hold there.

The path is the plan's trajectory q(tau) in plan time tau, with q'(tau) = v and
q''(tau) = a (the plan's velocities and accelerations). Executed at a rate sigma = dtau/dt
(1 = as planned) that changes at rho = d2tau/dt2, a joint moves at v sigma and accelerates
at a sigma^2 + v rho. From sigma = 1 the stop takes, at every step, the most negative rho
that keeps every joint within its acceleration limit: for joint i,
-A_i <= a_i sigma^2 + v_i rho <= A_i. Since the plan itself keeps |a_i| <= A_i and sigma
only decreases, rho = 0 is always allowed, so the stop exists; its joint velocities are
|v_i| sigma <= |v_i|, within the plan's. A joint moving at constant speed v0 with limit A
stops in v0 / A s over v0^2 / (2 A) rad, as a braking distance by hand.
Units: s, rad, rad/s, rad/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIGMA_AT_REST = 1e-12  # a rate of execution (plan s per s) this low is a stop


@dataclass
class StopOptions:
    """``period``: the stop's sample period (s); ``margin``: the fraction of each
    acceleration limit the stop leaves unused, for the change of v and a within one period
    (the result reports the largest ratio it reaches)."""
    period: float = 0.001
    margin: float = 0.02

    def __post_init__(self) -> None:
        if not 0 < self.period <= 0.1:
            raise ValueError("period must be in (0, 0.1] s")
        if not 0 <= self.margin < 1:
            raise ValueError("margin must be in [0, 1)")


@dataclass
class Stop:
    """The stop's samples: times ``t`` from the stop request (s), plan times ``tau`` (s),
    joint positions ``q``, velocities ``v`` and accelerations ``a`` (physical order);
    the robot rests at ``q[-1]``, at plan time ``tau[-1]``. ``max_acceleration_ratio`` is
    the largest |a_i| / A_i along it."""
    t: np.ndarray
    tau: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    max_acceleration_ratio: float

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def stop_along_path(t: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                    tau0: float, acceleration_limit: np.ndarray, options: StopOptions) -> Stop:
    """The stop that starts at plan time ``tau0`` of the plan (``t``, ``q``, ``v``, ``a``:
    its samples), with per-joint ``acceleration_limit`` (rad/s^2). A stop requested at a
    rest (every v = 0) is immediate; one that reaches the plan's end stops there."""
    t, q, v, a = (np.asarray(x, dtype=float) for x in (t, q, v, a))
    limit = np.asarray(acceleration_limit, dtype=float) * (1.0 - options.margin)
    dt = options.period
    tau, sigma = float(np.clip(tau0, t[0], t[-1])), 1.0
    times, taus, sigmas, rhos = [0.0], [tau], [sigma], []
    while sigma > 0.0 and tau < t[-1]:
        rho = _fastest_slowdown(at_time(t, v, tau), at_time(t, a, tau), sigma, limit)
        if rho == -np.inf:  # at rest on the path: stopping here changes no joint velocity
            sigma = 0.0
            break
        step = min(dt, sigma / -rho) if rho < 0 else dt
        rhos.append(rho)
        tau = min(float(t[-1]), tau + sigma * step + 0.5 * rho * step * step)
        sigma = sigma + rho * step
        # What rounding leaves of a rate braked to 0 would take another step of next to no
        # time (two samples at one time): the robot is at rest.
        sigma = 0.0 if sigma <= SIGMA_AT_REST else sigma
        times.append(times[-1] + step)
        taus.append(tau)
        sigmas.append(sigma)
    rhos.append(0.0)
    taus, sigmas, rhos = np.array(taus), np.array(sigmas), np.array(rhos)
    vs = np.array([at_time(t, v, x) for x in taus])
    accelerations = np.array([at_time(t, a, x) for x in taus]) * sigmas[:, None] ** 2 \
        + vs * rhos[:, None]
    velocities = vs * sigmas[:, None]
    velocities[-1] = 0.0
    accelerations[-1] = 0.0
    positions = np.array([position_at(t, q, v, x) for x in taus])
    ratio = float(np.max(np.abs(accelerations) / np.asarray(acceleration_limit, dtype=float)))
    return Stop(np.array(times), taus, positions, velocities, accelerations, ratio)


def _fastest_slowdown(v: np.ndarray, a: np.ndarray, sigma: float, limit: np.ndarray) -> float:
    """The most negative rho with |a_i sigma^2 + v_i rho| <= limit_i for every joint;
    -inf when no joint moves (v = 0)."""
    moving = np.abs(v) > 1e-12
    if not moving.any():
        return -np.inf
    vi, ai, li = v[moving], a[moving] * sigma * sigma, limit[moving]
    # v rho in [-l - a s^2, l - a s^2]: rho's lower bound from the side v points to.
    lower = np.where(vi > 0, (-li - ai) / vi, (li - ai) / vi)
    return min(0.0, float(np.max(lower)))


def at_time(t: np.ndarray, values: np.ndarray, tau: float) -> np.ndarray:
    """``values`` (samples at ``t``) linearly interpolated at ``tau``."""
    k = int(np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2))
    w = 0.0 if t[k + 1] == t[k] else (tau - t[k]) / (t[k + 1] - t[k])
    return values[k] * (1.0 - w) + values[k + 1] * w


def position_at(t: np.ndarray, q: np.ndarray, v: np.ndarray, tau: float) -> np.ndarray:
    """q at ``tau`` by cubic Hermite interpolation of the samples' positions and velocities."""
    k = int(np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2))
    h = t[k + 1] - t[k]
    s = 0.0 if h == 0 else (tau - t[k]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * q[k] + h10 * h * v[k] + h01 * q[k + 1] + h11 * h * v[k + 1]
