"""Forward kinematics: every joint's axis and sign as in the reference table, and the API."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES, LOWER, REST_POSE, UPPER
from narrob_agent.robot.kinematics import forward_kinematics, forward_kinematics_batch
from narrob_agent.robot.model import FK_POINTS

ZERO = {name: 0.0 for name in JOINT_NAMES}  # arms straight forward (clamped where 0 is outside)


def moved(joint, angle, point, *, start=ZERO, frame="torso"):
    """How far ``point`` moves when ``joint`` goes from its value in ``start`` to ``angle``."""
    before = forward_kinematics(start, points=[point], frame=frame)[point]
    after = forward_kinematics({**start, joint: angle}, points=[point], frame=frame)[point]
    return after - before


def test_zero_pose_arms_point_straight_forward():
    p = forward_kinematics(ZERO)
    for side, sign in (("L", 1), ("R", -1)):
        arm = p[f"{side}Hand"] - p[f"{side}Shoulder"]
        assert arm[0] > 0.3 and abs(arm[1]) < 0.03 and abs(arm[2]) < 0.04
        assert np.sign(p[f"{side}Shoulder"][1]) == sign


def test_rest_pose_arms_hang_beside_the_body():
    p = forward_kinematics({})
    for side in "LR":
        assert p[f"{side}Hand"][2] < p[f"{side}Shoulder"][2] - 0.2  # well below the shoulder
    assert p["LHand"][1] > 0 > p["RHand"][1]


# -- the sign column of the table, joint by joint ---------------------------------------

def test_head_yaw_plus_looks_left():
    d = moved("HeadYaw", 0.5, "Face")
    assert d[1] > 0.04 and abs(d[2]) < 1e-9


def test_head_pitch_plus_looks_down():
    d = moved("HeadPitch", 0.4, "Face")
    assert d[2] < -0.03 and abs(d[1]) < 1e-9


@pytest.mark.parametrize("side", "LR")
def test_shoulder_pitch_plus_moves_the_arm_down(side):
    d = moved(f"{side}ShoulderPitch", 0.5, f"{side}Hand")
    assert d[2] < -0.15
    assert moved(f"{side}ShoulderPitch", -0.5, f"{side}Hand")[2] > 0.15  # and - raises it


def test_left_shoulder_roll_plus_moves_the_left_arm_outward():
    assert moved("LShoulderRoll", 0.5, "LHand")[1] > 0.15


def test_right_shoulder_roll_minus_moves_the_right_arm_outward():
    assert moved("RShoulderRoll", -0.5, "RHand")[1] < -0.15


def test_left_elbow_roll_minus_bends_the_elbow_inward():
    d = moved("LElbowRoll", -1.0, "LHand")
    assert d[1] < -0.1  # the forearm swings towards the body


def test_right_elbow_roll_plus_bends_the_elbow_inward():
    assert moved("RElbowRoll", 1.0, "RHand")[1] > 0.1


def _turns_about(origin, direction, point, joint, angle, start):
    """The signed angle by which ``point`` turns about the line through ``origin`` along
    ``direction`` when ``joint`` goes to ``angle``, and the change of its distance to it."""
    axis = direction / np.linalg.norm(direction)
    before = forward_kinematics(start, points=[point])[point]
    after = forward_kinematics({**start, joint: angle}, points=[point])[point]

    def radial(p):
        v = p - origin
        return v - axis @ v * axis

    a, b = radial(before), radial(after)
    return np.arctan2(np.cross(a, b) @ axis, a @ b), np.linalg.norm(a) - np.linalg.norm(b)


@pytest.mark.parametrize("side,bend", (("L", -1.0), ("R", 1.0)))
def test_elbow_yaw_twists_the_forearm_about_the_upper_arm(side, bend):
    # X' of the elbow frame: along the upper arm, pitched by -0.157079 (as the straight forearm).
    straight = forward_kinematics({**ZERO, f"{side}ElbowRoll": 0.0}, points=[f"{side}Elbow", f"{side}Wrist"])
    elbow = straight[f"{side}Elbow"]
    along = straight[f"{side}Wrist"] - elbow
    upper = elbow - forward_kinematics(ZERO)[f"{side}Shoulder"]
    assert np.degrees(np.arccos(along @ upper / np.linalg.norm(along) / np.linalg.norm(upper))) < 12
    start = {**ZERO, f"{side}ElbowRoll": bend}
    turned, radius_change = _turns_about(elbow, along, f"{side}Hand", f"{side}ElbowYaw", 0.8, start)
    assert turned == pytest.approx(0.8, abs=0.01)  # right-handed about X'
    assert abs(radius_change) < 1e-3
    # The URDF's axis made concrete: + turns a bent left forearm down, a bent right one up.
    dz = moved(f"{side}ElbowYaw", 0.8, f"{side}Hand", start=start)[2]
    assert dz < -0.05 if side == "L" else dz > 0.05
    # A straight arm hardly moves its hand.
    assert np.abs(moved(f"{side}ElbowYaw", 0.8, f"{side}Hand")).max() < 0.003


@pytest.mark.parametrize("side", "LR")
def test_wrist_yaw_turns_the_hand_about_the_forearm(side):
    p = forward_kinematics(ZERO, points=[f"{side}Wrist", f"{side}Hand"])
    turned, radius_change = _turns_about(p[f"{side}Wrist"], p[f"{side}Hand"] - p[f"{side}Wrist"],
                                         f"{side}Thumb", f"{side}WristYaw", 1.0, ZERO)
    assert turned == pytest.approx(1.0, abs=1e-6)
    assert abs(radius_change) < 1e-9
    assert np.abs(moved(f"{side}WristYaw", 1.0, f"{side}Hand")).max() < 1e-9  # on the axis


def test_hip_pitch_minus_bows_forward():
    d = moved("HipPitch", -0.5, "Head", frame="base")
    assert d[0] > 0.2 and d[2] < 0
    assert np.abs(moved("HipPitch", -0.5, "LHand")).max() < 1e-9  # the torso frame moves with it


def test_hip_roll_plus_leans_left():
    d = moved("HipRoll", 0.3, "Head", frame="base")
    assert d[1] > 0.1 and abs(d[0]) < 1e-9


def test_knee_pitch_minus_leans_forward():
    d = moved("KneePitch", -0.3, "Head", frame="base")
    assert d[0] > 0.15


# -- the API -----------------------------------------------------------------------------

def test_default_points_and_missing_joints_take_the_rest_pose():
    p = forward_kinematics({})
    assert list(p) == list(FK_POINTS)
    assert all(v.shape == (3,) for v in p.values())
    q = forward_kinematics(dict(REST_POSE))
    for name in FK_POINTS:
        np.testing.assert_array_equal(p[name], q[name])


def test_out_of_range_angles_are_clamped_as_the_robot_would():
    low, high = JOINT_LIMITS["LShoulderRoll"]
    np.testing.assert_array_equal(forward_kinematics({"LShoulderRoll": 5.0})["LHand"],
                                  forward_kinematics({"LShoulderRoll": high})["LHand"])
    np.testing.assert_array_equal(forward_kinematics({"LShoulderRoll": -1.0})["LHand"],
                                  forward_kinematics({"LShoulderRoll": low})["LHand"])


@pytest.mark.parametrize("angles,message", [
    ({"HeadYaw": float("nan")}, "not a finite angle"),
    ({"LElbowRoll": float("inf")}, "not a finite angle"),
    ({"Elbow": 0.1}, "unknown joint"),
])
def test_bad_angles_are_refused(angles, message):
    with pytest.raises(NarrobError, match=message):
        forward_kinematics(angles)


def test_bad_points_and_frames_are_refused():
    with pytest.raises(NarrobError, match="unknown point 'Nose'"):
        forward_kinematics({}, points=["Nose"])
    with pytest.raises(NarrobError, match="unknown frame"):
        forward_kinematics({}, frame="world")


def test_results_are_independent_arrays():
    p = forward_kinematics({})
    p["LHand"][:] = 99
    assert forward_kinematics({})["LHand"][0] != 99


def test_batch_matches_single_calls():
    rng = np.random.default_rng(7)
    poses = rng.uniform(LOWER, UPPER, size=(20, len(JOINT_NAMES)))
    batch = forward_kinematics_batch(poses)
    mappings = forward_kinematics_batch([dict(zip(JOINT_NAMES, row)) for row in poses], frame="base")
    for i, row in enumerate(poses):
        single = forward_kinematics(dict(zip(JOINT_NAMES, row)))
        based = forward_kinematics(dict(zip(JOINT_NAMES, row)), frame="base")
        for name in FK_POINTS:
            np.testing.assert_allclose(batch[name][i], single[name], atol=1e-12)
            np.testing.assert_allclose(mappings[name][i], based[name], atol=1e-12)


def test_batch_refuses_bad_input():
    with pytest.raises(NarrobError, match="shape"):
        forward_kinematics_batch(np.zeros((3, 4)))
    bad = np.zeros((2, len(JOINT_NAMES)))
    bad[1, 3] = np.nan
    with pytest.raises(NarrobError, match="pose 1"):
        forward_kinematics_batch(bad)


def test_threads_can_share_it():
    from concurrent.futures import ThreadPoolExecutor

    poses = [{"HeadYaw": a, "LShoulderPitch": -a} for a in np.linspace(-1, 1, 40)]
    expected = [forward_kinematics(p)["LHand"] for p in poses]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda p: forward_kinematics(p)["LHand"], poses))
    np.testing.assert_array_equal(np.array(got), np.array(expected))
