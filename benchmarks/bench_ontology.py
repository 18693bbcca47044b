"""Benchmark of the knowledge base at 5,000 gestures: load time and the latency of the queries
the story annotator and the chatbot make. Targets: load under 1 s, a query under 5 ms.

    .venv/bin/python benchmarks/bench_ontology.py [--gestures N] [--reasoner]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks._report import table, write_section  # noqa: E402

_WORDS = ("wave", "cry", "jump", "think", "run", "sleep", "laugh", "shout", "dance", "swim", "point",
          "listen", "hear", "bow", "stop", "follow", "clap", "kick", "nod", "shake", "wink", "reach",
          "push", "pull", "throw", "catch", "climb", "fall", "sit", "stand")
_EMOTIONS = ("anger", "disgust", "fear", "joy", "sadness", "surprise", "neutral")
_TYPES = ("iconic", "metaphoric", "deictic", "beat", "emblem")

_COLD = """
import sys, time, json
t0 = time.perf_counter()
from narrob_agent.ontology import KnowledgeBase
t1 = time.perf_counter()
kb = KnowledgeBase(sys.argv[1])
t2 = time.perf_counter()
kb.run_query("gestures_by_label", label="nothing")  # owlready2 builds its SPARQL parser on first use
t3 = time.perf_counter()
labels = kb.labels()
t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "load_s": t2 - t1, "sparql_import_s": t3 - t2,
                  "first_labels_s": t4 - t3, "labels": len(labels)}))
"""


def _build(folder: Path, n: int, rng: random.Random):
    import numpy as np

    from narrob_agent.gestures.records import RECORD_JOINTS, Recording
    from narrob_agent.ontology import KnowledgeBase
    from narrob_agent.robot.joints import REST_POSE

    kb = KnowledgeBase.create(folder)
    base = np.tile([REST_POSE[j] for j in RECORD_JOINTS], (45, 1))
    col = RECORD_JOINTS.index("RElbowRoll")
    t = np.arange(45) / 30.0
    start = time.perf_counter()
    for i in range(n):
        angles = base.copy()
        angles[:, col] = 0.5 + 0.4 * np.sin(2 * np.pi * t * (1 + i % 5) / 3)
        word = _WORDS[i % len(_WORDS)]
        kb.add_gesture(Recording.from_angles(t, angles, source=f"bench:{i}"), label=f"{word} {i}",
                       name=f"G{i}Gesture", type=_TYPES[i % 5], emotions=[_EMOTIONS[i % 7]],
                       evaluator="bench-a")
        if i % 2 == 0:  # half the gestures get a second evaluator's label
            kb.add_label(f"G{i}Gesture", word, evaluator="bench-b")
    add_s = time.perf_counter() - start
    start = time.perf_counter()
    kb.save()
    return kb, add_s, time.perf_counter() - start


def _latency(fn, params, repeat: int = 1) -> tuple[float, float]:
    times = []
    for p in params:
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn(p)
            times.append((time.perf_counter() - t0) * 1000)
    times.sort()
    return statistics.median(times), times[int(0.95 * (len(times) - 1))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gestures", type=int, default=5000)
    parser.add_argument("--reasoner", type=int, default=0, metavar="N",
                        help="Also time `kb check` (HermiT) on a KB of N gestures (at 5,000 it ran for "
                             "more than 18 minutes without finishing).")
    args = parser.parse_args()
    rng = random.Random(7)
    from narrob_agent.ontology import KnowledgeBase
    from narrob_agent.wordnet import wordnet

    wordnet()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "kb"
        kb, add_s, save_s = _build(folder, args.gestures, rng)
        owl_mb = (folder / "narrob.owl").stat().st_size / 1e6
        print(f"built {args.gestures} gestures in {add_s:.1f} s, saved in {save_s:.2f} s ({owl_mb:.1f} MB)")
        import shutil

        parsed = []
        for _ in range(2):  # no snapshot: the first open after narrob.owl was edited elsewhere
            shutil.rmtree(folder / ".cache", ignore_errors=True)
            out = subprocess.run([sys.executable, "-c", _COLD, str(folder)], capture_output=True, text=True,
                                 cwd=REPO, check=True)
            parsed.append(json.loads(out.stdout))
        colds = []
        for _ in range(3):
            out = subprocess.run([sys.executable, "-c", _COLD, str(folder)], capture_output=True, text=True,
                                 cwd=REPO, check=True)
            colds.append(json.loads(out.stdout))
        load_s = min(c["load_s"] for c in colds)
        warm = []
        for _ in range(3):
            t0 = time.perf_counter()
            kb2 = KnowledgeBase(folder)
            warm.append(time.perf_counter() - t0)
        kb = kb2
        lemmas = [rng.choice(_WORDS) for _ in range(50)]
        picks = [rng.randrange(args.gestures) for _ in range(50)]
        labels = [f"{_WORDS[i % len(_WORDS)]} {i}" for i in picks]  # labels that exist
        names = [f"G{rng.randrange(args.gestures)}Gesture" for _ in range(50)]
        synsets = sorted({s for g in kb.find(lemma="cry")[:1] for s in g.synsets}) or ["shout.v.02"]
        rows = []

        def row(what, who, fn, params, repeat=1):
            med, p95 = _latency(fn, params, repeat)
            rows.append([what, who, f"{med:.2f}", f"{p95:.2f}"])
            print(f"{what}: median {med:.2f} ms, p95 {p95:.2f} ms")

        first_labels = min(c["first_labels_s"] for c in colds) * 1000
        rows.append(["labels(): every label with lemma and sense, first call after load", "annotator",
                     f"{first_labels:.0f}", "-"])
        row("labels(), again (kept until a label changes)", "annotator", lambda _p: kb.labels(), range(5))
        row("find(label=...) exact label, first call", "annotator", lambda p: kb.find(label=p), labels)
        row("find(lemma=...) ~170 hits, first call", "annotator", lambda p: kb.find(lemma=p), lemmas[:10])
        row("find(lemma=...) ~170 hits, repeated", "annotator", lambda p: kb.find(lemma=p), lemmas)
        row("run_query('gestures_by_lemma')", "annotator", lambda p: kb.run_query("gestures_by_lemma", lemma=p), lemmas)
        row("run_query('gestures_by_label')", "annotator", lambda p: kb.run_query("gestures_by_label", label=p), labels)
        row("find(synset=...)", "annotator", lambda p: kb.find(synset=p), synsets * 20)
        row("gesture(name), first call", "chatbot", lambda p: kb.gesture(p), names)
        row("find(emotion=..., type=...) ~140 hits", "chatbot",
            lambda p: kb.find(emotion=p[0], type=p[1]), [(e, t) for e in _EMOTIONS for t in _TYPES])
        row("run_query('gestures_by_emotion') ~700 rows", "chatbot",
            lambda p: kb.run_query("gestures_by_emotion", emotion=p), list(_EMOTIONS) * 3)
        body = [
            f"{args.gestures:,} gestures ({args.gestures * 3 // 2:,} labels, one 45-frame recording each); "
            f"narrob.owl {owl_mb:.1f} MB RDF/XML.",
            "",
            table(["step", "time"], [
                ["build through the API (add_gesture + add_label)", f"{add_s:.1f} s"],
                ["save (recordings + atomic RDF/XML)", f"{save_s:.2f} s"],
                ["load, new process, parsing narrob.owl (no snapshot yet; best of 2)",
                 f"{min(c['load_s'] for c in parsed):.2f} s"],
                ["load, new process, from the quadstore snapshot (best of 3)", f"{load_s:.2f} s"],
                ["python import of narrob_agent.ontology (owlready2), new process", f"{min(c['import_s'] for c in colds):.2f} s"],
                ["load again in the same process (best of 3)", f"{min(warm):.2f} s"],
                ["first SPARQL query in a process (owlready2 builds its SPARQL parser)",
                 f"{min(c['sparql_import_s'] for c in colds):.2f} s"],
            ]),
            "",
            "narrob.owl stays the source of truth: the snapshot (`<kb>/.cache/quadstore-<sha256>.sqlite3`, "
            "a copy of owlready2's SQLite quadstore written at each save) is used only when its key is "
            "the sha256 of the narrob.owl being opened; otherwise the RDF/XML is parsed and a new "
            "snapshot written.",
            "",
            "Query latency in milliseconds (a first `find` with many hits builds every gesture's "
            "GestureInfo in four queries; the values are kept until that gesture changes):",
            "",
            table(["query", "for", "median ms", "p95 ms"], rows),
        ]
        if args.reasoner:
            from narrob_agent.ontology.reasoning import check

            small, _a, _s = _build(Path(tmp) / "small", args.reasoner, rng)
            t0 = time.perf_counter()
            report = check(small)
            body += ["", f"`narrob kb check` on {args.reasoner:,} gestures: HermiT {report.reasoner_s:.1f} s "
                         f"(consistent={report.consistent}), whole check {time.perf_counter() - t0:.1f} s. "
                         "At 5,000 gestures (about 25,000 individuals with their labels, lemmas and "
                         "recordings) HermiT ran for more than 18 minutes without finishing; "
                         "use `kb check --no-reasoner` there."]
    write_section("ontology", "Ontology: the knowledge base at 5,000 gestures", "\n".join(body))


if __name__ == "__main__":
    main()
