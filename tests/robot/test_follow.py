"""The PID follower: the controller alone, and Pepper (MuJoCo) following a person who walks away."""

from __future__ import annotations

import math

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures import open_source
from narrob_agent.gestures.commands import CommandRecognizer
from narrob_agent.robot.follow import (
    BASE_MAX_ANGULAR_RADPS, BASE_MAX_LINEAR_MPS, FollowController, camera_from_world, follow_session,
    torso_fix, world_from_camera,
)


def test_proportional_speed_is_kp_times_distance_error_and_backs_away_when_close():
    c = FollowController()
    assert c.update([0.0, 0.0, 0.9], 0.05).vx_mps == pytest.approx(2.0 * 0.1)
    assert c.update([0.0, 0.0, 0.7], 0.05).vx_mps == pytest.approx(-2.0 * 0.1)
    assert c.update([0.0, 0.0, 0.8], 0.05).vx_mps == pytest.approx(0.0)
    assert c.update([0.0, 0.0, 5.0], 0.05).vx_mps == pytest.approx(BASE_MAX_LINEAR_MPS)      # clamped


def test_turns_towards_the_person_left_positive_within_limits():
    c = FollowController()
    left = c.update([0.3, 0.2, 1.5], 0.05)       # camera x: the sensor's left
    assert left.wz_radps == pytest.approx(2.0 * math.atan2(0.3, 1.5))
    assert c.update([-0.3, 0.0, 1.5], 0.05).wz_radps < 0
    behind = c.update([0.5, 0.0, -1.0], 0.05)
    assert behind.vx_mps == 0.0 and behind.wz_radps == BASE_MAX_ANGULAR_RADPS
    assert torso_fix([0.3, 5.0, 0.4]) == pytest.approx((0.5, math.atan2(0.3, 0.4)))   # height ignored


def test_nobody_seen_means_stand_still_and_the_state_resets():
    c = FollowController(ki=1.0)
    for _ in range(10):
        c.update([0.0, 0.0, 2.0], 0.1)
    assert c.integral_ > 0
    assert c.update(None, 0.1).vx_mps == 0.0
    assert c.update([np.nan, 0, 1], 0.1).vx_mps == 0.0
    for _ in range(10):
        c.update(None, 0.1)
    assert c.integral_ == 0.0 and c.distance_m_ is None


def test_integral_cannot_wind_up_past_the_limit():
    c = FollowController(kp=0.0, ki=1.0)
    for _ in range(1000):
        cmd = c.update([0.0, 0.0, 3.0], 0.1)
    assert cmd.vx_mps == pytest.approx(BASE_MAX_LINEAR_MPS)
    assert c.integral_ <= BASE_MAX_LINEAR_MPS / 1.0 + 1e-12
    back = c.update([0.0, 0.0, 0.7], 0.1)
    assert back.vx_mps < BASE_MAX_LINEAR_MPS          # recovers at once, no stored wind-up


def test_bad_gains_and_times_are_errors():
    with pytest.raises(NarrobError, match="kp"):
        FollowController(kp=-1)
    with pytest.raises(NarrobError, match="dt_s"):
        FollowController().update([0, 0, 1], 0.0)


def test_limits_agree_with_simpepper():
    from narrob_agent.robot import sim

    assert BASE_MAX_LINEAR_MPS == sim.BASE_MAX_LINEAR and BASE_MAX_ANGULAR_RADPS == sim.BASE_MAX_ANGULAR


def test_world_and_camera_frames_are_inverse():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(15, 3))
    pose = (1.2, -0.4, 0.7)
    assert camera_from_world(world_from_camera(pts, pose), pose) == pytest.approx(pts)
    # A person 2 m ahead of a robot at the origin facing +x: camera z = 2.
    assert camera_from_world(np.array([2.0, 0.0, 1.0]), (0, 0, 0)) == pytest.approx([0.0, 1.0, 2.0])
    # Turned left by 90 degrees, a point at world +y is straight ahead.
    assert camera_from_world(np.array([0.0, 3.0, 0.0]), (0, 0, math.pi / 2)) == pytest.approx([0.0, 0.0, 3.0])


def test_pepper_follows_a_person_who_walks_away_and_stops_on_stop():
    from narrob_agent.robot.sim import SimPepper

    with SimPepper() as robot:
        trace = follow_session(robot, open_source("demo:follow-stop?duration_s=16"), CommandRecognizer(),
                               settle_s=2.0)
    kinds = [e.kind for e in trace.events]
    assert kinds[0] == "follow" and "stop" in kinds
    t = np.array(trace.t_s)
    stop_t = next(e.t_s for e in trace.events if e.kind == "stop")
    dist, bearing = trace.distance_m(), trace.bearing_rad()
    pose = np.array(trace.base_pose)
    walked = np.hypot(*(np.array(trace.person_xy_m[-1]) - trace.person_xy_m[0]))
    assert walked > 1.0                                            # the person did walk away
    before = t < stop_t
    assert dist[before][-1] == pytest.approx(0.80, abs=0.08)       # caught up: 0.80 m from the torso
    assert abs(bearing[before][-1]) < math.radians(8)              # and facing them
    assert np.hypot(*(pose[-1, :2] - pose[0, :2])) > 2.0           # the robot did drive
    after = t > stop_t + 1.0                                       # brakes within a second, then still
    assert np.abs(np.diff(pose[after], axis=0)).max() < 1e-3
    assert not trace.following[-1]
    speeds = [math.hypot(c.vx_mps, c.vy_mps) for c in trace.command]
    assert max(speeds) <= BASE_MAX_LINEAR_MPS + 1e-12
    assert all(abs(c.wz_radps) <= BASE_MAX_ANGULAR_RADPS and math.isfinite(c.vx_mps) for c in trace.command)


def test_without_a_follow_gesture_the_robot_stays():
    from narrob_agent.robot.sim import SimPepper

    with SimPepper() as robot:
        trace = follow_session(robot, open_source("demo:wave"), CommandRecognizer())
        assert trace.events == [] and not any(trace.following)
        assert np.hypot(*robot.base_pose()[:2]) < 1e-3


def _cli(*args, env=None):
    from click.testing import CliRunner

    from narrob_agent.cli import main

    return CliRunner().invoke(main, list(args), catch_exceptions=False, env=env)


def test_cli_follow_prints_follow_then_stop_and_ends_near_the_person():
    out = _cli("follow", "--source", "demo:follow-stop?duration_s=16", "--assume-open")
    assert out.exit_code == 0, out.output
    lines = out.output.splitlines()
    follow = [i for i, line in enumerate(lines) if "FOLLOW" in line and "-> following" in line]
    stop = [i for i, line in enumerate(lines) if "STOP" in line and "-> stopped" in line]
    assert follow and stop and follow[0] < stop[0]
    end = next(line for line in lines if line.startswith("end:"))
    assert "standing" in end
    assert 0.7 < float(end.split(" m from the person")[0].split(",")[-1]) < 0.9


def test_cli_follow_needs_a_decision_about_the_hand(tmp_path):
    out = _cli("follow", "--source", "demo:follow")
    assert out.exit_code == 2 and "--assume-open" in out.output and "--hand-image" in out.output
    out = _cli("follow", "--source", "demo:follow", "--hand-image", str(tmp_path / "h.png"),
               env={"NARROB_DATA_DIR": str(tmp_path / "data")})
    assert out.exit_code == 2 and "narrob hand train" in out.output


def test_cli_follow_with_a_hand_image_that_is_not_a_hand_keeps_following(tmp_path):
    """The paper's false Stop: the arm is held out but the classifier sees no open hand."""
    import imageio.v3 as iio

    from narrob_agent.gestures.hand import OpenHandClassifier
    from narrob_agent.gestures.handsynth import HandCamera, make_dataset

    cam = HandCamera(width=160, height=120, focal_px=119.0, cx_px=80.0, cy_px=60.0)
    X, y, _ = make_dataset(120, seed=2, camera=cam)
    model = tmp_path / "hand.npz"
    OpenHandClassifier(max_features=300).fit(X, y).save(model)
    blank = tmp_path / "blank.png"
    iio.imwrite(blank, np.zeros((120, 160), np.uint16))          # no reading at all: no hand
    out = _cli("follow", "--source", "demo:follow-stop?duration_s=16", "--hand-image", str(blank),
               "--hand-model", str(model))
    assert out.exit_code == 0, out.output
    assert "not an open hand" in out.output and "-> stopped" not in out.output
    end = next(line for line in out.output.splitlines() if line.startswith("end:"))
    assert end.endswith("following")


def test_cli_lists_follow_and_hand():
    out = _cli("--help")
    assert out.exit_code == 0 and "follow" in out.output and "hand" in out.output
    assert "--assume-open" in _cli("follow", "--help").output
    assert "train" in _cli("hand", "--help").output
