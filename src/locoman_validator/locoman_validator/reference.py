"""The reference a controller tracks between a plan's samples."""

from __future__ import annotations

import numpy as np


def tracked_reference(t: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, at: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The reference the controller tracks at the times ``at``: the plan's samples joined by
    their own accelerations. Within an interval the acceleration is the first sample's, then
    the second's, switching when that meets the second sample's velocity (exact for the
    constant-acceleration pieces of lines-and-parabolas timing); what an inconsistent plan
    leaves over is spread evenly (as a constant acceleration for the velocity, linearly for
    the position), so that every sample is met. Also whether the reference stands still
    from each time to the next."""
    k = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = np.clip(at[:, None] - t[k][:, None], 0.0, h)
    a0, a1, dv = a[k], a[k + 1], v[k + 1] - v[k]
    differ = np.abs(a0 - a1) > 1e-12
    switch = np.where(differ, (dv - a1 * h) / np.where(differ, a0 - a1, 1.0), h)
    switch = np.clip(switch, 0.0, h)
    extra = (dv - a0 * switch - a1 * (h - switch)) / h  # 0 for a consistent plan
    before, after = np.minimum(s, switch), np.maximum(s - switch, 0.0)
    velocity = v[k] + a0 * before + a1 * after + extra * s
    position = (q[k] + v[k] * s + a0 * before * before / 2 + a0 * switch * after
                + a1 * after * after / 2 + extra * s * s / 2)
    end = (q[k] + v[k] * h + a0 * switch * switch / 2 + a0 * switch * (h - switch)
           + a1 * (h - switch) ** 2 / 2 + extra * h * h / 2)
    position += (q[k + 1] - end) * (s / h)
    acceleration = np.where(s < switch, a0, a1) + extra
    resting = ~(np.any(q[k + 1] != q[k], axis=1) | np.any(v[k] != 0, axis=1)
                | np.any(v[k + 1] != 0, axis=1) | np.any(a0 != 0, axis=1)
                | np.any(a1 != 0, axis=1))
    still = resting[:-1] & resting[1:]
    return position, velocity, acceleration, still


def interpolate(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of ``values`` (samples at ``times``) at ``at``."""
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    s = np.clip((at - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)[:, None]
    return values[k] + (values[k + 1] - values[k]) * s
