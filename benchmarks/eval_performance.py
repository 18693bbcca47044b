"""How the robot performs a story: gesture choice against hand labels, motion while it
speaks, silent gesture holds, and the voice's pitch by mood. Writes its tables into
docs/narration.md (between markers) unless ``--no-write``.

Run: .venv/bin/python benchmarks/eval_performance.py [--part gestures|motion|voice|all]
     [--heldout] [--heldout2] [--no-write]

* gestures: precision and recall of the performed gestures (``narrate.gestures.choose`` over
  the annotator's tags) against benchmarks/gesture_labels/labels.jsonl (file + character
  offsets into ../shared/data/stories; the guide is in docs/narration.md). A performed gesture
  is right when a label of the same gesture in that file overlaps its trigger word; a labelled
  sentence is recalled when at least one of its gestures is performed there. Every sentence
  of a labelled file that is not a labelled candidate counts as "no gesture". The held-out
  split is scored only with ``--heldout`` (run it once); ``--heldout2`` scores
  labels_heldout2.jsonl (every sentence of five more tales, labelled blind; run it once).
  ``--split SPLIT --tales PREFIX,...`` scores only the chosen tales of a split (file-name
  prefixes); with ``--loto`` they join the leave-one-tale-out folds. heldout2 is split for
  good: development = perrault_cinderilla, andersen_the_swineherd, grimm_snow_white;
  final = andersen_the_emperor, grimm_the_travelling_musicians (scored once, by the
  coordinator, never with ``--show`` or ``--loto``).
* motion: each story told on the simulated Pepper and rendered small; the share of frames
  whose picture does not change, the longest still stretch while speaking, and the seconds
  a gesture is held with no speech, for the three built-in stories and three shared tales.
* voice: every sentence of those stories synthesised by espeak-ng at its mood's voice; the
  median pitch (autocorrelation over voiced 40 ms frames, numpy) of the sadness and of the
  joy sentences.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import REPO, machine, table, write_section

STORIES_DIR = REPO.parent / "shared" / "data" / "stories"
LABELS = REPO / "benchmarks" / "gesture_labels" / "labels.jsonl"
#: A second held-out set: every sentence of five other tales, labelled blind (its README).
LABELS_HELDOUT2 = REPO / "benchmarks" / "gesture_labels" / "labels_heldout2.jsonl"
DOC = REPO / "docs" / "narration.md"
TALES = ("andersen_the_real_princess.txt", "grimm_the_frog_prince.txt", "andersen_the_little_match_girl.txt")


def _kb(tmp: Path):
    from narrob_agent.ontology import open_kb

    shutil.copytree(REPO / "kb" / "owl", tmp / "kb")
    return open_kb(tmp / "kb")


def _annotator(kb):
    from narrob_agent.narrate import Annotator

    return Annotator(kb.labels())


def gesture_scores(annotator, split: str, choose_config=None, show: bool = False, only=None) -> dict:
    from narrob_agent.narrate.gestures import choose

    path = LABELS_HELDOUT2 if split == "heldout2" else LABELS
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    rows = [r for r in rows if r["split"] == split]
    files = sorted({r["file"] for r in rows if only is None or r["file"] in only})
    if only is not None and not files:
        raise SystemExit(f"error: none of the tales {sorted(only)} is in split {split!r}")
    tp = fp = 0
    cand_tp = cand_fp = 0
    recalled = positives = 0
    mistakes = []
    for name in files:
        text = (STORIES_DIR / name).read_text()
        anns = annotator.annotate_text(text, name=name)
        labels = [(g["gesture"], *g["span"]) for r in rows if r["file"] == name for g in r["gestures"]]
        sentences = [(r["sentence"], r["gestures"]) for r in rows if r["file"] == name and r["gestures"]]

        def right(tag, ann, text=text, labels=labels, sentences=sentences):
            # The same gesture labelled on these words, or on the same words elsewhere in the
            # labelled sentence ("Keep away; ... keep away!").
            tok = ann.sentence.tokens[tag.trigger_index]
            end = ann.sentence.tokens[max(tag.span_end, tag.trigger_index + 1) - 1].end_char
            words = " ".join(text[tok.start_char:end].lower().split())
            for g, s, e in labels:
                if g != tag.gesture:
                    continue
                if s < end and tok.start_char < e:
                    return True
                inside = any(a <= tok.start_char < b and a <= s < b for (a, b), _g in sentences)
                if inside and " ".join(text[s:e].lower().split()) == words:
                    return True
            return False

        performed = choose(anns, choose_config)
        hits = []
        for ann, chosen in zip(anns, performed):
            for tag in ann.gestures:
                if right(tag, ann):
                    cand_tp += 1
                else:
                    cand_fp += 1
            for tag in chosen:
                ok = right(tag, ann)
                tp += ok
                fp += not ok
                hits.append((ann.sentence.tokens[tag.trigger_index].start_char, tag.gesture, ok))
                if not ok:
                    mistakes.append(f"FP {name[:22]} {tag.gesture} '{tag.trigger_text}': {ann.text[:90]!r}")
        for (s, e), gs in sentences:
            positives += 1
            got = any(ok and s <= c < e for c, g, ok in hits)
            recalled += got
            if not got:
                mistakes.append(f"FN {name[:22]} {[g['gesture'] for g in gs]}: "
                                f"{' '.join(text[s:e].split())[:90]!r}")
    if show:
        print("\n".join(mistakes))
    return {"split": split, "files": len(files), "positives": positives, "performed": tp + fp, "right": tp,
            "recalled": recalled,
            "precision": tp / max(tp + fp, 1), "recall": recalled / max(positives, 1),
            "tags": cand_tp + cand_fp, "tag_precision": cand_tp / max(cand_tp + cand_fp, 1)}


#: The thresholds of gesture choice tuned by leave-one-tale-out: T_sim of the similarity stage,
#: the words from which a sentence takes a second gesture (two in a long sentence is a design
#: choice: "never" is not on the grid), the least gap between
#: two gestures of a sentence (variety, repeat_window, is a design choice and stays 3).
LOTO_GRID = {"t_sim": (0.34, 0.5, 1.0), "long_sentence_words": (12, 16, 20, 25),
             "min_gap_words": (4, 6, 9)}


class _CachedAnnotator:
    """The annotator's parse of each tale kept, the gesture tags redone for one T_sim."""

    def __init__(self, annotator) -> None:
        self.annotator, self.parsed, self.memo = annotator, {}, {}
        self.t_sim = 0.5

    def annotate_text(self, text: str, name: str = "<text>"):
        import dataclasses

        from narrob_agent.narrate.gestures import GestureConfig, GestureMatcher

        if name not in self.parsed:
            self.parsed[name] = self.annotator.annotate_text(text, name=name)
        key = (name, self.t_sim)
        if key not in self.memo:
            matcher = GestureMatcher(self.annotator.lexicon, GestureConfig(t_sim=self.t_sim))
            self.memo[key] = [dataclasses.replace(a, gestures=tuple(matcher.match(a.sentence)))
                              for a in self.parsed[name]]
        return self.memo[key]


def pick_tales(split: str, prefixes: str) -> set[str]:
    """The tale files of ``split`` whose names start with one of the comma-separated
    ``prefixes`` ("perrault_cinderilla,andersen_the_swineherd"): a chosen part of a split."""
    path = LABELS_HELDOUT2 if split == "heldout2" else LABELS
    names = {json.loads(line)["file"] for line in path.read_text().splitlines() if line.strip()
             and json.loads(line)["split"] == split}
    chosen = set()
    for prefix in (p.strip() for p in prefixes.split(",") if p.strip()):
        got = {n for n in names if n.startswith(prefix)}
        if not got:
            raise SystemExit(f"error: no tale of split {split!r} starts with {prefix!r}")
        chosen |= got
    return chosen


def gesture_loto(annotator, splits=("dev", "heldout"), extra=()) -> dict:
    """Leave one tale out over the labelled tales of ``splits``: for each tale, the grid point
    with the best F0.5 (precision weighted over recall: restraint) on the other tales, scored
    on that tale; ``extra`` adds (split, tale) pairs of another labels file (a chosen part of
    heldout2). Returns the folds, their mean precision and recall, and the pooled counts."""
    import itertools

    from narrob_agent.narrate.gestures import ChoiceConfig

    cached = _CachedAnnotator(annotator)
    rows = [json.loads(line) for line in LABELS.read_text().splitlines() if line.strip()]
    tales = [(split, name) for split in splits for name in sorted({r["file"] for r in rows if r["split"] == split})]
    tales += list(extra)
    keys = list(LOTO_GRID)
    grid = [dict(zip(keys, values)) for values in itertools.product(*(LOTO_GRID[k] for k in keys))]
    counts: dict[tuple, dict] = {}
    for point in grid:
        cached.t_sim = point["t_sim"]
        config = ChoiceConfig(**{k: v for k, v in point.items() if k != "t_sim"})
        for split, name in tales:
            counts[(tuple(point.items()), name)] = gesture_scores(cached, split, config, only={name})

    def f05(names, point):
        right = sum(counts[(tuple(point.items()), n)]["right"] for n in names)
        performed = sum(counts[(tuple(point.items()), n)]["performed"] for n in names)
        recalled = sum(counts[(tuple(point.items()), n)]["recalled"] for n in names)
        positives = sum(counts[(tuple(point.items()), n)]["positives"] for n in names)
        p, r = right / max(performed, 1), recalled / max(positives, 1)
        return 1.25 * p * r / max(0.25 * p + r, 1e-9)

    folds = []
    names = [n for _s, n in tales]
    for name in names:
        train = [n for n in names if n != name]
        best = max(grid, key=lambda point: (round(f05(train, point), 6), point == grid_default(grid)))
        got = counts[(tuple(best.items()), name)]
        folds.append({"tale": name, "chosen": best, "performed": got["performed"], "right": got["right"],
                      "positives": got["positives"], "recalled": got["recalled"],
                      "precision": got["right"] / max(got["performed"], 1),
                      "recall": got["recalled"] / max(got["positives"], 1)})
    total = {k: sum(f[k] for f in folds) for k in ("performed", "right", "positives", "recalled")}
    on_all = max(grid, key=lambda point: (round(f05(names, point), 6), point == grid_default(grid)))
    return {"folds": folds, "tales": len(folds), "chosen_on_all": on_all, "defaults": grid_default(grid),
            "mean_precision": float(np.mean([f["precision"] for f in folds if f["performed"]])),
            "mean_recall": float(np.mean([f["recall"] for f in folds if f["positives"]])),
            "pooled_precision": total["right"] / max(total["performed"], 1),
            "pooled_recall": total["recalled"] / max(total["positives"], 1), **total}


def grid_default(grid) -> dict:
    """The grid point of the shipped defaults (a tie on the training tales keeps them)."""
    from narrob_agent.narrate.gestures import ChoiceConfig, GestureConfig

    choice, match = ChoiceConfig(), GestureConfig()
    want = {"t_sim": match.t_sim, **{k: getattr(choice, k) for k in LOTO_GRID if k != "t_sim"}}
    return next((point for point in grid if point == want), grid[0])


# ------------------------------------------------------------------------------------- motion

#: A frame is still when fewer than this many pixels change by more than _LEVELS of 255.
_STILL_PIXELS = 20
_LEVELS = 12


def _stories(kb) -> list[tuple[str, str]]:
    from narrob_agent.ontology import find_story

    out = [find_story(kb, name) for name in ("StormAtGreywater", "LostKitten", "MagicShoe")]
    for name in TALES:
        text = (STORIES_DIR / name).read_text()
        out.append((text.splitlines()[0].strip(), text))
    return out


def _speech(annotations, folder: Path):
    """Measured utterance lengths (espeak-ng) when it is installed, else None (estimates)."""
    from narrob_agent.narrate import voice as speech

    if not speech.available():
        return None, None
    wavs = speech.synthesise_story(annotations, folder)
    return [speech.wav_seconds(w) for w in wavs], wavs


def motion(kb, annotator, size=(240, 180), fps=25.0, camera="front", limit=None) -> list[dict]:
    """Each story told and rendered at ``size`` (240x180 by default: a quarter of the pixels
    of 480x360, so the same motion changes fewer pixels; the still threshold is scaled by the
    area, which makes the count of still frames conservative)."""
    from narrob_agent.narrate.player import perform
    from narrob_agent.narrate.sequencer import GestureCue, SpeechCue, sequence
    from narrob_agent.robot.joints import JOINT_NAMES, VELOCITY_LIMITS
    from narrob_agent.robot.sim import SimPepper

    rows = []
    durations = {g.name: g.duration_s for g in kb.gestures() if g.recording}
    for title, text in _stories(kb)[:limit]:
        annotations = annotator.annotate_text(text)
        with tempfile.TemporaryDirectory(prefix="narrob-motion-") as tmp:
            measured, _wavs = _speech(annotations, Path(tmp))
        timeline = sequence(annotations, durations, speech_durations=measured)
        recordings = {c.gesture: kb.load_recording(c.gesture) for c in timeline.of(GestureCue)}
        speech = [(c.start_s, c.start_s + c.duration_s) for c in timeline.of(SpeechCue)]
        gestures = [(c.start_s, c.start_s + c.duration_s) for c in timeline.of(GestureCue)]
        still, times = [], []
        prev = [None]
        top = [0.0]
        with SimPepper() as robot:
            robot.show_text(title)
            limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])

            def on_frame(t, robot=robot, prev=prev, limits=limits, still=still, times=times, top=top):
                frame = robot.render(size[0], size[1], camera=camera).astype(np.int16)
                if prev[0] is not None:
                    changed = int((np.abs(frame - prev[0]).max(axis=2) > _LEVELS).sum())
                    still.append(changed < _STILL_PIXELS * size[0] * size[1] / (480 * 360))
                    times.append(t)
                prev[0] = frame
                speeds = np.abs(np.array(list(robot.velocities().values()))) / limits
                top[0] = max(top[0], float(speeds.max()))

            started = time.perf_counter()
            frames = perform(timeline, robot, recordings, fps=fps, on_frame=on_frame)
            wall = time.perf_counter() - started
        speaking = [any(a <= t < b for a, b in speech) for t in times]
        longest = run = 0
        for s, spk in zip(still, speaking):
            run = run + 1 if (s and spk) else 0
            longest = max(longest, run)
        grid = np.arange(0.0, timeline.duration_s, 0.01)
        in_speech = np.zeros(len(grid), bool)
        in_gesture = np.zeros(len(grid), bool)
        for a, b in speech:
            in_speech |= (grid >= a) & (grid < b)
        for a, b in gestures:
            in_gesture |= (grid >= a) & (grid < b)
        # A gesture held with no speech, not counting the pauses between utterances (0.35 s)
        # that the story has with or without it.
        pause = np.zeros(len(grid), bool)
        for (_a, b), (c, _d) in zip(speech, speech[1:]):
            pause |= (grid >= b) & (grid < c)
        silent = float(((in_gesture & ~in_speech & ~pause).sum()) * 0.01)
        rows.append({"story": title, "sentences": len(annotations), "gestures": len(gestures),
                     "story_s": timeline.duration_s, "frames": frames,
                     "still_share": float(np.mean(still)) if still else 1.0,
                     "longest_still_speaking_s": longest / fps, "silent_hold_s": silent,
                     "peak_speed_share": top[0], "realtime": timeline.duration_s / wall,
                     "voiced": measured is not None})
        r = rows[-1]
        print(f"motion {title[:30]:30s}: {r['sentences']} sentences, {r['gestures']} gestures, "
              f"{r['story_s']:.0f} s; still {r['still_share']:.1%}, longest still while speaking "
              f"{r['longest_still_speaking_s']:.2f} s, silent holds {r['silent_hold_s']:.1f} s, "
              f"peak joint speed {r['peak_speed_share']:.0%} of its limit, {r['realtime']:.2f}x real time", flush=True)
    return rows


# -------------------------------------------------------------------------------------- voice


def voice(kb, annotator, per_mood: int = 40) -> dict:
    """Median pitch of the sadness and the joy utterances of the six stories, as synthesised."""
    from narrob_agent.narrate import voice as speech
    from narrob_agent.narrate.sequencer import SpeechCue, sequence

    if not speech.available():
        return {"skipped": "espeak-ng is not installed"}
    moods: dict[str, list] = {"sadness": [], "joy": [], "neutral": []}
    for _title, text in _stories(kb):
        annotations = annotator.annotate_text(text)
        by_index = {a.index: a for a in annotations}
        for cue in sequence(annotations, {}).of(SpeechCue):
            mood = by_index[cue.sentence].mood.emotion
            if mood in moods and len(moods[mood]) < per_mood:
                moods[mood].append(cue)
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="narrob-pitch-") as tmp:
        for mood, cues in moods.items():
            (Path(tmp) / mood).mkdir()
            wavs = speech.synthesise_cues(cues, Path(tmp) / mood) if cues else []
            pitches = [speech.median_pitch(w) for w in wavs]
            pitches = [p for p in pitches if p == p]
            out[mood] = {"utterances": len(pitches), "median_hz": float(np.median(pitches)) if pitches else float("nan"),
                         "rate": float(np.mean([c.rate for c in cues])) if cues else float("nan")}
            print(f"voice {mood}: {len(pitches)} utterances, median pitch {out[mood]['median_hz']:.0f} Hz, "
                  f"mean rate {out[mood]['rate']:.0f} %", flush=True)
    out["sad_joy_gap_hz"] = out["joy"]["median_hz"] - out["sadness"]["median_hz"]
    return out


def one_core_speed() -> float | None:
    """Real-time factor of telling 20 s of a story into 480x360 frames on one core (a child
    process pinned with taskset, llvmpipe with one thread)."""
    if shutil.which("taskset") is None:
        return None
    code = (
        "import sys, time; sys.path[:0] = sys.argv[1:3]\n"
        "import eval_performance as e, tempfile, pathlib\n"
        "from narrob_agent.narrate.player import perform\n"
        "from narrob_agent.narrate.sequencer import GestureCue, sequence\n"
        "from narrob_agent.robot.sim import SimPepper\n"
        "tmp = pathlib.Path(tempfile.mkdtemp()); kb = e._kb(tmp); a = e._annotator(kb)\n"
        "title, text = e._stories(kb)[0]\n"
        "anns = a.annotate_text(text)[:6]\n"
        "tl = sequence(anns, {g.name: g.duration_s for g in kb.gestures() if g.recording})\n"
        "recs = {c.gesture: kb.load_recording(c.gesture) for c in tl.of(GestureCue)}\n"
        "with SimPepper() as r:\n"
        "    r.show_text(title)\n"
        "    t0 = time.perf_counter()\n"
        "    perform(tl, r, recs, fps=25, on_frame=lambda t: r.render(480, 360, camera='front'))\n"
        "    print(tl.duration_s / (time.perf_counter() - t0))\n"
    )
    env = {**os.environ, "LP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(["taskset", "-c", "0", sys.executable, "-c", code, str(REPO), str(REPO / "benchmarks")], capture_output=True, text=True,
                          env=env, timeout=1800, check=False)
    try:
        return float(proc.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        print(proc.stderr[-2000:], file=sys.stderr)
        return None


def _write_doc(results: dict) -> None:
    from narrob_agent.fileio import atomic_write_text

    parts = [f"_Measured {time.strftime('%Y-%m-%d %H:%M')} UTC on {machine()}, with 7 other jobs on its 2 cores._\n"]
    if "gestures" in results:
        parts.append(table(["labels", "tales", "labelled sentences", "gestures performed", "precision", "recall",
                            "precision of all tags"],
                           [[r["split"], r["files"], r["positives"], r["performed"], f"{r['precision']:.3f}",
                             f"{r['recall']:.3f}", f"{r['tag_precision']:.3f}"] for r in results["gestures"]]))
    if "motion" in results:
        parts.append(table(["story", "sentences", "gestures", "story s", "still frames", "longest still while speaking",
                            "silent gesture holds", "peak joint speed / limit", "x real time (240x180, busy machine)"],
                           [[r["story"], r["sentences"], r["gestures"], f"{r['story_s']:.0f}",
                             f"{r['still_share']:.1%}", f"{r['longest_still_speaking_s']:.2f} s",
                             f"{r['silent_hold_s']:.1f} s", f"{r['peak_speed_share']:.0%}", f"{r['realtime']:.2f}"]
                            for r in results["motion"]]))
    if "voice" in results and "skipped" not in results["voice"]:
        v = results["voice"]
        parts.append(table(["mood", "utterances", "median pitch", "mean rate"],
                           [[m, v[m]["utterances"], f"{v[m]['median_hz']:.0f} Hz", f"{v[m]['rate']:.0f} %"]
                            for m in ("sadness", "neutral", "joy")])
                     + f"\n\nJoy minus sadness: {v['sad_joy_gap_hz']:.0f} Hz.")
    if results.get("one_core") is not None:
        parts.append(f"One core (taskset -c 0, LP_NUM_THREADS=1), 480x360 at 25 frames/s, body language and "
                     f"gestures: {results['one_core']:.2f}x real time.")
    body = "\n\n".join(parts)
    text = DOC.read_text()
    pattern = re.compile(r"<!-- begin performance -->.*?<!-- end performance -->", re.S)
    old_table = re.compile(r"^\| labels \| tales \|.*?(?=\n\n|\n<!--)", re.S | re.M)
    if set(results) == {"gestures"} and pattern.search(text) and old_table.search(text):
        # A gestures-only run replaces the gestures table and keeps the motion and voice ones.
        atomic_write_text(DOC, old_table.sub(lambda _m: parts[1], text, count=1))
        return
    section = f"<!-- begin performance -->\n{body}\n<!-- end performance -->"
    text = pattern.sub(lambda _m: section, text) if pattern.search(text) else text.rstrip() + "\n\n" + section + "\n"
    atomic_write_text(DOC, text)
    if results.get("one_core") is not None or "motion" in results:
        rows = [[r["story"], f"{r['realtime']:.2f}"] for r in results.get("motion", [])]
        extra = (f"\n\nOne core (taskset -c 0, LP_NUM_THREADS=1): {results['one_core']:.2f}x real time."
                 if results.get("one_core") is not None else "")
        write_section("performance", "Telling a story into video (25 frames/s, front camera: six stories rendered at 240x180; one core at 480x360)",
                      table(["story", "x real time, both cores, machine shared with 7 jobs"], rows) + extra)


def _write_gesture_choice(plain: list[dict], loto: dict) -> None:
    """The gesture choice figures: plain (the shipped thresholds, chosen on all 12 tales) and
    leave one tale out, into docs/narration.md (between markers) and docs/benchmarks.md."""
    from narrob_agent.fileio import atomic_write_text

    right = sum(r["right"] for r in plain)
    performed = sum(r["performed"] for r in plain)
    recalled = sum(r["recalled"] for r in plain)
    positives = sum(r["positives"] for r in plain)
    rows = [[f"plain, {r['split']} tales", r["files"], r["positives"], r["performed"], f"{r['precision']:.3f}",
             f"{r['recall']:.3f}"] for r in plain]
    n = sum(r["files"] for r in plain)
    rows.append([f"plain, all {n} tales", n, positives, performed,
                 f"{right / max(performed, 1):.3f}", f"{recalled / max(positives, 1):.3f}"])
    rows.append([f"leave one tale out, mean of {loto['tales']} folds", loto["tales"], loto["positives"],
                 loto["performed"], f"{loto['mean_precision']:.3f}", f"{loto['mean_recall']:.3f}"])
    rows.append(["leave one tale out, pooled", loto["tales"], loto["positives"], loto["performed"],
                 f"{loto['pooled_precision']:.3f}", f"{loto['pooled_recall']:.3f}"])
    folds = table(["left-out tale", "performed", "precision", "recall", f"chosen on the other {loto['tales'] - 1}"],
                  [[f["tale"], f["performed"], f"{f['precision']:.3f}", f"{f['recall']:.3f}",
                    ", ".join(f"{k} {v}" for k, v in f["chosen"].items())] for f in loto["folds"]])
    grid = ", ".join(f"{k} {list(v)}" for k, v in LOTO_GRID.items())
    body = (table(["figures", "tales", "labelled sentences", "gestures performed", "precision", "recall"], rows)
            + f"\n\nGrid: {grid}; each fold keeps the point with the best F0.5 on the other {loto['tales'] - 1} tales "
              f"(ties keep the shipped defaults). Chosen on all {loto['tales']}: {loto['chosen_on_all']}; shipped: "
              f"{loto['defaults']}.\n\n"
            + folds
            + f"\n\nQuality, not speed: the load average ({os.getloadavg()[0]:.1f}) does not change these figures. "
              "The false positives by cause, before and after, and what the thresholds do: docs/narration.md, "
              "\"Gesture choice\".")
    write_section("gesture-choice", f"Gesture choice (hand labels of {n} shared tales)", body)
    stamp = f"_Measured {time.strftime('%Y-%m-%d %H:%M')} UTC on {machine()}._\n\n"
    text = DOC.read_text()
    pattern = re.compile(r"<!-- begin gesture-choice -->.*?<!-- end gesture-choice -->", re.S)
    section = f"<!-- begin gesture-choice -->\n{stamp}{body}\n<!-- end gesture-choice -->"
    text = pattern.sub(lambda _m: section, text) if pattern.search(text) else text.rstrip() + "\n\n" + section + "\n"
    atomic_write_text(DOC, text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="all", choices=("gestures", "motion", "voice", "speed", "all"))
    parser.add_argument("--stories", type=int, default=None, help="motion: only the first N of the six stories")
    parser.add_argument("--heldout", action="store_true", help="also score the held-out labels (once)")
    parser.add_argument("--heldout2", action="store_true",
                        help="also score the second held-out set, labels_heldout2.jsonl (once)")
    parser.add_argument("--loto", action="store_true",
                        help="gestures: leave one tale out over the 12 dev and held-out tales (thresholds chosen on "
                             "11, scored on the 12th); writes docs/narration.md's and docs/benchmarks.md's gesture "
                             "choice figures")
    parser.add_argument("--show", action="store_true", help="print every mistake on the dev split (with --split: "
                        "on the chosen tales)")
    parser.add_argument("--split", choices=("dev", "heldout", "heldout2"), default=None,
                        help="gestures: score only chosen tales of this split (with --tales)")
    parser.add_argument("--tales", default=None,
                        help="gestures: comma-separated file-name prefixes of the tales of --split to score "
                             "(with --loto they join the leave-one-tale-out folds)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    if not STORIES_DIR.is_dir():
        raise SystemExit(f"skipped: {STORIES_DIR} is missing (the shared tales are not in this checkout)")
    with tempfile.TemporaryDirectory(prefix="narrob-eval-") as tmp:
        kb = _kb(Path(tmp))
        results = {}
        if args.part in ("gestures", "all"):
            annotator = _annotator(kb)
            chosen = pick_tales(args.split, args.tales) if args.split and args.tales else None
            if (args.split is None) != (args.tales is None):
                raise SystemExit("error: --split and --tales go together")
            if chosen is not None:
                part = gesture_scores(annotator, args.split, show=args.show, only=chosen)
                print(f"gestures {args.split} [{', '.join(sorted(chosen))}]: {part['files']} tales, "
                      f"{part['positives']} labelled sentences, {part['performed']} performed, precision "
                      f"{part['precision']:.3f}, recall {part['recall']:.3f}", flush=True)
            results["gestures"] = [gesture_scores(annotator, "dev", show=args.show and chosen is None)]
            if args.heldout:
                results["gestures"].append(gesture_scores(annotator, "heldout"))
            if args.heldout2:
                results["gestures"].append(gesture_scores(annotator, "heldout2"))
            for r in results["gestures"]:
                print(f"gestures {r['split']}: {r['files']} tales, {r['positives']} labelled sentences, "
                      f"{r['performed']} performed, precision {r['precision']:.3f}, recall {r['recall']:.3f} "
                      f"(all {r['tags']} tags: precision {r['tag_precision']:.3f})", flush=True)
            if args.loto:
                plain = [r for r in results["gestures"] if r["split"] != "heldout2"]
                if not args.heldout:
                    plain.append(gesture_scores(annotator, "heldout"))
                extra = [(args.split, n) for n in sorted(chosen)] if chosen and args.split == "heldout2" else []
                loto = gesture_loto(annotator, extra=extra)
                for f in loto["folds"]:
                    print(f"loto {f['tale'][:40]:40s} precision {f['precision']:.3f} ({f['right']}/{f['performed']}) "
                          f"recall {f['recall']:.3f} ({f['recalled']}/{f['positives']}) chosen {f['chosen']}")
                print(f"loto: mean over {loto['tales']} folds precision {loto['mean_precision']:.3f} recall "
                      f"{loto['mean_recall']:.3f}; pooled precision {loto['pooled_precision']:.3f} recall "
                      f"{loto['pooled_recall']:.3f}; chosen on all tales {loto['chosen_on_all']}, shipped "
                      f"{loto['defaults']}", flush=True)
                if not args.no_write:
                    # The chosen development part of heldout2 joins the table; its final part never does.
                    _write_gesture_choice(plain + ([part] if extra else []), loto)
                results["gestures"] = plain + [r for r in results["gestures"] if r["split"] == "heldout2"]
        if args.part in ("voice", "all"):
            results["voice"] = voice(kb, _annotator(kb))
        if args.part in ("speed", "all"):
            results["one_core"] = one_core_speed()
            print(f"one core: {results['one_core']}")
        if args.part in ("motion", "all"):
            results["motion"] = motion(kb, _annotator(kb), limit=args.stories)
    print(machine())
    if not args.no_write and results:
        _write_doc(results)


if __name__ == "__main__":
    main()
