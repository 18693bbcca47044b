"""Gesture records: the file format, damaged files, and interrupted recordings."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.records import (
    Mode1Frame, Recording, load_recording, recording_from_json, recording_to_json, save_recording,
)

START = datetime(2026, 12, 13, 8, 30, 0, 123456)


def _rec(n: int = 6) -> Recording:
    t = np.arange(n) / 30.0
    return Recording.from_angles(t, {"LShoulderPitch": np.linspace(1.5, -1.0, n), "RElbowRoll": 0.5,
                                     "Head": np.zeros((n, 2))}, start=START, source="demo:wave",
                                 config={"filter_k": 5})


def test_round_trip_keeps_frames_times_and_metadata(tmp_path):
    rec = _rec()
    path = save_recording(rec, tmp_path / "wave.json")
    back = load_recording(path)
    assert back == rec
    assert back.frames[0].abs_time == START
    assert back.frame_count == 6 and back.duration_s == pytest.approx(5 / 30, abs=1e-6)
    assert back.angles().shape == (6, 12)
    data = json.loads(path.read_text())
    assert data["format"] == "narrob-gesture" and data["version"] == 1 and data["units"] == "rad"
    assert data["joint_order"]["Left_Arm"][0] == "LShoulderPitch"
    assert data["frames"][0]["AbsTime"] == "2026-12-13T08:30:00.123456"
    assert recording_to_json(back) == path.read_text()   # the text a checksum would see


def test_bare_array_of_frames_is_read():
    text = json.dumps([{"AbsTime": "2026-12-13T08:30:00", "Left_Arm": [1, 0.2, 0, -0.5, 0],
                        "Right_Arm": [1, -0.2, 0, 0.5, 0], "Head": [0.1, 0]}])
    rec = recording_from_json(text, "bare.json")
    assert rec.mode == 0 and rec.angles()[0, 10] == pytest.approx(0.1)


def test_mode1_frames_round_trip():
    frames = (Mode1Frame(START, 0.1, 0.2, 0.3, 0.4, 0.5),)
    rec = Recording(frames, mode=1)
    back = recording_from_json(recording_to_json(rec))
    assert back.mode == 1 and back.errors()[0].tolist() == [0.1, 0.2, 0.3, 0.4, 0.5]
    with pytest.raises(NarrobError):
        back.angles()


@pytest.mark.parametrize("damage, message", [
    (lambda t: t[: len(t) // 2], "line "),
    (lambda t: t.replace('"Head": [0.0, 0.0]', '"Head": [0.0]', 1), "frame 0: Head has 1 values, expected 2"),
    (lambda t: t.replace('"Left_Arm": [1.5', '"Left_Arm": [NaN', 1), "NaN"),
    (lambda t: t.replace('"2026-12-13T08:30:00.123456"', '"yesterday"', 1), "frame 0: AbsTime"),
    (lambda t: t.replace('"narrob-gesture"', '"something"', 1), "not a gesture recording"),
    (lambda t: t.replace('"2026-12-13T08:30:00.123456"', '"2026-12-13T08:30:00.123456+00:00"', 1),
     "mixes times with and without a UTC offset"),
    (lambda t: t.replace('"joint_order": {', '"joint_order": "Left_Arm", "x": {', 1), "joint_order is not a JSON object"),
    (lambda t: t.replace('"Left_Arm": ["LShoulderPitch"', '"Left_Arm": 5, "y": ["LShoulderPitch"', 1),
     "joint_order Left_Arm is 5"),
    (lambda t: t.replace('"version": 1', '"version": true', 1), "unsupported recording version True"),
    (lambda t: t.replace('"mode": 0', '"mode": false', 1), "mode is False"),
])
def test_damaged_file_is_refused_with_name_and_position(tmp_path, damage, message):
    path = tmp_path / "rec.json"
    path.write_text(damage(recording_to_json(_rec())))
    with pytest.raises(NarrobError) as err:
        load_recording(path)
    assert str(err.value).startswith("rec.json: ")
    assert message in str(err.value)


def test_bad_json_names_line_and_column(tmp_path):
    path = tmp_path / "rec.json"
    path.write_text('{"format": "narrob-gesture",\n "version": 1,\n "frames": [,]}')
    with pytest.raises(NarrobError, match=r"rec\.json: line 3 column 13"):
        load_recording(path)


def test_from_angles_refuses_nan_and_backward_time():
    with pytest.raises(NarrobError, match="frame 1"):
        Recording.from_angles([0, 0.1], np.array([[0.0] * 12, [np.nan] * 12]))
    with pytest.raises(NarrobError, match="backwards"):
        Recording.from_angles([0, 0.1, 0.05], np.zeros((3, 12)))


def _interrupting(frames, after: int):
    for i, frame in enumerate(frames):
        if i == after:
            raise KeyboardInterrupt
        yield frame


def test_ctrl_c_during_mimic_leaves_a_complete_recording(tmp_path):
    from narrob_agent.gestures import mimic, open_source
    from narrob_agent.robot.sim import SimPepper

    path = tmp_path / "take.json"
    with SimPepper() as robot, pytest.raises(KeyboardInterrupt):
        mimic(_interrupting(open_source("demo:wave"), 40), robot, record=path, checkpoint_s=0.5)
    rec = load_recording(path)
    assert rec.frame_count == 40


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_killed_recording_leaves_previous_or_complete_file(tmp_path):
    """kill -9 in the middle of a live mimic run: the file is always loadable."""
    from narrob_agent.gestures.demo import performer_frames
    from narrob_agent.gestures.sources import nite_frame_to_bytes

    path = tmp_path / "take.json"
    save_recording(_rec(3), path)                      # the previous take
    fifo = tmp_path / "viewer.pipe"
    os.mkfifo(fifo)
    proc = subprocess.Popen([sys.executable, "-m", "narrob_agent", "mimic", "--source", f"nite:{fifo}",
                             "--record", str(path), "--checkpoint-s", "0.2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    fd = None
    while fd is None:                                   # wait for the reader, never forever
        try:
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:
            assert proc.poll() is None and time.monotonic() < deadline, "mimic did not open the pipe"
            time.sleep(0.05)
    os.set_blocking(fd, True)
    try:
        with os.fdopen(fd, "wb") as pipe:
            for i, frame in enumerate(performer_frames("wave", duration_s=30)):
                pipe.write(nite_frame_to_bytes(frame))
                pipe.flush()
                time.sleep(0.01)
                if i == 60:
                    proc.send_signal(signal.SIGKILL)
                    break
    except BrokenPipeError:
        pass
    proc.wait(timeout=30)
    rec = load_recording(path)                          # never a half-written file
    assert rec.frame_count == 3 or rec.frame_count > 3 and rec.source.startswith("nite:")
