"""The service's settings and the rules on where it may listen.

A service on a loopback address is reachable only from this machine; any other address
(a lab's network) needs a token, so that nobody on that network can drive the robot. The
limits keep one client from filling the memory or the thread pool of the others.
"""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass

from narrob_agent.errors import NarrobError

#: The environment variable a token may come from (so it is not on the command line, where
#: ``ps`` shows it to every user of the machine).
TOKEN_ENV = "NARROB_TOKEN"
#: Shortest token accepted: a guessable token protects nothing.
MIN_TOKEN_CHARS = 16


@dataclass(frozen=True)
class ServiceConfig:
    """Where the service listens and what one client may ask of it.

    Args:
        host, port: the bind address (``port=0``: a free port, chosen by the system).
        token: when set, every request and WebSocket must carry it; required off loopback.
        max_request_bytes: largest HTTP body or WebSocket message.
        max_turn_chars: longest user turn.
        turn_rate, turn_burst: a session may send ``turn_burst`` turns at once, then
            ``turn_rate`` turns a second (a token bucket).
        max_sessions: most sessions alive at once (each keeps dialogue state in memory).
        workers: threads that run whole turns, and as many that carry out turns' actions (a
            slow turn holds one; the others go on).
        frame_fps, frame_size: the robot picture streamed to watchers.
    """

    host: str = "127.0.0.1"
    port: int = 8080
    token: str | None = None
    max_request_bytes: int = 1 << 20
    max_turn_chars: int = 2000
    turn_rate: float = 10.0
    turn_burst: int = 20
    max_sessions: int = 1000
    workers: int = 16
    frame_fps: float = 10.0
    frame_size: tuple[int, int] = (320, 240)

    def __post_init__(self) -> None:
        check_bind(self.host, self.token)
        if not 0 <= self.port <= 65535:
            raise NarrobError(f"--port {self.port}: must be 0-65535")
        for name in ("max_request_bytes", "max_turn_chars", "turn_burst", "max_sessions", "workers"):
            if getattr(self, name) < 1:
                raise NarrobError(f"{name} must be at least 1; got {getattr(self, name)}")
        if not (self.turn_rate > 0 and self.frame_fps > 0):
            raise NarrobError("turn_rate and frame_fps must be positive")


def is_loopback(host: str) -> bool:
    """True for addresses only this machine reaches (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def check_bind(host: str, token: str | None) -> None:
    """Refuse to listen off loopback without a token, and refuse weak tokens anywhere."""
    if token is not None and len(token) < MIN_TOKEN_CHARS:
        raise NarrobError(f"the token has {len(token)} characters; use at least {MIN_TOKEN_CHARS} "
                          "(e.g. python3 -c 'import secrets; print(secrets.token_urlsafe())')")
    if token is None and not is_loopback(host):
        raise NarrobError(f"--host {host} is not a loopback address: give a token (--token or "
                          f"{TOKEN_ENV}) so that only your clients can drive the robot")


def token_from_env(given: str | None) -> str | None:
    """The ``--token`` given, else ``$NARROB_TOKEN``, else None (an empty value is none)."""
    token = given if given is not None else os.environ.get(TOKEN_ENV)
    return token or None
