"""Issue 16: hostile and careless input. One test per finding, each with the real command in
a subprocess where a user would meet it. Endless inputs are bounded generators behind a
named pipe (never /dev/zero), full disks a 2 MB tmpfs (skipped where it cannot be mounted).
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from narrob_agent.gestures.demo import performer_frames
from narrob_agent.gestures.sources import KINECT1_JOINTS, KINECT2_JOINTS, frame_to_json

NARROB = [sys.executable, "-m", "narrob_agent"]
ENV = {**os.environ, "MUJOCO_GL": "egl"}


def narrob(*args, env=None, timeout=120, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([*NARROB, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env={**ENV, **(env or {})}, **kwargs)


def one_line_error(result: subprocess.CompletedProcess) -> str:
    """The run failed with exit 2 and one ``error:`` line (no traceback); returns it."""
    assert result.returncode == 2, (result.returncode, result.stderr[-800:])
    assert "Traceback" not in result.stderr, result.stderr[-800:]
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr[-800:]
    return errors[0]


class EndlessPipe:
    """A named pipe fed ``chunk`` again and again (up to ``cap`` bytes, ``delay`` s apart) by a
    thread, until the reader goes away: an endless input, bounded so a broken fix cannot hang."""

    def __init__(self, folder: Path, chunk: bytes = b"\0" * 65536, cap: int = 64 << 20, delay: float = 0.0,
                 name: str = "endless"):
        self.path = folder / name
        os.mkfifo(self.path)
        self.chunk, self.cap, self.delay = chunk, cap, delay
        self.sent = 0
        self.thread = threading.Thread(target=self._feed, daemon=True)
        self.thread.start()

    def _feed(self) -> None:
        try:
            with open(self.path, "wb", buffering=0) as pipe:
                while self.sent < self.cap:
                    pipe.write(self.chunk)
                    self.sent += len(self.chunk)
                    if self.delay:
                        time.sleep(self.delay)
        except (BrokenPipeError, OSError):
            pass

    def stop(self) -> None:
        if self.thread.is_alive():  # nobody opened it: open it ourselves so the writer returns
            try:
                fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
                os.close(fd)
            except OSError:
                pass
        self.thread.join(5)


def _wave(n: int = 30):
    return list(performer_frames("wave", duration_s=n / 30))


def _recording(tmp_path: Path) -> Path:
    from narrob_agent.gestures import Recording, save_recording

    rec = Recording.from_angles(np.arange(10) / 30.0, {"HeadYaw": np.linspace(0, 0.3, 10)})
    return save_recording(rec, tmp_path / "a.json")


def _kinect_text(frames, joints, times, sep=" ") -> str:
    rows = []
    for t, f in zip(times, frames):
        values = [t]
        for j in range(len(joints)):
            values += list(f.positions_m[j % 15]) + [2]
        rows.append(sep.join(str(v) for v in values))
    return "\n".join(rows) + "\n"


# ---------------------------------------------------------------------------------------
# 1. Endless or huge inputs: bounded, and Ctrl-C honoured


@pytest.mark.parametrize("command", ["playback", "compare", "kb add", "pose --pose"])
def test_an_endless_recording_is_refused_at_its_size_limit(tmp_path, command):
    pipe = EndlessPipe(tmp_path)
    good = _recording(tmp_path)
    args = {"playback": ["playback", pipe.path], "compare": ["compare", pipe.path, good],
            "kb add": ["kb", "--kb", tmp_path / "kb", "add", pipe.path, "--label", "z"],
            "pose --pose": ["pose", "--source", "demo:t-pose", "--pose", pipe.path]}[command]
    try:
        result = narrob(*args, env={"NARROB_MAX_RECORDING_BYTES": "1M"}, timeout=90)
    finally:
        pipe.stop()
    assert "more than 1,048,576 bytes" in one_line_error(result)
    assert pipe.sent < 8 << 20  # it stopped reading soon after the limit


@pytest.mark.parametrize("scheme", ["kinect1", "kinect2", "jsonl"])
def test_an_endless_skeleton_stream_is_refused_by_its_line_limit(tmp_path, scheme):
    pipe = EndlessPipe(tmp_path)
    try:
        result = narrob("map", "--source", f"{scheme}:{pipe.path}", "-o", tmp_path / "out.jsonl", timeout=60)
    finally:
        pipe.stop()
    assert "line 1: longer than 1,048,576 bytes" in one_line_error(result)
    assert not (tmp_path / "out.jsonl").exists()


def test_an_endless_dialogue_script_is_refused_at_its_size_limit(tmp_path):
    pipe = EndlessPipe(tmp_path, chunk=b"U: hello\n" * 1000, name="endless.txt")
    try:
        result = narrob("dialogue", "run", pipe.path, "--no-robot", env={"NARROB_MAX_SCRIPT_BYTES": "256K"})
    finally:
        pipe.stop()
    assert "more than 262,144 bytes" in one_line_error(result)


@pytest.mark.parametrize("what", ["stream", "bounded read"])
def test_ctrl_c_stops_an_endless_input_within_a_second(tmp_path, what):
    if what == "stream":  # valid frames for ever: mapped frame by frame until interrupted
        line = (frame_to_json(_wave(1)[0]) + "\n").encode()
        pipe = EndlessPipe(tmp_path, chunk=line, cap=200 * len(line) * 60, delay=1 / 200)
        args = ["map", "--source", f"jsonl:{pipe.path}"]
    else:  # a recording without end, a limit far away: read in chunks until interrupted
        pipe = EndlessPipe(tmp_path, chunk=b" " * 65536, cap=1 << 30, delay=0.002)
        args = ["playback", pipe.path]
    proc = subprocess.Popen([*NARROB, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**ENV, "NARROB_MAX_RECORDING_BYTES": "100G"})
    try:
        deadline = time.monotonic() + 60
        while pipe.sent < 2 << 20 if what != "stream" else pipe.sent < 50 * len(line):
            assert time.monotonic() < deadline and proc.poll() is None, "the command did not start reading"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
        proc.wait(timeout=10)
        waited = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
        pipe.stop()
    err = proc.stderr.read().decode()
    assert proc.returncode == 130 and "Traceback" not in err, err[-500:]
    assert waited < 1.0


# ---------------------------------------------------------------------------------------
# 2. Failed writes: an error, and the old file kept


@pytest.fixture
def full_disk(tmp_path):
    """A 2 MB tmpfs filled to the last byte but for ``old.mp4`` (skipped where mounting fails)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here ({made.stderr.decode().strip() or made.returncode})")
    try:
        (mount / "old.mp4").write_bytes(b"an old video" * 1000)
        fd = os.open(mount / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while True:
                os.write(fd, b"\0" * 4096)
        except OSError:
            pass
        finally:
            os.close(fd)
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_a_video_on_a_full_disk_is_an_error_and_keeps_the_old_file(full_disk):
    old = (full_disk / "old.mp4").read_bytes()
    result = narrob("robot", "demo", "--video", full_disk / "old.mp4", "--size", "160x120", "--fps", "10")
    assert "no space left on device" in one_line_error(result).lower() or "could not be finished" in result.stderr
    assert (full_disk / "old.mp4").read_bytes() == old
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler", "old.mp4"]  # no stray temporary file


def test_mimic_record_with_an_input_error_leaves_the_old_recording(tmp_path):
    from narrob_agent.gestures import load_recording

    old = _recording(tmp_path).read_bytes()
    lines = [frame_to_json(f) for f in _wave(120)]
    lines[89] = '{"t_s": "soon"}'  # line 90
    (tmp_path / "take.jsonl").write_text("\n".join(lines) + "\n")
    result = narrob("mimic", "--source", f"jsonl:{tmp_path / 'take.jsonl'}", "--record", tmp_path / "a.json")
    message = one_line_error(result)
    assert "line 90" in message and "left as it was" in message
    assert (tmp_path / "a.json").read_bytes() == old
    partial = load_recording(tmp_path / "a.partial.json")  # the frames before the error are not lost
    assert partial.frame_count == 89


# ---------------------------------------------------------------------------------------
# 3. Outputs: streams are written to, never replaced; links are followed


class FifoReader:
    def __init__(self, path: Path):
        self.path, self.data = path, b""
        os.mkfifo(path)
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        with open(self.path, "rb") as pipe:
            self.data = pipe.read()


@pytest.mark.parametrize("command", ["map -o", "kb export -o", "mimic --record", "pose --record",
                                     "robot show --png", "robot demo --video"])
def test_an_output_that_is_a_fifo_is_streamed_to_not_replaced(tmp_path, command):
    out = tmp_path / "out"
    reader = FifoReader(out)
    args = {"map -o": ["map", "--source", "demo:wave", "-o", out],
            "kb export -o": ["kb", "--kb", tmp_path / "kb", "export", "--ttl", "-o", out],
            "mimic --record": ["mimic", "--source", "demo:wave", "--record", out],
            "pose --record": ["pose", "--source", "demo:t-pose", "--record", out],
            "robot show --png": ["robot", "show", "--png", out, "--size", "64x48"],
            "robot demo --video": ["robot", "demo", "--video", out, "--size", "64x48", "--fps", "5"]}[command]
    result = narrob(*args)
    reader.thread.join(30)
    assert result.returncode == 0, result.stderr[-800:]
    assert stat.S_ISFIFO(os.lstat(out).st_mode)
    assert len(reader.data) > 100


def test_an_output_that_is_a_symlink_is_followed(tmp_path):
    (tmp_path / "real").mkdir()
    link = tmp_path / "angles.jsonl"
    link.symlink_to(tmp_path / "real" / "angles.jsonl")
    for _ in range(2):  # created through the link, then replaced through it
        result = narrob("map", "--source", "demo:wave", "-o", link)
        assert result.returncode == 0, result.stderr
    assert link.is_symlink() and len((tmp_path / "real" / "angles.jsonl").read_text().splitlines()) == 120
    loop = tmp_path / "loop.jsonl"
    loop.symlink_to(loop)
    assert "symbolic link" in one_line_error(narrob("map", "--source", "demo:wave", "-o", loop))


def test_dash_is_standard_output(tmp_path):
    result = narrob("map", "--source", "demo:wave", "-o", "-", cwd=tmp_path)
    assert len(result.stdout.splitlines()) == 120 and not (tmp_path / "-").exists()


# ---------------------------------------------------------------------------------------
# 4. Concurrent use: no turn lost


def test_two_say_processes_on_one_session_lose_no_turn(tmp_path):
    kb = tmp_path / "kb"
    assert narrob("say", "--kb", kb, "--no-robot", "--session", "s", "hello").returncode == 0
    procs = [subprocess.Popen([*NARROB, "say", "--kb", str(kb), "--no-robot", "--session", "s"],
                              stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV)
             for _ in range(2)]
    for who, proc in zip("ab", procs):
        proc.stdin.write("".join(f"my name is {who}{i}\n" for i in range(40)).encode())
        proc.stdin.close()
    for proc in procs:
        assert proc.wait(timeout=120) == 0, proc.stderr.read().decode()[-500:]
    said = {json.loads(line).get("text") for line in (kb / "sessions" / "s.jsonl").read_text().splitlines()[1:]}
    assert {f"my name is {w}{i}" for w in "ab" for i in range(40)} <= said


def _writer(folder: str, who: str, turns: int) -> None:
    from narrob_agent.dialogue.events import SessionStore, UserSaid, compact

    store = SessionStore(folder)
    events = store.load("s")
    for i in range(turns):
        events.append(UserSaid(f"{who}{i}"))
        if len(events) > 30:  # compacting often: a rewrite must keep the other's lines
            events[:] = compact(events, history=1000)
        store.save("s", events)


def test_session_log_compaction_keeps_another_process_s_turns(tmp_path):
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), who, 150)) for who in "ab"]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
        assert p.exitcode == 0
    from narrob_agent.dialogue.events import SessionStore

    said = {e.text for e in SessionStore(tmp_path).load("s") if e.kind == "UserSaid"}
    assert {f"{w}{i}" for w in "ab" for i in range(150)} <= said


def test_a_session_log_that_is_a_symlink_is_not_written_through(tmp_path):
    from narrob_agent.dialogue.events import SessionStore, UserSaid
    from narrob_agent.errors import NarrobError

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "s.jsonl").symlink_to(victim)
    store = SessionStore(tmp_path)
    with pytest.raises(NarrobError, match="symbolic link"):
        store.save("s", [UserSaid("hi")])
    with pytest.raises(NarrobError, match="symbolic link"):
        store.load("s")
    assert victim.read_text() == "precious\n"


def test_a_session_log_deleted_or_replaced_between_turns_loses_no_turn(tmp_path):
    from narrob_agent.dialogue.events import SessionStore, UserSaid
    from narrob_agent.errors import NarrobError

    store = SessionStore(tmp_path)  # keeps the log open between saves
    events = [UserSaid("one")]
    store.save("s", events)
    (tmp_path / "s.jsonl").unlink()  # someone clears the log while the session goes on
    events.append(UserSaid("two"))
    store.save("s", events)
    assert [e.text for e in SessionStore(tmp_path).load("s")] == ["one", "two"]
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "s.jsonl").unlink()
    (tmp_path / "s.jsonl").symlink_to(victim)
    events.append(UserSaid("three"))
    with pytest.raises(NarrobError, match="symbolic link"):
        store.save("s", events)
    assert victim.read_text() == "precious\n"


def test_more_sessions_than_the_store_keeps_open_are_all_saved(tmp_path):
    from narrob_agent.dialogue import events as ev

    store = ev.SessionStore(tmp_path)
    logs = {f"s{k}": [] for k in range(ev.OPEN_SESSIONS + 6)}
    for turn in range(3):
        for name, log in logs.items():
            log.append(ev.UserSaid(f"{name} {turn}"))
            store.save(name, log)
    store.close()
    fresh = ev.SessionStore(tmp_path)
    assert all([e.text for e in fresh.load(name)] == [f"{name} {t}" for t in range(3)] for name in logs)


# ---------------------------------------------------------------------------------------
# 5. Timestamps checked at the source (and 15.2: the unit)


@pytest.mark.parametrize("scheme", ["kinect1", "kinect2", "jsonl"])
def test_backwards_and_repeated_timestamps_are_repaired_and_reported(tmp_path, scheme):
    frames = _wave(40)
    times = list(range(40))
    times[10] = times[9]          # a repeat
    times[20] = times[15]         # a step back
    path = tmp_path / f"take.{scheme}"
    if scheme == "jsonl":
        text = "\n".join(json.dumps({**json.loads(frame_to_json(f)), "t_s": t / 30}) for f, t in zip(frames, times))
        path.write_text(text + "\n")
    elif scheme == "kinect1":
        path.write_text(_kinect_text(frames, KINECT1_JOINTS, [1000 + 33 * t for t in times]))
    else:
        path.write_text(_kinect_text(frames, KINECT2_JOINTS, [10 ** 10 + 333333 * t for t in times], ","))
    result = narrob("map", "--source", f"{scheme}:{path}")
    assert result.returncode == 0, result.stderr
    t = [json.loads(line)["t_s"] for line in result.stdout.splitlines()]
    assert len(t) == 38 and np.all(np.diff(t) > 0)
    assert "timestamps repaired: 2 frames dropped" in result.stderr
    # mimic records what playback accepts (it refused "AbsTime goes back in time")
    record = narrob("mimic", "--source", f"{scheme}:{path}", "--record", tmp_path / "r.json")
    assert record.returncode == 0, record.stderr
    assert narrob("playback", tmp_path / "r.json").returncode == 0


def test_a_huge_timestamp_never_prints_inf(tmp_path):
    lines = [json.loads(frame_to_json(f)) for f in _wave(10)]
    lines[4]["t_s"] = 1e308
    (tmp_path / "f.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    result = narrob("map", "--source", f"jsonl:{tmp_path / 'f.jsonl'}")
    assert result.returncode == 0 and "inf" not in result.stdout.lower()
    t = [json.loads(line, parse_constant=lambda c: pytest.fail(c))["t_s"] for line in result.stdout.splitlines()]
    assert np.all(np.isfinite(t)) and np.all(np.diff(t) > 0) and max(t) < 1
    assert "clock jump" in result.stderr


def test_kinect1_microsecond_timestamps_are_recognised_and_the_unit_can_be_given(tmp_path):
    frames = _wave(60)
    path = tmp_path / "msrc.txt"
    path.write_text(_kinect_text(frames, KINECT1_JOINTS, [5_000_000 + 33_000 * i for i in range(60)]))
    result = narrob("map", "--source", f"kinect1:{path}")
    t = [json.loads(line)["t_s"] for line in result.stdout.splitlines()]
    assert t[1] == pytest.approx(0.033) and t[-1] == pytest.approx(59 * 0.033)
    assert "microseconds" in result.stderr
    given = narrob("map", "--source", f"kinect1:{path}?time_unit=ms")
    assert json.loads(given.stdout.splitlines()[1])["t_s"] == pytest.approx(33.0)
    assert "bad" in one_line_error(narrob("map", "--source", f"kinect1:{path}?time_unit=bad"))


def test_a_gap_in_the_frames_is_never_simulated_as_long_physics():
    from narrob_agent.gestures import mimic
    from narrob_agent.gestures.skeleton import SkeletonFrame
    from narrob_agent.robot.base import Robot

    steps = []

    class Clock(Robot):
        joint_names = ()

        def set_targets(self, names, angles):
            pass

        def angles(self, names=None):
            from narrob_agent.robot.joints import REST_POSE

            return dict(REST_POSE)

        def step(self, seconds, realtime=False):
            steps.append(seconds)

        def set_led(self, group, rgb):
            pass

        def set_base_velocity(self, *args, **kwargs):
            pass

        def render(self, *args, **kwargs):
            raise AssertionError("not rendered")

        @property
        def time(self):
            return sum(steps)

    frames = _wave(10)
    gap = [SkeletonFrame(f.t_s + (600.0 if i >= 5 else 0.0), f.positions_m, f.quaternions, f.position_confidence,
                         f.orientation_confidence) for i, f in enumerate(frames)]
    mimic(gap, Clock(), settle_s=0)
    assert max(steps) <= 0.5


# ---------------------------------------------------------------------------------------
# 6. One line instead of a traceback


def _deep(tmp_path: Path) -> Path:
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    return path


@pytest.mark.parametrize("case", ["playback deep", "compare deep", "kb add deep", "jsonl digits", "angles digits",
                                  "nite stdin closed", "say stdin closed", "binary script", "negative seed"])
def test_errors_are_one_line(tmp_path, case):
    digits = "1" * 5000
    if case.endswith("deep"):
        deep = _deep(tmp_path)
        args = {"playback deep": ["playback", deep], "compare deep": ["compare", deep, _recording(tmp_path)],
                "kb add deep": ["kb", "--kb", tmp_path / "kb", "add", deep, "--label", "deep"]}[case]
        result = narrob(*args)
    elif case == "jsonl digits":
        (tmp_path / "f.jsonl").write_text('{"t_s": ' + digits + ', "positions_m": []}\n')
        result = narrob("map", "--source", f"jsonl:{tmp_path / 'f.jsonl'}")
    elif case == "angles digits":
        result = narrob("robot", "show", "--angles", '{"HeadYaw": ' + digits + "}", "--png", tmp_path / "p.png")
    elif case == "nite stdin closed":
        result = narrob("map", "--source", "nite:-", stdin=subprocess.DEVNULL, preexec_fn=lambda: os.close(0))
    elif case == "say stdin closed":
        result = narrob("say", "--kb", tmp_path / "kb", "--no-robot", stdin=subprocess.DEVNULL,
                        preexec_fn=lambda: os.close(0))
    elif case == "binary script":
        (tmp_path / "s.txt").write_bytes(bytes(range(256)) * 4)
        result = narrob("dialogue", "run", tmp_path / "s.txt", "--no-robot")
    else:
        result = narrob("map", "--source", "demo:wave?seed=-1")
    one_line_error(result)


@pytest.mark.parametrize("args", [["map", "--source", "demo:wave"], ["kb", "export", "--ttl"]])
def test_closed_standard_output_is_an_error(tmp_path, args):
    if args[0] == "kb":
        args = ["kb", "--kb", str(tmp_path / "kb"), *args[1:]]
    result = subprocess.run([*NARROB, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV,
                            preexec_fn=lambda: os.close(1), timeout=120)
    assert result.returncode != 0 and b"standard output" in result.stderr


# ---------------------------------------------------------------------------------------
# 7. Smaller ones


def test_a_byte_order_mark_is_accepted_and_a_line_of_words_is_an_error(tmp_path):
    path = tmp_path / "k1.txt"
    path.write_bytes(b"\xef\xbb\xbf" + _kinect_text(_wave(5), KINECT1_JOINTS, [33 * i for i in range(5)]).encode())
    result = narrob("map", "--source", f"kinect1:{path}")
    assert result.returncode == 0 and len(result.stdout.splitlines()) == 5, result.stderr
    path.write_text("Once upon a time there was a Kinect\n")
    assert "line 1" in one_line_error(narrob("map", "--source", f"kinect1:{path}"))


def test_a_label_in_other_scripts_gets_no_english_lemma():
    from narrob_agent.ontology.lemmas import lemma_and_sense

    lemma, sense = lemma_and_sense("ünïcødé 日本語")
    assert lemma == "ünïcødé 日本語" and sense is None
    assert lemma_and_sense("café wave")[0] == "wave"


def test_escape_sequences_are_shown_not_obeyed(tmp_path):
    story = tmp_path / "story.txt"
    story.write_text("The king was glad.\x1b]0;owned\x07 He laughed \x1b[2J and sang.\n")
    result = narrob("annotate", story)
    assert result.returncode == 0, result.stderr[-500:]
    assert "\x1b" not in result.stdout and "\x07" not in result.stdout
    error = narrob("kb", "--kb", tmp_path / "kb", "show", "x\x1b[31mred")
    assert error.returncode == 2 and "\x1b" not in error.stderr
