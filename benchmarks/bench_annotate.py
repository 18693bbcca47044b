"""Benchmark of ``narrob annotate``: all tales of ../shared/data/stories with 1 and 2 workers
(sentences per second, peak memory), and the bad inputs of the issue (empty, binary, invalid
UTF-8, a 10 MB file, a 2,000-word sentence). Writes the ``annotate`` section of
docs/benchmarks.md.

Run: .venv/bin/python benchmarks/bench_annotate.py [--skip-big]
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import REPO, shared_dir, table, write_section

TARGET_2 = 200.0  # sentences per second with 2 workers (the target)


def _run(jobs: int, files: list[str], out: str) -> dict:
    """One batch, in this (fresh) process; prints a JSON line with the measurements."""
    from narrob_agent.narrate.batch import annotate_batch, collect_inputs
    from narrob_agent.ontology import open_kb

    labels = open_kb(Path(out) / "kb").labels()
    items = collect_inputs(files)
    t0 = time.perf_counter()
    results = list(annotate_batch(items, labels, fmt="jsonl", out_dir=Path(out) / "out", jobs=jobs))
    wall = time.perf_counter() - t0
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return {"jobs": jobs, "wall_s": wall, "sentences": sum(r.sentences for r in results),
            "work_s": sum(r.seconds for r in results), "failed": [r.error for r in results if r.error],
            "warnings": [r.warning for r in results if r.warning], "peak_parent_mb": own,
            "peak_worker_mb": kids, "files": len(results)}


def _measure(jobs: int, files: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, __file__, "--run", str(jobs), tmp, *files]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])


def _startup_s() -> float:
    code = ("import time,tempfile,pathlib;t=time.perf_counter();from narrob_agent.narrate import Annotator;"
            "from narrob_agent.ontology import open_kb;"
            "Annotator(open_kb(pathlib.Path(tempfile.mkdtemp())/'kb').labels());print(time.perf_counter()-t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    return float(out.stdout.strip().splitlines()[-1])


def _bad_inputs(skip_big: bool) -> list[list]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "bad"
        d.mkdir()
        (d / "empty.txt").write_bytes(b"")
        (d / "binary.txt").write_bytes(bytes(range(256)) * 64)
        (d / "latin1.txt").write_bytes("Il \xe9tait une fois une princesse.".encode("latin-1"))
        words = " ".join(["and the little goat ran over the green hill"] * 223)
        (d / "long_sentence.txt").write_text(f"Then {words} until night fell.\n")
        if not skip_big:
            para = ("The miller's daughter sat in the room full of straw and wept, for she did not "
                    "know how to spin it into gold. ") * 6
            (d / "big_10mb.txt").write_text("\n\n".join([para] * (10_500_000 // (len(para) + 2))))
        runs = [(p, 1) for p in sorted(d.iterdir())]
        runs += [(d / "big_10mb.txt", 2)] if not skip_big else []
        for path, jobs in runs:
            r = _measure(jobs, [str(path)])
            outcome = (f"error: {r['failed'][0]}" if r["failed"] else
                       f"warning: {r['warnings'][0]}" if r["warnings"] else f"{r['sentences']:,} sentence(s) annotated")
            outcome = outcome.replace(str(d) + "/", "")
            peak = max(r["peak_parent_mb"], r["peak_worker_mb"])
            rows.append([path.name, f"{path.stat().st_size:,}", jobs, outcome, f"{r['wall_s']:.1f}", f"{peak:.0f}"])
            print(rows[-1], flush=True)
    return rows


def main() -> None:
    skip_big = "--skip-big" in sys.argv
    shared = shared_dir()
    body = []
    if shared is None or not (shared / "data" / "stories").is_dir():
        print("../shared/data/stories is not here; skipping the stories part")
        body.append("_../shared/data/stories was not available: the stories part was skipped._")
    else:
        files = sorted(str(p) for p in (shared / "data" / "stories").glob("*.txt"))
        words = sum(len(Path(f).read_text("utf-8").split()) for f in files)
        startup = _startup_s()
        rows, rates = [], {}
        for jobs in (1, 2):
            r = _measure(jobs, files)
            rate = r["sentences"] / r["wall_s"]
            rates[jobs] = rate
            peak = r["peak_parent_mb"] if jobs == 1 else r["peak_worker_mb"]
            rows.append([jobs, r["files"], f"{r['sentences']:,}", f"{r['wall_s']:.1f}", f"{rate:.0f}",
                         f"{peak:.0f}" + (" per worker" if jobs > 1 else ""), len(r["failed"])])
            print(rows[-1], flush=True)
        load = os.getloadavg()[0]
        body.append(f"All {len(files)} tales of `../shared/data/stories` ({words:,} words), `jsonl` output, "
                    "spaCy parser, the built-in knowledge base. Wall time includes starting the workers "
                    f"(each loads spaCy, WordNet and the cached LSA space: {startup:.1f} s in a fresh process). "
                    f"Load average when the runs began: {load:.1f} on {os.cpu_count()} cores (other jobs "
                    "share this machine).")
        body.append(table(["workers", "files", "sentences", "wall s", "sentences/s", "peak RSS MB", "failed"], rows))
        verdict = "met" if rates[2] >= TARGET_2 else "NOT met"
        body.append(f"Target {TARGET_2:.0f} sentences/s with 2 workers: **{verdict}** ({rates[2]:.0f}/s; "
                    f"{rates[2] / rates[1]:.2f}x the single worker).")
    bad = _bad_inputs(skip_big)
    body.append("Bad and extreme inputs, through the batch path of `narrob annotate` (with 2 workers a "
                "large story is cut into parts at paragraph breaks and spread over them):")
    body.append(table(["input", "bytes", "workers", "outcome", "wall s", "peak RSS MB"], bad))
    write_section("annotate", "Story annotation (`narrob annotate`)", "\n\n".join(body))


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--run":
        print(json.dumps(_run(int(sys.argv[2]), sys.argv[4:], sys.argv[3])))
    else:
        main()
