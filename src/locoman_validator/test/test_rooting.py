"""The validator's re-rooting of a URDF: by hand on two links turned 90 degrees, and the
whole WM described from either end is the same robot."""

import math

import numpy as np
import pinocchio as pin
import pytest

from locoman_validator.rooting import rooted_urdf

TWO_LINKS = """<robot name="two">
  <link name="base"><inertial><origin xyz="0 0 0.5"/><mass value="2"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="tip"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


def mass_centre_in_tip(model, q):
    """Where the old root's mass centre is, in the tip's frame, at joint position q."""
    data = model.createData()
    pin.forwardKinematics(model, data, np.array([q]))
    return data.oMi[1].act(model.inertias[1].lever)


def test_two_links_turned_90_degrees_seen_from_the_tip():
    model = pin.buildModelFromXML(rooted_urdf(TWO_LINKS, "tip"))
    # The old root seen from the tip is R(-z, q) T^-1 with T = (Rz(90 deg), (1, 0, 0)):
    # T^-1 takes its mass centre (0, 0, 0.5) to (0, 1, 0.5), then Rz(-q) turns it.
    assert model.inertias[1].mass == pytest.approx(2.0)
    assert np.allclose(mass_centre_in_tip(model, 0.0), [0, 1, 0.5])
    assert np.allclose(mass_centre_in_tip(model, math.pi / 2), [1, 0, 0.5])
    # The tip's own mass stays where it was, on the universe.
    assert model.inertias[0].mass == pytest.approx(1.0)
    assert np.allclose(model.inertias[0].lever, [0.5, 0, 0])


def test_the_wm_seen_from_either_end_is_the_same_robot(scene):
    text = scene.robot.config.urdf.read_text()
    names = list(scene.robot.joint_names)
    models = {link: pin.buildModelFromXML(rooted_urdf(text, link))
              for link in ("ee_a", "ee_a_si", "ee_b_si")}
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1, 1, len(names))
        between = []
        for model in models.values():
            order = [names.index(model.names[i]) for i in range(1, model.njoints)]
            data = model.createData()
            pin.framesForwardKinematics(model, data, q[order])
            a, b = (data.oMf[model.getFrameId(f)] for f in ("ee_a_si", "ee_b_si"))
            between.append(a.actInv(b))
        for other in between[1:]:
            assert np.allclose(other.homogeneous, between[0].homogeneous, atol=1e-12)
    masses = [sum(m.inertias[i].mass for i in range(m.njoints)) for m in models.values()]
    assert masses == pytest.approx([14.0] * 3)
