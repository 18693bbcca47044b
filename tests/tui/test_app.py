"""The chat app, driven headlessly: greeting, a question answered from the knowledge base,
the acquisition dialog with its actions, and the robot drawn in the side panel."""

from __future__ import annotations

import numpy as np
import pytest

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


def _app(tmp_path, robot: bool = True) -> NarrobApp:
    return NarrobApp(lambda: build_agent(tmp_path / "kb", sessions_dir=tmp_path / "sessions", robot=robot),
                     show_robot=robot)


def _said(app: NarrobApp, speaker: str = "NarRob") -> list[str]:
    return [text for who, text in app.transcript if who == speaker]


def test_half_blocks_carry_two_pixels_a_cell():
    image = np.zeros((4, 3, 3), np.uint8)
    image[0] = (255, 0, 0)   # top row red, second row black
    lines = image_to_lines(image)
    assert len(lines) == 2 and len(lines[0]) == 3
    cell = lines[0][0]
    assert cell.text == UPPER_HALF
    assert cell.style.color.triplet == (255, 0, 0) and cell.style.bgcolor.triplet == (0, 0, 0)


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

    log = app.query_one("#chat")
    return [strip.text.strip(" *") for strip in log.lines if strip.text.lstrip().startswith("*")]
