"""Validation by simulation: the whole plan on the validator's own free-floating plant,
held by rigid constraints at its latched SIs, under a joint controller, with the latch
commands replayed against the latch graph and every constraint checked.

The controller tracks the reference with PID plus inverse-dynamics feed-forward (computed
torque, on the validator's nominal model, taking a latched SI as its fixed base: the one
that stays latched longest); its torques are saturated at the drives' limits. The integral
term (``ki``, with anti-windup at the drives' limits) takes out the sag of a plant heavier
than the model; when the base moves to another SI while both hold, the feed-forward is
blended from the old base's model to the new one's over ``transfer_time`` (bumpless
transfer). The plant integrates the constrained forward dynamics at ``rate`` (velocities
by Euler, positions by the trapezoidal rule: exact for a step's constant acceleration),
and its constraint forces are the SI loads. Where the controller's torques are within the
limits, the models are equal and one SI holds the robot, forward dynamics of those torques
gives back the controller's accelerations exactly, so it is not run again. A stretch where
the reference stands still and the simulated robot is stationary (joint and base
velocities below 1e-9, accelerations below 1e-6) is a fixed point: it is copied, not
integrated again.

Independent of the planner: the validator imports nothing of locoman_planner. From
locoman_common it takes error codes, the scene and robot files read into plain data, and
contact states; its plant, collision model and SI mating geometry are its own.
Units: s, rad, rad/s, rad/s^2, N m, N, m.

Here the plan is checked as given (``inputs``, then its commanded trajectory); the
simulation is ``simulation``'s, its integration ``stepping``'s, and the checks of what it
simulates fill the ``report``'s ``Report``.
"""

from __future__ import annotations

import copy

import numpy as np

from locoman_common.config import read_text
from locoman_common.errors import Outcome
from locoman_common.scene import Scene
from locoman_validator.assembly import assembled_urdf
from locoman_validator.checks import (
    JointLimits,
    Recorder,
    Violation,
    check_joints,
    check_trajectory,
)
from locoman_validator.geometry import RobotGeometry
from locoman_validator.inputs import LatchCommand, PlanInput, ValidationOptions, check_plan
from locoman_validator.plant import RobotPlant
from locoman_validator.report import Report
from locoman_validator.robustness import Robustness, robustness
from locoman_validator.simulation import Simulation
from locoman_validator.split import check_split, split_commands

__all__ = ["LatchCommand", "PlanInput", "Report", "Robustness", "ValidationOptions", "Validator",
           "Violation", "held_one_period"]


class Validator:
    """Checks plans in one scene; the plant and its collision model are built once."""

    def __init__(self, scene: Scene, options: ValidationOptions) -> None:
        self.scene, self.options = scene, options
        config = scene.robot.config
        names = list(scene.robot.joint_names)
        interface_links = {ee.id: ee.interface_link for ee in config.end_effectors.values()}
        text = assembled_urdf(read_text(config.urdf, "URDF"), config.modular,
                              config.modular.assemblies[config.assembly] if config.modular
                              else None)
        self.nominal = RobotPlant(config.urdf, names, interface_links, scene.gravity, text=text)
        self.actual = self.nominal if options.model_uncertainty == 0 else RobotPlant(
            config.urdf, names, interface_links, scene.gravity, 1.0 + options.model_uncertainty,
            text=text)
        home = np.array([config.home.get(n, 0.0) for n in names])
        self.geometry = RobotGeometry(self.nominal, home, options.contact_penetration)
        default = config.acceleration_limits["*"]
        self.limits = JointLimits(names, self.nominal.lower, self.nominal.upper,
                                  self.nominal.velocity_limit,
                                  np.array([config.acceleration_limits.get(n, default)
                                            for n in names]), self.nominal.effort_limit)
        self.si_limits = {ee.id: config.si_limits[ee.si_type]
                          for ee in config.end_effectors.values()}

    # --- the plan -------------------------------------------------------------------

    def validate(self, plan: PlanInput, profiles: bool = False,
                 should_stop=None) -> Outcome[Report]:
        """Simulate ``plan`` and report every constraint it breaks; INVALID_GOAL when it
        cannot be simulated, CANCELED when ``should_stop()`` turns true."""
        options = self.options
        # A reconfiguration's last commands latch or unlatch modules: split.py checks them,
        # after the motion (simulated on this assembly's plant) and the other commands.
        on_mates, others = split_commands(self.scene, plan.latches)
        if on_mates:
            plan = copy.copy(plan)
            plan.latches = others
        checked = check_plan(self.scene, plan, options)
        if not checked.ok:
            return checked
        if len(plan.t) == 1:
            plan = held_one_period(plan, 1.0 / options.rate)
        order = [plan.joint_names.index(n) for n in self.limits.names]
        plan = copy.copy(plan)
        plan.q = np.asarray(plan.q, dtype=float)[:, order]
        plan.v = None if plan.v is None or np.shape(plan.v) != plan.q.shape \
            else np.asarray(plan.v, dtype=float)[:, order]
        plan.a = None if plan.a is None or np.shape(plan.a) != plan.q.shape \
            else np.asarray(plan.a, dtype=float)[:, order]
        recorder = Recorder()
        report = Report(tolerances=options.tolerances())
        if not check_trajectory(recorder, self.limits.names, plan.t, plan.q, plan.v, plan.a,
                                self.limits.velocity):
            report.violations = recorder.violations()
            return Outcome.success(report)
        v_ref = plan.v if plan.v is not None else np.gradient(plan.q, plan.t, axis=0)
        a_ref = plan.a if plan.a is not None else np.gradient(v_ref, plan.t, axis=0)
        check_joints(recorder, self.limits, plan.t, plan.q, v_ref, a_ref, options, commanded=True)
        run = Simulation(self, plan, v_ref, a_ref, recorder, report, profiles, should_stop)
        outcome = run.simulate()
        if not outcome.ok:
            return outcome
        if on_mates:
            check_split(self.scene, plan, on_mates, options, recorder, report)
        report.violations = recorder.violations()
        return Outcome.success(report)

    def robustness(self, plan: PlanInput, should_stop=None) -> Outcome[Robustness]:
        """The largest model uncertainty (fraction, to 0.005, in [0, 0.5]) under which
        ``plan`` stays valid and the limit that binds first: see ``robustness.py``."""
        return robustness(self, plan, should_stop)


def held_one_period(plan: PlanInput, period: float) -> PlanInput:
    """A plan of one point (the empty plan of a goal already met: its start at 0 s) as
    that point held for one control ``period`` (s): what the robot does while it runs, so
    every check of a rest applies to it (limits, collisions, torques and SI loads of
    holding still, grounding, the start). Velocities and accelerations given are kept: a
    point that claims to move is not at rest, and the checks say so."""
    held = copy.copy(plan)
    held.t = np.array([0.0, period])
    held.q = np.repeat(np.asarray(plan.q, dtype=float), 2, axis=0)
    held.v = None if plan.v is None else np.repeat(np.asarray(plan.v, dtype=float), 2, axis=0)
    held.a = None if plan.a is None else np.repeat(np.asarray(plan.a, dtype=float), 2, axis=0)
    return held
