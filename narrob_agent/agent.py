"""The agent: carries out what dialogue turns ask for.

It receives its collaborators (the dialogue engine, the knowledge base, the robot, the
skeleton source spec, a story annotator) and owns the loop of one user turn: ask the engine,
carry out each action through the gesture, ontology and narration parts, report each
action's declared outcome back to the engine (predicates and an ``<event>``), and collect
everything the robot said.

A story is told by the :class:`~narrob_agent.narrate.storyteller.Storyteller` in the
background: ``StartNarration`` returns at once, the conversation goes on, and what the
storyteller does reaches the engine as ``<event>`` s ("narration finished" when the story
really ends) and reaches subscribers as :class:`AgentEvent` s (the chat UI, ``narrob say``,
the service).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from narrob_agent.dialogue import actions as A
from narrob_agent.dialogue.engine import DialogueEngine, TurnResult
from narrob_agent.errors import NarrobError
from narrob_agent.narrate.expression import express
from narrob_agent.narrate.storyteller import StoryEvent, Storyteller, shared
from narrob_agent.subscribers import Subscribers

log = logging.getLogger(__name__)

#: Most engine round trips (turn + reported outcomes) for one user turn.
MAX_ROUNDS = 12
#: "slower" and "faster" change the story's speed by these factors.
SPEED_STEPS = {"slower": 0.8, "faster": 1.25}
#: Seconds of motion the head and lights get to settle on a new mood.
MOOD_SETTLE_S = 0.3


@dataclass(frozen=True)
class AgentTurn:
    """Everything one user turn produced: what the robot said, in order, and what it did."""

    replies: tuple[str, ...]
    actions: tuple[A.Action, ...]
    state: str

    @property
    def text(self) -> str:
        return "\n".join(self.replies)


@dataclass(frozen=True)
class AgentEvent:
    """What happens in a session between turns: ``reply`` (said later, e.g. "The end. Did you
    like the story?"), ``story`` (a :class:`StoryEvent` in ``story``), ``state`` (the
    dialogue state changed to ``state``)."""

    session: str
    kind: str
    text: str = ""
    story: StoryEvent | None = None
    state: str = ""

    def to_json(self) -> dict:
        out: dict = {"session": self.session, "kind": self.kind}
        if self.text:
            out["text"] = self.text
        if self.story is not None:
            out["story"] = self.story.to_json()
        if self.state:
            out["state"] = self.state
        return out


class _Stopped(NarrobError):
    """The user stopped what the robot was doing (Esc, the stop button)."""


class _Settler:
    """Lets the head and the lights settle on a new mood in the background, on the wall clock.

    A turn that changes the mood is answered at once (a robot speaks while it turns its head),
    and many sessions greeting at once do not each hold a turn thread while one robot moves
    for 0.3 s after the other. Any other motion (a gesture, a playback, a story) takes over:
    the settling stops first, so the robot's clock is never stepped by two movers at once.
    """

    CHUNK_S = 0.02

    def __init__(self, robot):
        self._robot = robot
        self._cond = threading.Condition()
        self._left = 0.0          # seconds of settling still asked for
        self._stepping = False    # a chunk is being stepped now
        self._thread: threading.Thread | None = None

    def settle(self, seconds: float) -> None:
        with self._cond:
            self._left = max(self._left, seconds)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, daemon=True, name="narrob-settle")
                self._thread.start()
            self._cond.notify_all()

    def yield_to_motion(self) -> None:
        """Stop settling and wait for the chunk being stepped (called by any other mover)."""
        if threading.current_thread() is self._thread:
            return
        with self._cond:
            self._left = 0.0
            while self._stepping:
                self._cond.wait()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the robot has settled; False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: self._left <= 0 and not self._stepping, timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                if self._left <= 0:
                    self._thread = None
                    self._cond.notify_all()
                    return
                chunk = min(self.CHUNK_S, self._left)
                self._left -= chunk
                self._stepping = True
            try:
                self._robot.step(chunk, realtime=True)
            except Exception:  # noqa: BLE001 - a robot that failed: stop settling, say why
                log.warning("the robot did not settle on its mood", exc_info=True)
                with self._cond:
                    self._left = 0.0
            finally:
                with self._cond:
                    self._stepping = False
                    self._cond.notify_all()


class _Interruptible:
    """The agent's view of the robot: a step raises :class:`_Stopped` once ``flag`` is set,
    so a gesture or a playback in progress ends at its next frame; it takes the robot over
    from a mood still settling."""

    def __init__(self, robot, flag: threading.Event, settler: _Settler | None = None):
        self._robot, self._flag, self._settler = robot, flag, settler

    def __getattr__(self, name):
        return getattr(self._robot, name)

    def step(self, seconds: float, realtime: bool = False) -> None:
        if self._flag.is_set():
            raise _Stopped("stopped")
        if self._settler is not None:
            self._settler.yield_to_motion()
        self._robot.step(seconds, realtime=realtime)


class _Capture:
    """One recording in progress: frames from the source drive the robot (mimic, mode 0).

    A file or ``demo:`` source is finite: the whole of it is the gesture, kept in the
    session's folder (``keep``) when the recording starts and replayed when it stops, so a
    scripted dialogue is deterministic and another process can finish it. A live ``nite:``
    stream is followed in a thread from start to stop.
    """

    def __init__(self, spec: str, robot, keep: Path | None = None, realtime: bool = False):
        from narrob_agent.gestures.sources import open_source

        self.spec, self.robot, self.realtime = spec, robot, realtime
        source = open_source(spec)
        # A nite: stream, a FIFO or a device is live: it is followed from start to stop,
        # never read whole (an endless pipe would fill the memory).
        self.live = spec.startswith("nite:") or bool(getattr(source, "live", False))
        self._stop = threading.Event()
        self._result: object | None = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if self.live:
            self.source = source
            self._frames_iter = iter(self.source)
            self._thread = threading.Thread(target=self._run, daemon=True, name="narrob-capture")
            self._thread.start()
            return
        frames = list(source)
        if not frames:
            raise NarrobError(f"{spec}: the source has no frames")
        self._frames_list = frames
        if keep is not None:
            from narrob_agent.fileio import atomic_write_text
            from narrob_agent.gestures.sources import frame_to_json

            atomic_write_text(keep, "".join(frame_to_json(f) + "\n" for f in frames))

    @classmethod
    def resume(cls, kept: Path, robot, realtime: bool = False) -> _Capture:
        """The finite capture another process started (its frames kept in ``kept``)."""
        return cls(f"jsonl:{kept}?time_unit=s", robot, None, realtime)

    def _frames(self):
        frames = self._frames_iter if self.live else iter(self._frames_list)
        for frame in frames:
            if self._stop.is_set():
                return
            yield frame

    def _run(self) -> None:
        try:
            if self.robot is not None:
                from narrob_agent.gestures.modes import mimic

                self._result = mimic(self._frames(), self.robot, realtime=self.realtime).recording
            else:  # no robot to mirror the user: map the frames to angles only
                from narrob_agent.gestures.pipeline import GesturePipeline
                from narrob_agent.gestures.records import Recording

                frames = list(self._frames())
                if frames:
                    pipe = GesturePipeline()
                    cmds = pipe.run(frames)
                    self._result = Recording.from_angles(cmds.times_s, cmds.angles_rad, source=self.spec,
                                                         config=pipe.config())
        except BaseException as exc:  # noqa: BLE001 - reported by stop()
            self._error = exc

    def stop(self):
        """The recording (or None when no frame was tracked)."""
        if self.live:
            self._stop.set()
            if self._thread is not None:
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
        annotator: the story annotator (``annotate_text(text)`` -> sentence annotations).
        evaluator: who labels gestures in the knowledge base.
        realtime: the robot moves on the wall clock (a conversation) rather than as fast as
            it can (scripted dialogues, tests).
        voice: the storyteller's voice (None: silent).
        captures_dir: where a session's recording in progress and its last recording are
            kept between processes (None: in memory only).
    """

    def __init__(self, engine: DialogueEngine, kb=None, robot=None, source: str = "demo:come-here",
                 annotator=None, evaluator: str = "user", *, realtime: bool = False, voice=None,
                 captures_dir: str | Path | None = None, owns_robot: bool = False):
        self.engine, self.kb = engine, kb
        self.robot = shared(robot)
        self.source, self.annotator, self.evaluator = source, annotator, evaluator
        self.realtime = realtime
        self.captures_dir = Path(captures_dir) if captures_dir is not None else None
        self._owns_robot = owns_robot
        self._captures: dict[str, _Capture] = {}
        self._last: dict[str, object] = {}   # session -> its last Recording
        self._abort = threading.Event()
        # On the wall clock a new mood settles in the background (see _Settler); as fast as
        # the machine can, it is stepped in the turn (deterministic for scripts and tests).
        self._settler = _Settler(self.robot) if self.robot is not None and realtime else None
        self._motion = _Interruptible(self.robot, self._abort, self._settler) if self.robot is not None else None
        self._subscribers: Subscribers[AgentEvent] = Subscribers("an agent subscriber")
        self._story_session: str | None = None
        self.teller = Storyteller(self.robot, annotator, voice=voice, recordings=kb, realtime=realtime)
        self.teller.subscribe(self._on_story)

    # -- subscribers ------------------------------------------------------------------------
    def subscribe(self, callback: Callable[[AgentEvent], None]) -> Callable[[], None]:
        """Call ``callback(event)`` for every :class:`AgentEvent` (from the thread where it
        happens); returns the function that unsubscribes it."""
        return self._subscribers.add(callback)

    def _publish(self, event: AgentEvent) -> None:
        self._subscribers.publish(event)

    # -- turns ------------------------------------------------------------------------------
    def handle(self, session_id: str, text: str) -> AgentTurn:
        """One user turn, with every action carried out and every outcome answered. Returns
        promptly: a story it starts goes on in the background."""
        return self.finish(session_id, self.begin(session_id, text))

    def begin(self, session_id: str, text: str, wait: bool = True) -> TurnResult:
        """The first half of :meth:`handle`: the dialogue's answer, its actions not yet
        carried out. ``wait=False`` raises :class:`~narrob_agent.dialogue.Busy` instead of
        waiting for another thread (see :meth:`DialogueEngine.turn`)."""
        return self.engine.turn(session_id, text, wait=wait)

    def finish(self, session_id: str, result: TurnResult) -> AgentTurn:
        """The second half of :meth:`handle`: ``result``'s actions carried out (the robot
        moves: this may take seconds) and their outcomes answered; at once when it asks for
        none."""
        if result.actions:
            self._abort.clear()
        replies, done, state = self._answer(session_id, [result])
        return AgentTurn(tuple(replies), tuple(done), state)

    def open_session(self, session_id: str) -> None:
        """Read the session's log now, so that :meth:`begin` with ``wait=False`` can answer."""
        self.engine.open_session(session_id)

    def prepare(self) -> None:
        """Load what answering loads on first use (WordNet, the stories' profiles): seconds,
        once, so that no user's turn waits for it."""
        self.engine.prepare()

    def _answer(self, session_id: str, pending: list[TurnResult]) -> tuple[list[str], list[A.Action], str]:
        """Answer ``pending`` and the outcomes of the actions they ask for: the replies, the
        actions done and the state after the last answer."""
        replies: list[str] = []
        done: list[A.Action] = []
        rounds = 0
        state = pending[0].state
        while pending:
            result = pending.pop(0)
            state = result.state
            rounds += 1
            if result.reply:
                replies.append(result.reply)
            for action in result.actions:
                done.append(action)
                for outcome, predicates in self._carry_out(session_id, action):
                    if rounds < MAX_ROUNDS:
                        pending.append(self.engine.report(session_id, outcome, predicates))
        return replies, done, state

    def _report_later(self, session: str, outcome: str, predicates: dict | None = None) -> None:
        """An outcome that happened between turns: its replies and state go to subscribers."""
        before = self.engine.state(session)
        try:
            replies, _done, after = self._answer(session, [self.engine.report(session, outcome, predicates)])
        except Exception:
            log.exception("reporting %r failed", outcome)
            return
        for reply in replies:
            self._publish(AgentEvent(session, "reply", text=reply))
        if after != before:
            self._publish(AgentEvent(session, "state", state=after))

    def handle_and_wait(self, session_id: str, text: str, timeout: float | None = 600.0) -> AgentTurn:
        """:meth:`handle`, then wait for the story it started to end: the turn's replies, the
        sentences told (as one reply) and what was said afterwards (scripted dialogues)."""
        events: list[AgentEvent] = []
        unsubscribe = self.subscribe(events.append)
        try:
            turn = self.handle(session_id, text)
            self.wait_idle(session_id, timeout)
        finally:
            unsubscribe()
        mine = [e for e in events if e.session == session_id]
        told = [e.story.text for e in mine if e.story is not None and e.story.kind == "sentence_started"]
        later = [e.text for e in mine if e.kind == "reply"]
        replies = turn.replies + ((" ".join(told),) if told else ()) + tuple(later)
        return AgentTurn(replies, turn.actions, self.engine.state(session_id))

    def stop(self, session_id: str | None = None) -> None:
        """Stop whatever the robot is doing (the Esc key): the story being told (the dialogue
        hears "narration stopped") and a gesture or playback in progress."""
        self._abort.set()
        if self._settler is not None:
            self._settler.yield_to_motion()
        session = self._story_session
        if self.teller.state in ("telling", "paused") and (session_id is None or session == session_id):
            self.teller.stop()
            if session is not None:
                self._report_later(session, "narration stopped")

    def wait_idle(self, session_id: str, timeout: float | None = None) -> bool:
        """Wait until no story is being told for ``session_id``; True when none is."""
        if self._settler is not None:
            self._settler.wait(timeout)
        if self._story_session != session_id:
            return True
        return self.teller.wait(timeout)

    def warm_up(self) -> None:
        """Build the story annotator in the background (it loads a parser), so the first
        story starts without that wait."""
        annotator = self.annotator
        if annotator is not None and hasattr(annotator, "annotate_text"):
            threading.Thread(target=_quietly, args=(annotator.annotate_text, "Hello."), daemon=True,
                             name="narrob-warm-up").start()

    def close(self) -> None:
        """Stop the story and any live capture; close the robot when the agent opened it."""
        if self._settler is not None:
            self._settler.yield_to_motion()
        self.teller.close()
        for capture in list(self._captures.values()):
            if capture.live:
                try:
                    capture.stop()
                except Exception:
                    log.warning("a live capture did not stop cleanly", exc_info=True)
        self._captures.clear()
        self.engine.store.close()
        if self._owns_robot and self.robot is not None:
            self.robot.close()

    # -- the storyteller's events -------------------------------------------------------------
    def _on_story(self, event: StoryEvent) -> None:
        session = self._story_session
        if session is None:
            return
        self._publish(AgentEvent(session, "story", story=event))
        if event.kind == "finished":
            self._report_later(session, "narration finished", {"mood": event.mood or "neutral"})
        elif event.kind == "failed":
            self._report_later(session, "narration failed", {"narration_error": event.text})

    # -- actions --------------------------------------------------------------------------
    def _carry_out(self, session: str, action: A.Action) -> list[tuple[str, dict | None]]:
        """Do one action; the [(outcome event, predicates)] to report.

        The outcomes come from the action's declaration: its success event with the
        predicates the handler returns, or its failure event with the message in its error
        predicate. Predicates without a declared event are set directly.
        """
        decl = action.declaration
        handler = getattr(self, f"_do_{decl.name}")
        try:
            predicates = handler(session, action)
        except NarrobError as exc:
            # An expected outcome the dialogue answers ("no story is being told"): not a
            # warning on the user's terminal.
            log.info("%s failed: %s", action, exc)
            if isinstance(exc, _Stopped):
                self._settle()
            return self._failed(decl, str(exc))
        except Exception as exc:  # a collaborator's bug must not end the conversation
            log.exception("%s failed", action)
            return self._failed(decl, f"{type(exc).__name__}: {exc}")
        if decl.success is not None:
            return [(decl.success, predicates)]
        if predicates:
            self.engine.set_predicates(session, predicates)
        return []

    @staticmethod
    def _failed(decl: A.Declaration, message: str) -> list[tuple[str, dict | None]]:
        message = " ".join(message.split())[:200]
        if decl.failure is None or decl.error is None:
            return []
        return [(decl.failure, {decl.error: message})]

    def _settle(self) -> None:
        """After a stopped gesture: the arms back at rest."""
        if self.robot is None:
            return
        from narrob_agent.narrate.player import rest

        rest(self.robot)
        self.robot.step(0.6, realtime=self.realtime)

    def _quiet_story(self) -> None:
        """A gesture asked for during a story: the story pauses first (one body, one motion)."""
        if self.teller.state == "telling":
            self.teller.pause()

    # -- recordings kept between processes ------------------------------------------------------
    def _kept(self, session: str, what: str) -> Path | None:
        if self.captures_dir is None:
            return None
        return self.captures_dir / f"{session}.{what}"

    def _forget_kept(self, session: str, *whats: str) -> None:
        for what in whats:
            path = self._kept(session, what)
            if path is not None:
                path.unlink(missing_ok=True)

    def _last_recording(self, session: str):
        recording = self._last.get(session)
        kept = self._kept(session, "last.json")
        if recording is None and kept is not None and kept.is_file():
            from narrob_agent.gestures.records import load_recording

            recording = self._last[session] = load_recording(kept)
        return recording

    def _do_StartRecording(self, session, action):
        self._quiet_story()
        previous = self._captures.pop(session, None)
        if previous is not None and previous.live:  # its reader thread would run on
            try:
                previous.stop()
            except Exception:
                log.warning("an unfinished recording could not be stopped cleanly", exc_info=True)
        self._forget_kept(session, "capture.jsonl", "live")
        if self.captures_dir is not None:
            self.captures_dir.mkdir(parents=True, exist_ok=True)
        capture = _Capture(self.source, self._motion, self._kept(session, "capture.jsonl"), self.realtime)
        self._captures[session] = capture
        live = self._kept(session, "live")
        if capture.live and live is not None:
            from narrob_agent.fileio import atomic_write_text

            atomic_write_text(live, self.source + "\n")

    def _do_StopRecording(self, session, action):
        capture = self._captures.pop(session, None)
        if capture is None:
            kept, live = self._kept(session, "capture.jsonl"), self._kept(session, "live")
            if kept is not None and kept.is_file():
                capture = _Capture.resume(kept, self._motion, self.realtime)
            elif live is not None and live.is_file():
                self._forget_kept(session, "live")
                raise NarrobError("the live stream was being recorded by another process, which has ended; "
                                  "a live stream needs one process across the turns (narrob chat, or the service)")
            else:
                raise NarrobError("I was not recording")
        recording = capture.stop()
        self._forget_kept(session, "capture.jsonl", "live")
        frames = recording.frame_count if recording is not None else 0
        if recording is not None and frames:
            self._last[session] = recording
            kept = self._kept(session, "last.json")
            if kept is not None:
                from narrob_agent.gestures.records import save_recording

                save_recording(recording, kept)
        return {"recording_frames": frames}

    def _do_DiscardRecording(self, session, action):
        self._last.pop(session, None)
        capture = self._captures.pop(session, None)
        if capture is not None and capture.live:
            capture.stop()
        self._forget_kept(session, "capture.jsonl", "live", "last.json")

    def _play(self, recording) -> None:
        if self._motion is None:
            return
        from narrob_agent.gestures.modes import playback

        self._quiet_story()
        playback(recording, self._motion, realtime=self.realtime)  # type: ignore[arg-type]  # a Robot by duck typing

    def _do_PlayBack(self, session, action):
        recording = self._last_recording(session)
        if recording is None:
            raise NarrobError("there is no recording to play back")
        self._play(recording)

    def _gesture_name(self, gesture: str) -> str:
        """A gesture's name from its name or one of its labels."""
        try:
            return self.kb.gesture(gesture).name
        except NarrobError:
            found = self.kb.find(label=gesture)
            if not found:
                raise NarrobError(f"I do not know a gesture called {gesture!r}") from None
            return found[0].name

    def _recording_of(self, gesture: str):
        """The recording of a gesture given by name, or else by label."""
        return self.kb.load_recording(self._gesture_name(gesture))

    def _do_PerformGesture(self, session, action):
        self._play(self._recording_of(action.gesture))

    def _saved(self, undo) -> None:
        """Save the knowledge base; when that fails, ``undo()`` the change in memory first."""
        try:
            self.kb.save()
        except Exception:
            try:
                undo()
            except NarrobError:
                log.warning("could not undo an unsaved change to the knowledge base", exc_info=True)
            raise

    def _snapshot(self, name: str):
        """What :meth:`_restore` needs to put gesture ``name`` back after a removal."""
        info = self.kb.gesture(name)
        labels = [lab for lab in self.kb.labels() if lab.gesture == name]
        return info, self.kb.load_recording(name), labels

    def _restore(self, snapshot) -> None:
        info, recording, labels = snapshot
        self.kb.add_gesture(recording, name=info.name, type=list(info.types), emotions=info.emotions)
        for lab in labels:
            self.kb.add_label(info.name, lab.text, evaluator=lab.evaluator, synset=lab.synset,
                              created=lab.created)

    def _do_LabelLastRecording(self, session, action):
        recording = self._last_recording(session)
        if recording is None:
            raise NarrobError("there is no recording to label")
        old = [self._snapshot(g.name) for g in self.kb.find(label=action.label)] if action.replace else []
        for snapshot in old:
            self.kb.remove(snapshot[0].name)
        info = self.kb.add_gesture(recording, label=action.label, evaluator=self.evaluator)

        def undo():
            # Not saved: take the gesture out again, so the user's next label (the dialogue
            # asks again) does not leave a second copy of it in the knowledge base.
            self.kb.remove(info.name)
            for snapshot in old:
                self._restore(snapshot)

        self._saved(undo)
        self._last.pop(session, None)
        self._forget_kept(session, "last.json")
        lemma = info.lemmas[0] if info.lemmas else ""
        return {"last_gesture": info.name, "last_label": action.label, "last_lemma": lemma,
                "replaced": ", ".join(s[0].name for s in old)}

    def _do_RenameGesture(self, session, action):
        old = self._gesture_name(action.gesture)
        info = self.kb.rename(old, action.new_name)
        self._saved(lambda: self.kb.rename(info.name, old))
        return {"last_gesture": info.name}

    def _do_AddLabel(self, session, action):
        name = self._gesture_name(action.gesture)
        label = self.kb.add_label(name, action.label, evaluator=self.evaluator)
        self._saved(lambda: self.kb.remove_label(name, label.text))
        return {"last_gesture": name, "last_label": label.text}

    def _do_RemoveLabel(self, session, action):
        name = self._gesture_name(action.gesture)
        removed = self.kb.remove_label(name, action.label)
        self._saved(lambda: [self.kb.add_label(name, r.text, evaluator=r.evaluator, synset=r.synset,
                                               created=r.created) for r in removed])
        return {"last_gesture": name, "last_label": removed[0].text}

    def _do_DeleteGesture(self, session, action):
        name = self._gesture_name(action.gesture)
        snapshot = self._snapshot(name)
        self.kb.remove(name)
        self._saved(lambda: self._restore(snapshot))
        return {"last_gesture": name}

    # -- the story ------------------------------------------------------------------------------
    def _do_StartNarration(self, session, action):
        from narrob_agent.ontology import find_story

        title, text = find_story(self.kb, action.story)
        head, sep, body = text.partition("\n\n")
        if sep and " ".join(head.split()) == title:
            # The title line has no full stop; give it one so it is told as a sentence of its own.
            text = _as_sentence(title) + "\n\n" + body
        self._story_session = session
        if self._settler is not None:
            self._settler.yield_to_motion()  # the storyteller moves the robot from here on
        self.teller.tell((title, text))
        return {"story_title": title}

    def _telling(self) -> str:
        state = self.teller.state
        if state not in ("telling", "paused"):
            raise NarrobError("no story is being told")
        return state

    def _do_StopNarration(self, session, action):
        if self.teller.state in ("telling", "paused"):
            self.teller.stop()

    def _do_PauseNarration(self, session, action):
        if self._telling() == "telling":
            self.teller.pause()

    def _do_ResumeNarration(self, session, action):
        if self._telling() == "paused":
            self.teller.resume()

    def _do_SkipSentence(self, session, action):
        self._telling()
        self.teller.next()

    def _do_BackSentence(self, session, action):
        self._telling()
        self.teller.back()

    def _do_RepeatSentence(self, session, action):
        self._telling()
        self.teller.repeat()

    def _do_RestartNarration(self, session, action):
        self._telling()
        self.teller.restart()

    def _do_NarrationSpeed(self, session, action):
        self._telling()
        speed = self.teller.set_speed(self.teller.speed * SPEED_STEPS[action.factor])
        return {"story_speed": f"{speed:.2f}"}

    def _express(self, emotion: str) -> None:
        if self._motion is None:
            return
        express(self.robot, emotion)
        if self.teller.state in ("telling", "paused"):
            return  # the storyteller moves the robot: the head follows the new target with it
        if self._settler is not None:
            self._settler.settle(MOOD_SETTLE_S)
            return
        try:
            self._motion.step(MOOD_SETTLE_S, realtime=self.realtime)
        except _Stopped:
            pass

    def _do_ExpressEmotion(self, session, action):
        self._express(action.emotion)
        return {"mood": action.emotion}


def _as_sentence(line: str) -> str:
    """A line ending like a sentence (a title gets a full stop)."""
    text = " ".join(line.split())
    return text if text[-1:] in ".!?\"'”" else text + "."


def _quietly(function, *args) -> None:
    try:
        function(*args)
    except Exception:
        log.warning("warming up failed", exc_info=True)


#: Annotators built in this process, by the labels they know (the last two): agents over the
#: same knowledge base (the service's, a test's, a script's) share one instead of loading the
#: parser, WordNet and the emotion model again.
_ANNOTATORS: dict[tuple, object] = {}
_ANNOTATORS_LOCK = threading.Lock()


def _annotator_for(labels) -> object:
    key = tuple((lab.gesture, lab.text, lab.lemma, lab.synset) for lab in labels)
    with _ANNOTATORS_LOCK:
        annotator = _ANNOTATORS.get(key)
        if annotator is None:
            from narrob_agent.narrate import Annotator

            annotator = Annotator(labels)
            while len(_ANNOTATORS) >= 2:
                _ANNOTATORS.pop(next(iter(_ANNOTATORS)))
            _ANNOTATORS[key] = annotator
        return annotator


class _LazyAnnotator:
    """Builds the story annotator on first use (it loads a parser), from the KB's labels."""

    def __init__(self, kb):
        self.kb = kb
        self._annotator = None
        self._labels = None
        self._lock = threading.Lock()

    def annotate_text(self, text: str):
        with self._lock:  # the warm-up thread and a first story may both come here
            labels = self.kb.labels()
            # A gesture labelled since the last story is used in the next one ("saved for
            # future storytelling"): the annotator is built again when the labels have changed.
            if self._annotator is None or labels != self._labels:
                self._annotator = _annotator_for(labels)
                self._labels = labels
            annotator = self._annotator
        return annotator.annotate_text(text)


def build_agent(kb_dir=None, *, source: str = "demo:come-here", sessions_dir=None, aiml_dir=None,
                robot: bool | str = True, realtime: bool = False, voice=None,
                robot_options: dict | None = None) -> Agent:
    """The agent with its real collaborators: the KB in ``kb_dir`` (None: the per-user one),
    the robot (``True`` or ``"sim"``: SimPepper; ``"naoqi:tcp://HOST:PORT"``; ``False``: none),
    the S-AIML in ``aiml_dir`` (default ``kb/aiml``), sessions in ``sessions_dir`` (default
    ``<kb>/sessions``, where recordings in progress are kept too), the story annotator, and
    ``voice`` for the stories (None: silent; ``"auto"``: the robot's own, else espeak-ng where
    the machine can play sound). ``realtime`` for a conversation with a person;
    ``robot_options`` go to :func:`~narrob_agent.robot.open_robot` for a NAOqi robot."""
    import os

    from narrob_agent.dialogue.engine import default_aiml_dir
    from narrob_agent.dialogue.events import SessionStore
    from narrob_agent.dialogue.queries import KBQueries, query_names
    from narrob_agent.dialogue.saiml import compile_dir
    from narrob_agent.ontology import open_kb
    from narrob_agent.wordnet import wordnet

    kb = open_kb(kb_dir)
    compiled = compile_dir(aiml_dir or default_aiml_dir(), queries=query_names())
    sessions = Path(sessions_dir) if sessions_dir is not None else Path(kb.folder) / "sessions"
    store = SessionStore(sessions)
    engine = DialogueEngine(compiled, query=KBQueries(kb, wordnet), store=store)
    body = None
    if robot:
        os.environ.setdefault("MUJOCO_GL", "egl")
        from narrob_agent.robot import open_robot

        spec = robot if isinstance(robot, str) else "sim"
        body = open_robot(spec, **(robot_options or {})) if spec.startswith("naoqi:") else open_robot(spec)
    if voice == "auto":  # the robot's own voice (a NAOqi robot's), else espeak-ng where it can sound
        from narrob_agent.narrate.storyteller import default_voice

        own = getattr(body, "voice", None)
        voice = own() if callable(own) else default_voice()
    return Agent(engine, kb, body, source, _LazyAnnotator(kb), realtime=realtime, voice=voice,
                 captures_dir=sessions, owns_robot=True)


__all__ = ["Agent", "AgentEvent", "AgentTurn", "build_agent"]
