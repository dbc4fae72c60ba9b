"""What a plan's report shows, as plain JSON-able data: the replay's shapes and their poses
per frame, the latch events and groundings, the plotted series, the locomotion graph, the
summary and the validator's verdict. The HTML report, the PNG figures and their tests all
read this one dict, so a number checked here is the number plotted.

Loads are shown as the robot's load ON the grounded SI, in that SI's frame (z out of the end
effector's face, into the support): the opposite of the structure's wrench on the robot
that the planner and validator compute, so that at rest on a level support Fz is the
robot's weight, positive. Ratios are |component| / limit and do not depend on the sign.
Units: s, N, N m, m; ratios are dimensionless (1 = at the limit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from locoman_common.spatial import mating_frame
from locoman_planner.report.timeline import Timeline, seconds_of

KIND_NAMES = {1: "transfer", 2: "approach", 3: "retreat", 4: "latch", 5: "unlatch"}
PHASE_NAMES = {1: "locomotion", 2: "manipulation"}
TASK_NAMES = {1: "locomotion", 2: "manipulation", 3: "loco-manipulation",
              4: "pick-relocate-place", 5: "dual-arm manipulation"}
VIOLATION_NAMES = {1: "COLLISION", 2: "SELF_COLLISION", 3: "POSITION_LIMIT", 4: "VELOCITY_LIMIT",
                   5: "ACCELERATION_LIMIT", 6: "TORQUE_LIMIT", 7: "WRENCH_LIMIT",
                   8: "TRACKING_ERROR", 9: "DISCONTINUITY", 10: "LATCH_MISMATCH",
                   11: "GROUNDING_LOST", 12: "LATCH_STATE", 13: "OBJECT_UNSUPPORTED",
                   14: "CLOSED_CHAIN_MOTION", 15: "NOT_AT_REST", 16: "START_MISMATCH"}
MARK_RADIUS = 0.05  # m, where the rotation-index marks sit around a support's centre


@dataclass
class ReportOptions:
    """How much of the plan the report carries: the replay's frames and the plots' points
    (a plan has thousands of points; a browser replays and plots a thousand smoothly)."""
    max_frames: int = 1200
    max_plot_points: int = 3000

    def __post_init__(self) -> None:
        if self.max_frames < 2 or self.max_plot_points < 2:
            raise ValueError("max_frames and max_plot_points must be at least 2")


def report_data(timeline: Timeline, options: ReportOptions, graph: dict | None = None,
                validation: dict | None = None, task: int = 0) -> dict:
    """The report of ``timeline``. ``graph``: the locomotion graph (plain data of a
    LocomotionGraph message) or None; ``validation``: the validator's answer (plain data of
    a ValidatePlan response) or None; ``task``: the PlanTask kind, 0 if not known."""
    plan = timeline.plan
    scene = timeline.scene
    frames = _frame_indices(timeline, options.max_frames)
    samples = _stride(len(timeline.t), options.max_plot_points)
    return {
        "title": f"{plan.get('robot') or scene.robot.name} in {scene.name}",
        "robot": scene.robot.name, "scene": scene.name, "frame_id": scene.frame_id,
        "duration": timeline.duration,
        "replay": _replay(timeline, frames),
        "events": [{"time": e.time, "kind": "latch" if e.latch else "unlatch",
                    "label": f"{'latch' if e.latch else 'unlatch'} {e.interface_a} <-> "
                             f"{e.interface_b} (r = {e.rotation_index})"}
                   for e in timeline.latch_events],
        "groundings": groundings(timeline),
        "series": _series(timeline, samples),
        "simulated": None if not validation else _simulated(timeline, validation,
                                                            options.max_plot_points),
        "graph": None if not graph or not graph.get("nodes") else _graph(scene, graph),
        "summary": _summary(timeline, task),
        "validation": None if validation is None else _validation(validation),
        # A dispersion study the plan file holds (locoman validate --output), as written.
        "dispersions": plan.get("dispersions"),
    }


def groundings(timeline: Timeline) -> list[dict]:
    """Intervals of one grounding (end effector, support, rotation index), in time order."""
    runs: list[dict] = []
    for k, state in enumerate(timeline.states):
        key = (state.grounded_end_effector, state.base_support, state.base_rotation_index)
        time = float(timeline.t[k])
        if runs and (runs[-1]["end_effector"], runs[-1]["support"],
                     runs[-1]["rotation_index"]) == key:
            runs[-1]["end"] = time
            continue
        if runs:
            runs[-1]["end"] = time
        runs.append({"start": time, "end": time, "end_effector": key[0], "support": key[1],
                     "rotation_index": key[2]})
    return runs


def si_load(robot, t: np.ndarray, states: list, wrench: np.ndarray) -> dict:
    """The robot's load on the grounded SI from the structure's wrench on the robot (N, 6)
    at times ``t`` (s) in contact ``states``, as force and moment (grounded SI frame) and
    component ratios."""
    load = -np.asarray(wrench, dtype=float)
    first = robot.si_limits(states[0].grounded_end_effector)  # every foot: one SI type
    return {
        "times": _round(t), "end_effector": [s.grounded_end_effector for s in states],
        "force": {"fx": _round(load[:, 0]), "fy": _round(load[:, 1]), "fz": _round(load[:, 2])},
        "moment": {"mx": _round(load[:, 3]), "my": _round(load[:, 4]), "mz": _round(load[:, 5])},
        "ratios": {"axial": _round(np.abs(load[:, 2]) / first.axial),
                   "shear": _round(np.hypot(load[:, 0], load[:, 1]) / first.shear),
                   "bending": _round(np.hypot(load[:, 3], load[:, 4]) / first.bending),
                   "torsion": _round(np.abs(load[:, 5]) / first.torsion)},
        "limits": {"axial": first.axial, "shear": first.shear, "bending": first.bending,
                   "torsion": first.torsion},
    }


# --- the replay ------------------------------------------------------------------------

def _frame_indices(timeline: Timeline, max_frames: int) -> np.ndarray:
    """Sample indices of the replay's frames: evenly spread over time, with the samples at
    every latch command and every grounding switch kept (where the picture changes)."""
    t = timeline.t
    if len(t) <= max_frames:
        return np.arange(len(t))
    keep = {0, len(t) - 1}
    for event in timeline.latch_events:
        keep.add(int(min(np.searchsorted(t, event.time - 1e-9), len(t) - 1)))
    room = max(max_frames - len(keep), 2)
    even = np.searchsorted(t, np.linspace(t[0], t[-1], room))
    keep.update(int(min(k, len(t) - 1)) for k in even)
    return np.array(sorted(keep))


def _replay(timeline: Timeline, frames: np.ndarray) -> dict:
    scene = timeline.scene
    robot = scene.robot
    ee_links = {e.link for e in robot.end_effectors.values()}
    shapes: list[dict] = []
    for body in scene.bodies.values():
        shapes.append(_shape(body.id, "body", body.shape, pose=_pose_of(body.pose)))
    for i, object_id in enumerate(timeline.object_ids):
        obj = scene.objects[object_id]
        poses = timeline.object_poses[frames, i]
        shapes.append(_shape(object_id, "object", obj.shape, poses=poses))
    for i, link in enumerate(timeline.link_names):
        spec = robot.tree.links[link]
        for j, (shape, placement) in enumerate(spec.collisions):
            poses = _compose(timeline.link_poses[frames, i], placement)
            name = link if len(spec.collisions) == 1 else f"{link}#{j}"
            shapes.append(_shape(name, "end_effector" if link in ee_links else "robot", shape,
                                 poses=poses))
    supports = []
    for support in scene.supports.values():
        marks = [mating_frame(support.pose, r).act(np.array([MARK_RADIUS, 0.0, 0.0]))
                 for r in (1, 2, 3, 4)]
        supports.append({"id": support.id, "pose": _pose_of(support.pose),
                         "marks": [_round(m) for m in marks]})
    return {"times": _round(timeline.t[frames]), "shapes": shapes, "supports": supports}


def _shape(name: str, role: str, shape, pose=None, poses=None) -> dict:
    dims = [float(d) for d in shape.dims]
    return {"id": name, "role": role, "kind": shape.kind, "dims": dims, "pose": pose,
            "poses": None if poses is None else [_round(p, 5) for p in poses]}


def _pose_of(placement) -> list[float]:
    xyzquat = pin.SE3ToXYZQUAT(placement)
    return _round(xyzquat if xyzquat[6] >= 0 else np.r_[xyzquat[:3], -xyzquat[3:]], 6)


def _compose(poses: np.ndarray, placement) -> np.ndarray:
    """World poses (F, 7) of a shape at ``placement`` in a link whose poses are ``poses``."""
    out = np.empty_like(poses)
    for k, pose in enumerate(poses):
        world = pin.XYZQUATToSE3(pose) * placement
        out[k] = pin.SE3ToXYZQUAT(world)
    return out


# --- the plots -------------------------------------------------------------------------

def _stride(n: int, max_points: int) -> np.ndarray:
    return np.arange(0, n, int(np.ceil(n / max_points))) if n > max_points else np.arange(n)


def _joint_series(robot, chains, t: np.ndarray, v: np.ndarray, a: np.ndarray,
                  tau: np.ndarray) -> dict:
    """Signed ratios to the limits of each joint, chain by chain, at times ``t`` (s)."""
    out = []
    for chain in chains:
        idx = [robot.joint_index(n) for n in chain.joints]
        out.append({
            "name": chain.name, "joints": list(chain.joints),
            "torque_ratio": [_round(tau[:, i] / robot.effort_limit[i]) for i in idx],
            "velocity_ratio": [_round(v[:, i] / robot.velocity_limit[i]) for i in idx],
            "acceleration_ratio": [_round(a[:, i] / robot.acceleration_limit[i])
                                   for i in idx]})
    return {"times": _round(t), "chains": out}


def _series(timeline: Timeline, samples: np.ndarray) -> dict:
    robot = timeline.scene.robot
    t = timeline.t[samples]
    return {"joints": _joint_series(robot, timeline.chains, t, timeline.v[samples],
                                    timeline.a[samples], timeline.tau[samples]),
            "si_load": si_load(robot, t, [timeline.states[k] for k in samples],
                               timeline.si_wrench[samples])}


def _simulated(timeline: Timeline, validation: dict, max_points: int) -> dict | None:
    """The validator's profiles as series: joints from its torque profile, the grounded SI's
    load from the wrench profile of the end effector grounded at each time."""
    profile = validation.get("torque_profile") or {}
    points = profile.get("points") or []
    if len(points) < 2:
        return None
    robot = timeline.scene.robot
    order = [profile["joint_names"].index(n) for n in robot.joint_names]
    t = np.array([seconds_of(p["time_from_start"], "profile") for p in points])
    v = np.array([p["velocities"] for p in points], dtype=float)[:, order]
    tau = np.array([p["effort"] for p in points], dtype=float)[:, order]
    a = np.gradient(v, t, axis=0)
    states_at = np.minimum(np.searchsorted(timeline.t, t - 1e-9), len(timeline.t) - 1)
    states = [timeline.states[k] for k in states_at]
    profiles = {w["interface"]: w for w in validation.get("wrench_profiles") or []}
    wrench = np.zeros((len(t), 6))
    for k, state in enumerate(states):
        entry = profiles.get(state.grounded_end_effector)
        if entry is None or not entry["time"]:
            continue
        i = min(int(np.searchsorted(entry["time"], t[k] - 1e-9)), len(entry["time"]) - 1)
        w = entry["wrench"][i]
        wrench[k] = [w["force"]["x"], w["force"]["y"], w["force"]["z"],
                     w["torque"]["x"], w["torque"]["y"], w["torque"]["z"]]
    keep = _stride(len(t), max_points)
    return {"joints": _joint_series(robot, timeline.chains, t[keep], v[keep], a[keep], tau[keep]),
            "si_load": si_load(robot, t[keep], [states[k] for k in keep], wrench[keep])}


# --- graph, summary, verdict -----------------------------------------------------------

def _graph(scene, graph: dict) -> dict:
    nodes = []
    for i, node in enumerate(graph.get("nodes") or []):
        support = node.get("base_support", "")
        position = scene.supports[support].pose.translation if support in scene.supports \
            else np.zeros(3)
        nodes.append({"id": i, "end_effector": node.get("grounded_end_effector", ""),
                      "support": support, "rotation_index": int(node.get("base_rotation_index", 0)),
                      "label": f"{node.get('grounded_end_effector', '')} on {support} "
                               f"(r = {node.get('base_rotation_index', 0)})",
                      "position": _round(position), "cost": float(node.get("cost", 0.0)),
                      "expanded": bool(node.get("expanded")), "on_path": bool(node.get("on_path")),
                      "start": bool(node.get("start")), "goal": bool(node.get("goal"))})
    statuses = {0: "planned", 1: "failed", 2: "no_ik", 3: "not_tried"}
    edges = [{"from": int(e.get("parent", 0)),
              "to": int(e["child"]) if int(e.get("child", -1)) >= 0 else None,
              "to_support": e.get("to_support", ""),
              "cost": float(e["cost"]) if int(e.get("status", 0)) == 0 else None,
              "status": statuses.get(int(e.get("status", 0)), "planned"),
              "on_path": bool(e.get("on_path"))}
             for e in graph.get("edges") or []]
    return {"nodes": nodes, "edges": edges}


def _summary(timeline: Timeline, task: int) -> dict:
    steps = [{"kind": KIND_NAMES.get(s.kind, str(s.kind)),
              "phase": PHASE_NAMES.get(s.phase, str(s.phase)),
              "contact_index": s.contact_index, "start": s.start, "end": s.end,
              "grounded": s.grounded_end_effector,
              "moving": "+".join(s.moving_end_effectors) or s.moving_end_effector,
              "from": s.from_interface, "to": s.to_interface,
              "max_torque_ratio": s.max_torque_ratio, "max_wrench_ratio": s.max_wrench_ratio,
              "cost": s.cost}
             for s in timeline.segments]
    walking = {s["contact_index"] for s in steps if s["phase"] == "locomotion"}
    # A modular robot's assembly, and where a reconfiguration changes it.
    assembly = " \u2192 ".join([timeline.scene.robot.assembly or "", *(
        f"{name or 'no allowed assembly'} at {time:.2f} s"
        for time, name in timeline.assembly_changes())])
    return {"task": TASK_NAMES.get(task, ""), **timeline.figures, "assembly": assembly,
            "walking_steps": len(walking), "segments": len(steps), "steps": steps,
            "latch_commands": [{"time": e.time, "a": e.interface_a, "b": e.interface_b,
                                "rotation_index": e.rotation_index, "latch": e.latch}
                               for e in timeline.latch_events]}


def _validation(answer: dict) -> dict:
    names = answer.get("tolerance_names") or []
    values = answer.get("tolerance_values") or []
    return {"valid": bool(answer.get("valid")), "error": answer.get("error_message", ""),
            "max_torque_ratio": float(answer.get("max_torque_ratio", 0.0)),
            "max_wrench_ratio": float(answer.get("max_wrench_ratio", 0.0)),
            "max_velocity_ratio": float(answer.get("max_velocity_ratio", 0.0)),
            "max_acceleration_ratio": float(answer.get("max_acceleration_ratio", 0.0)),
            "min_clearance": _finite(answer.get("min_clearance", 0.0)),
            "clearance_pair": answer.get("clearance_pair", ""),
            "tolerances": {n: float(v) for n, v in zip(names, values)},
            "attempts": list(answer.get("validation_attempts") or []),
            "violations": [{"time": float(v.get("time", 0.0)),
                            "code": VIOLATION_NAMES.get(int(v.get("code", 0)), str(v.get("code"))),
                            "subject": v.get("subject", ""), "value": _finite(v.get("value", 0.0)),
                            "limit": _finite(v.get("limit", 0.0)), "message": v.get("message", "")}
                           for v in answer.get("violations") or []]}


def _finite(value: Any) -> float | None:
    """JSON has no inf or NaN: those become null."""
    value = float(value)
    return value if np.isfinite(value) else None


def _round(values, digits: int = 6) -> list[float]:
    return [float(x) for x in np.round(np.asarray(values, dtype=float), digits)]
