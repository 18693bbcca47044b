"""write_video (MP4, GIF; atomic) and record."""

from __future__ import annotations

import os

import imageio.v2 as imageio
import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.robot.sim import SimPepper
from narrob_agent.robot.video import record, write_video


def _frames(count, width=64, height=48):
    for i in range(count):
        frame = np.zeros((height, width, 3), np.uint8)
        frame[:, : (i + 1) * width // count] = (200, 40, 40)
        yield frame


def _read(path):
    with imageio.get_reader(path) as reader:
        return [np.asarray(f)[..., :3] for f in reader]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_writes_a_video_that_reads_back(tmp_path, suffix):
    path = tmp_path / f"clip{suffix}"
    assert write_video(path, _frames(12), fps=12) == 12
    frames = _read(path)
    assert len(frames) == 12
    assert frames[0].shape == (48, 64, 3)
    assert frames[-1][:, :, 0].mean() > frames[0][:, :, 0].mean() + 100  # the bar grew
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary left
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # as open() would make it, not private


def test_mp4_is_h264_yuv420p(tmp_path):
    path = tmp_path / "clip.mp4"
    write_video(path, _frames(5), fps=25)
    with imageio.get_reader(path) as reader:
        meta = reader.get_meta_data()
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p") and meta["fps"] == 25


def test_odd_sizes_are_padded_for_mp4(tmp_path):
    path = tmp_path / "odd.mp4"
    write_video(path, _frames(3, width=63, height=47), fps=10)
    assert _read(path)[0].shape == (48, 64, 3)


def test_a_failure_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "clip.mp4"
    path.write_bytes(b"old")

    def broken():
        yield from _frames(3)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="renderer died"):
        write_video(path, broken(), fps=10)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


@pytest.mark.parametrize("frames,fps,message", [
    ([], 10, "no frames"),
    ([np.zeros((8, 8), np.uint8)], 10, "not an H x W x 3 uint8"),
    ([np.zeros((8, 8, 3), np.float32)], 10, "not an H x W x 3 uint8"),
    ([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 10, 3), np.uint8)], 10, "the first was 8x8"),
    ([np.zeros((8, 8, 3), np.uint8)], 0, "frame rate"),
])
def test_bad_input_is_refused(tmp_path, frames, fps, message):
    path = tmp_path / "clip.mp4"
    with pytest.raises(NarrobError, match=message):
        write_video(path, frames, fps=fps)
    assert list(tmp_path.iterdir()) == []


def test_unknown_suffix_is_refused(tmp_path):
    with pytest.raises(NarrobError, match="unknown video type '.avi'"):
        write_video(tmp_path / "clip.avi", _frames(2), fps=10)


def test_record_calls_on_frame_then_renders_then_steps():
    calls = []
    with SimPepper(width=80, height=60) as robot:
        def on_frame(r, t):
            calls.append((round(t, 6), round(r.time, 6)))
            if t == 0:
                r.set_targets("HeadYaw", 1.0)

        frames = list(record(robot, 0.5, fps=10, on_frame=on_frame))
        assert robot.time == pytest.approx(0.5, abs=robot.timestep)
        assert robot.angles("HeadYaw")["HeadYaw"] > 0.5
    assert len(frames) == 5 and frames[0].shape == (60, 80, 3)
    assert [t for t, _ in calls] == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert all(abs(t - robot_time) < 0.002 for t, robot_time in calls)  # t is the robot's time
    assert not np.array_equal(frames[0], frames[-1])  # the head turned


def test_video_writer_encodes_frame_by_frame_and_appears_only_on_close(tmp_path):
    from narrob_agent.robot.video import VideoWriter

    path = tmp_path / "live.gif"
    with VideoWriter(path, 10) as writer:
        for frame in _frames(5):
            writer.append(frame)
        assert not path.exists()  # only the temporary file so far
    assert writer.count == 5 and len(_read(path)) == 5
    writer = VideoWriter(path, 10)
    writer.append(next(_frames(1)))
    with pytest.raises(NarrobError, match="frame 1 is"):
        writer.append(np.zeros((8, 8, 3), np.uint8))  # a wrong size aborts the file
    assert len(_read(path)) == 5  # the old video stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.gif"]
    with pytest.raises(NarrobError, match="no frames"):
        VideoWriter(tmp_path / "empty.mp4", 10).close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.gif"]


@pytest.mark.parametrize("seconds,fps", [(float("inf"), 30.0), (1.0, float("inf")), (float("nan"), 30.0), (0.0, 30.0)])
def test_record_refuses_endless_or_empty_recordings(seconds, fps):
    with SimPepper() as robot, pytest.raises(NarrobError, match="is not a recording"):
        next(record(robot, seconds, fps))
