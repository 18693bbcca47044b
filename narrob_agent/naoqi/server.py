"""``narrob naoqi-sim``: the simulated Pepper published as NAOqi services on a local libqi session.

:class:`SimServer` starts a :class:`~narrob_agent.naoqi.world.SimWorld`, makes the services of
:mod:`~narrob_agent.naoqi.services` and registers them on a standalone libqi session that
listens on loopback (``tcp://127.0.0.1:PORT``; port 0 picks a free one). NAOqi scripts and
:class:`~narrob_agent.robot.naoqi.NaoqiRobot` connect to :attr:`SimServer.url`.

Animations for ALAnimatedSpeech come from a few built-in NAOqi names (``animations/Stand/
Gestures/Hey_1`` ...) and from the knowledge base's gesture recordings (``narrob/NAME``, the
names :func:`narrob_agent.narrate.formats.to_naoqi` writes), loaded when first asked for.
"""

from __future__ import annotations

import ipaddress
import threading
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlparse

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.naoqi.world import Animation, SimWorld

__all__ = ["BUILTIN_ANIMATIONS", "SimServer", "kb_animations"]


def _keys(names: tuple[str, ...], times: list[float], rows: list[list[float]]) -> Animation:
    return Animation(names, np.array(times, float), np.array(rows, float))


_RARM = ("RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw")
_BOTH = _RARM + ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw")
_R_DOWN = [1.56, -0.14, 1.22, 0.52, 0.0]
_L_DOWN = [1.56, 0.14, -1.22, -0.52, 0.0]

#: A few of NAOqi's built-in animation names, as short keyframe motions of our own.
BUILTIN_ANIMATIONS: dict[str, Animation] = {
    "animations/Stand/Gestures/Hey_1": _keys(_RARM, [0.6, 1.0, 1.4, 1.8, 2.2, 2.8], [
        [-0.2, -1.1, 1.57, 1.35, 1.5], [-0.2, -1.1, 1.57, 0.75, 1.5], [-0.2, -1.1, 1.57, 1.35, 1.5],
        [-0.2, -1.1, 1.57, 0.75, 1.5], [-0.2, -1.1, 1.57, 1.35, 1.5], _R_DOWN]),
    "animations/Stand/Gestures/Explain_1": _keys(_BOTH, [0.6, 1.3, 2.0], [
        [0.6, -0.3, 1.6, 1.0, 1.2, 0.6, 0.3, -1.6, -1.0, -1.2],
        [0.4, -0.5, 1.4, 0.8, 1.2, 0.4, 0.5, -1.4, -0.8, -1.2],
        _R_DOWN + _L_DOWN]),
    "animations/Stand/Gestures/ShowSky_1": _keys(_RARM, [0.8, 1.8, 2.6], [
        [-1.2, -0.3, 1.0, 0.3, 0.5], [-1.3, -0.3, 1.0, 0.3, 0.5], _R_DOWN]),
}


def kb_animations(kb_dir: str | Path | None) -> Callable[[str], Animation | None]:
    """Animations ``narrob/NAME`` from the knowledge base's recordings (opened on first use)."""
    cache: dict[str, Animation | None] = {}
    state: dict[str, object] = {}
    lock = threading.Lock()

    def lookup(name: str) -> Animation | None:
        gesture = name[len("narrob/"):] if name.startswith("narrob/") else None
        if gesture is None:
            return None
        with lock:
            if gesture not in cache:
                from narrob_agent.ontology import open_kb

                if "kb" not in state:
                    state["kb"] = open_kb(kb_dir)
                kb = state["kb"]
                try:
                    rec = kb.load_recording(gesture)  # type: ignore[attr-defined]
                except NarrobError:
                    cache[gesture] = None
                else:
                    times = rec.times_s
                    # Every joint the recording carries: the arms, the head, and the bow's hip.
                    cache[gesture] = Animation(rec.joints, times - times[0] + 1e-3, rec.joint_angles())
            return cache[gesture]

    return lookup


def _loopback(host: str) -> None:
    try:
        loop = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loop = host == "localhost"
    if not loop:
        raise NarrobError(f"naoqi-sim binds to loopback only; {host!r} is not a loopback address")


class SimServer:
    """The simulated Pepper's NAOqi services on ``tcp://HOST:PORT`` until :meth:`close`.

    Args:
        port: TCP port (0: a free one; :attr:`url` says which).
        host: Loopback address to listen on.
        video: Record the robot to this MP4/GIF until close.
        kb_dir: Knowledge base whose gesture recordings are the ``narrob/NAME`` animations.
        log: Receives one line per thing a watcher should see (speech, skipped animations).
    """

    def __init__(self, port: int = 9559, *, host: str = "127.0.0.1", video: str | Path | None = None,
                 kb_dir: str | Path | None = None, log: Callable[[str], None] | None = None,
                 animations: Callable[[str], Animation | None] | None = None):
        try:
            import qi
        except ImportError:
            from narrob_agent.robot.naoqi import QI_MISSING

            raise NarrobError(QI_MISSING) from None
        from narrob_agent.naoqi.services import make_services
        from narrob_agent.robot.sim import SimPepper

        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise NarrobError(f"port {port!r} must be 0 to 65535")
        _loopback(host)
        self.log = log or (lambda line: None)
        extra = animations or kb_animations(kb_dir)

        def find(name: str) -> Animation | None:
            return BUILTIN_ANIMATIONS.get(name) or extra(name)

        self.world = SimWorld(SimPepper(), video=None if video is None else str(video), log=self.log)
        self.services = make_services(self.world, find, self.log)
        qi.logging.setLevel(qi.logging.ERROR)  # libqi's registration chatter is not for users
        self.session = qi.Session()
        try:
            self.session.listenStandalone(f"tcp://{host}:{port}")
        except RuntimeError as exc:
            self.world.close()
            raise NarrobError(f"cannot listen on tcp://{host}:{port} ({exc})") from None
        for name, obj in self.services.items():
            self.session.registerService(name, obj)
        endpoints = [e for e in self.session.endpoints() if urlparse(e).hostname == host] or self.session.endpoints()
        self.url = endpoints[0]

    def close(self) -> None:
        """Stop listening, then stop the simulation (and finish the video)."""
        try:
            self.session.close()
        finally:
            self.world.close()

    def __enter__(self) -> SimServer:  # noqa: PYI034
        return self

    def __exit__(self, *exc) -> None:
        self.close()
