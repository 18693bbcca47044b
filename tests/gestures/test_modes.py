"""The three modes on the robot, and DTW between gestures."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures import (
    TPOSE, Recording, closest_gesture, dtw_distance, load_recording, mimic, open_source, playback, pose,
)
from narrob_agent.gestures.skeleton import SkeletonFrame
from narrob_agent.robot.base import Robot
from narrob_agent.robot.joints import JOINT_LIMITS, REST_POSE, resolve


class CommandLog(Robot):
    """A robot that only notes the commands it gets (for code that merely issues commands)."""

    def __init__(self):
        self.sent: list[tuple[tuple[str, ...], list[float]]] = []
        self._now = 0.0

    @property
    def joint_names(self):
        return tuple(JOINT_LIMITS)

    def set_targets(self, names, angles):
        names = resolve(names)
        values = [float(a) for a in (angles if isinstance(angles, (list, tuple)) else [angles])]
        assert all(np.isfinite(values)), "NaN reached the robot"
        self.sent.append((names, values))

    def angles(self, names=None):
        return {n: REST_POSE[n] for n in (resolve(names) if names else JOINT_LIMITS)}

    def step(self, seconds, realtime=False):
        self._now += seconds

    def set_led(self, group, rgb):
        pass

    def set_base_velocity(self, vx, vy, wz):
        pass

    def render(self, width=640, height=480, camera=None):
        return np.zeros((height, width, 3), np.uint8)

    @property
    def time(self):
        return self._now


@pytest.fixture
def sim():
    from narrob_agent.robot.sim import SimPepper

    with SimPepper() as robot:
        yield robot


def _peak(robot_hook_values, joint):
    return min(v[joint] for v in robot_hook_values)


def test_mimic_moves_the_simulated_arm(sim):
    seen = []
    result = mimic("demo:arms-up", sim, on_frame=lambda robot, t: seen.append(robot.angles()))
    assert result.frames_sent == result.frames_read == 120
    assert _peak(seen, "LShoulderPitch") < -1.2 and _peak(seen, "RShoulderPitch") < -1.2
    assert seen[0]["LShoulderPitch"] > 1.0                       # started from the rest pose
    assert len(result.latencies_s) == 120


def test_mimic_mirror_moves_the_other_arm(sim):
    plain, mirrored = [], []
    mimic("demo:wave", sim, on_frame=lambda robot, t: plain.append(robot.angles()))
    sim.reset()
    mimic("demo:wave", sim, mirror=True, on_frame=lambda robot, t: mirrored.append(robot.angles()))
    assert _peak(plain, "RShoulderPitch") < -0.8 and _peak(plain, "LShoulderPitch") > 1.0
    assert _peak(mirrored, "LShoulderPitch") < -0.8 and _peak(mirrored, "RShoulderPitch") > 1.0


def test_mimic_records_what_was_sent(tmp_path):
    robot = CommandLog()
    result = mimic("demo:point", robot, record=tmp_path / "point.json", mirror=True)
    rec = load_recording(tmp_path / "point.json")
    assert rec.mirror and rec.source == "demo:point" and rec.frame_count == 120
    assert rec.angles() == pytest.approx(result.commands_rad)
    assert rec.config["mapping"]["variant"] == "exact"
    assert [names for names, _ in robot.sent[:3]] == [resolve("LeftArm"), resolve("RightArm"), resolve("Head")]


def test_mimic_holds_through_untracked_frames_without_nan():
    frames = list(open_source("demo:wave"))
    frames[30:40] = [SkeletonFrame.from_positions(f.t_s, np.full((15, 3), np.nan)) for f in frames[30:40]]
    robot = CommandLog()
    result = mimic(iter(frames), robot)
    assert result.untracked == 10
    assert np.isfinite(result.commands_rad).all()


def test_pose_mode_passes_the_t_pose_and_fails_a_wave(sim, tmp_path):
    good = pose("demo:t-pose", sim, record=tmp_path / "dist.json")
    assert good.first_pass_s is not None and good.passed.any()
    assert sim.angles()["LShoulderRoll"] == pytest.approx(TPOSE["LShoulderRoll"], abs=0.05)
    rec = load_recording(tmp_path / "dist.json")
    assert rec.mode == 1 and rec.frame_count == len(good.distances)
    assert ((rec.errors() >= 0) & (rec.errors() <= 1)).all()
    sim.reset()
    bad = pose("demo:wave", sim)
    assert bad.first_pass_s is None and not bad.passed.any()


def test_pose_mode_mirror_wants_the_mirror_image(sim):
    from narrob_agent.gestures import GesturePipeline, mirror_angles
    from narrob_agent.gestures.records import RECORD_JOINTS

    frames = list(open_source("demo:wave"))
    user = GesturePipeline().run(frames).angles_rad[len(frames) // 2]     # right arm up
    shown = dict(zip(RECORD_JOINTS, mirror_angles(user)))                  # the robot: left arm up
    plain = pose(frames, sim, target=shown)
    sim.reset()
    mirrored = pose(frames, sim, target=shown, mirror=True)
    mid, right_upper = len(frames) // 2, 2                                 # Error_Right_Arm_Shoulder
    assert mirrored.distances[mid, right_upper] < 0.01 < plain.distances[mid, right_upper]


def test_playback_reaches_the_recorded_angles_with_its_own_timing(sim):
    t = np.arange(60) / 30.0
    angles = {"LShoulderPitch": np.linspace(1.5, -0.5, 60), "LShoulderRoll": np.linspace(0.1, 0.6, 60),
              "RElbowRoll": np.linspace(0.3, 1.2, 60), "HeadYaw": np.linspace(0.0, 0.4, 60)}
    rec = Recording.from_angles(t, angles, source="test")
    start = sim.time
    result = playback(rec, sim, settle_s=0.5)
    assert sim.time - start == pytest.approx(rec.duration_s + 0.5, abs=0.01)
    assert result.final_error_rad < 0.02
    got = sim.angles()
    assert got["LShoulderPitch"] == pytest.approx(-0.5, abs=0.02)
    assert got["HeadYaw"] == pytest.approx(0.4, abs=0.02)


def test_playback_refuses_pose_records():
    from datetime import datetime

    from narrob_agent.gestures.records import Mode1Frame

    rec = Recording((Mode1Frame(datetime(2026, 1, 1), 0, 0, 0, 0, 0),), mode=1)
    with pytest.raises(NarrobError, match="mode-0"):
        playback(rec, CommandLog())


def test_dtw_recognises_gestures_and_scores_imitation():
    library = {name: mimic(f"demo:{name}", CommandLog()).recording
               for name in ("wave", "come-here", "arms-up", "t-pose", "point")}
    for name in library:
        again = mimic(open_source(f"demo:{name}", seed=11, duration_s=3.5), CommandLog()).recording
        assert closest_gesture(again, library)[0] == name
    # A slower imitation of the wave scores closer than a different gesture.
    slow = mimic(open_source("demo:wave", seed=4, duration_s=5.0), CommandLog()).recording
    assert dtw_distance(slow, library["wave"]) < dtw_distance(slow, library["point"])
    assert dtw_distance(library["wave"], library["wave"]) == pytest.approx(0.0, abs=1e-6)


def test_playback_keeps_moving_to_the_last_frame_while_it_settles(sim):
    far = {"LShoulderPitch": -1.5, "LElbowYaw": 1.5, "RShoulderRoll": -1.2, "HeadYaw": 1.0}
    rec = Recording.from_angles([0.0], far)
    result = playback(rec, sim, settle_s=1.0)
    # One frame far from the rest pose: only 1/30 s of motion is allowed for it, the rest
    # of the way is covered (within the speed limits) while settling.
    assert result.final_error_rad < 0.02
    assert sim.angles()["LShoulderPitch"] == pytest.approx(-1.5, abs=0.02)


def test_bad_pose_files_and_checkpoints_are_refused(tmp_path):
    from narrob_agent.gestures.modes import load_pose

    cases = {'{"HeadYaw": "abc"}': "HeadYaw must be an angle", '{"HeadYaw": [1]}': "HeadYaw must be an angle",
             '{"HeadYaw": true}': "HeadYaw must be an angle", '{"LA_jpos": "abc"}': "LA_jpos must be a list",
             '{"RA_jpos": [0, 0, 0, 0, null]}': "RA_jpos must be a list", "[" * 50000: "nested too deeply"}
    for text, message in cases.items():
        path = tmp_path / "pose.json"
        path.write_text(text)
        with pytest.raises(NarrobError, match=message):
            load_pose(path)
    (tmp_path / "binary.json").write_bytes(bytes(range(128, 256)))
    with pytest.raises(NarrobError, match="not UTF-8"):
        load_pose(tmp_path / "binary.json")
    with pytest.raises(NarrobError, match="cannot read"):
        load_pose(tmp_path)
    for bad in (float("nan"), -1.0):
        with pytest.raises(NarrobError, match="checkpoint"):
            mimic("demo:wave", CommandLog(), record=tmp_path / "r.json", checkpoint_s=bad)


def test_dtw_of_long_gestures_needs_a_band_and_the_band_is_checked(monkeypatch):
    from narrob_agent.gestures import dtw

    a = np.zeros((300, 12))
    b = np.zeros((400, 12))
    monkeypatch.setattr(dtw, "MAX_CELLS", 50_000)
    with pytest.raises(NarrobError, match="give a band"):
        dtw_distance(a, b)
    assert dtw_distance(a, b, band=40) == 0.0
    for band in (-1, 2.5, True):
        with pytest.raises(NarrobError, match="whole number of frames"):
            dtw_distance(a, b, band=band)


def test_playback_shortens_a_long_pause_between_frames():
    from datetime import datetime

    from narrob_agent.gestures.modes import MAX_PAUSE_S
    from narrob_agent.gestures.records import Mode0Frame

    still = (0.0, 0.1, 0.0, -0.1, 0.0)
    rec = Recording(tuple(Mode0Frame(datetime(2026, 1, day), still, tuple(-v for v in still), (0.0, 0.0))
                          for day in (1, 2)))
    robot = CommandLog()
    playback(rec, robot, settle_s=0.0)
    assert robot.time == MAX_PAUSE_S  # a day apart: not a day of robot time
