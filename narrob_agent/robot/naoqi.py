"""A robot behind NAOqi (a lab's Pepper, or ``narrob naoqi-sim``): the Robot interface over libqi.

:class:`NaoqiRobot` connects with ``qi.Session().connect("tcp://HOST:PORT")`` and drives
ALMotion (``setAngles`` for joint targets, ``getAngles`` with sensors, ``moveToward`` for the
base, ``wakeUp``/``rest``), ALLeds (``fadeRGB`` by group), ALTextToSpeech and ALAnimatedSpeech
(:meth:`NaoqiRobot.say`, :class:`NaoqiVoice`), ALRobotPosture, ALAutonomousLife and
ALBasicAwareness.

Safety, because a real robot is in the room:

- nothing moves on connect: no ``wakeUp``, no posture, no motion until the first motion
  command of the user's own command (``narrob mimic`` ...); only then are ALBasicAwareness
  and the autonomous abilities that move the body (BackgroundMovement, ListeningMovement,
  SpeakingMovement) switched off, and the robot woken up if it rests; they are restored on
  :meth:`close` (the Autonomous Life state itself is left alone: disabling it makes Pepper
  go to rest);
- targets are clamped to Pepper's joint limits, a NaN is refused before anything is sent,
  and every motion goes at most at ``max_speed`` of the joints' and base's top speeds
  (0.2 unless raised, at most 1.0);
- every call has a time limit; a lost connection (or a robot that stops answering) makes the
  next call raise :class:`ConnectionLost`, one line, and nothing more is sent;
- :meth:`rest` (ALMotion.rest) is what the stop key and Ctrl-C call.

The robot cannot be rendered from here (``render`` says so): ``narrob naoqi-sim --video``
records the simulated one.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from urllib.parse import urlparse

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.robot.base import check_rgb, Robot
from narrob_agent.robot.joints import JOINT_NAMES, clamp, resolve

__all__ = [
    "DEFAULT_MAX_SPEED",
    "LED_GROUPS",
    "QI_MISSING",
    "ConnectionLost",
    "NaoqiRobot",
    "NaoqiVoice",
    "import_qi",
    "parse_url",
]

QI_MISSING = ("the NAOqi backend needs libqi's Python binding: pip install 'narrob-agent[naoqi]' "
              "(or pip install qi; wheels for CPython 3.11)")
#: The default cap on motion speed, a fraction of each joint's (and the base's) top speed.
DEFAULT_MAX_SPEED = 0.2
#: Our LED groups -> Pepper's ALLeds group names.
LED_GROUPS = {"eyes": "FaceLeds", "ears": "EarLeds", "shoulders": "ChestLeds"}
#: Pepper's top base speeds (ALMotion's MaxVelXY and MaxVelTheta): moveToward's 1.0.
BASE_TOP = (0.35, 0.35, 1.0)
#: A call that does not answer within this long means the robot is gone.
CALL_TIMEOUT_S = 5.0
#: Abilities of ALAutonomousLife that move the body by themselves (NAOqi 2.5+).
_MOVING_ABILITIES = ("BackgroundMovement", "ListeningMovement", "SpeakingMovement")
_REALTIME_MAX_LAG = 0.1
_WPM_AT_100 = 150.0  # words per minute at ALTextToSpeech's rate 100 %


class ConnectionLost(NarrobError):
    """The connection to the robot went away (or it stopped answering)."""


def import_qi():
    """The ``qi`` module, or a one-line NarrobError saying how to install it."""
    try:
        import qi
    except ImportError:
        raise NarrobError(QI_MISSING) from None
    return qi


def parse_url(url: str) -> str:
    """``tcp://HOST:PORT`` checked (``HOST`` alone gets NAOqi's port 9559)."""
    text = url.strip()
    if "://" not in text:
        text = "tcp://" + text
    parts = urlparse(text)
    try:
        port = parts.port
    except ValueError:
        port = -1
    if parts.scheme not in ("tcp", "tcps") or not parts.hostname or port == -1 or parts.path not in ("", "/"):
        raise NarrobError(f"robot URL {url!r}: expected tcp://HOST:PORT, for example tcp://192.168.1.10:9559")
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"{parts.scheme}://{host}:{port or 9559}"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    for prefix in ("RuntimeError: ", "NarrobError: "):
        text = text.removeprefix(prefix)
    return text.splitlines()[0] if text else type(exc).__name__




class NaoqiRobot(Robot):
    """A Pepper behind NAOqi at ``url`` (``tcp://HOST:PORT``).

    Args:
        url: Where NAOqi listens (a robot: port 9559; ``narrob naoqi-sim`` prints its URL).
        max_speed: Fraction of the top speeds every motion is capped at (default 0.2, at most 1).
        timeout_s: Time limit of the connection and of each call.
        quiet_autonomy: Switch ALBasicAwareness and the moving autonomous abilities off at the
            first motion and restore them on close (the paper turned the idle motions off).

    Example:
        >>> with NaoqiRobot("tcp://127.0.0.1:9559") as robot:   # doctest: +SKIP
        ...     robot.set_targets("Head", [0.3, 0.0])
        ...     robot.step(1.0)
    """

    def __init__(self, url: str, *, max_speed: float = DEFAULT_MAX_SPEED, timeout_s: float = CALL_TIMEOUT_S,
                 quiet_autonomy: bool = True):
        qi = import_qi()
        if not (isinstance(max_speed, (int, float)) and math.isfinite(max_speed) and 0.0 < max_speed <= 1.0):
            raise NarrobError(f"max speed {max_speed!r} must be a fraction of the top speed in (0, 1]")
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise NarrobError(f"timeout {timeout_s!r} must be positive seconds")
        qi.logging.setLevel(qi.logging.ERROR)  # libqi's own chatter would interleave our output
        self.url = parse_url(url)
        self.max_speed = float(max_speed)
        self.timeout_s = float(timeout_s)
        self.quiet_autonomy = quiet_autonomy
        self._lost: str | None = None
        self._closed = False
        self._lock = threading.Lock()
        self._session = qi.Session()
        future = self._session.connect(self.url, _async=True)
        try:
            if future.wait(int(self.timeout_s * 1000)) != qi.FutureState.FinishedWithValue:
                reason = future.error() if future.isFinished() else f"no answer in {self.timeout_s:g} s"
                future.cancel()
                raise NarrobError(f"cannot reach the robot at {self.url} ({_first_line(RuntimeError(reason))}); "
                                  f"check it is on and the address (narrob doctor --robot {self.url})")
        except RuntimeError as exc:
            raise NarrobError(f"cannot reach the robot at {self.url} ({_first_line(exc)})") from None
        self._session.disconnected.connect(self._on_disconnected)
        self._services: dict[str, object | None] = {}
        for name in ("ALMotion", "ALLeds", "ALTextToSpeech", "ALAnimatedSpeech", "ALRobotPosture",
                     "ALAutonomousLife", "ALBasicAwareness", "ALMemory"):
            try:
                self._services[name] = self._session.service(name)
            except RuntimeError:
                self._services[name] = None
        if self._services["ALMotion"] is None:
            self._session.close()
            raise NarrobError(f"{self.url} answers but has no ALMotion: not a NAOqi robot")
        self._clock = 0.0  # robot time: what step() has let pass
        self._anchor: tuple[float, float] | None = None
        self._prepared = False
        self._saved: dict[str, object] = {}
        self._base_moved = False

    # -- calls ------------------------------------------------------------------------------

    def _on_disconnected(self, reason) -> None:
        if self._lost is None and not self._closed:
            self._lost = str(reason) or "disconnected"

    def _lost_error(self) -> ConnectionLost:
        return ConnectionLost(f"lost the connection to the robot at {self.url} ({self._lost}); "
                              "nothing more is sent, the robot holds its last command")

    def has(self, service: str) -> bool:
        """Whether the robot offers NAOqi module ``service``."""
        return self._services.get(service) is not None

    def call(self, service: str, method: str, *args, timeout_s: float | None = None):
        """``service.method(*args)`` on the robot within ``timeout_s`` (default: the robot's).

        ``timeout_s=0`` waits as long as the call runs (a long ``say``), still noticing a lost
        connection at once. Errors are one-line NarrobErrors.
        """
        if self._lost is not None:
            raise self._lost_error()
        if self._closed:
            raise NarrobError(f"the connection to {self.url} is closed")
        proxy = self._services.get(service)
        if proxy is None:
            raise NarrobError(f"the robot at {self.url} has no {service}")
        qi = import_qi()
        try:
            future = getattr(proxy, method)(*args, _async=True)
        except AttributeError:
            raise NarrobError(f"{service} at {self.url} has no method {method}") from None
        except RuntimeError as exc:
            if self._lost is not None:
                raise self._lost_error() from None
            raise NarrobError(f"{service}.{method}: {_first_line(exc)}") from None
        limit = self.timeout_s if timeout_s is None else timeout_s
        deadline = None if limit == 0 else time.monotonic() + limit
        while future.wait(100) == qi.FutureState.Running:
            if self._lost is not None:
                future.cancel()
                raise self._lost_error()
            if deadline is not None and time.monotonic() > deadline:
                future.cancel()
                self._lost = f"{service}.{method} did not answer in {limit:g} s"
                raise self._lost_error()
        if future.isCanceled():
            raise NarrobError(f"{service}.{method} was cancelled")
        if future.hasError(0):
            if self._lost is not None:
                raise self._lost_error()
            raise NarrobError(f"{service}.{method}: {_first_line(RuntimeError(future.error()))}")
        return future.value()

    # -- safety: the first motion, autonomy restored ----------------------------------------

    def prepare(self) -> None:
        """Before the first motion: autonomy that moves the body off (saved), the robot awake."""
        with self._lock:
            if self._prepared:
                return
            self._prepared = True
            if self.quiet_autonomy:
                if self.has("ALBasicAwareness"):
                    try:
                        self._saved["BasicAwareness"] = bool(self.call("ALBasicAwareness", "isEnabled"))
                        self.call("ALBasicAwareness", "setEnabled", False)
                    except ConnectionLost:
                        raise
                    except NarrobError:  # NAOqi before 2.5: start/stopAwareness
                        self._saved["BasicAwareness"] = bool(self.call("ALBasicAwareness", "isAwarenessRunning"))
                        self.call("ALBasicAwareness", "stopAwareness")
                if self.has("ALAutonomousLife"):
                    for ability in _MOVING_ABILITIES:
                        try:
                            self._saved[ability] = bool(self.call("ALAutonomousLife", "getAutonomousAbilityEnabled",
                                                                  ability))
                            self.call("ALAutonomousLife", "setAutonomousAbilityEnabled", ability, False)
                        except ConnectionLost:
                            raise
                        except NarrobError:  # an older NAOqi without that ability
                            continue
            if not self.call("ALMotion", "robotIsWakeUp"):
                self.call("ALMotion", "wakeUp", timeout_s=60.0)

    def _restore(self) -> None:
        saved, self._saved = self._saved, {}
        for key, value in saved.items():
            if key == "BasicAwareness":
                try:
                    self.call("ALBasicAwareness", "setEnabled", value)
                except ConnectionLost:
                    raise
                except NarrobError:
                    self.call("ALBasicAwareness", "startAwareness" if value else "stopAwareness")
            else:
                self.call("ALAutonomousLife", "setAutonomousAbilityEnabled", key, value)

    # -- the Robot interface ----------------------------------------------------------------

    @property
    def joint_names(self) -> tuple[str, ...]:
        return JOINT_NAMES

    def set_targets(self, names: str | Sequence[str], angles: Sequence[float] | float) -> None:
        joints = resolve(names if isinstance(names, str) else tuple(names))
        if isinstance(angles, (int, float, np.floating, np.integer)):
            angles = [angles]
        values = list(angles)
        if len(values) != len(joints):
            raise NarrobError(f"set_targets({names!r}): {len(values)} angles for {len(joints)} joints "
                              f"{', '.join(joints)}")
        clamped = [clamp(name, float(angle)) for name, angle in zip(joints, values)]  # raises before sending
        self.prepare()
        self.call("ALMotion", "setAngles", list(joints), clamped, self.max_speed)

    def angles(self, names: str | Sequence[str] | None = None) -> dict[str, float]:
        joints = JOINT_NAMES if names is None else resolve(names if isinstance(names, str) else tuple(names))
        values = self.call("ALMotion", "getAngles", list(joints), True)
        return {n: float(v) for n, v in zip(joints, values)}

    def step(self, seconds: float, realtime: bool = False) -> None:
        """Let ``seconds`` pass: a real robot moves in real time whatever ``realtime`` says."""
        del realtime
        if not (math.isfinite(seconds) and seconds >= 0):
            raise NarrobError(f"step: {seconds!r} is not a duration in seconds")
        now = time.monotonic()
        if self._anchor is None or (now - self._anchor[0]) - (self.time - self._anchor[1]) > _REALTIME_MAX_LAG:
            self._anchor = (now, self.time)
        self._clock += seconds
        wake = self._anchor[0] + (self._clock - self._anchor[1])
        while True:
            if self._lost is not None:
                raise self._lost_error()
            left = wake - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.05))

    @property
    def time(self) -> float:
        """Seconds of robot time: the time :meth:`step` has let pass (wall clock from connect, at least)."""
        return self._clock

    def set_led(self, group: str, rgb: Sequence[float]) -> None:
        name = LED_GROUPS.get(group)
        if name is None:
            raise NarrobError(f"unknown LED group {group!r}; known: {', '.join(LED_GROUPS)}")
        r, g, b = check_rgb(group, rgb)
        if self.has("ALLeds"):
            self.call("ALLeds", "fadeRGB", name, r, g, b, 0.0)

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        for label, value in (("vx", vx), ("vy", vy), ("wz", wz)):
            if not math.isfinite(value):
                raise NarrobError(f"set_base_velocity: {label}={value!r} is not a finite speed")
        cap = self.max_speed
        fx, fy, fw = (min(max(v / top, -cap), cap) for v, top in zip((vx, vy, wz), BASE_TOP))
        norm = math.hypot(fx, fy)
        if norm > cap:
            fx, fy = fx * cap / norm, fy * cap / norm
        if (fx, fy, fw) == (0.0, 0.0, 0.0) and not self._base_moved:
            return  # standing still already: not a motion, and no wake-up for it
        self.prepare()
        self._base_moved = True
        self.call("ALMotion", "moveToward", fx, fy, fw)

    def base_pose(self) -> tuple[float, float, float]:
        """Where the base is (ALMotion.getRobotPosition): x, y in metres, yaw in rad."""
        x, y, yaw = self.call("ALMotion", "getRobotPosition", True)
        return float(x), float(y), float(yaw)

    def render(self, width: int = 640, height: int = 480, camera: str | None = None) -> np.ndarray:
        raise NarrobError("a robot behind NAOqi is not rendered here; record the simulated one with "
                          "`narrob naoqi-sim --video FILE`")

    # -- speech, rest, stop -----------------------------------------------------------------

    def say(self, text: str, *, animated: bool = True, body_language: str = "disabled") -> None:
        """Speak ``text`` (NAOqi annotated text); returns when the robot has said it.

        ``animated`` uses ALAnimatedSpeech (its ``^start``/``^wait`` instructions move the body:
        the robot is prepared first) with ``body_language`` (disabled, random, contextual).
        """
        if animated and self.has("ALAnimatedSpeech"):
            if "^" in text or body_language != "disabled":
                self.prepare()
            self.call("ALAnimatedSpeech", "say", text, {"bodyLanguageMode": body_language}, timeout_s=0)
        else:
            self.call("ALTextToSpeech", "say", text, timeout_s=0)

    def stop_speech(self) -> None:
        if self.has("ALTextToSpeech") and self._lost is None:
            self.call("ALTextToSpeech", "stopAll")

    def voice(self) -> NaoqiVoice:
        """A storyteller voice speaking through this robot."""
        return NaoqiVoice(self)

    def rest(self) -> None:
        """Stop everything and put the robot to rest (ALMotion.rest): the stop key, Ctrl-C."""
        if self._lost is not None or self._closed:
            return
        self.stop_speech()
        self.call("ALMotion", "stopMove")
        self.call("ALMotion", "rest", timeout_s=60.0)
        self._base_moved = False

    def close(self) -> None:
        """Stop the base, restore the autonomy that was switched off, disconnect. No rest."""
        if self._closed:
            return
        try:
            if self._lost is None:
                if self._base_moved:
                    self.call("ALMotion", "moveToward", 0.0, 0.0, 0.0)
                self._restore()
        finally:
            self._closed = True
            self._session.close()


class NaoqiVoice:
    """The storyteller's voice on a NAOqi robot: ALAnimatedSpeech (body language off) or ALTextToSpeech.

    ``speak(text, rate_wpm, pitch)``: the rate becomes ``\\rspd=\\`` (150 words a minute is
    100 %), the pitch (the storyteller's espeak scale, 50 normal) ``\\vct=\\`` (100 %
    normal, 50-200); story text cannot inject tags or
    instructions (``\\`` and ``^`` are dropped). Returns when the robot has said it or
    :meth:`stop` cut it. :meth:`measure` times a story's utterances as NAOqi's voice says them
    (150 words a minute at 100 %, pauses at commas and sentence ends), so the storyteller fits
    the gestures to that voice; where a robot's voice runs faster or slower, the storyteller's
    clock follows the voice as it speaks.
    """

    def __init__(self, robot: NaoqiRobot, animated: bool = True):
        self.robot = robot
        self.animated = animated

    @property
    def available(self) -> bool:
        return self.robot.has("ALTextToSpeech") or self.robot.has("ALAnimatedSpeech")

    @staticmethod
    def _rate(rate_wpm: float) -> int:
        return round(min(max(100.0 * float(rate_wpm) / _WPM_AT_100, 50.0), 400.0))

    @staticmethod
    def _clean(text: str) -> str:
        return " ".join(text.replace("\\", " ").replace("^", " ").split())

    def measure(self, cues: Sequence, words_per_minute: float = _WPM_AT_100) -> list[float]:
        """Seconds each speech cue (``text``, ``rate`` percent) takes NAOqi's voice to say."""
        from narrob_agent.naoqi.speech import speech_seconds

        return [speech_seconds(self._clean(c.text).split(), self._rate(words_per_minute * c.rate / 100.0))
                for c in cues]

    def speak(self, text: str, rate_wpm: float = _WPM_AT_100, pitch: float = 50.0) -> None:
        rate = self._rate(rate_wpm)
        vct = round(min(max(2.0 * float(pitch), 50.0), 200.0))
        clean = self._clean(text)
        if clean:
            self.robot.say(f"\\rspd={rate}\\ \\vct={vct}\\ {clean}", animated=self.animated)

    def stop(self) -> None:
        self.robot.stop_speech()
