"""Benchmark of the service (``narrob serve``) and of annotation on a Dask cluster.

1. 50 WebSocket clients at once on loopback, each sending dialogue turns ("hello", "what
   stories do you know?" ...): turn latency p50/p99 as the client sees it (send to reply),
   paced at 5 turns a second each (the headline, three times), in step, at a chat-like 1 turn a
   second each, flat out, and on the wall clock (the default ``narrob serve``). Two of the six turns ("hello", "how are you?") express a mood, which aims the
   robot's head: their p99 is given apart from the turns that move nothing. The server runs in
   its own process (``narrob serve --fast``, the simulated robot loaded), the clients in this
   one (on uvloop); the server's CPU time per turn is read from /proc (other work on the machine delays
   turns but barely changes it). The same turns' CPU time inside ``Agent.handle`` is measured
   in this process too.
2. ``annotate_batch`` over the shared tales on a local Dask cluster of 2 workers against 2 local
   worker processes (``-j 2``): sentences per second, and whether the files are byte-identical.

Writes the ``service`` section of docs/benchmarks.md.
Run: .venv/bin/python benchmarks/bench_service.py [--clients 50] [--turns 40] [--skip-dask]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import REPO, shared_dir, table, write_section

TURNS = ["hello", "what stories do you know?", "how are you?", "what gestures do you know?",
         "who are you?", "thank you"]
TARGET_P99_MS = 10.0


def start_server(folder: Path, turn_rate: float, realtime: bool = False) -> tuple[subprocess.Popen, str]:
    cmd = [str(REPO / ".venv" / "bin" / "narrob"), "serve", "--port", "0", "--realtime" if realtime else "--fast",
           "--kb", str(folder / "kb"), "--turn-rate", str(turn_rate)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=folder)
    deadline = time.monotonic() + 120
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if "serving on " in line:
            url = line.split("serving on ", 1)[1].split()[0]
            wait_prepared(url, deadline)
            return proc, url
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise SystemExit(f"the service did not start: {proc.stderr.read()}")


def wait_prepared(url: str, deadline: float) -> None:
    """Wait until the service has loaded what answering loads on first use (WordNet: seconds),
    as a user does who starts it and then talks to it."""
    import httpx

    while time.monotonic() < deadline:
        if httpx.get(url + "/api/health", timeout=10).json().get("prepared"):
            return
        time.sleep(0.2)
    raise SystemExit("the service was not prepared within its start-up time")


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def client(url: str, k: int, turns: int, pace_s: float, out: list[tuple[float, bool]], errors: list[str],
                 agent_ms: list[float], in_step: bool = False) -> None:
    import websockets

    ws_url = "ws" + url[4:] + f"/api/sessions/bench-{k}/stream"
    async with websockets.connect(ws_url, max_size=None) as ws:
        json.loads(await ws.recv())  # hello
        # Independent users: each client at its own phase of the period (seeded, so every run
        # is the same). In step: ten phases only, so five clients send at the same instant.
        phase = (k % 10) / 10 if in_step else float(np.random.default_rng(k).uniform())
        await asyncio.sleep(pace_s * phase)
        for n in range(turns):
            t0 = time.perf_counter()
            await ws.send(json.dumps({"type": "turn", "text": TURNS[(k + n) % len(TURNS)], "id": n}))
            while True:
                msg = json.loads(await ws.recv())
                if msg.get("id") == n and msg["type"] in ("turn", "error"):
                    break
            out.append(((time.perf_counter() - t0) * 1000, bool(msg.get("actions"))))
            if msg["type"] == "error":
                errors.append(msg["error"])
            else:
                agent_ms.append(msg["seconds"] * 1000)
            await asyncio.sleep(max(0.0, pace_s - (time.perf_counter() - t0)))


def run_clients(coro):
    """Run the clients on uvloop, as the server runs: the clients are the instrument, and on
    asyncio's own loop their share of these 2 processors (0.4-0.5 ms a turn) was enough to
    widen the tail they measure."""
    import uvloop

    return uvloop.run(coro)


async def load(url: str, clients: int, turns: int, pace_s: float, pid: int | None = None,
               in_step: bool = False) -> dict:
    latencies: list[tuple[float, bool]] = []
    errors: list[str] = []
    agent_ms: list[float] = []
    cpu0 = cpu_seconds(pid) if pid is not None else 0.0
    t0 = time.perf_counter()
    await asyncio.wait_for(asyncio.gather(*(client(url, k, turns, pace_s, latencies, errors, agent_ms, in_step)
                                            for k in range(clients))), timeout=600)
    wall = time.perf_counter() - t0
    cpu = cpu_seconds(pid) - cpu0 if pid is not None else float("nan")
    lat = np.array([ms for ms, _moved in latencies])
    still = np.array([ms for ms, moved in latencies if not moved])
    return {"turns": len(lat), "errors": len(errors), "wall_s": wall, "p50": float(np.percentile(lat, 50)),
            "p99": float(np.percentile(lat, 99)), "max": float(lat.max()), "rate": len(lat) / wall,
            "still_p99": float(np.percentile(still, 99)), "server_cpu_ms": cpu * 1000 / len(lat),
            "agent_p50": float(np.percentile(agent_ms, 50)), "agent_p99": float(np.percentile(agent_ms, 99))}


#: (label, seconds between one client's turns, turns per client: None for --turns, in step),
#: on the fast clock and then on the wall clock (the default `narrob serve`).
RUNS = (*((f"paced, 5 turns/s each (run {k})", 0.2, None, False) for k in (1, 2, 3)),
        ("paced, in step (5 clients at once)", 0.2, None, True),
        ("chat-like, 1 turn/s each", 1.0, 20, False), ("flat out", 0.0, None, False))
WALL_CLOCK_RUNS = (("wall clock: paced, 5 turns/s each", 0.2, None, False),)


def bench_turns(clients: int, turns: int) -> list[list]:
    rows = []
    for realtime, runs in ((False, RUNS), (True, WALL_CLOCK_RUNS)):
        with tempfile.TemporaryDirectory() as tmp:
            proc, url = start_server(Path(tmp), turn_rate=1000.0, realtime=realtime)
            try:
                run_clients(load(url, 2, 5, 0.0))  # warm-up
                for label, pace, count, in_step in runs:
                    load_avg = os.getloadavg()[0]
                    r = run_clients(load(url, clients, count or turns, pace, proc.pid, in_step))
                    rows.append([label, clients, r["turns"], r["errors"], f"{r['rate']:.0f}", f"{r['p50']:.2f}",
                                 f"{r['p99']:.2f}", f"{r['still_p99']:.2f}", f"{r['max']:.1f}",
                                 f"{r['agent_p50']:.2f}", f"{r['agent_p99']:.2f}", f"{r['server_cpu_ms']:.2f}",
                                 f"{load_avg:.1f}"])
                    print(label, r, flush=True)
            finally:
                proc.terminate()
                proc.wait(30)
    return rows


def bench_agent_cpu(clients: int, turns: int) -> list[list]:
    """CPU time of ``Agent.handle`` for the same turns in this process (thread_time: what a
    turn costs, whoever else runs on the machine), the simulated robot on the fast clock."""
    from narrob_agent.agent import build_agent

    with tempfile.TemporaryDirectory() as tmp:
        agent = build_agent(Path(tmp) / "kb", sessions_dir=Path(tmp) / "sessions", robot="sim", realtime=False)
        try:
            for n in range(10):
                agent.handle("warm-up", TURNS[n % len(TURNS)])
            cpu: list[tuple[float, bool]] = []
            for n in range(turns):
                for k in range(clients):
                    c0 = time.thread_time()
                    turn = agent.handle(f"bench-{k}", TURNS[(k + n) % len(TURNS)])
                    cpu.append(((time.thread_time() - c0) * 1000, bool(turn.actions)))
        finally:
            agent.close()
    rows = []
    for label, values in (("all turns", [ms for ms, _m in cpu]), ("turns that move nothing", [ms for ms, m in cpu if not m]),
                          ("turns that aim the head", [ms for ms, m in cpu if m])):
        rows.append([label, len(values), f"{np.percentile(values, 50):.2f}", f"{np.percentile(values, 99):.2f}",
                     f"{max(values):.2f}"])
        print(rows[-1], flush=True)
    return rows


def bench_dask(files: list[Path]) -> tuple[list[list], bool]:
    from narrob_agent.narrate.batch import annotate_batch, collect_inputs
    from narrob_agent.ontology import open_kb

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        labels = open_kb(Path(tmp) / "kb").labels()
        items = collect_inputs([str(f) for f in files])
        outs = {}
        for label, kwargs in (("Dask local:2", {"cluster": "local:2"}), ("-j 2", {"jobs": 2})):
            out = Path(tmp) / label.replace(" ", "_").replace(":", "")
            t0 = time.perf_counter()
            results = list(annotate_batch(items, labels, fmt="jsonl", out_dir=out, **kwargs))
            wall = time.perf_counter() - t0
            sentences = sum(r.sentences for r in results)
            rows.append([label, len(items), sentences, f"{wall:.1f}", f"{sentences / wall:.0f}",
                         sum(1 for r in results if r.error)])
            print(label, rows[-1], flush=True)
            outs[label] = {p.name: p.read_bytes() for p in out.iterdir()}
        same = outs["Dask local:2"] == outs["-j 2"]
    return rows, same


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--turns", type=int, default=40)
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    load_avg = os.getloadavg()[0]
    rows = bench_turns(args.clients, args.turns)
    cpu_rows = bench_agent_cpu(args.clients, args.turns)
    body = [f"`narrob serve --fast` in its own process (the simulated robot loaded; the last run: `narrob serve`, "
            f"on the wall clock, the default), {args.clients} WebSocket clients in one asyncio process (on uvloop) on loopback, "
            f"{args.turns} turns each (20 at the chat-like pace) of {', '.join(repr(t) for t in TURNS)}; latency "
            "is the client's, send to reply. Each client sends a turn every 0.2 s (1 s chat-like) after its "
            "answer, at its own phase (seeded; independent users), except 'in step': ten phases, five clients "
            "sending at the same instant. The service is measured once it says it is prepared (/api/health: "
            "WordNet loaded, seconds after start). 'hello' and 'how are you?' express a mood, which aims "
            "the robot's head (0.3 s of motion: simulated in the turn on the fast clock, settling in the "
            "background on the wall clock): the 'p99 ms, nothing moved' column leaves them out. 'in agent' is "
            "the server's time from taking the turn to its answer (waits included); 'server CPU' is the server "
            "process's CPU time (all threads) over the run divided by the turns. The turn-rate limit was raised "
            f"(`--turn-rate 1000`). Load average at the start: {load_avg:.1f}, and per run in the last column "
            "(2 cores).",
            "",
            table(["run", "clients", "turns", "errors", "turns/s", "p50 ms", "p99 ms", "p99 ms, nothing moved",
                   "max ms", "in agent p50 ms", "in agent p99 ms", "server CPU ms/turn", "load"], rows),
            "",
            f"Target: p99 under {TARGET_P99_MS:g} ms for turns without robot motion, at 5 turns/s each.",
            "",
            "CPU time inside `Agent.handle` for the same turns, in one process (thread_time, "
            f"{args.clients} sessions interleaved):",
            "",
            table(["turns", "count", "p50 ms", "p99 ms", "max ms"], cpu_rows)]
    tales = shared_dir()
    if not args.skip_dask and tales is not None:
        files = sorted((tales / "data" / "stories").glob("*.txt"))
        dask_rows, same = bench_dask(files)
        body += ["", "### Annotation on a local Dask cluster (2 workers) against `-j 2`", "",
                 f"All {len(files)} tales of ../shared/data/stories, JSON lines; the time includes starting "
                 "the workers (each builds its annotator once).", "",
                 table(["run", "files", "sentences", "wall s", "sentences/s", "failed"], dask_rows), "",
                 f"Outputs byte-identical: {'yes' if same else 'NO'}."]
    write_section("service", "Service: WebSocket turn latency, annotation on Dask", "\n".join(body))


if __name__ == "__main__":
    main()
