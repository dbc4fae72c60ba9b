"""The integration of the plant under the joint controller, step by step at the
validator's rate, in one latch state: on the controller's own tree held at its base SI
(``held_steps``), on the free-floating plant under its constraints (``free_steps``), or
unrecorded while the start settles (``settle``). Velocities by Euler, positions by the
trapezoidal rule (exact for a step's constant acceleration). A stretch where the reference
stands still and the robot is stationary (velocities below ``STILL_VELOCITY``,
accelerations below ``STILL_ACCELERATION``) is a fixed point: copied, not integrated again.
Joint vectors in the controller's rooted order unless named plant order.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin

from locoman_validator.inputs import ValidationOptions
from locoman_validator.plant import Stage, project_on_anchor

STILL_VELOCITY, STILL_ACCELERATION = 1e-9, 1e-6  # a stationary robot, for the fixed point
RUNAWAY = 50.0  # rad/s or m/s: the simulation has diverged


class Steps:
    """What the simulation records at each step of a chunk: joint vectors in the
    controller's rooted order; plant states for the steps past ``held``."""

    def __init__(self, count: int, stage: Stage) -> None:
        nj = stage.plant_model.nv - 6
        self.q, self.v, self.a, self.tau = (np.empty((count, nj)) for _ in range(4))
        self.anchor = np.zeros((count, len(stage.anchors), 6))
        self.grasp = np.zeros((count, len(stage.payloads), 6))
        self.free_q = np.empty((count, stage.plant_model.nq))
        self.z = np.empty((count, nj))  # the controller's integral before each step
        self.held = count  # steps before this one ran on the held model


class Sensing:
    """A dispersed plant's sensing and actuation: the controller reads joint positions with
    the sensor's noise (``sigma`` rad, drawn from ``rng`` step by step), and its torques act
    ``delay`` control steps later (the first torque acts until then). The pending torques
    are kept in physical order, across latch states."""

    def __init__(self, sigma: float, delay: int, rng: np.random.Generator) -> None:
        self.sigma, self.delay, self.rng = sigma, delay, rng
        self.pending: deque[np.ndarray] = deque()

    def read(self, q: np.ndarray) -> np.ndarray:
        if not self.sigma:
            return q
        return q + self.sigma * self.rng.standard_normal(len(q))

    def act(self, tau: np.ndarray, to_physical: np.ndarray, to_rooted: np.ndarray
            ) -> np.ndarray:
        """The torque (rooted order) the drives apply at this step, ``tau`` asked now."""
        self.pending.append(tau[to_physical].copy())
        while len(self.pending) > self.delay + 1:
            self.pending.popleft()
        return self.pending[0][to_rooted]


def held_steps(options: ValidationOptions, stage: Stage, steps: Steps, q: np.ndarray,
               v: np.ndarray, reference: np.ndarray, targets: np.ndarray,
               still_until: np.ndarray, z: np.ndarray, dt: float
               ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The robot held at the controller's base SI, with the controller's model: the
    joints do what the controller asks (rooted order). Returns how many steps ran
    (fewer when the simulation runs away), the joint state and the integral after
    them. (A drive that saturates sends the steps from there to ``free_steps``, so the
    integral's anti-windup does not apply here.)"""
    kp, kd, ki, half_dt = options.kp, options.kd, options.ki, 0.5 * dt
    z = z.copy()
    Z = steps.z
    control, payloads = stage.control, stage.payloads
    check_every = max(1, int(round(options.collision_period * options.rate)))
    Q, V, A, T, L, G = steps.q, steps.v, steps.a, steps.tau, steps.anchor, steps.grasp
    count = len(reference)
    k = 0
    while k < count:
        Q[k], V[k], Z[k] = q, v, z
        error = targets[k] - q
        a = reference[k] - kp * q - kd * v + ki * z
        T[k], L[k, 0] = control(q, v, a)
        A[k] = a
        if payloads:
            G[k] = stage.control_grasps()
        end = still_until[k]
        if end > k and np.abs(v).max() < STILL_VELOCITY \
                and np.abs(a).max() < STILL_ACCELERATION \
                and ki * np.abs(error).max() * (end - k + 1) * dt < STILL_ACCELERATION:
            # A stationary robot on a still reference stays where it is (and so does
            # the integral, to within a change of the acceleration below the bound).
            rows = slice(k + 1, end + 1)
            Q[rows], V[rows], A[rows], T[rows], L[rows], G[rows] = q, v, a, T[k], L[k], G[k]
            Z[rows] = z
            z = z + error * (end - k + 1) * dt
            k = end + 1
            continue
        z = z + error * dt
        # Trapezoidal positions: exact for the constant acceleration of one step.
        v_next = v + a * dt
        q = q + (v + v_next) * half_dt
        v = v_next
        if k % check_every == 0 and not np.abs(v).max() <= RUNAWAY:  # NaN fails too
            return k + 1, q, v, z
        k += 1
    return count, q, v, z


def free_steps(options: ValidationOptions, stage: Stage, steps: Steps, q: np.ndarray,
               v: np.ndarray, reference: np.ndarray, targets: np.ndarray,
               still_until: np.ndarray, effort: np.ndarray, dt: float, first: int,
               z: np.ndarray, blend: np.ndarray | None, z_old: np.ndarray,
               sensing: Sensing | None = None
               ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The free-floating plant under constraints, from step ``first`` (plant state;
    recorded in rooted order), from the integral ``z`` (rooted order); ``blend``: the
    new base's share of the feed-forward at each step during a transfer, the old base's
    model asking with the integral ``z_old`` it had at the transfer; ``sensing``: the
    noise and delay of a dispersed plant (None: exact and at once). Returns the steps
    that ran, the state and the integral after them."""
    kp, kd, ki, half_dt = options.kp, options.kd, options.ki, 0.5 * dt
    z = z.copy()
    Z = steps.z
    model, control, forward = stage.plant_model, stage.control, stage.forward
    # Rooted-order vectors from plant-order ones, and back.
    to_rooted, to_plant = stage.plant_of_rooted, stage.rooted_of_plant
    check_every = max(1, int(round(options.collision_period * options.rate)))
    project_every = max(1, int(round(options.clearance_period * options.rate)))
    primary = stage.anchors[0] if stage.anchors else None
    Q, V, A, T, L, G = steps.q, steps.v, steps.a, steps.tau, steps.anchor, steps.grasp
    F = steps.free_q
    # In a closed chain (two SIs or more on the structure) a joint's position error is
    # the chain's geometry the constraints hold (within the latches' capture range), not
    # a load the model misses: the integral holds, or it would wind up against them.
    integrating = 1.0 if len(stage.anchors) == 1 else 0.0
    count = len(reference)
    k = first
    rooted_of_physical = stage.rooted.physical_of_model
    physical_of_rooted = stage.rooted.model_of_physical
    while k < count:
        qr, vr = q[7:][to_rooted], v[6:][to_rooted]
        Q[k], V[k], F[k], Z[k] = qr, vr, q, z
        read = qr if sensing is None else sensing.read(qr)
        error = targets[k] - read
        pd = reference[k] - kp * read - kd * vr
        tau, _ = control(read, vr, pd + ki * z)
        share = 1.0 if blend is None else blend[k]
        if share < 1.0:
            old = stage.control_previous(read, vr, pd + ki * z_old)
            tau = old + share * (tau - old)
        if sensing is not None:
            tau = sensing.act(tau, physical_of_rooted, rooted_of_physical)
        T[k] = tau
        acceleration, wrenches = forward(q, v, np.clip(tau, -effort, effort)[to_plant])
        A[k] = acceleration[6:][to_rooted]
        for i, w in enumerate(wrenches):
            L[k, i] = w
        if stage.payloads:
            G[k] = stage.plant_grasps(q, v, acceleration)
        end = still_until[k]
        if (blend is not None and blend[k] < 1.0) or sensing is not None:
            end = k  # the torques change (a transfer, noise, a delay): no fixed point
        if end > k and np.abs(v).max() < STILL_VELOCITY \
                and np.abs(acceleration).max() < STILL_ACCELERATION \
                and (np.abs(tau) <= effort).all() \
                and ki * np.abs(error).max() * (end - k + 1) * dt < STILL_ACCELERATION:
            rows = slice(k + 1, end + 1)
            Q[rows], V[rows], A[rows], T[rows], L[rows], G[rows] = \
                qr, vr, A[k], tau, L[k], G[k]
            F[rows], Z[rows] = q, z
            z = z + integrating * error * (end - k + 1) * dt
            k = end + 1
            continue
        z = z + integrating * integrable(error, tau, effort) * dt
        v_next = v + acceleration * dt
        q = pin.integrate(model, q, (v + v_next) * half_dt)
        v = v_next
        if k % check_every == 0 and not np.abs(v).max() <= RUNAWAY:
            return k + 1, q, v, z
        if primary is not None and k % project_every == 0:
            project_on_anchor(model, stage.plant_data, q, v,
                              stage.si_frames[0], primary.pose)
        k += 1
    return count, q, v, z


def settle(options: ValidationOptions, stage: Stage, effort: np.ndarray, q: np.ndarray,
           v: np.ndarray, longest: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant state q, v (plant order) let settle under the controller holding it, up to
    ``longest`` s or until it is stationary, with the controller's integral then (rooted
    order); ``effort``: the drives' torque limits (rooted order)."""
    dt = 1.0 / options.rate
    to_rooted, to_plant = stage.plant_of_rooted, stage.rooted_of_plant
    target = q[7:][to_rooted].copy()
    z = np.zeros(len(target))  # the integral, rooted order
    for k in range(int(longest * options.rate)):
        if k % 100 == 0:
            project_on_anchor(stage.plant_model, stage.plant_data, q, v,
                              stage.si_frames[0], stage.anchors[0].pose)
        qr, vr = q[7:][to_rooted], v[6:][to_rooted]
        error = target - qr
        tau, _ = stage.control(qr, vr, options.kp * error - options.kd * vr + options.ki * z)
        acceleration, _ = stage.forward(q, v, np.clip(tau, -effort, effort)[to_plant])
        if np.abs(v).max() < STILL_VELOCITY \
                and np.abs(acceleration).max() < STILL_ACCELERATION \
                and options.ki * np.abs(error).max() < STILL_ACCELERATION:
            break
        z += integrable(error, tau, effort) * dt
        v_next = v + acceleration * dt
        q = pin.integrate(stage.plant_model, q, (v + v_next) * dt / 2)
        v = v_next
    return q, v, z


def integrable(error: np.ndarray, tau: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """The part of the position ``error`` the integral may take in (anti-windup): none on
    a joint whose drive saturates (asked more than ``effort``) in the direction the error
    would push the integral."""
    return np.where((np.abs(tau) > effort) & (error * tau > 0), 0.0, error)
