"""The chat front end: talk with NarRob in a terminal and watch the simulated Pepper.

The app is only a view over the agent. Three kinds of thread do the work, none of them the
UI's: one worker runs the turns (the agent: dialogue, knowledge base, gesture capture and
playback), the storyteller tells a story in its own thread, and a renderer thread draws the
robot whenever its clock has moved (mimic, playback, a gesture, a story), at up to
:data:`FPS` frames a second. Everything comes back to the UI as messages, so typing is never
blocked. ``app.tcss`` beside this file holds the looks.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rich.text import Text
from textual import on, work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.reactive import reactive
from textual.strip import Strip
from textual.widget import Widget
from textual.widgets import Footer, Header, Input, RichLog, Static

from narrob_agent.tui.halfblock import image_to_lines

GREETING = "hello"
#: The robot panel's highest frame rate (frames are drawn only while the robot moves).
FPS = 15.0


@dataclass(frozen=True)
class TurnView:
    """What one turn shows: what the robot said, the actions it took and its state."""

    user: str
    replies: tuple[str, ...]
    actions: tuple[str, ...]
    state: str
    error: str | None = None


class RobotView(Widget):
    """The robot's camera frame, drawn with half blocks (two pixels a cell)."""

    frame: reactive[np.ndarray | None] = reactive(None, layout=False, always_update=True)
    _lines: tuple = ()  # replaced per instance by show()

    def show(self, frame: np.ndarray, lines: list) -> None:
        """A frame and its cells, converted already (in the renderer's thread)."""
        self._lines = tuple(lines)
        self.frame = frame

    def watch_frame(self, frame: np.ndarray | None) -> None:
        if frame is None:
            self._lines = ()

    def render_line(self, y: int) -> Strip:
        if y >= len(self._lines):
            return Strip.blank(self.size.width)
        return Strip(self._lines[y]).crop(0, self.size.width)

    def pixel_size(self) -> tuple[int, int]:
        """(width, height) in pixels that fill this widget."""
        return max(self.size.width, 16), max(self.size.height * 2, 16)


class Renderer:
    """Draws the robot in its own thread whenever the robot's clock has moved, and hands
    each frame to ``show`` (at most ``fps`` a second). One thread renders, always the same
    one: a GL context belongs to the thread that made it."""

    def __init__(self, robot, size: Callable[[], tuple[int, int]], show: Callable[[np.ndarray], None],
                 fps: float = FPS):
        self.robot, self.size, self.show, self.period = robot, size, show, 1.0 / fps
        self._stop = threading.Event()
        self._wake = threading.Event()
        self.frames = 0
        self._thread = threading.Thread(target=self._run, daemon=True, name="narrob-render")
        self._thread.start()

    def refresh(self) -> None:
        """Draw the next frame even if the robot has not moved (a resize, the first frame)."""
        self._wake.set()

    def _run(self) -> None:
        last = None
        try:
            while not self._stop.is_set():
                started = time.perf_counter()
                now = self.robot.time
                if now != last or self._wake.is_set():
                    self._wake.clear()
                    last = now
                    try:
                        frame = self.robot.render(*self.size(), camera="front")
                    except Exception:  # noqa: BLE001 - no picture this time; the chat goes on
                        frame = None
                    if frame is not None:
                        self.frames += 1
                        self.show(frame)
                self._stop.wait(max(self.period - (time.perf_counter() - started), 0.005))
        finally:
            if self.frames:
                # The renderer's GL context belongs to this thread: release it here (SimPepper's
                # close() releases its renderers; it makes new ones if rendered again).
                try:
                    self.robot.close()
                except Exception:
                    logging.getLogger(__name__).debug("closing the renderer failed", exc_info=True)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


class NarrobApp(App):
    """NarRob in a terminal: a chat on the left, the robot, the story's status and its
    subtitle on the right."""

    CSS_PATH = "app.tcss"
    TITLE = "NarRob"
    SUB_TITLE = "a storytelling robot"
    BINDINGS: ClassVar[list] = [
        Binding("escape", "stop", "Stop"),
        Binding("ctrl+q", "quit", "Quit"),
        Binding("ctrl+l", "clear", "Clear chat"),
        Binding("f2", "toggle_robot", "Robot view"),
    ]

    class TurnDone(Message):
        def __init__(self, view: TurnView) -> None:
            super().__init__()
            self.view = view

    class AgentSaid(Message):
        """An agent event (a story sentence, a word, a reply said later, a state)."""

        def __init__(self, event) -> None:
            super().__init__()
            self.event = event

    class Frame(Message):
        def __init__(self, frame: np.ndarray, lines: list) -> None:
            super().__init__()
            self.frame, self.lines = frame, lines

    def __init__(self, make_agent: Callable[[], object], session: str = "tui", show_robot: bool = True,
                 warm_up: bool = True):
        super().__init__()
        self._warm_up = warm_up  # load the story annotator in the background at start
        self._make_agent = make_agent
        self._agent = None
        self.session = session
        self.show_robot = show_robot
        self.transcript: list[tuple[str, str]] = []   # (speaker, text), for the view and tests
        self.turns_shown = 0                            # turns whose results are on screen
        self.frames_shown = 0                           # robot frames drawn
        self.story_status: dict = {}                    # the story being told, as the status shows it
        self.renderer: Renderer | None = None
        self._state = "?"
        self._last_action = ""
        self._in_flight = 0                              # turns sent, not yet shown
        self._held: list = []                            # agent events that came meanwhile
        # One thread runs the turns; the storyteller and the renderer have their own.
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="narrob-agent")

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="main"):
            with Vertical(id="left"):
                yield RichLog(id="chat", wrap=True, markup=False, highlight=False)
                yield Static("", id="subtitle")
            with Vertical(id="side"):
                yield RobotView(id="robot")
                yield Static("starting...", id="status")
        yield Input(placeholder="Say something to NarRob (try: tell me a story; Esc stops it)", id="prompt")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#side").display = self.show_robot
        self.query_one(Input).focus()
        self._say("NarRob", "(waking up...)")
        # After the first layout, so the robot view knows its size.
        self.call_after_refresh(self.run_turn, GREETING, False)

    # -- the worker side --------------------------------------------------------------------
    def _agent_ready(self):
        if self._agent is None:
            agent = self._make_agent()
            subscribe = getattr(agent, "subscribe", None)
            if subscribe is not None:
                subscribe(lambda event: self.post_message(self.AgentSaid(event)))
            robot = getattr(agent, "robot", None)
            if robot is not None and self.show_robot:
                view = self.query_one(RobotView)
                self.renderer = Renderer(robot, view.pixel_size,
                                         lambda f: self.post_message(self.Frame(f, image_to_lines(f))))
                self.renderer.refresh()
            warm = getattr(agent, "warm_up", None)
            if warm is not None and self._warm_up:
                warm()
            self._agent = agent
        return self._agent

    def _turn_blocking(self, text: str) -> TurnView:
        try:
            turn = self._agent_ready().handle(self.session, text)
        except Exception as exc:  # noqa: BLE001 - shown to the user, the app carries on
            return TurnView(text, (), (), "?", error=str(exc) or type(exc).__name__)
        return TurnView(text, turn.replies, tuple(str(a) for a in turn.actions), turn.state)

    @work(exclusive=False, group="turns")
    async def run_turn(self, text: str, echo: bool = True) -> None:
        if echo:
            self._say("You", text)
        self._in_flight += 1
        loop = asyncio.get_running_loop()
        view = await loop.run_in_executor(self._pool, self._turn_blocking, text)
        self.post_message(self.TurnDone(view))

    # -- the UI side ------------------------------------------------------------------------
    def _say(self, speaker: str, text: str) -> None:
        self.transcript.append((speaker, text))
        line = Text()
        line.append(f"{speaker}: ", style="bold cyan" if speaker == "NarRob" else "bold green")
        line.append(text)
        self.query_one("#chat", RichLog).write(line)

    @on(Input.Submitted, "#prompt")
    def _submitted(self, event: Input.Submitted) -> None:
        text = event.value.strip()
        event.input.value = ""
        if text:
            self.run_turn(text)

    def on_narrob_app_turn_done(self, message: TurnDone) -> None:
        if not self.is_running:  # closing: the widgets are gone, late messages are dropped
            return
        view = message.view
        self.turns_shown += 1
        self._in_flight = max(self._in_flight - 1, 0)
        try:
            self._turn_done(view)
        finally:
            if not self._in_flight:
                held, self._held = self._held, []
                for said in held:
                    self.on_narrob_app_agent_said(said)

    def _turn_done(self, view: TurnView) -> None:
        if view.error:
            self._say("NarRob", f"(something went wrong: {view.error})")
            return
        for reply in view.replies:
            self._say("NarRob", reply)
        for action in view.actions:
            self.query_one("#chat", RichLog).write(Text(f"  * {action}", style="dim italic"))
        self._state = view.state
        if view.actions:
            self._last_action = view.actions[-1]
        self._show_status()

    def on_narrob_app_agent_said(self, message: AgentSaid) -> None:
        if not self.is_running:  # closing: the widgets are gone, late messages are dropped
            return
        event = message.event
        if getattr(event, "session", self.session) != self.session:
            return
        if self._in_flight:  # said while a turn runs: shown after the turn's own replies
            self._held.append(message)
            return
        if event.kind == "reply":
            self._say("NarRob", event.text)
        elif event.kind == "state":
            self._state = event.state
        elif event.kind == "story" and event.story is not None:
            self._story(event.story)
        self._show_status()

    def _story(self, story) -> None:
        status = self.story_status
        kind = story.kind
        if kind == "story_started":
            status.clear()
            status.update(title=story.story, total=story.total or 0, index=-1, state="telling")
        elif kind == "sentence_started":
            status.update(title=story.story, index=story.index, total=story.total or 0, mood=story.mood,
                          text=story.text, state="telling")
            self._say("NarRob", story.text)
            self._subtitle(story.text, None)
        elif kind == "word" and story.span is not None and story.index == status.get("index"):
            self._subtitle(status.get("text", ""), story.span)
        elif kind in ("paused", "resumed"):
            status["state"] = "paused" if kind == "paused" else "telling"
        elif kind in ("stopped", "finished", "failed"):
            status["state"] = kind
            self._subtitle("", None)
            if kind != "finished":
                note = "(the story stopped)" if kind == "stopped" else f"(the story failed: {story.text})"
                self.query_one("#chat", RichLog).write(Text(f"  {note}", style="dim italic"))

    def _subtitle(self, text: str, span: tuple[int, int] | None) -> None:
        line = Text(text, style="italic")
        if span is not None:
            line.stylize("bold reverse", span[0], span[1])
        self.query_one("#subtitle", Static).update(line)

    def _show_status(self) -> None:
        lines = [f"state: {self._state}   session: {self.session}"]
        s = self.story_status
        if s:
            total, index = s.get("total", 0), s.get("index", -1)
            done = index + 1 if s.get("state") != "finished" else total
            width = 24
            filled = round(width * done / total) if total else 0
            lines.append(f"story: {s.get('title', '')} ({s.get('state', '')})")
            lines.append(f"sentence {max(index, 0) + 1} of {total}   mood: {s.get('mood') or 'neutral'}")
            lines.append("[" + "#" * filled + "-" * (width - filled) + "]")
        elif self._last_action:
            lines.append("last: " + self._last_action)
        self.query_one("#status", Static).update("\n".join(lines))

    def on_narrob_app_frame(self, message: Frame) -> None:
        if not self.is_running:  # closing: the widgets are gone, late messages are dropped
            return
        self.frames_shown += 1
        self.query_one(RobotView).show(message.frame, message.lines)

    def action_stop(self) -> None:
        """Esc: stop whatever the robot does (a story, a gesture), without blocking the UI."""
        agent = self._agent
        stop = getattr(agent, "stop", None)
        if stop is not None:
            threading.Thread(target=stop, args=(self.session,), daemon=True, name="narrob-stop").start()

    def action_clear(self) -> None:
        self.query_one("#chat", RichLog).clear()

    def action_toggle_robot(self) -> None:
        side = self.query_one("#side")
        side.display = not side.display

    def on_resize(self) -> None:
        if self.renderer is not None:
            self.renderer.refresh()

    def on_unmount(self) -> None:
        renderer, self.renderer = self.renderer, None

        def _close():
            if renderer is not None:
                renderer.close()
            close = getattr(self._agent, "close", None)
            if close is not None:
                close()
            else:
                robot = getattr(self._agent, "robot", None)
                if robot is not None:
                    robot.close()

        self._pool.submit(_close)
        self._pool.shutdown(wait=True)
