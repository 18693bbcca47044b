"""Line of best fit, spike rejection, joint and velocity limits, and the whole pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.gestures import GesturePipeline, Limiter, LineOfBestFit, open_source
from narrob_agent.gestures.records import RECORD_JOINTS
from narrob_agent.gestures.skeleton import SkeletonFrame
from narrob_agent.robot.joints import JOINT_LIMITS, VELOCITY_LIMITS


def test_line_of_best_fit_follows_a_ramp_without_lag():
    t = np.arange(30) / 30.0
    y = np.stack([2.0 * t + 0.1, -t], 1)
    out = LineOfBestFit(5).smooth(t, y)
    assert out == pytest.approx(y, abs=1e-9)


def test_line_of_best_fit_reduces_noise_and_streaming_equals_batch():
    rng = np.random.default_rng(0)
    t = np.arange(300) / 30.0
    clean = np.sin(t)[:, None] * np.ones((1, 3))
    noisy = clean + rng.normal(0, 0.05, clean.shape)
    f = LineOfBestFit(8)
    batch = f.smooth(t, noisy)
    f.reset()
    stream = np.stack([f.update(ti, yi) for ti, yi in zip(t, noisy)])
    assert np.abs(batch - stream).max() < 1e-9
    # Read at the newest sample, an 8-point line keeps about 0.69 of white noise's spread.
    assert np.std(batch - clean) < 0.75 * np.std(noisy - clean)


def test_spikes_are_rejected_and_a_lasting_jump_is_accepted():
    f = LineOfBestFit(5, spike_threshold=0.3, max_rejections=2)
    t = np.arange(20) / 30.0
    y = np.zeros((20, 1))
    y[8] = 1.0                       # a one-frame spike
    y[14:] = 1.0                     # a real move that stays
    out = np.stack([f.clean(ti, yi) for ti, yi in zip(t, y)])
    assert out[8, 0] == 0.0
    assert f.spikes_ == 3            # the spike, then two frames of the new level
    assert out[16:, 0] == pytest.approx(1.0)


def test_limiter_clamps_limits_speed_and_holds_nan():
    names = ("LShoulderRoll", "HeadYaw")
    lim = Limiter(names, initial=[0.5, 0.0])
    first = lim.step(0.0, [5.0, -5.0])          # the first command may move one frame (1/30 s)
    assert first[1] == pytest.approx(-VELOCITY_LIMITS["HeadYaw"] / 30)
    cmd = lim.step(0.1, [5.0, -5.0])
    assert cmd[0] == pytest.approx(JOINT_LIMITS["LShoulderRoll"][1])
    assert cmd[1] == pytest.approx(first[1] - VELOCITY_LIMITS["HeadYaw"] * 0.1)
    held = lim.step(0.2, [np.nan, np.inf])
    # Anything not finite (NaN, inf) holds the joint where it was.
    assert held.tolist() == cmd.tolist()
    assert np.isfinite(held).all()


def test_pipeline_never_sends_nan_or_out_of_limits_and_holds_through_dropouts():
    frames = list(open_source("demo:arms-up"))
    broken = []
    for i, f in enumerate(frames):
        if 40 <= i < 50:
            pos = np.zeros((15, 3)) if i % 2 else np.full((15, 3), np.nan)
            f = SkeletonFrame.from_positions(f.t_s, pos)
        broken.append(f)
    out = GesturePipeline().run(broken)
    lower = np.array([JOINT_LIMITS[n][0] for n in RECORD_JOINTS])
    upper = np.array([JOINT_LIMITS[n][1] for n in RECORD_JOINTS])
    assert np.isfinite(out.angles_rad).all()
    assert (out.angles_rad >= lower - 1e-12).all() and (out.angles_rad <= upper + 1e-12).all()
    assert out.tracked[40:50].sum() == 0 and out.tracked[:40].all()
    assert out.angles_rad[40:50] == pytest.approx(np.repeat(out.angles_rad[39:40], 10, 0), abs=1e-9)
    speed = np.abs(np.diff(out.angles_rad, axis=0)) / np.diff(out.times_s)[:, None]
    limit = np.array([VELOCITY_LIMITS[n] for n in RECORD_JOINTS])
    assert (speed <= limit + 1e-6).all()


@pytest.mark.parametrize("name", ["wave", "come-here", "arms-up", "t-pose", "point", "rest"])
def test_pipeline_streaming_equals_batch(name):
    frames = list(open_source(f"demo:{name}", seed=5))
    batch = GesturePipeline().run(frames).angles_rad
    pipe = GesturePipeline()
    stream = np.stack([pipe.step(f)[0] for f in frames])
    assert np.abs(batch - stream).max() < 1e-9


def test_filter_halves_jitter_on_real_recordings(shared_dir):
    from narrob_agent.gestures.evaluate import jitter_deg

    frames = list(open_source(f"kinect2:{shared_dir}/data/kinect2-labanotation/Ges04_comehere.csv"))
    raw = GesturePipeline(filter_k=1, spike_m=None, velocity_limits=False).run(frames).angles_rad
    smooth = GesturePipeline(filter_k=5, velocity_limits=False).run(frames).angles_rad
    assert jitter_deg(smooth) < 0.7 * jitter_deg(raw)


def test_limiter_batch_equals_streaming_with_nan_and_fast_moves():
    rng = np.random.default_rng(0)
    targets = rng.normal(0.0, 1.0, (400, 12))
    targets[rng.random((400, 12)) < 0.05] = np.nan
    times = np.cumsum(rng.uniform(0.0, 0.05, 400))
    for initial in (None, np.zeros(12)):
        batch = Limiter(RECORD_JOINTS, initial).run(times, targets)
        one = Limiter(RECORD_JOINTS, initial)
        stream = np.stack([one.step(t, row) for t, row in zip(times, targets)])
        assert np.array_equal(batch, stream)


def test_clean_batch_equals_streaming():
    rng = np.random.default_rng(1)
    t = np.arange(200) / 30.0
    y = np.cumsum(rng.normal(0, 0.01, (200, 6)), 0)
    quiet = LineOfBestFit(5, 0.15, group_size=3)
    assert np.array_equal(quiet.clean_batch(t, y), y)          # nothing to reject: the raw values
    y[50, 0:3] += 0.4                                          # one joint jumps for a frame
    f = LineOfBestFit(5, 0.15, group_size=3)
    batch = f.clean_batch(t, y)
    f.reset()
    stream = np.stack([f.clean(ti, yi) for ti, yi in zip(t, y)])
    assert np.array_equal(batch, stream) and f.spikes_ == 3
    assert batch[50, 0] == pytest.approx(y[49, 0])


def test_limiter_survives_frames_without_a_usable_time():
    rng = np.random.default_rng(3)
    times = np.array([np.nan, 0.033, 0.066, np.nan, 0.1, np.inf, 0.2])
    targets = rng.uniform(-3, 3, (len(times), 12))
    streaming = Limiter(RECORD_JOINTS)
    one_by_one = np.stack([streaming.step(t, v) for t, v in zip(times, targets)])
    batch = Limiter(RECORD_JOINTS).run(times, targets)
    assert np.isfinite(one_by_one).all() and np.array_equal(one_by_one, batch)
    assert np.array_equal(one_by_one[3], one_by_one[2])  # no time passed: the joints stayed


def test_batch_spike_check_equals_streaming_late_in_a_long_recording_and_with_odd_timing():
    rng = np.random.default_rng(7)
    for k, start in ((5, 0.0), (3, 36_000.0), (8, 1e5)):  # an hour or more in: no precision lost
        n = 400
        t = start + np.cumsum(rng.choice([0.0, 0.01, 0.033, 0.05], n))  # repeated times too
        y = np.cumsum(rng.normal(0, 0.02, (n, 9)), 0)
        spikes = rng.random(n) < 0.05
        y[spikes] += rng.normal(0, 0.4, (int(spikes.sum()), 9))
        f = LineOfBestFit(k, 0.15, group_size=3)
        batch, rejected = f.clean_batch(t, y), f.spikes_
        f.reset()
        stream = np.stack([f.clean(ti, yi) for ti, yi in zip(t, y)])
        assert np.array_equal(batch, stream) and rejected == f.spikes_ > 0


def test_limiter_batch_equals_streaming_over_long_limited_stretches():
    rng = np.random.default_rng(11)
    targets = np.repeat(rng.uniform(-2.5, 2.5, (30, 12)), 40, axis=0)  # big steps: long ramps
    times = np.cumsum(rng.choice([0.0, 0.01, 0.033], len(targets)))
    batch_limiter, one = Limiter(RECORD_JOINTS, np.zeros(12)), Limiter(RECORD_JOINTS, np.zeros(12))
    batch = np.vstack([batch_limiter.run(times[:500], targets[:500]), batch_limiter.run(times[500:], targets[500:])])
    stream = np.stack([one.step(t, row) for t, row in zip(times, targets)])
    assert np.array_equal(batch, stream) and batch_limiter.clipped_ == one.clipped_ > 1000


def test_batch_smoothing_equals_streaming_an_hour_into_a_recording():
    rng = np.random.default_rng(2)
    n = 3600 * 30
    t = np.arange(n) / 30.0
    y = np.cumsum(rng.normal(0, 0.01, (n, 2)), 0)
    f = LineOfBestFit(5)
    batch = f.smooth(t, y)
    f.reset()
    stream = np.stack([f.update(ti, yi) for ti, yi in zip(t[-300:], y[-300:])])
    assert np.abs(batch[-295:] - stream[5:]).max() < 1e-9  # running sums of t^2 were off by 1e-3 here


def test_batch_cleaning_equals_streaming_across_joined_takes_and_lasting_jumps():
    # Takes joined end to start (the person jumps), spikes right at the start, and runs of
    # spikes that overlap: every stretch cleaned in step must give what streaming gives.
    rng = np.random.default_rng(21)
    takes = [np.cumsum(rng.normal(0, 0.01, (150, 6)), 0) + rng.normal(0, 1.0, 6) for _ in range(8)]
    y = np.concatenate(takes)
    y[2, :3] += 0.5
    for at in rng.choice(len(y) - 3, 40, replace=False):
        y[at:at + rng.integers(1, 4), 3:] += 0.3
    t = np.arange(len(y)) / 30.0
    for k in (2, 5, 9):
        f = LineOfBestFit(k, 0.15, group_size=3)
        batch, spikes = f.clean_batch(t, y), f.spikes_
        f.reset()
        stream = np.stack([f.clean(ti, yi) for ti, yi in zip(t, y)])
        assert np.array_equal(batch, stream) and spikes == f.spikes_ > 10


def test_json_lines_of_the_word_writer_equal_the_character_writer(monkeypatch):
    import json

    from narrob_agent.gestures import pipeline

    rng = np.random.default_rng(4)
    times = np.sort(rng.uniform(0, 4000, 500))
    angles = rng.uniform(-3.2, 3.2, (500, 12))
    angles[0] = [-1e-7, 1e-7, -0.0, 0.0, 9.9999994, -9.9999994, 5e-7, -5e-7, 2.5e-7, 1.2345675, -np.pi, 0.1]
    tracked = rng.random(500) < 0.8
    fast = pipeline.commands_jsonl(times, angles, tracked)
    monkeypatch.setattr(pipeline, "_angle_words", lambda a: None)
    assert fast == pipeline.commands_jsonl(times, angles, tracked)
    rows = [json.loads(line) for line in fast.decode().splitlines()]
    assert [r["tracked"] for r in rows] == tracked.tolist() and list(rows[0])[2:] == list(RECORD_JOINTS)
    assert np.allclose([[r[n] for n in RECORD_JOINTS] for r in rows], angles, atol=5e-7)
