"""A plan replayed on its own timeline: at every trajectory point, the contact state (which
end effector is grounded where, what is held, where every object is), the world pose of
every link and object, and the planned joint torques and grounded-SI load.

Input is a plan file as `locoman plan --output` writes it (the Plan message as plain data).
The contact states come from contact.replay (the latch commands replayed in time order),
from the world the plan records it starts in (its start_latches: the objects where they
were when it was planned; a plan without them starts with the scene file's placement).

Loads are the planner's own model (model.dynamics.GroundedDynamics: inverse dynamics of the
tree rooted at the grounded SI, a held object as a payload). While both end effectors are
latched (the rests of a walking step) the robot is a closed chain whose load split the tree
cannot know: the whole load is given to the grounded SI, as the planner costs it.
Units: s, rad, rad/s, rad/s^2, N, N m; poses in the scene's world frame as
(x, y, z, qx, qy, qz, qw).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from locoman_common.config import ConfigError, read_text, yaml_problem
from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene
from locoman_common.spatial import mating_frame
from locoman_common.state import (
    ReplayError,
    build_contact_state,
    held_object_poses,
    object_latches_of,
)
from locoman_planner.contact.plan import LatchEvent
from locoman_planner.contact.replay import SampleState, replay_states
from locoman_planner.model.dynamics import GroundedDynamics
from locoman_planner.model.reassembly import assembly_changes

MAX_PLAN_BYTES = 512 * 1024 * 1024  # a 100,000-point plan of 14 joints is about 60 MB of YAML


@dataclass(frozen=True)
class Segment:
    """One plan step (PlanStep) as read from the plan file; times in s from the start."""
    kind: int
    phase: int
    contact_index: int
    start: float
    end: float
    grounded_end_effector: str
    moving_end_effector: str
    from_interface: str
    to_interface: str
    max_torque_ratio: float
    max_wrench_ratio: float
    cost: float
    moving_end_effectors: tuple[str, ...] = ()  # every end effector moving (dual-arm: two)


@dataclass(frozen=True)
class Chain:
    """Joints that move one end effector relative to the robot's URDF root (shared joints
    are in the chain of the first end effector that needs them)."""
    name: str
    joints: list[str]


@dataclass
class Timeline:
    scene: Scene
    plan: dict
    t: np.ndarray  # (N,)
    joint_names: list[str]  # physical order
    q: np.ndarray  # (N, nq)
    v: np.ndarray
    a: np.ndarray
    latch_events: list[LatchEvent]
    states: list[SampleState]
    link_names: list[str]
    link_poses: np.ndarray  # (N, L, 7)
    object_ids: list[str]
    object_poses: np.ndarray  # (N, O, 7)
    grounded_si_poses: np.ndarray  # (N, 7)
    tau: np.ndarray  # (N, nq), N m, physical order
    si_wrench: np.ndarray  # (N, 6), the structure's wrench on the robot, grounded SI frame
    chains: list[Chain]
    urdf_text: str
    segments: list[Segment]
    figures: dict[str, float | None]  # the plan's cost, max_torque_ratio, max_wrench_ratio, margin
    # (the one it was planned with) and the velocity and acceleration margins it keeps

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def assembly_changes(self) -> list[tuple[float, str]]:
        """Each time (s) a latch command changes a modular robot's assembly, with the
        assembly after it ("" when the robot file allows none); empty for any other plan."""
        if self.scene.robot.config.modular is None:
            return []

        def grounded_at(time: float) -> str:
            return next((s.grounded_end_effector for s in reversed(self.segments)
                         if s.start <= time + 1e-9), self.segments[0].grounded_end_effector)

        return assembly_changes(self.scene, self.latch_events, grounded_at)

    @staticmethod
    def build(scene: Scene, plan: dict) -> Outcome[Timeline]:
        """Replay ``plan`` (plain data of a Plan message) in ``scene``; INVALID_GOAL with the
        reason when the plan does not fit the scene or is inconsistent."""
        try:
            return Outcome.success(_build(scene, plan))
        except _PlanError as error:
            return Outcome.failure(ErrorCode.INVALID_GOAL, str(error))
        except (TypeError, ValueError, AttributeError) as error:  # a value of the wrong kind
            return Outcome.failure(ErrorCode.INVALID_GOAL,
                                   f"the plan file is malformed: {error}")


def load_plan_file(path: Path | str) -> Outcome[dict]:
    """A plan file (YAML or JSON, as `locoman plan --output` writes it) as plain data."""
    return load_data_file(path, "plan file", "trajectory", "locoman plan --output FILE")


def load_data_file(path: Path | str, what: str, required: str, made_by: str) -> Outcome[dict]:
    """A YAML or JSON file of a message as plain data (a mapping with key ``required``);
    INVALID_GOAL naming the file and the problem otherwise."""
    try:
        text = read_text(Path(path), what, MAX_PLAN_BYTES)
    except ConfigError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, str(error))
    try:
        data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"{path}: not a {what}: "
                                                        f"{yaml_problem(error)}")
    if not isinstance(data, dict) or required not in data:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"{path}: not a {what} (no {required!r}); write one with "
                               f"`{made_by}`.")
    return Outcome.success(data)


def pose7(h: np.ndarray) -> np.ndarray:
    """(..., 4, 4) transforms as (..., 7) poses (Shepperd's method, qw >= 0)."""
    h = np.asarray(h, dtype=float)
    r = h[..., :3, :3].reshape(-1, 3, 3)
    q = np.zeros((len(r), 4))  # x, y, z, w
    trace = np.trace(r, axis1=1, axis2=2)
    # the largest of w, x, y, z is computed from the diagonal, the rest from it: no loss
    choice = np.argmax(np.stack([trace, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1), axis=1)
    for case in range(4):
        m = r[choice == case]
        if not len(m):
            continue
        if case == 0:
            s = 2 * np.sqrt(1 + np.trace(m, axis1=1, axis2=2))
            q[choice == case] = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / s,
                                          (m[:, 0, 2] - m[:, 2, 0]) / s,
                                          (m[:, 1, 0] - m[:, 0, 1]) / s, s / 4], axis=1)
        else:
            i = case - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2 * np.sqrt(1 + m[:, i, i] - m[:, j, j] - m[:, k, k])
            v = np.zeros((len(m), 4))
            v[:, i] = s / 4
            v[:, j] = (m[:, j, i] + m[:, i, j]) / s
            v[:, k] = (m[:, k, i] + m[:, i, k]) / s
            v[:, 3] = (m[:, k, j] - m[:, j, k]) / s
            q[choice == case] = v
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return np.concatenate([h[..., :3, 3], q.reshape(h.shape[:-2] + (4,))], axis=-1)


class _PlanError(ValueError):
    pass


def seconds_of(value: Any, where: str) -> float:
    if isinstance(value, dict):
        seconds = float(value.get("sec", 0)) + float(value.get("nanosec", 0)) * 1e-9
    elif isinstance(value, (int, float)):
        seconds = float(value)
    else:
        raise _PlanError(f"{where}: a time must be {{sec, nanosec}} or a number of seconds")
    if not np.isfinite(seconds):
        raise _PlanError(f"{where}: the time is not finite")
    return seconds


def _get(data: Any, key: str, where: str, kind: type | tuple = dict) -> Any:
    if not isinstance(data, dict) or key not in data:
        raise _PlanError(f"the plan has no {where}")
    value = data[key]
    if not isinstance(value, kind):
        raise _PlanError(f"the plan's {where} has the wrong type")
    return value


def _build(scene: Scene, plan: dict) -> Timeline:
    robot = scene.robot
    if plan.get("robot") and plan["robot"] != robot.name:
        raise _PlanError(f"the plan is for the robot {plan['robot']!r}, the scene "
                         f"{scene.name} has {robot.name!r}")
    if plan.get("scene") and plan["scene"] != scene.name:
        raise _PlanError(f"the plan is for the scene {plan['scene']!r}, not {scene.name!r}; "
                         "give its scene file")
    trajectory = _get(plan, "trajectory", "trajectory")
    names = _get(trajectory, "joint_names", "trajectory.joint_names", list)
    if sorted(names) != sorted(robot.joint_names):
        raise _PlanError(f"the trajectory's joints {names} are not {robot.name}'s "
                         f"{robot.joint_names}")
    points = _get(trajectory, "points", "trajectory.points", list)
    if not points:
        raise _PlanError("the plan's trajectory has no points")
    order = [names.index(n) for n in robot.joint_names]

    def column(key: str, required: bool) -> np.ndarray | None:
        rows = [p.get(key) if isinstance(p, dict) else None for p in points]
        if not all(isinstance(r, list) and len(r) == len(names) for r in rows):
            if required:
                raise _PlanError(f"every trajectory point needs {len(names)} {key}")
            return None
        values = np.array(rows, dtype=float)[:, order]
        if not np.all(np.isfinite(values)):
            raise _PlanError(f"the trajectory's {key} hold a NaN or an infinite value")
        return values

    t = np.array([seconds_of(p.get("time_from_start"), f"trajectory point {i}")
                  for i, p in enumerate(points)])
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        raise _PlanError("the trajectory's times do not strictly increase")
    q = column("positions", True)
    v = column("velocities", False)
    a = column("accelerations", False)
    if v is None:
        v = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    if a is None:
        a = np.gradient(v, t, axis=0) if len(t) > 1 else np.zeros_like(q)

    start = _get(plan, "start", "start")
    objects = _start_objects(scene, plan, str(start.get("held_object", "")))
    joint_state = start.get("joint_state") or {}
    built = build_contact_state(
        scene, str(start.get("grounded_end_effector", "")), str(start.get("base_support", "")),
        int(start.get("base_rotation_index", 0) or 0), list(joint_state.get("name", [])),
        list(joint_state.get("position", [])), str(start.get("held_object", "")),
        str(start.get("holding_end_effector", "")), str(start.get("grasp_interface", "")),
        int(start.get("tip_rotation_index", 0) or 0), objects)
    if not built.ok:
        raise _PlanError(f"the plan's start: {built.message}")
    events = sorted((LatchEvent(seconds_of(c.get("time_from_start"), f"latch command {i}"),
                                str(c.get("interface_a", "")), str(c.get("interface_b", "")),
                                int(c.get("rotation_index", 0)), bool(c.get("latch")))
                     for i, c in enumerate(_list(plan, "latch_commands"))),
                    key=lambda e: e.time)
    segments = [_segment(s, i) for i, s in enumerate(_list(plan, "steps"))]
    try:
        states = replay_states(scene, built.value, events,
                               [(s.start, s.grounded_end_effector) for s in segments], t)
    except ReplayError as error:
        raise _PlanError(str(error)) from error
    timeline = _kinematics(scene, plan, t, q, v, a, events, states)
    timeline.segments = segments
    timeline.figures = {name: float(plan.get(name, 0.0))
                        for name in ("cost", "max_torque_ratio", "max_wrench_ratio")}
    # None in a plan made before margins were planned (its file has no such field).
    timeline.figures.update({name: float(plan[name]) if name in plan else None for name in
                             ("margin", "velocity_margin", "acceleration_margin")})
    return timeline


def _start_objects(scene: Scene, plan: dict, held: str) -> dict | None:
    """Where the plan's start_latches put the objects (``held`` left out); None when it has
    none (a plan made before the field: the scene file's initial placement)."""
    entries = _list(plan, "start_latches")
    if not all(isinstance(latch, dict) for latch in entries):
        raise _PlanError("every entry of the plan's start_latches must be a mapping")
    if not entries:
        return None
    pairs = [(str(latch.get("interface_a", "")), str(latch.get("interface_b", "")),
              int(latch.get("rotation_index", 0) or 0)) for latch in entries]
    try:
        return object_latches_of(scene, pairs, held)
    except ReplayError as error:
        raise _PlanError(f"the plan's start_latches: {error}") from error


def _list(data: dict, key: str) -> list:
    value = data.get(key) or []
    if not isinstance(value, list):
        raise _PlanError(f"the plan's {key} must be a list")
    return value


def _segment(step: Any, i: int) -> Segment:
    if not isinstance(step, dict):
        raise _PlanError(f"the plan's step {i} is not a mapping")
    where = f"step {i}"
    return Segment(int(step.get("kind", 0)), int(step.get("phase", 0)),
                   int(step.get("contact_index", 0)),
                   seconds_of(step.get("start_time", 0), where),
                   seconds_of(step.get("end_time", 0), where),
                   str(step.get("grounded_end_effector", "")),
                   str(step.get("moving_end_effector", "")),
                   str(step.get("from_interface", "")), str(step.get("to_interface", "")),
                   float(step.get("max_torque_ratio", 0.0)),
                   float(step.get("max_wrench_ratio", 0.0)), float(step.get("cost", 0.0)),
                   tuple(str(e) for e in step.get("moving_end_effectors") or ()))


def _kinematics(scene: Scene, plan: dict, t, q, v, a, events, states) -> Timeline:
    robot = scene.robot
    links = list(robot.tree.links)
    object_ids = list(scene.objects)
    n = len(t)
    link_h = np.zeros((n, len(links), 4, 4))
    object_h = np.tile(np.eye(4), (n, len(object_ids), 1, 1))
    base_h = np.zeros((n, 4, 4))
    tau = np.zeros_like(q)
    si_wrench = np.zeros((n, 6))
    dynamics: dict[SampleState, GroundedDynamics] = {}
    last_object_pose = {o: scene.object_pose(o) for o in object_ids}
    for k, state in enumerate(states):
        rooted = robot.rooted(state.grounded_end_effector)
        base = mating_frame(scene.supports[state.base_support].pose, state.base_rotation_index)
        model_state = dynamics.get(state)
        if model_state is None:
            model_state = dynamics[state] = GroundedDynamics(rooted, scene, base, state.grasps())
        qm = rooted.to_model(q[k])
        tau[k] = rooted.to_physical(model_state.torques(qm, rooted.to_model(v[k]),
                                                        rooted.to_model(a[k])))
        si_wrench[k] = model_state.si_wrench().vector
        data = model_state.data  # RNEA filled oMi; frames need their own pass
        pin.framesForwardKinematics(model_state.model, data, qm)
        base_h[k] = base.homogeneous
        for i, link in enumerate(links):
            link_h[k, i] = (base * data.oMf[rooted.frame_id(link)]).homogeneous
        for latch_object, latch in state.object_latches:
            last_object_pose[latch_object] = scene.object_pose(latch_object, latch)
        last_object_pose.update(held_object_poses(scene, base, state.grasps(), rooted, data))
        for i, object_id in enumerate(object_ids):
            object_h[k, i] = last_object_pose[object_id].homogeneous
    return Timeline(scene, plan, t, list(robot.joint_names), q, v, a, events, states, links,
                    pose7(link_h), object_ids, pose7(object_h), pose7(base_h), tau, si_wrench,
                    joint_chains(robot), robot.urdf_text, [], {})


def joint_chains(robot) -> list[Chain]:
    """Joints grouped by the end effector they move, from the URDF's root; a chain is named
    by its joints' common prefix (``arm_l_j1``.. -> ``arm_l``, ``torso_j1`` -> ``torso``),
    else by its end effector."""
    parent_joint = {j.child: j for j in robot.tree.joints}
    taken: set[str] = set()
    chains = []
    for ee in robot.end_effectors.values():
        joints, link = [], ee.link
        while link in parent_joint:
            joint = parent_joint[link]
            if joint.kind == "revolute" and joint.name not in taken:
                joints.append(joint.name)
            link = joint.parent
        if not joints:
            continue
        joints = [n for n in robot.joint_names if n in joints]
        taken.update(joints)
        prefix = re.sub(r"_?j?\d*$", "", _common_prefix(joints))
        chains.append(Chain(prefix or ee.id, joints))
    rest = [n for n in robot.joint_names if n not in taken]
    if rest:
        chains.append(Chain("other", rest))
    return chains


def _common_prefix(names: list[str]) -> str:
    prefix = names[0]
    for name in names[1:]:
        while not name.startswith(prefix):
            prefix = prefix[:-1]
    return prefix
