"""The chat app, driven headlessly: greeting, a question answered from the knowledge base,
the acquisition dialog with its actions, and the robot drawn in the side panel."""

from __future__ import annotations

import numpy as np

from textual.widgets import RichLog

from narrob_agent.agent import build_agent
from narrob_agent.tui import NarrobApp
from narrob_agent.tui.halfblock import UPPER_HALF, image_to_lines


async def _settle(pilot, turns: int) -> None:
    """Wait until ``turns`` turns (the greeting included) are on screen, however slow the machine."""
    for _ in range(600):
        await pilot.app.workers.wait_for_complete()
        await pilot.pause(0.05)
        if pilot.app.turns_shown >= turns:
            return
    raise AssertionError(f"only {pilot.app.turns_shown} of {turns} turns were shown")


def _app(tmp_path, robot: bool = True, realtime: bool = False) -> NarrobApp:
    return NarrobApp(lambda: build_agent(tmp_path / "kb", sessions_dir=tmp_path / "sessions", robot=robot,
                                         realtime=realtime),
                     show_robot=robot, warm_up=False)


def _said(app: NarrobApp, speaker: str = "NarRob") -> list[str]:
    return [text for who, text in app.transcript if who == speaker]


def test_half_blocks_carry_two_pixels_a_cell():
    image = np.zeros((4, 3, 3), np.uint8)
    image[0] = (255, 0, 0)   # top row red, second row black
    image[2, 2] = (0, 0, 255)
    lines = image_to_lines(image)
    assert len(lines) == 2
    assert ["".join(seg.text for seg in line) for line in lines] == [UPPER_HALF * 3] * 2
    first = lines[0][0]  # three equal cells are one segment
    assert first.text == UPPER_HALF * 3
    assert first.style.color.triplet == (255, 0, 0) and first.style.bgcolor.triplet == (0, 0, 0)
    assert [seg.text for seg in lines[1]] == [UPPER_HALF * 2, UPPER_HALF]
    assert lines[1][1].style.color.triplet == (0, 0, 255)


async def test_greets_and_answers_typed_questions(tmp_path):
    app = _app(tmp_path, robot=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await _settle(pilot, 1)
        assert any("NarRob" in line for line in _said(app))   # the greeting
        await pilot.press(*"what stories do you know", "enter")
        await _settle(pilot, 2)
        assert ("You", "what stories do you know") in app.transcript
        answer = _said(app)[-1].lower()
        stories = [c.label.lower() for c in app._agent.kb.stories()]
        assert stories and any(title in answer for title in stories)


async def test_acquisition_dialog_records_plays_back_and_draws_the_robot(tmp_path):
    app = _app(tmp_path, robot=True)
    async with app.run_test(size=(120, 40)) as pilot:
        await _settle(pilot, 1)
        view = app.query_one("#robot")
        for _ in range(200):  # the renderer's first frame
            if view.frame is not None:
                break
            await pilot.pause(0.05)
        assert view.frame is not None and view.frame.shape[1] == view.size.width
        before = view.frame.copy()
        for turns, line in enumerate(("NarRob, please pay attention to this new gesture", "End of gesture"), 2):
            await pilot.press(*line, "enter")
            await _settle(pilot, turns)
        chat = "\n".join(_said(app)).lower()
        assert "recording" in chat and "acquired a new gesture" in chat
        assert any(a.startswith("PlayBack") for a in _actions(app))
        # The robot moved while playing back, so the picture changed.
        assert np.abs(view.frame.astype(int) - before.astype(int)).mean() > 0.5
        status = str(app.query_one("#status").render())
        assert "state:" in status


def _actions(app: NarrobApp) -> list[str]:
    from narrob_agent.dialogue.events import ActionRequested  # noqa: F401 - the log's event type

    log = app.query_one("#chat", RichLog)
    return [strip.text.strip(" *") for strip in log.lines if strip.text.lstrip().startswith("*")]


# -- a story in the chat, on the robot's real-time clock -----------------------------------------
async def _until(pilot, test, timeout: float = 120.0, what: str = "") -> None:
    import time

    deadline = time.monotonic() + timeout
    while not test():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or test}")
        await pilot.pause(0.05)


class _Told:
    """Collects the sentences the agent reports told, to compare with the transcript."""

    def __init__(self, agent):
        self.sentences: list[str] = []
        self.stopped = None
        agent.subscribe(self._event)

    def _event(self, event):
        story = event.story
        if story is None:
            return
        if story.kind == "sentence_started":
            self.sentences.append(story.text)
        elif story.kind == "stopped":
            self.stopped = story


def _at_rest(robot) -> bool:
    from narrob_agent.robot.joints import REST_POSE

    angles = robot.angles()
    moving = max(abs(v) for v in robot.velocities().values())
    arms = [n for n in REST_POSE if n[0] in "LR" and "Hip" not in n and "Knee" not in n] + ["HeadYaw"]
    return moving < 0.05 and all(abs(angles[n] - REST_POSE[n]) < 0.02 for n in arms)


async def test_stop_two_seconds_into_a_story(tmp_path):
    app = _app(tmp_path, robot=True, realtime=True)
    async with app.run_test(size=(120, 40)) as pilot:
        await _settle(pilot, 1)
        told = _Told(app._agent)
        await pilot.press(*"tell me the story of the kitten", "enter")
        await _until(pilot, lambda: told.sentences, what="the first sentence")
        await pilot.pause(2.0)
        robot = app._agent.robot
        await pilot.press(*"stop")
        pressed = robot.time  # the turn is sent with the enter key
        await pilot.press("enter")
        await _until(pilot, lambda: told.stopped is not None, 30, "the story to stop")
        assert robot.time - pressed <= 0.5 + 0.25, "at rest within 0.5 s (plus the turn reaching it)"
        assert _at_rest(robot)
        await _settle(pilot, 3)
        said = _said(app)
        assert said[-1] == "All right, I stop here."
        story_lines = [line for line in said if line in told.sentences]
        assert story_lines == told.sentences and 1 <= len(told.sentences) < 10
        assert "The end. Did you like the story?" not in said
        assert "stopped" in str(app.query_one("#status").render())


async def test_pause_go_on_and_a_question_during_a_story(tmp_path):
    app = _app(tmp_path, robot=False, realtime=True)
    async with app.run_test(size=(120, 40)) as pilot:
        await _settle(pilot, 1)
        told = _Told(app._agent)
        await pilot.press(*"tell me the story of the kitten", "enter")
        await _until(pilot, lambda: len(told.sentences) >= 1, what="the first sentence")
        await pilot.press(*"wait", "enter")
        await _settle(pilot, 3)
        assert _said(app)[-1].startswith("All right, I am waiting")
        await _until(pilot, lambda: app.story_status.get("state") == "paused", 10, "paused")
        assert "paused" in str(app.query_one("#status").render())
        at = len(told.sentences)
        await pilot.press(*"go on", "enter")
        await _settle(pilot, 4)
        await _until(pilot, lambda: len(told.sentences) > at, 30, "the story to go on")
        await pilot.press(*"who is Milo?", "enter")
        await _settle(pilot, 5)
        answer = [line for line in _said(app) if line.endswith("Shall I go on?")]
        assert answer and "Milo" in answer[-1]
        assert app._agent.teller.state == "paused"
        await pilot.press(*"yes", "enter")
        await _settle(pilot, 6)
        at = len(told.sentences)
        await _until(pilot, lambda: len(told.sentences) > at, 30, "the story to go on after the question")
        await pilot.press("escape")
        await _until(pilot, lambda: app._agent.teller.state == "stopped", 10, "Esc to stop it")


async def test_the_robot_panel_moves_during_a_gesture(tmp_path):
    app = _app(tmp_path, robot=True, realtime=True)
    async with app.run_test(size=(120, 40)) as pilot:
        await _settle(pilot, 1)
        view = app.query_one("#robot")
        await _until(pilot, lambda: view.frame is not None, 60, "the first frame")
        first, n1 = view.frame.copy(), app.frames_shown
        await pilot.press(*"show me the cry gesture", "enter")
        # Polled with a deadline, not after a fixed pause (a loaded machine draws late): a
        # newer, different picture is on screen while the gesture's turn is still running.
        seen = []

        def moved_or_done() -> bool:
            if app.frames_shown > n1 and np.abs(view.frame.astype(int) - first.astype(int)).mean() > 0.1:
                seen.append(app.turns_shown)
            return bool(seen) or app.turns_shown >= 2

        await _until(pilot, moved_or_done, 60, "the robot's picture to change")
        assert seen and seen[0] < 2, "new frames were drawn while the turn was still running"
        await _settle(pilot, 2)


async def test_frames_arriving_while_the_app_closes_are_dropped(tmp_path):
    # The renderer's thread posts frames whenever the robot moves; quitting while it does
    # (Ctrl+Q during a gesture) must not fail on a robot view already taken down.
    import threading

    app = _app(tmp_path, robot=False)
    frame = np.zeros((8, 8, 3), np.uint8)
    lines = image_to_lines(frame)
    stop = threading.Event()

    def flood():
        for _ in range(20_000):  # a bounded burst; the app closes meanwhile
            if stop.is_set():
                break
            app.post_message(NarrobApp.Frame(frame, lines))

    sender = threading.Thread(target=flood, daemon=True)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            await _settle(pilot, 1)
            sender.start()  # and the app quits at once, frames still coming
    finally:
        stop.set()
        sender.join(5)
    assert not app.is_running and app.return_code in (0, None)
