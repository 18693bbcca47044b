"""A story told live, as a conversation or ``narrob tell --robot naoqi:...`` tells it, against
the same story told into a video: gestures started, gestures per sentence, and the seconds
of silent holding (a gesture still playing while the voice is idle, not counting the text's
own pauses between utterances), with joint speeds on the robot throughout.

Run: .venv/bin/python benchmarks/eval_live.py [--path video|sim|naoqi|all] [--stories N]
     [--sentences N] [--max-speed F] [--no-write]

* video: the timeline ``narrob tell --video`` plays (utterance lengths measured on espeak-ng's
  audio); the numbers are read off the timeline.
* sim: the storyteller on SimPepper on the wall clock with espeak-ng's live voice, played by
  ``_paced_player.py`` (there is no sound device here: it takes the audio at its sample rate,
  as a loudspeaker would, into a file). When the voice speaks and is idle is measured on the
  wall clock around each ``speak``; gestures from the storyteller's events.
* naoqi: ``narrob naoqi-sim`` in a child process and the storyteller on :class:`NaoqiRobot`
  with the robot's own voice (ALAnimatedSpeech), as ``narrob tell --robot naoqi:URL`` does;
  joint speeds and the eyes' colours are sampled from the robot through a second NAOqi
  session every 0.1 s (on the simulator's clock).

Writes its table into docs/benchmarks.md (section "live") unless ``--no-write``. The stories
are the three built-in ones (``--stories`` takes the first N; shared tales are too long to
tell on the wall clock here: 3 to 8 minutes each).
"""

from __future__ import annotations

import argparse
import bisect
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
from _report import REPO, machine, table, write_section

STORIES = ("StormAtGreywater", "LostKitten", "MagicShoe")
PLAYER = Path(__file__).with_name("_paced_player.py")


def _kb(tmp: Path):
    from narrob_agent.ontology import open_kb

    shutil.copytree(REPO / "kb" / "owl", tmp / "kb")
    return open_kb(tmp / "kb")


class TimedVoice:
    """A voice that notes when (perf_counter) each utterance was said."""

    def __init__(self, inner):
        self.inner = inner
        self.available = getattr(inner, "available", True)
        self.spans: list[tuple[float, float, str]] = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def speak(self, text, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self.inner.speak(text, *args, **kwargs)
        finally:
            self.spans.append((start, time.perf_counter(), text))

    def stop(self):
        return self.inner.stop()


def _measure(intervals, start: float, end: float, step: float = 0.01) -> np.ndarray:
    grid = np.arange(start, end, step)
    mask = np.zeros(len(grid), bool)
    for a, b in intervals:
        mask |= (grid >= a) & (grid < b)
    return mask


def silent_hold(voice, gestures, pauses, end: float) -> float:
    """Seconds in which a gesture plays, the voice is idle and the text has no pause.

    ``voice`` and ``gestures`` are (start, end) spans; ``pauses`` the text's own pauses
    (from the end of each utterance, as long as the timeline's gap after it)."""
    if not gestures:
        return 0.0
    start = min([g[0] for g in gestures] + [v[0] for v in voice] + [0.0])
    stop = max([end] + [g[1] for g in gestures])
    g = _measure(gestures, start, stop)
    v = _measure(voice, start, stop)
    p = _measure(pauses, start, stop)
    return float((g & ~v & ~p).sum() * 0.01)


def _gaps(timeline) -> list[float]:
    from narrob_agent.narrate.sequencer import SpeechCue

    cues = timeline.of(SpeechCue)
    return [b.start_s - (a.start_s + a.duration_s) for a, b in zip(cues, cues[1:])]


def video_row(title, annotations, kb, folder: Path) -> dict:
    """The timeline as ``narrob tell --video`` lays it out (measured utterance lengths)."""
    from narrob_agent.narrate import voice as speech
    from narrob_agent.narrate.sequencer import GestureCue, SpeechCue
    from narrob_agent.narrate.storyteller import Storyteller

    teller = Storyteller(None, recordings=kb, realtime=False)
    wavs = speech.synthesise_story(annotations, folder, teller.config) if speech.available() else None
    prepared = teller.prepare((title, ""), annotations=annotations,
                              speech_durations=[speech.wav_seconds(w) for w in wavs] if wavs else None)
    tl = prepared.timeline
    voice = [(c.start_s, c.start_s + c.duration_s) for c in tl.of(SpeechCue)]
    gestures = [(c.start_s, c.start_s + c.duration_s) for c in tl.of(GestureCue)]
    pauses = [(v[1], v[1] + gap) for v, gap in zip(voice, _gaps(tl))]
    per = Counter(c.sentence for c in tl.of(GestureCue))
    return {"path": "video", "story": title, "sentences": len(annotations), "gestures": len(gestures),
            "two_in_a_sentence": sum(1 for n in per.values() if n >= 2), "max_per_sentence": max(per.values(), default=0),
            "silent_hold_s": silent_hold(voice, gestures, pauses, tl.duration_s), "story_s": tl.duration_s,
            "word_offset_median_s": 0.0, "word_offset_max_s": 0.0,
            "timeline_s": tl.duration_s, "peak_speed_share": float("nan"), "moving_share": float("nan")}


def _tell_live(teller, prepared, voice: TimedVoice, sample=None) -> dict:
    """Tell ``prepared`` on the wall clock; the voice's spans and the gestures' spans (s from
    the story's start)."""
    from narrob_agent.narrate.sequencer import GestureCue, SpeechCue

    events: list[tuple[float, object]] = []
    teller.subscribe(lambda e: events.append((time.perf_counter(), e)))
    teller.tell(prepared)
    while not teller.wait(0.2):
        if sample is not None:
            sample()
    t0 = next(t for t, e in events if e.kind == "story_started")
    end = next(t for t, e in events if e.kind in ("finished", "stopped", "failed"))
    failed = [e.text for _t, e in events if e.kind == "failed"]
    if failed:
        raise SystemExit(f"the story failed: {failed[0]}")
    gestures, open_ = [], None
    per: Counter = Counter()
    starts = []
    for t, e in events:
        if e.kind == "gesture_started":
            open_ = t - t0
            starts.append(open_)
            per[e.index] += 1
        elif e.kind == "gesture_ended" and open_ is not None:
            gestures.append((open_, t - t0))
            open_ = None
    spans = [(a - t0, b - t0) for a, b, _text in voice.spans]
    gaps = _gaps(prepared.timeline)
    pauses = [(s[1], s[1] + gap) for s, gap in zip(spans, gaps)]
    said = len(spans) == len(prepared.timeline.of(SpeechCue))
    # Each gesture against its word as heard: the word's share of its utterance's characters
    # (the sequencer's model) of how long the voice's sound really lasted, from when it began;
    # the gesture should start lead_s before that word.
    cues = prepared.timeline.of(SpeechCue)
    lead = teller.config.lead_s
    offsets = []
    if said:
        begins = [c.start_s for c in cues]
        for cue, started in zip(prepared.timeline.of(GestureCue), starts):
            u = max(bisect.bisect_right(begins, cue.start_s + 1e-9) - 1, 0)
            share = min(max((cue.start_s + lead - cues[u].start_s) / max(cues[u].duration_s, 1e-6), 0.0), 1.0)
            # The sound ends when speak returns; it began its length before that (a player's
            # start-up is not heard), or at the call if it took longer.
            sound = max(spans[u][0], spans[u][1] - cues[u].duration_s)
            heard = sound + share * (spans[u][1] - sound)
            offsets.append(abs(started - max(heard - lead, sound)))
    return {"word_offset_median_s": float(np.median(offsets)) if offsets else float("nan"),
            "word_offset_max_s": float(np.max(offsets)) if offsets else float("nan"),
            "gestures": len(gestures), "two_in_a_sentence": sum(1 for n in per.values() if n >= 2),
            "max_per_sentence": max(per.values(), default=0),
            "silent_hold_s": silent_hold(spans, gestures, pauses, end - t0), "story_s": end - t0,
            "timeline_s": prepared.timeline.duration_s, "utterances_said": said}


def sim_row(title, annotations, kb, folder: Path) -> dict:
    from narrob_agent.narrate.storyteller import EspeakVoice, Storyteller
    from narrob_agent.narrate.voice import PEPPER_VOICE
    from narrob_agent.robot.joints import JOINT_NAMES, VELOCITY_LIMITS
    from narrob_agent.robot.sim import SimPepper

    voice = TimedVoice(EspeakVoice([sys.executable, str(PLAYER), str(folder / "voice.raw")], voice=PEPPER_VOICE))
    limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    top = [0.0]
    moving = []
    with SimPepper() as robot:
        teller = Storyteller(robot, voice=voice, recordings=kb, realtime=True, fps=25.0)
        base = teller.robot

        def on_frame(_t):
            v = np.abs(np.array([base.velocities()[n] for n in JOINT_NAMES]))
            top[0] = max(top[0], float((v / limits).max()))
            moving.append(bool((v > 0.01).any()))

        teller.on_frame = on_frame
        prepared = teller.prepare((title, ""), annotations=annotations)
        row = _tell_live(teller, prepared, voice)
    return {"path": "sim live voice", "story": title, "sentences": len(annotations), **row,
            "peak_speed_share": top[0], "moving_share": float(np.mean(moving)) if moving else 0.0}


class NaoqiSim:
    """``narrob naoqi-sim --port 0`` as a child process; its URL."""

    def __init__(self, kb_dir: Path):
        env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen([sys.executable, "-m", "narrob_agent", "naoqi-sim", "--port", "0", "--kb",
                                      str(kb_dir)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=env)
        self.url = None
        deadline = time.monotonic() + 180
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            match = re.search(r"listening on (tcp://\S+)", line)
            if match:
                self.url = match.group(1)
                break
            if time.monotonic() > deadline:
                break
        if self.url is None:
            self.close()
            raise SystemExit("naoqi-sim did not start")
        threading.Thread(target=lambda: [None for _ in self.proc.stdout], daemon=True).start()  # type: ignore[union-attr]

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def naoqi_row(title, annotations, kb, url: str, max_speed: float) -> dict:
    import qi

    from narrob_agent.narrate.storyteller import Storyteller
    from narrob_agent.robot.joints import JOINT_NAMES, VELOCITY_LIMITS
    from narrob_agent.robot.naoqi import NaoqiRobot

    session = qi.Session()
    session.connect(url)
    motion, leds = session.service("ALMotion"), session.service("ALLeds")
    limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    samples: list[tuple[float, np.ndarray]] = []
    colours: set[tuple] = set()
    done = threading.Event()

    clock = session.service("NarrobSim")

    def sampler():
        # The simulator's own clock around each reading: a busy machine delays the answers.
        while not done.is_set():
            before = clock.robotTime()
            angles = np.array(motion.getAngles(list(JOINT_NAMES), True))
            after = clock.robotTime()
            if after - before < 0.011:
                samples.append(((before + after) / 2, angles))
            colours.add(tuple(round(c, 2) for c in leds.getIntensity("FaceLeds")))
            time.sleep(0.1)  # the simulator's clock ticks in 10 ms: speeds over 0.1 s are within 10 %

    thread = threading.Thread(target=sampler, daemon=True)
    thread.start()
    try:
        with NaoqiRobot(url, max_speed=max_speed) as robot:
            voice = TimedVoice(robot.voice())
            teller = Storyteller(robot, voice=voice, recordings=kb, realtime=True, fps=25.0)
            prepared = teller.prepare((title, ""), annotations=annotations)
            row = _tell_live(teller, prepared, voice)
            robot.rest()
    finally:
        done.set()
        thread.join()
        session.close()
    times = np.array([t for t, _a in samples])
    angles = np.array([a for _t, a in samples])
    speeds = np.abs(np.diff(angles, axis=0)) / np.maximum(np.diff(times), 1e-3)[:, None]
    return {"path": f"NAOqi (max speed {max_speed:g})", "story": title, "sentences": len(annotations), **row,
            "peak_speed_share": float((speeds / limits).max()) if len(speeds) else 0.0,
            "moving_share": float(np.mean((speeds > 0.01).any(axis=1))) if len(speeds) else 0.0,
            "eye_colours": len(colours)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--path", default="all", choices=("video", "sim", "naoqi", "all"))
    parser.add_argument("--stories", type=int, default=len(STORIES))
    parser.add_argument("--sentences", type=int, default=None, help="tell only the first N sentences of each")
    parser.add_argument("--max-speed", type=float, default=0.6, help="NAOqi: the cap on motion speed")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    from narrob_agent.narrate import Annotator
    from narrob_agent.ontology import find_story

    rows = []
    with tempfile.TemporaryDirectory(prefix="narrob-live-") as tmp:
        kb = _kb(Path(tmp))
        annotator = Annotator(kb.labels())
        sim = NaoqiSim(Path(tmp) / "kb") if args.path in ("naoqi", "all") else None
        try:
            for name in STORIES[:args.stories]:
                title, text = find_story(kb, name)
                annotations = list(annotator.annotate_text(text))[:args.sentences]
                paths = ("video", "sim", "naoqi") if args.path == "all" else (args.path,)
                for path in paths:
                    folder = Path(tempfile.mkdtemp(dir=tmp))
                    if path == "video":
                        row = video_row(title, annotations, kb, folder)
                    elif path == "sim":
                        row = sim_row(title, annotations, kb, folder)
                    else:
                        assert sim is not None and sim.url is not None
                        row = naoqi_row(title, annotations, kb, sim.url, args.max_speed)
                    rows.append(row)
                    print(f"{row['path']:24s} {title[:28]:28s}: {row['sentences']} sentences, {row['gestures']} "
                          f"gestures ({row['two_in_a_sentence']} sentences with two), silent holds "
                          f"{row['silent_hold_s']:.1f} s, gesture vs its word as heard: median "
                          f"{row['word_offset_median_s']:.2f} s, max {row['word_offset_max_s']:.2f} s, "
                          f"told in {row['story_s']:.1f} s (timeline "
                          f"{row['timeline_s']:.1f} s), peak joint speed {row['peak_speed_share']:.0%} of its "
                          f"limit, moving {row['moving_share']:.0%} of the time"
                          + (f", {row['eye_colours']} eye colours" if "eye_colours" in row else ""), flush=True)
        finally:
            if sim is not None:
                sim.close()
    load = os.getloadavg()[0]
    print(f"{machine()}; load average {load:.1f}")
    if args.no_write:
        return
    body = table(["path", "story", "sentences", "gestures", "sentences with two", "silent holds",
                  "gesture start vs its word heard (median / max)", "told in", "timeline",
                  "peak joint speed / limit", "moving"],
                 [[r["path"], r["story"], r["sentences"], r["gestures"], r["two_in_a_sentence"],
                   f"{r['silent_hold_s']:.1f} s",
                   f"{r['word_offset_median_s']:.2f} / {r['word_offset_max_s']:.2f} s",
                   f"{r['story_s']:.1f} s", f"{r['timeline_s']:.1f} s",
                   "-" if r["peak_speed_share"] != r["peak_speed_share"] else f"{r['peak_speed_share']:.0%}",
                   "-" if r["moving_share"] != r["moving_share"] else f"{r['moving_share']:.0%}"] for r in rows])
    write_section("live", "Telling a story live (voice on the wall clock, SimPepper and NAOqi) against the video",
                  f"Load average {load:.1f} on 2 cores shared with 6 other jobs. Rerun: "
                  f"`.venv/bin/python benchmarks/eval_live.py`.\n\n{body}")


if __name__ == "__main__":
    main()
