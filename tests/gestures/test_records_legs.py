"""The record format's optional legs: a recording that bends the hip keeps HipRoll, HipPitch
and KneePitch in each frame (``Legs``); one without them reads as before; a file whose frames
mix the two is refused, naming the file and the frame."""

from __future__ import annotations

import json

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.records import (
    LEG_JOINTS, RECORD_JOINTS, Recording, load_recording, recording_from_json, recording_to_json, save_recording,
)


def _bow(n: int = 10) -> Recording:
    t = np.arange(n) / 30.0
    return Recording.from_angles(t, {"RElbowRoll": 1.4, "HeadPitch": np.linspace(-0.2, 0.3, n),
                                     "HipPitch": np.linspace(-0.03, -0.55, n), "KneePitch": 0.12})


def test_legs_round_trip_through_the_file(tmp_path):
    rec = _bow()
    assert rec.joints == RECORD_JOINTS + LEG_JOINTS
    assert rec.joint_angles().shape == (10, 15) and rec.angles().shape == (10, 12)
    path = save_recording(rec, tmp_path / "bow.json")
    data = json.loads(path.read_text())
    assert data["joint_order"]["Legs"] == list(LEG_JOINTS)
    assert data["frames"][-1]["Legs"] == pytest.approx([0.0, -0.55, 0.12])
    back = load_recording(path)
    assert back == rec and recording_to_json(back) == recording_to_json(rec)
    assert back.joint_angles()[:, RECORD_JOINTS.index("RElbowRoll")] == pytest.approx(1.4)


def test_a_recording_without_legs_is_as_before():
    rec = Recording.from_angles([0.0, 0.5], {"RElbowRoll": [0.5, 1.0]})
    assert rec.joints == RECORD_JOINTS and rec.joint_angles().shape == (2, 12)
    text = recording_to_json(rec)
    assert "Legs" not in text
    # A 15-column array carries the legs too; anything else is refused.
    assert Recording.from_angles([0.0], np.zeros((1, 15))).joints[-1] == "KneePitch"
    with pytest.raises(NarrobError, match="expected"):
        Recording.from_angles([0.0], np.zeros((1, 14)))


def test_frames_that_mix_legs_and_none_are_refused():
    data = json.loads(recording_to_json(_bow(3)))
    del data["frames"][1]["Legs"]
    with pytest.raises(NarrobError, match=r"bow\.json: frame 1: Legs"):
        recording_from_json(json.dumps(data), "bow.json")
    data = json.loads(recording_to_json(_bow(3)))
    data["frames"][2]["Legs"] = [0.0, "low", 0.0]
    with pytest.raises(NarrobError, match="frame 2: Legs holds 'low'"):
        recording_from_json(json.dumps(data), "bow.json")


def test_the_librarys_bow_bends_from_the_hip_in_its_recording():
    from narrob_agent.ontology.library import DESIGNS, recording_of

    designs = {d.name: d for d in DESIGNS}
    bow = recording_of(designs["BowGesture"])
    hip = bow.joint_angles()[:, bow.joints.index("HipPitch")]
    assert hip.min() < -0.5 and hip[0] == pytest.approx(-0.03) and hip[-1] == pytest.approx(-0.03)
    assert recording_of(designs["WaveGesture"]).joints == RECORD_JOINTS  # an arm gesture has no legs
