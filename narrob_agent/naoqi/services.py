"""NAOqi's modules over the simulated Pepper, as objects libqi publishes (``registerService``).

Method names, arguments and units follow the NAOqi 2.x documentation: radians, seconds,
fractions of the maximum speed; ``setAngles``, ``changeAngles``, ``moveToward``, ``move``,
``setStiffnesses`` return at once, ``angleInterpolation*``, ``wakeUp``, ``rest``, ``moveTo``,
``goToPosture``, ``say`` and ``fadeRGB`` return when done (``say`` when the speech would end).
A client that wants a blocking call not to block uses libqi's ``_async=True``.

Every public method of these classes is a NAOqi method (libqi binds all of them), so the
state lives in :class:`~narrob_agent.naoqi.world.SimWorld` and in :class:`SpeechEngine`.
Errors (an unknown joint, a NaN angle) reach the client as exceptions with the reason.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import qi

from narrob_agent.naoqi.speech import (
    Instruction,
    Speech,
    Tag,
    VoiceState,
    Word,
    parse_animated,
    parse_tts,
    speech_seconds,
)
from narrob_agent.naoqi.world import (
    BASE_MAX,
    CHAINS,
    LED_GROUPS,
    POSTURES,
    Animation,
    SimWorld,
    resolve_names,
)
from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES, VELOCITY_LIMITS

__all__ = ["SpeechEngine", "make_services"]

_ABILITIES = ("AutonomousBlinking", "BackgroundMovement", "BasicAwareness", "ListeningMovement",
              "SpeakingMovement")
_LIFE_STATES = ("solitary", "interactive", "disabled", "safeguard")
_BODY_MODES = ("disabled", "random", "contextual")


def _rgb_of(value: int) -> tuple[float, float, float]:
    value = int(value)
    return ((value >> 16) & 0xFF) / 255.0, ((value >> 8) & 0xFF) / 255.0, (value & 0xFF) / 255.0


class _Subscriber:
    """What ALMemory.subscriber returns: an object with a ``signal``."""

    def __init__(self) -> None:
        self.signal = qi.Signal("(m)")


@qi.multiThreaded()
class ALMemory:
    def __init__(self) -> None:
        self.__lock = threading.Lock()
        self.__data: dict[str, object] = {}
        self.__subs: dict[str, list[_Subscriber]] = {}

    def insertData(self, key, value):
        with self.__lock:
            self.__data[str(key)] = value

    def getData(self, key):
        with self.__lock:
            if key not in self.__data:
                raise RuntimeError(f"ALMemory::getData: no data for key {key!r}")
            return self.__data[key]

    def getDataList(self, filter_):
        with self.__lock:
            return sorted(k for k in self.__data if str(filter_) in k)

    def getEventList(self):
        with self.__lock:
            return sorted(self.__subs)

    def declareEvent(self, name):
        with self.__lock:
            self.__subs.setdefault(str(name), [])

    def removeData(self, key):
        with self.__lock:
            self.__data.pop(key, None)

    def subscriber(self, key):
        sub = _Subscriber()
        with self.__lock:
            self.__subs.setdefault(str(key), []).append(sub)
        return sub

    def raiseEvent(self, key, value):
        with self.__lock:
            self.__data[str(key)] = value
            subs = list(self.__subs.get(str(key), ()))
        for sub in subs:
            sub.signal(value)


@qi.multiThreaded()
class ALMotion:
    def __init__(self, world: SimWorld, memory: ALMemory) -> None:
        self.__w = world
        self.__mem = memory

    # joints
    def setAngles(self, names, angles, fractionMaxSpeed):
        self.__w.set_angles(names, angles, fractionMaxSpeed)

    def changeAngles(self, names, changes, fractionMaxSpeed):
        self.__w.set_angles(names, changes, fractionMaxSpeed, relative=True, call="changeAngles")

    def angleInterpolation(self, names, angleLists, timeLists, isAbsolute):
        task, end = self.__w.interpolate(names, angleLists, timeLists, bool(isAbsolute))
        self.__w.wait_until(lambda: not self.__w.task_running(task), end - self.__w.robot.time + 10.0)

    def angleInterpolationWithSpeed(self, names, targetAngles, maxSpeedFraction):
        w = self.__w
        task = w.set_angles(names, targetAngles, maxSpeedFraction, call="angleInterpolationWithSpeed")
        w.wait_until(lambda: not w.task_running(task), 60.0)

    def angleInterpolationBezier(self, jointNames, times, controlPoints):
        # Bezier control points are read as keys [angle, ...] (their handles are ignored).
        angles = [[p[0] if isinstance(p, (list, tuple)) else p for p in keys] for keys in controlPoints]
        task, end = self.__w.interpolate(jointNames, angles, times, True, "angleInterpolationBezier")
        self.__w.wait_until(lambda: not self.__w.task_running(task), end - self.__w.robot.time + 10.0)

    def getAngles(self, names, useSensors):
        return self.__w.angles(names, bool(useSensors))

    def getJointNames(self, name):
        return list(resolve_names(name))

    def getBodyNames(self, name):
        return list(resolve_names(name))

    def getLimits(self, name):
        return [[JOINT_LIMITS[n][0], JOINT_LIMITS[n][1], VELOCITY_LIMITS[n], 0.0] for n in resolve_names(name)]

    def getSummary(self):
        w = self.__w
        angles = w.angles("Body", True)
        stiff = w.stiffness("Body")
        rows = [f"{n:<16}{s:>6.2f}{a:>9.3f}" for n, s, a in zip(JOINT_NAMES, stiff, angles)]
        return "Joint           Stiff   Sensor\n" + "\n".join(rows)

    # stiffness
    def setStiffnesses(self, names, stiffnesses):
        self.__w.set_stiffness(names, stiffnesses)

    def getStiffnesses(self, names):
        return self.__w.stiffness(names)

    def stiffnessInterpolation(self, names, stiffnessLists, timeLists):
        # The stiffness goes to its last value after the last time.
        values = stiffnessLists[-1] if isinstance(stiffnessLists, (list, tuple)) and stiffnessLists and \
            not isinstance(stiffnessLists[0], (list, tuple)) and isinstance(names, str) else stiffnessLists
        times = timeLists if isinstance(timeLists, (list, tuple)) else [timeLists]
        flat = [t for ts in times for t in (ts if isinstance(ts, (list, tuple)) else [ts])]
        time.sleep(min(max(flat, default=0.0), 10.0))
        if isinstance(values, (list, tuple)) and values and isinstance(values[0], (list, tuple)):
            values = [v[-1] for v in values]
        self.__w.set_stiffness(names, values, "stiffnessInterpolation")

    def wakeUp(self):
        w = self.__w
        w.set_stiffness("Body", 1.0, "wakeUp")
        w.go_to(POSTURES["StandInit"], 0.3, "wakeUp")
        self.__mem.raiseEvent("robotIsWakeUp", True)

    def rest(self):
        w = self.__w
        w.kill()
        if w.awake:
            w.go_to(POSTURES["Crouch"], 0.3, "rest")
        w.set_stiffness("Body", 0.0, "rest")
        self.__mem.raiseEvent("robotIsWakeUp", False)

    def robotIsWakeUp(self):
        return self.__w.awake

    # locomotion
    def move(self, x, y, theta):
        self.__w.set_base(x, y, theta, "move")

    def moveToward(self, x, y, theta):
        values = []
        for label, value in (("x", x), ("y", y), ("theta", theta)):
            v = float(value)
            if not -1.0 <= v <= 1.0:
                raise RuntimeError(f"ALMotion.moveToward: {label}={v:g} must be a fraction in [-1, 1]")
            values.append(v)
        self.__w.set_base(values[0] * BASE_MAX[0], values[1] * BASE_MAX[1], values[2] * BASE_MAX[2], "moveToward")

    def moveTo(self, x, y, theta):
        w = self.__w
        task = w.move_to(x, y, theta)
        w.wait_until(lambda: not w.moving_to(task), 60.0)
        w.stop_base()

    def stopMove(self):
        self.__w.stop_base()

    def moveIsActive(self):
        return any(v != 0.0 for v in self.__w.base_velocity)

    def getRobotPosition(self, useSensors):
        return list(self.__w.robot.base_pose())

    def getRobotVelocity(self):
        return list(self.__w.base_velocity)

    def killAll(self):
        self.__w.kill()

    def killMove(self):
        self.__w.stop_base()


@qi.multiThreaded()
class ALLeds:
    def __init__(self, world: SimWorld) -> None:
        self.__w = world

    def fadeRGB(self, *args):
        """fadeRGB(name, rgb, duration) or fadeRGB(name, red, green, blue, duration); blocks for duration."""
        if len(args) == 3:
            name, rgb, duration = args
            if isinstance(rgb, str):
                rgb = {"white": 0xFFFFFF, "red": 0xFF0000, "green": 0x00FF00, "blue": 0x0000FF,
                       "yellow": 0xFFFF00, "magenta": 0xFF00FF, "cyan": 0x00FFFF}.get(rgb.lower())
                if rgb is None:
                    raise RuntimeError(f"ALLeds.fadeRGB: unknown colour name {args[1]!r}")
            colour = _rgb_of(rgb)
        elif len(args) == 5:
            name, r, g, b, duration = args
            colour = (float(r), float(g), float(b))
        else:
            raise RuntimeError("ALLeds.fadeRGB takes (name, rgb, duration) or (name, red, green, blue, duration)")
        if not all(0.0 <= c <= 1.0 for c in colour):
            raise RuntimeError(f"ALLeds.fadeRGB: colour {colour} must be in [0, 1]")
        duration = max(0.0, min(float(duration), 30.0))
        time.sleep(duration)  # the simulation shows the final colour at the end of the fade
        self.__w.set_led(str(name), colour)

    def setIntensity(self, name, intensity):
        level = min(max(float(intensity), 0.0), 1.0)
        self.__w.set_led(str(name), (level, level, level))

    def on(self, name):
        self.__w.set_led(str(name), (1.0, 1.0, 1.0))

    def off(self, name):
        self.__w.set_led(str(name), (0.0, 0.0, 0.0))

    def reset(self, name):
        self.__w.set_led(str(name), (0.2, 0.45, 1.0))

    def listGroups(self):
        return [*LED_GROUPS, "AllLeds"]

    def getIntensity(self, name):
        """The red, green and blue intensities of a group (the simulation's colours are uniform)."""
        group = LED_GROUPS.get(str(name))
        if group is None:
            raise RuntimeError(f"unknown LED group {name!r}")
        return list(self.__w.leds[group])


class SpeechEngine:
    """Timed speech shared by ALTextToSpeech and ALAnimatedSpeech: one speaker at a time."""

    def __init__(self, memory: ALMemory, log: Callable[[str], None]) -> None:
        self.memory = memory
        self.log = log
        self.speaking = threading.Lock()
        self.stopped = threading.Event()
        self.language = "English"
        self.volume = 0.8
        self.default_rate = 100.0
        self.spoken: list[str] = []

    def speak(self, text: str, voice: VoiceState) -> bool:
        """Say ``text`` (ALTextToSpeech tags inside); returns False when stopped."""
        words: list[str] = []
        chunks: list[tuple[list[str], float, float]] = []  # (words, rate, pause after)
        for item in parse_tts(text):
            if isinstance(item, Word):
                words.append(item.text)
            elif isinstance(item, Tag):
                rate = voice.rate
                pause = voice.apply(item)
                if words or pause:
                    chunks.append((words, rate, pause))
                    words = []
        chunks.append((words, voice.rate, 0.0))
        spoken = " ".join(w for ws, _, _ in chunks for w in ws)
        if spoken:
            self.log(f"say: {spoken}")
            self.spoken.append(spoken)
            self.memory.raiseEvent("ALTextToSpeech/CurrentSentence", spoken)
        for chunk, rate, pause in chunks:
            for word in chunk:
                self.memory.raiseEvent("ALTextToSpeech/CurrentWord", word)
                if self.stopped.wait(speech_seconds([word], rate * self.default_rate / 100.0)):
                    return False
            if pause and self.stopped.wait(pause):
                return False
        return True


@qi.multiThreaded()
class ALTextToSpeech:
    def __init__(self, engine: SpeechEngine) -> None:
        self.__e = engine

    def say(self, *args):
        """say(text) or say(text, language); returns when the speech would end."""
        if len(args) not in (1, 2):
            raise RuntimeError("ALTextToSpeech.say takes (text) or (text, language)")
        e = self.__e
        with e.speaking:
            e.stopped.clear()
            e.memory.raiseEvent("ALTextToSpeech/TextStarted", True)
            try:
                e.speak(str(args[0]), VoiceState())
            finally:
                e.memory.raiseEvent("ALTextToSpeech/TextDone", True)

    def stopAll(self):
        self.__e.stopped.set()

    def setLanguage(self, language):
        if str(language) != "English":
            raise RuntimeError(f"ALTextToSpeech: language {language!r} is not installed (English only)")
        self.__e.language = str(language)

    def getLanguage(self):
        return self.__e.language

    def getAvailableLanguages(self):
        return ["English"]

    def getSupportedLanguages(self):
        return ["English"]

    def setVolume(self, volume):
        self.__e.volume = min(max(float(volume), 0.0), 1.0)

    def getVolume(self):
        return self.__e.volume

    def setParameter(self, name, value):
        if str(name) in ("speed", "defaultVoiceSpeed"):
            self.__e.default_rate = min(max(float(value), 50.0), 400.0)
        elif str(name) not in ("pitchShift", "doubleVoice", "doubleVoiceLevel", "doubleVoiceTimeShift"):
            raise RuntimeError(f"ALTextToSpeech.setParameter: unknown parameter {name!r}")

    def getParameter(self, name):
        if str(name) in ("speed", "defaultVoiceSpeed"):
            return self.__e.default_rate
        return 0.0

    def getAvailableVoices(self):
        return ["naoenu"]


@qi.multiThreaded()
class ALAnimatedSpeech:
    def __init__(self, world: SimWorld, engine: SpeechEngine,
                 animations: Callable[[str], Animation | None]) -> None:
        self.__w = world
        self.__e = engine
        self.__animations = animations
        self.__mode = "contextual"

    def say(self, *args):
        """say(text) or say(text, configuration); instructions ^start ^wait ^run ^stop ^mode."""
        if len(args) not in (1, 2):
            raise RuntimeError("ALAnimatedSpeech.say takes (text) or (text, configuration)")
        config = args[1] if len(args) == 2 else {}
        mode = self.__mode
        if isinstance(config, dict) and "bodyLanguageMode" in config:
            mode = str(config["bodyLanguageMode"])
            if mode not in _BODY_MODES:
                raise RuntimeError(f"ALAnimatedSpeech: bodyLanguageMode {mode!r} is not one of {_BODY_MODES}")
        e, w = self.__e, self.__w
        voice = VoiceState()
        running: dict[str, int] = {}
        with e.speaking:
            e.stopped.clear()
            e.memory.raiseEvent("ALTextToSpeech/TextStarted", True)
            try:
                for part in parse_animated(str(args[0])):
                    if e.stopped.is_set():
                        break
                    if isinstance(part, Speech):
                        e.speak(part.text, voice)
                        continue
                    assert isinstance(part, Instruction)
                    name, arg = part.name, part.argument
                    if name in ("start", "run"):
                        task = self.__start(arg)
                        if task is not None:
                            running[arg] = task
                    if name in ("wait", "run") and arg in running:
                        waited = running.pop(arg)
                        w.wait_until(lambda waited=waited: e.stopped.is_set() or not w.task_running(waited), 120.0)
                    elif name == "stop" and arg in running:
                        w.kill(running.pop(arg))
                    elif name == "mode":
                        mode = arg if arg in _BODY_MODES else mode
                    elif name not in ("start", "run", "wait", "stop", "mode"):
                        e.log(f"ALAnimatedSpeech: ^{name}(...) is not simulated; skipped")
                for task in running.values():  # animations not waited for are cut when the text ends
                    w.kill(task)
            finally:
                e.memory.raiseEvent("ALTextToSpeech/TextDone", True)
                e.memory.raiseEvent("ALAnimatedSpeech/EndOfAnimatedSpeech", True)
        del mode  # body language of its own is not simulated (contextual moves nothing here)

    @qi.nobind
    def __start(self, name: str) -> int | None:
        animation = self.__animations(name)
        if animation is None:
            self.__e.log(f"ALAnimatedSpeech: no animation {name!r}; skipped")
            return None
        task, _ = self.__w.play(animation, call=f"animation {name}")
        return task

    def setBodyLanguageMode(self, mode):
        self.__mode = _BODY_MODES[int(mode)]

    def setBodyLanguageModeFromStr(self, mode):
        if str(mode) not in _BODY_MODES:
            raise RuntimeError(f"ALAnimatedSpeech: body language mode {mode!r} is not one of {_BODY_MODES}")
        self.__mode = str(mode)

    def getBodyLanguageMode(self):
        return _BODY_MODES.index(self.__mode)

    def getBodyLanguageModeToStr(self):
        return self.__mode


@qi.multiThreaded()
class ALRobotPosture:
    def __init__(self, world: SimWorld) -> None:
        self.__w = world

    def goToPosture(self, postureName, maxSpeedFraction):
        pose = POSTURES.get(str(postureName))
        if pose is None:
            raise RuntimeError(f"ALRobotPosture: unknown posture {postureName!r}; known: {', '.join(POSTURES)}")
        fraction = float(maxSpeedFraction)
        if not 0.0 < fraction <= 1.0:
            raise RuntimeError(f"ALRobotPosture.goToPosture: maxSpeedFraction {fraction:g} must be in (0, 1]")
        self.__w.set_stiffness("Body", 1.0, "goToPosture")
        return self.__w.go_to(pose, fraction, "goToPosture")

    def applyPosture(self, postureName, maxSpeedFraction):
        return self.goToPosture(postureName, maxSpeedFraction)

    def getPosture(self):
        return self.__w.posture()

    def getPostureList(self):
        return list(POSTURES)

    def getPostureFamily(self):
        posture = self.__w.posture()
        return "Standing" if posture.startswith("Stand") else posture

    def stopMove(self):
        self.__w.kill()


@qi.multiThreaded()
class ALAutonomousLife:
    def __init__(self, world: SimWorld, memory: ALMemory) -> None:
        self.__w = world
        self.__mem = memory
        self.__state = "solitary"
        self.__abilities = {name: True for name in _ABILITIES}

    def getState(self):
        return self.__state

    def setState(self, state):
        if str(state) not in _LIFE_STATES:
            raise RuntimeError(f"ALAutonomousLife: unknown state {state!r}; states: {', '.join(_LIFE_STATES)}")
        self.__state = str(state)
        self.__mem.raiseEvent("AutonomousLife/State", self.__state)

    def getAutonomousAbilityEnabled(self, name):
        if str(name) not in self.__abilities:
            raise RuntimeError(f"ALAutonomousLife: unknown ability {name!r}")
        return self.__abilities[str(name)]

    def setAutonomousAbilityEnabled(self, name, enabled):
        names = _ABILITIES if str(name) == "All" else (str(name),)
        for n in names:
            if n not in self.__abilities:
                raise RuntimeError(f"ALAutonomousLife: unknown ability {name!r}; abilities: {', '.join(_ABILITIES)}")
            self.__abilities[n] = bool(enabled)

    def getAutonomousAbilitiesStatus(self):
        return [{"name": n, "enabled": v, "running": v} for n, v in self.__abilities.items()]


@qi.multiThreaded()
class ALBasicAwareness:
    def __init__(self) -> None:
        self.__enabled = True
        self.__engagement = "Unengaged"
        self.__tracking = "Head"

    def setEnabled(self, enabled):
        self.__enabled = bool(enabled)

    def isEnabled(self):
        return self.__enabled

    def isRunning(self):
        return self.__enabled

    def startAwareness(self):
        self.__enabled = True

    def stopAwareness(self):
        self.__enabled = False

    def isAwarenessRunning(self):
        return self.__enabled

    def pauseAwareness(self):
        self.__enabled = False

    def resumeAwareness(self):
        self.__enabled = True

    def setEngagementMode(self, mode):
        self.__engagement = str(mode)

    def getEngagementMode(self):
        return self.__engagement

    def setTrackingMode(self, mode):
        self.__tracking = str(mode)

    def getTrackingMode(self):
        return self.__tracking


@qi.multiThreaded()
class NarrobSim:
    """Not a NAOqi module: what the simulator can tell about itself (for tests and users)."""

    def __init__(self, world: SimWorld, engine: SpeechEngine, life: ALAutonomousLife,
                 awareness: ALBasicAwareness) -> None:
        self.__w = world
        self.__e = engine
        self.__life = life
        self.__aware = awareness

    def motionCalls(self):
        with self.__w.cond:
            return list(self.__w.motion_calls)

    def ledColor(self, group):
        return list(self.__w.leds[LED_GROUPS.get(str(group), str(group))])

    def spoken(self):
        return list(self.__e.spoken)

    def robotTime(self):
        return self.__w.robot.time

    def autonomy(self):
        return {"state": self.__life.getState(),
                "abilities": {a["name"]: a["enabled"] for a in self.__life.getAutonomousAbilitiesStatus()},
                "basicAwareness": self.__aware.isEnabled()}

    def chains(self):
        return {k: list(v) for k, v in CHAINS.items()}


def make_services(world: SimWorld, animations: Callable[[str], Animation | None],
                  log: Callable[[str], None]) -> dict[str, object]:
    """The service objects by NAOqi module name, sharing one world and one speech engine."""
    memory = ALMemory()
    engine = SpeechEngine(memory, log)
    life = ALAutonomousLife(world, memory)
    awareness = ALBasicAwareness()
    memory.insertData("robotIsWakeUp", world.awake)
    services: dict[str, object] = {
        "ALMemory": memory,
        "ALMotion": ALMotion(world, memory),
        "ALLeds": ALLeds(world),
        "ALTextToSpeech": ALTextToSpeech(engine),
        "ALAnimatedSpeech": ALAnimatedSpeech(world, engine, animations),
        "ALRobotPosture": ALRobotPosture(world),
        "ALAutonomousLife": life,
        "ALBasicAwareness": awareness,
    }
    services["NarrobSim"] = NarrobSim(world, engine, life, awareness)
    return services
