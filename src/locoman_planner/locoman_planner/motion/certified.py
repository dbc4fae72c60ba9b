"""Certified collision-free motion between configurations: conservative advancement.

The guarantee. A joint-space polyline (an RRT edge, a shortcut, or a timed trajectory's
samples joined by straight chords) is certified when, at every point of it, not only at
its vertices, every checked pair (robot links against each other, robot and held object
against the structure, the other objects and each other) keeps a signed distance of at
least minus its allowance (``CollisionContext.allowance``): no robot or held-object point
enters an obstacle or another link by more than that, anywhere between samples. The
allowance is the contact tolerance the sample checks use (1 mm where both sides carry SIs,
which mate face to face, and between robot links; 0 for any other link against the
structure or an object), not a margin added on top.

How. At a configuration q, coal gives each pair's clearance c = distance + allowance. The
distance of a pair changes by at most sum_j |dq_j| (r_j(a) + r_j(b)) for a joint step dq,
where r_j is a bound, computed once per rooted model from the collision primitives'
extents, on the distance from joint j's axis of any point of that side that joint j
moves (a sphere's centre standing for the sphere, whose surface moves as its centre does;
``model.collision.sweep_radii``; joints above both sides move the pair rigidly and
count for nothing; a collar symmetric about the joint it turns on counts for nothing for
that joint). So the polyline is free as far as every pair's accumulated bound stays below
its clearance; advance that far, measure again, repeat. Only the pairs whose bound has used
up most of their last measured clearance are measured again. A point where some pair that
still moves has less than ``min_clearance`` left (0.1 mm) fails the certificate, as does
running out of ``max_evaluations``: failure is always on the safe side. A cheap sample
check every ``precheck_resolution`` rad first makes motions through obstacles fail fast;
it decides nothing on its own.

Tighter bounds local to each measured configuration (first order from the sides'
Jacobians there, second order from the sweep radii, and one along each close pair's
normal) were tried: they cut the evaluations 5-9x on the MAR (L7: 388 per polyline to
45), but the numpy work each measurement then needs cost more than the evaluations saved
(the WM's D3 twice as slow, L7 about even; branch i10-cert's history). What is kept: the
products below stay on one BLAS thread, which halved this check's time under load.

Timed trajectories. Between two samples h apart, a joint whose acceleration stays within
A_j leaves the chord between them by at most A_j h^2 / 8; that deviation, weighted by the
sweep radii, is reserved from every clearance, so both the timing law's own curve and a
controller's straight interpolation of the samples are covered.

Approach and retreat end (or start) with the end effector's SI, or the placed object's,
touching its support at distance about 0, clearance 1 mm: they are certified by the same
rule, the certified steps shrinking near contact but not below a floor, since touching
leaves 1 mm. A pair fixed on both sides (the grounded end effector on its support) never
changes and keeps the verdict of the sample checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoman_planner.model.collision import CollisionContext


@dataclass
class CertifyOptions:
    """Options of the certified motion check."""
    # rad: before certifying, sample the polyline this far apart (Euclidean norm) with the
    # cheap sample check, so that a motion through an obstacle fails fast; 0 = do not.
    precheck_resolution: float = 0.1
    refresh_fraction: float = 0.5  # re-measure a pair once its budget falls below this
    # fraction of its last measured clearance
    min_clearance: float = 1e-4  # m; a moving pair with less left fails the certificate
    max_evaluations: int = 20000  # configurations measured per polyline before giving up

    def __post_init__(self) -> None:
        if self.precheck_resolution < 0 or not 0 < self.refresh_fraction < 1:
            raise ValueError("precheck_resolution must be >= 0 and refresh_fraction in (0, 1)")
        if self.min_clearance <= 0 or self.max_evaluations < 1:
            raise ValueError("min_clearance must be > 0 and max_evaluations >= 1")


@dataclass
class Certificate:
    """What ``certify_polyline`` found: ``free``, how many configurations it measured
    and how many pair distances it computed; when not free, the polyline position where it
    stopped (segment index and fraction) and the clearance (m) left there."""
    free: bool
    evaluations: int
    distances: int
    segment: int = 0
    fraction: float = 0.0
    clearance: float = 0.0


def trajectory_reserve(collision: CollisionContext, max_acceleration: np.ndarray,
                       period: float) -> np.ndarray:
    """Per pair of ``collision.moving_pairs``, the clearance (m) to keep between samples
    ``period`` s apart of a trajectory whose joint accelerations stay within
    ``max_acceleration`` (rad/s^2, model order): the most it can leave the chord."""
    deviation = np.asarray(max_acceleration, float) * period * period / 8.0
    return _times(collision.pair_radii, deviation)


def certify_polyline(collision: CollisionContext, points: np.ndarray, options: CertifyOptions,
                     reserve: np.ndarray | None = None) -> Certificate:
    """Certify the joint-space polyline through ``points`` (K, joints; model order, rad),
    straight between them; see the module docstring. ``reserve`` (m per moving pair) is
    kept from every clearance. Every vertex is assumed to have passed the sample check.

    Each pair's clearance is measured once at the start; a pair is measured again only
    when the motion since its last measurement has used up most of it (the bound left is
    ``refresh_fraction`` of it), so pairs far away cost nothing along the way."""
    points = np.asarray(points, dtype=float)
    radii = collision.pair_radii
    if len(points) < 2 or radii.shape[0] == 0:
        return Certificate(True, 0, 0)
    steps = np.diff(points, axis=0)
    if options.precheck_resolution > 0:
        for a, step in zip(points[:-1], steps):
            count = int(np.ceil(np.linalg.norm(step) / options.precheck_resolution))
            for k in range(1, count):
                if collision.in_collision(a + step * (k / count)):
                    return Certificate(False, k, 0, 0, k / count, -1.0)
    # m: per pair, the bound over the whole polyline
    total = _times(radii, np.abs(steps).sum(axis=0))
    kept = np.zeros(radii.shape[0]) if reserve is None else np.asarray(reserve, float)
    measured = collision.clearances(points[0]) - kept
    evaluations, distances = 1, radii.shape[0]
    # A pair whose bound over the whole polyline leaves most of its first clearance never
    # needs measuring again: only the others take part in the advancement below.
    floor = np.maximum(options.refresh_fraction * measured, options.min_clearance)
    active = np.flatnonzero((total > 1e-15) & (measured - total < floor))
    if len(active) == 0:
        return Certificate(True, evaluations, distances)
    rates = _product(np.abs(steps), radii[active].T)  # (segments, pairs): m per segment
    kept, measured, floor = kept[active], measured[active], floor[active]
    if measured.min() < options.min_clearance:
        return Certificate(False, evaluations, distances, 0, 0.0, float(measured.min()))
    cumulative = np.vstack([np.zeros(len(active)), np.cumsum(rates, axis=0)])
    # A pair still moves while the accumulated bound ``here`` is below its total (as
    # ``here`` sums it, so that a pair done moving tests so).
    moving_until = cumulative[-1] - 1e-15
    segments = len(steps)
    # Per pair, in accumulated bound (m): where its clearance measured last is used up,
    # and past where it is measured again (its budget left is below its floor there).
    reach = measured
    trigger = reach - floor
    i, f = 0, 0.0
    while True:
        here = cumulative[i] + f * rates[i]
        stale = (here > trigger) & (here < moving_until)
        if stale.any():
            if evaluations >= options.max_evaluations:
                return Certificate(False, evaluations, distances, i, f, float("nan"))
            evaluations += 1
            indices = np.flatnonzero(stale)
            collision.place(points[i] + f * steps[i])
            fresh = collision.pair_clearances(active[indices]) - kept[indices]
            distances += len(indices)
            # Only a pair measured here can be below the least clearance: every other
            # moving pair's budget is at least its floor.
            if fresh.min() < options.min_clearance:
                return Certificate(False, evaluations, distances, i, f, float(fresh.min()))
            reach[indices] = here[indices] + fresh
            trigger[indices] = reach[indices] - np.maximum(options.refresh_fraction * fresh,
                                                           options.min_clearance)
        i, f, done = _advance(cumulative, rates, i, np.maximum(reach, here), segments)
        if done:
            return Certificate(True, evaluations, distances)


def _advance(cumulative: np.ndarray, rates: np.ndarray, i: int, limit: np.ndarray,
             segments: int) -> tuple[int, float, bool]:
    """The furthest polyline position (segment, fraction) at or after segment ``i`` that
    every pair reaches within its ``limit`` of accumulated motion; done if the end is."""
    # Most advances end within a few vertices (timed trajectories: one or two of their
    # 10 ms samples), so the first window is small and later ones grow.
    start, window = i + 1, 4
    pairs = cumulative.shape[1]
    while start <= segments:
        stop = min(segments + 1, start + window)
        over = cumulative[start:stop] > limit
        first = int(over.argmax())  # row-major: in the first vertex some pair cannot reach
        if over.flat[first]:
            segment = start + first // pairs - 1
            rate = rates[segment]
            room = np.divide(limit - cumulative[segment], rate, out=np.full(pairs, np.inf),
                             where=rate > 0)
            return segment, min(max(float(room.min()), 0.0), 1.0), False
        start, window = stop, window * 4
    return segments, 0.0, True


# Multiply-adds up to which OpenBLAS runs a matrix product on the calling thread (65536 *
# GEMM_MULTITHREAD_THRESHOLD, 4 by default). Above it, waking its threads costs more than
# these products gain, the more so on a busy 2-core machine: certifying L7's motions took
# twice as long with the rates computed in one product.
_SINGLE_THREAD_PRODUCT = 65536 * 4


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for 2-D arrays, in blocks of a's rows small enough for one BLAS thread."""
    rows = max(1, _SINGLE_THREAD_PRODUCT // max(a.shape[1] * b.shape[1], 1))
    if len(a) <= rows:
        return a @ b
    return np.vstack([a[start:start + rows] @ b for start in range(0, len(a), rows)])


def _times(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x for a 2-D a and a vector x, without BLAS (whose matrix-vector product goes
    multithreaded from 9216 entries: the MAR's 624 pairs x 15 joints)."""
    return np.einsum("ij,j->i", a, x)
