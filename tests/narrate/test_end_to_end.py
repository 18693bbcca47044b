"""The issue's "done when" sentences against the real built-in knowledge base."""

from __future__ import annotations

import pytest

from narrob_agent.narrate import Annotator, to_paper

CINDERELLA = "When they were gone, Cinderella, whose heart was very sad, cried bitterly."
# The passage of Andersen's "The Real Princess" quoted in section 4.1 of the paper.
REAL_PRINCESS = (
    "One evening a fearful tempest arose, it thundered and lightened, and the rain poured down from "
    "the sky in torrents: besides, it was as dark as pitch. All at once there was heard a violent "
    "knocking at the door, and the old King, the Prince's father, went out himself to open it.")


@pytest.fixture(scope="module")
def kb_annotator(builtin_kb):
    return Annotator(builtin_kb.labels())


def test_cinderella_cries_at_the_root_and_is_sad(kb_annotator):
    (ann,) = kb_annotator.annotate_text(CINDERELLA)
    assert ann.gesture.gesture == "CryGesture" and ann.gesture.trigger_text == "cried"
    root = ann.sentence.tokens[ann.sentence.root]
    assert root.text == "cried" and ann.gesture.trigger_index == root.i
    assert ann.mood.emotion == "sadness" and ann.mood.weight > 0


def test_real_princess_thunders_and_hears(kb_annotator):
    anns = kb_annotator.annotate_text(REAL_PRINCESS)
    chosen = [(a.gesture.gesture, a.gesture.trigger_text) for a in anns if a.gesture]
    assert chosen == [("ThunderGesture", "thundered"), ("HearGesture", "heard")]
    paper = to_paper(anns)
    assert "gesture(ThunderGesture)" in paper and "gesture(HearGesture)" in paper


def test_every_kb_gesture_can_be_triggered_by_its_own_label(kb_annotator, builtin_kb):
    for info in builtin_kb.gestures():
        label = info.labels[0]
        anns = kb_annotator.annotate_text(f'"{label.capitalize()}!" she said.')
        found = {g.gesture for a in anns for g in a.gestures}
        assert info.name in found, (info.name, label, found)


def test_the_built_in_stories_annotate(kb_annotator):
    from narrob_agent.paths import builtin_kb_dir

    files = sorted((builtin_kb_dir() / "stories").glob("*.txt"))
    if not files:
        pytest.skip("no built-in stories in kb/stories")
    for path in files:
        anns = kb_annotator.annotate_text(path.read_text("utf-8"))
        assert anns and any(a.gesture for a in anns) and any(a.mood.emotion != "neutral" for a in anns)
