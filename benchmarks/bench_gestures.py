"""Gesture module speed: batch mapping throughput and streaming mimic latency from a named pipe.

1. Batch ``map``: :meth:`SkeletonMapper.map_frames` over 240,000 frames (the demo
   performers tiled), frames per second; and the whole batch pipeline (despike, map, hold,
   line of best fit, limits) for comparison.
2. Streaming mimic: a writer sends NiTE frames (1,080 bytes) down a named pipe at 30
   frames/s; ``mimic`` reads them with ``nite:PIPE`` and drives the MuJoCo Pepper. The
   latency is from the moment a frame has been read to the moment its commands were
   given to the robot (physics stepping and rendering excluded), per frame.

Run: ``.venv/bin/python benchmarks/bench_gestures.py`` (``--against COMMIT`` also times ``narrob map``
with the package as it was at COMMIT, in turn with the present one: a fair before and after on a
shared machine).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _report  # noqa: F401  (puts the repository on sys.path)
import numpy as np

from narrob_agent.gestures import GesturePipeline, SkeletonMapper, mimic, open_source
from narrob_agent.gestures.demo import PERFORMERS, performer_arrays, performer_frames
from narrob_agent.gestures.sources import nite_frame_to_bytes


def bench_batch(total: int = 240_000) -> list[list]:
    parts = [performer_arrays(name, duration_s=10.0) for name in sorted(PERFORMERS)]
    pos = np.concatenate([p[1] for p in parts])
    quat = np.concatenate([p[2] for p in parts])
    conf = np.concatenate([p[3] for p in parts])
    oconf = np.concatenate([p[4] for p in parts])
    reps = int(np.ceil(total / len(pos)))
    pos, quat, conf, oconf = (np.concatenate([a] * reps)[:total] for a in (pos, quat, conf, oconf))
    rows = []
    for variant in ("exact", "paper"):
        mapper = SkeletonMapper(variant)
        mapper.map_frames(pos[:1000], quat[:1000], conf[:1000], oconf[:1000])      # warm up
        best = min(_timed(lambda: mapper.map_frames(pos, quat, conf, oconf)) for _ in range(3))
        rows.append([f"map_frames ({variant})", f"{total:,}", f"{best * 1000:.0f} ms", f"{total / best:,.0f}"])
    n = 100_000
    t = np.arange(n) / 30.0
    pipe = GesturePipeline()
    best = min(_timed(lambda: pipe.run(times_s=t, positions_m=pos[:n], quaternions=quat[:n],
                                       position_confidence=conf[:n], orientation_confidence=oconf[:n]))
               for _ in range(2))
    rows.append(["whole pipeline, batch, demo performers (1 % spikes)", f"{n:,}", f"{best * 1000:.0f} ms",
                 f"{n / best:,.0f}"])
    shared = _report.shared_dir()
    if shared is not None:
        from narrob_agent.gestures.skeleton import stack_frames

        frames = []
        for csv in sorted((shared / "data" / "kinect2-labanotation").glob("*.csv")):
            frames += list(open_source(f"kinect2:{csv}"))
        _, p, q, c, o = stack_frames(frames)
        reps = 100
        p, q, c, o = (np.concatenate([a] * reps) for a in (p, q, c, o))
        t = np.arange(len(p)) / 30.0
        mapper = SkeletonMapper()
        best = min(_timed(lambda: mapper.map_frames(p, q, c, o)) for _ in range(3))
        rows.append(["map_frames (exact), six real Kinect v2 recordings x100", f"{len(p):,}",
                     f"{best * 1000:.0f} ms", f"{len(p) / best:,.0f}"])
        best = min(_timed(lambda: pipe.run(times_s=t, positions_m=p, quaternions=q, position_confidence=c,
                                           orientation_confidence=o)) for _ in range(2))
        rows.append(["whole pipeline, batch, the same", f"{len(p):,}", f"{best * 1000:.0f} ms",
                     f"{len(p) / best:,.0f}"])
        rows.append(_map_command(shared, reps))
        rows.append(_map_one(shared))
    return rows


def _map_command(shared: Path, reps: int) -> list:
    """``narrob map --source kinect2:FILE -o OUT`` end to end (Python start, parsing, pipeline,
    writing) on the six real recordings ``reps`` times over, in a temporary folder."""
    parts = [f.read_text().strip() for f in sorted((shared / "data" / "kinect2-labanotation").glob("*.csv"))]
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / f"six-x{reps}.csv"
        csv.write_text("\n".join(parts * reps) + "\n")
        frames = sum(part.count("\n") + 1 for part in parts) * reps
        return _map_row("`narrob map` command end to end (start, parse CSV, pipeline, write JSON lines), the same",
                        csv, frames, Path(tmp))


def _map_row(what: str, csv: Path, frames: int, tmp: Path) -> list:
    """The best of three runs of ``narrob map`` on ``csv``, by wall time and by CPU time (user +
    system of the child): on a shared machine the CPU time is the steadier figure; the load
    average (1 minute) before and after is reported too.
    The child keeps its bytecode in the temporary folder (an untimed first run writes it), as
    an installed package has it: with PYTHONDONTWRITEBYTECODE set, as on the development
    machines, every start would compile the whole package from source."""
    import resource

    out = tmp / "angles.jsonl"
    cmd = [sys.executable, "-c", "from narrob_agent.cli import main; main()",
           "map", "--source", f"kinect2:{csv}", "-o", str(out)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(tmp / "bytecode")
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    walls, cpus = [], []
    load = os.getloadavg()[0]
    for _ in range(3):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        walls.append(_timed(lambda: subprocess.run(cmd, check=True, capture_output=True, env=env)))
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return [what, f"{frames:,}",
            f"{min(walls) * 1000:.0f} ms wall, {min(cpus) * 1000:.0f} ms CPU (load {load:.1f}-{os.getloadavg()[0]:.1f})",
            f"{frames / min(walls):,.0f} wall, {frames / min(cpus):,.0f} CPU"]


_PHASES = """
import ctypes, os, sys, time
t0, c0 = time.perf_counter(), time.process_time()
os.environ["OPENBLAS_NUM_THREADS"] = "1"                  # as narrob map has it
ctypes.CDLL(None).mallopt(-3, 1 << 30), ctypes.CDLL(None).mallopt(-1, 1 << 31), ctypes.CDLL(None).mallopt(-8, 1)
from narrob_agent.gestures import GesturePipeline, open_source
from narrob_agent.gestures.pipeline import map_to_jsonl
marks = [("imports", time.perf_counter(), time.process_time())]
source = open_source("kinect2:" + sys.argv[1], keep_untracked=True)
source.report = lambda text: None
arrays = source.arrays
got = []
source.arrays = lambda joints: got.append(arrays(joints=joints)) or marks.append(
    ("read and parse", time.perf_counter(), time.process_time())) or got[0]
with open(sys.argv[2], "wb") as out:
    map_to_jsonl(source, GesturePipeline(), out.write)
marks.append(("pipeline and JSON lines written (in pieces)", time.perf_counter(), time.process_time()))
last = (t0, c0)
for name, wall, cpu in marks:
    print(name, wall - last[0], cpu - last[1])
    last = (wall, cpu)
"""


def _map_phases(shared: Path, reps: int) -> list[list]:
    """Where the time of the map goes: the library calls ``narrob map`` makes, timed in one
    process (the median of three runs by CPU time; imports with numpy, not Python's start)."""
    parts = [f.read_text().strip() for f in sorted((shared / "data" / "kinect2-labanotation").glob("*.csv"))]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "six.csv"
        csv.write_text("\n".join(parts * reps) + "\n")
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "bytecode")
        for _ in range(4):
            got = subprocess.run([sys.executable, "-c", _PHASES, str(csv), str(Path(tmp) / "out.jsonl")],
                                 check=True, capture_output=True, text=True, env=env).stdout.splitlines()
            runs.append([line.rsplit(" ", 2) for line in got])
    runs = runs[1:]   # the first wrote the bytecode
    rows = []
    for i, (name, _, _) in enumerate(runs[0]):
        walls = sorted(float(r[i][1]) for r in runs)
        cpus = sorted(float(r[i][2]) for r in runs)
        rows.append([name, f"{walls[1] * 1000:.0f} ms", f"{cpus[1] * 1000:.0f} ms"])
    return rows


def _map_one(shared: Path) -> list:
    """The same command on one real recording as it is (a few seconds of gesture): what a user
    waits for a usual take, mostly Python's and narrob's start."""
    csv = sorted((shared / "data" / "kinect2-labanotation").glob("*.csv"))[0]
    frames = csv.read_text().strip().count("\n") + 1
    with tempfile.TemporaryDirectory() as tmp:
        return _map_row(f"`narrob map` end to end on one real recording ({csv.name})", csv, frames, Path(tmp))


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


_VIEWER = """
import sys, time
data, fifo, fps = open(sys.argv[1], "rb").read(), sys.argv[2], float(sys.argv[3])
with open(fifo, "wb", buffering=0) as pipe:
    start = time.perf_counter()
    for i in range(len(data) // 1080):
        delay = start + i / fps - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        pipe.write(data[i * 1080:(i + 1) * 1080])
"""


def bench_stream(seconds: float = 10.0, fps: float = 30.0) -> dict:
    from narrob_agent.robot.sim import SimPepper

    frames = list(performer_frames("wave", duration_s=seconds, fps=fps))
    with tempfile.TemporaryDirectory() as tmp:
        fifo = Path(tmp) / "viewer.pipe"
        data = Path(tmp) / "frames.bin"
        data.write_bytes(b"".join(nite_frame_to_bytes(f) for f in frames))
        os.mkfifo(fifo)
        # The Viewer is another process (as in the paper), pacing frames at ``fps``.
        viewer = subprocess.Popen([sys.executable, "-c", _VIEWER, str(data), str(fifo), str(fps)])
        with SimPepper() as robot:
            wall = time.perf_counter()
            result = mimic(open_source(f"nite:{fifo}"), robot, settle_s=0.0)
            wall = time.perf_counter() - wall
        viewer.wait(timeout=60)
    lat = result.latencies_s * 1000
    return {"frames": result.frames_sent, "wall_s": wall, "fps": result.frames_sent / wall,
            "p50": np.percentile(lat, 50), "p99": np.percentile(lat, 99), "max": lat.max()}


def main() -> None:
    # --against COMMIT: also the map command with the package as it was at COMMIT, in turn with now.
    against = sys.argv[sys.argv.index("--against") + 1] if "--against" in sys.argv[:-1] else None
    batch = bench_batch()
    shared = _report.shared_dir()
    phases = _map_phases(shared, 100) if shared is not None else []
    stream = bench_stream()
    body = "### Batch mapping (vectorised)\n\n" + _report.table(
        ["what", "frames", "time", "frames/s"], batch)
    if phases:
        body += ("\n\n### Where `narrob map`'s time goes (the same 105,000 frames, its library calls in one process)"
                 "\n\n" + _report.table(["step", "wall", "CPU"], phases))
    body += ("\n\n### Streaming mimic from a named pipe (NiTE frames at 30 frames/s, MuJoCo Pepper)\n\n"
             + _report.table(["frames", "wall time", "frames/s handled", "latency p50", "latency p99", "latency max"],
                             [[stream["frames"], f"{stream['wall_s']:.2f} s", f"{stream['fps']:.1f}",
                               f"{stream['p50']:.3f} ms", f"{stream['p99']:.3f} ms", f"{stream['max']:.3f} ms"]]))
    body += ("\n\n`map_frames` is the vectorised mapping. The whole pipeline adds despiking, holding, "
             "smoothing, the mirror and the limits, all vectorised: the stretches around rejected spikes are "
             "cleaned all in step (one sample of every stretch at a time), and the velocity limiter redoes only "
             "the frames whose predecessor changed until nothing changes. The `narrob map` row is the command as "
             "a user runs it: Python's start, the Kinect text (mapped into memory) read by the vectorised number "
             "reader (`gestures/textnum.py`), the pipeline and the JSON lines made a piece of 8,000 frames at a "
             "time on the idle processors, and written; the best of three runs, timed by "
             "wall clock and by the child's CPU time (user + system), the steadier figure on a shared machine; "
             "the load average is the 1-minute one before and after the runs (when this ran: "
             f"{os.getloadavg()[0]:.1f} on 2 processors). On this virtual machine the same run's system time "
             "varies from 0.15 to 1.6 s with the host (first touches of memory, about 17,500 page faults of this "
             "command, 47,000 before the third round: the same in number from run to run, their cost is not), so "
             "the best of three is the figure to compare. The child keeps its bytecode (as an installed "
             "package does); this machine's PYTHONDONTWRITEBYTECODE would otherwise recompile the package at "
             "every start. The row is defined as before: 105,000 frames is 58 minutes of Kinect at 30 frames/s, "
             "a long file, where Python's start weighs little; a usual take (the one-recording row, 5 seconds of "
             "gesture) is nearly all start-up, Python with click and numpy.")
    body += ("\n\nThe phases table times what the command does in one process: `SkeletonSource.arrays` (read "
             "and parse, only the columns of the nine joints the mapping uses), then `map_to_jsonl`'s pieces "
             "(the pipeline and the JSON lines of 8,000 frames at a time, written); the middle of three runs. "
             "The number reader decodes a file's blocks, and the map runs its pieces, on threads when "
             "processors are idle (nothing else running on them, from `/proc/loadavg`); on a busy machine "
             "they keep to one (threads there cost a third more CPU time and finish no sooner).")
    body += ("\n\nBefore issue 15.4's rework (this section on 2026-12-16 06:37, load 10.6): the whole pipeline on "
             "the real recordings x100 36,397 frames/s; the `narrob map` row 10,736 ms wall, 3,112 ms CPU "
             "(9,780 wall, 33,742 CPU frames/s). After its first round (10:41, load 0.7): 1,411 ms wall, "
             "1,491 ms CPU (74,397 wall, 70,438 CPU frames/s). After its second (14:08, load 0.4): 1,100 ms wall, "
             "1,311 ms CPU (95,413 wall, 80,118 CPU frames/s).")
    if against and shared is not None:
        body += _map_against(shared, against)
    body += ("\n\nLatency: from a frame read off the pipe to its three joint-group commands given to the "
             "robot (mapping, despike, smoothing, mirror, limits, `set_targets`); physics stepping and "
             "rendering excluded. Targets: batch at least 100,000 frames/s, the `narrob map` row 150,000 (issue "
             "15.4; on this shared virtual machine the row moves by a tenth from run to run: `docs/mapping.md` has the "
             "runs of 2026-12-16 and what is left), streaming p99 under "
             "2 ms.")
    print(body)
    _report.write_section("gestures", "Gestures: mapping throughput and mimic latency", body)


def _map_against(shared: Path, commit: str, rounds: int = 7) -> str:
    """The map row's command with the package as it was at ``commit`` and as it is now, run in
    turn ``rounds`` times each on the same file: on a shared machine the only fair before and
    after (the load is the same for both). The best and the median of each, by wall and CPU."""
    import resource

    parts = [f.read_text().strip() for f in sorted((shared / "data" / "kinect2-labanotation").glob("*.csv"))]
    times: dict[str, list[tuple[float, float]]] = {commit: [], "now": []}
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        old.mkdir()
        archive = subprocess.run(["git", "archive", commit, "narrob_agent"], cwd=_report.REPO, check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        csv = Path(tmp) / "six-x100.csv"
        csv.write_text("\n".join(parts * 100) + "\n")
        cmd = [sys.executable, "-c", "from narrob_agent.cli import main; main()",
               "map", "--source", f"kinect2:{csv}", "-o", str(Path(tmp) / "out.jsonl")]
        base = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPATH")}
        envs = {commit: dict(base, PYTHONPATH=str(old), PYTHONPYCACHEPREFIX=str(Path(tmp) / "bc-old")),
                "now": dict(base, PYTHONPYCACHEPREFIX=str(Path(tmp) / "bc-now"))}
        # Run outside the repository: ``python -c`` puts the working folder first on the path.
        for env in envs.values():
            subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=tmp)
        load = os.getloadavg()[0]
        for _ in range(rounds):
            for name, env in envs.items():
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                wall = _timed(lambda: subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=tmp))
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                times[name].append((wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime))
    out = []
    for name, runs in times.items():
        walls, cpus = sorted(w for w, _ in runs), sorted(c for _, c in runs)
        out.append(f"{'package at ' + commit if name == commit else 'now'}: best {walls[0] * 1000:,.0f} ms wall "
                   f"({105_000 / walls[0]:,.0f} frames/s), {cpus[0] * 1000:,.0f} ms CPU "
                   f"({105_000 / cpus[0]:,.0f} frames/s); median {walls[rounds // 2] * 1000:,.0f} ms wall, "
                   f"{cpus[rounds // 2] * 1000:,.0f} ms CPU")
    return (f"\n\nThe `narrob map` row against the package at {commit}, both run in turn {rounds} times on the same "
            f"file (load {load:.1f}-{os.getloadavg()[0]:.1f}; `bench_gestures.py --against {commit}`): "
            + "; ".join(out) + ".")


if __name__ == "__main__":
    main()
