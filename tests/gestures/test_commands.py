"""Follow and Stop from skeleton positions: the paper's measures, its thresholds, the events."""

from __future__ import annotations

import numpy as np
import pytest

from narrob_agent.errors import NarrobError
from narrob_agent.gestures import open_source
from narrob_agent.gestures.arm import skeleton_from_directions
from narrob_agent.gestures.commands import (
    CommandConfig, CommandRecognizer, angle_deg, measure, plane_distance_m,
)
from narrob_agent.gestures.demo import PERFORMERS, performer_arrays
from narrob_agent.gestures.skeleton import J, SkeletonFrame


def _events(spec, **config):
    rec = CommandRecognizer(CommandConfig(**config))
    return [e for frame in open_source(spec) for e in rec.update(frame)]


def test_plane_distance_and_angle_are_the_papers_equations():
    torso, left, right = np.array([0.0, 0.0, 2.0]), np.array([-0.2, 0.3, 2.0]), np.array([0.2, 0.3, 2.0])
    # The plane z = 2: distance is |z - 2|, whatever x and y are.
    pts = np.array([[0.5, 1.0, 2.0], [0.0, 0.0, 1.7], [-3.0, 2.0, 2.25]])
    assert plane_distance_m(pts, torso, left, right) == pytest.approx([0.0, 0.3, 0.25])
    assert np.isnan(plane_distance_m(pts[0], torso, torso, torso))           # no plane
    assert angle_deg(np.array([1.0, 0, 0]), np.array([0, 2.0, 0])) == pytest.approx(90.0)
    assert angle_deg(np.array([1.0, 1, 0]), np.array([-1.0, -1, 0])) == pytest.approx(180.0)
    assert np.isnan(angle_deg(np.zeros(3), np.ones(3)))


def test_a_drawn_salute_measures_90_and_135_degrees_in_the_body_plane():
    t, pos, *_ = performer_arrays("follow", duration_s=4.0, noise_m=0.0, spike_rate=0.0)
    m = measure(pos[int(1.0 * 30)])
    assert m.phi_deg[0] == pytest.approx(90.0, abs=3)
    assert m.alpha_deg[0] == pytest.approx(135.0, abs=3)
    assert m.hand_plane_m[0] < 0.03 and m.elbow_plane_m[0] < 0.03
    assert m.follow[0] and not m.stop_arm[0]


def test_an_arm_stretched_at_the_sensor_is_the_stop_arm_and_a_sideways_one_is_not():
    t, pos, *_ = performer_arrays("stop", noise_m=0.0, spike_rate=0.0)
    m = measure(pos[60])
    assert m.a1_deg[0] > 170 and m.a2_deg[0] < 8
    assert m.stop_arm[0] and not m.follow[0]
    side = skeleton_from_directions([0.05, 0.12, -1.0], [0.45, 0.05, -0.9], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0])
    ms = measure(side)
    assert ms.a1_deg[0] > 170 and ms.a2_deg[0] > 60 and not ms.stop_arm[0]


def test_follow_performer_gives_one_follow_event_with_its_measures():
    events = _events("demo:follow")
    assert [e.kind for e in events] == ["follow"]
    e = events[0]
    assert 0.5 < e.t_s < 1.8 and e.arm == "right"
    assert abs(e.phi_deg - 90) < 25 and abs(e.alpha_deg - 135) < 25
    assert "FOLLOW" in e.describe()


@pytest.mark.parametrize("name", sorted(set(PERFORMERS) - {"follow", "stop", "follow-stop", "point"}))
def test_other_gestures_are_no_commands(name):
    assert _events(f"demo:{name}", arm="either") == []


def test_pointing_is_not_a_stop_the_arm_must_face_the_sensor():
    assert _events("demo:point") == []


def test_stop_needs_an_open_hand_and_waits_while_the_hand_is_closed():
    seen = []

    def closed_then_open(frame):
        seen.append(frame.t_s)
        return frame.t_s > 2.0

    rec = CommandRecognizer(hand_open=closed_then_open)
    events = [e for f in open_source("demo:stop") for e in rec.update(f)]
    assert [e.kind for e in events] == ["stop"]
    assert events[0].t_s > 2.0 and events[0].hand_open is True
    assert min(seen) < 1.5                         # it looked while the arm was held
    never = CommandRecognizer(hand_open=lambda f: False)
    assert [e for f in open_source("demo:stop") for e in never.update(f)] == []
    assumed = _events("demo:stop")
    assert [e.kind for e in assumed] == ["stop"] and assumed[0].hand_open is None


def test_hold_time_one_frame_is_not_a_command():
    _, pos, *_ = performer_arrays("follow", noise_m=0.0, spike_rate=0.0)
    salute, rest = pos[30], pos[0]
    rec = CommandRecognizer(CommandConfig(hold_s=0.3))
    frames = [SkeletonFrame.from_positions(i / 30, p) for i, p in enumerate([rest] * 3 + [salute] + [rest] * 3)]
    assert [e for f in frames for e in rec.update(f)] == []
    frames = [SkeletonFrame.from_positions(i / 30, salute) for i in range(20)]
    assert len([e for f in frames for e in rec.update(f)]) == 1      # once per holding


def test_left_arm_follow_only_with_either():
    _, pos, *_ = performer_arrays("follow", noise_m=0.0, spike_rate=0.0)
    mirrored = pos[30].copy() * np.array([-1.0, 1.0, 1.0])                 # mirror in x: right <-> left
    swap = list(range(15))
    for a, b in ((J.LEFT_SHOULDER, J.RIGHT_SHOULDER), (J.LEFT_ELBOW, J.RIGHT_ELBOW), (J.LEFT_HAND, J.RIGHT_HAND),
                 (J.LEFT_HIP, J.RIGHT_HIP), (J.LEFT_KNEE, J.RIGHT_KNEE), (J.LEFT_FOOT, J.RIGHT_FOOT)):
        swap[a], swap[b] = b, a
    left = mirrored[swap]
    assert not measure(left).follow[0]
    m = measure(left, CommandConfig(arm="either"))
    assert m.follow[0] and m.arm == ("left",)


def test_untracked_joints_measure_nan_not_a_gesture():
    _, pos, *_ = performer_arrays("follow", noise_m=0.0, spike_rate=0.0)
    p = pos[30].copy()
    p[J.RIGHT_HAND] = np.nan
    m = measure(p)
    assert np.isnan(m.phi_deg[0]) and not m.follow[0] and not m.stop_arm[0]


def test_batch_equals_stream_measures():
    t, pos, _, conf, _ = performer_arrays("follow-stop", duration_s=14.0)
    batch = measure(pos, confidence=conf)
    for i in (0, 30, 200, 400):
        one = measure(pos[i], confidence=conf[i][None])
        assert one.row(0) == pytest.approx(batch.row(i), nan_ok=True)


def test_bad_config_and_shapes_are_one_line_errors():
    with pytest.raises(NarrobError, match="arm must be"):
        CommandConfig(arm="both")
    with pytest.raises(NarrobError, match="plane_max_m"):
        CommandConfig(plane_max_m=float("nan"))
    with pytest.raises(NarrobError, match=r"\(n, 15, 3\)"):
        measure(np.zeros((4, 3)))
