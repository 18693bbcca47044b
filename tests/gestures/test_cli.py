"""The gesture commands: map, mimic, pose, playback, compare."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from narrob_agent.cli import main
from narrob_agent.gestures import load_recording
from narrob_agent.robot.joints import JOINT_LIMITS


def _run(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def _rows(text):
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def _check_limits(rows):
    for row in rows:
        for name, value in row.items():
            if name in JOINT_LIMITS:
                lo, hi = JOINT_LIMITS[name]
                assert lo - 1e-9 <= value <= hi + 1e-9, (name, value)
                assert np.isfinite(value)


def test_map_wave_recording_raises_the_right_arm_and_mirror_moves_it(shared_dir, tmp_path):
    csv = shared_dir / "data" / "kinect2-labanotation" / "Ges01_wavehand.csv"
    out = tmp_path / "angles.jsonl"
    result = _run("map", "--source", f"kinect2:{csv}", "-o", str(out))
    assert result.exit_code == 0
    rows = _rows(out.read_text())
    assert len(rows) == 154 and all(r["tracked"] for r in rows)
    _check_limits(rows)
    # While the hand waves above the head, the right arm is raised.
    from narrob_agent.gestures import open_source
    from narrob_agent.gestures.skeleton import J

    frames = list(open_source(f"kinect2:{csv}"))
    above = [i for i, f in enumerate(frames) if f.positions_m[J.RIGHT_HAND, 1] > f.positions_m[J.HEAD, 1]]
    assert len(above) > 30
    assert np.median([rows[i]["RShoulderPitch"] for i in above]) < -0.5
    assert min(r["LShoulderPitch"] for r in rows) > 0.5
    mirrored = _rows(_run("map", "--source", f"kinect2:{csv}", "--mirror").output)
    assert np.median([mirrored[i]["LShoulderPitch"] for i in above]) < -0.5
    assert min(r["RShoulderPitch"] for r in mirrored) > 0.5


def test_map_every_real_recording_stays_finite_and_within_limits(shared_dir):
    for csv in sorted((shared_dir / "data" / "kinect2-labanotation").glob("*.csv")):
        rows = _rows(_run("map", "--source", f"kinect2:{csv}").output)
        assert len(rows) > 100
        _check_limits(rows)


def test_map_paper_variant_and_raw(tmp_path):
    rows = _rows(_run("map", "--source", "demo:wave", "--variant", "paper", "--raw").output)
    assert len(rows) == 120
    _check_limits(rows)


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "rec.json"
    bad.write_text('{"format": "narrob-gesture", "version": 1, "frames": [')
    for args in (["map", "--source", "demo:moonwalk"], ["playback", str(bad)],
                 ["map", "--source", f"kinect2:{tmp_path / 'missing.csv'}"]):
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2
        assert result.output.startswith("error: ") and result.output.count("\n") == 1


def test_mimic_record_playback_compare_pose(tmp_path):
    wave, point = tmp_path / "wave.json", tmp_path / "point.json"
    out = _run("mimic", "--source", "demo:wave", "--record", str(wave))
    assert out.exit_code == 0 and "latency" in out.output
    assert _run("mimic", "--source", "demo:point", "--record", str(point)).exit_code == 0
    assert load_recording(wave).frame_count == 120
    out = _run("playback", str(wave))
    assert out.exit_code == 0 and "played 120 frames" in out.output
    out = _run("compare", str(wave), str(point), str(wave))
    lines = out.output.strip().splitlines()
    assert lines[0].endswith(str(wave)) and lines[0].startswith("0.0000")
    out = _run("pose", "--source", "demo:t-pose")
    assert "passed at" in out.output
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps({"LA_jpos": [1.5, 0.1, -1.2, -0.5, 0], "RA_jpos": [1.5, -0.1, 1.2, 0.5, 0],
                                     "Hjpos": [0, 0]}))
    out = _run("pose", "--source", "demo:t-pose", "--pose", str(pose_file), "--threshold", "Error_Head=0.5")
    assert "not passed" in out.output


def test_mimic_video(tmp_path):
    video = tmp_path / "wave.mp4"
    out = _run("mimic", "--source", "demo:wave", "--video", str(video))
    assert out.exit_code == 0 and video.stat().st_size > 1000


def _error(*args):
    result = CliRunner().invoke(main, list(args))
    assert result.exit_code == 2, (args, result.output, result.exception)
    assert result.output.startswith("error: ") and result.output.count("\n") == 1, result.output
    return result.output


def test_unreadable_sources_and_unwritable_outputs_are_one_line_errors(tmp_path):
    (tmp_path / "folder").mkdir()
    binary = tmp_path / "noise.csv"
    binary.write_bytes(bytes(range(128, 256)) * 8)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for scheme in ("kinect2", "kinect1", "jsonl", "nite"):
        assert "cannot read" in _error("map", "--source", f"{scheme}:{tmp_path / 'folder'}")
    assert "not UTF-8" in _error("map", "--source", f"kinect2:{binary}")
    assert "cannot write" in _error("map", "--source", "demo:wave", "-o", str(blocker / "out.jsonl"))
    assert "cannot write the recording" in _error("mimic", "--source", "demo:wave?duration_s=0.5",
                                                  "--record", str(blocker / "r.json"))
    assert "cannot write the video" in _error("mimic", "--source", "demo:wave?duration_s=0.5",
                                              "--video", str(blocker / "v.mp4"))
    assert {p.name for p in tmp_path.iterdir()} == {"folder", "noise.csv", "a-file"}  # nothing half-written


def test_non_finite_kinect_timestamps_are_refused(tmp_path):
    row = ",".join(["1000"] + ["0.1,0.2,2.0,2"] * 25) + ","
    csv = tmp_path / "k.csv"
    csv.write_text(row + "\n" + row.replace("1000", "nan", 1) + "\n")
    assert "k.csv: line 2: timestamp nan is not a finite number" in _error("map", "--source", f"kinect2:{csv}")


def test_a_file_of_untracked_frames_maps_to_the_rest_pose(tmp_path):
    lines = tmp_path / "one.jsonl"
    lines.write_text('{"t_s": 0, "joints": {"HEAD": [0, 1, 2]}}\n{"t_s": 0.1, "joints": {}}\n')
    rows = _rows(_run("map", "--source", f"jsonl:{lines}").output)
    assert [r["tracked"] for r in rows] == [False, False]
    _check_limits(rows)


def test_hostile_json_lines_and_demo_options_are_refused(tmp_path):
    deep = tmp_path / "deep.jsonl"
    deep.write_text("[" * 100000 + "\n")
    assert "nested too deeply" in _error("map", "--source", f"jsonl:{deep}")
    scalar = tmp_path / "conf.jsonl"
    scalar.write_text(json.dumps({"t_s": 0, "positions_m": [[0.1, 0.2, 2.0]] * 15, "position_confidence": 5}) + "\n")
    assert "position_confidence has shape ()" in _error("map", "--source", f"jsonl:{scalar}")
    assert "more than 5,000,000 frames" in _error("map", "--source", "demo:wave?duration_s=1e9")
    for option in ("fps=inf", "noise_m=-1", "spike_rate=2"):
        _error("map", "--source", f"demo:wave?{option}")


def test_pose_thresholds_must_be_distances():
    for value in ("nan", "-0.1", "inf", "2"):
        assert "must be a distance in [0, 1]" in _error("pose", "--source", "demo:t-pose",
                                                         "--threshold", f"Error_Head={value}")


def test_map_to_a_closed_or_full_standard_output(tmp_path):
    import os
    import subprocess
    import sys

    cmd = [sys.executable, "-c", "from narrob_agent.cli import main; main()",
           "map", "--source", "demo:wave?duration_s=60"]
    # The reader stops after one line (``| head -1``): no traceback, exit 0.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0 and json.loads(first)["tracked"] in (True, False)
    assert "Traceback" not in err
    if not os.path.exists("/dev/full"):
        return
    with open("/dev/full", "w") as full:
        done = subprocess.run(cmd, stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.startswith("error: standard output: cannot write")


def test_filter_window_is_bounded():
    for k in ("0", "301", "100000"):
        assert "k must be 1 to 300 samples" in _error("map", "--source", "demo:wave", "--filter-k", k)
    assert _run("map", "--source", "demo:wave", "--filter-k", "300").exit_code == 0
