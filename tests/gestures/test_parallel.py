"""Work on threads gives the serial answer, in order; a failure anywhere is the caller's."""

import numpy as np
import pytest

from narrob_agent.gestures.parallel import each, each_in_order, idle_processors


def test_each_keeps_the_order_and_the_answers_on_any_number_of_threads():
    items = list(range(40))
    want = [float(np.sqrt(np.arange(5000) * i).sum()) for i in items]
    for threads in (1, 2, 4):
        assert each(items, lambda i: float(np.sqrt(np.arange(5000) * i).sum()), threads) == want
    assert 1 <= idle_processors() <= 4


def test_in_order_as_they_are_done_an_error_in_its_place_and_an_early_close_drops_the_rest():
    import threading
    import time

    started: list[int] = []
    lock = threading.Lock()

    def work(i: int) -> int:
        with lock:
            started.append(i)
        time.sleep(0.002 * (i % 3))   # finished out of order
        if i == 7:
            raise ValueError("item 7")
        return i * i

    for threads in (1, 2, 3):
        got = []
        with pytest.raises(ValueError, match="item 7"):
            for value in each_in_order(list(range(20)), work, threads):
                got.append(value)
        assert got == [i * i for i in range(7)]
    started.clear()

    def slow(i: int) -> int:
        started.append(i)
        time.sleep(0.005)
        return i

    pieces = each_in_order(list(range(200)), slow, 2)
    assert [next(pieces), next(pieces)] == [0, 1]
    pieces.close()
    assert len(started) < 100      # the items not started were dropped (200 would take a second)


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


def _spiky_take():
    """Three performers one after the other, 5 % spikes, and a second with nobody there."""
    from narrob_agent.gestures.demo import performer_arrays

    parts = [performer_arrays(name, duration_s=8.0, seed=i, spike_rate=0.05)
             for i, name in enumerate(("wave", "point", "wave"))]
    t = np.concatenate([p[0] + 8.0 * i for i, p in enumerate(parts)])
    pos, quat, conf, oconf = (np.concatenate([p[j] for p in parts]) for j in (1, 2, 3, 4))
    pos[300:330] = np.nan
    return t, pos, quat, conf, oconf


def test_a_piece_is_kept_only_when_it_continues_the_piece_before():
    from narrob_agent.gestures import GesturePipeline, pipeline
    from narrob_agent.gestures.skeleton import part_valid

    t, pos, quat, conf, oconf = _spiky_take()
    arrays = (t, pos, quat, conf, oconf, part_valid(pos, conf))
    whole = GesturePipeline()._run(*arrays).commands.angles_rad
    kept = refused = 0
    for margin in (2, 8, 30, 60):          # short margins often leave a state behind
        for p in range(70, len(t) - 10, 23):
            m = p - margin
            first = GesturePipeline()._run(*(a[:p] for a in arrays))
            second = GesturePipeline()._run(*(a[m:] for a in arrays))
            assert np.array_equal(first.commands.angles_rad, whole[:p])      # every stage is causal
            if pipeline._continues(first, 0, second, m, p, 5, 5):
                kept += 1
                assert np.array_equal(second.commands.angles_rad[margin:], whole[p:]), (margin, p)
            else:
                refused += 1
    assert kept > 40 and refused > 20


def test_map_in_pieces_writes_what_one_run_writes(tmp_path, monkeypatch):
    from narrob_agent.gestures import GesturePipeline, open_source, pipeline
    from narrob_agent.gestures.skeleton import SkeletonFrame
    from narrob_agent.gestures.sources import frame_to_json

    t, pos, quat, conf, oconf = _spiky_take()
    path = tmp_path / "take.jsonl"
    path.write_text("".join(frame_to_json(SkeletonFrame(*f)) + "\n" for f in zip(t, pos, quat, conf, oconf)))
    monkeypatch.setattr(pipeline, "MAP_BLOCK", 64)
    checks: list[bool] = []
    continues = pipeline._continues
    monkeypatch.setattr(pipeline, "_continues", lambda *args: checks.append(continues(*args)) or checks[-1])
    outputs, told = [], []
    # One run; pieces on one thread and on two; pieces run again (a margin too short to tell).
    for threads, piece, margin in ((1, 10_000, 300), (1, 150, 60), (2, 150, 60), (2, 150, 3)):
        monkeypatch.setattr(pipeline, "idle_processors", lambda threads=threads: threads)
        monkeypatch.setattr(pipeline, "PIECE_FRAMES", piece)
        monkeypatch.setattr(pipeline, "LEAD_IN_FRAMES", margin)
        chunks: list[bytes] = []
        checks.clear()
        assert pipeline.map_to_jsonl(open_source(f"jsonl:{path}", keep_untracked=True), GesturePipeline(),
                                     chunks.append) == len(t)
        outputs.append(b"".join(chunks))
        told.append((checks.count(True), checks.count(False)))
    assert outputs[0].count(b"\n") == len(t) and outputs[0] == outputs[1] == outputs[2] == outputs[3]
    assert told[0] == (0, 0) and told[1][0] >= 3 and told[3][1] >= 3    # the pieces were checked, some refused


def test_a_piece_whose_despiker_saw_too_few_frames_is_not_kept():
    """A lead-in where the head is lost (someone is there, but those frames are not despiked):
    the later run's despiker has too few samples to reject the jump one run rejects."""
    from narrob_agent.gestures import GesturePipeline, pipeline
    from narrob_agent.gestures.demo import performer_arrays
    from narrob_agent.gestures.skeleton import J, part_valid

    t, pos, quat, conf, oconf = performer_arrays("wave", 8.0, seed=0, spike_rate=0.0, noise_m=0.0)
    start, seam = 100, 112
    hand = pos[start, J.RIGHT_HAND].copy()
    pos[start - 4:start + 1, J.RIGHT_HAND] = hand
    pos[start + 1:seam, J.RIGHT_HAND] = hand + [0.1, 0.0, 0.0]
    pos[seam:, J.RIGHT_HAND] = hand + [0.257, 0.0, 0.0]
    conf[start + 1:seam - 1, J.HEAD] = 0.0
    arrays = (t, pos, quat, conf, oconf, part_valid(pos, conf))
    whole = GesturePipeline()._run(*arrays).commands.angles_rad
    first = GesturePipeline()._run(*(a[:seam] for a in arrays))
    second = GesturePipeline()._run(*(a[start:] for a in arrays))
    assert not np.array_equal(second.commands.angles_rad[seam - start:], whole[seam:])   # it differs...
    assert not pipeline._continues(first, 0, second, start, seam, 5, 5)                   # ...so it is not kept


def test_in_order_threads_work_only_a_little_ahead_of_a_slow_reader():
    import threading
    import time

    started: list[int] = []
    lock = threading.Lock()

    def work(i: int) -> int:
        with lock:
            started.append(i)
        return i

    seen = []
    for value in each_in_order(list(range(50)), work, 2):
        time.sleep(0.002)      # the reader is slower than the work
        with lock:
            seen.append(len(started) - value)
    assert max(seen) <= 5 and sorted(started) == list(range(50))
