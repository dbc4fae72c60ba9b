"""Dispersed plants: seeded samples of how a real robot differs from its model, for Monte
Carlo validation (``study.py``).

Sample k of a study depends only on (dispersion seed, k), so that any sample can be run again
alone and gives the same plant. A sample covers each URDF link's mass and rotational inertia
(relative), its centre of mass (an offset, m, in the link's frame), the payloads' mass and
inertia (relative), viscous and Coulomb friction at each joint (drawn uniformly from 0 to a
bound), the joint-position sensor's noise (rad, on what the controller reads) and a control
delay (whole control samples between a measurement and the torque it gives).

Normal draws are cut at 3 sigma, and a relative factor never goes below 0.1, so that no
sample has a link of zero or negative mass. The sensor's noise draws come from a generator
seeded by the sample too (``noise_seed``), read in the simulation's step order.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

CUT = 3.0  # normal draws are cut at this many sigmas
LEAST_FACTOR = 0.1  # no relative factor below this
# Coulomb friction is c tanh(v / STICTION_VELOCITY): the sign function, smoothed below
# 0.1 mrad/s (and capped by what stops the joint in one step, ``friction``).
STICTION_VELOCITY = 1.0e-4  # rad/s


@dataclass(frozen=True)
class DispersionOptions:
    """The magnitudes of a dispersion study; 0 turns a kind of error off."""
    # The defaults, argued in docs/dispersions.md: a robot weighed and measured on the
    # ground, its drives' friction identified, a high-resolution encoder and a 1 kHz loop.
    mass_sigma: float = 0.02  # relative, each link's mass and rotational inertia
    com_sigma: float = 0.002  # m, each axis of each link's centre of mass
    payload_sigma: float = 0.02  # relative, each payload's mass and inertia
    viscous_max: float = 0.05  # N m s/rad, each joint's viscous friction, from 0 to this
    # N m, each joint's Coulomb friction, from 0 to this. Off by default: with the sensor's
    # noise or a delay, the controller hunts against it at rest (a stick-slip cycle of
    # micro-motions whose accelerations pass the hard limits), measured in docs/dispersions.md.
    coulomb_max: float = 0.0
    sensor_sigma: float = 2.0e-5  # rad, the joint-position sensor's noise
    delay_max: int = 1  # control samples of delay, from 0 to this

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be a finite number >= 0, not {value!r}")
        if int(self.delay_max) != self.delay_max:
            raise ValueError(f"delay_max must be a whole number of samples, not {self.delay_max}")

    @classmethod
    def of(cls, values: dict[str, float]) -> DispersionOptions:
        """The options with ``values`` (by name, as numbers: a request's or a command
        line's) in place of the defaults; ValueError when one is not a magnitude's."""
        return cls(**{name: (int(value) if name == "delay_max" and float(value).is_integer()
                             else float(value)) for name, value in values.items()})

    @property
    def nominal(self) -> bool:
        """True when every magnitude is 0: each sample is the model itself."""
        return all(getattr(self, f.name) == 0 for f in fields(self))


@dataclass(frozen=True)
class PlantSample:
    """One dispersed plant: per URDF link with an inertial (in the file's order) a mass
    factor and a centre-of-mass offset (m, link frame); per joint (physical order)
    friction; and the payload factor, the sensor's noise and the delay."""
    seed: int
    index: int
    mass_factors: np.ndarray
    com_offsets: np.ndarray  # (links, 3)
    payload_factor: float
    viscous: np.ndarray  # N m s/rad
    coulomb: np.ndarray  # N m
    sensor_sigma: float  # rad
    delay: int  # control samples

    @property
    def noise_seed(self) -> list[int]:
        """The seed of the sensor noise's generator."""
        return [self.seed & 0xFFFFFFFF, self.index, 1]

    def payload(self, inertia: pin.Inertia) -> pin.Inertia:
        return dispersed(inertia, self.payload_factor, np.zeros(3))


def dispersed(inertia: pin.Inertia, factor: float, offset: np.ndarray) -> pin.Inertia:
    """``inertia`` with its mass and its rotational inertia about the centre of mass times
    ``factor``, and its centre of mass moved by ``offset`` (m, same frame)."""
    return pin.Inertia(inertia.mass * factor, inertia.lever + np.asarray(offset, dtype=float),
                       inertia.inertia * factor)


def inertial_links(urdf: str) -> int:
    """How many links of a URDF have an inertial (what ``sample_plant`` draws for)."""
    return sum(1 for link in ElementTree.fromstring(urdf).iter("link")
               if link.find("inertial") is not None)


def dispersed_urdf(urdf: str, sample: PlantSample) -> str:
    """The URDF text with each inertial link's mass and inertia times its factor and its
    centre of mass moved by its offset (the inertial's origin, link frame)."""
    root = ElementTree.fromstring(urdf)
    links = [link for link in root.iter("link") if link.find("inertial") is not None]
    if len(links) != len(sample.mass_factors):
        raise ValueError(f"the sample has {len(sample.mass_factors)} links, the URDF "
                         f"{len(links)} with an inertial")
    for link, factor, offset in zip(links, sample.mass_factors, sample.com_offsets):
        inertial = link.find("inertial")
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * float(factor)))
        inertia = inertial.find("inertia")
        if inertia is not None:
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                inertia.set(key, repr(float(inertia.get(key, "0")) * float(factor)))
        origin = inertial.find("origin")
        if origin is None:
            origin = ElementTree.SubElement(inertial, "origin")
        xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        origin.set("xyz", " ".join(repr(float(x)) for x in xyz + offset))
    return ElementTree.tostring(root, encoding="unicode")


def sample_plant(options: DispersionOptions, seed: int, k: int, links: int,
                 joints: int) -> PlantSample:
    """Sample ``k`` of the study seeded ``seed``, for a URDF of ``links`` inertial links
    and ``joints`` joints."""
    if k < 0 or links < 0 or joints < 0:
        raise ValueError("the sample index and the counts must be >= 0")
    rng = np.random.default_rng([seed & 0xFFFFFFFF, k])

    def normal(size):
        return np.clip(rng.standard_normal(size), -CUT, CUT)

    mass = np.maximum(1.0 + options.mass_sigma * normal(links), LEAST_FACTOR)
    com = options.com_sigma * normal((links, 3))
    payload = max(1.0 + options.payload_sigma * float(normal(1)[0]), LEAST_FACTOR)
    viscous = options.viscous_max * rng.uniform(size=joints)
    coulomb = options.coulomb_max * rng.uniform(size=joints)
    delay = int(rng.integers(0, int(options.delay_max) + 1))
    return PlantSample(seed, k, mass, com, payload, viscous, coulomb, options.sensor_sigma,
                       delay)


def friction(sample: PlantSample, velocity: np.ndarray, inertia: np.ndarray, dt: float
             ) -> np.ndarray:
    """The friction torques (N m) opposing joint ``velocity`` (rad/s) for one step of ``dt``
    s, joint vectors in the order of ``sample.viscous``. Coulomb friction is c tanh(v /
    STICTION_VELOCITY), and never more than what stops the joint within the step
    (``inertia``: each joint's own, kg m^2, the diagonal of the joint-space inertia): a
    fixed step cannot reverse the motion it opposes."""
    coulomb = sample.coulomb * np.tanh(velocity / STICTION_VELOCITY)
    stop = np.abs(velocity) * inertia / dt
    return sample.viscous * velocity + np.clip(coulomb, -stop, stop)
