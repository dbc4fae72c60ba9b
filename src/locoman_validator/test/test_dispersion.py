"""Dispersed plants: seeded by (seed, k) alone, magnitudes as asked, inertias by hand."""

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from locoman_validator.dispersion import (
    DispersionOptions,
    PlantSample,
    dispersed,
    dispersed_urdf,
    friction,
    inertial_links,
    sample_plant,
)


def test_a_sample_depends_only_on_the_seed_and_its_index():
    options = DispersionOptions()
    a, again = sample_plant(options, 7, 3, 9, 8), sample_plant(options, 7, 3, 9, 8)
    for name in ("mass_factors", "com_offsets", "viscous", "coulomb"):
        assert np.array_equal(getattr(a, name), getattr(again, name))
    assert (a.payload_factor, a.delay) == (again.payload_factor, again.delay)
    assert not np.array_equal(a.mass_factors, sample_plant(options, 7, 4, 9, 8).mass_factors)
    assert not np.array_equal(a.mass_factors, sample_plant(options, 8, 3, 9, 8).mass_factors)


def test_zero_magnitudes_give_the_nominal_plant():
    zero = DispersionOptions(0, 0, 0, 0, 0, 0, 0)
    sample = sample_plant(zero, 1, 0, 5, 4)
    assert np.all(sample.mass_factors == 1.0) and np.all(sample.com_offsets == 0.0)
    assert sample.payload_factor == 1.0 and sample.delay == 0
    assert np.all(sample.viscous == 0.0) and np.all(sample.coulomb == 0.0)


def test_draws_stay_within_their_bounds():
    options = DispersionOptions(mass_sigma=0.1, com_sigma=0.01, viscous_max=0.3,
                                coulomb_max=0.2, delay_max=3)
    samples = [sample_plant(options, 5, k, 10, 7) for k in range(200)]
    masses = np.concatenate([s.mass_factors for s in samples])
    assert masses.min() >= 1 - 3 * 0.1 and masses.max() <= 1 + 3 * 0.1
    assert abs(masses.std() - 0.1) < 0.01  # 2,000 draws of sigma 0.1
    assert max(np.abs(s.com_offsets).max() for s in samples) <= 3 * 0.01
    assert all(0 <= s.viscous.min() and s.viscous.max() <= 0.3 for s in samples)
    assert all(0 <= s.coulomb.min() and s.coulomb.max() <= 0.2 for s in samples)
    assert {s.delay for s in samples} == {0, 1, 2, 3}


def test_a_dispersed_body_by_hand():
    """A 2 kg body, centre of mass at (0.1, 0, 0), rotational inertia diag(1, 2, 3) about
    it: times 1.5 is 3 kg and diag(1.5, 3, 4.5); moved 0.02 m along y, the centre is at
    (0.1, 0.02, 0), and the inertia about the body origin gains m d^2 for the new lever."""
    body = pin.Inertia(2.0, np.array([0.1, 0.0, 0.0]), np.diag([1.0, 2.0, 3.0]))
    out = dispersed(body, 1.5, np.array([0.0, 0.02, 0.0]))
    assert out.mass == pytest.approx(3.0)
    assert np.allclose(out.lever, [0.1, 0.02, 0.0])
    assert np.allclose(out.inertia, np.diag([1.5, 3.0, 4.5]))
    # About the origin, z: I_zz + m (x^2 + y^2) = 4.5 + 3 (0.01 + 0.0004)
    assert out.matrix()[5, 5] == pytest.approx(4.5 + 3.0 * (0.1 ** 2 + 0.02 ** 2))


@pytest.mark.parametrize("bad", [{"mass_sigma": -0.1}, {"com_sigma": math.nan},
                                 {"viscous_max": math.inf}, {"delay_max": 1.5},
                                 {"sensor_sigma": "0.1"}])
def test_bad_magnitudes_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        DispersionOptions(**bad)


def test_friction_by_hand():
    """Viscous 0.5 N m s/rad at 2 rad/s is 1 N m; Coulomb 0.3 N m at 1 rad/s is 0.3 N m
    (tanh(1e4) = 1); at 1e-6 rad/s, a joint of 0.01 kg m^2 stopped within 1 ms needs only
    1e-5 N m, so Coulomb friction gives no more."""
    sample = PlantSample(1, 0, np.ones(1), np.zeros((1, 3)), 1.0, np.array([0.5, 0.0, 0.0]),
                         np.array([0.0, 0.3, 0.3]), 0.0, 0)
    torques = friction(sample, np.array([2.0, 1.0, 1e-6]), np.full(3, 0.01), 1e-3)
    assert torques[0] == pytest.approx(1.0)
    assert torques[1] == pytest.approx(0.3)
    assert torques[2] == pytest.approx(1e-6 * 0.01 / 1e-3)


def test_a_dispersed_urdf_scales_the_robots_mass(scene):
    """Every link 20 % heavier: the WM's 14 kg become 16.8 kg; each centre of mass moved
    by (0, 0, 0.01) m."""
    urdf = Path(scene.robot.config.urdf).read_text()
    links = inertial_links(urdf)
    sample = PlantSample(1, 0, np.full(links, 1.2), np.tile([0.0, 0.0, 0.01], (links, 1)), 1.0,
                         np.zeros(7), np.zeros(7), 0.0, 0)
    before = pin.buildModelFromXML(urdf)
    after = pin.buildModelFromXML(dispersed_urdf(urdf, sample))
    mass = sum(i.mass for i in before.inertias)
    assert mass == pytest.approx(14.0)
    assert sum(i.mass for i in after.inertias) == pytest.approx(1.2 * mass)
    # The first body (one link with its inertial): its centre of mass 1 cm higher.
    assert np.allclose(after.inertias[1].lever - before.inertias[1].lever, [0, 0, 0.01])
