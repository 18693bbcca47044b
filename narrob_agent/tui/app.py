"""The chat front end: talk with NarRob in a terminal and watch the simulated Pepper.

The app is only a view. All library work (the agent: dialogue engine, knowledge base,
gesture capture and playback, the MuJoCo robot and its renderer) runs on one worker thread,
because MuJoCo's data and its GL context belong to one thread; results come back to the UI
as messages. ``app.tcss`` beside this file holds the looks.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
from collections.abc import Callable
from dataclasses import dataclass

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


@dataclass(frozen=True)
class TurnView:
    """What one turn shows: what the robot said, the actions it took, its state and camera frame."""

    user: str
    replies: tuple[str, ...]
    actions: tuple[str, ...]
    state: str
    frame: np.ndarray | None
    error: str | None = None


class RobotView(Widget):
    """The robot's camera frame, drawn with half blocks (two pixels a cell)."""

    frame: reactive[np.ndarray | None] = reactive(None, layout=False, always_update=True)
    _lines: list = []

    def watch_frame(self, frame: np.ndarray | None) -> None:
        # Convert once per frame, not once per drawn line.
        self._lines = [] if frame is None else image_to_lines(frame)

    def render_line(self, y: int) -> Strip:
        if y >= len(self._lines):
            return Strip.blank(self.size.width)
        return Strip(self._lines[y]).crop(0, self.size.width)

    def pixel_size(self) -> tuple[int, int]:
        """(width, height) in pixels that fill this widget."""
        return max(self.size.width, 16), max(self.size.height * 2, 16)


class NarrobApp(App):
    """NarRob in a terminal: a chat on the left, the robot on the right."""

    CSS_PATH = "app.tcss"
    TITLE = "NarRob"
    SUB_TITLE = "a storytelling robot"
    BINDINGS = [
        Binding("ctrl+q", "quit", "Quit"),
        Binding("ctrl+l", "clear", "Clear chat"),
        Binding("f2", "toggle_robot", "Robot view"),
    ]

    class TurnDone(Message):
        def __init__(self, view: TurnView) -> None:
            super().__init__()
            self.view = view

    def __init__(self, make_agent: Callable[[], object], session: str = "tui", show_robot: bool = True):
        super().__init__()
        self._make_agent = make_agent
        self._agent = None
        self.session = session
        self.show_robot = show_robot
        self.transcript: list[tuple[str, str]] = []   # (speaker, text), for the view and tests
        self.turns_shown = 0                            # turns whose results are on screen
        # One thread owns the agent, hence MuJoCo and its renderer.
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="narrob-agent")

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="main"):
            yield RichLog(id="chat", wrap=True, markup=False, highlight=False)
            with Vertical(id="side"):
                yield RobotView(id="robot")
                yield Static("starting...", id="status")
        yield Input(placeholder="Say something to NarRob (try: what stories do you know?)", id="prompt")
        yield Footer()

    def on_mount(self) -> None:
        self.query_one("#side").display = self.show_robot
        self.query_one(Input).focus()
        self._say("NarRob", "(waking up...)")
        # After the first layout, so the robot view knows its size.
        self.call_after_refresh(self.run_turn, GREETING, False)

    # -- the worker side --------------------------------------------------------------------
    def _turn_blocking(self, text: str, size: tuple[int, int]) -> TurnView:
        if self._agent is None:
            self._agent = self._make_agent()
        try:
            turn = self._agent.handle(self.session, text)
            frame = None
            robot = getattr(self._agent, "robot", None)
            if robot is not None and self.show_robot:
                frame = robot.render(*size, camera="front")
        except Exception as exc:  # noqa: BLE001 - shown to the user, the app carries on
            return TurnView(text, (), (), "?", None, error=str(exc) or type(exc).__name__)
        return TurnView(text, turn.replies, tuple(str(a) for a in turn.actions), turn.state, frame)

    @work(exclusive=False, group="turns")
    async def run_turn(self, text: str, echo: bool = True) -> None:
        if echo:
            self._say("You", text)
        size = self.query_one(RobotView).pixel_size()
        loop = asyncio.get_running_loop()
        view = await loop.run_in_executor(self._pool, self._turn_blocking, text, size)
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
        view = message.view
        self.turns_shown += 1
        if view.error:
            self._say("NarRob", f"(something went wrong: {view.error})")
            return
        for reply in view.replies:
            self._say("NarRob", reply)
        for action in view.actions:
            self.query_one("#chat", RichLog).write(Text(f"  * {action}", style="dim italic"))
        status = f"state: {view.state}\nsession: {self.session}"
        if view.actions:
            status += "\nlast: " + view.actions[-1]
        self.query_one("#status", Static).update(status)
        if view.frame is not None:
            self.query_one(RobotView).frame = view.frame

    def action_clear(self) -> None:
        self.query_one("#chat", RichLog).clear()

    def action_toggle_robot(self) -> None:
        side = self.query_one("#side")
        side.display = not side.display

    def on_unmount(self) -> None:
        def _close():
            robot = getattr(self._agent, "robot", None)
            if robot is not None:
                robot.close()

        self._pool.submit(_close)
        self._pool.shutdown(wait=True)
