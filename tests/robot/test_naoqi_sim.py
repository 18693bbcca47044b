"""End to end over NAOqi's real wire protocol: `narrob naoqi-sim` on a loopback port, driven by our
NAOqi backend, by `narrob` commands with --robot, and by a plain NAOqi client script."""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from datetime import datetime, timedelta
from pathlib import Path

import pytest

qi = pytest.importorskip("qi", reason="libqi's Python binding (pip install qi) runs these tests")

from narrob_agent.errors import NarrobError
from narrob_agent.robot.naoqi import ConnectionLost, NaoqiRobot

REPO = Path(__file__).resolve().parents[2]
NARROB = [sys.executable, "-m", "narrob_agent"]
START_TIMEOUT_S = 120.0  # a loaded 2-core machine imports MuJoCo slowly


class Sim:
    """A `narrob naoqi-sim --port 0` process; its URL; stopped (and reaped) by :meth:`stop`."""

    def __init__(self, tmp: Path, *extra: str):
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen([*NARROB, "naoqi-sim", "--port", "0", "--kb", str(tmp / "kb"), *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                     cwd=tmp)
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        deadline = time.monotonic() + START_TIMEOUT_S
        self.url = None
        while self.url is None:
            try:
                line = self.lines.get(timeout=max(0.1, deadline - time.monotonic()))
            except queue.Empty:
                self.stop()
                raise AssertionError(f"naoqi-sim did not start: {''.join(self.output)}") from None
            match = re.search(r"listening on (tcp://\S+)", line)
            if match:
                self.url = match.group(1)
            elif self.proc.poll() is not None and self.lines.empty():
                raise AssertionError(f"naoqi-sim exited: {''.join(self.output)}")
        self.session = qi.Session()
        self.session.connect(self.url)
        self.inspect = self.session.service("NarrobSim")

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)

    def service(self, name: str):
        return self.session.service(name)

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        return "".join(self.output)


def _annotated(sentences):
    """SentenceAnnotations as the annotator makes them: (text, mood, weight, gesture, trigger word)."""
    from narrob_agent.narrate.doc import GestureTag, Mood, Sentence, SentenceAnnotation, Token

    out, offset = [], 0
    for index, (text, mood, weight, gesture, trigger) in enumerate(sentences):
        tokens, pos = [], 0
        for i, word in enumerate(text.split()):
            start = text.index(word, pos)
            pos = start + len(word)
            tokens.append(Token(i, word, word.lower(), "X", -1 if i == 0 else 0, "dep", offset + start, offset + pos))
        tags = ()
        if gesture:
            k = next(t.i for t in tokens if t.text.strip(",.").lower() == trigger)
            tags = (GestureTag(gesture, k, trigger, 1.0, "label"),)
        out.append(SentenceAnnotation(index, Sentence(text, offset, offset + len(text), tuple(tokens)), tags,
                                      Mood(mood, weight)))
        offset += len(text) + 1
    return out


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    server = Sim(tmp_path_factory.mktemp("naoqi-sim"))
    try:
        yield server
    finally:
        server.stop()


def _recording(path: Path) -> Path:
    from narrob_agent.gestures.records import Mode0Frame, Recording, save_recording

    start = datetime(2026, 1, 1)
    frames = []
    for k in range(31):  # one second: the right arm rises, the head turns a little
        s = k / 30
        frames.append(Mode0Frame(start + timedelta(seconds=s), (1.56, 0.14, -1.22, -0.52, 0.0),
                                 (1.56 - 1.2 * s, -0.14 - 0.3 * s, 1.22, 0.52 + 0.4 * s, 0.0), (0.3 * s, -0.1)))
    save_recording(Recording(tuple(frames), 0, False, "test", {}), path)
    return path


def test_connecting_and_reading_move_nothing(sim):
    before = sim.inspect.motionCalls()
    autonomy = sim.inspect.autonomy()
    with NaoqiRobot(sim.url) as robot:
        angles = robot.angles()
        assert set(angles) == set(robot.joint_names)
        robot.base_pose()
        robot.step(0.05)
    assert sim.inspect.motionCalls() == before
    assert sim.inspect.autonomy() == autonomy


def test_angles_read_back_through_almotion_match_what_was_sent(sim):
    motion = sim.service("ALMotion")
    with NaoqiRobot(sim.url, max_speed=1.0) as robot:
        sent = {"HeadYaw": 0.4, "HeadPitch": 0.1, "LShoulderPitch": 0.5, "LElbowRoll": -1.0}
        robot.set_pose(sent)
        robot.step(1.0)
        # the command (useSensors=False) reaches the targets exactly, the joints within 0.02 rad
        commanded = dict(zip(sent, motion.getAngles(list(sent), False)))
        assert commanded == pytest.approx(sent, abs=1e-9)
        measured = robot.angles(list(sent))
        assert measured == pytest.approx(sent, abs=0.02)
        robot.set_targets("HeadYaw", [9.0])  # beyond the limit: clamped, as in the simulation
        robot.step(1.5)
        assert motion.getAngles("HeadYaw", False)[0] == pytest.approx(2.08567)
        with pytest.raises(NarrobError, match="not a finite"):
            robot.set_targets("HeadYaw", [float("nan")])


def test_the_speed_cap_holds_by_default(sim):
    motion = sim.service("ALMotion")
    with NaoqiRobot(sim.url) as robot:  # 0.2 of the top speed (HeadYaw 7.34 rad/s)
        robot.set_targets("HeadYaw", [0.0])
        robot.step(0.8)
        start = robot.angles("HeadYaw")["HeadYaw"]
        robot.set_targets("HeadYaw", [start + 1.0])
        t0 = time.monotonic()
        robot.step(0.25)
        moved = motion.getAngles("HeadYaw", True)[0] - start
        elapsed = time.monotonic() - t0
        assert 0.0 < moved <= 0.2 * 7.34 * elapsed + 0.05


def test_playback_through_naoqi_ends_on_the_recording(sim, tmp_path):
    rec = _recording(tmp_path / "raise.json")
    proc = subprocess.run([*NARROB, "playback", str(rec), "--robot", f"naoqi:{sim.url}", "--max-speed", "1"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "played 31 frames" in proc.stdout
    error = float(re.search(r"final error ([\d.]+) rad", proc.stdout).group(1))
    assert error < 0.05
    arm = sim.service("ALMotion").getAngles("RArm", True)
    assert arm == pytest.approx([1.56 - 1.2, -0.44, 1.22, 0.92, 0.0], abs=0.05)


def test_mimic_demo_wave_with_autonomy_off_meanwhile_and_restored(sim, tmp_path):
    from narrob_agent.gestures import mimic

    seen = []
    with NaoqiRobot(sim.url, max_speed=1.0) as robot:
        result = mimic("demo:wave", robot, record=tmp_path / "wave.json",
                       on_frame=lambda r, t: seen.append(sim.inspect.autonomy()) if not seen else None)
        last = result.commands_rad[-1]
        final = robot.angles()
    assert result.frames_sent == result.frames_read > 30
    assert seen[0]["basicAwareness"] is False and seen[0]["abilities"]["BackgroundMovement"] is False
    restored = sim.inspect.autonomy()
    assert restored["basicAwareness"] is True and restored["abilities"]["BackgroundMovement"] is True
    from narrob_agent.gestures.records import RECORD_JOINTS

    assert [final[n] for n in RECORD_JOINTS] == pytest.approx(last.tolist(), abs=0.05)


def test_eye_colours(sim):
    with NaoqiRobot(sim.url) as robot:
        robot.set_led("eyes", (1.0, 0.5, 0.0))
        robot.set_led("shoulders", (0.0, 0.0, 1.0))
        with pytest.raises(NarrobError, match="0, 1"):
            robot.set_led("eyes", (255, 0, 0))
    assert sim.inspect.ledColor("FaceLeds") == pytest.approx([1.0, 0.5, 0.0])
    assert sim.inspect.ledColor("ChestLeds") == pytest.approx([0.0, 0.0, 1.0])


def test_annotated_naoqi_text_through_alanimatedspeech(sim):
    """`narrob annotate --format naoqi` lines said by the simulator's ALAnimatedSpeech, as a NAOqi
    script would send them (stories themselves go through the storyteller: below)."""
    from narrob_agent.narrate.formats import to_naoqi

    annotations = _annotated([
        ("Hello, said the little girl to the wolf.", "joy", 0.6, "WaveGesture", "hello"),
        ("She was so sad that she cried all night.", "sadness", 0.7, None, None)])
    gestures = {"WaveGesture"}
    assert "^start(narrob/WaveGesture) Hello," in to_naoqi(annotations)  # what a real Pepper is sent
    wave = "animations/Stand/Gestures/Hey_1"
    heard_before = len(sim.inspect.spoken())
    elbow = []
    sampler_done = threading.Event()
    motion = sim.service("ALMotion")

    def sample() -> None:
        while not sampler_done.is_set():
            elbow.append(motion.getAngles("RShoulderRoll", True)[0])
            time.sleep(0.05)

    thread = threading.Thread(target=sample)
    with NaoqiRobot(sim.url, max_speed=1.0) as robot:
        thread.start()
        t0 = time.monotonic()
        lines = to_naoqi(annotations, animations={g: wave for g in gestures}).splitlines()
        for line in lines:
            robot.say(line, animated=True)
        elapsed = time.monotonic() - t0
        sampler_done.set()
        thread.join()
    assert len(lines) == len(annotations) == 2
    spoken = sim.inspect.spoken()[heard_before:]
    assert spoken[0].startswith("Hello") and "cried all night" in spoken[-1]
    assert not any("\\" in s or "^" in s for s in spoken)  # tags and instructions are not said
    assert min(elbow) < -0.8  # the wave's arm went out while the story was told (rest: -0.14)
    assert elapsed > 3.0  # say returns when the speech (and the waited-for animation) would end


def test_voice_for_the_storyteller(sim):
    with NaoqiRobot(sim.url) as robot:
        voice = robot.voice()
        assert voice.available
        t0 = time.monotonic()
        voice.speak("Once upon a time \\rspd=400\\ there ^run(x) was a king.", rate_wpm=300, pitch=60)
        fast = time.monotonic() - t0
    said = sim.inspect.spoken()[-1]
    assert said == "Once upon a time rspd=400 there run(x) was a king."
    assert fast < 3.0  # 10 words at 300 words a minute


def test_a_story_told_by_the_storyteller_reaches_the_robot_within_its_speed_cap(sim, tmp_path):
    """The storyteller on NAOqi (``narrob tell --robot naoqi:URL``): the body language, the bow's
    hip (from its recording) and the eyes reach the robot, every command is one the robot can
    follow at its speed cap, the voice is timed before the story (no waiting for it), and a
    quotation and its tag are said as one utterance."""
    import numpy as np

    from narrob_agent.narrate import Annotator
    from narrob_agent.narrate.sequencer import GestureCue
    from narrob_agent.narrate.storyteller import Storyteller
    from narrob_agent.ontology import open_kb
    from narrob_agent.robot.joints import JOINT_NAMES, VELOCITY_LIMITS

    kb = open_kb(tmp_path / "kb")
    text = "The Bow\n\nThe prince bowed low to the old king.\n\n'Oh, very badly indeed!' she replied."
    limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    sent: list[np.ndarray] = []

    class Watched(NaoqiRobot):
        def set_targets(self, names, angles):
            if tuple(names) == JOINT_NAMES:
                sent.append(np.array(angles, dtype=float))
            super().set_targets(names, angles)

    motion, leds, clock = sim.service("ALMotion"), sim.service("ALLeds"), sim.inspect
    samples, colours = [], set()
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            before = clock.robotTime()
            angles = motion.getAngles(list(JOINT_NAMES), True)
            if clock.robotTime() - before < 0.011:
                samples.append((before, np.array(angles)))
            colours.add(tuple(round(c, 2) for c in leds.getIntensity("FaceLeds")))
            time.sleep(0.1)

    heard_before = len(sim.inspect.spoken())
    with Watched(sim.url, max_speed=0.5) as robot:
        teller = Storyteller(robot, Annotator(kb.labels()), voice=robot.voice(), recordings=kb, fps=25.0)
        prepared = teller.prepare(text)
        assert "BowGesture" in {c.gesture for c in prepared.timeline.of(GestureCue)}
        thread = threading.Thread(target=sample)
        thread.start()
        t0 = time.monotonic()
        teller.tell(prepared)
        assert teller.wait(60) and teller.state == "finished"
        told_s = time.monotonic() - t0
        done.set()
        thread.join()
        robot.rest()
    # Commands: each frame's step is within the robot's cap (0.5 of the top speeds).
    steps = np.abs(np.diff(np.array(sent), axis=0)) * 25.0 / limits
    assert steps.max() <= 0.5 + 1e-6
    # What the robot did: within the cap (sampled every 0.1 s on the simulator's 10 ms clock), the hip bent.
    times = np.array([t for t, _ in samples])
    angles = np.array([a for _, a in samples])
    speeds = np.abs(np.diff(angles, axis=0)) / np.maximum(np.diff(times), 1e-3)[:, None] / limits
    assert speeds.max() <= 0.5 * 1.25
    assert angles[:, JOINT_NAMES.index("HipPitch")].min() < -0.3
    assert np.ptp(angles[:, JOINT_NAMES.index("HipRoll")]) > 0.005  # the sway
    assert len(colours) >= 4  # the eyes fade between moods and blink
    spoken = sim.inspect.spoken()[heard_before:]
    assert "'Oh, very badly indeed!' she replied." in spoken
    assert told_s < prepared.timeline.duration_s + 2.0  # not held waiting for the voice


def test_documented_api_client_script_drives_the_simulator(sim):
    proc = subprocess.run([sys.executable, str(REPO / "examples" / "naoqi_client.py"), "--url", sim.url],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "RElbowRoll: sent 1.350 rad" in proc.stdout
    measured = float(re.search(r"RElbowRoll: sent 1\.350 rad, measured ([-\d.]+)", proc.stdout).group(1))
    assert measured == pytest.approx(1.35, abs=0.05)
    assert "awake after rest: False" in proc.stdout
    assert sim.inspect.ledColor("FaceLeds") == pytest.approx([0.0, 1.0, 0.0])
    assert "Hello, I am Pepper." in sim.inspect.spoken()
    # the next test's robot must wake it: the backend does so at its first motion
    with NaoqiRobot(sim.url) as robot:
        robot.set_targets("HeadYaw", [0.0])
    assert sim.service("ALMotion").robotIsWakeUp()


def test_doctor_reports_qi_and_whether_a_url_answers(sim):
    # `narrob doctor --robot URL` runs these two beside its other checks (slow ones: WordNet, spaCy)
    from narrob_agent.doctor import check_qi, check_robot

    assert re.match(r"qi 3\.\d", check_qi())
    before = sim.inspect.motionCalls()
    report = check_robot(f"naoqi:{sim.url}")
    assert report.startswith(f"{sim.url} answers: ALMotion, ALLeds, ALTextToSpeech, ALAnimatedSpeech")
    assert sim.inspect.motionCalls() == before
    with pytest.raises(NarrobError, match="cannot reach the robot at tcp://127.0.0.1:9"):
        check_robot("tcp://127.0.0.1:9")


def test_ctrl_c_sends_the_robot_to_rest(sim, tmp_path):
    rec = _recording(tmp_path / "raise.json")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    calls = len(sim.inspect.motionCalls())
    proc = subprocess.Popen([*NARROB, "playback", str(rec), "--robot", f"naoqi:{sim.url}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        while sim.inspect.motionCalls()[calls:].count("setAngles") < 6 and time.monotonic() < deadline:
            time.sleep(0.02)
        before = len(sim.inspect.motionCalls())
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 130
    assert "robot sent to rest" in err
    assert "rest" in sim.inspect.motionCalls()[before:]
    assert not sim.service("ALMotion").robotIsWakeUp()


def test_a_lost_connection_stops_and_says_so_in_one_line(tmp_path):
    lonely = Sim(tmp_path)
    try:
        robot = NaoqiRobot(lonely.url, timeout_s=3.0)
        robot.set_targets("HeadYaw", [0.2])
        lonely.proc.kill()
        lonely.proc.wait(10)
        with pytest.raises(ConnectionLost) as info:
            for _ in range(100):
                robot.step(0.05)
                robot.set_targets("HeadYaw", [0.3])
        message = str(info.value)
        assert "lost the connection" in message and "\n" not in message
        robot.close()  # closing after the loss does not hang or raise
    finally:
        lonely.stop()


def test_unreachable_robot_is_one_line():
    with pytest.raises(NarrobError, match="cannot reach the robot at tcp://127.0.0.1:9"):
        NaoqiRobot("tcp://127.0.0.1:9", timeout_s=2.0)
    proc = subprocess.run([*NARROB, "mimic", "--source", "demo:wave", "--robot", "naoqi:tcp://127.0.0.1:9"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: cannot reach the robot")


@pytest.mark.parametrize("spec", ["naoqi:http://x", "naoqi:tcp://host:notaport", "pepper"])
def test_bad_robot_specs(spec):
    from narrob_agent.robot import open_robot

    with pytest.raises(NarrobError, match="tcp://HOST:PORT"):
        open_robot(spec)


def test_video_of_a_naoqi_robot_is_refused_with_where_to_get_one(sim):
    proc = subprocess.run([*NARROB, "mimic", "--source", "demo:wave", "--robot", f"naoqi:{sim.url}",
                           "--video", "x.mp4"], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2 and "naoqi-sim --video" in proc.stderr


def test_simulator_video(tmp_path):
    video = tmp_path / "sim.mp4"
    server = Sim(tmp_path, "--video", str(video))
    try:
        server.service("ALMotion").angleInterpolation("HeadYaw", [0.5], [0.5], True)
    finally:
        out = server.stop()
    assert server.proc.returncode == 0, out
    assert video.exists() and video.stat().st_size > 1000
    assert "NAOqi simulator stopped" in out


def test_robot_demo_plays_live_through_naoqi(sim):
    calls = len(sim.inspect.motionCalls())
    proc = subprocess.run([*NARROB, "robot", "demo", "--robot", f"naoqi:{sim.url}", "--max-speed", "1"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "played the demo" in proc.stdout
    made = sim.inspect.motionCalls()[calls:]
    assert "moveToward" in made and made.count("setAngles") >= 5
    assert sim.inspect.ledColor("FaceLeds") == pytest.approx([0.2, 0.45, 1.0])  # the demo ends blue
