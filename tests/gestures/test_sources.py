"""Skeleton sources: every scheme, the camera convention, broken and untracked input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures import open_source
from narrob_agent.gestures.demo import PERFORMERS, performer_frames
from narrob_agent.gestures.skeleton import PART_JOINTS, J, SkeletonFrame
from narrob_agent.gestures.sources import (
    KINECT1_JOINTS, KINECT2_JOINTS, NITE_FRAME_BYTES, frame_to_json, nite_frame_to_bytes,
)


def _frames(n=5, name="wave"):
    return list(performer_frames(name, duration_s=n / 30))


def test_nite_file_round_trip_in_millimetres(tmp_path):
    frames = _frames(4)
    data = b"".join(nite_frame_to_bytes(f) for f in frames)
    assert len(data) == 4 * NITE_FRAME_BYTES == 4 * 1080
    # The layout: joint 0 (HEAD) x, y, z in mm first, little-endian float64.
    assert np.frombuffer(data[:24], "<f8") == pytest.approx(frames[0].positions_m[J.HEAD] * 1000)
    path = tmp_path / "viewer.bin"
    path.write_bytes(data)
    got = list(open_source(f"nite:{path}"))
    assert len(got) == 4
    assert got[2].positions_m == pytest.approx(frames[2].positions_m)
    assert got[2].quaternions == pytest.approx(frames[2].quaternions)
    assert got[1].t_s == pytest.approx(1 / 30)


def test_nite_truncated_last_frame_is_dropped_and_counted(tmp_path, capsys):
    data = b"".join(nite_frame_to_bytes(f) for f in _frames(3))
    path = tmp_path / "cut.bin"
    path.write_bytes(data[:-100])
    source = open_source(f"nite:{path}")
    assert len(list(source)) == 2
    assert source.truncated_bytes == NITE_FRAME_BYTES - 100
    assert "ended inside a frame" in capsys.readouterr().err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_nite_named_pipe(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    frames = _frames(10)

    def writer():
        with open(fifo, "wb") as pipe:
            for f in frames:
                pipe.write(nite_frame_to_bytes(f))

    thread = threading.Thread(target=writer)
    thread.start()
    got = list(open_source(f"nite:{fifo}"))
    thread.join()
    assert len(got) == 10
    assert got[-1].positions_m == pytest.approx(frames[-1].positions_m)
    assert all(b.t_s >= a.t_s for a, b in zip(got, got[1:]))   # timed by arrival


def test_nite_standard_input_through_the_cli():
    data = b"".join(nite_frame_to_bytes(f) for f in _frames(6))
    out = subprocess.run([sys.executable, "-m", "narrob_agent", "map", "--source", "nite:-"], input=data,
                         capture_output=True, timeout=60)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.decode().splitlines()]
    assert len(rows) == 6 and all(r["tracked"] for r in rows)


def test_jsonl_source_and_bad_json(tmp_path):
    frames = _frames(3)
    path = tmp_path / "frames.jsonl"
    path.write_text("\n".join(frame_to_json(f) for f in frames) + "\n")
    got = list(open_source(f"jsonl:{path}"))
    assert len(got) == 3 and got[1].positions_m == pytest.approx(frames[1].positions_m, abs=1e-6)
    # Named joints are accepted too; a missing joint is untracked.
    named = {"t_s": 0.0, "joints": {n: p for n, p in zip(("HEAD", "NECK"), frames[0].positions_m.tolist())}}
    path.write_text(json.dumps(named) + "\n")
    src = open_source(f"jsonl:{path}", keep_untracked=True)
    assert [f.tracked for f in src] == [False] and src.skipped == 1
    path.write_text(frame_to_json(frames[0]) + "\n{\"t_s\": 1, \"positions_m\": [[1, 2, 3],\n")
    with pytest.raises(NarrobError, match=r"frames\.jsonl: line 2 column"):
        list(open_source(f"jsonl:{path}"))
    path.write_text('{"t_s": 0, "positions_m": [[1, 2, 3]]}\n')
    with pytest.raises(NarrobError, match=r"line 1: positions_m has shape \(1, 3\), expected \(15, 3\)"):
        list(open_source(f"jsonl:{path}"))


def _kinect_rows(frames, joints, mapping, scale=1.0):
    """Kinect-style rows built from NiTE frames (extra joints placed at the torso)."""
    rows = []
    for i, f in enumerate(frames):
        values = []
        for name in joints:
            idx = mapping.get(name, J.TORSO)
            values += list(f.positions_m[idx] * scale) + [2]
        rows.append([i] + values)
    return rows


def test_kinect2_csv_maps_25_joints_onto_15(tmp_path):
    frames = _frames(4)
    mapping = {"Head": J.HEAD, "Neck": J.NECK, "ShoulderLeft": J.LEFT_SHOULDER, "ShoulderRight": J.RIGHT_SHOULDER,
               "ElbowLeft": J.LEFT_ELBOW, "ElbowRight": J.RIGHT_ELBOW, "WristLeft": J.LEFT_HAND,
               "WristRight": J.RIGHT_HAND, "SpineMid": J.TORSO}
    rows = _kinect_rows(frames, KINECT2_JOINTS, mapping)
    for r in rows:
        r[0] = 89810293609 + 333333 * r[0]
    path = tmp_path / "k2.csv"
    path.write_text("".join(",".join(str(v) for v in r) + ",\n" for r in rows))
    got = list(open_source(f"kinect2:{path}"))
    assert len(got) == 4 and got[1].t_s == pytest.approx(0.0333333)
    assert got[3].positions_m[J.LEFT_HAND] == pytest.approx(frames[3].positions_m[J.LEFT_HAND])
    path.write_text("1,2,3,\n")
    with pytest.raises(NarrobError, match=r"k2\.csv: line 1: 3 values, expected 101 or 76"):
        list(open_source(f"kinect2:{path}"))


def test_kinect2_real_recording_follows_the_camera_convention(shared_dir):
    frames = list(open_source(f"kinect2:{shared_dir}/data/kinect2-labanotation/Ges01_wavehand.csv"))
    assert len(frames) == 154
    f = frames[0]
    # The person faces the sensor: their left shoulder is at -x, the head is up, z is depth.
    assert f.positions_m[J.LEFT_SHOULDER, 0] < f.positions_m[J.RIGHT_SHOULDER, 0]
    assert f.positions_m[J.HEAD, 1] > f.positions_m[J.TORSO, 1]
    assert 1.5 < f.positions_m[J.TORSO, 2] < 4.0


def test_kinect1_text(tmp_path):
    frames = _frames(3)
    mapping = {"Head": J.HEAD, "ShoulderCenter": J.NECK, "ShoulderLeft": J.LEFT_SHOULDER,
               "ShoulderRight": J.RIGHT_SHOULDER, "ElbowLeft": J.LEFT_ELBOW, "ElbowRight": J.RIGHT_ELBOW,
               "WristLeft": J.LEFT_HAND, "WristRight": J.RIGHT_HAND, "Spine": J.TORSO}
    rows = _kinect_rows(frames, KINECT1_JOINTS, mapping)
    for r in rows:
        r[0] = 1000 + 33 * r[0]
    path = tmp_path / "k1.txt"
    path.write_text("".join(" ".join(str(v) for v in r) + "\n" for r in rows))
    got = list(open_source(f"kinect1:{path}"))
    assert len(got) == 3 and got[2].t_s == pytest.approx(0.066)
    assert got[2].positions_m[J.RIGHT_ELBOW] == pytest.approx(frames[2].positions_m[J.RIGHT_ELBOW])
    path.write_text("1 2 x\n")
    with pytest.raises(NarrobError, match="k1.txt: line 1"):
        list(open_source(f"kinect1:{path}"))


@pytest.mark.parametrize("name", sorted(PERFORMERS))
def test_demo_performers_are_human_sized_seeded_and_finite(name):
    a = list(open_source(f"demo:{name}"))
    b = list(open_source(f"demo:{name}"))
    c = list(open_source(f"demo:{name}", seed=3))
    assert 60 <= len(a) <= 300                                   # a few seconds at 30 fps
    assert all(np.array_equal(x.positions_m, y.positions_m) for x, y in zip(a, b))
    assert not np.array_equal(a[10].positions_m, c[10].positions_m)
    pos = a[0].positions_m
    width = np.linalg.norm(pos[J.LEFT_SHOULDER] - pos[J.RIGHT_SHOULDER])
    assert 0.3 < width < 0.45
    assert all(np.isfinite(f.positions_m).all() and f.tracked for f in a)


def test_demo_wave_raises_the_right_hand_above_the_head():
    frames = list(open_source("demo:wave"))
    mid = frames[len(frames) // 2].positions_m
    assert mid[J.RIGHT_HAND, 1] > mid[J.HEAD, 1]                  # y up
    assert mid[J.LEFT_HAND, 1] < mid[J.TORSO, 1]
    assert mid[J.RIGHT_HAND, 0] > mid[J.NECK, 0]                  # the person's right is +x


def test_untracked_frames_are_skipped_and_counted(tmp_path):
    frames = _frames(4)
    zero = SkeletonFrame.from_positions(0.2, np.zeros((15, 3)))
    nan = SkeletonFrame.from_positions(0.25, np.full((15, 3), np.nan))
    low = SkeletonFrame.from_positions(0.3, frames[0].positions_m, confidence=np.full(15, 0.1))
    later = SkeletonFrame.from_positions(0.35, frames[1].positions_m)
    path = tmp_path / "mixed.jsonl"
    path.write_text("\n".join(frame_to_json(f) for f in [frames[0], zero, nan, low, later]) + "\n")
    src = open_source(f"jsonl:{path}")
    assert len(list(src)) == 2
    assert src.frames_read == 5 and src.skipped == 3
    assert "3 without a tracked user" in src.summary()


def test_bad_source_specs():
    for spec in ("wave", "demo:", "camera:0", "demo:moonwalk"):
        with pytest.raises(NarrobError):
            list(open_source(spec))
    with pytest.raises(NarrobError, match="no such file"):
        open_source("kinect2:/nonexistent/file.csv")


def test_kinect2_header_line_and_positions_only_files(tmp_path):
    frames = _frames(2)
    rows = []
    for i, f in enumerate(frames):
        values = []
        for name in KINECT2_JOINTS:
            idx = {"Head": J.HEAD, "Neck": J.NECK, "ShoulderLeft": J.LEFT_SHOULDER,
                   "ShoulderRight": J.RIGHT_SHOULDER, "ElbowLeft": J.LEFT_ELBOW, "ElbowRight": J.RIGHT_ELBOW,
                   "WristLeft": J.LEFT_HAND, "WristRight": J.RIGHT_HAND}.get(name, J.TORSO)
            values += list(f.positions_m[idx])
        rows.append([i * 333333] + values)
    path = tmp_path / "k2.csv"
    header = "time," + ",".join(f"{j}_{c}" for j in KINECT2_JOINTS for c in "xyz")
    path.write_text(header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    got = list(open_source(f"kinect2:{path}"))
    assert len(got) == 2 and got[1].positions_m[J.RIGHT_HAND] == pytest.approx(frames[1].positions_m[J.RIGHT_HAND])


def test_demo_options_in_the_spec():
    assert len(list(open_source("demo:point?duration_s=2&fps=15"))) == 30
    a = list(open_source("demo:wave?seed=4"))
    b = list(open_source("demo:wave", seed=4))
    assert np.array_equal(a[5].positions_m, b[5].positions_m)
    with pytest.raises(NarrobError, match="demo options"):
        open_source("demo:wave?colour=red")


def _same_both_ways(spec):
    from narrob_agent.gestures.skeleton import stack_frames

    fast_source = open_source(spec, keep_untracked=True)
    fast = fast_source.arrays()
    slow = stack_frames(open_source(spec, keep_untracked=True))
    assert len(fast[0]) == len(slow[0]) and all(np.array_equal(a, b) for a, b in zip(fast, slow))
    return fast_source


def test_whole_file_reading_equals_line_by_line(tmp_path):
    frames = _frames(6)
    mapping = {"Head": J.HEAD, "Neck": J.NECK, "ShoulderLeft": J.LEFT_SHOULDER, "ShoulderRight": J.RIGHT_SHOULDER,
               "ElbowLeft": J.LEFT_ELBOW, "ElbowRight": J.RIGHT_ELBOW, "WristLeft": J.LEFT_HAND,
               "WristRight": J.RIGHT_HAND, "SpineMid": J.TORSO}
    rows = _kinect_rows(frames, KINECT2_JOINTS, mapping)
    for r in rows:
        r[0] = 89810293609 + 333333 * r[0]
    rows[2][4 * 4] = 0  # one joint not tracked in one frame
    path = tmp_path / "k2.csv"
    header = ",".join(["time"] + [f"{j}_{c}" for j in KINECT2_JOINTS for c in "xyzs"]) + "\n"
    path.write_text(header + "\n".join(",".join(str(v) for v in r) + "," for r in rows) + "\n\n")
    source = _same_both_ways(f"kinect2:{path}")
    assert source.frames_read == 6
    lines = tmp_path / "k1.txt"
    rows1 = _kinect_rows(frames, KINECT1_JOINTS, {"Head": J.HEAD, "ShoulderCenter": J.NECK,
                                                  "ShoulderLeft": J.LEFT_SHOULDER, "Spine": J.TORSO})
    lines.write_text("".join(" ".join(str(v) for v in r) + "\n" for r in rows1))
    _same_both_ways(f"kinect1:{lines}")
    # Irregular files are read line by line, with the same errors naming the line.
    text = path.read_text().splitlines()
    path.write_text("\n".join(text[:3] + [text[3].replace(",", ",x", 1)] + text[4:]))
    with pytest.raises(NarrobError, match=r"k2\.csv: line 4: value 2 \('x"):
        open_source(f"kinect2:{path}").arrays()
    path.write_text("\n".join(text[:3] + [text[3].split(",", 1)[1]] + text[4:]))
    with pytest.raises(NarrobError, match=r"k2\.csv: line 4: 100 values"):
        open_source(f"kinect2:{path}").arrays()
    # Untracked frames are counted and, unless kept, left out.
    path.write_text(header + "\n".join(",".join(str(v) for v in r) + "," for r in rows))
    skipping = open_source(f"kinect2:{path}")
    t, *_ = skipping.arrays()
    assert len(t) == 5 and skipping.frames_read == 6 and skipping.skipped == 1
    # A caller that uses some joints gets those (and the ones deciding tracking) read, the rest NaN.
    full = open_source(f"kinect2:{path}", keep_untracked=True).arrays()
    part = open_source(f"kinect2:{path}", keep_untracked=True).arrays(joints=[J.HEAD])
    used = sorted({int(j) for js in PART_JOINTS.values() for j in js})
    assert np.array_equal(part[0], full[0]) and np.array_equal(part[1][:, used], full[1][:, used])
    assert np.array_equal(part[3][:, used], full[3][:, used])
    rest = [j for j in range(15) if j not in used]
    assert rest and np.isnan(part[1][:, rest]).all() and (part[3][:, rest] == 0).all()
    knee = open_source(f"kinect2:{path}", keep_untracked=True).arrays(joints=[J.LEFT_KNEE])
    assert np.array_equal(knee[1][:, used + [J.LEFT_KNEE]], full[1][:, used + [J.LEFT_KNEE]])
    assert np.isnan(knee[1][:, J.RIGHT_KNEE]).all()


def test_fourth_values_are_tracking_states_or_confidences():
    from narrob_agent.gestures.sources import _state_conf

    got = _state_conf(np.array([0, 1, 2, 0.3, 0.5, 0.9, 1.7, -0.2, np.nan, 7]))
    assert got.tolist() == [0.0, 0.5, 1.0, 0.3, 0.5, 0.9, 1.0, 0.0, 0.0, 1.0]


def test_a_file_mapped_into_memory_reads_as_line_by_line(tmp_path, monkeypatch):
    import mmap

    from narrob_agent.gestures import sources

    monkeypatch.setattr(sources, "_MAP_BYTES", 1)   # every file is mapped, not only those of a megabyte
    frames = _frames(6)
    rows = _kinect_rows(frames, KINECT2_JOINTS, {"Head": J.HEAD, "Neck": J.NECK, "ShoulderLeft": J.LEFT_SHOULDER,
                                                 "ShoulderRight": J.RIGHT_SHOULDER, "SpineMid": J.TORSO})
    header = ",".join(["time"] + [f"{j}_{c}" for j in KINECT2_JOINTS for c in "xyzs"]) + "\n"
    body = "\n".join(",".join(str(v) for v in [89810293609 + 333333 * r[0]] + r[1:]) + "," for r in rows) + "\n"
    path = tmp_path / "k2.csv"
    for text in (body, header + body, "\ufeff" + header + body, "\ufeff" + body.rstrip("\n")):
        path.write_text(text, encoding="utf-8")
        assert isinstance(sources._file_bytes(path), mmap.mmap)
        assert _same_both_ways(f"kinect2:{path}").frames_read == 6
    lines1 = tmp_path / "k1.txt"   # Kinect v1 text: spaces, no trailing separator, microsecond times
    rows1 = _kinect_rows(frames, KINECT1_JOINTS, {"Head": J.HEAD, "ShoulderCenter": J.NECK,
                                                  "ShoulderLeft": J.LEFT_SHOULDER, "Spine": J.TORSO})
    lines1.write_text("".join(" ".join(str(v) for v in [33_000 * r[0]] + r[1:]) + "\n" for r in rows1))
    assert isinstance(sources._file_bytes(lines1), mmap.mmap)
    _same_both_ways(f"kinect1:{lines1}")
    # A letter in a column the map does not read still sends the file to the line-by-line reader.
    lines = body.splitlines()
    lines[4] = lines[4][:-4] + "x" + lines[4][-3:]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(NarrobError, match=r"k2\.csv: line 5: value 100 .* is not a number"):
        open_source(f"kinect2:{path}").arrays(joints=[J.HEAD])


def test_the_frame_interval_median_is_numpys():
    from narrob_agent.gestures.sources import _median

    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 4, 31, 32, 1000):
        values = rng.exponential(333333.0, n)
        assert _median(values) == float(np.median(values))
