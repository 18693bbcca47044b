"""Work on threads gives the serial answer, in order; a failure anywhere is the caller's."""

import numpy as np
import pytest

from narrob_agent.gestures.parallel import each, idle_processors


def test_each_keeps_the_order_and_the_answers_on_any_number_of_threads():
    items = list(range(40))
    want = [float(np.sqrt(np.arange(5000) * i).sum()) for i in items]
    for threads in (1, 2, 4):
        assert each(items, lambda i: float(np.sqrt(np.arange(5000) * i).sum()), threads) == want
    assert 1 <= idle_processors() <= 4


def test_a_declined_item_or_an_error_in_a_thread_reaches_the_caller():
    assert each(list(range(20)), lambda i: None if i == 13 else i, 3) is None

    def boom(i):
        if i == 7:
            raise ValueError("item 7")
        return i

    with pytest.raises(ValueError, match="item 7"):
        each(list(range(20)), boom, 3)


def test_blocks_written_behind_keep_their_order_and_the_first_write_error_stops_them():
    from narrob_agent.gestures.pipeline import _write_behind

    blocks = [bytes([i]) * 1000 for i in range(30)]
    got: list[bytes] = []
    _write_behind(got.append, iter(blocks))
    assert got == blocks

    written: list[bytes] = []

    def write(data):
        if len(written) == 3:
            raise BrokenPipeError("reader gone")
        written.append(data)

    with pytest.raises(BrokenPipeError):
        _write_behind(write, iter(blocks))
    assert written == blocks[:3]


def test_map_on_idle_processors_writes_the_same_lines(tmp_path, monkeypatch):
    from narrob_agent.gestures import GesturePipeline, open_source, pipeline
    from narrob_agent.gestures.demo import performer_frames
    from narrob_agent.gestures.sources import frame_to_json

    path = tmp_path / "take.jsonl"
    path.write_text("".join(frame_to_json(f) + "\n" for f in performer_frames("wave", duration_s=6.0)))
    monkeypatch.setattr(pipeline, "MAP_BLOCK", 16)   # some dozen blocks
    outputs = []
    for threads in (1, 2, 3):
        monkeypatch.setattr(pipeline, "idle_processors", lambda threads=threads: threads)
        chunks: list[bytes] = []
        assert pipeline.map_to_jsonl(open_source(f"jsonl:{path}", keep_untracked=True), GesturePipeline(),
                                     chunks.append) == 180
        outputs.append(b"".join(chunks))
    assert outputs[0].count(b"\n") == 180 and outputs[0] == outputs[1] == outputs[2]
