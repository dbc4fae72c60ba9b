"""Plans written by hand for the validator's own tests: the robot standing or moving one
joint, with latch commands, in the project's scenes. Only scene data is used."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from locoman_common.state import ContactState
from locoman_validator.simulate import LatchCommand, PlanInput

ROOT = Path(__file__).resolve().parents[3]
MAR_SCENE = ROOT / "config" / "scenes" / "mirror_telescope.yaml"
PERIOD = 0.01  # s between samples


def standing(scene, q=None, seconds: float = 1.0, latches=(), start=None) -> PlanInput:
    """The robot holding still at ``q`` (default: the scene's start) for ``seconds``."""
    q = scene.initial.q if q is None else np.asarray(q, dtype=float)
    t = np.round(np.arange(0.0, seconds + 1e-9, PERIOD), 9)
    rows = np.tile(q, (len(t), 1))
    state = start or ContactState.initial(scene)
    state.q = rows[0].copy()
    return PlanInput(list(scene.robot.joint_names), t, rows, np.zeros_like(rows),
                     np.zeros_like(rows), list(latches), state)


def swing(scene, joint: str, acceleration: float, seconds: float = 2.0) -> PlanInput:
    """One joint accelerated from rest at ``acceleration`` (rad/s^2) for half the time and
    decelerated back to rest for the other half (a bang-bang move), the others still."""
    plan = standing(scene, seconds=seconds)
    j = scene.robot.joint_index(joint)
    half = seconds / 2
    t = plan.t
    a = np.where(t < half, acceleration, -acceleration)
    v = np.where(t < half, acceleration * t, acceleration * (seconds - t))
    q = np.where(t < half, acceleration * t * t / 2,
                 acceleration * half * half - acceleration * (seconds - t) ** 2 / 2)
    plan.q[:, j] += q
    plan.v[:, j] = v
    plan.a[:, j] = a
    plan.a[-1, j] = 0.0
    return plan


def command(time: float, a: str, b: str, rotation_index: int, latch: bool) -> LatchCommand:
    return LatchCommand(time, a, b, rotation_index, latch)
