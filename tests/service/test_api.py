"""The API over a real server: the paper's acquisition dialog, sessions side by side, the
knowledge base, annotation, and the WebSocket carrying turns, events and the robot's picture."""

from __future__ import annotations

import io
import sys
import json
import threading
import time
from pathlib import Path

import pytest

from narrob_agent.dialogue.script import check_turn, parse_script
from narrob_agent.service import ServiceClient
from narrob_agent.service.client import messages

SCRIPTS = Path(__file__).resolve().parent.parent / "dialogue" / "scripts"


def run_script_over_http(http, script_name: str, session: str, turns: int | None = None) -> None:
    """Each turn of a scripted dialogue POSTed to the service, checked like `narrob dialogue run`."""
    script = parse_script(SCRIPTS / script_name)
    if turns is not None:
        del script.turns[turns:]
    assert script.turns
    from narrob_agent.dialogue.actions import DECLARATIONS

    history: list[str] = []
    for turn in script.turns:
        got = http.post(f"/api/sessions/{session}/turns", json={"text": turn.text})
        assert got.status_code == 200, got.text
        body = got.json()
        actions = [DECLARATIONS[a.pop("action")].cls(**a) for a in body["actions"]]
        predicates = http.get(f"/api/sessions/{session}").json()["predicates"]
        ok, expected, actual = check_turn(turn, body["replies"], actions, body["state"], predicates)
        assert ok, "\n".join(history + ["--- expected:"] + expected + ["--- got:"] + actual)
        history += expected


def test_health_and_the_openapi_description(http):
    health = http.get("/api/health").json()
    assert health["status"] == "ok" and health["robot"] is True and health["frames"] is True
    paths = http.get("/openapi.json").json()["paths"]
    for path in ("/api/health", "/api/sessions/{session}/turns", "/api/stories", "/api/annotate",
                 "/api/gestures", "/api/gestures/{name}", "/api/sessions/{session}/stop", "/api/robot/frame.jpg"):
        assert path in paths, path


def test_the_papers_acquisition_dialog_over_http(http):
    run_script_over_http(http, "paper_4_2.txt", "paper")
    gestures = http.get("/api/gestures").json()
    (come,) = [g for g in gestures if "come here" in g["labels"]]
    assert come["frame_count"] > 0
    by_label = http.get("/api/gestures/come here").json()
    assert by_label["name"] == come["name"]
    assert http.get("/api/gestures/moonwalk").status_code == 404


def test_two_sessions_at_once_keep_their_own_dialogue(server):
    import httpx

    results: dict[str, object] = {}

    def converse(session, script):
        try:
            with httpx.Client(base_url=server, timeout=60) as client:
                # (The decline script's last turn lists a built-in KB's gestures: left out.)
                run_script_over_http(client, script, session, -1 if "decline" in script else None)
            results[session] = "ok"
        except BaseException as exc:  # noqa: BLE001 - reported below
            results[session] = exc

    threads = [threading.Thread(target=converse, args=("left", "acquisition_decline.txt")),
               threading.Thread(target=converse, args=("right", "greeting_name.txt"))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert results == {"left": "ok", "right": "ok"}, results


def test_a_slow_turn_does_not_hold_up_another_session(agent):
    """A turn that takes 1.5 s in one session; another session's turns answer meanwhile, and
    the slow session's next turn waits for its first (order kept within a session)."""
    import httpx

    from narrob_agent.service import ServiceConfig, running

    class Slow:  # the real agent, with one session's turns made slow
        def __init__(self, inner):
            self.inner, self.engine, self.kb, self.robot = inner, inner.engine, inner.kb, None

        def handle(self, session, text):
            if session == "slow":
                time.sleep(1.5)
            return self.inner.handle(session, text)

    with running(Slow(agent), ServiceConfig(port=0), timeout=20) as url:
        done: dict[str, float] = {}
        t0 = time.monotonic()

        def post(session, text, key):
            with httpx.Client(base_url=url, timeout=30) as client:
                assert client.post(f"/api/sessions/{session}/turns", json={"text": text}).status_code == 200
            done[key] = time.monotonic() - t0

        slow = [threading.Thread(target=post, args=("slow", "hello", f"slow{k}")) for k in range(2)]
        for t in slow:
            t.start()
            time.sleep(0.05)
        post("quick", "hello", "quick")
        for t in slow:
            t.join(30)
    assert done["quick"] < 1.0, done
    assert done["slow1"] >= done["slow0"] + 1.4, done  # the second waited for the first


def test_a_bad_session_id_is_one_clear_line(http):
    bad = http.post("/api/sessions/a b/turns", json={"text": "hi"})
    assert bad.status_code == 400 and bad.json()["error"].startswith("bad session id")
    assert http.post("/api/sessions/..%2F..%2Fetc/turns", json={"text": "hi"}).status_code in (400, 404)


def test_annotate_in_the_three_layouts(http):
    text = "When they were gone, Cinderella cried bitterly.\n\nThen she heard the thunder."
    got = http.post("/api/annotate", json={"text": text}).json()
    sentences = got["sentences"]
    assert [s["index"] for s in sentences] == [0, 1]
    assert sentences[0]["text"].startswith("When they") and "tokens" in sentences[0]
    # The same annotation in the paper's layout: the mood's tag line, then the sentence.
    paper = http.post("/api/annotate", json={"text": text, "format": "paper"}).json()["text"].splitlines()
    assert paper[0].startswith(f'mood("{sentences[0]["mood"].upper()}"') and paper[1].startswith("When they")
    naoqi = http.post("/api/annotate", json={"text": text, "format": "naoqi"}).json()["text"]
    assert len(naoqi.splitlines()) == 2 and "\\rspd=" in naoqi
    bad = http.post("/api/annotate", json={"text": text, "format": "pdf"})
    assert bad.status_code == 422 and bad.json()["error"].startswith("body.format")


def test_the_websocket_carries_turns_in_order_and_the_robots_picture(server):
    from PIL import Image

    client = ServiceClient(server)
    with client.stream("ws-acq", frames=True) as conn:
        texts = ["NarRob, please pay attention to this new gesture", "End of gesture", "no"]
        for k, text in enumerate(texts):
            conn.send(json.dumps({"type": "turn", "text": text, "id": k}))
        turns, frames = [], []
        for msg in messages(conn, timeout=60):
            if isinstance(msg, bytes):
                frames.append(msg)
            elif msg["type"] == "turn":
                turns.append(msg)
            if len(turns) == 3 and frames:
                break
    assert [t["id"] for t in turns] == [0, 1, 2]
    assert [t["state"] for t in turns] == ["recording", "confirming", "offer_retry"]
    assert [a["action"] for a in turns[1]["actions"]] == ["StopRecording", "PlayBack"]
    image = Image.open(io.BytesIO(frames[-1]))
    assert image.format == "JPEG" and image.size == (320, 240)
    assert len(set(image.convert("L").getdata())) > 20  # a picture, not a blank frame


@pytest.fixture(scope="module")
def live_agent(tmp_path_factory):
    """A real agent on the wall clock, over the built-in knowledge base."""
    from narrob_agent.agent import build_agent

    folder = tmp_path_factory.mktemp("live")
    agent = build_agent(folder / "kb", sessions_dir=folder / "sessions", realtime=True)
    yield agent
    agent.close()


def test_many_sessions_greeting_at_once_are_answered_while_the_head_settles(live_agent):
    """On the wall clock a greeting turns the robot's head for 0.3 s. Twenty sessions greeting
    at once (6 s of motion, one after the other, on the one robot) are each answered at once,
    and so is another session's question; the head settles on the mood in the background."""
    agent = live_agent
    import httpx

    from narrob_agent.narrate.expression import look
    from narrob_agent.service import ServiceConfig, running

    with running(agent, ServiceConfig(port=0, workers=4), timeout=20) as url:
        took: dict[str, float] = {}

        def post(session, text):
            t0 = time.monotonic()
            with httpx.Client(base_url=url, timeout=30) as client:
                got = client.post(f"/api/sessions/{session}/turns", json={"text": text})
            assert got.status_code == 200, got.text
            took[session] = time.monotonic() - t0
            return got.json()

        first = post("warm", "hello")
        assert [a["action"] for a in first["actions"]] == ["ExpressEmotion"]
        greeters = [threading.Thread(target=post, args=(f"g{k}", "hello")) for k in range(20)]
        for t in greeters:
            t.start()
        post("asker", "what stories do you know?")
        for t in greeters:
            t.join(30)
    assert len(took) == 22
    assert max(took.values()) < 2.0, took  # not 6 s of motion queued on the one robot
    assert agent.wait_idle("warm", timeout=5)
    _eyes, _shoulders, pitch = look("joy")
    assert abs(agent.robot.angles()["HeadPitch"] - pitch) < 0.05


def test_a_question_is_answered_while_every_turn_thread_moves_the_robot(live_agent):
    """With one turn thread, busy playing a gesture on the wall clock for seconds, another
    session's question is still answered at once: once the agent is prepared (the health
    says so), the dialogue's answer is computed on the event loop and only the robot's part
    goes to the pool."""
    agent = live_agent
    import httpx

    from narrob_agent.service import ServiceConfig, running

    with running(agent, ServiceConfig(port=0, workers=1), timeout=20) as url, \
            httpx.Client(base_url=url, timeout=60) as client:
        deadline = time.monotonic() + 60
        while not client.get("/api/health").json()["prepared"]:
            assert time.monotonic() < deadline, "the agent was never prepared"
            time.sleep(0.1)
        gesture: dict = {}

        def wave():
            t0 = time.monotonic()
            with httpx.Client(base_url=url, timeout=60) as other:
                gesture["body"] = other.post("/api/sessions/waver/turns", json={"text": "can you wave?"}).json()
            gesture["s"] = time.monotonic() - t0

        waving = threading.Thread(target=wave)
        waving.start()
        time.sleep(0.4)  # the gesture is under way on the one turn thread
        t0 = time.monotonic()
        answer = client.post("/api/sessions/asker/turns", json={"text": "what stories do you know?"}).json()
        asked_s = time.monotonic() - t0
        waving.join(60)
    assert [a["action"] for a in gesture["body"]["actions"]] == ["PerformGesture"]
    assert gesture["s"] > 1.0, gesture  # the gesture took its time on the wall clock...
    assert answer["replies"][0].startswith("I know these stories")
    assert asked_s < gesture["s"] - 0.6, (asked_s, gesture["s"])  # ...and the question did not wait for it


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="nice is per thread on Linux only")
def test_the_robots_motions_run_below_the_answers_cpu_priority():
    """The threads that carry out turns' actions (the robot's motions, and the threads they
    start, such as a story's) sit MOTION_NICE steps of nice below the event loop that answers;
    the loop, and the pool for whole turns and stops, keep their own."""
    import os

    from narrob_agent.service import ServiceConfig
    from narrob_agent.service.sessions import MOTION_NICE, TurnRunner

    def nice() -> int:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    def nice_of_a_started_thread() -> int:
        got: list[int] = []
        thread = threading.Thread(target=lambda: got.append(nice()))
        thread.start()
        thread.join()
        return got[0]

    loop_nice = nice()
    runner = TurnRunner(object(), ServiceConfig(port=0, workers=2))
    try:
        moving = runner.motions.submit(nice).result(10)
        started = runner.motions.submit(nice_of_a_started_thread).result(10)
        whole = runner.pool.submit(nice).result(10)
    finally:
        runner.close()
    assert moving == started == min(19, loop_nice + MOTION_NICE)
    assert whole == nice() == loop_nice
