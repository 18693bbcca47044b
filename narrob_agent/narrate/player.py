"""Plays a story's timeline on a robot: moods on the eyes and head, each gesture's recording
at its cue, the arms back at rest between gestures; robot time advances frame by frame so a
caller can render each frame (a narration video) or pace it in real time."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.expression import express
from narrob_agent.narrate.sequencer import ExpressionCue, GestureCue, Timeline
from narrob_agent.robot.joints import GROUPS, REST_POSE

_ARMS = GROUPS["LeftArm"] + GROUPS["RightArm"]
#: Time after the last cue for the arms to come back to rest.
SETTLE_S = 0.6


def _pose_at(times: np.ndarray, angles: np.ndarray, t: float) -> np.ndarray:
    """The recording's angles at ``t`` seconds from its start, linearly interpolated."""
    if t <= times[0]:
        return angles[0]
    if t >= times[-1]:
        return angles[-1]
    k = int(np.searchsorted(times, t, side="right"))
    w = (t - times[k - 1]) / (times[k] - times[k - 1])
    return angles[k - 1] * (1.0 - w) + angles[k] * w


def perform(timeline: Timeline, robot, recordings: Mapping[str, object], fps: float = 30.0,
            on_frame: Callable[[float], None] | None = None, realtime: bool = False) -> int:
    """Run ``timeline`` on ``robot``; ``recordings`` maps gesture names to their Recording.

    After each step of 1/``fps`` s of robot time ``on_frame(t)`` is called (render there).
    Returns the number of frames stepped.
    """
    if not 1 <= fps <= 240:
        raise NarrobError(f"fps must be 1 to 240; got {fps}")
    from narrob_agent.gestures.records import RECORD_JOINTS

    gestures = []
    for cue in timeline.of(GestureCue):
        rec = recordings.get(cue.gesture)
        if rec is None:
            raise NarrobError(f"no recording for gesture {cue.gesture} (sentence {cue.sentence})")
        gestures.append((cue, rec.times_s, rec.angles()))
    expressions = list(timeline.of(ExpressionCue))
    rest_arms = [REST_POSE[n] for n in _ARMS]
    frames = math.ceil((timeline.duration_s + SETTLE_S) * fps)
    next_expression = 0
    head_pitch = express(robot, "neutral")
    in_gesture = False
    for k in range(frames):
        t = k / fps
        while next_expression < len(expressions) and expressions[next_expression].start_s <= t:
            head_pitch = express(robot, expressions[next_expression].emotion)
            next_expression += 1
        active = next((g for g in gestures if g[0].start_s <= t < g[0].start_s + g[0].duration_s), None)
        if active is not None:
            cue, times, angles = active
            robot.set_targets(RECORD_JOINTS, _pose_at(times, angles, t - cue.start_s).tolist())
            in_gesture = True
        elif in_gesture:
            # Between gestures: arms back to rest, head as the mood holds it.
            robot.set_targets(_ARMS, rest_arms)
            robot.set_targets(GROUPS["Head"], [0.0, head_pitch])
            in_gesture = False
        robot.step(1.0 / fps, realtime=realtime)
        if on_frame is not None:
            on_frame(t)
    return frames
