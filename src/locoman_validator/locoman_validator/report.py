"""The report of a validation, and how a simulation fills it: over each simulated stretch,
collisions (every ``collision_period``), the arm's clearance (every ``clearance_period``),
the profiles asked for (every 10 ms) and every limit (joints, torques, tracking, SI loads).
Joint vectors in physical order unless named rooted; units: s, rad, N m, N, m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from locoman_common.scene import Scene
from locoman_validator.checks import (
    COLLISION,
    SELF_COLLISION,
    JointLimits,
    Recorder,
    Violation,
    check_joints,
    check_loads,
    check_torques,
    check_tracking,
)
from locoman_validator.geometry import GeometryContext, RobotGeometry
from locoman_validator.inputs import PlanInput, ValidationOptions
from locoman_validator.plant import Payload, RobotPlant, Stage
from locoman_validator.reference import tracked_reference
from locoman_validator.stepping import Steps
from locoman_validator.world import World


@dataclass
class Report:
    violations: list[Violation] = field(default_factory=list)
    max_torque_ratio: float = 0.0
    max_wrench_ratio: float = 0.0
    max_velocity_ratio: float = 0.0
    max_acceleration_ratio: float = 0.0
    max_tracking_ratio: float = 0.0  # the largest tracking error over its tolerance
    min_clearance: float = float("inf")  # m, the arm's (see GeometryContext.clearance)
    clearance_pair: str = ""
    simulated_duration: float = 0.0
    tolerances: dict[str, float] = field(default_factory=dict)
    profile_times: list[float] = field(default_factory=list)  # when asked, every 10 ms
    positions: list[np.ndarray] = field(default_factory=list)  # physical order, rad
    velocities: list[np.ndarray] = field(default_factory=list)
    torques: list[np.ndarray] = field(default_factory=list)  # applied, N m
    wrenches: list[tuple[float, str, np.ndarray]] = field(default_factory=list)  # (t, SI, [f, m])

    @property
    def valid(self) -> bool:
        return not self.violations


class ValidatorModels(Protocol):
    """What a simulation and its report read of their validator (``simulate.Validator``):
    built once per scene, but for ``options`` and ``actual``, which a copy may change."""
    scene: Scene
    options: ValidationOptions
    nominal: RobotPlant  # the controller's model
    actual: RobotPlant  # the simulated plant (heavier by options.model_uncertainty)
    geometry: RobotGeometry
    limits: JointLimits
    si_limits: dict  # end effector -> its SI type's limits


class ReportWriter:
    """Checks the stretches one simulation of ``plan`` runs, into ``recorder`` and
    ``report``; ``profiles``: record the profiles too."""

    def __init__(self, models: ValidatorModels, plan: PlanInput, v_ref: np.ndarray,
                 a_ref: np.ndarray, recorder: Recorder, report: Report, profiles: bool) -> None:
        self.scene, self.options, self.plant = models.scene, models.options, models.nominal
        self.limits, self.si_limits = models.limits, models.si_limits
        self.plan, self.v_ref, self.a_ref = plan, v_ref, a_ref
        self.recorder, self.report, self.profiles = recorder, report, profiles

    def record(self, stage: Stage, geometry: GeometryContext, world: World,
               times: np.ndarray, steps: Steps, count: int, effort: np.ndarray) -> None:
        """Collisions, clearance, profiles and limits over the simulated steps."""
        options, plant = self.options, self.plant
        check_every = max(1, int(round(options.collision_period * options.rate)))
        clearance_every = max(1, int(round(options.clearance_period * options.rate)))
        to_physical = stage.rooted.model_of_physical
        previous = None
        for k in range(0, count, check_every):
            if previous is not None and np.array_equal(steps.q[k], previous):
                continue  # the same state as the last check
            previous = steps.q[k]
            if k < steps.held:
                q, _ = plant.held_state(steps.q[k][to_physical], steps.v[k][to_physical],
                                        stage.anchors[0])
            else:
                q = steps.free_q[k]
            self.collisions(geometry, q, float(times[k]))
            if k % clearance_every == 0:
                self.clearance(geometry, q)
        if self.profiles:
            for k in range(0, count, max(1, int(round(0.01 * options.rate)))):
                self.profile(stage, world, float(times[k]), steps, k, effort)
        self.check(stage, world, times, steps.q[:count][:, to_physical],
                   steps.v[:count][:, to_physical], steps.a[:count][:, to_physical],
                   steps.tau[:count][:, to_physical], steps.anchor[:count], steps.grasp[:count])

    def check(self, stage, world, times, qs, vs, accs, taus, anchor_loads, grasp_loads) -> None:
        """Every limit over a simulated stretch (joint vectors in physical order)."""
        options, report, recorder, limits = self.options, self.report, self.recorder, self.limits
        q_refs = tracked_reference(self.plan.t, self.plan.q, self.v_ref, self.a_ref, times)[0]
        velocity, acceleration = check_joints(recorder, limits, times, qs, vs, accs, options,
                                              commanded=False)
        report.max_velocity_ratio = max(report.max_velocity_ratio, velocity)
        report.max_acceleration_ratio = max(report.max_acceleration_ratio, acceleration)
        report.max_torque_ratio = max(report.max_torque_ratio,
                                      check_torques(recorder, limits, times, taus, options))
        report.max_tracking_ratio = max(report.max_tracking_ratio, check_tracking(
            recorder, limits.names, times, qs, q_refs, options.tracking_tolerance))
        loaded = [(self.load_subject(world, anchor.interface), self.si_limits[anchor.interface],
                   anchor_loads[:, i]) for i, anchor in enumerate(stage.anchors)]
        loaded += [(f"{p.end_effector}|{self.grasp_interface(world, p)}",
                    self.si_limits[p.end_effector], grasp_loads[:, i])
                   for i, p in enumerate(stage.payloads)]
        for subject, limits_si, loads in loaded:
            worst = check_loads(recorder, times, loads, limits_si, subject, options.wrench_tolerance)
            report.max_wrench_ratio = max(report.max_wrench_ratio, worst)

    def load_subject(self, world: World, ee: str) -> str:
        mate = world.graph.mate.get(ee, ("",))[0]
        return ee if mate in self.scene.supports or not mate else f"{ee}|{mate}"

    def grasp_interface(self, world: World, payload: Payload) -> str:
        return world.graph.mate.get(payload.end_effector, (payload.object_id,))[0]

    def collisions(self, geometry: GeometryContext, q: np.ndarray, time: float) -> None:
        for a, b, self_collision in geometry.colliding_pairs(q):
            self.recorder.add(SELF_COLLISION if self_collision else COLLISION, time, f"{a}|{b}",
                              0.0, 0.0, f"{a} and {b} intersect.")

    def clearance(self, geometry: GeometryContext, q: np.ndarray) -> None:
        distance, pair = geometry.clearance(q)
        if distance < self.report.min_clearance:
            self.report.min_clearance, self.report.clearance_pair = distance, pair

    def profile(self, stage: Stage, world: World, time: float, steps: Steps, k: int,
                effort: np.ndarray) -> None:
        report, to_physical = self.report, stage.rooted.model_of_physical
        report.profile_times.append(time)
        report.positions.append(steps.q[k][to_physical])
        report.velocities.append(steps.v[k][to_physical])
        report.torques.append(np.clip(steps.tau[k], -effort, effort)[to_physical])
        for i, anchor in enumerate(stage.anchors):
            report.wrenches.append((time, self.load_subject(world, anchor.interface),
                                    steps.anchor[k, i].copy()))
        for i, payload in enumerate(stage.payloads):
            report.wrenches.append((time, f"{payload.end_effector}|"
                                    f"{self.grasp_interface(world, payload)}",
                                    steps.grasp[k, i].copy()))
