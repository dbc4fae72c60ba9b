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
    # Per active pair: the polyline position (segment + fraction) up to which its bound
    # stays within its whole last measured clearance, and the one past which it is worth
    # measuring again when some pair needs a measurement.
    full, stale_at = polyline.reach(active, 0, 0.0, measured[active], options)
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
        full[stale], stale_at[stale] = polyline.reach(pairs, i, f, clearance, options)


def motion_bound(collision: CollisionContext, points: np.ndarray) -> np.ndarray:
    """(moving pairs, K) m: per pair of ``collision.moving_pairs``, the bound (module
    docstring) on how much its distance can have changed from ``points[0]`` to each vertex
    of the polyline through ``points`` (K, nq; model order, rad), from the configuration
    measured at ``points[0]``: the sum over the pair's sides of min(global, local)."""
    points = np.asarray(points, dtype=float)
    steps = np.diff(points, axis=0)
    travel = np.vstack([np.zeros(points.shape[1]), np.cumsum(np.abs(steps), axis=0)])
    polyline = _Polyline(steps, travel, collision)
    collision.place(points[0])
    sides = np.arange(len(collision.side_radii))
    values = polyline.values(sides, collision.side_jacobians(sides), 0, 0.0, len(steps),
                             np.zeros((len(sides), 1)))
    least = np.minimum(values[:, 0], values[:, 1])
    return least[collision.pair_sides[:, 0]] + least[collision.pair_sides[:, 1]]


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
    WINDOW = 64  # segments: a bound is followed this far from a measurement, then ...
    GROWTH = 4  # ... this many times further, at most; a pair that has not used up its
    # clearance by then is measured again there.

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

    def split(self, position: float) -> tuple[int, float]:
        """(segment, fraction) of a polyline position (segment + fraction)."""
        i = min(int(position), self.segments - 1)
        return i, position - i

    def at(self, i: int, f: float) -> np.ndarray:
        """The joint travel (nq) at segment ``i``, fraction ``f``."""
        return self.travel[i, :self.nq] + f * self.rates[i, :self.nq]

    def values(self, sides: np.ndarray, jacobians: np.ndarray, i: int, f: float, stop: int,
               carried: np.ndarray, offset: int | None = None) -> np.ndarray:
        """(sides, 3, W + 1): per side of ``sides`` (indices into the context's sides),
        measured at segment ``i``, fraction ``f`` (the geometry placed there), at the
        vertices of segments ``offset`` (default i, from f) to ``stop``: the global bound,
        the local bound, and (but at the last vertex) the square of the spread's growth
        over the next segment, m. ``carried``: (sides, 1), the local bound's first-order
        sum over the runs at vertex ``offset`` (0 for offset i), updated to ``stop``."""
        offset = i if offset is None else offset
        nsides, nq = len(sides), self.nq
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
        speeds = _product(jacobians.reshape(-1, nq),
                          self.direction[low:run_of[-1] + 1].T).reshape(nsides, 2, 3, -1)
        per_run = np.sqrt((speeds * speeds).sum(axis=2)).sum(axis=1)  # (sides, runs)
        out = np.empty((nsides, 3, width))
        out[:, 1, 0] = carried[:, 0]
        np.cumsum(per_run[:, run_of - low] * along, axis=1, out=out[:, 1, 1:])
        out[:, 1, 1:] += carried
        carried[:] = out[:, 1, -1:]
        # The global bound R . V, the spread s . V, and the bound on e's motion.
        functionals = _product(self.linear[sides].reshape(3 * nsides, 2 * nq),
                               vertices.T).reshape(nsides, 3, width)
        spread = functionals[:, 1]
        out[:, 0] = functionals[:, 0]
        out[:, 1] += functionals[:, 2] + 0.5 * spread * spread
        out[:, 2, :-1] = spread[:, 1:] - spread[:, :-1]
        out[:, 2, :-1] *= out[:, 2, :-1]
        out[:, 2, -1] = 0.0
        return out

    def reach(self, pairs: np.ndarray, i: int, f: float, clearance: np.ndarray,
              options: CertifyOptions) -> tuple[np.ndarray, np.ndarray]:
        """For ``pairs`` (indices into ``moving_pairs``) measured at segment ``i``, fraction
        ``f`` (the geometry placed there) with ``clearance`` (m): the polyline positions up
        to which their bound stays within the clearance, and within the part of it past
        which they are measured again if some pair is (inf: the end comes first)."""
        count = len(pairs)
        # The pairs' sides, once each; a pair's bound is the sum of its two sides'.
        marked = np.zeros(len(self.linear), dtype=bool)
        pair_sides = self.collision.pair_sides[pairs]
        marked[pair_sides] = True
        sides = np.flatnonzero(marked)
        slot = (np.cumsum(marked) - 1)[pair_sides]  # (pairs, 2): rows of ``sides``
        spare = np.maximum(options.refresh_fraction * clearance, options.min_clearance)
        targets = np.stack([clearance, clearance - spare])  # (2, pairs): full, stale
        found = np.full((2, count), np.inf)
        rows = np.arange(count)  # the pairs still looking for a crossing
        carried = np.zeros((len(sides), 1))
        jacobians = self.collision.side_jacobians(sides)  # (sides, 2, 3, nq)
        offset, stop = i, min(self.segments, i + self.WINDOW)
        for window in range(_HORIZON):
            values = self.values(sides, jacobians, i, f, stop, carried, offset)
            least = np.minimum(values[:, 0], values[:, 1])
            a, b = slot[rows, 0], slot[rows, 1]
            over = (least[a] + least[b])[None, :, 1:] > targets[:, rows, None]  # (2, rows, W)
            which, hit = np.nonzero(over.any(axis=2) & np.isinf(found[:, rows]))
            if len(which):
                seg = over[which, hit].argmax(axis=1)  # the window step where it crosses
                tau = _crossing(values[a[hit], :, seg], values[a[hit], :, seg + 1],
                                values[b[hit], :, seg], values[b[hit], :, seg + 1],
                                targets[which, rows[hit]])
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
        return found[0], found[1]


# Windows of a reach: a pair not past its target within them is measured again there.
_HORIZON = 2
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


def _crossing(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray,
              target: np.ndarray) -> np.ndarray:
    """Per pair, the largest t in [0, 1] at which a step's bound, the sum over its two
    sides of min(global, local), is still at most ``target``. ``a0``, ``a1`` (pairs, 3):
    the first side's ``_Polyline.values`` at the step's two ends, ``b0``, ``b1`` the
    second's. Along the step a side's global bound is g0 + (g1 - g0) t and its local one
    l0 + (l1 - l0 - q) t + q t^2, q half the spread's growth squared; the sum of the mins
    is the min of the four sums, so t is the largest of their four crossings."""
    # Per side: global (constant, slope) and local (constant, slope, square).
    a_square, b_square = 0.5 * a0[:, 2], 0.5 * b0[:, 2]
    a_global, b_global = (a0[:, 0], a1[:, 0] - a0[:, 0]), (b0[:, 0], b1[:, 0] - b0[:, 0])
    a_local = (a0[:, 1], a1[:, 1] - a0[:, 1] - a_square)
    b_local = (b0[:, 1], b1[:, 1] - b0[:, 1] - b_square)
    zero = np.zeros_like(a_square)
    # The four sums (global or local on each side), as rows.
    c0 = np.stack([a_global[0] + b_global[0], a_global[0] + b_local[0],
                   a_local[0] + b_global[0], a_local[0] + b_local[0]])
    c1 = np.stack([a_global[1] + b_global[1], a_global[1] + b_local[1],
                   a_local[1] + b_global[1], a_local[1] + b_local[1]])
    c2 = np.stack([zero, b_square, a_square, a_square + b_square])
    room = target - c0
    # The root of c2 t^2 + c1 t = room in its stable form; negative room gives t < 0.
    root = np.sqrt(np.maximum(c1 * c1 + 4.0 * c2 * room, 0.0))
    t = 2.0 * room / np.maximum(c1 + root, 1e-300)
    return np.clip(t.max(axis=0), 0.0, 1.0)
