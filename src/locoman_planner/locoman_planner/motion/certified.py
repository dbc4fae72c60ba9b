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
    polyline = _Polyline(steps, travel, collision, points)
    # m: per vertex and active pair, its global bound accumulated from the first vertex
    accumulated = _product(travel, radii[active].T)
    # Per active pair: the polyline position (segment + fraction) up to which its bound
    # stays within its whole last measured clearance, and the one past which it is worth
    # measuring again when some pair needs a measurement: from the global bound, and for
    # the closest pairs from the local ones (``_Lookahead``).
    full, stale_at = polyline.reach_global(accumulated, np.arange(len(active)), 0, 0.0,
                                           _targets(measured[active], options))
    lookahead = _Lookahead(polyline, active, kept, options)
    evaluations += lookahead.advance(full, stale_at, 0.0)
    distances += lookahead.distances
    end = float(len(steps))
    while True:
        here = float(full.min())
        if here >= end:
            return Certificate(True, evaluations, distances + lookahead.distances)
        i, f = polyline.split(here)
        if evaluations >= options.max_evaluations:
            return Certificate(False, evaluations, distances + lookahead.distances, i, f,
                               float("nan"))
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
                return Certificate(False, evaluations, distances + lookahead.distances, i, f,
                                   float(clearance[low].min()))
        full[stale], stale_at[stale] = polyline.reach_global(accumulated, stale, i, f,
                                                             _targets(clearance, options))
        evaluations += lookahead.advance(full, stale_at, here)


def _targets(clearance: np.ndarray, options: CertifyOptions) -> np.ndarray:
    """(2, pairs) m: how far a pair's bound may grow from a measurement with ``clearance``
    before it is used up, and before it is worth measuring again if some pair is."""
    spare = np.maximum(options.refresh_fraction * clearance, options.min_clearance)
    return np.stack([clearance, clearance - spare])


class _Lookahead:
    """The local bounds, for the few pairs that set where measurements are.

    After each measurement, the ``CLOSEST`` active pairs that the global bound lets go
    least far are measured at the current position and at up to ``POINTS - 1`` positions
    ahead, spaced by how far their local bounds reached last time, and not beyond where
    some other pair needs measuring anyway. A pair is then certified from the current
    position on as far as the chain of those measurements' reaches goes unbroken (each
    measurement's reach at least up to the next one's position). Measuring several
    positions at once lets one vectorised computation follow all of them: per position, a
    handful of coal queries and Jacobians instead of a whole round of array work."""

    CLOSEST = 8
    POINTS = 6

    def __init__(self, polyline: _Polyline, active: np.ndarray, kept: np.ndarray,
                 options: CertifyOptions) -> None:
        self.polyline = polyline
        self.active = active
        self.kept = kept
        self.options = options
        self.spacing: float | None = None  # polyline positions a local measurement reached
        self.distances = 0

    def advance(self, full: np.ndarray, stale_at: np.ndarray, here: float) -> int:
        """Measure the closest pairs at ``here`` (where the geometry is placed) and ahead,
        and raise their ``full`` and ``stale_at`` (per active pair) to what their local
        bounds certify; the configurations measured beyond ``here``."""
        polyline, collision = self.polyline, self.polyline.collision
        end = float(polyline.segments)
        chosen = np.argsort(full)[:self.CLOSEST]
        chosen = chosen[full[chosen] < end]
        if len(chosen) == 0:
            return 0
        others = np.delete(full, chosen)
        limit = min(end, float(others.min()) if len(others) else end)
        positions = [here]
        if self.spacing is not None:
            while len(positions) < self.POINTS and positions[-1] + self.spacing < limit:
                positions.append(positions[-1] + self.spacing)
        pairs = self.active[chosen]
        sides, slot = _sides_of(collision.pair_sides[pairs])
        measured = []
        for k, position in enumerate(positions):
            i, f = polyline.split(position)
            if k:
                collision.place(polyline.point(i, f))
            clearance = collision.pair_clearances(pairs) - self.kept[pairs]
            normals = collision.pair_normals(pairs)
            separation = collision.pair_separations(pairs, normals) - self.kept[pairs]
            measured.append((i, f, clearance, separation, normals,
                             collision.side_jacobians(sides)))
        self.distances += len(pairs) * len(positions)
        found = polyline.reach_local(sides, slot, measured, self.options)  # (2, points, pairs)
        # The chain: a measurement counts if the pair was certified up to its position.
        reach = found[0]
        best = np.maximum.accumulate(reach, axis=0)
        before = np.vstack([full[chosen], np.maximum(full[chosen], best)])  # (points + 1, pairs)
        at = np.array(positions)[:, None]
        broken = np.vstack([at > before[:-1], np.ones((1, len(chosen)), dtype=bool)])
        last = broken.argmax(axis=0)  # measurements 0 .. last - 1 count
        full[chosen] = before[last, np.arange(len(chosen))]
        counted = last > 0
        stale = found[1][np.maximum(last - 1, 0), np.arange(len(chosen))]
        stale_at[chosen] = np.where(counted, np.maximum(stale_at[chosen], stale), stale_at[chosen])
        # Next time, space the measurements by how far the closest pair's bounds reached.
        spans = reach - at
        spans = spans[np.isfinite(spans)]
        self.spacing = 0.9 * float(spans.min()) if len(spans) and spans.min() > 0 else None
        return len(positions) - 1


def _sides_of(pair_sides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sides (indices into the context's) of pairs with ``pair_sides`` (pairs, 2),
    once each, and each pair's two rows among them (pairs, 2). Plain Python: there are few."""
    listed = sorted(set(pair_sides.ravel().tolist()))
    row_of = {side: row for row, side in enumerate(listed)}
    rows = [row_of[side] for side in pair_sides.ravel().tolist()]
    return np.array(listed, dtype=int), np.array(rows, dtype=int).reshape(-1, 2)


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
    pairs = np.arange(len(collision.moving_pairs))
    sides, slot = _sides_of(collision.pair_sides)
    if normals is None:
        normals = collision.pair_normals(pairs)
    separation = collision.pair_separations(pairs, normals)
    values = polyline.local_values(sides, slot,
                                   [(0, 0.0, collision.side_jacobians(sides), normals)], len(steps))
    if along_normals:
        return separation, values["normal"][0]
    return values["isotropic"][0]


class _Polyline:
    """A polyline's steps and joint travel, and its pairs' bounds along it, for
    ``certify_polyline`` (the bound: module docstring).

    Consecutive segments that run (nearly) the same way form a run, with one unit
    direction d: each step is lambda d + e, lambda >= 0, so a side's first-order motion
    over it, |J (lambda d + e)|, is at most lambda |J d| + sum_j |e_j| r_j (|J_j| <= r_j,
    the sweep radius). That holds for any grouping; grouping the straight parts of a
    timed trajectory's samples leaves e at rounding level."""

    RUN_TOLERANCE = 1e-9  # 1 - cos of the angle between neighbours that stay in one run
    WINDOW = 64  # segments: a local bound is followed this far from a measurement; a pair
    # that has not used up its clearance by then is certified up to there

    def __init__(self, steps: np.ndarray, travel: np.ndarray, collision: CollisionContext,
                 points: np.ndarray | None = None) -> None:
        self.steps = steps  # (K - 1, nq) rad, signed
        self.collision = collision
        self.segments = len(steps)
        self.nq = steps.shape[1]
        self.vertices = points  # (K, nq): the polyline's points, for ``point``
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

    def split(self, position: float) -> tuple[int, float]:
        """(segment, fraction) of a polyline position (segment + fraction)."""
        i = min(int(position), self.segments - 1)
        return i, position - i

    def at(self, i: int, f: float) -> np.ndarray:
        """The joint travel (nq) at segment ``i``, fraction ``f``."""
        return self.travel[i, :self.nq] + f * self.rates[i, :self.nq]

    def point(self, i: int, f: float) -> np.ndarray:
        """The configuration (model order) at segment ``i``, fraction ``f``."""
        return self.vertices[i] + f * self.steps[i]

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

    def local_values(self, sides: np.ndarray, slot: np.ndarray, measured: list,
                     width: int) -> dict:
        """The local bounds of pairs from measurements, at the vertices of ``width``
        segments on from each (the first from the measurement's fraction; none past the
        polyline's end). ``sides``: the pairs' sides (indices into the context's), once
        each; ``slot``: (pairs, 2) the pairs' two rows among them; ``measured``: per
        measurement (segment, fraction, side Jacobians (sides, 2, 3, nq), unit normals
        (pairs, 3)). Arrays (measurements, pairs, width + 1), m: ``isotropic``, the sum of
        the sides' min(global, local); ``normal``, the bound along the normal; and for
        the steps' crossings ``sums`` (measurements, pairs, 4, width + 1) of the sides'
        global bound, local bound, spread growth squared and second-order part, and
        ``along`` the first order along the normal."""
        nq, count = self.nq, len(measured)
        i = np.array([m[0] for m in measured])
        f = np.array([m[1] for m in measured])
        jacobians = np.stack([m[2] for m in measured])  # (M, sides, 2, 3, nq)
        normals = np.stack([m[3] for m in measured])  # (M, pairs, 3)
        nsides, npairs = jacobians.shape[1], len(slot)
        # Per measurement, its window's steps (none past the end: zero steps) and vertices.
        step = np.minimum(i[:, None] + np.arange(width), self.segments - 1)  # (M, W)
        inside = i[:, None] + np.arange(width) < self.segments
        along = np.where(inside, self.along[step], 0.0)
        along[:, 0] *= 1.0 - f
        vertex = np.minimum(i[:, None] + np.arange(width + 1), self.segments)
        origin = self.travel[i] + f[:, None] * self.rates[i]  # (M, 2 nq)
        vertices = self.travel[vertex] - origin[:, None, :]  # (M, W + 1, 2 nq)
        vertices[:, 0] = 0.0
        directions = self.direction[self.run[step]].transpose(0, 2, 1)  # (M, nq, W)
        # Per side and step: lambda |J d| (the first order), cumulated; R . V, s . V and
        # the bound on e's motion, linear in the travel.
        speeds = (jacobians.reshape(count, -1, nq) @ directions).reshape(
            count, nsides, 2, 3, width)
        first = np.zeros((count, nsides, width + 1))
        np.cumsum(np.sqrt((speeds * speeds).sum(axis=3)).sum(axis=2) * along[:, None],
                  axis=2, out=first[:, :, 1:])
        functionals = _product(self.linear[sides].reshape(3 * nsides, 2 * nq),
                               vertices.reshape(-1, 2 * nq).T).reshape(
            nsides, 3, count, width + 1).transpose(2, 0, 1, 3)  # (M, sides, 3, W + 1)
        spread = functionals[:, :, 1]
        side = np.empty((count, nsides, 4, width + 1))
        side[:, :, 0] = functionals[:, :, 0]
        side[:, :, 3] = functionals[:, :, 2] + 0.5 * spread * spread
        side[:, :, 1] = first + side[:, :, 3]
        side[:, :, 2, :-1] = (spread[:, :, 1:] - spread[:, :, :-1]) ** 2
        side[:, :, 2, -1] = 0.0
        least = np.minimum(side[:, :, 0], side[:, :, 1])
        a, b = slot[:, 0], slot[:, 1]
        sums = side[:, a] + side[:, b]  # (M, pairs, 4, W + 1)
        isotropic = least[:, a] + least[:, b]
        # Along the normal: |n . J_c a| + |n x J_w a| per side, summed over the two.
        rows = _directional(jacobians[:, slot].reshape(count * npairs, 2, 2, 3, nq),
                            normals.reshape(-1, 3)).reshape(count, npairs * 8, nq)
        normal = (rows @ directions).reshape(count, npairs, 2, 4, width)
        rate = (np.abs(normal[:, :, :, 0]).sum(axis=2)
                + np.sqrt((normal[:, :, :, 1:] ** 2).sum(axis=3)).sum(axis=2))  # (M, pairs, W)
        along_normal = np.zeros((count, npairs, width + 1))
        np.cumsum(rate * along[:, None], axis=2, out=along_normal[:, :, 1:])
        return {"isotropic": isotropic, "sums": sums, "along": along_normal,
                "normal": np.minimum(sums[:, :, 0], along_normal + sums[:, :, 3])}

    def reach_local(self, sides: np.ndarray, slot: np.ndarray, measured: list,
                    options: CertifyOptions) -> np.ndarray:
        """(2, measurements, pairs): per measurement (segment, fraction, clearance,
        separation along the normal, normals, side Jacobians; ``_Lookahead.advance``) and
        pair, the polyline positions up to which one of its local bounds, isotropic or
        along the normal, stays within its clearance, and within the part of it past which
        it is measured again if some pair is; at most ``WINDOW`` segments on (inf: the
        end)."""
        width = min(self.WINDOW, self.segments - min(m[0] for m in measured))
        values = self.local_values(sides, slot, [(m[0], m[1], m[5], m[4]) for m in measured],
                                   width)
        i = np.array([m[0] for m in measured])[:, None]
        f = np.array([m[1] for m in measured])[:, None]
        # (2 bounds, 2 targets, M, pairs): isotropic, along n; whole clearance, then stale.
        targets = np.stack([_targets(np.stack([m[2] for m in measured]), options),
                            _targets(np.stack([m[3] for m in measured]), options)])
        isotropic, normal = values["isotropic"], values["normal"]
        over = ((isotropic[None, :, :, 1:] > targets[0][..., None])
                & (normal[None, :, :, 1:] > targets[1][..., None]))  # (2, M, pairs, W)
        # Not used up within the window: certified up to its end.
        found = np.broadcast_to(np.where(i + width < self.segments, i + width, np.inf).astype(float),
                                over.shape[:3]).copy()
        which, k, p = np.nonzero(over.any(axis=3))
        if len(which):
            seg = over[which, k, p].argmax(axis=1)  # the step where it crosses
            sums, along = values["sums"], values["along"]
            start, end = sums[k, p, :, seg], sums[k, p, :, seg + 1]  # (hits, 4)
            # Both bounds' crossings in one go: isotropic rows, then along n.
            start_n, end_n = start.copy(), end.copy()
            start_n[:, 1] = along[k, p, seg] + start[:, 3]
            end_n[:, 1] = along[k, p, seg + 1] + end[:, 3]
            tau = _crossing(np.vstack([start, start_n]), np.vstack([end, end_n]),
                            np.concatenate([targets[0][which, k, p], targets[1][which, k, p]]))
            tau = np.maximum(tau[:len(seg)], tau[len(seg):])
            i_k, f_k = i[k, 0], f[k, 0]
            found[which, k, p] = np.where(seg == 0, i_k + f_k + tau * (1.0 - f_k),
                                          i_k + seg + tau)
        return found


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
