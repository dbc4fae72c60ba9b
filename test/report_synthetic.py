"""A small report_data-shaped dict made here, independent of the planner: a two-link arm
swinging over a slab, a held cube, two groundings, a graph. For the page's tests when the
shape of the input, not a real plan, is what is tested."""

from __future__ import annotations

import math


def _quat_z(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


def synthetic_report(frames: int = 60, with_graph: bool = True,
                     with_validation: bool = True) -> dict:
    duration = 6.0
    times = [duration * k / (frames - 1) for k in range(frames)]
    angle = [math.pi * t / duration for t in times]  # the arm swings half a turn
    link = [[0.25 * math.cos(a), 0.25 * math.sin(a), 0.35] + _quat_z(a) for a in angle]
    hand = [[0.5 * math.cos(a), 0.5 * math.sin(a), 0.35, 0.0, 0.0, 0.0, 1.0] for a in angle]
    cube = [[p[0], p[1], p[2] - 0.08, 0.0, 0.0, 0.0, 1.0] for p in hand]
    base = [[0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0]] * frames
    supports = []
    for i, (x, y) in enumerate([(0.0, 0.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 0.5)]):
        pose = [x, y, 0.1, 0.0, 0.0, 0.0, 1.0]
        marks = [[x + 0.04 * math.cos(j * math.pi / 2), y + 0.04 * math.sin(j * math.pi / 2), 0.101]
                 for j in range(4)]
        supports.append({"id": f"slab/s{i + 1}", "pose": pose, "marks": marks})
    shapes = [{"id": "slab", "role": "body", "kind": "box", "dims": [1.4, 1.4, 0.2],
               "pose": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], "poses": None}]
    shapes += [{"id": s["id"], "role": "support", "kind": "cylinder", "dims": [0.05, 0.01],
                "pose": s["pose"], "poses": None} for s in supports]
    wrist = [[p[0], p[1], p[2] + 0.06, 0, 0, 0, 1] for p in hand]
    for name, role, kind, dims, poses in [("base", "robot", "cylinder", [0.05, 0.2], base),
                                          ("link", "robot", "box", [0.5, 0.06, 0.06], link),
                                          ("hand", "end_effector", "sphere", [0.05], hand),
                                          ("cube", "object", "box", [0.1, 0.1, 0.1], cube),
                                          ("wrist", "robot", "capsule", [0.03, 0.1], wrist)]:
        shapes.append({"id": name, "role": role, "kind": kind, "dims": dims, "pose": None,
                       "poses": poses})
    m_times = times
    ratio = [[0.8 * math.sin(2 * math.pi * t / duration + j) for t in m_times] for j in range(2)]
    chain = {"name": "wm", "joints": ["j1", "j2"], "torque_ratio": ratio,
             "velocity_ratio": [[0.5 * r for r in row] for row in ratio],
             "acceleration_ratio": [[0.3 * r for r in row] for row in ratio]}
    fz = [98.0 if t < 3 else 117.6 for t in m_times]
    series = {
        "joints": {"times": m_times, "chains": [chain]},
        "si_load": {"times": m_times,
                    "end_effector": ["ee_a" if t < 3 else "ee_b" for t in m_times],
                    "ratios": {"axial": [f / 250 for f in fz], "shear": [0.1] * frames,
                               "bending": [0.3 + 0.1 * math.sin(t) for t in m_times],
                               "torsion": [0.05] * frames},
                    "force": {"fx": [1.0] * frames, "fy": [-2.0] * frames, "fz": fz},
                    "moment": {"mx": [0.5] * frames, "my": [1.5] * frames, "mz": [0.1] * frames},
                    "limits": {"axial": 250.0, "shear": 250.0, "bending": 60.0, "torsion": 60.0}},
    }
    events = [{"time": 2.5, "kind": "unlatch", "label": "unlatch ee_b / slab/s2"},
              {"time": 3.0, "kind": "latch", "label": "latch ee_b / slab/s3 (r 1)"}]
    graph = None
    if with_graph:
        nodes = [{"id": i, "label": f"ee_a on slab/s{i + 1}", "end_effector": "ee_a",
                  "support": s["id"], "rotation_index": 1, "position": s["pose"][:3],
                  "cost": 0.3 * i, "expanded": i < 2, "on_path": i in (0, 1), "start": i == 0,
                  "goal": i == 1} for i, s in enumerate(supports)]
        # A second contact state at slab/s2 (another rotation index).
        nodes.append(dict(nodes[1], id=4, rotation_index=2, on_path=False, goal=False,
                          expanded=False))
        edges = [{"from": 0, "to": to, "to_support": support, "cost": cost, "status": status,
                  "on_path": status == "planned"}
                 for to, support, cost, status in [(1, "slab/s2", 0.3, "planned"),
                                                   (2, "slab/s3", None, "failed"),
                                                   (3, "slab/s4", None, "no_ik"),
                                                   (None, "slab/s4", None, "not_tried")]]
        graph = {"nodes": nodes, "edges": edges}
    validation = None
    if with_validation:
        validation = {"valid": False, "error": "one violation", "max_torque_ratio": 0.81,
                      "max_wrench_ratio": 0.47, "max_velocity_ratio": 0.4,
                      "max_acceleration_ratio": 0.25, "min_clearance": 0.031,
                      "clearance_pair": "link/slab",
                      "tolerances": {"tracking": 0.01, "capture_range": 0.002},
                      "attempts": ["as planned"],
                      "violations": [{"time": 4.2, "code": "TORQUE_LIMIT", "subject": "j1",
                                      "value": 1.02, "limit": 1.0,
                                      "message": "j1's torque exceeds its limit"}]}
    steps = [{"kind": kind, "phase": "manipulation", "contact_index": 0, "start": a, "end": b,
              "grounded": "ee_a", "moving": "ee_b", "from": "slab/s2", "to": "slab/s3",
              "max_torque_ratio": 0.8, "max_wrench_ratio": 0.47, "cost": 0.2}
             for kind, a, b in [("retreat", 0.0, 1.0), ("transfer", 1.0, 5.0),
                                ("approach", 5.0, 6.0)]]
    return {
        "title": "synthetic plan", "robot": "two_link", "scene": "slab", "frame_id": "world",
        "duration": duration,
        "replay": {"times": times, "shapes": shapes, "supports": supports},
        "events": events,
        "groundings": [{"start": 0.0, "end": 3.0, "end_effector": "ee_a", "support": "slab/s1",
                        "rotation_index": 1},
                       {"start": 3.0, "end": duration, "end_effector": "ee_b", "support": "slab/s3",
                        "rotation_index": 1}],
        "series": series,
        "simulated": series if with_validation else None,
        "graph": graph,
        "summary": {"task": "manipulation", "cost": 0.6, "max_torque_ratio": 0.8,
                    "max_wrench_ratio": 0.47, "walking_steps": 0, "segments": 3, "steps": steps,
                    "latch_commands": [{"time": e["time"], "a": "ee_b", "b": "slab/s3",
                                        "rotation_index": 1, "latch": e["kind"] == "latch"}
                                       for e in events]},
        "validation": validation,
    }
