"""Running the app on uvicorn: in the foreground (``narrob serve``) or in a thread (tests,
benchmarks, a program embedding the service), always on the address the config allows."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator

from narrob_agent.errors import NarrobError
from narrob_agent.service.config import ServiceConfig

#: Seconds open connections (a WebSocket, a slow turn) get to finish when the server stops.
GRACEFUL_S = 3


def _server(agent, config: ServiceConfig):
    import uvicorn

    from narrob_agent.service.app import create_app

    app = create_app(agent, config)
    # No access log: a token given as ?token= would be written into it.
    # No per-message compression: turns and events are a few hundred bytes and frames are
    # JPEGs, so deflate would only cost CPU on both ends of every message.
    uv = uvicorn.Config(app, host=config.host, port=config.port, log_level="warning", access_log=False,
                        ws_max_size=config.max_request_bytes, ws_per_message_deflate=False,
                        timeout_graceful_shutdown=GRACEFUL_S, lifespan="on", server_header=False)
    return uvicorn.Server(uv)


def _bound_url(server, config: ServiceConfig) -> str:
    sock = server.servers[0].sockets[0]
    host, port = sock.getsockname()[:2]
    host = f"[{host}]" if ":" in host else host
    return f"http://{host}:{port}"


@contextlib.contextmanager
def running(agent, config: ServiceConfig | None = None, timeout: float = 30.0) -> Iterator[str]:
    """Serve ``agent`` in a background thread; yields the base URL (``port=0``: a free port)
    and stops the server, waiting for it, on leaving."""
    config = config or ServiceConfig(port=0)
    server = _server(agent, config)
    # Not the main thread: signals are the embedding program's.
    server.install_signal_handlers = lambda: None
    failed: list[BaseException] = []

    def run():
        try:
            server.run()
        except BaseException as exc:  # noqa: BLE001 - reported to the caller below
            failed.append(exc)

    thread = threading.Thread(target=run, daemon=True, name="narrob-uvicorn")
    thread.start()
    try:
        ready = threading.Event()
        while not server.started and thread.is_alive() and not ready.wait(0.02):
            pass
        if not server.started:
            thread.join(timeout)
            why = failed[0] if failed else "it exited"
            raise NarrobError(f"the service did not start on {config.host}:{config.port}: {why}")
        yield _bound_url(server, config)
    finally:
        server.should_exit = True
        thread.join(timeout)


class _Stopped(Exception):
    """SIGTERM, after uvicorn's graceful shutdown."""


def _raise_stopped(_signum, _frame) -> None:
    raise _Stopped


def serve(agent, config: ServiceConfig, announce: Callable[[str], None] = print) -> None:
    """Serve ``agent`` until interrupted (Ctrl-C or SIGTERM stop it gracefully)."""
    server = _server(agent, config)
    original = server.startup

    async def startup(sockets=None):
        await original(sockets)
        if server.started:
            announce(f"NarRob is serving on {_bound_url(server, config)} (Ctrl-C stops it)")

    server.startup = startup
    # uvicorn shuts down gracefully on SIGINT/SIGTERM, then raises the signal again with the
    # handlers it found: make those end this call, so the caller still closes the agent (a
    # NAOqi robot is put back as it was) and the process exits 0.
    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    try:
        server.run()
    except (KeyboardInterrupt, _Stopped):
        announce("NarRob stopped")
        return
    finally:
        signal.signal(signal.SIGTERM, previous)
    if not server.started:
        raise NarrobError(f"could not listen on {config.host}:{config.port} (in use, or not this machine's?)")
