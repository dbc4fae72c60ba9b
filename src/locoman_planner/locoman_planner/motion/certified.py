"""Certified collision-free motion between configurations: conservative advancement.

The guarantee. A joint-space polyline (an RRT edge, a shortcut, or a timed trajectory's
samples joined by straight chords) is certified when, at every point of it, not only at
its vertices, every checked pair (robot links against each other, robot and held object
against the structure, the other objects and each other) keeps a signed distance of at
least ``-allowed_penetration`` (1 mm): no robot or held-object point enters an obstacle
or another link by more than 1 mm, anywhere between samples. The 1 mm is the contact
tolerance the sample checks use everywhere (SI faces mate face to face), not a margin
added on top; it applies to every pair, as it does at the samples.

How. At a configuration q, coal gives each pair's clearance c = distance + 1 mm. While no
point of either side moves more than c (relative to the joints above both, which move the
pair rigidly), the pair cannot have lost it; so the polyline is free as far as every
pair's bound on that motion stays below its clearance: advance that far, measure the pairs
that ran out again, repeat. Only the pairs whose bound has used up most of their last
measured clearance are measured again. A point where some pair that still moves has less
than ``min_clearance`` left (0.1 mm) fails the certificate, as does running out of
``max_evaluations``: failure is always on the safe side. A cheap sample check every
``precheck_resolution`` rad first makes motions through obstacles fail fast; it decides
nothing on its own.

The bound, per side of a pair (a primitive, moved by the joints S between it and the
pair's other primitive, in chain order; V_j(s) the travel sum |dq_j| of joint j from the
measured configuration q0, the measurement's position, to s):

- Global: a point x moves at sum_j |qdot_j| |xi_j|, xi_j = w_j x (x - o_j) for the axis
  (w_j, o_j) of joint j, and |xi_j| = dist(x, axis_j) <= r_j, the sweep radius
  (``model.collision.sweep_radii``: the chain's link lengths, any configuration). So x
  moves at most R . V = sum_j r_j V_j.
- Local, from q0. First order: along a step a (rad), at q0 the points move at
  J_c a + (J_w a) x (x - c) (c the centre, J_c, J_w its Jacobians over S at q0,
  ``model.collision.CollisionContext.side_jacobians``), at most |J_c a| + rho |J_w a|,
  rho the primitive's bounding radius (0 for a sphere, whose surface moves as its centre).
  Second order: d xi_j / d q_k is w_k x xi_j for k before j (k turns all of it) and
  w_j x xi_k for k at or after j (k moves x), so its norm is at most W_jk = r_(the later
  of j, k), and along the path |sum_j a_j (xi_j(q) - xi_j(q0))| <= sum_jk |a_j| W_jk V_k.
  Integrating over the path: the motion is at most sum over its steps of
  (|J_c a| + rho |J_w a|) plus sum_jk W_jk int |qdot_j| V_k = 1/2 V^T W V (W symmetric,
  and int |qdot_j| V_k + |qdot_k| V_j = V_j V_k). With s_j the square root of the largest
  radius at or after j (``model.collision.chain_spread``; s does not grow along the
  chain), W_jk <= s_j s_k, so 1/2 V^T W V <= 1/2 (s . V)^2.
- A joint that moves no surface of the side (a sphere or a cylinder on its own axis) is
  left out of S for it: the side's set does not depend on it.

Each side moves at most min(global, local); a pair's bound is the sum over its two sides.
Both terms only grow along the polyline, so the position where a pair's bound reaches its
clearance is found vertex by vertex, then exactly within the step (linear and quadratic
in the step's fraction). Worked cases: a sphere at distance L from its own joint's axis,
turned by dq, is bounded by exactly L |dq| (the global bound, equal to the first order:
the min leaves no second order); one on the first joint's axis, by 1/2 s_1^2 dq^2 only. The local bound's gain is its
first order, at the measured configuration: on the MAR, the median pair's bound over
small steps is about half the global one (``test/test_certified_bound.py``).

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

import weakref
from dataclasses import dataclass

import numpy as np

from locoman_planner.model.collision import _LEVI_CIVITA, CollisionContext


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
    # rad: per joint, how far it has turned (both ways counted) from the start to each vertex
    travel = np.vstack([np.zeros(points.shape[1]), np.cumsum(np.abs(steps), axis=0)])
    total = _times(radii, travel[-1])
    kept = np.zeros(radii.shape[0]) if reserve is None else np.asarray(reserve, float)
    measured = collision.clearances(points[0]) - kept
    evaluations, distances = 1, radii.shape[0]
    # A pair whose global bound over the whole polyline leaves most of its first clearance
    # never needs measuring again: only the others take part in the advancement below.
    floor = np.maximum(options.refresh_fraction * measured, options.min_clearance)
    active = np.flatnonzero((total > 1e-15) & (measured - total < floor))
    if len(active) == 0:
        return Certificate(True, evaluations, distances)
    if measured[active].min() < options.min_clearance:
        return Certificate(False, evaluations, distances, 0, 0.0, float(measured[active].min()))
    polyline = _Polyline(steps, travel, collision)
    # m: per vertex and active pair, its global bound accumulated from the first vertex
    accumulated = _product(travel, radii[active].T)
    # Per active pair: the polyline position (segment + fraction) up to which its bound
    # stays within its whole last measured clearance, and the one past which it is worth
    # measuring again when some pair needs a measurement.
    full, stale_at = _reach(polyline, accumulated, active, np.arange(len(active)), 0, 0.0,
                            measured[active], kept, options)
    end = float(len(steps))
    while True:
        here = float(full.min())
        if here >= end:
            return Certificate(True, evaluations, distances)
        i, f = polyline.split(here)
        if evaluations >= options.max_evaluations:
            return Certificate(False, evaluations, distances, i, f, float("nan"))
        evaluations += 1
        stale = np.flatnonzero(stale_at <= here)
        pairs = active[stale]
        collision.place(points[i] + f * steps[i])
        clearance = collision.pair_clearances(pairs) - kept[pairs]
        distances += len(pairs)
        if clearance.min() < options.min_clearance:
            # Failing needs a pair that still moves from here on; one that does not keeps
            # its clearance to the end.
            still = _times(radii[pairs], travel[-1] - polyline.at(i, f)) > 1e-15
            low = (clearance < options.min_clearance) & still
            if low.any():
                return Certificate(False, evaluations, distances, i, f,
                                   float(clearance[low].min()))
        full[stale], stale_at[stale] = _reach(polyline, accumulated, active, stale, i, f,
                                              clearance, kept, options)


# Pairs per measurement whose reach is worked out with the local bounds: those the global
# bound lets go least far, which set where the next measurement is. The others keep the
# global bound's reach, found at little cost (a measurement costs more for each pair it
# follows locally than the few it would save: L7, 5000 evaluations either way from 8 on).
LOCAL_PAIRS = 8


def _reach(polyline: _Polyline, accumulated: np.ndarray, active: np.ndarray, rows: np.ndarray,
           i: int, f: float, clearance: np.ndarray, kept: np.ndarray,
           options: CertifyOptions) -> tuple[np.ndarray, np.ndarray]:
    """For the active pairs ``rows`` (into ``active``, indices into ``moving_pairs``)
    measured at segment ``i``, fraction ``f`` with ``clearance`` (m, less the reserve
    ``kept``): the polyline positions up to which their bound stays within it, and within
    the part of it past which they are measured again if some pair is (inf: the end comes
    first). The global bound (``accumulated``, per vertex and active pair) for all; the
    local ones, isotropic and along the pair's normal, for the ``LOCAL_PAIRS`` the global
    bound lets go least far."""
    spare = np.maximum(options.refresh_fraction * clearance, options.min_clearance)
    full, stale_at = polyline.reach_global(accumulated, rows, i, f,
                                           np.stack([clearance, clearance - spare]))
    chosen = np.argsort(full)[:LOCAL_PAIRS]
    chosen = chosen[full[chosen] < polyline.segments]
    if len(chosen):
        pairs = active[rows[chosen]]
        normals = polyline.collision.pair_normals(pairs)
        separation = polyline.collision.pair_separations(pairs, normals) - kept[pairs]
        local_full, local_stale = polyline.reach(pairs, i, f, clearance[chosen], separation,
                                                 normals, options)
        # The local bounds are never above the global one, but may stop at the horizon.
        full[chosen] = np.maximum(full[chosen], local_full)
        stale_at[chosen] = np.maximum(stale_at[chosen], local_stale)
    return full, stale_at


def motion_bound(collision: CollisionContext, points: np.ndarray,
                 along_normals: bool = False, normals: np.ndarray | None = None):
    """(moving pairs, K) m: per pair of ``collision.moving_pairs``, the bound (module
    docstring) on how far the points of its two sides can have moved towards each other
    from ``points[0]`` to each vertex of the polyline through ``points`` (K, nq; model
    order, rad), from the configuration measured at ``points[0]``: the sum over the pair's
    sides of min(global, local). With ``along_normals``: (separations, bounds), the
    pairs' clearances along ``normals`` (moving pairs, 3; default: those of their distance
    queries at ``points[0]``; ``pair_separations``), and the bounds along them."""
    points = np.asarray(points, dtype=float)
    steps = np.diff(points, axis=0)
    travel = np.vstack([np.zeros(points.shape[1]), np.cumsum(np.abs(steps), axis=0)])
    polyline = _Polyline(steps, travel, collision)
    collision.clearances(points[0])
    sides = np.arange(len(collision.side_radii))
    jacobians = collision.side_jacobians(sides)
    pairs = np.arange(len(collision.moving_pairs))
    first, second = collision.pair_sides[:, 0], collision.pair_sides[:, 1]
    if not along_normals:
        (values,) = polyline.values(jacobians, 0, 0.0, len(steps), np.zeros((len(sides), 1)))
        least = np.minimum(values[:, 0], values[:, 1])
        return least[first] + least[second]
    if normals is None:
        normals = collision.pair_normals(pairs)
    separation = collision.pair_separations(pairs, normals)
    rows = _directional(jacobians[collision.pair_sides], normals).reshape(-1, polyline.nq)
    values, along = polyline.values(jacobians, 0, 0.0, len(steps), np.zeros((len(sides), 1)),
                                    directional=rows, carried_directional=np.zeros((len(pairs), 1)))
    summed = values[first] + values[second]
    return separation, np.minimum(summed[:, 0], along + summed[:, 3])


class _Polyline:
    """A polyline's steps and joint travel, and its pairs' bounds along it, for
    ``certify_polyline`` (the bound: module docstring).

    Consecutive segments that run (nearly) the same way form a run, with one unit
    direction d: each step is lambda d + e, lambda >= 0, so a side's first-order motion
    over it, |J (lambda d + e)|, is at most lambda |J d| + sum_j |e_j| r_j (|J_j| <= r_j,
    the sweep radius). That holds for any grouping; grouping the straight parts of a
    timed trajectory's samples leaves e at rounding level and costs one |J d| per run,
    not one per sample."""

    RUN_TOLERANCE = 1e-9  # 1 - cos of the angle between neighbours that stay in one run
    WINDOW = 64  # segments: a local bound is followed this far from a measurement, then
    GROWTH = 4  # this many times further, at most; a pair that has not used up its
    HORIZON = 2  # clearance by then is measured again there (windows: HORIZON).

    def __init__(self, steps: np.ndarray, travel: np.ndarray,
                 collision: CollisionContext) -> None:
        self.steps = steps  # (K - 1, nq) rad, signed
        self.collision = collision
        self.segments = len(steps)
        self.nq = steps.shape[1]
        length = np.linalg.norm(steps, axis=1)
        unit = steps / np.where(length > 0, length, 1.0)[:, None]
        turn = np.einsum("kj,kj->k", unit[1:], unit[:-1]) < 1.0 - self.RUN_TOLERANCE
        turn &= length[1:] > 0  # a step of length 0 joins any run
        self.run = np.concatenate([[0], np.cumsum(turn)])  # (K - 1,) run of each step
        starts = np.concatenate([[0], 1 + np.flatnonzero(turn)])
        summed = np.add.reduceat(steps, starts, axis=0)
        norms = np.linalg.norm(summed, axis=1)
        self.direction = summed / np.where(norms > 0, norms, 1.0)[:, None]  # (runs, nq)
        along = np.einsum("kj,kj->k", steps, self.direction[self.run])
        # A step against its run's direction (not expected) would make lambda < 0: it
        # then goes all into e, which is always valid.
        self.along = np.maximum(along, 0.0)  # lambda per step
        off = np.abs(steps - self.along[:, None] * self.direction[self.run])  # |e|
        # (K, 2 nq) rad: per joint, its travel from the first vertex, and the travel of e.
        self.travel = np.hstack([travel, np.vstack([np.zeros(self.nq),
                                                    np.cumsum(off, axis=0)])])
        self.rates = np.hstack([np.abs(steps), off])  # (K - 1, 2 nq): their rates
        self.linear = _side_linear(collision)
        self.sides = None  # the sides ``values`` works on, set by ``reach``

    def split(self, position: float) -> tuple[int, float]:
        """(segment, fraction) of a polyline position (segment + fraction)."""
        i = min(int(position), self.segments - 1)
        return i, position - i

    def at(self, i: int, f: float) -> np.ndarray:
        """The joint travel (nq) at segment ``i``, fraction ``f``."""
        return self.travel[i, :self.nq] + f * self.rates[i, :self.nq]

    def reach_global(self, accumulated: np.ndarray, columns: np.ndarray, i: int, f: float,
                     targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For pairs measured at segment ``i``, fraction ``f``, whose global bound
        accumulated from the first vertex is ``accumulated[:, columns]`` (m): the positions
        where it has grown by ``targets`` (2, pairs; the whole clearance, the stale part)
        since, inf past the end."""
        here = accumulated[i:i + 2, columns]
        limit = here[0] + f * (here[1] - here[0]) + targets  # (2, pairs)
        found = np.full(limit.shape, np.inf)
        first, window = i + 1, 16
        pending = np.arange(limit.shape[1])
        while True:
            stop = min(self.segments + 1, first + window)
            ahead = accumulated[first - 1:stop, columns[pending]]  # (W + 1, pending)
            over = ahead[None, 1:] > limit[:, None, pending]  # (2, W, pending)
            which, column = np.nonzero(over.any(axis=1))
            if len(which):
                step = over[which, :, column].argmax(axis=1)  # the window step it crosses
                low, high = ahead[step, column], ahead[step + 1, column]
                p = pending[column]
                found[which, p] = first - 1 + step + np.clip(
                    (limit[which, p] - low) / np.maximum(high - low, 1e-300), 0.0, 1.0)
            pending = pending[np.isinf(found[:, pending]).any(axis=0)]
            if not len(pending) or stop > self.segments:
                return found[0], found[1]
            # A target already met is not looked for again.
            limit[:, pending] = np.where(np.isinf(found[:, pending]), limit[:, pending], np.inf)
            first, window = stop, 4 * window

    def values(self, jacobians: np.ndarray, i: int, f: float, stop: int, carried: np.ndarray,
               offset: int | None = None, directional: np.ndarray | None = None,
               carried_directional: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Per side of ``self.sides`` (all the context's if None), with their
        ``side_jacobians`` at the measurement, at segment ``i``, fraction ``f``, at the
        vertices of segments ``offset`` (default i, from f) to ``stop``, (sides, 4, W + 1)
        m: the global bound, the local bound, the square of the spread's growth over the
        next segment (0 at the last vertex), and the local bound's second-order part (with
        e's). ``carried``: (sides, 1), the local bound's first-order sum over the runs at
        vertex ``offset`` (0 for offset i), updated to ``stop``. With ``directional``
        (pairs * 8, nq), the first-order rows of pairs along their normals, also
        (pairs, W + 1): that first order summed over each pair's two sides, from
        ``carried_directional`` (pairs, 1), updated likewise."""
        offset = i if offset is None else offset
        nq = self.nq
        linear = self.linear if self.sides is None else self.linear[self.sides]
        nsides = len(linear)
        origin = self.travel[i] + f * self.rates[i]
        vertices = self.travel[offset:stop + 1] - origin  # (W + 1, 2 nq)
        along = self.along[offset:stop]
        if offset == i:
            vertices[0] = 0.0
            along = along.copy()
            along[0] *= 1.0 - f
        width = len(along) + 1
        # First order: lambda |J d| summed over the steps, plus |e| . r (below).
        run_of = self.run[offset:stop]
        low = run_of[0]
        directions = self.direction[low:run_of[-1] + 1].T  # (nq, runs)
        speeds = _product(jacobians.reshape(-1, nq), directions).reshape(nsides, 2, 3, -1)
        per_run = np.sqrt((speeds * speeds).sum(axis=2)).sum(axis=1)  # (sides, runs)
        out = np.empty((nsides, 4, width))
        out[:, 1, 0] = carried[:, 0]
        np.cumsum(per_run[:, run_of - low] * along, axis=1, out=out[:, 1, 1:])
        out[:, 1, 1:] += carried
        carried[:] = out[:, 1, -1:]
        # The global bound R . V, the spread s . V, and the bound on e's motion.
        functionals = _product(linear.reshape(3 * nsides, 2 * nq), vertices.T).reshape(
            nsides, 3, width)
        spread = functionals[:, 1]
        out[:, 0] = functionals[:, 0]
        out[:, 3] = functionals[:, 2] + 0.5 * spread * spread
        out[:, 1] += out[:, 3]
        out[:, 2, :-1] = spread[:, 1:] - spread[:, :-1]
        out[:, 2, :-1] *= out[:, 2, :-1]
        out[:, 2, -1] = 0.0
        if directional is None:
            return (out,)
        # Along a normal n: |n . J_c a| + |n x J_w a| per side, summed over the two.
        normal = _product(directional, directions).reshape(-1, 2, 4, directions.shape[1])
        per_run = (np.abs(normal[:, :, 0]).sum(axis=1)
                   + np.sqrt((normal[:, :, 1:] ** 2).sum(axis=2)).sum(axis=1))  # (pairs, runs)
        first = np.empty((len(per_run), width))
        first[:, 0] = carried_directional[:, 0]
        np.cumsum(per_run[:, run_of - low] * along, axis=1, out=first[:, 1:])
        first[:, 1:] += carried_directional
        carried_directional[:] = first[:, -1:]
        return out, first

    def reach(self, pairs: np.ndarray, i: int, f: float, clearance: np.ndarray,
              separation: np.ndarray, normals: np.ndarray,
              options: CertifyOptions) -> tuple[np.ndarray, np.ndarray]:
        """For ``pairs`` (indices into ``moving_pairs``) measured at segment ``i``, fraction
        ``f`` (the geometry placed there) with ``clearance`` (m), and ``separation`` (m)
        along their unit ``normals`` (pairs, 3; ``pair_separations``): the polyline
        positions up to which one of their two local bounds, isotropic or along the
        normal, stays within its clearance, and within the part of it past which they are
        measured again if some pair is (inf: the end comes first)."""
        count, nq = len(pairs), self.nq
        # The pairs' sides, once each; a pair's bound is the sum of its two sides'.
        pair_sides = self.collision.pair_sides[pairs]
        # (a few pairs: plain Python is quicker than np.unique here)
        listed = sorted(set(pair_sides.ravel().tolist()))
        row_of = {side: row for row, side in enumerate(listed)}
        self.sides = np.array(listed)
        slot = np.array([row_of[side] for side in pair_sides.ravel().tolist()]).reshape(count, 2)
        jacobians = self.collision.side_jacobians(self.sides)  # (sides, 2, 3, nq)
        directional = _directional(jacobians[slot], normals)  # (pairs, 2, 4, nq)
        # (2 bounds, 2 targets, pairs): isotropic, along n; whole clearance, then stale.
        budget = np.stack([clearance, separation])
        spare = np.maximum(options.refresh_fraction * budget, options.min_clearance)
        targets = np.stack([budget, budget - spare], axis=1)
        found = np.full((2, count), np.inf)
        rows = np.arange(count)  # the pairs still looking for a crossing
        carried = np.zeros((len(self.sides), 1))
        carried_directional = np.zeros((count, 1))
        offset, stop = i, min(self.segments, i + self.WINDOW)
        for _ in range(self.HORIZON):
            carried_rows = carried_directional[rows]
            values, along = self.values(jacobians, i, f, stop, carried, offset,
                                        directional[rows].reshape(-1, nq), carried_rows)
            carried_directional[rows] = carried_rows
            a, b = slot[rows, 0], slot[rows, 1]
            least = np.minimum(values[:, 0], values[:, 1])
            summed = values[a] + values[b]  # (rows, 4, W + 1)
            # Along n: the first order along it, the rest (global, second order) as is.
            normal_bound = np.minimum(summed[:, 0], along + summed[:, 3])
            over = (((least[a] + least[b])[None, :, 1:] > targets[0][:, rows, None])
                    & (normal_bound[None, :, 1:] > targets[1][:, rows, None]))  # (2, rows, W)
            which, hit = np.nonzero(over.any(axis=2) & np.isinf(found[:, rows]))
            if len(which):
                seg = over[which, hit].argmax(axis=1)  # the window step where it crosses
                start, end = summed[hit, :, seg], summed[hit, :, seg + 1]  # (hits, 4)
                # Both bounds' crossings in one go: isotropic rows, then along n.
                start_n, end_n = start.copy(), end.copy()
                start_n[:, 1] = along[hit, seg] + start[:, 3]
                end_n[:, 1] = along[hit, seg + 1] + end[:, 3]
                tau = _crossing(np.vstack([start, start_n]), np.vstack([end, end_n]),
                                np.concatenate([targets[0][which, rows[hit]],
                                                targets[1][which, rows[hit]]]))
                tau = np.maximum(tau[:len(hit)], tau[len(hit):])
                if offset == i:
                    position = np.where(seg == 0, i + f + tau * (1.0 - f), i + seg + tau)
                else:
                    position = offset + seg + tau
                found[which, rows[hit]] = position
            left = np.isinf(found[:, rows]).any(axis=0)
            if stop >= self.segments or not left.any():
                break
            rows = rows[left]
            offset, stop = stop, min(self.segments, stop + self.GROWTH * (stop - offset))
        else:
            # Within its clearance up to here: measured again here at the latest.
            rest = found[:, rows]
            found[:, rows] = np.where(np.isinf(rest), float(offset), rest)
        self.sides = None
        return found[0], found[1]


def _directional(jacobians: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(pairs, 2, 4, nq) m/rad: per pair and side, from its ``side_jacobians``
    (pairs, 2, 2, 3, nq), the rows whose products with a step a bound how fast its points
    move along the pair's unit normal n: n . J_c a, and n x (J_w a) (times the motion
    radius): (w x r) . n = r . (n x w) <= rho |n x w|."""
    out = np.empty(jacobians.shape[:2] + (4, jacobians.shape[-1]))
    out[:, :, 0] = np.einsum("pk,pskn->psn", normals, jacobians[:, :, 0])
    # n x w = -(w x n) = -K(n) w, K as in model.collision (w -> w x n).
    cross = -(normals @ _LEVI_CIVITA).reshape(-1, 1, 3, 3)
    out[:, :, 1:] = cross @ jacobians[:, :, 1]
    return out


# Multiply-adds up to which OpenBLAS runs a matrix product on the calling thread (65536 *
# GEMM_MULTITHREAD_THRESHOLD, 4 by default). Above it, waking its threads costs more than
# these small products, the more so on a busy 2-core machine (4x on certify_polyline).
_SINGLE_THREAD_PRODUCT = 65536 * 4


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for 2-D arrays, in blocks of a's rows small enough for one BLAS thread."""
    rows = max(1, _SINGLE_THREAD_PRODUCT // max(a.shape[1] * b.shape[1], 1))
    if len(a) <= rows:
        return a @ b
    return np.vstack([a[start:start + rows] @ b for start in range(0, len(a), rows)])


def _times(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x for a 2-D a and a vector x, without BLAS (whose gemv goes multithreaded
    from 9216 entries)."""
    return np.einsum("ij,j->i", a, x)


_LINEAR: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _side_linear(collision: CollisionContext) -> np.ndarray:
    """(sides, 3, 2 nq), per side of ``collision.pair_sides``, the linear functionals of a
    polyline's (joint travel, travel of e) that ``_Polyline.values`` needs: the global
    bound, the spread, and the bound on the motion e adds. Built once per context."""
    if collision not in _LINEAR:
        radii, spread = collision.side_radii, collision.side_spread
        zeros = np.zeros_like(radii)
        _LINEAR[collision] = np.stack([np.hstack([radii, zeros]), np.hstack([spread, zeros]),
                                       np.hstack([zeros, radii])], axis=1)
    return _LINEAR[collision]


def _crossing(start: np.ndarray, end: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Per pair, a t in [0, 1] up to which, along a step, min(global, local) of the pair's
    two sides' summed bounds stays within ``target``; ``start``, ``end`` (pairs, 3 or
    more): the sums of the sides' ``_Polyline.values`` at the step's two ends. Along the
    step the global sum is g0 + (g1 - g0) t and the local one l0 + (l1 - l0 - q) t + q t^2,
    q half the summed squares of the spreads' growth. It is at most the sum over the
    sides of their own mins, which the vertices are tested with, so t is conservative."""
    square = 0.5 * start[:, 2]
    c0 = start[:, :2].T  # (2, pairs): global, local
    c1 = (end[:, :2] - start[:, :2]).T
    c1[1] -= square
    room = target - c0
    # The root of q t^2 + c1 t = room (q = 0 for the global sum) in its stable form;
    # negative room gives t < 0.
    root = np.sqrt(np.maximum(c1 * c1 + np.array([0.0, 4.0])[:, None] * square * room, 0.0))
    t = 2.0 * room / np.maximum(c1 + root, 1e-300)
    return np.clip(t.max(axis=0), 0.0, 1.0)
