"""Dispersed plants (issue 24, in progress): seeded samples of how a real robot differs from
its model, for Monte Carlo validation.

Sample k of a study depends only on (dispersion seed, k), so that any sample can be run again
alone and gives the same plant. A sample covers each body's mass and inertia (relative),
each body's centre of mass (an offset, m, in the body's joint frame), the payloads' mass
(relative), viscous and Coulomb friction at each joint (bounded, drawn uniformly), the
joint-position sensor's noise (rad) and a control delay (whole control samples).

Normal draws are cut at 3 sigma, and a relative factor never goes below 0.1, so that no
sample has a body of zero or negative mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

CUT = 3.0  # normal draws are cut at this many sigmas
LEAST_FACTOR = 0.1  # no relative factor below this


@dataclass(frozen=True)
class DispersionOptions:
    """The magnitudes of a dispersion study; 0 turns a kind of error off."""
    mass_sigma: float = 0.05  # relative, each body's mass and rotational inertia
    com_sigma: float = 0.005  # m, each axis of each body's centre of mass
    payload_sigma: float = 0.05  # relative, each payload's mass and inertia
    viscous_max: float = 0.5  # N m s/rad, each joint's viscous friction, from 0 to this
    coulomb_max: float = 0.5  # N m, each joint's Coulomb friction, from 0 to this
    sensor_sigma: float = 1.0e-4  # rad, the joint-position sensor's noise
    delay_max: int = 2  # control samples of delay, from 0 to this

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be a finite number >= 0, not {value!r}")
        if int(self.delay_max) != self.delay_max:
            raise ValueError(f"delay_max must be a whole number of samples, not {self.delay_max}")


@dataclass(frozen=True)
class PlantSample:
    """One dispersed plant: per body (the model's joints 1.., in order) a mass factor and a
    centre-of-mass offset (m, body frame); per joint (physical order) friction; and the
    payload factor, sensor noise and delay."""
    index: int
    mass_factors: np.ndarray
    com_offsets: np.ndarray  # (bodies, 3)
    payload_factor: float
    viscous: np.ndarray  # N m s/rad
    coulomb: np.ndarray  # N m
    sensor_sigma: float  # rad
    delay: int  # control samples

    def body(self, i: int, inertia: pin.Inertia) -> pin.Inertia:
        """Body ``i``'s (0-based, the model's joint i + 1) inertia as this sample has it."""
        return dispersed(inertia, float(self.mass_factors[i]), self.com_offsets[i])

    def payload(self, inertia: pin.Inertia) -> pin.Inertia:
        return dispersed(inertia, self.payload_factor, np.zeros(3))


def dispersed(inertia: pin.Inertia, factor: float, offset: np.ndarray) -> pin.Inertia:
    """``inertia`` with its mass and its rotational inertia about the centre of mass times
    ``factor``, and its centre of mass moved by ``offset`` (m, same frame)."""
    return pin.Inertia(inertia.mass * factor, inertia.lever + np.asarray(offset, dtype=float),
                       inertia.inertia * factor)


def sample_plant(options: DispersionOptions, seed: int, k: int, bodies: int,
                 joints: int) -> PlantSample:
    """Sample ``k`` of the study seeded ``seed``, for a model of ``bodies`` bodies and
    ``joints`` joints."""
    if k < 0 or bodies < 0 or joints < 0:
        raise ValueError("the sample index and the counts must be >= 0")
    rng = np.random.default_rng([seed & 0xFFFFFFFF, k])

    def normal(size):
        return np.clip(rng.standard_normal(size), -CUT, CUT)

    mass = np.maximum(1.0 + options.mass_sigma * normal(bodies), LEAST_FACTOR)
    com = options.com_sigma * normal((bodies, 3))
    payload = max(1.0 + options.payload_sigma * float(normal(1)[0]), LEAST_FACTOR)
    viscous = options.viscous_max * rng.uniform(size=joints)
    coulomb = options.coulomb_max * rng.uniform(size=joints)
    delay = int(rng.integers(0, int(options.delay_max) + 1))
    return PlantSample(k, mass, com, payload, viscous, coulomb, options.sensor_sigma, delay)
