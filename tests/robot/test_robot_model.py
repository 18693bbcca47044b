"""pepper.xml against the reference numbers: names, axes, limits, link offsets, render settings."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES, REST_POSE
from narrob_agent.robot.kinematics import forward_kinematics
from narrob_agent.robot.model import BASE_JOINTS, CAMERAS, LED_GEOMS, load_model, mujoco

ZERO = {name: 0.0 for name in JOINT_NAMES}  # clamped where 0 is outside the range


@pytest.fixture(scope="module")
def model():
    return load_model()


# Axes in each joint's own frame, with signs flipped where the tree is upside down (legs).
AXES = {
    "HeadYaw": (0, 0, 1), "HeadPitch": (0, 1, 0),
    "LShoulderPitch": (0, 1, 0), "LShoulderRoll": (0, 0, 1), "LElbowYaw": (1, 0, 0),
    "LElbowRoll": (0, 0, 1), "LWristYaw": (1, 0, 0),
    "RShoulderPitch": (0, 1, 0), "RShoulderRoll": (0, 0, 1), "RElbowYaw": (1, 0, 0),
    "RElbowRoll": (0, 0, 1), "RWristYaw": (1, 0, 0),
    "HipRoll": (-1, 0, 0), "HipPitch": (0, -1, 0), "KneePitch": (0, -1, 0),
}


@pytest.mark.parametrize("name", JOINT_NAMES)
def test_joint_has_the_reference_axis_and_range(model, name):
    joint = model.joint(name)
    assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE
    np.testing.assert_allclose(joint.axis, AXES[name])
    assert joint.limited[0]
    np.testing.assert_allclose(joint.range, JOINT_LIMITS[name])


def test_one_position_actuator_per_joint_in_joint_order(model):
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == list(BASE_JOINTS) + list(JOINT_NAMES)
    for name in JOINT_NAMES:
        actuator = model.actuator(name)
        assert model.joint(actuator.trnid[0]).name == name
        assert actuator.biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE  # a position servo
        np.testing.assert_allclose(actuator.ctrlrange, JOINT_LIMITS[name])


def test_base_slides_and_turns_only(model):
    kinds = [model.joint(n).type[0] for n in BASE_JOINTS]
    assert kinds == [mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE]
    np.testing.assert_allclose([model.joint(n).axis for n in BASE_JOINTS], np.eye(3))
    assert model.njnt == len(BASE_JOINTS) + len(JOINT_NAMES)  # no free joint: it cannot tip over


def test_every_body_joint_and_geom_is_named(model):
    for kind, count in ((mujoco.mjtObj.mjOBJ_BODY, model.nbody), (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
                        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom), (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)):
        for i in range(1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0, count):  # body 0 is the world
            assert mujoco.mj_id2name(model, kind, i), f"unnamed {kind.name} {i}"


def test_mass_is_about_peppers(model):
    assert model.body("base").subtreemass[0] == pytest.approx(28.7, abs=0.5)


def test_link_offsets_match_the_urdf():
    p = forward_kinematics(ZERO, points=["Neck", "LShoulder", "RShoulder", "LElbow", "LWrist", "LHand", "Torso"])
    np.testing.assert_allclose(p["Torso"], 0, atol=1e-12)
    np.testing.assert_allclose(p["Neck"], (-0.038, 0, 0.1699), atol=1e-9)
    np.testing.assert_allclose(p["LShoulder"], (-0.057, 0.14974, 0.08682), atol=1e-9)
    np.testing.assert_allclose(p["RShoulder"], (-0.057, -0.14974, 0.08682), atol=1e-9)
    # The shoulder's own offsets are tiny at ShoulderRoll's lower limit (0.0087): allow for it.
    np.testing.assert_allclose(p["LElbow"] - p["LShoulder"], (0.1812, 0.015, 0.00013), atol=2.5e-3)
    assert np.linalg.norm(p["LWrist"] - p["LElbow"]) == pytest.approx(0.150, abs=1e-9)
    assert np.linalg.norm(p["LHand"] - p["LWrist"]) == pytest.approx(0.025, abs=1e-9)
    # The elbow frame is pitched by -0.157079: at the zero pose the forearm points slightly up.
    forearm = p["LWrist"] - p["LElbow"]
    assert np.arctan2(forearm[2], forearm[0]) == pytest.approx(0.157079, abs=0.01)


def test_heights_above_the_floor():
    p = forward_kinematics(ZERO, points=["Torso", "Neck", "Head", "Base"], frame="base")
    np.testing.assert_allclose(p["Base"], 0, atol=1e-12)
    assert p["Torso"][2] == pytest.approx(0.820, abs=1e-9)
    assert p["Neck"][2] == pytest.approx(0.990, abs=1e-3)
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = max(data.geom_xpos[i][2] + model.geom_rbound[i] for i in range(model.ngeom) if model.geom_bodyid[i] > 0)
    assert 1.15 < top < 1.30  # Pepper is 1.21 m tall


def test_render_settings_keep_offscreen_rendering_cheap(model):
    assert model.vis.quality.shadowsize == 0
    assert model.vis.quality.offsamples == 0
    assert not model.light_castshadow.any()
    assert not model.mat_reflectance.any()
    assert model.vis.global_.offwidth >= 640 and model.vis.global_.offheight >= 480


def test_named_parts_exist(model):
    for geoms in LED_GEOMS.values():
        for geom in geoms:
            model.geom(geom)
    for camera in CAMERAS:
        model.camera(camera)
    assert set(REST_POSE) == set(JOINT_NAMES)


def test_nothing_collides(model):
    assert not model.geom_contype.any() and not model.geom_conaffinity.any()
