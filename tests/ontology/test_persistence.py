"""Persistence that loses nothing: round trips through a new process, SIGKILL during saves,
the write lock, and refusing to overwrite another process's save."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.ontology import KnowledgeBase, open_kb
from narrob_agent.ontology.storage import locked

from .conftest import builtin_gestures, make_recording

REPO = Path(__file__).resolve().parents[2]
EMOTION_CYCLE = ("joy", "sadness", "fear", "anger", "surprise", "disgust", "neutral")
TYPE_CYCLE = ("iconic", "metaphoric", "deictic", "beat", "emblem")
WORDS = ("wave", "cry", "jump", "think", "run", "sleep", "laugh", "shout", "dance", "swim")

# Prints everything a user could notice about a knowledge base, as JSON.
_DUMP = textwrap.dedent("""
    import hashlib, json, sys
    from narrob_agent.ontology import open_kb
    kb = open_kb(sys.argv[1])
    out = {"gestures": [g.__dict__ for g in kb.gestures()],
           "labels": [[l.gesture, l.text, l.lemma, l.synset, l.evaluator, l.created.isoformat()]
                      for l in kb.labels()],
           "recordings": {g.name: [kb.load_recording(g.name).angles().round(9).tolist(),
                                   hashlib.sha256(kb.recording_file(g.name).read_bytes()).hexdigest()]
                          for g in kb.gestures()}}
    print(json.dumps(out, default=list, sort_keys=True))
""")


def _dump_in_new_process(folder: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _DUMP, str(folder)], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_200_labelled_recordings_survive_a_new_process(empty_kb):
    kb = empty_kb
    for i in range(200):
        word = WORDS[i % len(WORDS)]
        kb.add_gesture(make_recording(i), label=f"{word} {i}", type=TYPE_CYCLE[i % 5],
                       emotions=[EMOTION_CYCLE[i % 7]], evaluator="alice")
        if i % 3 == 0:
            kb.add_label(f"{word.capitalize()}{i}Gesture", word, evaluator="bob")
    kb.save()
    expected = {"gestures": [g.__dict__ for g in kb.gestures()],
                "labels": [[lab.gesture, lab.text, lab.lemma, lab.synset, lab.evaluator, lab.created.isoformat()]
                           for lab in kb.labels()]}
    got = _dump_in_new_process(kb.folder)
    assert len(got["gestures"]) == 200 and len(got["labels"]) == 200 + 67
    assert json.loads(json.dumps(expected, default=list, sort_keys=True)) == \
        {"gestures": got["gestures"], "labels": got["labels"]}
    for g in kb.gestures():
        angles, digest = got["recordings"][g.name]
        assert angles == kb.load_recording(g.name).angles().round(9).tolist()
        assert digest == kb.ontology[g.name].hasRecording.sha256
    assert {g["lemmas"][0] for g in got["gestures"]} == set(WORDS)


_WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[3])
    from tests.ontology.conftest import make_recording
    from narrob_agent.ontology import open_kb
    kb = open_kb(sys.argv[1])
    start = int(sys.argv[2])
    for i in range(start, start + 10_000):
        # No label: the lemma lookup would load WordNet (seconds) and this test is about saving.
        kb.add_gesture(make_recording(i), name=f"Run{i}Gesture", type="beat", emotions=["joy"])
        kb.save()
        print(f"saved {i}", flush=True)
""")


def test_sigkill_during_saves_never_loses_a_reported_save(tmp_path: Path):
    folder = tmp_path / "kb"
    open_kb(folder)  # initialised from the built-in one, so each save writes a real ontology
    rng = random.Random(20261213)
    reported: set[int] = set()
    start = 0
    for _round in range(5):
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(folder), str(start), str(REPO)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
        first = proc.stdout.readline()  # the writer is in its loop of saves from here on
        assert first.startswith("saved"), proc.stderr.read()
        reported.add(int(first.split()[1]))
        time.sleep(rng.uniform(0.0, 0.4))
        os.kill(proc.pid, signal.SIGKILL)
        rest, _err = proc.communicate(timeout=30)
        reported |= {int(line.split()[1]) for line in rest.splitlines() if line.startswith("saved ")}
        kb = KnowledgeBase(folder)  # loadable every time
        names = {g.name for g in kb.gestures()}
        missing = [i for i in reported if f"Run{i}Gesture" not in names]
        assert not missing, f"round {_round}: reported saved but lost: {missing}"
        assert [p for p in kb.integrity() if "has no label" not in p] == []
        start = max(reported) + 2  # the killed writer may have been saving max+1
    assert len(reported) >= 4


def test_a_second_writer_waits_then_gets_a_clear_error(builtin_kb):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent("""
            import sys, time
            from pathlib import Path
            from narrob_agent.ontology.storage import locked
            with locked(Path(sys.argv[1])):
                print("locked", flush=True)
                time.sleep(float(sys.argv[2]))
        """), str(builtin_kb.folder), "30"], stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert holder.stdout.readline().strip() == "locked"
        builtin_kb.lock_timeout_s = 0.3
        builtin_kb.add_label("CryGesture", "sob")
        with pytest.raises(NarrobError, match=rf"locked by another process \(pid {holder.pid}\)"):
            builtin_kb.save()
    finally:
        holder.kill()
        holder.wait()
    builtin_kb.save()  # the lock is free again; nothing was lost meanwhile
    assert open_kb(builtin_kb.folder).find(label="sob")


def test_the_waiting_writer_proceeds_when_the_lock_is_released(builtin_kb):
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent("""
            import sys, time
            from pathlib import Path
            from narrob_agent.ontology.storage import locked
            with locked(Path(sys.argv[1])):
                print("locked", flush=True)
                time.sleep(0.5)
        """), str(builtin_kb.folder)], stdout=subprocess.PIPE, text=True, cwd=REPO)
    assert holder.stdout.readline().strip() == "locked"
    builtin_kb.add_label("CryGesture", "sob")
    builtin_kb.save()  # waits for the holder, then saves
    holder.wait()
    assert open_kb(builtin_kb.folder).find(label="sob")


def test_a_save_over_another_processs_save_merges_both(builtin_kb):
    other = KnowledgeBase(builtin_kb.folder)
    other.add_label("CryGesture", "sob", evaluator="other")
    other.save()
    builtin_kb.add_label("WaveGesture", "hi")
    added = builtin_kb.add_gesture(make_recording(3), label="jump for joy")
    builtin_kb.save()  # reloads the other's save and makes its own two changes again on it
    again = open_kb(builtin_kb.folder)
    assert again.find(label="sob") and again.find(label="hi")
    assert again.gesture(added.name).labels == ("jump for joy",)
    assert again.integrity() == [] or all("has no label" in p for p in again.integrity())
    assert again.stray_files() == []
    builtin_kb.add_label("WaveGesture", "howdy")  # the merged one goes on working
    builtin_kb.save()
    assert open_kb(builtin_kb.folder).find(label="howdy")


def test_a_change_that_no_longer_applies_refuses_the_save_and_keeps_the_file(builtin_kb):
    other = KnowledgeBase(builtin_kb.folder)
    other.remove("CryGesture")
    other.save()
    before = builtin_kb.owl_path.read_bytes()
    builtin_kb.add_label("CryGesture", "sob")
    with pytest.raises(NarrobError, match=r"changed by another process .*no gesture named 'CryGesture'"):
        builtin_kb.save()
    assert builtin_kb.owl_path.read_bytes() == before
    assert builtin_kb.find(label="sob")  # still in memory, as before the save


# Forks 20 processes that run `narrob kb add` / `narrob kb label` at the same moment. WordNet
# and the imports are loaded once before the fork (20 cold starts would take minutes on a
# busy machine); each child then opens, changes and saves the knowledge base on its own.
_CROWD = textwrap.dedent("""
    import json, os, sys
    from narrob_agent.cli import main
    from narrob_agent.ontology.lemmas import lemma_and_sense
    folder, recordings, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    lemma_and_sense("sob")
    start_r, start_w = os.pipe()
    pids = []
    for i in range(n):
        pid = os.fork()
        if pid == 0:
            os.close(start_w)
            os.read(start_r, 1)
            if i % 2:
                args = ["kb", "--kb", folder, "label", "CryGesture", f"sob{i}", "--evaluator", f"person{i}"]
            else:
                args = ["kb", "--kb", folder, "add", f"{recordings}/move{i}.json", "--label", f"move {i}",
                        "--evaluator", f"person{i}"]
            code = 0
            try:
                main(args, prog_name="narrob")
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        pids.append(pid)
    os.close(start_r)
    os.write(start_w, b"x" * n)
    print(json.dumps([os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in pids]))
""")


@pytest.mark.slow
def test_twenty_processes_adding_and_labelling_at_once_lose_nothing(builtin_kb, tmp_path: Path):
    from narrob_agent.gestures.records import save_recording

    recordings = tmp_path / "in"
    recordings.mkdir()
    for i in range(0, 20, 2):
        save_recording(make_recording(i), recordings / f"move{i}.json")
    out = subprocess.run([sys.executable, "-c", _CROWD, str(builtin_kb.folder), str(recordings), "20"],
                         capture_output=True, text=True, cwd=REPO, timeout=300)
    assert out.returncode == 0, out.stderr
    codes = json.loads(out.stdout.strip().splitlines()[-1])
    assert codes == [0] * 20, out.stdout + out.stderr
    kb = open_kb(builtin_kb.folder)
    cry = kb.gesture("CryGesture").labels
    assert all(f"sob{i}" in cry for i in range(1, 20, 2)), cry
    for i in range(0, 20, 2):
        assert kb.find(label=f"move {i}"), i
    assert len(kb.gestures()) == builtin_gestures() + 10
    assert kb.stray_files() == [] and [p for p in kb.integrity() if "has no label" not in p] == []


def test_lock_is_reentrant_across_knowledge_bases_only_by_waiting(tmp_path: Path):
    with locked(tmp_path):
        kb = KnowledgeBase.create(tmp_path / "inner")
        kb.save()  # a different folder, a different lock
    assert (tmp_path / "inner" / "narrob.owl").exists()


def test_rename_and_remove_persist(builtin_kb):
    builtin_kb.rename("CryGesture", "WeepGesture")
    builtin_kb.remove("WaveGesture")
    recording = builtin_kb.folder / "recordings" / "hello.json"
    assert recording.exists()  # removed on save, not before
    builtin_kb.save()
    assert not recording.exists()
    again = open_kb(builtin_kb.folder)
    assert [g.name for g in again.find(lemma="cry")] == ["WeepGesture"]
    assert again.load_recording("WeepGesture").frame_count == again.gesture("WeepGesture").frame_count
    with pytest.raises(NarrobError, match="no gesture named 'WaveGesture'"):
        again.gesture("WaveGesture")
    assert not again.find(label="hello")
    assert again.integrity() == [] and again.stray_files() == []
    with pytest.raises(NarrobError, match="already has an entity named 'ThunderGesture'"):
        again.rename("WeepGesture", "ThunderGesture")
    with pytest.raises(NarrobError, match="already has an entity named 'joy'"):
        again.rename("WeepGesture", "joy")


def _everything(kb: KnowledgeBase):
    return (kb.gestures(), kb.labels(), kb.concepts(),
            sorted(kb.run_query("gestures_by_emotion", emotion="joy")))


def test_the_quadstore_snapshot_loads_what_the_owl_file_says(builtin_kb):
    builtin_kb.add_gesture(make_recording(1), label="jump", type="iconic", emotions=["joy"])
    builtin_kb.save()
    snapshots = list((builtin_kb.folder / ".cache").glob("quadstore-*.sqlite3"))
    assert len(snapshots) == 1  # written by the save, the old one removed
    cached = KnowledgeBase(builtin_kb.folder)
    assert cached.loaded_from_cache
    for snapshot in snapshots:
        snapshot.unlink()
    parsed = KnowledgeBase(builtin_kb.folder)
    assert not parsed.loaded_from_cache
    assert _everything(cached) == _everything(parsed) == _everything(builtin_kb)


def test_an_edited_owl_file_is_parsed_again_not_taken_from_the_snapshot(builtin_kb):
    assert KnowledgeBase(builtin_kb.folder).loaded_from_cache
    text = builtin_kb.owl_path.read_text()
    builtin_kb.owl_path.write_text(text.replace(">thunder<", ">lightning<"))  # as Protégé might
    again = KnowledgeBase(builtin_kb.folder)
    assert not again.loaded_from_cache
    assert again.find(label="lightning") and not again.find(label="thunder")


def test_a_damaged_snapshot_falls_back_to_the_owl_file(builtin_kb):
    for snapshot in (builtin_kb.folder / ".cache").glob("quadstore-*.sqlite3"):
        snapshot.write_bytes(b"not sqlite")
    again = KnowledgeBase(builtin_kb.folder)
    assert not again.loaded_from_cache and len(again.gestures()) == builtin_gestures()
    assert KnowledgeBase(builtin_kb.folder).loaded_from_cache  # rewritten


def test_bulk_and_single_gesture_infos_agree(builtin_kb):
    singles = [builtin_kb.gesture(g.name) for g in builtin_kb.find(type="emblem")]
    builtin_kb._info.clear()
    builtin_kb._build_all_infos()
    assert [builtin_kb._info[g.name] for g in singles] == singles


@pytest.mark.slow
def test_an_acquisition_dialog_saves_its_gesture_after_another_process_changed_the_kb(builtin_kb):
    """The agent's LabelLastRecording saves through the merge: the recorded gesture is kept."""
    from narrob_agent.agent import build_agent

    agent = build_agent(builtin_kb.folder, source="demo:come-here", robot=False)
    try:
        for text in ("NarRob, please pay attention to this new gesture", "End of gesture", "Yes, it has"):
            agent.handle("lab", text)
        other = KnowledgeBase(builtin_kb.folder)  # someone else labels a gesture meanwhile
        other.add_label("CryGesture", "sob", evaluator="someone else")
        other.save()
        turn = agent.handle("lab", "The gesture can be labelled with beckoning wave")
        assert any("saved" in reply for reply in turn.replies), turn.replies
    finally:
        agent.close()
    again = open_kb(builtin_kb.folder)
    assert again.find(label="sob") and again.find(label="beckoning wave")


def test_an_untouched_per_user_copy_follows_a_newer_builtin_kb(tmp_path):
    """An upgrade's gestures reach a user who has not changed their knowledge base; a user's
    own changes are never overwritten."""
    import shutil

    from narrob_agent.ontology import storage

    shipped = tmp_path / "shipped"
    shutil.copytree(storage.builtin_owl_dir(), shipped, ignore=shutil.ignore_patterns(".*"))
    mine, theirs = tmp_path / "mine", tmp_path / "theirs"
    storage.initialise(mine, shipped)
    storage.initialise(theirs, shipped)
    (theirs / storage.OWL_NAME).write_bytes((theirs / storage.OWL_NAME).read_bytes() + b"\n<!-- learned -->\n")
    assert not storage.refresh_builtin(mine, shipped)  # nothing new yet

    newer = (shipped / storage.OWL_NAME).read_bytes() + b"\n<!-- a newer release -->\n"
    (shipped / storage.OWL_NAME).write_bytes(newer)
    assert storage.refresh_builtin(mine, shipped)
    assert (mine / storage.OWL_NAME).read_bytes() == newer
    assert not storage.refresh_builtin(mine, shipped)  # up to date now
    before = (theirs / storage.OWL_NAME).read_bytes()
    assert not storage.refresh_builtin(theirs, shipped)
    assert (theirs / storage.OWL_NAME).read_bytes() == before
