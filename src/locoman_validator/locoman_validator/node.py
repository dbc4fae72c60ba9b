"""The validator node: /locoman/validate_plan (service), the validation layer.

Thin: it reads the Plan message into the validator's PlanInput, runs the simulation, and
turns the report into response fields. It builds its plant once, at start.

It checks every plan in the latest world state on world_state (transient local: the
executor's, after the plans it executed), or in the scene file's initial state until one
has come: a plan's start (its start_latches; a plan without them is taken to start in that
world) that places an object elsewhere is START_MISMATCH naming it.

On request (measure_robustness) it also measures how much model error the plan survives
(``Validator.robustness``: the plant heavier by up to 50 %, bisected to 0.5 %) and names
the limit that binds first. With ``dispersions`` > 0 it runs a dispersion study of the plan
(``study.run_study``) on the Dask cluster at ``dask_scheduler`` ("" = a LocalCluster of this
machine's cores, started at the first study and kept), and answers its reduction.

Its parameters can be set at run time (the next request uses them), except scene_file,
model_uncertainty and contact_penetration, which the plant and its collision model are
built with (read-only). When the node is asked to stop, a simulation in progress is cut
short and answered NOT_AVAILABLE "shutting down", as are requests that arrive meanwhile.
"""

from __future__ import annotations

import threading
import time
from dataclasses import fields

import numpy as np
from geometry_msgs.msg import Wrench
from locoman_msgs.msg import Violation, WrenchProfile
from locoman_msgs.srv import ValidatePlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from locoman_common.cluster import close_client, open_client
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.durations import duration_msg, seconds
from locoman_common.ros.parameters import (
    ConfigurationError,
    apply_parameter_changes,
    declare_float,
    declare_int,
    declare_string,
    load_scene_parameter,
)
from locoman_common.ros.runtime import LocomanNode, guarded, run_node
from locoman_common.ros.state_messages import plan_scene_from_msg, plan_start_from_msg
from locoman_common.scene import read_scene
from locoman_validator.dispersion import DispersionOptions
from locoman_validator.simulate import LatchCommand, PlanInput, ValidationOptions, Validator
from locoman_validator.study import RATIOS, StudyResult, run_study

# Parameter descriptions; every ValidationOptions field is a parameter of the same name.
_DESCRIPTIONS = {
    "rate": "Forward-dynamics integration rate, Hz.",
    "kp": "Controller position gain on top of inverse dynamics, 1/s^2.",
    "kd": "Controller velocity gain, 1/s.",
    "ki": "Controller integral gain on the joint position error, 1/s^3 (0 = PD only).",
    "transfer_time": "Bumpless transfer: time the feed-forward blends from the old base SI's "
                     "model to the new one's, s (0 = an instant switch).",
    "collision_period": "Plan time between collision checks, s.",
    "clearance_period": "Plan time between clearance measurements, s.",
    "position_tolerance": "Tolerance on joint position limits, rad (0 = exact).",
    "velocity_tolerance": "Tolerance on joint velocity limits, fraction (0 = exact).",
    "acceleration_tolerance": "Tolerance on joint acceleration limits, fraction (0 = exact).",
    "torque_tolerance": "Tolerance on drive torque limits, fraction (0 = exact).",
    "wrench_tolerance": "Tolerance on SI load limits, fraction (0 = exact).",
    "tracking_tolerance": "Largest allowed tracking error of the controller, rad.",
    "contact_penetration": "Overlap of touching bodies not counted as a collision, m.",
    "latch_position_tolerance": "Capture range of a latch, m.",
    "latch_angle_tolerance": "Capture range of a latch, rad.",
    "rest_velocity_tolerance": "Joint speed below which the robot is at rest for a latch, rad/s.",
    "model_uncertainty": "Plant masses and inertias this much heavier than the model's, fraction.",
    "max_plan_duration": "Longest plan accepted, s.",
    "max_points": "Most trajectory points accepted.",
}
_RANGES = {"rate": (100.0, 100000.0), "max_points": (2.0, 1e8)}
# What the plant and its collision model are built with, once.
_READ_ONLY = ("model_uncertainty", "contact_penetration")


class ValidatorNode(LocomanNode):
    def __init__(self) -> None:
        super().__init__("validator")
        scene_file = declare_string(
            self, "scene_file", "config/scenes/mosar_demonstrator.yaml",
            "Scene YAML (absolute, or relative to the project root); it names its robot.")
        self.scene = load_scene_parameter(self, scene_file, read_scene)
        defaults = ValidationOptions()
        values = {}
        for f in fields(ValidationOptions):
            low, high = _RANGES.get(f.name, (0.0, 1e9))
            value = declare_float(self, f.name, float(getattr(defaults, f.name)),
                                  _DESCRIPTIONS[f.name], low, high,
                                  read_only=f.name in _READ_ONLY)
            values[f.name] = value
        try:
            self._apply(values)
        except ValueError as error:
            raise ConfigurationError(f"validator parameters: {error}") from error
        # The scene file's validator, and one per arrangement a reconfiguration left.
        self._validators = {id(self.scene): Validator(self.scene, self.options)}
        self.dask_scheduler = declare_string(
            self, "dask_scheduler", "",
            "Dask scheduler of dispersion studies (tcp://host:8786); \"\" = a cluster started "
            "on this machine (one worker per core) at the first study.")
        self.max_dispersions = declare_int(
            self, "max_dispersions", 10_000, "Most dispersions one request may ask for.", 1,
            10_000_000)
        self.dask_timeout = declare_float(
            self, "dask_timeout", 10.0, "Seconds to wait for dask_scheduler to answer.", 0.1,
            600.0)
        self._client = None  # the cluster's client, made at the first study
        self._stale_client = False
        apply_parameter_changes(self, self._apply)
        # The world plans are checked in: the latest world state's object placement, the
        # scene file's until one came.
        self._world = dict(self.scene.object_latches)
        self.follow_world_state(self.scene, self._on_world)
        self._service = self.create_service(
            ValidatePlan, "validate_plan", self._validate,
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"ready: validate_plan ({self.scene.name}, {self.scene.robot.name})")

    def _apply(self, values: dict) -> None:
        """The options of the next requests; ValueError when they do not go together."""
        defaults = ValidationOptions()
        self.options = ValidationOptions(**{
            f.name: (int(values[f.name]) if isinstance(getattr(defaults, f.name), int)
                     else float(values[f.name])) for f in fields(ValidationOptions)})
        if "dask_scheduler" in values:  # (declared after the first call)
            if values["dask_scheduler"] != self.dask_scheduler:
                self._stale_client = True  # the next study connects to the new one
            self.dask_scheduler = str(values["dask_scheduler"])
            self.dask_timeout = float(values["dask_timeout"])
            self.max_dispersions = int(values["max_dispersions"])

    def _on_world(self, state, _message, _scene) -> None:
        self._world = state.object_latches  # one assignment: a request reads it once

    def _validate(self, request: ValidatePlan.Request, response: ValidatePlan.Response):
        with self.working():
            return self._answer(request, response)

    def _answer(self, request: ValidatePlan.Request, response: ValidatePlan.Response):
        began = time.monotonic()
        # Read once: a parameter set during this request applies from the next one.
        options = self.options
        outcome = (self.shutting_down("validator") if self.stopping.is_set()
                   else self._stoppable(lambda: self._run(request, options)))
        if self.stopping.is_set() and not outcome.ok:  # cut short: not the request's answer
            outcome = self.shutting_down("validator")
        response.error_code = int(outcome.code)
        response.error_message = outcome.message
        response.validation_time = time.monotonic() - began
        tolerances = options.tolerances()
        response.tolerance_names = list(tolerances)
        response.tolerance_values = [float(v) for v in tolerances.values()]
        if not outcome.ok:
            response.valid = False
            return response
        report, measured, study, scene = outcome.value
        fill_response(response, report, scene.robot.joint_names, request.include_profiles)
        if measured is not None:
            response.robustness_measured = True
            response.robustness = float(measured.robustness)
            response.robustness_binding = measured.sentence()
        if study is not None:
            fill_study(response, study)
        return response

    def _stoppable(self, work) -> Outcome:
        """Run ``work`` in a thread of its own, so that a stop is answered at once: the
        simulation looks for it only between chunks of its steps, which can take seconds."""
        box: dict[str, Outcome] = {}
        done = threading.Event()

        def run() -> None:
            box["outcome"] = guarded(self, work)
            done.set()

        # A daemon: left behind at shutdown, it ends with the process.
        threading.Thread(target=run, name="validation", daemon=True).start()
        while not done.wait(0.05):
            if self.stopping.is_set():
                return self.shutting_down("validator")
        return box["outcome"]

    def _run(self, request: ValidatePlan.Request, options: ValidationOptions) -> Outcome:
        """(report, robustness or None, study or None, the scene the plan starts in)."""
        magnitudes = self._magnitudes(request)
        if not magnitudes.ok:
            return magnitudes
        scene = plan_scene_from_msg(self.scene, request.plan)
        if not scene.ok:
            return scene
        scene = scene.value
        if id(scene) not in self._validators:
            self._validators[id(scene)] = Validator(scene, options)
        validator = self._validators[id(scene)]
        validator.options = options
        plan_input = plan_input_from_msg(scene, request.plan, options.max_points, self._world)
        if not plan_input.ok:
            return plan_input
        client = self._cluster() if request.dispersions else Outcome.success(None)
        if not client.ok:
            return client
        validated = validator.validate(plan_input.value, profiles=request.include_profiles,
                                            should_stop=self.stopping.is_set)
        if not validated.ok:
            return validated
        measured = None
        if request.measure_robustness:
            measured = validator.robustness(plan_input.value,
                                                 should_stop=self.stopping.is_set)
            if not measured.ok:
                return measured
            measured = measured.value
        study = None
        if request.dispersions:
            study = run_study(validator, plan_input.value, magnitudes.value,
                              int(request.dispersions), int(request.dispersion_seed),
                              client.value, should_stop=self.stopping.is_set)
            if not study.ok:
                return study
            study = study.value
        return Outcome.success((validated.value, measured, study, scene))

    def _magnitudes(self, request: ValidatePlan.Request) -> Outcome[DispersionOptions]:
        """The study's magnitudes, or INVALID_GOAL with why."""
        if request.dispersions > self.max_dispersions:
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"dispersions is {request.dispersions}, more than "
                                   f"max_dispersions ({self.max_dispersions}); ask for fewer, "
                                   "or raise the validator's max_dispersions.")
        names, values = list(request.magnitude_names), list(request.magnitude_values)
        known = [f.name for f in fields(DispersionOptions)]
        if len(names) != len(values) or any(n not in known for n in names):
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   "magnitude_names and magnitude_values must pair names of "
                                   f"{', '.join(known)} with values, one each.")
        try:
            return Outcome.success(DispersionOptions.of(dict(zip(names, values))))
        except ValueError as error:
            return Outcome.failure(ErrorCode.INVALID_GOAL, f"A dispersion magnitude: {error}.")

    def _cluster(self) -> Outcome:
        """The cluster's client, connected at the first study (NOT_AVAILABLE when its
        scheduler does not answer)."""
        if self._stale_client and self._client is not None:
            close_client(self._client)
            self._client = None
        self._stale_client = False
        if self._client is None:
            opened = open_client(self.dask_scheduler, self.dask_timeout)
            if not opened.ok:
                return opened
            self._client = opened.value
        return Outcome.success(self._client)

    def destroy_node(self):
        if self._client is not None:
            close_client(self._client)
            self._client = None
        return super().destroy_node()


def plan_input_from_msg(scene, plan, max_points: int,
                        world: dict | None = None) -> Outcome[PlanInput]:
    """A Plan message as the validator reads it, or INVALID_GOAL with the reason.

    ``world`` (object id -> latch) is where the objects are now, which the plan's start
    must match; a plan without start_latches is taken to start there. None: offline, with
    no world state to compare with, the plan is checked in the world it records (its
    start_latches; without them, the scene file's initial placement)."""
    # Another robot's or another scene's plan is named as such before its start is read
    # (check_plan says it again): its start names SIs this scene does not have.
    if (plan.robot and plan.robot != scene.robot.name) or (plan.scene and plan.scene != scene.name):
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"The plan is {plan.robot or 'a robot'}'s in the scene "
                               f"{plan.scene or '(none)'}; this validator checks "
                               f"{scene.robot.name}'s plans in {scene.name}.")
    state = plan_start_from_msg(scene, plan, world)
    if not state.ok:
        return state
    points = plan.trajectory.points
    if not points:
        return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan has no trajectory points.")
    if len(points) > max_points:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"The trajectory has {len(points)} points; this validator "
                               f"takes at most {max_points} (max_points).")
    joints = len(plan.trajectory.joint_names)

    def column(name):
        rows = [list(getattr(p, name)) for p in points]
        return np.array(rows, dtype=float) if all(len(r) == joints for r in rows) else None

    q = column("positions")
    if q is None:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               "Every trajectory point needs one position per joint.")
    return Outcome.success(PlanInput(
        list(plan.trajectory.joint_names),
        np.array([seconds(p.time_from_start) for p in points]), q, column("velocities"),
        column("accelerations"),
        [LatchCommand(seconds(c.time_from_start), c.interface_a, c.interface_b,
                      int(c.rotation_index), bool(c.latch)) for c in plan.latch_commands],
        state.value, plan.robot, plan.scene, None if world is None else dict(world),
        start_feet(scene, state.value, plan.start_latches)))


def start_feet(scene, start, latches) -> tuple[tuple[str, str, int], ...]:
    """The end effectors a plan's start_latches latch to supports besides the grounded one
    (a walk's trailing foot), as (end effector, support, rotation index)."""
    feet = set()
    for latch in latches:
        for ee, support in ((latch.interface_a, latch.interface_b),
                            (latch.interface_b, latch.interface_a)):
            if ee in scene.robot.end_effectors and support in scene.supports \
                    and ee != start.grounded_end_effector:
                feet.add((ee, support, int(latch.rotation_index)))
    return tuple(sorted(feet))


def fill_response(response: ValidatePlan.Response, report, joint_names: list[str],
                  include_profiles: bool) -> ValidatePlan.Response:
    """The report's verdict, figures and (when asked) profiles, in ``response``."""
    response.valid = report.valid
    response.violations = [Violation(code=v.code, time=float(v.time), subject=v.subject,
                                     value=float(v.value), limit=float(v.limit),
                                     message=v.message) for v in report.violations]
    response.max_torque_ratio = float(report.max_torque_ratio)
    response.max_wrench_ratio = float(report.max_wrench_ratio)
    response.max_velocity_ratio = float(report.max_velocity_ratio)
    response.max_acceleration_ratio = float(report.max_acceleration_ratio)
    response.min_clearance = float(report.min_clearance)
    response.clearance_pair = report.clearance_pair
    response.simulated_duration = float(report.simulated_duration)
    if include_profiles:
        profile = JointTrajectory(joint_names=list(joint_names))
        profile.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                               effort=tau.tolist(), time_from_start=duration_msg(t))
                          for t, q, v, tau in zip(report.profile_times, report.positions,
                                                  report.velocities, report.torques)]
        response.torque_profile = profile
        wrenches: dict[str, WrenchProfile] = {}
        for t, interface, w in report.wrenches:
            entry = wrenches.setdefault(interface, WrenchProfile(interface=interface))
            entry.time.append(float(t))
            message = Wrench()
            message.force.x, message.force.y, message.force.z = map(float, w[:3])
            message.torque.x, message.torque.y, message.torque.z = map(float, w[3:])
            entry.wrench.append(message)
        response.wrench_profiles = list(wrenches.values())
    return response


def fill_study(response: ValidatePlan.Response, study: StudyResult) -> None:
    """A dispersion study's reduction in ``response``."""
    response.dispersions_run = True
    response.dispersion_samples = study.samples
    response.dispersion_valid = study.valid
    response.dispersion_retried = study.retried
    codes = sorted(study.by_code)
    response.dispersion_violation_codes = codes
    response.dispersion_violation_counts = [study.by_code[c] for c in codes]
    response.dispersion_worst_names = list(RATIOS)
    response.dispersion_worst_ratios = [float(study.worst[n][0]) for n in RATIOS]
    response.dispersion_worst_samples = [int(study.worst[n][1]) for n in RATIOS]
    response.dispersion_first_failing = study.first_failing
    response.dispersion_first_violations = [
        Violation(code=v.code, time=float(v.time), subject=v.subject, value=float(v.value),
                  limit=float(v.limit), message=v.message) for v in study.first_violations]


def main(args: list[str] | None = None) -> int:
    return run_node(ValidatorNode, args)
