"""SimPepper: targets clamped or refused, speed within Pepper's limits, the base, LEDs, frames."""

from __future__ import annotations

import time

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.robot import Robot
from narrob_agent.robot.joints import GROUPS, JOINT_LIMITS, JOINT_NAMES, REST_POSE, VELOCITY_LIMITS
from narrob_agent.robot.sim import BASE_MAX_ANGULAR, BASE_MAX_LINEAR, SimPepper

LOW = {n: JOINT_LIMITS[n][0] for n in JOINT_NAMES}
HIGH = {n: JOINT_LIMITS[n][1] for n in JOINT_NAMES}


@pytest.fixture
def robot():
    with SimPepper() as sim:
        yield sim


@pytest.fixture(scope="module")
def camera_robot():
    """One robot (and so one renderer) for the tests that render."""
    with SimPepper() as sim:
        yield sim


def test_it_is_a_robot_and_starts_at_rest(robot):
    assert isinstance(robot, Robot)
    assert robot.joint_names == JOINT_NAMES
    assert robot.time == 0.0
    for name, angle in robot.angles().items():
        assert angle == pytest.approx(REST_POSE[name], abs=1e-9)
    assert robot.base_pose() == (0.0, 0.0, 0.0)


def test_standing_still_stays_still(robot):
    robot.step(1.0)
    assert robot.time == pytest.approx(1.0)
    for name, angle in robot.angles().items():
        assert angle == pytest.approx(REST_POSE[name], abs=1e-4)
    assert np.abs(robot.base_pose()).max() < 1e-6


# -- targets: groups, names, clamping, refusal ------------------------------------------

def test_group_and_single_joint_targets(robot):
    robot.set_targets("Head", [0.4, -0.2])
    robot.set_targets("LElbowRoll", [-1.0])
    robot.set_targets("RElbowRoll", 0.9)
    robot.set_targets(["LWristYaw", "RWristYaw"], [0.5, -0.5])
    robot.step(1.0)
    got = robot.angles()
    expected = {"HeadYaw": 0.4, "HeadPitch": -0.2, "LElbowRoll": -1.0, "RElbowRoll": 0.9,
                "LWristYaw": 0.5, "RWristYaw": -0.5}
    for name, angle in expected.items():
        assert got[name] == pytest.approx(angle, abs=2e-3), name
    assert set(robot.angles("LeftArm")) == set(GROUPS["LeftArm"])
    assert list(robot.angles(["HeadYaw"])) == ["HeadYaw"]


def test_out_of_range_targets_are_clamped(robot):
    robot.set_targets("LeftArm", [9.0, -9.0, 9.0, 9.0, -9.0])
    assert robot.targets("LeftArm") == {
        "LShoulderPitch": HIGH["LShoulderPitch"], "LShoulderRoll": LOW["LShoulderRoll"],
        "LElbowYaw": HIGH["LElbowYaw"], "LElbowRoll": HIGH["LElbowRoll"], "LWristYaw": LOW["LWristYaw"]}
    robot.step(1.5)
    for name, target in robot.targets("LeftArm").items():
        lower, upper = JOINT_LIMITS[name]
        assert lower - 1e-3 <= robot.angles(name)[name] <= upper + 1e-3
        assert robot.angles(name)[name] == pytest.approx(target, abs=2e-3)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_targets_are_refused_and_nothing_is_sent(robot, bad):
    robot.set_targets("RightArm", [0.1, -0.3, 0.5, 0.6, 0.2])
    before_targets = robot.targets()
    before_ctrl = robot._data.ctrl.copy()
    with pytest.raises(NarrobError, match="RElbowYaw: target .* is not a finite angle"):
        robot.set_targets("RightArm", [0.0, -0.5, bad, 0.2, 0.0])  # the good ones are not sent either
    assert robot.targets() == before_targets
    np.testing.assert_array_equal(robot._data.ctrl, before_ctrl)
    robot.step(0.05)
    assert np.isfinite(robot._data.ctrl).all() and np.isfinite(robot._data.qpos).all()


def test_wrong_names_and_counts_are_refused(robot):
    with pytest.raises(NarrobError, match="unknown joint or group 'Arm'"):
        robot.set_targets("Arm", [0.0])
    with pytest.raises(NarrobError, match="2 angles for 5 joints"):
        robot.set_targets("LeftArm", [0.0, 0.1])
    with pytest.raises(NarrobError, match="not a duration"):
        robot.step(float("nan"))
    with pytest.raises(NarrobError, match="timestep"):
        SimPepper(timestep=0.0)


def test_commands_are_never_outside_the_limits(robot):
    robot.set_pose(HIGH)
    ctrl_low = np.array([LOW[n] for n in JOINT_NAMES])
    ctrl_high = np.array([HIGH[n] for n in JOINT_NAMES])
    for _ in range(400):
        robot.step(robot.timestep)
        ctrl = robot._data.ctrl[robot._act]
        assert (ctrl >= ctrl_low).all() and (ctrl <= ctrl_high).all()


# -- speed ------------------------------------------------------------------------------

def _far_move(robot, start, goal, seconds, base=(0.0, 0.0, 0.0)):
    """Run a move step by step; return the worst speed / limit of the set points and joints."""
    robot.reset(start)
    robot.set_pose(goal)
    robot.set_base_velocity(*base)
    limit = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    dt = robot.timestep
    worst_setpoint = worst_measured = 0.0
    previous = robot._data.ctrl[robot._act].copy()
    for _ in range(round(seconds / dt)):
        robot.step(dt)
        ctrl = robot._data.ctrl[robot._act].copy()
        worst_setpoint = max(worst_setpoint, (np.abs(ctrl - previous) / (limit * dt)).max())
        previous = ctrl
        speed = np.abs([robot.velocities()[n] for n in JOINT_NAMES])
        worst_measured = max(worst_measured, (speed / limit).max())
    return worst_setpoint, worst_measured


@pytest.mark.parametrize("start,goal", [(LOW, HIGH), (HIGH, LOW), (dict(REST_POSE), HIGH)],
                         ids=["low-to-high", "high-to-low", "rest-to-high"])
def test_a_far_target_is_reached_within_the_velocity_limits(robot, start, goal):
    worst_setpoint, worst_measured = _far_move(robot, start, goal, 2.0, base=(0.3, 0.1, 0.8))
    assert worst_setpoint <= 1.0 + 1e-9
    assert worst_measured <= 1.0
    for name, angle in robot.angles().items():
        assert angle == pytest.approx(goal[name], abs=2e-3), name


def test_a_far_target_takes_at_least_distance_over_speed(robot):
    robot.set_targets("HeadYaw", HIGH["HeadYaw"])
    distance = HIGH["HeadYaw"] - REST_POSE["HeadYaw"]
    robot.step(0.95 * distance / VELOCITY_LIMITS["HeadYaw"])
    assert robot.angles("HeadYaw")["HeadYaw"] < HIGH["HeadYaw"] - 0.05
    robot.step(0.5)
    assert robot.angles("HeadYaw")["HeadYaw"] == pytest.approx(HIGH["HeadYaw"], abs=1e-3)


def test_changing_targets_while_moving_stays_within_the_limits(robot):
    rng = np.random.default_rng(3)
    lower = np.array([LOW[n] for n in JOINT_NAMES])
    upper = np.array([HIGH[n] for n in JOINT_NAMES])
    limit = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    worst = 0.0
    for _ in range(20):
        robot.set_targets(list(JOINT_NAMES), rng.uniform(lower, upper).tolist())
        for _ in range(40):
            robot.step(robot.timestep)
            speed = np.abs([robot.velocities()[n] for n in JOINT_NAMES])
            worst = max(worst, (speed / limit).max())
    assert worst <= 1.0


# -- time -------------------------------------------------------------------------------

def test_time_adds_up_in_fractions_of_a_step(robot):
    for _ in range(30):
        robot.step(1 / 30)
    assert robot.time == pytest.approx(1.0, abs=robot.timestep)


def test_realtime_keeps_pace_with_the_wall_clock(robot):
    start = time.perf_counter()
    robot.step(0.25, realtime=True)
    assert time.perf_counter() - start >= 0.24
    start = time.perf_counter()
    robot.step(0.25)
    assert time.perf_counter() - start < 0.2  # as fast as possible


def test_realtime_absorbs_the_callers_work_between_steps(robot):
    start = time.perf_counter()
    for _ in range(10):
        robot.step(0.03, realtime=True)
        time.sleep(0.02)  # as a frame being rendered would
    assert 0.29 <= time.perf_counter() - start < 0.42  # 0.3 s of robot time, not 0.5


def test_reset_puts_the_robot_in_a_pose(robot):
    robot.set_base_velocity(0.3, 0.0, 0.0)
    robot.step(0.5)
    robot.reset({"HeadYaw": 0.7, "LElbowRoll": 5.0})
    assert robot.time == 0.0 and robot.base_pose() == (0.0, 0.0, 0.0) and robot.base_velocity() == (0, 0, 0)
    assert robot.angles("HeadYaw")["HeadYaw"] == 0.7
    assert robot.angles("LElbowRoll")["LElbowRoll"] == HIGH["LElbowRoll"]
    assert robot.angles("RElbowRoll")["RElbowRoll"] == REST_POSE["RElbowRoll"]
    robot.step(0.5)
    assert robot.angles("HeadYaw")["HeadYaw"] == pytest.approx(0.7, abs=1e-4)  # and stays there
    with pytest.raises(NarrobError, match="unknown joint 'Head'"):
        robot.reset({"Head": 0.1})


def test_same_seed_same_motion():
    poses = []
    for _ in range(2):
        with SimPepper(seed=5) as sim:
            sim.set_targets("RightArm", [-1.0, -0.5, 1.0, 1.2, 0.5])
            sim.set_base_velocity(0.2, 0.0, 0.3)
            sim.step(0.7)
            poses.append((sim.angles(), sim.base_pose()))
    assert poses[0] == poses[1]


# -- the base ---------------------------------------------------------------------------

def test_base_drives_forward_turns_and_stops_without_drifting(robot):
    robot.set_base_velocity(0.2, 0.0, 0.0)
    robot.step(1.0)
    x, y, yaw = robot.base_pose()
    assert 0.15 < x < 0.2 and abs(y) < 1e-6 and abs(yaw) < 1e-6  # speeding up, then 0.2 m/s
    robot.step(1.0)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)
    # braking gives back what speeding up took: 2 s at 0.2 m/s
    assert robot.base_pose()[0] == pytest.approx(0.4, abs=1e-3)
    robot.set_base_velocity(0.0, 0.0, 0.5)
    robot.step(2.0)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)
    settled = robot.base_pose()
    assert settled[2] == pytest.approx(1.0, abs=1e-3)
    robot.set_pose({"LShoulderPitch": -1.5, "RShoulderPitch": -1.5})  # swinging arms must not push it
    robot.step(1.5)
    np.testing.assert_allclose(robot.base_pose(), settled, atol=1e-4)


def test_base_velocity_is_in_the_robot_frame(robot):
    robot.reset()
    robot.set_base_velocity(0.0, 0.0, 1.0)
    robot.step(np.pi / 2)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)
    x0, y0, yaw = robot.base_pose()
    assert yaw == pytest.approx(np.pi / 2, abs=0.02)
    robot.set_base_velocity(0.2, 0.0, 0.0)  # forward is now world +Y
    robot.step(1.0)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)
    x, y, _ = robot.base_pose()
    assert y - y0 == pytest.approx(0.2, abs=0.01) and abs(x - x0) < 0.01


def test_base_velocity_is_clamped_and_nan_refused(robot):
    robot.set_base_velocity(3.0, 4.0, -10.0)
    vx, vy, wz = robot.base_velocity()
    assert np.hypot(vx, vy) == pytest.approx(BASE_MAX_LINEAR) and vy / vx == pytest.approx(4 / 3)
    assert wz == -BASE_MAX_ANGULAR
    with pytest.raises(NarrobError, match="vy=nan"):
        robot.set_base_velocity(0.1, float("nan"), 0.0)
    assert robot.base_velocity() == (vx, vy, wz)


# -- LEDs and frames --------------------------------------------------------------------

def _pixel(robot, point, width, height, camera="front"):
    """Where a world point lands in a frame of ``camera`` (column, row)."""
    m, d = robot._model, robot._data
    cam = m.camera(camera).id
    rel = d.cam_xmat[cam].reshape(3, 3).T @ (point - d.cam_xpos[cam])
    focal = (height / 2) / np.tan(np.radians(m.cam_fovy[cam]) / 2)
    return int(round(width / 2 + focal * rel[0] / -rel[2])), int(round(height / 2 - focal * rel[1] / -rel[2]))


def test_an_eye_colour_change_shows_in_the_eye_region(camera_robot):
    robot = camera_robot
    robot.reset()
    robot.set_led("eyes", (1.0, 0.0, 0.0))
    red = robot.render(camera="front").astype(int)
    robot.set_led("eyes", (0.0, 1.0, 0.0))
    green = robot.render(camera="front").astype(int)
    assert robot.led("eyes") == (0.0, 1.0, 0.0)
    for eye in ("LEyeLED", "REyeLED"):
        col, row = _pixel(robot, robot._data.geom(eye).xpos, 640, 480)
        box = (slice(row - 16, row + 17), slice(col - 16, col + 17))
        r, g = red[box], green[box]
        is_red = (r[..., 0] > 150) & (r[..., 1] < 90) & (r[..., 2] < 90)
        is_green = (g[..., 1] > 150) & (g[..., 0] < 90) & (g[..., 2] < 120)
        assert is_red.sum() > 100 and is_green.sum() > 100, eye
        assert is_red.sum() == pytest.approx(is_green.sum(), rel=0.2)
    changed = np.abs(red - green).sum(axis=2) > 30
    rows, cols = np.nonzero(changed)
    eye_rows = [_pixel(robot, robot._data.geom(e).xpos, 640, 480)[1] for e in ("LEyeLED", "REyeLED")]
    assert rows.min() > min(eye_rows) - 25 and rows.max() < max(eye_rows) + 25  # the eyes and nothing else


def test_led_groups_and_bad_colours(camera_robot):
    robot = camera_robot
    for group in ("eyes", "ears", "shoulders"):
        robot.set_led(group, (0.1, 0.2, 0.3))
        assert robot.led(group) == pytest.approx((0.1, 0.2, 0.3))
    with pytest.raises(NarrobError, match="unknown LED group 'chest'"):
        robot.set_led("chest", (1, 1, 1))
    with pytest.raises(NarrobError, match="use 0..1, not 0..255"):
        robot.set_led("eyes", (255, 0, 0))
    with pytest.raises(NarrobError, match="three numbers"):
        robot.set_led("eyes", (1.0, float("nan"), 0.0))
    with pytest.raises(NarrobError, match="three numbers"):
        robot.set_led("eyes", (1.0, 0.0))
    assert robot.led("eyes") == pytest.approx((0.1, 0.2, 0.3))


def test_frames_from_each_camera_and_one_renderer_per_size(camera_robot):
    robot = camera_robot
    for camera in (None, "front", "side", "wide"):
        frame = robot.render(camera=camera)
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        assert frame.std() > 10  # a picture, not a blank
    small = robot.render(160, 120)
    assert small.shape == (120, 160, 3)
    assert len(robot._renderers) == 2
    renderer = robot._renderers[(640, 480)]
    robot.render()
    assert robot._renderers[(640, 480)] is renderer
    with pytest.raises(NarrobError, match="unknown camera 'top'"):
        robot.render(camera="top")
    with pytest.raises(NarrobError, match="frame size 0x480"):
        robot.render(0)


def test_the_front_camera_sees_the_robot_face_on(camera_robot):
    robot = camera_robot
    robot.reset()
    m, d = robot._model, robot._data
    col, row = _pixel(robot, d.geom("tablet").xpos, 640, 480)
    assert abs(col - 320) < 10  # centred
    left_eye = _pixel(robot, d.geom("LEyeLED").xpos, 640, 480)[0]
    right_eye = _pixel(robot, d.geom("REyeLED").xpos, 640, 480)[0]
    assert left_eye > right_eye  # the robot's left eye is on the viewer's right: it faces us
    head = _pixel(robot, d.site("Head").xpos, 640, 480)[1]
    floor = _pixel(robot, d.site("Base").xpos, 640, 480)[1]
    assert 0 < head < floor < 480  # head to wheels in the frame


def test_close_is_idempotent():
    robot = SimPepper(width=64, height=48)
    robot.render()
    robot.close()
    robot.close()
    assert robot.render().shape == (48, 64, 3)  # a closed robot makes a new renderer if asked
    robot.close()


def test_a_step_longer_than_an_hour_is_refused(robot):
    with pytest.raises(NarrobError, match="more than 3600 s of robot time"):
        robot.step(5e6)
    robot.step(0.0)
    assert robot.time == 0.0
