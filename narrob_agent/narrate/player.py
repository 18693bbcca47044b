"""Plays a story's timeline on a robot: the body language of a speaker under everything, each
gesture's recording at its cue (time-scaled as the sequencer fitted it, blended into from the
pose before), the mood on the eyes, ears, shoulders and head.

:meth:`Performance.frame` is the one place that computes a frame's joint targets from the
story time, so whatever drives the clock (the storyteller in real time, a video as fast as
possible, a jump back one sentence) moves the robot the same way. Its layers, bottom up:
the rest pose; the mood's head pitch (:class:`~narrob_agent.narrate.expression.Face`);
the body language (:mod:`narrob_agent.narrate.body`: breathing, sway, leaning in, beats,
nods, gaze, a gesture's posture); the gesture, which takes the arms and most of the head.
The result is clamped to the joint limits and moves each joint by at most 90 % of its
velocity limit per second of the robot's own time (the story clock may run slower or faster
than the robot's when it follows a live voice), and by no more than the robot's own speed cap
allows (a NAOqi robot's ``max_speed``), so every command is in range and one the robot can
follow, whatever the layers add up to. A gesture's recording moves the joints it carries
(arms and head, and the hip and knee where it has them: the bow); the legs' part is added to
the breathing and sway. :func:`perform` runs a whole timeline frame by frame.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.body import BodyConfig, BodyPlan, blink
from narrob_agent.narrate.expression import Face, express
from narrob_agent.narrate.sequencer import ExpressionCue, GestureCue, Timeline
from narrob_agent.robot.joints import GROUPS, JOINT_NAMES, LOWER, MAX_SPEED, REST_POSE, UPPER

_LEGS = [JOINT_NAMES.index(n) for n in GROUPS["Legs"]]

_ARMS = GROUPS["LeftArm"] + GROUPS["RightArm"]
_REST = np.array([REST_POSE[n] for n in JOINT_NAMES])
#: Time after the last cue for the arms to come back to rest.
SETTLE_S = 0.6
#: A gesture blends in from the pose before it over this time (and out into what follows).
BLEND_S = 0.3
#: The share of each joint's velocity limit one frame's change may use.
SPEED_SHARE = 0.9
#: The head's share of a gesture that the body language keeps (gaze and nods go on, smaller).
_HEAD = [JOINT_NAMES.index(n) for n in GROUPS["Head"]]


def _pose_at(times: np.ndarray, angles: np.ndarray, t: float) -> np.ndarray:
    """The recording's angles at ``t`` seconds from its start, linearly interpolated."""
    if t <= times[0]:
        return angles[0]
    if t >= times[-1]:
        return angles[-1]
    k = int(np.searchsorted(times, t, side="right"))
    w = (t - times[k - 1]) / (times[k] - times[k - 1])
    return angles[k - 1] * (1.0 - w) + angles[k] * w


def _ease(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


def speed_share(robot) -> float:
    """The share of each joint's velocity limit a frame may use on ``robot``: 90 %, or less
    where the robot caps its motion (``max_speed``, a fraction of the top speeds), so the
    robot reaches every command within its frame instead of lagging behind it."""
    cap = getattr(robot, "max_speed", None)
    if isinstance(cap, (int, float)) and not isinstance(cap, bool) and math.isfinite(cap) and 0.0 < cap < 1.0:
        return min(SPEED_SHARE, 0.95 * float(cap))
    return SPEED_SHARE


def frame_count(timeline: Timeline, fps: float) -> int:
    """How many frames of 1/``fps`` s a whole timeline takes, the settling included."""
    return math.ceil((timeline.duration_s + SETTLE_S) * fps)


class Performance:
    """A timeline ready to play: its gestures' recordings loaded, its moods in order, its
    body language planned.

    ``recordings`` maps gesture names to their Recording; a cued gesture without one fails
    here, before the robot moves. ``body`` tunes the body language (None: the defaults;
    ``BodyConfig(breath=0, sway=0, ...)`` turns parts off).
    """

    def __init__(self, timeline: Timeline, recordings: Mapping[str, object], body: BodyConfig | None = None):
        self.timeline = timeline
        self.gestures: list[tuple[GestureCue, np.ndarray, np.ndarray]] = []
        #: Per gesture: the JOINT_NAMES columns its recording carries.
        self._columns: dict[int, np.ndarray] = {}
        self._legs: dict[int, list[tuple[int, int]]] = {}  # (JOINT_NAMES column, recording column)
        for cue in timeline.of(GestureCue):
            rec = recordings.get(cue.gesture)
            if rec is None:
                raise NarrobError(f"no recording for gesture {cue.gesture} (sentence {cue.sentence})")
            joints = tuple(getattr(rec, "joints", ())) or _record_joints()
            angles = rec.joint_angles() if hasattr(rec, "joint_angles") else rec.angles()  # type: ignore[attr-defined]
            columns = np.array([JOINT_NAMES.index(n) for n in joints])
            self._columns[len(self.gestures)] = columns
            self._legs[len(self.gestures)] = [(j, int(np.flatnonzero(columns == j)[0])) for j in _LEGS if j in columns]
            self.gestures.append((cue, rec.times_s, angles))  # type: ignore[attr-defined]
        self._gesture_starts = [g[0].start_s for g in self.gestures]
        self.expressions: list[ExpressionCue] = list(timeline.of(ExpressionCue))
        self._expression_starts = [c.start_s for c in self.expressions]
        self.body = BodyPlan(timeline, body)
        self.face = Face()
        self._last: np.ndarray | None = None
        self._last_t: float | None = None

    def begin(self, robot) -> None:
        """Before the first frame (and after a jump): neutral face, start from where the robot is."""
        express(robot, "neutral", 0.0)
        self.face.reset()
        try:
            now = robot.targets()
            self._last = np.array([now.get(n, REST_POSE[n]) for n in JOINT_NAMES], dtype=float)
        except (AttributeError, TypeError, NarrobError):
            self._last = None  # a robot that cannot say: the first frame starts from it unchecked
        self._last_t = None

    def expression_at(self, t: float) -> ExpressionCue | None:
        k = bisect.bisect_right(self._expression_starts, t) - 1
        return self.expressions[k] if k >= 0 else None

    def gesture_at(self, t: float) -> tuple[GestureCue, np.ndarray, np.ndarray] | None:
        """The gesture being performed at ``t`` (the latest started, when one runs into the next)."""
        k = self._gesture_index(t)
        return self.gestures[k] if k is not None else None

    def _gesture_index(self, t: float) -> int | None:
        k = bisect.bisect_right(self._gesture_starts, t) - 1
        while k >= 0:
            g = self.gestures[k]
            if g[0].start_s <= t < g[0].start_s + g[0].duration_s:
                return k
            if g[0].start_s + 5.0 < t:
                break
            k -= 1
        return None

    def targets(self, t: float) -> tuple[np.ndarray, str, float]:
        """The layered pose at story time ``t`` before limits: (angles in JOINT_NAMES order,
        the mood shown, its weight)."""
        cue = self.expression_at(t)
        emotion, weight = (cue.emotion, cue.weight) if cue is not None else ("neutral", 0.0)
        pose = _REST.copy()
        pose[_HEAD[1]] = self.face.head_pitch  # the mood holds the head (level when neutral)
        index = self._gesture_index(t)
        active = self.gestures[index] if index is not None else None
        presence = 0.0
        if active is not None:
            gesture, times, angles = active
            local = t - gesture.start_s
            # In and out of a gesture smoothly: blend from the pose before over BLEND_S, and
            # back towards the body's pose over the last BLEND_S of a cut or finished gesture.
            presence = _ease(local / BLEND_S) * _ease((gesture.duration_s - local) / BLEND_S)
        offsets = self.body.offsets(t, presence)
        pose += offsets
        if active is not None:
            gesture, times, angles = active
            local = t - gesture.start_s
            shown = _pose_at(times, angles, local * gesture.speed)
            columns = self._columns[index]  # type: ignore[index]
            g = pose.copy()
            g[columns] = shown
            # The legs keep breathing and swaying under a gesture that bends them: its part
            # is how far it moves them from rest.
            for j, c in self._legs[index]:  # type: ignore[index]
                g[j] = pose[j] + shown[c] - _REST[j]
            # The gesture owns its joints; the head keeps a little of the body's gaze and nods.
            g[_HEAD] += 0.35 * offsets[_HEAD]
            g[_HEAD[1]] += self.face.head_pitch * 0.3
            pose = pose + (g - pose) * presence
        return pose, emotion, weight

    def frame(self, robot, t: float, elapsed_s: float | None = None) -> None:
        """Aim the robot for story time ``t``: every layer, within the joints' limits and speeds.

        ``elapsed_s`` is the robot's time since the previous frame (by default the story
        time's: the two are one clock unless the story runs slower or faster than the robot)."""
        cue = self.expression_at(t)
        emotion, weight = (cue.emotion, cue.weight) if cue is not None else ("neutral", 0.0)
        self.face.update(robot, emotion, weight, t, speaking=self.body.speaking(t), blink=blink(t))
        pose, _emotion, _weight = self.targets(t)
        pose = np.clip(pose, LOWER, UPPER)
        if self._last is not None and self._last_t is not None:
            dt = (t - self._last_t) if elapsed_s is None else elapsed_s
            if dt > 0:
                step = MAX_SPEED * speed_share(robot) * dt
                pose = self._last + np.clip(pose - self._last, -step, step)
            else:
                pose = self._last  # the same instant again (a paused clock): hold
        self._last, self._last_t = pose, t
        robot.set_targets(JOINT_NAMES, pose.tolist())


def _record_joints() -> tuple[str, ...]:
    from narrob_agent.gestures.records import RECORD_JOINTS

    return RECORD_JOINTS


def rest(robot) -> None:
    """Aim every joint the player moves at its rest pose, eyes neutral (a stop)."""
    express(robot, "neutral", 0.0)
    names = list(_ARMS) + list(GROUPS["Head"]) + list(GROUPS["Legs"])
    robot.set_targets(names, [REST_POSE[n] for n in names])


def perform(timeline: Timeline, robot, recordings: Mapping[str, object], fps: float = 30.0,
            on_frame: Callable[[float], None] | None = None, realtime: bool = False,
            body: BodyConfig | None = None) -> int:
    """Run ``timeline`` on ``robot``; ``recordings`` maps gesture names to their Recording.

    After each step of 1/``fps`` s of robot time ``on_frame(t)`` is called (render there).
    Returns the number of frames stepped.
    """
    if not 1 <= fps <= 240:
        raise NarrobError(f"fps must be 1 to 240; got {fps}")
    performance = Performance(timeline, recordings, body)
    performance.begin(robot)
    frames = frame_count(timeline, fps)
    for k in range(frames):
        t = k / fps
        performance.frame(robot, t)
        robot.step(1.0 / fps, realtime=realtime)
        if on_frame is not None:
            on_frame(t)
    return frames
