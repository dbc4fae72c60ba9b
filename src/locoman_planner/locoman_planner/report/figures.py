"""The report's plots as PNG figures for documents (matplotlib, Agg: no display needed),
drawn from the same ``report_data`` dict as the HTML report."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import numpy as np

DPI = 150
WIDTH = 7.5  # in: a page's text width at 150 dpi is about 1100 px
EE_COLORS = ["#6a9fd8", "#e8a33d", "#9b6ad8", "#4fb37a"]
STATUS_STYLE = {"planned": ("#2b7bba", "-"), "failed": ("#d62728", "--"),
                "no_ik": ("#ff7f0e", ":"), "not_tried": ("#b0b0b0", ":")}
MAX_UNTRIED_DRAWN = 30  # beyond this many, steps not tried hide the graph: counted, not drawn


def write_figures(data: dict, directory: str | os.PathLike) -> list[Path]:
    """Writes joints_torque.png, joints_velocity.png, joints_acceleration.png, si_load.png
    and, when the data has a locomotion graph, graph.png into ``directory``; returns
    their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    joints = (data.get("series") or {}).get("joints")
    simulated = data.get("simulated") or {}
    if joints:
        for key, word in (("torque_ratio", "torque"), ("velocity_ratio", "velocity"),
                          ("acceleration_ratio", "acceleration")):
            written.append(_save(_joint_figure(data, joints, simulated.get("joints"), key, word),
                                 directory / f"joints_{word}.png"))
    si = (data.get("series") or {}).get("si_load")
    if si:
        figure = _si_figure(data, si, simulated.get("si_load"))
        written.append(_save(figure, directory / "si_load.png"))
    if data.get("graph"):
        written.append(_save(_graph_figure(data), directory / "graph.png"))
    return written


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=DPI, format="png")
    _pyplot().close(fig)
    os.replace(tmp, path)
    return path


def _groundings(ax, data: dict, switches: bool) -> None:
    """Shades each grounding interval by its end effector; dotted lines at the switches."""
    names = []
    for i, g in enumerate(data.get("groundings") or []):
        if g["end_effector"] not in names:
            names.append(g["end_effector"])
        color = EE_COLORS[names.index(g["end_effector"]) % len(EE_COLORS)]
        ax.axvspan(g["start"], g["end"], color=color, alpha=0.12, lw=0)
        if switches and i > 0:
            ax.axvline(g["start"], color="#555", lw=1, ls=":")


def _joint_figure(data, joints, sim_joints, key, word):
    chains = joints["chains"]
    fig, axes = _pyplot().subplots(len(chains), 1, figsize=(WIDTH, 2.6 * len(chains) + 0.6),
                                   sharex=True, squeeze=False, layout="constrained")
    t = np.asarray(joints["times"], dtype=float)
    for ax, chain in zip(axes[:, 0], chains):
        _groundings(ax, data, switches=False)
        for i, name in enumerate(chain["joints"]):
            ax.plot(t, np.asarray(chain[key][i], dtype=float), lw=1.1, color=f"C{i % 10}",
                    label=name)
        sim = next((c for c in (sim_joints or {}).get("chains", [])
                    if c["name"] == chain["name"]), None)
        if sim:
            ts = np.asarray(sim_joints["times"], dtype=float)
            for i, name in enumerate(sim["joints"]):
                k = chain["joints"].index(name) if name in chain["joints"] else i
                ax.plot(ts, np.asarray(sim[key][i], dtype=float), lw=0.9, ls="--",
                        color=f"C{k % 10}")
        for y in (1, -1):
            ax.axhline(y, color="#c0392b", lw=1, ls="--")
        ax.set_ylim(-1.15, 1.15)
        ax.set_ylabel(f"{word} / limit")
        ax.set_title(f"{chain['name']}: joint {word} as a ratio of its limit"
                     + (" (dashed: simulated)" if sim else ""), fontsize=10)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 0].set_xlim(0, data.get("duration") or (t[-1] if len(t) else 1))
    return fig


def _si_figure(data, si, sim):
    fig, axes = _pyplot().subplots(3, 1, figsize=(WIDTH, 8.0), sharex=True,
                                   layout="constrained")
    t = np.asarray(si["times"], dtype=float)
    ts = np.asarray(sim["times"], dtype=float) if sim else None
    lim = si.get("limits") or {}
    limit_of = {k: f"{k} ({lim[k]:.0f} {'N' if k in ('axial', 'shear') else 'N m'})" for k in lim}
    groups = [("ratios", ["axial", "shear", "bending", "torsion"], "load / limit",
               "grounded SI: load over its limit"),
              ("force", ["fx", "fy", "fz"], "force [N]",
               "the robot's force on the grounded SI (SI frame)"),
              ("moment", ["mx", "my", "mz"], "moment [N m]",
               "the robot's moment on the grounded SI (SI frame)")]
    for ax, (key, names, ylabel, title) in zip(axes, groups):
        _groundings(ax, data, switches=True)
        for i, name in enumerate(names):
            ax.plot(t, np.asarray(si[key][name], dtype=float), lw=1.2, color=f"C{i}",
                    label=limit_of.get(name, name) if key == "ratios" else name)
            if sim and sim.get(key, {}).get(name) is not None:
                ax.plot(ts, np.asarray(sim[key][name], dtype=float), lw=0.9, ls="--", color=f"C{i}")
        if key == "ratios":
            ax.axhline(1, color="#c0392b", lw=1, ls="--")
        ax.set_ylabel(ylabel)
        ax.set_title(title + (" (dashed: simulated)" if sim else ""), fontsize=10)
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(0, data.get("duration") or (t[-1] if len(t) else 1))
    return fig


def _plane(points: np.ndarray):
    """Projection on the plane that spreads ``points`` most (their two principal axes)."""
    mean = points.mean(axis=0)
    centred = points - mean
    if len(points) < 2 or np.allclose(centred, 0):
        return lambda p: (np.asarray(p, dtype=float) - mean)[:2]
    _, _, vt = np.linalg.svd(centred, full_matrices=True)
    return lambda p: (np.asarray(p, dtype=float) - mean) @ vt[:2].T


def _graph_figure(data):
    graph = data["graph"]
    supports = {s["id"]: s["pose"][:3] for s in (data.get("replay") or {}).get("supports") or []}
    nodes = graph["nodes"]
    points = [n["position"] for n in nodes] + [supports[e["to_support"]] for e in graph["edges"]
                                                 if e["to"] is None and e["to_support"] in supports]
    project = _plane(np.asarray(points or [[0, 0, 0]], dtype=float))
    projected = np.asarray([project(p) for p in points] or [[0, 0]])
    span = max(1e-3, float(np.ptp(projected, axis=0).max()))
    spots: dict[tuple, list] = {}
    for n in nodes:
        spots.setdefault(tuple(np.round(n["position"], 3)), []).append(n)
    xy = {}
    for group in spots.values():  # states at one support on a small circle around it
        for k, n in enumerate(group):
            r = 0.035 * span if len(group) > 1 else 0.0
            a = 2 * np.pi * k / len(group)
            xy[n["id"]] = project(n["position"]) + r * np.array([np.cos(a), np.sin(a)])
    fig, ax = _pyplot().subplots(figsize=(WIDTH, 5.5), layout="constrained")
    seen = set()
    untried = sum(e["status"] == "not_tried" for e in graph["edges"])
    hidden = untried > MAX_UNTRIED_DRAWN
    for e in graph["edges"]:
        if hidden and e["status"] == "not_tried":
            continue
        a = xy.get(e["from"])
        b = xy.get(e["to"]) if e["to"] is not None else (
            project(supports[e["to_support"]]) if e["to_support"] in supports else None)
        if a is None or b is None:
            continue
        if e["on_path"]:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="#111", lw=6, alpha=0.3,
                    solid_capstyle="round",
                    label=None if "path" in seen else "chosen path")
            seen.add("path")
        color, style = STATUS_STYLE.get(e["status"], ("#888", "-"))
        ax.plot([a[0], b[0]], [a[1], b[1]], color=color, ls=style, lw=1.4,
                label=None if e["status"] in seen else f"edge {e['status'].replace('_', ' ')}")
        seen.add(e["status"])
    for n in nodes:
        x, y = xy[n["id"]]
        if n["goal"]:
            ax.plot(x, y, marker="*", ms=16, color="#e0572b", ls="",
                    label=None if "goal" in seen else "goal")
            seen.add("goal")
        elif n["start"]:
            ax.plot(x, y, marker="s", ms=10, color="#2a9d3a", ls="",
                    label=None if "start" in seen else "start")
            seen.add("start")
        else:
            kind = "expanded" if n["expanded"] else "explored"
            ax.plot(x, y, marker="o", ms=8, ls="", mec="#2b7bba", mew=1.5,
                    mfc="#2b7bba" if n["expanded"] else "white",
                    label=None if kind in seen else kind)
            seen.add(kind)
        if n["on_path"] or n["start"] or n["goal"]:
            ax.annotate(f"{n['support']}\n{n['cost']:.3g}", (x, y), textcoords="offset points",
                        xytext=(0, 9), ha="center", fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.12)  # room for the labels above the nodes
    ax.set_xlabel("m (principal plane of the supports)")
    ax.set_ylabel("m")
    ax.set_title(f"locomotion graph: {len(nodes)} contact states, {len(graph['edges'])} edges"
                 + (f" ({untried} not tried, not drawn)" if hidden else ""), fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    ax.grid(alpha=0.3)
    return fig


@cache
def _pyplot():
    """matplotlib.pyplot, on the Agg backend (no display needed)."""
    # Imported at the first figure, not with this module: matplotlib takes a second or more
    # to load, and every `locoman` command (--help too) imports this module.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
