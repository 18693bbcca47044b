"""The HTTP and WebSocket API over one agent, and the tablet page, as a FastAPI app.

:func:`create_app` wires the parts: the :class:`~narrob_agent.service.guard.Guard` in front
of everything, a :class:`~narrob_agent.service.sessions.TurnRunner` for turns, an
:class:`~narrob_agent.service.streaming.EventHub` for the agent's events and a
:class:`~narrob_agent.service.streaming.FrameStreamer` for the robot's picture. Routes only
translate between JSON and those parts. Every path the service reads from disk is fixed
here (the page's three files, read once); nothing a client sends names a file.

The one robot is shared by every session: each session has its own dialogue (state,
recordings, story), the body is one, so what one session makes it do every watcher sees,
and the stop button stops the session that pressed it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from contextlib import asynccontextmanager
from importlib import resources
from typing import Literal

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from narrob_agent import __version__
from narrob_agent.errors import NarrobError
from narrob_agent.service.config import ServiceConfig
from narrob_agent.service.guard import COOKIE, Guard, presented_token
from narrob_agent.service.sessions import LimitError, TurnRunner, settle_heap
from narrob_agent.service.streaming import EventHub, FrameStreamer, Outbox

log = logging.getLogger(__name__)

#: The page's files: the only files the service serves, read once when the app is made.
STATIC = {"/static/app.js": ("app.js", "text/javascript; charset=utf-8"),
          "/static/style.css": ("style.css", "text/css; charset=utf-8")}


class TurnIn(BaseModel):
    text: str = Field(description="What the user says, as typed or recognised.")


class TurnOut(BaseModel):
    session: str
    replies: list[str] = Field(description="What the robot said, in order.")
    actions: list[dict] = Field(description="The actions carried out: {'action': name, ...arguments}.")
    state: str = Field(description="The session's dialogue state after the turn.")
    seconds: float = Field(description="Time the turn took in the agent.")


class AnnotateIn(BaseModel):
    text: str = Field(description="The story (plain text; paragraphs separated by blank lines).")
    format: Literal["json", "paper", "naoqi"] = Field(
        "json", description="json: one object per sentence; paper: the paper's tag lines; naoqi: "
                            "ALAnimatedSpeech text.")


class Health(BaseModel):
    status: str
    version: str
    sessions: int
    robot: bool = Field(description="Whether the service drives a robot.")
    frames: bool = Field(description="Whether the robot's picture is streamed (a simulated robot).")
    events: bool = Field(description="Whether the agent streams its events (storyteller, replies).")
    prepared: bool = Field(description="Whether the agent has loaded what answering loads on first use "
                                       "(WordNet, the stories' profiles; seconds after start): until then "
                                       "every turn runs in the thread pool.")
    uptime_s: float


def _page_files() -> dict[str, bytes]:
    folder = resources.files("narrob_agent.service") / "static"
    return {name: (folder / name).read_bytes() for name in ("index.html", "app.js", "style.css")}


def _error(status: int, message: str, retry_after: float | None = None) -> JSONResponse:
    headers = {"Retry-After": str(max(1, round(retry_after)))} if retry_after else None
    return JSONResponse({"error": message}, status_code=status, headers=headers)


def _gesture_json(info) -> dict:
    return {"name": info.name, "labels": list(info.labels), "lemmas": list(info.lemmas),
            "synsets": list(info.synsets), "types": list(info.types), "emotions": list(info.emotions),
            "duration_s": info.duration_s, "frame_count": info.frame_count}


def create_app(agent, config: ServiceConfig | None = None) -> FastAPI:
    """The service app over ``agent`` (an :class:`~narrob_agent.agent.Agent`).

    The app does not close the agent; whoever built it does (see :func:`serve`).
    """
    config = config or ServiceConfig()
    files = _page_files()
    kb_lock = threading.Lock()        # the KB (owlready2) is read by one thread at a time
    annotate_lock = threading.Lock()  # the parser is not shared between threads
    started = time.monotonic()
    parts: dict = {}

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        loop = asyncio.get_running_loop()
        settle_heap()
        parts["runner"] = TurnRunner(agent, config)
        parts["hub"] = hub = EventHub(loop)
        parts["events"] = hub.attach(agent)
        robot = getattr(agent, "robot", None)
        parts["frames"] = (FrameStreamer(robot, loop, config.frame_fps, config.frame_size)
                           if robot is not None else None)
        try:
            yield
        finally:
            hub.close()
            if parts["frames"] is not None:
                parts["frames"].close()
            parts["runner"].close()

    app = FastAPI(title="NarRob", version=__version__, lifespan=lifespan,
                  description="A storytelling robot's dialogue, stories, gestures and annotation, "
                              "over HTTP and WebSocket. See docs/service.md.")

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException):
        return _error(exc.status_code, str(exc.detail))

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError):
        first = exc.errors()[0] if exc.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()))
        return _error(422, f"{where}: {first.get('msg', 'invalid request')}")

    @app.exception_handler(LimitError)
    async def limit_error(request: Request, exc: LimitError):
        return _error(exc.status, str(exc), exc.retry_after)

    @app.exception_handler(NarrobError)
    async def narrob_error(request: Request, exc: NarrobError):
        return _error(400, str(exc))

    runner = lambda: parts["runner"]

    async def kb_call(fn, *args):
        def locked():
            with kb_lock:
                return fn(*args)
        return await runner().call(locked)

    @app.get("/api/health", response_model=Health, tags=["service"])
    async def health() -> dict:
        streamer = parts.get("frames")
        return {"status": "ok", "version": __version__, "sessions": runner().session_count,
                "robot": getattr(agent, "robot", None) is not None,
                "frames": streamer is not None and not streamer.unavailable,
                "events": bool(parts.get("events")), "prepared": runner().answers_on_loop,
                "uptime_s": round(time.monotonic() - started, 3)}

    @app.post("/api/sessions/{session}/turns", response_model=TurnOut, tags=["dialogue"])
    async def turn(session: str, body: TurnIn) -> dict:
        """One user turn; answers when the turn's actions are done (a story goes on after it)."""
        return (await runner().turn(session, body.text)).to_json()

    @app.get("/api/sessions/{session}", tags=["dialogue"])
    async def session_state(session: str) -> dict:
        """The session's dialogue state and predicates (what the dialogue remembers)."""
        from narrob_agent.dialogue.events import check_session_id

        check_session_id(session)
        predicates = await runner().call(agent.engine.predicates, session)
        state = await runner().call(agent.engine.state, session)
        return {"session": session, "state": state, "predicates": predicates}

    @app.post("/api/sessions/{session}/stop", tags=["dialogue"])
    async def stop(session: str) -> dict:
        """Stop what this session's robot does (a story, a gesture): the page's stop button."""
        from narrob_agent.dialogue.events import check_session_id

        check_session_id(session)
        stopper = getattr(agent, "stop", None)
        if stopper is None:
            return {"session": session, "stopped": False}
        await asyncio.get_running_loop().run_in_executor(None, stopper, session)
        return {"session": session, "stopped": True}

    @app.get("/api/stories", tags=["knowledge"])
    async def stories() -> list[dict]:
        found = await kb_call(agent.kb.stories)
        return [{"name": c.name, "title": c.label, "description": c.description} for c in found]

    @app.get("/api/gestures", tags=["knowledge"])
    async def gestures() -> list[dict]:
        return [_gesture_json(g) for g in await kb_call(agent.kb.gestures)]

    @app.get("/api/gestures/{name}", tags=["knowledge"])
    async def gesture(name: str):
        def find():
            try:
                return agent.kb.gesture(name)
            except NarrobError:
                found = agent.kb.find(label=name)
                if not found:
                    raise
                return found[0]
        try:
            return _gesture_json(await kb_call(find))
        except NarrobError as exc:
            return _error(404, str(exc))

    annotators: dict = {}

    def annotate_text(text: str):
        with annotate_lock:
            annotator = getattr(agent, "annotator", None)
            if annotator is None:  # an agent without one: build ours from the KB's labels
                if "own" not in annotators:
                    from narrob_agent.narrate import Annotator

                    with kb_lock:
                        labels = agent.kb.labels()
                    annotators["own"] = Annotator(labels)
                annotator = annotators["own"]
            return annotator.annotate_text(text)

    @app.post("/api/annotate", tags=["annotation"])
    async def annotate(body: AnnotateIn) -> dict:
        """Sentences with their gesture tags and moods (the body's ``format`` picks the layout)."""
        from narrob_agent.narrate import formats

        anns = await runner().call(annotate_text, body.text)
        if body.format == "json":
            return {"format": "json", "sentences": [formats.annotation_to_dict(a) for a in anns]}
        return {"format": body.format, "text": formats.render(anns, body.format)}

    @app.get("/api/robot", tags=["robot"])
    async def robot_state() -> dict:
        """The robot's clock (seconds; it advances while the robot moves) and joint angles."""
        robot = getattr(agent, "robot", None)
        if robot is None:
            return _error(404, "this service has no robot")  # type: ignore[return-value]

        def read():
            return {"time": robot.time, "angles": robot.angles()}
        return await asyncio.get_running_loop().run_in_executor(None, read)

    @app.get("/api/robot/frame.jpg", tags=["robot"], response_class=Response)
    async def robot_frame():
        """The robot's picture now, as a JPEG."""
        streamer = parts.get("frames")
        if streamer is None:
            return _error(404, "this service has no robot")
        try:
            jpeg = await asyncio.get_running_loop().run_in_executor(None, streamer.frame)
        except NarrobError as exc:
            return _error(404, str(exc))
        return Response(jpeg, media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    @app.websocket("/api/sessions/{session}/stream")
    async def stream(ws: WebSocket, session: str):
        await session_stream(ws, session, agent, parts, config)

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    async def page(request: Request):
        response = HTMLResponse(files["index.html"], headers={"Cache-Control": "no-store"})
        token = presented_token(request.scope, {k.lower(): v for k, v in request.headers.items()})
        if config.token is not None and token is not None:
            # The page's own requests (script, API, WebSocket) then carry the token as a
            # cookie only this site's pages send.
            response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return response

    for route, (name, media) in STATIC.items():
        def serve_file(name=name, media=media):
            return Response(files[name], media_type=media)
        app.add_api_route(route, serve_file, methods=["GET"], include_in_schema=False)

    app.add_middleware(Guard, config=config)  # outside every route, the WebSocket included
    return app


async def session_stream(ws: WebSocket, session: str, agent, parts: dict, config: ServiceConfig) -> None:
    """One WebSocket of one session.

    In: ``{"type": "turn", "text": ..., "id": ...}``, ``{"type": "stop"}``, ``{"type":
    "frames", "on": true|false}``. Out: ``{"type": "hello"}``, ``{"type": "turn", ...}`` per
    turn (in order), ``{"type": "event", "event": {...}}`` as the agent's events happen,
    ``{"type": "error", "error": ..., "status": ...}``, and binary JPEG frames while watching.
    """
    from narrob_agent.dialogue.events import check_session_id

    try:
        check_session_id(session)
    except NarrobError as exc:
        await ws.close(code=1008, reason=str(exc)[:120])
        return
    await ws.accept()
    runner: TurnRunner = parts["runner"]
    hub: EventHub = parts["hub"]
    frames: FrameStreamer | None = parts["frames"]
    box = Outbox()
    hub.add(session, box)
    pending: set[asyncio.Task] = set()

    async def writer():
        while True:
            message = await box.get()
            if box.overflowed:
                await ws.close(code=1013, reason="this client did not read its events fast enough")
                return
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(json.dumps(message))

    async def run_turn(text, ident):
        try:
            reply = await runner.turn(session, text)
            box.put({"type": "turn", "id": ident, **reply.to_json()})
        except LimitError as exc:
            box.put({"type": "error", "id": ident, "error": str(exc), "status": exc.status})
        except NarrobError as exc:
            box.put({"type": "error", "id": ident, "error": str(exc), "status": 400})

    writing = asyncio.create_task(writer())
    try:
        state = await runner.call(agent.engine.state, session)
        box.put({"type": "hello", "session": session, "state": state, "events": bool(parts.get("events"))})
        while True:
            raw = await ws.receive_text()
            if len(raw) > config.max_request_bytes:
                box.put({"type": "error", "error": f"message of {len(raw)} characters is over the limit", "status": 413})
                continue
            try:
                message = json.loads(raw)
                kind = message.get("type")
            except (ValueError, AttributeError):
                box.put({"type": "error", "error": "messages are JSON objects with a 'type'", "status": 400})
                continue
            if kind == "turn":
                task = asyncio.create_task(run_turn(message.get("text"), message.get("id")))
                pending.add(task)
                task.add_done_callback(pending.discard)
            elif kind == "stop":
                stopper = getattr(agent, "stop", None)
                if stopper is not None:
                    await asyncio.get_running_loop().run_in_executor(None, stopper, session)
                box.put({"type": "stopped", "id": message.get("id")})
            elif kind == "frames":
                if frames is None:
                    box.put({"type": "error", "error": "this service has no robot", "status": 404})
                elif message.get("on", True):
                    frames.watch(box)
                else:
                    frames.unwatch(box)
            else:
                box.put({"type": "error", "error": f"unknown message type {kind!r}; use turn, stop or frames",
                         "status": 400})
    except WebSocketDisconnect:
        pass
    finally:
        hub.remove(session, box)
        if frames is not None:
            frames.unwatch(box)
        writing.cancel()
        for task in list(pending):  # the turns themselves finish in the pool
            task.cancel()
