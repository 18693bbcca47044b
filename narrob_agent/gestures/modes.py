"""The three modes of the gesture module (paper section 3.1.2), over the Robot interface.

- :func:`mimic` (mode 0): the robot follows the user frame by frame; optional mirror and
  recording of the angles actually sent.
- :func:`pose` (mode 1): the robot shows a pose (the T-pose by default) and measures how
  close the user is, part by part; optional mirror (the user copies the mirror image) and
  recording of the distances.
- :func:`playback` (mode 2): the robot replays a recording with its own timing; the mirror
  flag has no effect (a mirrored recording was mirrored when it was made).

Recordings are checkpointed atomically every ``checkpoint_s`` of gesture time to a file
beside the target (``NAME.partial.json``) and written to the target once at the end, also
when the run is interrupted (Ctrl-C ends a live take). An input error leaves the target as it
was (the frames so far stay in the partial file): the target is always the previous
recording or a complete new one.

Time: the modes never simulate more than :data:`MAX_FRAME_S` for one frame; a gap in the
frames is a gap (the robot holds), not seconds of physics.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from narrob_agent import fileio
from narrob_agent.errors import NarrobError
from narrob_agent.fileio import read_text
from narrob_agent.gestures.mapping import mirror_angles
from narrob_agent.gestures.pipeline import GesturePipeline
from narrob_agent.gestures.records import (
    ERROR_FIELDS,
    RECORD_JOINTS,
    Mode0Frame,
    Mode1Frame,
    Recording,
    load_recording,
    recording_from_json,
    save_recording,
)
from narrob_agent.gestures.skeleton import SkeletonFrame
from narrob_agent.robot.base import Robot
from narrob_agent.robot.joints import GROUPS, JOINT_LIMITS

#: The default pose of mode 1: arms spread parallel to the ground, palms forward-down.
TPOSE: Mapping[str, float] = {
    "LShoulderPitch": 0.0, "LShoulderRoll": 1.56, "LElbowYaw": 0.0, "LElbowRoll": -0.00873, "LWristYaw": 0.0,
    "RShoulderPitch": 0.0, "RShoulderRoll": -1.56, "RElbowYaw": 0.0, "RElbowRoll": 0.00873, "RWristYaw": 0.0,
    "HeadYaw": 0.0, "HeadPitch": 0.0,
}

#: Per-part pass thresholds of mode 1 (mean squared normalised error, see :func:`pose_distance`).
DEFAULT_THRESHOLDS: Mapping[str, float] = {name: 0.01 for name in ERROR_FIELDS}

#: Below this elbow bend (rad) elbow yaw cannot be seen, so it does not count in the distance.
_STRAIGHT_ELBOW = 0.35
_RANGE = np.array([JOINT_LIMITS[n][1] - JOINT_LIMITS[n][0] for n in RECORD_JOINTS])
_PARTS = (  # (field, columns of the record order)
    ("Error_Left_Arm_Shoulder", [0, 1]), ("Error_Left_Arm_Elbow", [2, 3, 4]),
    ("Error_Right_Arm_Shoulder", [5, 6]), ("Error_Right_Arm_Elbow", [7, 8, 9]),
    ("Error_Head", [10, 11]),
)

FrameHook = Callable[[Robot, float], None]

#: The most robot time simulated for one frame of a source (s); a longer gap is cut to it.
MAX_FRAME_S = 0.5

#: Playback keeps a recording's own timing, but a pause between two frames longer than this
#: (a recording stitched from two takes, a clock jump) is shortened to it.
MAX_PAUSE_S = 5.0


def _as_frames(source) -> Iterable[SkeletonFrame]:
    if isinstance(source, str):
        from narrob_agent.gestures.sources import open_source

        return open_source(source)
    return source


def _send(robot: Robot, cmd: np.ndarray) -> None:
    robot.set_targets("LeftArm", cmd[0:5].tolist())
    robot.set_targets("RightArm", cmd[5:10].tolist())
    robot.set_targets("Head", cmd[10:12].tolist())


def _robot_angles(robot: Robot) -> np.ndarray:
    current = robot.angles(list(RECORD_JOINTS))
    return np.array([current[n] for n in RECORD_JOINTS])


class _Recorder:
    """Collects frames; ``path`` gets the recording only when the run ends well (or by Ctrl-C,
    which is how a live take ends). Checkpoints go to a file beside it (``NAME.partial.json``),
    so a killed process loses at most ``checkpoint_s`` of gesture and an input error never
    replaces a good old recording with a broken-off new one."""

    def __init__(self, path, mode: int, mirror: bool, source: str, config: dict, checkpoint_s: float):
        self.path = None if path is None else fileio.output_target(path)
        self.mode, self.mirror, self.source, self.config = mode, mirror, source, config
        stream = self.path is not None and fileio.is_stream(self.path)
        self.checkpoint_s = 0.0 if stream else checkpoint_s   # a device or FIFO gets one write
        self.partial = None if self.path is None or stream else \
            self.path.with_name(f"{self.path.stem}.partial{self.path.suffix or '.json'}")
        self.frames: list = []
        self._last_save_t: float | None = None
        self._checkpointed = False

    def recording(self) -> Recording:
        return Recording(tuple(self.frames), self.mode, self.mirror, self.source, self.config)

    def add(self, frame, t_s: float) -> None:
        self.frames.append(frame)
        if self.path is None:
            return
        if self._last_save_t is None:
            self._last_save_t = t_s
        elif self.checkpoint_s and t_s - self._last_save_t >= self.checkpoint_s and self.partial is not None:
            save_recording(self.recording(), self.partial)
            self._checkpointed = True
            self._last_save_t = t_s

    def finish(self) -> Recording | None:
        """The run ended: write the recording to ``path`` (once, atomically)."""
        if self.path is None and not self.frames:
            return None
        rec = self.recording()
        if self.path is not None and self.frames:
            save_recording(rec, self.path)
            self._drop_partial()
        return rec

    def abandon(self) -> str:
        """The run failed: ``path`` stays as it was; the frames so far are kept beside it.
        Returns what happened, for the error message."""
        if self.path is None:
            return ""
        if not self.frames or self.partial is None:
            self._drop_partial()
            return f"{self.path} left as it was"
        try:
            save_recording(self.recording(), self.partial)
        except NarrobError:
            return f"{self.path} left as it was"
        return f"{self.path} left as it was; the {len(self.frames)} frames before the error are in {self.partial}"

    def _drop_partial(self) -> None:
        if self.partial is not None and self._checkpointed:
            with contextlib.suppress(OSError):
                self.partial.unlink()


def _end_run(recorder: _Recorder, exc: BaseException) -> None:
    """After a failed run: Ctrl-C ends a live take (the recording is written); any other
    error leaves the old recording and says where the frames so far went."""
    if isinstance(exc, KeyboardInterrupt):
        recorder.finish()
        raise exc
    note = recorder.abandon()
    if note and isinstance(exc, NarrobError):
        raise NarrobError(f"{exc}; {note}") from None
    raise exc


@dataclass(frozen=True, eq=False)
class MimicResult:
    """What a mimic run did: frame counts, per-frame latency (frame read to command sent, s)."""

    frames_read: int
    frames_sent: int
    untracked: int
    latencies_s: np.ndarray
    commands_rad: np.ndarray          # (frames_sent, 12) in record order
    recording: Recording | None = None
    source_summary: str = ""


def mimic(source, robot: Robot, *, mirror: bool = False, record=None, pipeline: GesturePipeline | None = None,
          on_frame: FrameHook | None = None, realtime: bool = False, checkpoint_s: float = 2.0,
          start: datetime | None = None, settle_s: float = 0.3) -> MimicResult:
    """Mode 0: the robot follows the user in ``source`` (a ``SCHEME:ARG`` or frames).

    ``record`` is a path to write the sent angles to; ``on_frame(robot, t)`` is called after
    each frame's motion (e.g. to render video). Untracked frames hold the last pose.
    """
    if not (math.isfinite(checkpoint_s) and checkpoint_s >= 0):
        raise NarrobError(f"mimic: checkpoint every {checkpoint_s!r} s? Give 0 (only at the end) or more")
    frames = _as_frames(source)
    pipe = pipeline if pipeline is not None else GesturePipeline(mirror=mirror)
    pipe.mirror = mirror
    pipe.initial = _robot_angles(robot)
    pipe.reset()
    spec = getattr(frames, "spec", "")
    recorder = _Recorder(record, 0, mirror, spec, pipe.config(), checkpoint_s)
    start = start if start is not None else datetime.now()
    latencies, commands = [], []
    read = untracked = 0
    t_first: float | None = None
    t_prev = 0.0
    try:
        for frame in frames:
            t_read = time.perf_counter()
            read += 1
            cmd, tracked = pipe.step(frame)
            _send(robot, cmd)
            latencies.append(time.perf_counter() - t_read)
            commands.append(cmd)
            untracked += not tracked
            if t_first is None:
                t_first = t_prev = frame.t_s
            stamp = start + timedelta(seconds=frame.t_s - t_first)
            recorder.add(Mode0Frame(stamp, tuple(cmd[0:5].tolist()), tuple(cmd[5:10].tolist()),
                                    tuple(cmd[10:12].tolist())), frame.t_s)
            dt = min(max(frame.t_s - t_prev, 0.0), MAX_FRAME_S)
            t_prev = frame.t_s
            if dt > 0:
                robot.step(dt, realtime=realtime)
            if on_frame is not None:
                on_frame(robot, frame.t_s - t_first)
        if settle_s > 0 and commands:
            robot.step(settle_s, realtime=realtime)
    except BaseException as exc:  # noqa: BLE001 - re-raised by _end_run, after the recording is settled
        _end_run(recorder, exc)
    rec = recorder.finish()
    return MimicResult(read, len(commands), untracked, np.array(latencies),
                       np.array(commands).reshape(-1, 12), rec, getattr(frames, "summary", lambda: "")())


def pose_from_groups(la_jpos: Sequence[float] | None = None, ra_jpos: Sequence[float] | None = None,
                     hjpos: Sequence[float] | None = None) -> dict[str, float]:
    """A pose from the paper's parameters LA_jpos, RA_jpos, Hjpos (5, 5 and 2 angles); missing ones from the T-pose."""
    pose = dict(TPOSE)
    for group, values in (("LeftArm", la_jpos), ("RightArm", ra_jpos), ("Head", hjpos)):
        if values is None:
            continue
        names = GROUPS[group]
        if len(values) != len(names):
            raise NarrobError(f"pose: {group} needs {len(names)} angles ({', '.join(names)}), got {len(values)}")
        pose.update(zip(names, (float(v) for v in values)))
    return pose


def load_pose(path) -> dict[str, float]:
    """A pose from a JSON file: {"LA_jpos": [...], "RA_jpos": [...], "Hjpos": [...]}, joint names, or a recording (last frame)."""
    import json

    target = Path(path)
    if not target.exists():
        raise NarrobError(f"{target}: no such pose file")
    text = read_text(target, "recording")  # a pose file may be a whole recording
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise NarrobError(f"{target.name}: line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise NarrobError(f"{target.name}: JSON nested too deeply") from None
    except ValueError as exc:  # an integer of thousands of digits
        raise NarrobError(f"{target.name}: {str(exc).split(';')[0][:120]}") from None
    if isinstance(data, dict) and data.get("format") == "narrob-gesture":
        rec = recording_from_json(text, target.name)
        if rec.mode != 0 or not rec.frames:
            raise NarrobError(f"{target.name}: a pose needs a mode-0 recording with frames")
        return dict(zip(RECORD_JOINTS, rec.angles()[-1].tolist()))
    if not isinstance(data, dict):
        raise NarrobError(f"{target.name}: a pose is a JSON object")
    if any(k in data for k in ("LA_jpos", "RA_jpos", "Hjpos")):
        for key in ("LA_jpos", "RA_jpos", "Hjpos"):
            values = data.get(key)
            if values is not None and not (isinstance(values, list) and all(_is_number(v) for v in values)):
                raise NarrobError(f"{target.name}: {key} must be a list of angles in radians, not {values!r}")
        return pose_from_groups(data.get("LA_jpos"), data.get("RA_jpos"), data.get("Hjpos"))
    pose = dict(TPOSE)
    for name, value in data.items():
        if name not in TPOSE:
            raise NarrobError(f"{target.name}: unknown joint {name!r}")
        if not _is_number(value):
            raise NarrobError(f"{target.name}: {name} must be an angle in radians, not {value!r}")
        pose[name] = float(value)
    return pose


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _pose_vector(pose: Mapping[str, float]) -> np.ndarray:
    vec = np.array([float(pose.get(n, TPOSE[n])) for n in RECORD_JOINTS])
    if not np.isfinite(vec).all():
        raise NarrobError("pose: angles must be finite")
    lower = np.array([JOINT_LIMITS[n][0] for n in RECORD_JOINTS])
    upper = np.array([JOINT_LIMITS[n][1] for n in RECORD_JOINTS])
    return np.clip(vec, lower, upper)


def pose_distance(user, target) -> np.ndarray:
    """Distances (..., 5) of user angles from target angles (both (..., 12), record order).

    Part order is :data:`~narrob_agent.gestures.records.ERROR_FIELDS`. Each angle
    difference is divided by the joint's range (the paper divides by the maximum value,
    which for two-sided joints would give up to 4; dividing by the range keeps every
    distance in [0, 1] as the paper states), then averaged squared over the part's angles.
    Elbow yaw counts only when both elbows are bent by at least 0.35 rad: on a straight
    arm it is not visible.
    """
    u = np.asarray(user, dtype=float)
    t = np.asarray(target, dtype=float)
    diff = (u - t) / _RANGE
    for yaw, roll in ((2, 3), (7, 8)):
        seen = (np.abs(u[..., roll]) >= _STRAIGHT_ELBOW) & (np.abs(t[..., roll]) >= _STRAIGHT_ELBOW)
        diff[..., yaw] = np.where(seen, diff[..., yaw], 0.0)
    sq = diff * diff
    return np.clip(np.stack([sq[..., cols].mean(-1) for _, cols in _PARTS], -1), 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class PoseResult:
    """Mode 1: distances (n, 5) per user frame, pass flags, when the user first passed."""

    target_rad: np.ndarray
    distances: np.ndarray
    passed: np.ndarray
    first_pass_s: float | None
    thresholds: dict = field(default_factory=dict)
    recording: Recording | None = None

    @property
    def best(self) -> np.ndarray:
        return self.distances[int(np.argmin(self.distances.max(1)))] if len(self.distances) else np.ones(5)


def pose(source, robot: Robot, *, target: Mapping[str, float] | None = None, mirror: bool = False,
         thresholds: Mapping[str, float] | None = None, record=None, pipeline: GesturePipeline | None = None,
         on_frame: FrameHook | None = None, show_s: float = 1.5, realtime: bool = False,
         checkpoint_s: float = 2.0, start: datetime | None = None) -> PoseResult:
    """Mode 1: show ``target`` (default the T-pose) and measure how close the user comes.

    With ``mirror`` the user should show the mirror image of the robot's pose. A frame
    passes when every part is under its threshold. ``record`` writes the distances.
    """
    shown = _pose_vector(target if target is not None else TPOSE)
    wanted = mirror_angles(shown) if mirror else shown
    limits = dict(DEFAULT_THRESHOLDS)
    if thresholds:
        unknown = set(thresholds) - set(ERROR_FIELDS)
        if unknown:
            raise NarrobError(f"pose thresholds: unknown parts {sorted(unknown)}; parts are {', '.join(ERROR_FIELDS)}")
        for part, value in thresholds.items():
            value = float(value)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise NarrobError(f"pose threshold {part}: {value!r} must be a distance in [0, 1]")
            limits[part] = value
    limit_vec = np.array([limits[k] for k in ERROR_FIELDS])
    _send(robot, shown)
    robot.step(show_s, realtime=realtime)
    frames = _as_frames(source)
    # The user's angles: mapped and smoothed, but not velocity-limited (they are measured,
    # not sent) and not mirrored (the mirror is applied to the target instead).
    pipe = pipeline if pipeline is not None else GesturePipeline(velocity_limits=False)
    pipe.mirror = False
    pipe.reset()
    recorder = _Recorder(record, 1, mirror, getattr(frames, "spec", ""),
                         {**pipe.config(), "pose": dict(zip(RECORD_JOINTS, shown.tolist())), "thresholds": limits},
                         checkpoint_s)
    start = start if start is not None else datetime.now()
    dists, first_pass = [], None
    t_first: float | None = None
    t_prev = 0.0
    try:
        for frame in frames:
            user, tracked = pipe.step(frame)
            d = pose_distance(user, wanted) if tracked else np.ones(5)
            dists.append(d)
            if t_first is None:
                t_first = t_prev = frame.t_s
            if first_pass is None and tracked and np.all(d < limit_vec):
                first_pass = frame.t_s - t_first
            recorder.add(Mode1Frame(start + timedelta(seconds=frame.t_s - t_first), *d.tolist()), frame.t_s)
            dt = min(max(frame.t_s - t_prev, 0.0), MAX_FRAME_S)
            t_prev = frame.t_s
            if dt > 0:
                robot.step(dt, realtime=realtime)
            if on_frame is not None:
                on_frame(robot, frame.t_s - t_first)
    except BaseException as exc:  # noqa: BLE001 - re-raised by _end_run, after the recording is settled
        _end_run(recorder, exc)
    rec = recorder.finish()
    distances = np.array(dists).reshape(-1, 5)
    return PoseResult(shown, distances, np.all(distances < limit_vec, axis=1), first_pass, limits, rec)


@dataclass(frozen=True, eq=False)
class PlaybackResult:
    """Mode 2: frames played, gesture time, and how far the robot ended from the last frame."""

    frames_played: int
    duration_s: float
    final_error_rad: float
    commands_rad: np.ndarray


def playback(recording, robot: Robot, *, on_frame: FrameHook | None = None, realtime: bool = False,
             settle_s: float = 0.5, mirror: bool = False) -> PlaybackResult:
    """Mode 2: replay a mode-0 recording (or a path to one) with its own timing.

    ``mirror`` is accepted for symmetry with the other modes and has no effect, as in the
    paper: a mirrored recording was mirrored when it was made.
    """
    del mirror
    rec = load_recording(recording) if isinstance(recording, (str, Path)) else recording
    if rec.mode != 0:
        raise NarrobError("playback needs a mode-0 recording (joint angles); this one holds pose distances")
    if not rec.frames:
        raise NarrobError("playback: the recording has no frames")
    from narrob_agent.gestures.filters import Limiter

    limiter = Limiter(RECORD_JOINTS, _robot_angles(robot))
    times, angles = rec.times_s, rec.angles()
    sent = []
    for i, (t, row) in enumerate(zip(times, angles)):
        if i:
            robot.step(min(float(t - times[i - 1]), MAX_PAUSE_S), realtime=realtime)
        cmd = limiter.step(float(t), row)
        _send(robot, cmd)
        sent.append(cmd)
        if on_frame is not None:
            on_frame(robot, float(t))
    if settle_s > 0:
        # Keep going for the last frame (a far one is reached only within the speed limits).
        steps = max(1, round(settle_s * 30))
        t = float(times[-1])
        for _ in range(steps):
            t += settle_s / steps
            _send(robot, limiter.step(t, angles[-1]))
            robot.step(settle_s / steps, realtime=realtime)
            if on_frame is not None:
                on_frame(robot, t)
    final = np.clip(angles[-1], limiter.lower, limiter.upper)
    error = float(np.max(np.abs(_robot_angles(robot) - final)))
    return PlaybackResult(len(sent), rec.duration_s, error, np.array(sent))
