"""Body language while speaking, on the simulated Pepper: it moves all the time it speaks,
beats and nods follow the words, the bow bends the hip, and every joint stays within its
limits and speed limits throughout."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.narrate.body import BodyConfig, BodyPlan, blink
from narrob_agent.narrate.player import Performance, perform
from narrob_agent.narrate.sequencer import GestureCue, SpeechCue, sequence
from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES, VELOCITY_LIMITS

STORY = ("The wolf knocked at the door of the little house. 'Who is there?' asked the old woman. "
         "The wolf bowed low to her and said nothing at all. Then the thunder rolled over the hills, "
         "and the children cried bitterly in the dark.")


@pytest.fixture(scope="module")
def told(builtin_kb):
    from narrob_agent.narrate import Annotator

    annotations = Annotator(builtin_kb.labels()).annotate_text(STORY)
    durations = {g.name: g.duration_s for g in builtin_kb.gestures() if g.recording}
    timeline = sequence(annotations, durations)
    recordings = {c.gesture: builtin_kb.load_recording(c.gesture) for c in timeline.of(GestureCue)}
    return timeline, recordings


def test_joint_speeds_and_limits_hold_throughout(told):
    from narrob_agent.robot.sim import SimPepper

    timeline, recordings = told
    fps = 30.0
    limits = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])
    lower = np.array([JOINT_LIMITS[n][0] for n in JOINT_NAMES])
    upper = np.array([JOINT_LIMITS[n][1] for n in JOINT_NAMES])
    seen = {"speed": 0.0, "step": 0.0, "targets": []}
    with SimPepper() as robot:
        def watch(_t):
            speeds = np.abs(np.array([robot.velocities()[n] for n in JOINT_NAMES])) / limits
            seen["speed"] = max(seen["speed"], float(speeds.max()))
            seen["targets"].append(np.array([robot.targets()[n] for n in JOINT_NAMES]))

        perform(timeline, robot, recordings, fps=fps, on_frame=watch)
    targets = np.array(seen["targets"])
    assert np.all(targets >= lower - 1e-9) and np.all(targets <= upper + 1e-9)
    commanded = np.abs(np.diff(targets, axis=0)) * fps / limits
    assert commanded.max() <= 0.9 + 1e-6      # the player never asks for more than 90 %
    assert seen["speed"] <= 1.0               # and the joints never move faster than allowed
    assert {"BowGesture", "KnockGesture", "ThunderGesture"} <= set(recordings)


def test_the_robot_keeps_moving_while_it_speaks(told):
    timeline, recordings = told
    performance = Performance(timeline, recordings)
    for cue in timeline.of(SpeechCue):
        times = np.arange(cue.start_s, cue.start_s + cue.duration_s, 1 / 25)
        poses = np.array([performance.targets(t)[0] for t in times])
        moved = np.abs(np.diff(poses, axis=0)).max(axis=1)
        assert (moved > 1e-4).mean() > 0.95, cue.text   # no still frame while speaking


def test_beats_nods_and_gaze_follow_the_words():
    from narrob_agent.narrate.sequencer import Timeline

    cue = SpeechCue(0.0, 4.0, 0, "Greywater Castle stood on a hill, above a dark lake.", 100, 100)
    plan = BodyPlan(Timeline((cue,), 4.0))
    head_pitch = JOINT_NAMES.index("HeadPitch")
    elbow = JOINT_NAMES.index("RElbowRoll")
    times = np.arange(0, 4.6, 0.02)
    offsets = np.array([plan.offsets(t) for t in times])
    # Beats: over the talking posture, a forearm lifts on several words of the sentence.
    plain = BodyPlan(Timeline((cue,), 4.0), BodyConfig(beat=0.0))
    beats = offsets - np.array([plain.offsets(t) for t in times])
    left = JOINT_NAMES.index("LElbowRoll")
    lifted = (np.abs(beats[:, elbow]) + np.abs(beats[:, left])) > 0.08
    assert np.count_nonzero(np.diff(lifted.astype(int)) == 1) >= 2
    # A nod after the comma and at the end: the head dips there more than elsewhere.
    comma = cue.text.index(",") / len(cue.text) * 4.0
    near = np.abs(times - comma) < 0.4
    assert offsets[near, head_pitch].max() > offsets[times < 0.5, head_pitch].max() + 0.03
    # Gaze: away from the listener early, back by the end.
    yaw = JOINT_NAMES.index("HeadYaw")
    assert abs(offsets[np.abs(times - 1.0) < 0.05, yaw]).max() > 0.1
    assert abs(plan.offsets(4.5)[yaw]) < abs(offsets[np.abs(times - 1.0) < 0.05, yaw]).max()
    # Silent: no talking posture; the same story always moves the same way.
    assert plan.speaking(10.0) == 0.0 and plan.speaking(2.0) == 1.0
    assert np.array_equal(BodyPlan(Timeline((cue,), 4.0)).offsets(1.234), plan.offsets(1.234))


def test_the_bow_bends_the_hip(told):
    timeline, recordings = told
    (bow,) = [c for c in timeline.of(GestureCue) if c.gesture == "BowGesture"]
    performance = Performance(timeline, recordings)
    hip = JOINT_NAMES.index("HipPitch")
    middle = bow.start_s + bow.duration_s / 2
    assert performance.targets(middle)[0][hip] < -0.35
    assert performance.targets(bow.start_s + bow.duration_s + 1.0)[0][hip] > -0.2


def test_the_hip_bend_comes_from_the_recording_not_the_gesture_name(told):
    """The bow's recording carries HipPitch and KneePitch; the same recording under another
    name bends the same way, and the bow without its legs does not bend at all."""
    from dataclasses import replace

    from narrob_agent.gestures.records import LEG_JOINTS, Recording
    from narrob_agent.narrate.sequencer import Timeline

    timeline, recordings = told
    bow = recordings["BowGesture"]
    assert bow.joints[-3:] == LEG_JOINTS and bow.joint_angles()[:, -2].min() < -0.5
    (cue,) = [c for c in timeline.of(GestureCue) if c.gesture == "BowGesture"]
    hip = JOINT_NAMES.index("HipPitch")
    middle = cue.start_s + cue.duration_s / 2
    renamed = Timeline(tuple(replace(c, gesture="CurtseyGesture") if c is cue else c for c in timeline.cues),
                       timeline.duration_s)
    as_curtsey = Performance(renamed, {**recordings, "CurtseyGesture": bow}).targets(middle)[0][hip]
    assert as_curtsey == pytest.approx(Performance(timeline, recordings).targets(middle)[0][hip])
    arms_only = Recording(tuple(replace(f, legs=None) for f in bow.frames), source=bow.source)
    upright = Performance(timeline, {**recordings, "BowGesture": arms_only}).targets(middle)[0][hip]
    assert upright > -0.2 and as_curtsey < upright - 0.3


def test_blinks_and_config_checks():
    closed = [blink(t) for t in np.arange(0, 20, 0.02)]
    assert max(closed) > 0.9 and np.mean(np.array(closed) > 0.5) < 0.05
    with pytest.raises(Exception, match="breath"):
        BodyConfig(breath=2.0)
