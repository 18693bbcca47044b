"""Batches and the CLI: bad inputs give one clear line, the rest of the batch carries on.

Starting worker processes is what takes the time here (each loads the parser, WordNet and
the LSA space): the tests of several workers share one pool of two real workers.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from narrob_agent.cli import main
from narrob_agent.errors import NarrobError
from narrob_agent.narrate.batch import annotate_batch, collect_inputs, decode_story
from narrob_agent.narrate.parsing import MAX_PIECE_CHARS, split_pieces

CINDERELLA = "When they were gone, Cinderella, whose heart was very sad, cried bitterly.\n"


@pytest.fixture(scope="module")
def pool(plain_labels):
    from narrob_agent.narrate.batch import WorkerPool

    with WorkerPool(2, plain_labels) as workers:
        yield workers


@pytest.fixture()
def stories(tmp_path):
    folder = tmp_path / "stories"
    folder.mkdir()
    (folder / "cinderella.txt").write_text(CINDERELLA)
    (folder / "storm.txt").write_text("It thundered all night.\n\nThey heard the rain.\n")
    (folder / "empty.txt").write_bytes(b"")
    (folder / "binary.txt").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    (folder / "latin1.txt").write_bytes("Caf\xe9 au lait.".encode("latin-1"))
    return folder


def test_decode_story_messages():
    assert decode_story(b"", "a.txt") == ("", "a.txt: the file is empty; nothing to annotate")
    with pytest.raises(NarrobError, match=r"b.txt: looks like a binary file \(NUL byte at offset 2\)"):
        decode_story(b"ab\x00cd", "b.txt")
    with pytest.raises(NarrobError, match=r"c.txt: not valid UTF-8 \(byte 0xe9 at offset 8, line 3\)"):
        decode_story(b"one\n\ntwo\xe9", "c.txt")
    assert decode_story("Hello".encode("utf-8-sig"), "d.txt") == ("Hello", None)


def test_a_10_mb_file_is_read_and_cut_into_bounded_pieces():
    paragraph = "The miller's daughter spun straw into gold, and the king was glad. " * 40
    data = ("\n\n".join([paragraph] * 3800)).encode()
    assert len(data) > 10_000_000
    text, warning = decode_story(data, "big.txt")
    pieces = split_pieces(text)
    assert warning is None and max(len(p) for _, p in pieces) <= MAX_PIECE_CHARS
    assert sum(len(p) for _, p in pieces) >= len(text.replace("\n\n", "")) - 3800 * 2


def test_collect_inputs(stories, tmp_path):
    items = collect_inputs([str(stories), "-"])
    assert [i.out_name for i in items] == ["binary", "cinderella", "empty", "latin1", "storm", "stdin"]
    with pytest.raises(NarrobError, match="no such file"):
        collect_inputs([str(tmp_path / "missing.txt")])
    with pytest.raises(NarrobError, match="would both be written"):
        collect_inputs([str(stories / "storm.txt"), str(stories / "storm.txt")])


def test_batch_reports_bad_files_and_writes_the_good_ones(stories, tmp_path, plain_labels):
    out = tmp_path / "out"
    results = {r.name.rsplit("/", 1)[-1]: r for r in annotate_batch(
        collect_inputs([str(stories)]), plain_labels, fmt="jsonl", out_dir=out)}
    assert "binary file" in results["binary.txt"].error
    assert "not valid UTF-8" in results["latin1.txt"].error
    assert results["empty.txt"].error is None and "empty" in results["empty.txt"].warning
    assert (out / "empty.jsonl").read_text() == ""
    rows = [json.loads(line) for line in (out / "storm.jsonl").read_text().splitlines()]
    assert [g["gesture"] for r in rows for g in r["gestures"]] == ["ThunderGesture", "HearGesture"]
    assert sorted(p.name for p in out.iterdir()) == ["cinderella.jsonl", "empty.jsonl", "storm.jsonl"]


def test_two_workers_give_the_same_files_as_one(stories, tmp_path, plain_labels, pool):
    import multiprocessing

    good = [i for i in collect_inputs([str(stories)]) if i.out_name in ("cinderella", "storm")]
    list(annotate_batch(good, plain_labels, fmt="paper", out_dir=tmp_path / "j1", jobs=1))
    list(annotate_batch(good, plain_labels, fmt="paper", out_dir=tmp_path / "j2", pool=pool))
    assert len(multiprocessing.active_children()) >= 2  # the files were done in worker processes
    for name in ("cinderella.paper.txt", "storm.paper.txt"):
        assert (tmp_path / "j1" / name).read_text() == (tmp_path / "j2" / name).read_text()
    with pytest.raises(NarrobError, match="made for other labels"):
        list(annotate_batch(good, plain_labels[:2], fmt="paper", pool=pool))


def test_cli_annotates_files_and_stdin_with_the_built_in_kb(stories, tmp_path):
    runner = CliRunner()
    kb = str(tmp_path / "kb")
    result = runner.invoke(main, ["annotate", str(stories / "cinderella.txt"), "--kb", kb])
    assert result.exit_code == 0, result.output
    assert result.output.splitlines()[0].startswith('mood("SADNESS"') and "gesture(CryGesture)" in result.output
    result = runner.invoke(main, ["annotate", "-", "--format", "naoqi", "--kb", kb], input="It thundered.\n")
    assert result.exit_code == 0 and "^start(narrob/ThunderGesture) thundered." in result.output


def test_cli_batch_with_a_bad_file_exits_1_and_keeps_the_rest(stories, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["annotate", str(stories), "-o", str(out), "--format", "jsonl",
                                       "--kb", str(tmp_path / "kb")])
    assert result.exit_code == 1
    assert "error: " in result.output and "binary file" in result.output
    assert "annotated 3 of 5 stories" in result.output
    assert (out / "cinderella.jsonl").exists() and (out / "storm.jsonl").exists()


def test_cli_models_download_without_stanza_says_how_to_install():
    try:
        import stanza  # noqa: F401
        pytest.skip("stanza is installed here; the download itself needs the internet")
    except ImportError:
        pass
    result = CliRunner().invoke(main, ["models", "download"])
    assert result.exit_code == 2 and "narrob-agent[stanza]" in result.output


def test_a_large_story_is_split_over_workers_and_joined_in_order(tmp_path, plain_labels, monkeypatch, pool):
    from narrob_agent.narrate import batch

    monkeypatch.setattr(batch, "PART_CHARS", 200)  # the parent decides; workers only annotate parts
    story = tmp_path / "long.txt"
    paragraphs = [f"Paragraph {k}: it thundered, and they heard the rain." for k in range(40)]
    story.write_text("\n\n".join(paragraphs))
    items = collect_inputs([str(story)])
    (one,) = annotate_batch(items, plain_labels, fmt="jsonl", out_dir=tmp_path / "one", jobs=1)
    (two,) = annotate_batch(items, plain_labels, fmt="jsonl", out_dir=tmp_path / "two", pool=pool)
    assert one.error is None and two.error is None and one.sentences == two.sentences == 40
    assert (tmp_path / "one" / "long.jsonl").read_text() == (tmp_path / "two" / "long.jsonl").read_text()
    assert len(batch.split_for_workers(story.read_text())) > 5


def _sigterm_midway(anns):
    """Annotation chunks for ``_write`` that deliver a SIGTERM to this process after the first."""
    import os
    import signal

    yield anns
    os.kill(os.getpid(), signal.SIGTERM)
    yield anns


def test_a_worker_terminated_mid_write_leaves_no_file(tmp_path, annotator):
    # Pool workers turn SIGTERM (Pool.terminate after Ctrl-C) into SystemExit, so the atomic
    # writer removes its temporary file instead of leaving it behind.
    import signal

    from narrob_agent.narrate import batch

    anns = annotator.annotate_text(CINDERELLA)
    old = signal.signal(signal.SIGTERM, batch._raise_exit)
    try:
        with pytest.raises(SystemExit):
            batch._write(_sigterm_midway(anns), batch.StoryInput("a", None, "a"), "jsonl", str(tmp_path))
    finally:
        signal.signal(signal.SIGTERM, old)
    assert list(tmp_path.iterdir()) == []


def test_the_cli_stops_on_sigterm_like_on_ctrl_c(tmp_path, annotator):
    import signal

    from narrob_agent.cli.annotate import _interrupt_on_sigterm
    from narrob_agent.narrate import batch

    anns = annotator.annotate_text(CINDERELLA)
    old = signal.getsignal(signal.SIGTERM)
    try:
        _interrupt_on_sigterm()
        with pytest.raises(KeyboardInterrupt):
            batch._write(_sigterm_midway(anns), batch.StoryInput("a", None, "a"), "paper", str(tmp_path))
    finally:
        signal.signal(signal.SIGTERM, old)
    assert list(tmp_path.iterdir()) == []


def test_a_device_without_a_size_is_read_only_up_to_the_limit(monkeypatch):
    # /dev/zero's size is 0 and it never ends: it must not be read into memory whole.
    import os

    from narrob_agent.narrate import batch

    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero here")
    monkeypatch.setattr(batch, "MAX_FILE_BYTES", 1000)
    with pytest.raises(NarrobError, match="/dev/zero: more than the"):
        batch.read_story(batch.StoryInput("/dev/zero", Path("/dev/zero"), "zero"))


def test_an_output_folder_that_cannot_be_made_is_one_clear_line(stories, tmp_path, plain_labels):
    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file" / "out"  # under a file: no folder can be made there
    (result,) = annotate_batch(collect_inputs([str(stories / "storm.txt")]), plain_labels, fmt="paper",
                               out_dir=bad)
    assert result.error.endswith(f"cannot write the output ({bad}): Not a directory")
    cli = CliRunner().invoke(main, ["annotate", str(stories / "storm.txt"), "-o", str(bad),
                                    "--kb", str(tmp_path / "kb")])
    assert cli.exit_code == 2 and cli.output == f"error: {bad}: cannot make the output folder (Not a directory)\n"


def test_empty_standard_input_is_a_warning_and_a_bad_one_keeps_its_place(stories, plain_labels, monkeypatch):
    import io
    import sys

    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"")))
    (result,) = annotate_batch(collect_inputs(["-"]), plain_labels, fmt="paper")
    assert result.error is None and result.warning == "<stdin>: the file is empty; nothing to annotate"
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"\x00")))
    results = list(annotate_batch(collect_inputs([str(stories / "storm.txt"), "-"]), plain_labels, fmt="paper"))
    assert [r.name for r in results] == [str(stories / "storm.txt"), "<stdin>"]
    assert results[0].error is None and "binary file" in results[1].error


def test_a_worker_that_dies_fails_its_files_instead_of_hanging_the_batch(tmp_path, plain_labels):
    import multiprocessing
    import os
    import signal
    import threading
    import time

    for k in range(6):
        (tmp_path / f"s{k}.txt").write_text(CINDERELLA)
    results = []
    others = {p.pid for p in multiprocessing.active_children()}  # another test's pool, if any

    def new_workers():
        return [p for p in multiprocessing.active_children() if p.pid not in others]

    run = threading.Thread(target=lambda: results.extend(annotate_batch(
        collect_inputs([str(tmp_path)]), plain_labels, fmt="paper", out_dir=tmp_path / "out", jobs=2)))
    run.start()
    deadline = time.monotonic() + 60
    while not new_workers() and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(new_workers()[0].pid, signal.SIGKILL)  # as the OOM killer would
    run.join(120)
    assert not run.is_alive(), "the batch hung after a worker died"
    assert len(results) == 6 and any(r.error for r in results)
    assert all(r.error is None or "a worker process died" in r.error for r in results)


TALES = ("grimm_the_old_man_and_his_grandson.txt", "grimm_the_fox_and_the_cat.txt", "andersen_the_real_princess.txt")


def test_a_local_dask_cluster_writes_the_same_bytes_as_two_local_workers(shared_dir, tmp_path, plain_labels, pool,
                                                                         monkeypatch):
    """``--cluster local:2`` (two Dask worker processes; the text goes to them, the output
    comes back and is written here) against the same tales on two local workers; one Dask
    worker is killed after the first file, and its files are done again by the other. A large
    story goes to the cluster in parts cut at paragraph breaks, as to the local workers."""
    import multiprocessing
    import os
    import shutil
    import signal

    from narrob_agent.narrate import batch

    for copy in range(2):  # enough files that some are still to do when a worker dies
        for name in TALES:
            shutil.copy(shared_dir / "data" / "stories" / name, tmp_path / f"{copy}-{name}")
    # Above 2 x 1,200 bytes a story is large (the client decides; workers only annotate parts).
    monkeypatch.setattr(batch, "PART_CHARS", 1200)
    large = "\n\n".join((shared_dir / "data" / "stories" / name).read_text(encoding="utf-8").strip()
                        for name in TALES * 2)
    (tmp_path / "zz-large.txt").write_text(large, encoding="utf-8")
    cuts: list[int] = []
    split = batch.split_for_workers
    monkeypatch.setattr(batch, "split_for_workers", lambda text: cuts.append(len(split(text))) or split(text))
    items = collect_inputs([str(tmp_path)])
    before = {p.pid for p in multiprocessing.active_children()}  # the local pool's workers
    results = annotate_batch(items, plain_labels, fmt="jsonl", out_dir=tmp_path / "dask", cluster="local:2")
    on_cluster = [next(results)]
    workers = [p for p in multiprocessing.active_children() if p.pid not in before]
    assert len(workers) == 2, workers
    os.kill(workers[0].pid, signal.SIGKILL)  # as the OOM killer would
    on_cluster += list(results)
    assert len(cuts) == 1 and cuts[0] > 2, cuts  # the large story, in parts (the tales are whole)
    local = list(annotate_batch(items, plain_labels, fmt="jsonl", out_dir=tmp_path / "j2", pool=pool))
    assert [r.error for r in on_cluster] == [None] * len(items) == [None] * 7
    assert [r.sentences for r in on_cluster] == [r.sentences for r in local] and on_cluster[0].sentences > 5
    for item in items:
        out = item.out_name + ".jsonl"
        assert (tmp_path / "dask" / out).read_bytes() == (tmp_path / "j2" / out).read_bytes(), out


def test_the_lsa_space_is_built_before_a_batch_only_for_the_mood_detector_that_uses_it(monkeypatch):
    from narrob_agent.narrate import batch, emotion
    from narrob_agent.narrate.pipeline import AnnotatorConfig

    built: list = []
    monkeypatch.setattr(emotion, "lsa_space", lambda config=None, *a, **k: built.append(config))
    batch._ensure_shared_caches(AnnotatorConfig())
    assert built == []  # the default mood detector: no seconds spent on an LSA space
    batch._ensure_shared_caches(AnnotatorConfig(mood="paper"))
    assert len(built) == 1
