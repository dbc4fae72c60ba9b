#!/usr/bin/env python3
"""Benchmark of the path-planning layer against peers, measured in the same run.

For a fixed set of motions on both robots (an end effector from its start to just above an
SI, the transfer part of plan_path), it prints per problem:
- locoman's RRTConnect (OMPL, with shortcutting) planning time, beside pyroboplan's
  RRT-Connect (with its shortcutting) on the same URDF, obstacles and collision pairs;
- the joint-space path length of each;
- locoman's trajectory duration (lines and parabolas), beside TOPP-RA's time-optimal
  duration for the same waypoints under the same velocity and acceleration limits (on a
  cubic spline through them, toppra's usual path, and on the exact polyline).
It also prints locoman's whole plan_path time (IK, Cartesian approach, RRT, timing, cost).

pyroboplan pins its own Pinocchio, so the peers run in a separate environment that this
script creates once (bench/.venv-peers, from the package registry).

Usage:  source scripts/env.sh && python bench/path_planning.py [--seeds 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from rooted_urdf import collision_pairs, geometry_link, rooted_urdf  # noqa: E402

from locoman_common.state import ContactState  # noqa: E402
from locoman_planner.model.scene import load_scene  # noqa: E402
from locoman_planner.motion.joint_path import RrtOptions  # noqa: E402
from locoman_planner.motion.path_planner import PathOptions, PathPlanner, PathRequest  # noqa: E402
from locoman_planner.motion.timing import TimingOptions, time_path  # noqa: E402

PEERS_VENV = HERE / ".venv-peers"
PEER_REQUIREMENTS = ["pyroboplan==1.3.1", "toppra==0.6.3"]

PROBLEMS = [  # (name, scene, target SI, rotation index)
    ("wm: s1 -> s3 r1", "mosar_demonstrator", "servicer/s3", 1),
    ("wm: s1 -> s3 r3", "mosar_demonstrator", "servicer/s3", 3),
    ("wm: s1 -> module_4 top", "mosar_demonstrator", "module_4/top", 2),
    ("wm: s1 -> module_2 top", "mosar_demonstrator", "module_2/top", 1),
    ("mar: pm1p0 -> pm1p1", "mirror_telescope", "backplane/pm1p1", 3),
    ("mar: pm1p0 -> pm2p1", "mirror_telescope", "backplane/pm2p1", 2),
    ("mar: pm1p0 -> tile_01 grasp", "mirror_telescope", "tile_01/grasp", 1),
]


def peers_python() -> Path:
    python = PEERS_VENV / "bin" / "python"
    stamp = PEERS_VENV / "requirements.txt"
    if not python.exists() or not stamp.exists() or stamp.read_text() != "\n".join(PEER_REQUIREMENTS):
        print(f"setting up {PEERS_VENV} for the peers ({', '.join(PEER_REQUIREMENTS)}) ...",
              flush=True)
        base = getattr(sys, "_base_executable", sys.executable)  # not locoman's own venv
        subprocess.run([base, "-m", "venv", "--clear", str(PEERS_VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "--quiet",
                        "--disable-pip-version-check", *PEER_REQUIREMENTS],
                       check=True, stderr=subprocess.DEVNULL)
        stamp.write_text("\n".join(PEER_REQUIREMENTS))
    return python


def path_length(waypoints: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1)))


def peer_pairs(context) -> list[tuple[str, str]]:
    """The checked pairs, less those no motion changes (both sides fixed, or collars that
    only turn about their joint's axis: ``CollisionContext.moving_pairs``). They keep
    their verdict at the start, which locoman accepts (touching within 1 mm); pin 4.0 in
    the peers' environment counts some (collars touching at 1e-17 m) as colliding, which
    made every peer query fail at its start state."""
    moving = set(context.collision.moving_pairs)
    return [pair for k, pair in enumerate(collision_pairs(context)) if k in moving]


def our_problems(seeds: int):
    scenes, planners, rows, peer_jobs = {}, {}, [], []
    for name, scene_name, target, r in PROBLEMS:
        if scene_name not in scenes:
            scenes[scene_name] = load_scene(ROOT / "config" / "scenes" / f"{scene_name}.yaml")
            planners[scene_name] = PathPlanner(scenes[scene_name], PathOptions())
        scene, planner = scenes[scene_name], planners[scene_name]
        state = ContactState.initial(scene)
        context = planner.context(state)
        rooted = context.rooted
        full_times, ours, goal = [], [], None
        for seed in range(seeds):
            began = time.perf_counter()
            planned = planner.plan(PathRequest(state, goal_interface=target, goal_rotation_index=r,
                                               seed=seed, max_planning_time=30.0))
            full_times.append(time.perf_counter() - began)
            if not planned.ok:
                raise SystemExit(f"{name}: {planned.message}")
            transfer = planned.value.segments[0]
            k = int(np.argmin(np.abs(planned.value.trajectory.t - transfer.end_time)))
            goal = rooted.to_model(planned.value.trajectory.q[k])
        start = rooted.to_model(state.q)
        options = RrtOptions(max_planning_time=30.0)
        for seed in range(seeds):
            began = time.perf_counter()
            path = planner.joint_path(context, start, goal, seed, options.max_planning_time)
            elapsed = time.perf_counter() - began
            if not path.ok:
                raise SystemExit(f"{name}: {path.message}")
            timed = time_path(path.value, context.max_velocity, context.max_acceleration,
                              TimingOptions())
            ours.append({"time": elapsed, "length": path_length(path.value),
                         "duration": timed.duration, "waypoints": path.value.tolist()})
        rows.append({"name": name, "full": full_times, "ours": ours})
        # Where every collision primitive is at the start, for the peer to confirm that its
        # model of the exported URDF is the same robot.
        import pinocchio as pin
        pin.updateGeometryPlacements(rooted.model, context.collision.data,
                                     context.collision.geometry, context.collision.geometry_data,
                                     start)
        placements = {geometry_link(n): context.collision.geometry_data.oMg[k].homogeneous.tolist()
                      for k, n in enumerate(context.collision.names)}
        peer_jobs.append({"name": name, "urdf": rooted_urdf(context), "placements": placements,
                          "pairs": peer_pairs(context), "start": start.tolist(),
                          "goal": goal.tolist(), "seeds": seeds,
                          "max_velocity": context.max_velocity.tolist(),
                          "max_acceleration": context.max_acceleration.tolist(),
                          "resolution": options.resolution,
                          "waypoints": [o["waypoints"] for o in ours]})
    return rows, peer_jobs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="runs per problem (default 5)")
    args = parser.parse_args()
    python = peers_python()
    rows, jobs = our_problems(args.seeds)
    with tempfile.TemporaryDirectory() as tmp:
        job_file, result_file = Path(tmp) / "jobs.json", Path(tmp) / "results.json"
        job_file.write_text(json.dumps(jobs))
        subprocess.run([str(python), str(HERE / "peers" / "path_peer.py"), str(job_file),
                        str(result_file)], check=True)
        peers = {p["name"]: p for p in json.loads(result_file.read_text())}
    for name, peer in peers.items():
        if peer["model_error"] > 1e-9:
            raise SystemExit(f"{name}: the peer's model differs from locoman's by "
                             f"{peer['model_error']:.2e} m")
    median = statistics.median
    print()
    print(f"{'problem':30} {'locoman':>9} {'pyroboplan':>11} {'speed-up':>9} "
          f"{'len ours':>9} {'len peer':>9} {'dur ours':>9} {'TOPP-RA':>8} {'ratio':>6} "
          f"{'polyline':>9} {'plan_path':>10}")
    print(f"{'':30} {'[ms]':>9} {'[ms]':>11} {'':>9} {'[rad]':>9} {'[rad]':>9} {'[s]':>9} "
          f"{'[s]':>8} {'':>6} {'[s]':>9} {'[ms]':>10}")
    speedups, duration_ratios, ours_all, peers_all, longer = [], [], [], [], 0
    for row in rows:
        peer = peers[row["name"]]
        t_ours = median(o["time"] for o in row["ours"]) * 1e3
        solved = [p for p in peer["runs"] if p["solved"]]
        t_peer = median(p["time"] for p in peer["runs"]) * 1e3
        ours_all += [o["time"] for o in row["ours"]]
        peers_all += [p["time"] for p in peer["runs"]]
        duration = median(o["duration"] for o in row["ours"])
        topp = median(peer["toppra_spline"])
        polyline = median(peer["toppra_polyline"])
        ratio = duration / topp
        speedups.append(t_peer / t_ours)
        our_length = median(o["length"] for o in row["ours"])
        duration_ratios.append(ratio)
        peer_length = median(p["length"] for p in solved) if solved else float("nan")
        longer += our_length > 1.01 * peer_length
        print(f"{row['name']:30} {t_ours:9.1f} {t_peer:11.1f} {t_peer / t_ours:8.1f}x "
              f"{our_length:9.2f} {peer_length:9.2f} "
              f"{duration:9.2f} {topp:8.2f} {ratio:6.2f} {polyline:9.2f} "
              f"{median(row['full']) * 1e3:10.1f}"
              + ("" if len(solved) == len(peer["runs"]) else
                 f"  (pyroboplan solved {len(solved)}/{len(peer['runs'])})"))
    overall = median(peers_all) / median(ours_all)
    print()
    print(f"planning: locoman median {median(ours_all) * 1e3:.1f} ms, pyroboplan median "
          f"{median(peers_all) * 1e3:.1f} ms: {overall:.1f}x faster (target: at least 10x); "
          f"slowest problem {min(speedups):.1f}x (target: at least 3x on every problem)")
    print(f"length: locoman's median joint path longer than pyroboplan's by more than 1 % on "
          f"{longer} of {len(rows)} problems (target: none)")
    print(f"duration: locoman / TOPP-RA (spline through the same waypoints), median "
          f"{median(duration_ratios):.3f}, worst {max(duration_ratios):.3f} "
          "(target: within 1.10)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
