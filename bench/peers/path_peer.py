#!/usr/bin/env python3
"""Runs inside bench/.venv-peers: pyroboplan's RRT-Connect and TOPP-RA on the jobs that
bench/path_planning.py wrote. Not part of locoman; it imports nothing of it.

argv: jobs.json results.json
"""

import contextlib
import io
import json
import sys
import tempfile
import time

import numpy as np
import pinocchio as pin
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint
from pyroboplan.planning.path_shortcutting import shortcut_path
from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions


def load(urdf_text, pairs):
    with tempfile.NamedTemporaryFile("w", suffix=".urdf") as f:
        f.write(urdf_text)
        f.flush()
        model = pin.buildModelFromUrdf(f.name)
        collision = pin.buildGeomFromUrdf(model, f.name, pin.GeometryType.COLLISION)
    wanted = {frozenset(p) for p in pairs}
    owner = [model.frames[g.parentFrame].name for g in collision.geometryObjects]
    for i in range(len(owner)):
        for j in range(i + 1, len(owner)):
            if frozenset((owner[i], owner[j])) in wanted:
                collision.addCollisionPair(pin.CollisionPair(i, j))
    return model, collision


def toppra_duration(waypoints, vmax, amax):
    waypoints = np.asarray(waypoints)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    path = ta.SplineInterpolator(s / s[-1], waypoints, bc_type="clamped")
    limits = [constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
              constraint.JointAccelerationConstraint(np.column_stack([-amax, amax]))]
    instance = algo.TOPPRA(limits, path, gridpoints=np.linspace(0, 1, 1001), solver_wrapper="seidel")
    trajectory = instance.compute_trajectory(0, 0)
    return float(trajectory.duration)


def main():
    jobs = json.load(open(sys.argv[1]))
    results = []
    ta.setup_logging("WARNING")
    for job in jobs:
        model, collision = load(job["urdf"], job["pairs"])
        start, goal = np.array(job["start"]), np.array(job["goal"])
        data, geometry_data = model.createData(), collision.createData()
        pin.updateGeometryPlacements(model, data, collision, geometry_data, start)
        model_error = 0.0
        for k, g in enumerate(collision.geometryObjects):
            expected = np.array(job["placements"][model.frames[g.parentFrame].name])
            model_error = max(model_error, float(np.abs(geometry_data.oMg[k].homogeneous - expected).max()))
        runs = []
        for seed in range(job["seeds"]):
            options = RRTPlannerOptions(max_step_size=job["resolution"], rrt_connect=True,
                                        bidirectional_rrt=True, max_planning_time=60.0,
                                        rng_seed=seed)
            planner = RRTPlanner(model, collision, options)
            began = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):  # it prints its progress
                path = planner.plan(start, goal)
                if path is not None:
                    path = shortcut_path(model, collision, path, max_step_size=job["resolution"])
            elapsed = time.perf_counter() - began
            length = (float(np.sum(np.linalg.norm(np.diff(np.array(path), axis=0), axis=1)))
                      if path is not None else None)
            runs.append({"time": elapsed, "solved": path is not None, "length": length})
        vmax, amax = np.array(job["max_velocity"]), np.array(job["max_acceleration"])
        spline = [toppra_duration(w, vmax, amax) for w in job["waypoints"]]
        # The exact polyline: rest to rest on each straight piece.
        polyline = [sum(toppra_duration(np.array([a, b]), vmax, amax)
                        for a, b in zip(w[:-1], w[1:])) for w in job["waypoints"]]
        results.append({"name": job["name"], "runs": runs, "toppra_spline": spline,
                        "model_error": model_error, "pairs": len(collision.collisionPairs),
                        "toppra_polyline": polyline})
        print(f"peers: {job['name']} done", file=sys.stderr, flush=True)
    json.dump(results, open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
