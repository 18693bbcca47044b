"""The storyteller: the one way a story reaches a robot.

Given a story (a title the knowledge base knows, or a text) and a robot, a
:class:`Storyteller` annotates it, lays it out in time (:func:`~narrob_agent.narrate.sequencer.sequence`)
and plays the timeline on the robot's clock in a background thread: in real time in a
conversation, as fast as possible into a video. What happens is told to subscribers as typed
:class:`StoryEvent` s (story started, each sentence with its text and mood, each word as it is
spoken, gestures, pause, resume, stop, end). It can be paused, resumed, moved a sentence
forward or back, restarted, slowed down or sped up, and stopped: on stop the robot goes back
to rest within its velocity limits.

The agent (a conversation), ``narrob tell`` (:func:`tell_story`), the chat UI and the
service all use it. A voice (:class:`Voice`) speaks each sentence where the machine can
(:func:`default_voice`: espeak-ng to the sound device through the player the system has).
"""

from __future__ import annotations

import bisect
import contextlib
import glob
import logging
import math
import os
import shutil
import subprocess
import tempfile
import threading
import time as _time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.player import SETTLE_S, Performance, rest
from narrob_agent.narrate.sequencer import (
    ExpressionCue,
    GestureCue,
    SequencerConfig,
    SpeechCue,
    Timeline,
    sequence,
)
from narrob_agent.subscribers import Subscribers

log = logging.getLogger(__name__)

#: The slowest and fastest story speed set_speed() accepts (1 is the timeline's own pace).
SPEED_RANGE = (0.5, 2.0)
#: The longest a stop or a pause waits for the robot to stand still (robot seconds).
REST_TIMEOUT_S = 1.5
#: A joint moving less than this (rad) in one frame counts as still.
STILL_RAD = 2e-4
#: The story clock's pace while the voice is still saying an utterance whose time is up (it
#: stops at the next utterance's start), and the most it speeds up to catch up with a voice
#: that said it sooner: the body keeps moving, the gestures stay with the words.
VOICE_LATE_PACE = 0.25
CATCH_UP_PACE = 3.0
#: The most an utterance is handed to the voice before its time, to make up for a player
#: whose sound starts late (robot seconds).
MAX_VOICE_LEAD_S = 0.3
#: "Say that again" repeats the sentence being told once this much of it (story seconds,
#: about four words) has been said; asked sooner, the listener means the one before.
REPEAT_HEARD_S = 1.2

STATES = ("idle", "telling", "paused", "stopped", "finished")


@dataclass(frozen=True)
class StoryEvent:
    """Something that happened while a story was told (see the module doc).

    ``kind`` is one of story_started, sentence_started, word, gesture_started,
    gesture_ended, paused, resumed, stopped, finished, failed; ``t_s`` is robot time since
    the story started; ``span`` a word's character offsets in its sentence.
    """

    kind: str
    story: str
    t_s: float
    index: int | None = None
    total: int | None = None
    text: str = ""
    mood: str = ""
    weight: float = 0.0
    gesture: str = ""
    span: tuple[int, int] | None = None

    def to_json(self) -> dict:
        out: dict = {"kind": self.kind, "story": self.story, "t_s": round(self.t_s, 3)}
        for name in ("index", "total", "span"):
            value = getattr(self, name)
            if value is not None:
                out[name] = list(value) if name == "span" else value
        for name in ("text", "mood", "gesture"):
            if getattr(self, name):
                out[name] = getattr(self, name)
        if self.mood:
            out["weight"] = round(self.weight, 4)
        return out


# -- the voice ----------------------------------------------------------------------------------
class Voice(Protocol):
    """What the storyteller needs of a voice. ``speak`` returns when the sentence is said or
    :meth:`stop` was called (from another thread).

    A voice may also have ``measure(cues) -> list[float] | None``: how long it will take to
    say each :class:`SpeechCue` (one number per cue), asked before a story is laid out, so
    the gestures are fitted to the voice's own timing rather than to an estimate
    (:class:`EspeakVoice` synthesises the audio then and plays it later; a NAOqi robot's voice
    times the words as NAOqi does)."""

    available: bool

    def speak(self, text: str, rate_wpm: float, pitch: float) -> None: ...

    def stop(self) -> None: ...


#: Audio players tried in order: (program, its arguments for a WAV on standard input, needs).
_PLAYERS: tuple[tuple[str, list[str], str], ...] = (("pw-play", ["-"], "pipewire"), ("paplay", [], "pulse"), ("aplay", ["-q", "-"], "alsa"))


def sound_servers() -> set[str]:
    """Which sound systems this machine can play to: ``alsa`` (a playback device in
    /dev/snd), ``pulse`` and ``pipewire`` (their sockets in XDG_RUNTIME_DIR)."""
    found = set()
    if glob.glob("/dev/snd/pcmC*D*p"):
        found.add("alsa")
    runtime = os.environ.get("XDG_RUNTIME_DIR", "")
    if os.environ.get("PULSE_SERVER") or (runtime and Path(runtime, "pulse", "native").exists()):
        found.add("pulse")
    if runtime and Path(runtime, "pipewire-0").exists():
        found.add("pipewire")
        found.add("pulse")  # PipeWire serves PulseAudio clients too
    return found


class EspeakVoice:
    """espeak-ng's speech, played live by ``player`` (a command reading WAV on stdin).

    :meth:`measure` synthesises a story's utterances before it is told (each in its cue's
    voice: the narrator's, or a character's for quoted speech) and returns their lengths;
    :meth:`speak` then plays the prepared audio, so what is heard lasts exactly as long as
    the timeline was laid out for. Anything not prepared (a story sped up) is synthesised
    as it is said, in ``voice``.
    """

    def __init__(self, player: Sequence[str], voice: str = "en"):
        self.exe = shutil.which("espeak-ng")
        self.player = list(player)
        self.voice = voice
        self.available = self.exe is not None
        self._procs: list[subprocess.Popen] = []
        self._lock = threading.Lock()
        self._stopped = threading.Event()
        self._prepared: dict[tuple[str, int, int], Path] = {}
        self._folder: tempfile.TemporaryDirectory | None = None

    @staticmethod
    def _key(text: str, rate_wpm: float, pitch: float) -> tuple[str, int, int]:
        return (" ".join(text.split()), max(80, min(450, round(rate_wpm))), max(0, min(99, round(pitch))))

    def measure(self, cues: Sequence[SpeechCue], words_per_minute: float = 150.0) -> list[float] | None:
        """Synthesise every cue now (kept until the next story); the seconds each lasts."""
        if not self.available:
            return None
        from narrob_agent.narrate import voice as speech

        folder = tempfile.TemporaryDirectory(prefix="narrob-voice-")
        wavs = speech.synthesise_cues(cues, Path(folder.name))
        with self._lock:
            old, self._folder = self._folder, folder
            self._prepared = {self._key(c.text, words_per_minute * c.rate / 100.0, speech.espeak_pitch(c.pitch)): w
                              for c, w in zip(cues, wavs)}
        if old is not None:
            old.cleanup()
        return [speech.wav_seconds(w) for w in wavs]

    def speak(self, text: str, rate_wpm: float, pitch: float) -> None:
        if not self.available or not text.strip():
            return
        self._stopped.clear()
        key = self._key(text, rate_wpm, pitch)
        with self._lock:
            wav = self._prepared.get(key)
            if wav is not None and wav.exists():
                with open(wav, "rb") as audio:
                    play = subprocess.Popen(self.player, stdin=audio, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL)
                self._procs = [play]
                synth = None
            else:
                # The text goes on standard input: never as an argument espeak-ng could read as an option.
                synth = subprocess.Popen([str(self.exe), "-v", self.voice, "-s", str(key[1]), "-p", str(key[2]),
                                          "--stdout"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL)
                play = subprocess.Popen(self.player, stdin=synth.stdout, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL)
                synth.stdout.close()  # type: ignore[union-attr]  # the player owns the pipe now
                self._procs = [synth, play]
        if synth is not None:
            try:
                synth.stdin.write(text.encode("utf-8"))  # type: ignore[union-attr]
                synth.stdin.close()  # type: ignore[union-attr]
            except OSError:
                pass
        while play.poll() is None and not self._stopped.wait(0.02):
            pass
        self.stop() if self._stopped.is_set() else None
        for proc in [p for p in (synth, play) if p is not None]:
            try:
                proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                proc.kill()

    def stop(self) -> None:
        self._stopped.set()
        with self._lock:
            for proc in self._procs:
                if proc.poll() is None:
                    proc.kill()


def default_voice() -> Voice | None:
    """espeak-ng through the first player whose sound system is there, or None (no sound
    device, no espeak-ng, or NARROB_VOICE=off): a voice is never required."""
    if os.environ.get("NARROB_VOICE", "").lower() in ("off", "0", "no") or shutil.which("espeak-ng") is None:
        return None
    servers = sound_servers()
    for program, args, needs in _PLAYERS:
        exe = shutil.which(program)
        if exe is not None and needs in servers:
            from narrob_agent.narrate.voice import PEPPER_VOICE

            return EspeakVoice([exe, *args], voice=PEPPER_VOICE)
    return None


# -- a robot shared between threads ----------------------------------------------------------
class SharedRobot:
    """A robot that several threads use: the storyteller steps it, the agent plays gestures
    on it, a viewer renders it. Every call holds one lock (MuJoCo's data is not thread-safe);
    a real-time step sleeps outside the lock, so a viewer can render while the robot moves.
    Render from one thread only (a GL context belongs to the thread that made it)."""

    _CHUNK_S = 0.01

    def __init__(self, robot):
        self.robot = robot
        self.lock = threading.RLock()
        self._anchor: tuple[float, float] | None = None

    def __getattr__(self, name):
        attr = getattr(self.robot, name)
        if not callable(attr):
            return attr
        lock = self.lock

        def locked(*args, **kwargs):
            with lock:
                return attr(*args, **kwargs)
        return locked

    @property
    def time(self) -> float:
        with self.lock:
            return self.robot.time

    def render(self, *args, **kwargs):
        # Without the lock: rendering only reads the state (a frame drawn during a step is a
        # mix of two instants 2 ms apart), and software GL takes 50-100 ms a frame, which
        # would stall the robot's clock.
        return self.robot.render(*args, **kwargs)

    def step(self, seconds: float, realtime: bool = False) -> None:
        if not realtime:
            with self.lock:
                self.robot.step(seconds)
            self._anchor = None
            return
        if not (math.isfinite(seconds) and seconds >= 0):
            raise NarrobError(f"step: {seconds!r} is not a duration in seconds")
        now = _time.perf_counter()
        t_robot = self.time
        # Keep pace from one anchor across calls; start afresh after falling behind (a pause).
        if self._anchor is None or (now - self._anchor[0]) - (t_robot - self._anchor[1]) > 0.1:
            self._anchor = (now, t_robot)
        wall0, robot0 = self._anchor
        left = seconds
        while left > 1e-9:
            chunk = min(self._CHUNK_S, left)
            with self.lock:
                self.robot.step(chunk)
                t_robot = self.robot.time
            left -= chunk
            ahead = (t_robot - robot0) - (_time.perf_counter() - wall0)
            if ahead > 0:
                _time.sleep(ahead)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def shared(robot) -> SharedRobot | None:
    """``robot`` wrapped for sharing between threads (once), or None."""
    if robot is None or isinstance(robot, SharedRobot):
        return robot
    return SharedRobot(robot)


# -- stories ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Story:
    """A story to tell: its title and its text (the title usually its first line)."""

    title: str
    text: str


@dataclass(frozen=True)
class PreparedStory:
    """A story annotated and laid out in time, its gestures' recordings loaded."""

    title: str
    annotations: tuple
    timeline: Timeline
    recordings: Mapping[str, object] = field(repr=False)

    @property
    def total(self) -> int:
        return len(self.annotations)


class _Recordings:
    """Gesture recordings and durations from a knowledge base or a mapping name -> Recording."""

    def __init__(self, source):
        self.source = source

    def durations(self) -> dict[str, float]:
        src = self.source
        if src is None:
            return {}
        if hasattr(src, "gestures"):
            return {g.name: g.duration_s for g in src.gestures() if g.recording}
        return {name: float(rec.duration_s) for name, rec in src.items()}

    def load(self, name: str):
        src = self.source
        if hasattr(src, "load_recording"):
            return src.load_recording(name)
        return src[name]


class _Stop(Exception):
    """Raised inside the play loop when stop() was called."""


class Storyteller:
    """Tells one story at a time on ``robot`` (see the module doc).

    Args:
        robot: the robot (wrapped in a :class:`SharedRobot` unless it is one already).
        annotator: has ``annotate_text(text)`` -> sentence annotations; None builds the
            default :class:`~narrob_agent.narrate.Annotator` from the knowledge base's labels.
        voice: a :class:`Voice`, or None (silent).
        recordings: the knowledge base (``gestures()``, ``load_recording()``, ``stories()``)
            or a mapping gesture name -> Recording; None performs no gesture.
        realtime: keep pace with the wall clock (a conversation) or run as fast as possible
            (a video, a test).
        fps: frames of robot motion per second of story.
        config: the sequencer's pacing.
        on_frame: called with the story time after each frame (a video renders there), in
            the storyteller's thread.
    """

    def __init__(self, robot, annotator=None, *, voice: Voice | None = None, recordings=None,
                 realtime: bool = True, fps: float = 30.0, config: SequencerConfig | None = None,
                 on_frame: Callable[[float], None] | None = None):
        if not 1 <= fps <= 240:
            raise NarrobError(f"fps must be 1 to 240; got {fps}")
        self.robot = shared(robot)
        self.annotator = annotator
        self.voice = voice if voice is not None and getattr(voice, "available", False) else None
        self.recordings = recordings
        self.realtime, self.fps = realtime, float(fps)
        self.config = config or SequencerConfig()
        self.on_frame = on_frame
        self._subscribers: Subscribers[StoryEvent] = Subscribers("a story subscriber")
        self._cond = threading.Condition()
        self._commands: list[tuple[str, object]] = []
        self._state = "idle"
        self._speed = 1.0
        self._requested_speed = 1.0
        self._thread: threading.Thread | None = None
        self._title = ""
        self._clock = 0.0  # robot-less time (no robot: the story still keeps its pace)

    # -- subscribers --------------------------------------------------------------------------
    def subscribe(self, callback: Callable[[StoryEvent], None]) -> Callable[[], None]:
        """Call ``callback(event)`` for every event (in the storyteller's thread); returns
        the function that unsubscribes it."""
        return self._subscribers.add(callback)

    def _emit(self, event: StoryEvent) -> None:
        self._subscribers.publish(event)

    # -- state ----------------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """``idle``, ``telling``, ``paused``, ``stopped`` or ``finished``."""
        with self._cond:
            return self._state

    @property
    def speed(self) -> float:
        """The story's speed as last asked for (the play loop takes it at its next frame)."""
        return self._requested_speed

    @property
    def title(self) -> str:
        return self._title

    def _set_state(self, state: str) -> None:
        with self._cond:
            self._state = state
            self._cond.notify_all()

    # -- preparing a story ---------------------------------------------------------------------
    def story(self, story) -> Story:
        """A :class:`Story` from a Story, a ``(title, text)`` pair, or a string: a title the
        knowledge base knows (with :func:`~narrob_agent.ontology.find_story`), else a text
        whose first line is its title."""
        if isinstance(story, Story):
            return story
        if isinstance(story, tuple) and len(story) == 2:
            return Story(str(story[0]), str(story[1]))
        text = str(story)
        if "\n" not in text.strip() and len(text) <= 200 and hasattr(self.recordings, "stories"):
            from narrob_agent.ontology import find_story

            try:
                return Story(*find_story(self.recordings, text))
            except NarrobError:
                pass
        first = next((line.strip() for line in text.splitlines() if line.strip()), "")
        if not first:
            raise NarrobError("the story has no text")
        return Story(first[:80], text)

    def annotate(self, story) -> tuple[Story, list]:
        """The story and its sentence annotations."""
        story = self.story(story)
        annotator = self.annotator
        if annotator is None:
            from narrob_agent.narrate import Annotator

            labels = self.recordings.labels() if hasattr(self.recordings, "labels") else ()
            annotator = self.annotator = Annotator(labels)
        annotations = list(annotator.annotate_text(story.text))
        if not annotations:
            raise NarrobError(f"{story.title}: no sentences to tell")
        return story, annotations

    def prepare(self, story, *, annotations: Sequence | None = None,
                speech_durations: Sequence[float] | None = None) -> PreparedStory:
        """Annotate (unless ``annotations`` are given), sequence and load the recordings.

        A gesture whose recording cannot be loaded is left out (logged) and the story laid
        out again without it, so one broken file does not silence a story. Without
        ``speech_durations``, a voice that can say how long it takes (``measure``) is asked,
        so the timeline follows the voice that will be heard.
        """
        if annotations is None:
            story, annotations = self.annotate(story)
        else:
            story = self.story(story)
        if speech_durations is None:
            speech_durations = self._voice_durations(annotations)
        source = _Recordings(self.recordings)
        durations = source.durations()
        while True:
            timeline = sequence(annotations, durations, self.config, speech_durations=speech_durations)
            loaded, broken = {}, None
            for name in sorted({c.gesture for c in timeline.of(GestureCue)}):
                try:
                    loaded[name] = source.load(name)
                except NarrobError as exc:
                    log.warning("story %s: gesture %s left out: %s", story.title, name, exc)
                    broken = name
                    break
            if broken is None:
                return PreparedStory(story.title, tuple(annotations), timeline, loaded)
            durations.pop(broken, None)

    def _voice_durations(self, annotations: Sequence) -> list[float] | None:
        measure = getattr(self.voice, "measure", None)
        if not callable(measure):
            return None
        cues = sequence(annotations, {}, self.config).of(SpeechCue)
        try:
            seconds = measure(cues)
        except Exception:  # a voice that cannot measure still speaks: the clock follows it then
            log.warning("the voice could not time the story; estimating", exc_info=True)
            return None
        if seconds is None or len(seconds) != len(cues) or not all(math.isfinite(x) and x >= 0 for x in seconds):
            return None
        return [float(x) for x in seconds]

    # -- telling --------------------------------------------------------------------------------
    def tell(self, story) -> None:
        """Start telling ``story`` (see :meth:`story`, or a :class:`PreparedStory`) in the
        background and return at once; a story being told is stopped first."""
        if self._thread is not None and self._thread.is_alive():
            self.stop()
            self._thread.join(timeout=REST_TIMEOUT_S + 2.0)
        with self._cond:
            self._commands.clear()
            self._state = "telling"
        title = story.title if isinstance(story, (PreparedStory, Story)) else \
            (str(story[0]) if isinstance(story, tuple) else "")
        self._title = title
        self._thread = threading.Thread(target=self._run, args=(story,), daemon=True, name="narrob-storyteller")
        self._thread.start()

    def _command(self, name: str, value: object = None, state: str | None = None) -> None:
        """Queue a command for the play loop; ``state`` is what :attr:`state` says from now
        on (so a "go on" right after a "wait" finds the story paused)."""
        with self._cond:
            if self._state in ("telling", "paused"):
                self._commands.append((name, value))
                if state is not None:
                    self._state = state
                self._cond.notify_all()

    def pause(self) -> None:
        """Pause at once (the voice stops; the arms go to rest); :meth:`resume` goes on."""
        self._stop_voice()
        self._command("pause", state="paused")

    def resume(self) -> None:
        """Go on from the start of the sentence the story was paused in."""
        self._command("resume", state="telling")

    def next(self) -> None:
        """Skip to the next sentence."""
        self._stop_voice()
        self._command("jump", +1, state="telling")

    def back(self) -> None:
        """Go back to the sentence before the one being told."""
        self._stop_voice()
        self._command("jump", -1, state="telling")

    def repeat(self) -> None:
        """Say again the sentence just heard: the one being told once ``REPEAT_HEARD_S`` of it
        have been said, else (it has only just begun) the one before."""
        self._stop_voice()
        self._command("repeat", state="telling")

    def restart(self) -> None:
        """Tell the story again from its first sentence."""
        self._stop_voice()
        self._command("goto", 0, state="telling")

    def stop(self) -> None:
        """Stop the story: the voice at once, the robot back at rest within its velocity
        limits (within 0.5 s from a gesture); returns at once (see :meth:`wait`)."""
        self._stop_voice()
        self._command("stop", state="stopped")

    def set_speed(self, factor: float) -> float:
        """Tell at ``factor`` times the timeline's pace (clamped to SPEED_RANGE); returns it."""
        if not math.isfinite(factor):
            raise NarrobError(f"speed {factor!r} is not a number")
        lo, hi = SPEED_RANGE
        value = min(max(float(factor), lo), hi)
        self._requested_speed = value
        self._command("speed", value)
        if self.state not in ("telling", "paused"):
            self._speed = value
        return value

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the story has ended (finished, stopped or failed); True when it has."""
        thread = self._thread
        if thread is None:
            return True
        thread.join(timeout)
        return not thread.is_alive()

    def close(self) -> None:
        """Stop any story and wait for its thread."""
        self.stop()
        self.wait(REST_TIMEOUT_S + 2.0)

    # -- the play loop (the storyteller's thread) ---------------------------------------------------
    def _stop_voice(self) -> None:
        if self.voice is not None:
            try:
                self.voice.stop()
            except Exception:
                log.warning("the voice did not stop", exc_info=True)

    def _time(self) -> float:
        return self.robot.time if self.robot is not None else self._clock

    def _run(self, story) -> None:
        t0 = self._time()
        title = self._title

        def now() -> float:
            return self._time() - t0

        try:
            prepared = story if isinstance(story, PreparedStory) else self.prepare(story)
            title = self._title = prepared.title
            self._play(prepared, now)
        except _Stop:
            self._set_state("stopped")
            self._emit(StoryEvent("stopped", title, now()))
        except Exception as exc:
            if not isinstance(exc, NarrobError):
                log.exception("telling %s failed", title)
            self._stop_voice()
            try:
                self._to_rest(now)
            except Exception:
                log.warning("could not bring the robot to rest", exc_info=True)
            self._set_state("idle")
            self._emit(StoryEvent("failed", title, now(), text=" ".join(str(exc).split())[:300]))

    def _step(self, dt: float) -> None:
        if self.robot is not None:
            self.robot.step(dt, realtime=self.realtime)
            return
        self._clock += dt
        if self.realtime:
            _time.sleep(dt)

    def _to_rest(self, now: Callable[[], float]) -> None:
        """Arms and head to rest, eyes neutral; step until the robot stands still."""
        robot = self.robot
        if robot is None:
            return
        with robot.lock:
            rest(robot.robot)
        dt = 1.0 / self.fps
        before = robot.angles()
        waited = 0.0
        while waited < REST_TIMEOUT_S:
            self._step(dt)
            waited += dt
            after = robot.angles()
            if max(abs(after[n] - before[n]) for n in after) < STILL_RAD:
                return
            before = after

    def _next_command(self, block: bool):
        with self._cond:
            if block:
                while not self._commands:
                    self._cond.wait()
            return self._commands.pop(0) if self._commands else None

    def _play(self, p: PreparedStory, now: Callable[[], float]) -> None:
        title, total, timeline = p.title, p.total, p.timeline
        performance = Performance(timeline, p.recordings)
        starts = [c.start_s for c in timeline.of(ExpressionCue)]
        speech = {c.sentence: c for c in timeline.of(SpeechCue)}
        moods = {a.index: a.mood for a in p.annotations}
        indexes = [c.sentence for c in timeline.of(ExpressionCue)]
        end_s = timeline.duration_s + SETTLE_S
        fps = self.fps
        robot = self.robot
        if robot is not None:
            with robot.lock:
                performance.begin(robot.robot)
        self._emit(StoryEvent("story_started", title, now(), total=total))

        # The story clock: t = base_t + (frame - base_k) * speed / fps, rebased on every change,
        # so a whole story at speed 1 steps exactly the frames perform() does.
        base_t, base_k, k = 0.0, 0, 0
        current = -1           # position (0-based) of the sentence being told
        words: list[tuple[float, str, tuple[int, int]]] = []
        active: set[tuple[str, float]] = set()
        # The utterance the voice is saying (its cue, set while it speaks): the clock follows it.
        speaking: tuple[SpeechCue, threading.Event] | None = None
        utterances = list(timeline.of(SpeechCue))
        utterance_starts = [c.start_s for c in utterances]
        voiced: set[float] = set()  # utterances (by start) the voice was given since the last jump
        # How late the voice's sound ends (robot seconds; a player's start-up), learned as the story
        # goes: the next utterance is handed to the voice that much early, so it is heard on time.
        lead = 0.0
        said_at: tuple[SpeechCue, float] | None = None

        def busy() -> bool:
            return speaking is not None and speaking[1].is_set()

        def pace(t: float) -> float:
            """How fast the story clock runs next frame: the gestures are re-timed to the
            voice. A voice still speaking past its utterance's end slows the clock (it stops
            at the next utterance); a voice done early makes the clock catch up to the end
            of its utterance, so the robot does not go on gesturing in silence."""
            if speaking is None or self.voice is None:
                return 1.0
            cue, running = speaking
            end = cue.start_s + cue.duration_s
            if running.is_set():
                return VOICE_LATE_PACE if t >= end else 1.0
            if t < end - 1e-6:
                return max(1.0, min(CATCH_UP_PACE, (end - t) * fps / self._speed))
            return 1.0

        def position_at(t: float) -> int:
            import bisect
            return max(bisect.bisect_right(starts, t) - 1, 0)

        def start_voice(cue: SpeechCue) -> None:
            nonlocal speaking, said_at
            running = threading.Event()  # one per utterance: a stopped one cannot clear the next's
            running.set()
            speaking, said_at = (cue, running), (cue, now())
            voiced.add(cue.start_s)
            wpm = self.config.words_per_minute * cue.rate / 100.0 * self._speed
            pitch = 50.0 * cue.pitch / 100.0
            threading.Thread(target=self._speak, args=(cue.text, wpm, pitch, running), daemon=True,
                             name="narrob-voice").start()

        def learn_lead() -> None:
            """Once an utterance is said: how much later than its length it ended."""
            nonlocal lead, said_at
            if said_at is None or speaking is None or speaking[1].is_set() or speaking[0] is not said_at[0]:
                return
            cue, began = said_at
            said_at = None
            late = (now() - began) - cue.duration_s / self._speed
            lead = min(max(0.7 * lead + 0.3 * late, 0.0), MAX_VOICE_LEAD_S)

        def start_sentence(pos: int, t: float) -> None:
            nonlocal words
            index = indexes[pos]
            cue = speech.get(index)
            mood = moods.get(index)
            text = cue.text if cue is not None else ""
            self._emit(StoryEvent("sentence_started", title, now(), index=index, total=total, text=text,
                                  mood=mood.emotion if mood else "", weight=float(mood.weight) if mood else 0.0))
            words = _word_times(cue) if cue is not None else []
            if self.voice is not None and cue is not None and cue.start_s not in voiced:
                start_voice(cue)

        def end_gestures(t: float, keep: set) -> None:
            for key in sorted(active - keep, key=lambda g: g[1]):
                active.discard(key)
                self._emit(StoryEvent("gesture_ended", title, now(), index=current, total=total, gesture=key[0]))

        while True:
            # Commands from other threads.
            command = self._next_command(block=False)
            while command is not None:
                name, value = command
                t = base_t + (k - base_k) * self._speed / fps
                if name != "speed":
                    speaking, said_at = None, None
                    voiced.clear()
                if name == "stop":
                    self._stop_voice()
                    end_gestures(t, set())
                    self._to_rest(now)
                    raise _Stop()
                if name == "speed":
                    base_t, base_k, self._speed = t, k, float(value)
                elif name == "pause":
                    self._stop_voice()
                    end_gestures(t, set())
                    self._set_state("paused")
                    self._emit(StoryEvent("paused", title, now(), index=indexes[max(current, 0)], total=total))
                    self._to_rest(now)
                    resumed = None
                    while resumed is None:
                        name2, value2 = self._next_command(block=True)
                        if name2 == "stop":
                            raise _Stop()
                        if name2 == "speed":
                            self._speed = float(value2)
                        elif name2 in ("resume", "jump", "goto", "repeat"):
                            resumed = (name2, value2)
                    self._set_state("telling")
                    self._emit(StoryEvent("resumed", title, now(), index=indexes[max(current, 0)], total=total))
                    name, value = resumed
                    target = max(current, 0) if name == "resume" else None
                    if target is not None:
                        base_t, base_k, current = starts[target], k, -1
                        if robot is not None:
                            with robot.lock:
                                performance.begin(robot.robot)
                if name == "repeat":
                    heard = t - starts[max(current, 0)]
                    name, value = "jump", (0 if heard >= REPEAT_HEARD_S else -1)
                if name in ("jump", "goto"):
                    target = (max(current, 0) + int(value)) if name == "jump" else int(value)
                    end_gestures(t, set())
                    if target >= len(starts):
                        base_t, base_k = end_s, k  # skipping past the last sentence ends the story
                    else:
                        base_t, base_k, current = starts[max(target, 0)], k, -1
                    if robot is not None:
                        with robot.lock:
                            performance.begin(robot.robot)
                command = self._next_command(block=False)

            t = base_t + (k - base_k) * self._speed / fps
            if t >= end_s:
                break
            if self.voice is not None:
                learn_lead()
                # The next utterance to the voice a little early when its sound is known to start late.
                u = bisect.bisect_right(utterance_starts, t + lead * self._speed) - 1
                if lead > 0 and u >= 0 and not busy() and utterances[u].start_s > t \
                        and utterances[u].start_s not in voiced and current >= 0:
                    start_voice(utterances[u])
            pos = position_at(t) if t < timeline.duration_s else len(starts) - 1
            if pos != current and t < timeline.duration_s:
                saying = speaking[0] if speaking is not None else None
                if pos > current >= 0 and busy() and indexes[pos] in speech and speech[indexes[pos]] is not saying:
                    # ^wait: the next sentence waits for the voice to finish this one.
                    base_t, base_k = min(t, starts[pos] - 1e-6), k
                    t = base_t
                    pos = current
                else:
                    current = pos
                    start_sentence(pos, t)
            # Words and gestures as the clock passes them.
            while words and words[0][0] <= t:
                _when, word, span = words.pop(0)
                self._emit(StoryEvent("word", title, now(), index=indexes[current], total=total, text=word,
                                      span=span))
            gesture = performance.gesture_at(t)
            keep = {(gesture[0].gesture, gesture[0].start_s)} if gesture is not None else set()
            end_gestures(t, keep)
            for key in keep - active:
                active.add(key)
                self._emit(StoryEvent("gesture_started", title, now(), index=indexes[current], total=total,
                                      gesture=key[0]))
            if robot is not None:
                with robot.lock:  # the robot steps 1/fps a frame, whatever pace the story clock has
                    performance.frame(robot.robot, t, 1.0 / fps)
            self._step(1.0 / fps)
            if self.on_frame is not None:
                self.on_frame(t)
            k += 1
            rate = pace(t)
            if rate != 1.0:  # rebased each frame while it differs; at 1 the clock runs on from its base
                base_t, base_k = t + rate * self._speed / fps, k
        end_gestures(end_s, set())
        while busy() and self.state == "telling" and not self._commands:
            _time.sleep(0.02)  # the last sentence's voice
        self._set_state("finished")
        last = moods.get(indexes[-1]) if indexes else None
        self._emit(StoryEvent("finished", title, now(), index=indexes[-1] if indexes else None, total=total,
                              mood=last.emotion if last else "", weight=float(last.weight) if last else 0.0))

    def _speak(self, text: str, wpm: float, pitch: float, busy: threading.Event) -> None:
        try:
            self.voice.speak(text, wpm, pitch)  # type: ignore[union-attr]
        except Exception:
            log.warning("the voice failed; telling on silently", exc_info=True)
            self.voice = None
        finally:
            busy.clear()


def _word_times(cue: SpeechCue) -> list[tuple[float, str, tuple[int, int]]]:
    """When each word of a sentence is spoken: its share of the sentence's characters, the
    model the sequencer places gestures with."""
    import re

    text = cue.text
    out = []
    for m in re.finditer(r"\w+(?:['’]\w+)*", text):
        out.append((cue.start_s + cue.duration_s * m.start() / max(len(text), 1), m.group(0), (m.start(), m.end())))
    return out


# -- narrob tell ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Told:
    """What :func:`tell_story` did."""

    title: str
    sentences: int
    gestures: int
    story_s: float
    frames: int
    video: Path | None
    voiced: bool


def parse_size(text: str) -> tuple[int, int]:
    """``"480x360"`` -> (480, 360); NarrobError otherwise."""
    try:
        width, height = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise NarrobError(f"--size: expected WIDTHxHEIGHT such as 480x360; got {text!r}") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise NarrobError(f"--size: {width}x{height} is outside 16x16 to 4096x4096")
    return width, height


def read_story(kb, story: str) -> Story:
    """A story by title from ``kb`` (:func:`~narrob_agent.ontology.find_story`) or from a text file."""
    from narrob_agent.narrate.batch import decode_story
    from narrob_agent.ontology import find_story

    path = Path(story)
    if path.is_file():
        from narrob_agent.fileio import read_bytes

        text, _warning = decode_story(read_bytes(path, "story"), path.name)
        return Story(path.stem, text)
    try:
        return Story(*find_story(kb, story))
    except NarrobError as exc:
        raise NarrobError(f"{story}: neither a text file nor a story in the knowledge base ({exc})") from None


def tell_story(kb, story: str, robot, *, video: Path | None = None, voice: bool = True, fps: float = 25.0,
               size: tuple[int, int] = (480, 360), realtime: bool = False,
               timeline_out: Path | None = None, on_event: Callable[[StoryEvent], None] | None = None,
               camera: str = "front") -> Told:
    """``narrob tell``: tell ``story`` (a title or a text file) on ``robot`` through a
    :class:`Storyteller`, into ``video`` (with espeak-ng's voice mixed in when ``voice``)
    or on the robot's clock (``realtime``: with the live voice where there is a sound device)."""
    import json
    import tempfile

    from narrob_agent.fileio import atomic_write_text
    from narrob_agent.narrate import voice as speech

    width, height = size
    chosen = read_story(kb, story)
    # A robot with a voice of its own (NAOqi's ALAnimatedSpeech) speaks there; else espeak-ng.
    own = getattr(robot, "voice", None)
    live_voice = (own() if callable(own) else default_voice()) if voice and video is None and realtime else None
    teller = Storyteller(robot, voice=live_voice, recordings=kb, realtime=realtime and video is None, fps=fps)
    if on_event is not None:
        teller.subscribe(on_event)
    chosen, annotations = teller.annotate(chosen)
    with tempfile.TemporaryDirectory(prefix="narrob-tell-") as tmp:
        folder = Path(tmp)
        wavs = None
        if video is not None and voice and speech.available():
            wavs = speech.synthesise_story(annotations, folder, teller.config)  # one per utterance
        prepared = teller.prepare(chosen, annotations=annotations,
                                  speech_durations=[speech.wav_seconds(w) for w in wavs] if wavs else None)
        if timeline_out is not None:
            atomic_write_text(timeline_out, json.dumps(prepared.timeline.to_json(), indent=1) + "\n")
        frames = [0]

        def count(_t: float) -> None:
            frames[0] += 1

        teller.on_frame = count
        silent = None
        with contextlib.ExitStack() as stack:
            if video is not None:
                from narrob_agent.robot.video import VideoWriter

                silent = folder / f"silent{video.suffix}" if wavs else video
                writer = stack.enter_context(VideoWriter(silent, fps))
                base = teller.robot
                if base is None:
                    raise NarrobError("a video needs a robot")

                def record(_t: float) -> None:
                    frames[0] += 1
                    writer.append(base.render(width, height, camera=camera))

                teller.on_frame = record
            show_text = getattr(teller.robot, "show_text", None)
            if callable(show_text):
                show_text(prepared.title)  # the tablet shows the story's title
            teller.tell(prepared)
            try:
                while not teller.wait(0.2):
                    pass
            except KeyboardInterrupt:
                teller.stop()
                teller.wait(REST_TIMEOUT_S + 2.0)
                raise
            if teller.state != "finished":
                raise NarrobError(f"{prepared.title}: the story was not told to its end ({teller.state})")
        if wavs and video is not None and silent is not None:
            track = folder / "voice.wav"
            speech.mix(prepared.timeline.of(SpeechCue), wavs, frames[0] / fps, track)
            speech.mux(silent, track, video)
    return Told(prepared.title, prepared.total, len(prepared.timeline.of(GestureCue)), prepared.timeline.duration_s,
                frames[0], video, bool(wavs) or live_voice is not None)


__all__ = [
    "SPEED_RANGE",
    "STATES",
    "EspeakVoice",
    "PreparedStory",
    "SharedRobot",
    "Story",
    "StoryEvent",
    "Storyteller",
    "Told",
    "Voice",
    "default_voice",
    "parse_size",
    "read_story",
    "shared",
    "sound_servers",
    "tell_story",
]
