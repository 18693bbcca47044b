"""The agent: carries out what dialogue turns ask for.

It receives its collaborators (the dialogue engine, the knowledge base, the robot, the
skeleton source spec and, optionally, a story annotator) and owns only the loop of one user
turn: ask the engine, carry out each action through the gesture, ontology, narration and
robot parts, report outcomes the dialogue needs back to the engine (as predicates and an
``<event>``), and collect everything the robot said. Nothing else lives here.
"""

from __future__ import annotations

import itertools
import logging
import threading
from dataclasses import dataclass

from narrob_agent.dialogue import actions as A
from narrob_agent.dialogue.engine import DialogueEngine, TurnResult
from narrob_agent.errors import NarrobError
from narrob_agent.narrate.expression import express

log = logging.getLogger(__name__)

#: Most engine round trips (turn + reported outcomes) for one user turn.
MAX_ROUNDS = 12


@dataclass(frozen=True)
class AgentTurn:
    """Everything one user turn produced: what the robot said, in order, and what it did."""

    replies: tuple[str, ...]
    actions: tuple[A.Action, ...]
    state: str

    @property
    def text(self) -> str:
        return "\n".join(self.replies)


class _Capture:
    """One recording in progress: frames from the source drive the robot (mimic, mode 0).

    A file or ``demo:`` source is finite: the whole of it is the gesture, replayed when the
    recording stops (so a scripted dialogue is deterministic). A live ``nite:`` stream is
    followed in a thread from start to stop.
    """

    def __init__(self, spec: str, robot):
        from narrob_agent.gestures.sources import open_source

        self.spec, self.robot = spec, robot
        self.source = open_source(spec)
        self.live = spec.startswith("nite:")
        self._iter = iter(self.source)
        # Read the first frame now, so a source that cannot start fails at StartRecording.
        self._first = [] if self.live else [f for f in (next(self._iter, None),) if f is not None]
        self._stop = threading.Event()
        self._result = None
        self._error: BaseException | None = None
        self._thread = None
        if self.live:
            self._thread = threading.Thread(target=self._run, daemon=True, name="narrob-capture")
            self._thread.start()

    def _frames(self):
        for frame in itertools.chain(self._first, self._iter):
            if self._stop.is_set():
                return
            yield frame

    def _run(self) -> None:
        try:
            if self.robot is not None:
                from narrob_agent.gestures.modes import mimic

                self._result = mimic(self._frames(), self.robot).recording
            else:  # no robot to mirror the user: map the frames to angles only
                from narrob_agent.gestures.pipeline import GesturePipeline
                from narrob_agent.gestures.records import Recording

                frames = list(self._frames())
                if frames:
                    pipe = GesturePipeline()
                    cmds = pipe.run(frames)
                    self._result = Recording.from_angles(cmds.times_s, cmds.angles_rad, source=self.spec,
                                                         config=pipe.config())
        except BaseException as exc:  # reported by stop()
            self._error = exc

    def stop(self):
        """The recording (or None when no frame was tracked)."""
        if self.live:
            self._stop.set()
            self._thread.join(timeout=5.0)
        else:
            self._run()
        if self._error is not None:
            raise self._error
        return self._result


class Agent:
    """Runs dialogue turns and carries out their actions.

    Args:
        engine: the dialogue engine.
        kb: the knowledge base (``narrob_agent.ontology.KnowledgeBase``).
        robot: a ``Robot`` (``SimPepper`` by default in the CLI); None skips motion.
        source: the skeleton source gestures are recorded from (``"demo:come-here"``).
        annotator: optional story annotator (``annotate_text(text)`` -> sentence
            annotations with ``gesture`` and ``mood``); without it stories are only told.
        evaluator: who labels gestures in the knowledge base.
    """

    def __init__(self, engine: DialogueEngine, kb=None, robot=None, source: str = "demo:come-here",
                 annotator=None, evaluator: str = "user"):
        self.engine, self.kb, self.robot = engine, kb, robot
        self.source, self.annotator, self.evaluator = source, annotator, evaluator
        self._captures: dict[str, _Capture] = {}
        self._last: dict[str, object] = {}   # session -> its last Recording

    def handle(self, session_id: str, text: str) -> AgentTurn:
        """One user turn, with every action carried out and every outcome answered."""
        replies: list[str] = []
        done: list[A.Action] = []
        pending = [self.engine.turn(session_id, text)]
        rounds = 0
        while pending:
            result: TurnResult = pending.pop(0)
            rounds += 1
            if result.reply:
                replies.append(result.reply)
            for action in result.actions:
                done.append(action)
                spoken, outcome = self._carry_out(session_id, action)
                replies.extend(spoken)
                if outcome is not None and rounds < MAX_ROUNDS:
                    pending.append(self.engine.report(session_id, outcome[0], outcome[1]))
        return AgentTurn(tuple(replies), tuple(done), self.engine.state(session_id))

    # -- actions --------------------------------------------------------------------------
    def _carry_out(self, session: str, action: A.Action):
        """Do one action; returns (extra things said, (outcome, predicates) or None)."""
        handler = getattr(self, f"_do_{type(action).__name__}")
        try:
            return handler(session, action)
        except NarrobError as exc:
            log.warning("%s failed: %s", action, exc)
            return self._failed(session, action, str(exc))
        except Exception as exc:  # a collaborator's bug must not end the conversation
            log.exception("%s failed", action)
            return self._failed(session, action, f"{type(exc).__name__}: {exc}")

    def _failed(self, session, action, message):
        message = " ".join(message.split())[:200]
        events = {"StartRecording": ("recording failed", "recording_error"),
                  "StopRecording": ("recording failed", "recording_error"),
                  "PlayBack": ("playback failed", "playback_error"),
                  "PerformGesture": ("gesture failed", "gesture_error"),
                  "LabelLastRecording": ("gesture not saved", "save_error"),
                  "StartNarration": ("narration failed", "narration_error")}
        if type(action).__name__ in events:
            outcome, predicate = events[type(action).__name__]
            return [], (outcome, {predicate: message})
        return [], None

    def _do_StartRecording(self, session, action):
        previous = self._captures.pop(session, None)
        if previous is not None and previous.live:  # its reader thread would run on
            try:
                previous.stop()
            except Exception:  # noqa: BLE001 - the old capture is being thrown away
                log.warning("an unfinished recording could not be stopped cleanly", exc_info=True)
        self._captures[session] = _Capture(self.source, self.robot)
        return [], None

    def _do_StopRecording(self, session, action):
        capture = self._captures.pop(session, None)
        if capture is None:
            raise NarrobError("I was not recording")
        recording = capture.stop()
        frames = recording.frame_count if recording is not None else 0
        if recording is not None and frames:
            self._last[session] = recording
        return [], ("recording stopped", {"recording_frames": frames})

    def _do_DiscardRecording(self, session, action):
        self._last.pop(session, None)
        capture = self._captures.pop(session, None)
        if capture is not None and capture.live:
            capture.stop()
        return [], None

    def _play(self, recording) -> None:
        if self.robot is None:
            return
        from narrob_agent.gestures.modes import playback

        playback(recording, self.robot)

    def _do_PlayBack(self, session, action):
        recording = self._last.get(session)
        if recording is None:
            raise NarrobError("there is no recording to play back")
        self._play(recording)
        return [], ("playback done", None)

    def _recording_of(self, gesture: str):
        """The recording of a gesture given by name, or else by label."""
        try:
            return self.kb.load_recording(gesture)
        except NarrobError:
            found = self.kb.find(label=gesture)
            if not found:
                raise
            return self.kb.load_recording(found[0].name)

    def _do_PerformGesture(self, session, action):
        self._play(self._recording_of(action.gesture))
        return [], None

    def _do_LabelLastRecording(self, session, action):
        recording = self._last.get(session)
        if recording is None:
            raise NarrobError("there is no recording to label")
        info = self.kb.add_gesture(recording, label=action.label, evaluator=self.evaluator)
        try:
            self.kb.save()
        except Exception:
            # Not saved: take the gesture out again, so the user's next label (the dialogue
            # asks again) does not leave a second copy of it in the knowledge base.
            try:
                self.kb.remove(info.name)
            except NarrobError:
                log.warning("could not take %s back out of the knowledge base", info.name)
            raise
        self._last.pop(session, None)
        lemma = info.lemmas[0] if info.lemmas else ""
        return [], ("gesture saved", {"last_gesture": info.name, "last_label": action.label,
                                      "last_lemma": lemma})

    def _do_StartNarration(self, session, action):
        title, _, body = self.kb.story_text(action.story).partition("\n\n")
        # The title line has no full stop; give it one so it is told as a sentence of its own.
        text = _as_sentence(title) + "\n\n" + body
        said = []
        if self.annotator is None:
            said = [_as_sentence(p) for p in text.split("\n\n") if p.strip()]
        else:
            for ann in self.annotator.annotate_text(text):
                self._express(ann.mood.emotion)
                if ann.gesture is not None:
                    try:
                        self._play(self._recording_of(ann.gesture.gesture))
                    except NarrobError as exc:  # a gesture without a recording: tell the rest
                        log.warning("narration: %s", exc)
                said.append(ann.text)
                mood = ann.mood.emotion
            if said:
                self.engine.set_predicates(session, {"mood": mood})
        return [" ".join(said)] if said else [], ("narration finished", None)

    def _do_StopNarration(self, session, action):
        return [], None

    def _express(self, emotion: str) -> None:
        if self.robot is None:
            return
        express(self.robot, emotion)
        self.robot.step(0.3)

    def _do_ExpressEmotion(self, session, action):
        self._express(action.emotion)
        self.engine.set_predicates(session, {"mood": action.emotion})
        return [], None


def _as_sentence(paragraph: str) -> str:
    """A paragraph on one line, ending like a sentence (a title gets a full stop)."""
    text = " ".join(paragraph.split())
    return text if text[-1:] in ".!?\"'”" else text + "."


class _LazyAnnotator:
    """Builds the story annotator on first use (it loads a parser), from the KB's labels."""

    def __init__(self, kb):
        self.kb = kb
        self._annotator = None
        self._labels = None

    def annotate_text(self, text: str):
        labels = self.kb.labels()
        # A gesture labelled since the last story is used in the next one ("saved for future
        # storytelling"): the annotator is built again when the labels have changed.
        if self._annotator is None or labels != self._labels:
            from narrob_agent.narrate import Annotator

            self._annotator = Annotator(labels)
            self._labels = labels
        return self._annotator.annotate_text(text)


def build_agent(kb_dir=None, *, source: str = "demo:come-here", sessions_dir=None, aiml_dir=None,
                robot: bool = True) -> Agent:
    """The agent with its real collaborators: the KB in ``kb_dir`` (None: the per-user one),
    SimPepper, the S-AIML in ``aiml_dir`` (default ``kb/aiml``), sessions in ``sessions_dir``
    (default ``<kb>/sessions``) and the story annotator when the narrate part provides one."""
    import os
    from pathlib import Path

    from narrob_agent.dialogue.engine import default_aiml_dir
    from narrob_agent.dialogue.events import SessionStore
    from narrob_agent.dialogue.queries import KBQueries, query_names
    from narrob_agent.dialogue.saiml import compile_dir
    from narrob_agent.ontology import open_kb
    from narrob_agent.wordnet import wordnet

    kb = open_kb(kb_dir)
    compiled = compile_dir(aiml_dir or default_aiml_dir(), queries=query_names())
    store = SessionStore(sessions_dir if sessions_dir is not None else Path(kb.folder) / "sessions")
    engine = DialogueEngine(compiled, query=KBQueries(kb, wordnet), store=store)
    sim = None
    if robot:
        os.environ.setdefault("MUJOCO_GL", "egl")
        from narrob_agent.robot.sim import SimPepper

        sim = SimPepper()
    try:
        from narrob_agent.narrate import Annotator  # noqa: F401 - only to know it is there
        annotator = _LazyAnnotator(kb)
    except ImportError:
        annotator = None
    return Agent(engine, kb, sim, source, annotator)
