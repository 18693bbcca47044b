"""The mapping from skeleton points to Pepper's angles, checked by forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.gestures import SkeletonMapper, mirror_angles
from narrob_agent.gestures.arm import BodySize, arm_directions, head_quaternions, skeleton_points
from narrob_agent.gestures.evaluate import place, round_trip, sample_poses
from narrob_agent.gestures.records import RECORD_JOINTS
from narrob_agent.gestures.skeleton import J


def test_exact_round_trip_meets_the_bar_over_10000_poses():
    r = round_trip(10_000, "clean", "exact")
    assert r["arm_median"] < 1.0 and r["arm_p95"] < 3.0
    for name, stats in r["joints"].items():
        assert stats["p95"] < 3.0, name
        assert stats["count"] > 7000, name          # the exclusion rule leaves most values in


def test_exact_variant_stays_good_for_a_turned_noisy_person():
    r = round_trip(3000, "kinect", "exact", seed=2)
    p = round_trip(3000, "kinect", "paper", seed=2)
    assert r["hand_cm_median"] < 4.0
    assert r["hand_cm_median"] < p["hand_cm_median"] / 3


def test_paper_variant_disagrees_where_the_equations_do():
    r = round_trip(2000, "clean", "paper")
    j = r["joints"]
    # Equation 1 is the exact roll for a person facing the sensor...
    assert j["LShoulderRoll"]["median"] < 0.01 and j["RShoulderRoll"]["median"] < 0.01
    # ... equation 3 adds pi/2 (outside LElbowRoll's range), equation 5 cannot see yaw.
    assert j["LElbowRoll"]["median"] > 20 and j["RElbowRoll"]["median"] > 20
    assert j["HeadYaw"]["median"] > 45


def test_equation_3_gives_pi_over_2_for_a_straight_arm():
    angles = np.zeros((1, 12))
    angles[0, [1, 6]] = [0.3, -0.3]
    angles[0, [3, 8]] = [-0.00873, 0.00873]
    pos = skeleton_points(angles)
    paper = SkeletonMapper("paper").map_frames(pos).angles_rad[0]
    exact = SkeletonMapper().map_frames(pos).angles_rad[0]
    assert paper[3] == pytest.approx(np.pi / 2, abs=0.02)
    assert exact[3] == pytest.approx(-0.00873, abs=1e-6)


def test_raised_right_arm_gives_negative_right_shoulder_pitch():
    angles = np.zeros((1, 12))
    angles[0] = [1.5, 0.1, -1.2, -0.5, 0, -1.2, -0.3, 1.0, 0.6, 0, 0, 0]
    pos = skeleton_points(angles)
    assert pos[0, J.RIGHT_HAND, 1] > pos[0, J.HEAD, 1] - 0.3       # the right hand is up
    got = SkeletonMapper().map_frames(pos).angles_rad[0]
    assert got[5] == pytest.approx(-1.2, abs=1e-6)
    assert got[:10] == pytest.approx(angles[0, :10], abs=1e-6)


def test_turned_body_maps_like_a_facing_one():
    angles = sample_poses(200, seed=4)
    facing = SkeletonMapper().map_frames(skeleton_points(angles)).angles_rad
    turned = SkeletonMapper().map_frames(skeleton_points(angles, body_yaw_rad=0.5, body_lean_rad=0.2)).angles_rad
    ok = np.abs(angles[:, [3, 8]]).min(1) > 0.15
    assert np.abs(facing[ok][:, [0, 1, 3, 5, 6, 8]] - turned[ok][:, [0, 1, 3, 5, 6, 8]]).max() < 1e-6


def test_head_yaw_comes_from_the_orientation_when_trusted():
    angles = np.zeros((3, 12))
    pos = skeleton_points(angles, body_yaw_rad=0.3)
    quat = np.tile([1.0, 0, 0, 0], (3, 15, 1))
    quat[:, J.HEAD] = head_quaternions([0.5, -0.4, 0.0], 0.3)
    oconf = np.zeros((3, 15))
    oconf[:2, J.HEAD] = 1.0
    yaw = SkeletonMapper().map_frames(pos, quat, None, oconf).angles_rad[:, 10]
    assert yaw == pytest.approx([0.5, -0.4, 0.0], abs=1e-9)        # the third: not trusted -> 0


def test_mirror_of_the_person_is_mirror_of_the_angles():
    angles = sample_poses(500, seed=7)
    angles[:, 10] = 0.0
    pos = skeleton_points(angles)
    # The mirror image of the person in the sensor: x -> -x, and left and right swap roles.
    swap = [J.HEAD, J.NECK, J.RIGHT_SHOULDER, J.LEFT_SHOULDER, J.RIGHT_ELBOW, J.LEFT_ELBOW, J.RIGHT_HAND,
            J.LEFT_HAND, J.TORSO, J.RIGHT_HIP, J.LEFT_HIP, J.RIGHT_KNEE, J.LEFT_KNEE, J.RIGHT_FOOT, J.LEFT_FOOT]
    mirrored_person = (pos * [-1, 1, 1])[:, swap]
    m = SkeletonMapper()
    direct = mirror_angles(m.map_frames(pos).angles_rad)
    seen = m.map_frames(mirrored_person).angles_rad
    ok = (np.abs(angles[:, [3, 8]]).min(1) > 0.15) & (np.abs(angles[:, [1, 6]]).max(1) < 1.4)
    assert np.abs(direct[ok] - seen[ok]).max() < 1e-6


def test_mirror_angles_rules():
    a = np.arange(1, 13, dtype=float)
    m = mirror_angles(a)
    assert m[0] == a[5] and m[5] == a[0]                            # shoulder pitch swapped, sign kept
    assert m[1] == -a[6] and m[8] == -a[3]                          # the rest negated
    assert m[10] == -a[10] and m[11] == a[11]
    assert mirror_angles(m) == pytest.approx(a)
    d = mirror_angles({"LShoulderPitch": 0.5, "LShoulderRoll": 0.3, "HeadYaw": 0.2})
    assert d == {"RShoulderPitch": 0.5, "RShoulderRoll": -0.3, "HeadYaw": -0.2}


def test_untracked_parts_are_nan_not_guessed():
    pos = skeleton_points(np.zeros((2, 12)))
    conf = np.ones((2, 15))
    conf[1, J.LEFT_ELBOW] = 0.0
    out = SkeletonMapper().map_frames(pos, None, conf)
    assert out.valid[1].tolist() == [False, True, True]
    assert np.isnan(out.angles_rad[1, 0:5]).all() and np.isfinite(out.angles_rad[1, 5:]).all()
    assert out.tracked.tolist() == [True, False]


def test_streaming_holds_elbow_yaw_on_a_straight_arm():
    bent = np.zeros((1, 12))
    bent[0, [1, 2, 3]] = [0.3, -0.8, -0.6]
    straight = bent.copy()
    straight[0, 3] = -0.01
    m = SkeletonMapper()
    m.map_frame(_frame(skeleton_points(bent)[0]))
    got = m.map_frame(_frame(skeleton_points(straight)[0])).angles_rad[0]
    assert got[2] == pytest.approx(-0.8, abs=1e-6)


def _frame(pos):
    from narrob_agent.gestures.skeleton import SkeletonFrame

    return SkeletonFrame.from_positions(0.0, pos)


def test_numpy_arm_agrees_with_the_robot_forward_kinematics():
    kin = pytest.importorskip("narrob_agent.robot.kinematics", reason="robot.kinematics is not there yet")
    rng = np.random.default_rng(1)
    worst = 0.0
    for angles in sample_poses(50, seed=3):
        pose = dict(zip(RECORD_JOINTS, angles))
        pts = kin.forward_kinematics(pose)
        for side, base in (("L", 0), ("R", 5)):
            u, _ = arm_directions(*angles[base:base + 4])
            seg = np.asarray(pts[f"{side}Elbow"]) - np.asarray(pts[f"{side}Shoulder"])
            cos = float(np.dot(u, seg / np.linalg.norm(seg)))
            worst = max(worst, np.degrees(np.arccos(min(1.0, cos))))
    del rng
    assert worst < 6.0        # the elbow's 15 mm offset is left out (about 4.7 degrees at most)


def test_streaming_path_equals_the_batch_path_on_noisy_turned_poses():
    from narrob_agent.gestures.skeleton import SkeletonFrame

    angles = sample_poses(1500, seed=9)
    pos, quat, oconf = place(angles, "kinect", seed=9)
    conf = np.ones((len(pos), 15))
    conf[::7, J.RIGHT_ELBOW] = 0.0                  # some untracked right arms
    for variant in ("exact", "paper"):
        batch = SkeletonMapper(variant).map_frames(pos, quat, conf, oconf)
        m = SkeletonMapper(variant)
        stream = [m.map_frame(SkeletonFrame(0.0, pos[i], quat[i], conf[i], oconf[i])) for i in range(len(pos))]
        angles_s = np.concatenate([s.angles_rad for s in stream])
        valid_s = np.concatenate([s.valid for s in stream])
        assert (valid_s == batch.valid).all()
        assert np.allclose(angles_s, batch.angles_rad, atol=1e-9, equal_nan=True)


def test_pepper_offsets_make_the_robot_point_where_the_person_does():
    pytest.importorskip("narrob_agent.robot.kinematics", reason="robot.kinematics is not there yet")
    from narrob_agent.gestures.evaluate import robot_round_trip

    plain = robot_round_trip(400, seed=5)
    fitted = robot_round_trip(400, seed=5, pepper_offsets=True)
    for joint in ("LShoulderRoll", "RShoulderRoll", "LElbowRoll", "RElbowRoll"):
        assert plain[joint]["median"] > 4.0            # the straight-link arm misses the offsets
        assert fitted[joint]["median"] < 0.5


def test_pepper_offsets_streaming_equals_batch():
    from narrob_agent.gestures.skeleton import SkeletonFrame

    angles = sample_poses(300, seed=6)
    pos, quat, oconf = place(angles, "kinect", seed=6)
    batch = SkeletonMapper(pepper_offsets=True).map_frames(pos, quat, None, oconf).angles_rad
    m = SkeletonMapper(pepper_offsets=True)
    stream = np.concatenate([m.map_frame(SkeletonFrame.from_positions(0.0, pos[i], None, quat[i], oconf[i])).angles_rad
                             for i in range(len(pos))])
    assert np.allclose(stream, batch, atol=1e-9, equal_nan=True)
