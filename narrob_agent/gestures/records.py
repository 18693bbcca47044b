"""Gesture records: the frames the gesture module writes (modes 0 and 1) and replays (mode 2).

A recording is a sequence of frames as the paper lists them (section 3.1.3): in mode 0 the
joint angles sent to the robot by NAOqi group (``Left_Arm``, ``Right_Arm``, ``Head``), in
mode 1 the five distances of the user's pose from the shown one. Each frame carries its
absolute capture time to the microsecond, so a replay keeps the performer's timing.

The file is one JSON object (``"format": "narrob-gesture"``, ``"version": 1``; the layout is
in ``docs/mapping.md``). A mode-0 frame may also carry ``Legs`` (HipRoll, HipPitch, KneePitch):
a designed gesture that bends the hip (the bow) keeps it in its recording; the frames of one
recording all have it or none do, and a reader that knows only the arms and head skips it. Files are written atomically (temporary file + ``os.replace``), so an
interrupted run leaves the previous file or the complete new one; a damaged file is refused
with its name and the position of the fault. :func:`recording_to_json` and
:func:`recording_from_json` give the exact text, so a caller (the ontology) can checksum
what is written.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any, Union

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_write_text, read_text
from narrob_agent.robot.joints import GROUPS

FORMAT = "narrob-gesture"
VERSION = 1

#: The JSON field of each joint group, in the order of :meth:`Recording.angles`.
GROUP_FIELDS: tuple[tuple[str, str], ...] = (("Left_Arm", "LeftArm"), ("Right_Arm", "RightArm"), ("Head", "Head"))
#: The 12 joints of a mode-0 frame, in column order of :meth:`Recording.angles`.
RECORD_JOINTS: tuple[str, ...] = GROUPS["LeftArm"] + GROUPS["RightArm"] + GROUPS["Head"]
#: The optional leg joints of a mode-0 frame (field ``Legs``), after RECORD_JOINTS in
#: :meth:`Recording.joint_angles`.
LEG_JOINTS: tuple[str, ...] = GROUPS["Legs"]
#: The five distances of a mode-1 frame, in the paper's field names.
ERROR_FIELDS: tuple[str, ...] = ("Error_Left_Arm_Shoulder", "Error_Left_Arm_Elbow",
                                 "Error_Right_Arm_Shoulder", "Error_Right_Arm_Elbow", "Error_Head")


@dataclass(frozen=True)
class Mode0Frame:
    """One mimic frame: the angles (radians, NAOqi group order) sent to the robot at ``abs_time``."""

    abs_time: datetime
    left_arm: tuple[float, ...]   # 5 angles
    right_arm: tuple[float, ...]  # 5 angles
    head: tuple[float, ...]       # 2 angles
    legs: tuple[float, ...] | None = None  # 3 angles (LEG_JOINTS), or None: the arms and head only

    def as_row(self) -> np.ndarray:
        """The 12 angles in :data:`RECORD_JOINTS` order."""
        return np.array(self.left_arm + self.right_arm + self.head, dtype=float)


@dataclass(frozen=True)
class Mode1Frame:
    """One pose frame: the distance (in [0, 1]) of each body part from the shown pose."""

    abs_time: datetime
    error_left_arm_shoulder: float
    error_left_arm_elbow: float
    error_right_arm_shoulder: float
    error_right_arm_elbow: float
    error_head: float

    def as_row(self) -> np.ndarray:
        """The five distances in :data:`ERROR_FIELDS` order."""
        return np.array([self.error_left_arm_shoulder, self.error_left_arm_elbow,
                         self.error_right_arm_shoulder, self.error_right_arm_elbow, self.error_head])


Frame = Union[Mode0Frame, Mode1Frame]


@dataclass(frozen=True)
class Recording:
    """A recorded gesture (mode 0) or a record of pose distances (mode 1).

    ``mirror`` says the frames were mirrored before they were sent (and recorded);
    ``source`` names where the motion came from (``"kinect2:Ges01_wavehand.csv"``);
    ``config`` keeps the settings that produced it (mapping variant, filter length ...).
    """

    frames: tuple[Frame, ...]
    mode: int = 0
    mirror: bool = False
    source: str = ""
    config: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in (0, 1):
            raise NarrobError(f"recording mode must be 0 or 1, not {self.mode!r}")
        want = Mode0Frame if self.mode == 0 else Mode1Frame
        for i, frame in enumerate(self.frames):
            if not isinstance(frame, want):
                raise NarrobError(f"frame {i}: a mode-{self.mode} recording holds {want.__name__}, "
                                  f"not {type(frame).__name__}")
        if len({getattr(f, "legs", None) is None for f in self.frames}) > 1:
            raise NarrobError("the frames of a recording must all carry Legs or none")

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints of :meth:`joint_angles`: RECORD_JOINTS, and LEG_JOINTS where the frames carry them."""
        if self.mode == 0 and self.frames and getattr(self.frames[0], "legs", None) is not None:
            return RECORD_JOINTS + LEG_JOINTS
        return RECORD_JOINTS

    def joint_angles(self) -> np.ndarray:
        """The (n, len(:attr:`joints`)) angles of a mode-0 recording: arms, head and any legs."""
        arms = self.angles()
        if len(self.joints) == len(RECORD_JOINTS):
            return arms
        legs = np.array([getattr(f, "legs", None) for f in self.frames], dtype=float)
        return np.hstack([arms, legs])

    @property
    def frame_count(self) -> int:
        return len(self.frames)

    @property
    def times_s(self) -> np.ndarray:
        """Seconds of each frame from the first one."""
        if not self.frames:
            return np.zeros(0)
        t0 = self.frames[0].abs_time
        return np.array([(f.abs_time - t0).total_seconds() for f in self.frames])

    @property
    def duration_s(self) -> float:
        """Seconds from the first frame to the last (0 for fewer than two frames)."""
        return float(self.times_s[-1]) if len(self.frames) > 1 else 0.0

    def angles(self) -> np.ndarray:
        """The (n, 12) angles of a mode-0 recording, columns in :data:`RECORD_JOINTS` order."""
        if self.mode != 0:
            raise NarrobError("a mode-1 recording holds pose distances, not joint angles")
        if not self.frames:
            return np.zeros((0, len(RECORD_JOINTS)))
        return np.stack([f.as_row() for f in self.frames])

    def errors(self) -> np.ndarray:
        """The (n, 5) distances of a mode-1 recording, columns in :data:`ERROR_FIELDS` order."""
        if self.mode != 1:
            raise NarrobError("a mode-0 recording holds joint angles, not pose distances")
        if not self.frames:
            return np.zeros((0, len(ERROR_FIELDS)))
        return np.stack([f.as_row() for f in self.frames])

    @classmethod
    def from_angles(cls, times_s: Sequence[float] | np.ndarray,
                    angles_by_joint_or_array: Mapping[str, Any] | np.ndarray,
                    start: datetime | None = None, source: str = "", mirror: bool = False,
                    config: Mapping | None = None) -> Recording:
        """A mode-0 recording from frame times (s) and angles.

        ``angles_by_joint_or_array`` is either an (n, 12) array in :data:`RECORD_JOINTS`
        order (or (n, 15) with :data:`LEG_JOINTS` after them) or a mapping from NAOqi joint
        names (or group names ``LeftArm``/``RightArm``/``Head``/``Legs`` with (n, k) arrays)
        to per-frame angles; joints not given are 0 (as the paper sets wrist yaw and head
        pitch), the legs absent unless one of them is given. ``start`` is the capture time
        of frame 0.
        """
        times = np.asarray(times_s, dtype=float).reshape(-1)
        n = len(times)
        every = RECORD_JOINTS + LEG_JOINTS
        if isinstance(angles_by_joint_or_array, Mapping):
            table = np.zeros((n, len(every)))
            legs = False
            for key, values in angles_by_joint_or_array.items():
                arr = np.asarray(values, dtype=float)
                if key in ("LeftArm", "RightArm", "Head", "Legs"):
                    names = GROUPS[key]
                    arr = arr.reshape(n, len(names))
                    for j, name in enumerate(names):
                        table[:, every.index(name)] = arr[:, j]
                    legs = legs or key == "Legs"
                elif key in every:
                    table[:, every.index(key)] = np.broadcast_to(arr.reshape(-1), (n,))
                    legs = legs or key in LEG_JOINTS
                else:
                    raise NarrobError(f"unknown joint {key!r} for a recording; known: {', '.join(every)}")
            if not legs:
                table = table[:, :len(RECORD_JOINTS)]
        else:
            table = np.asarray(angles_by_joint_or_array, dtype=float)
            if table.ndim != 2 or table.shape[0] != n or table.shape[1] not in (len(RECORD_JOINTS), len(every)):
                raise NarrobError(f"angles have shape {table.shape}, expected ({n}, {len(RECORD_JOINTS)}) "
                                  f"or ({n}, {len(every)}) with the legs")
        if not np.all(np.isfinite(table)):
            bad = int(np.argwhere(~np.isfinite(table))[0, 0])
            raise NarrobError(f"frame {bad}: angles are not finite")
        if not np.all(np.isfinite(times)):
            raise NarrobError("frame times are not finite")
        if n > 1 and np.any(np.diff(times) < 0):
            bad = int(np.argwhere(np.diff(times) < 0)[0, 0]) + 1
            raise NarrobError(f"frame {bad}: time goes backwards")
        t0 = start if start is not None else datetime(2000, 1, 1)
        base = times[0] if n else 0.0
        frames = tuple(
            Mode0Frame(abs_time=t0 + timedelta(seconds=float(t - base)),
                       left_arm=tuple(float(v) for v in row[0:5]),
                       right_arm=tuple(float(v) for v in row[5:10]),
                       head=tuple(float(v) for v in row[10:12]),
                       legs=tuple(float(v) for v in row[12:15]) if len(row) > 12 else None)
            for t, row in zip(times, table))
        return cls(frames=frames, mode=0, mirror=mirror, source=source, config=dict(config or {}))


# ---------------------------------------------------------------------------------------
# JSON


def _frame_to_obj(frame: Frame) -> dict:
    stamp = frame.abs_time.isoformat(timespec="microseconds")
    if isinstance(frame, Mode0Frame):
        out: dict = {"AbsTime": stamp, "Left_Arm": list(frame.left_arm), "Right_Arm": list(frame.right_arm),
                     "Head": list(frame.head)}
        if frame.legs is not None:
            out["Legs"] = list(frame.legs)
        return out
    return {"AbsTime": stamp, **{name: float(v) for name, v in zip(ERROR_FIELDS, frame.as_row())}}


def recording_to_json(rec: Recording) -> str:
    """The exact text :func:`save_recording` writes (one frame a line, for readable diffs)."""
    head = {
        "format": FORMAT, "version": VERSION, "mode": rec.mode, "mirror": bool(rec.mirror), "units": "rad",
        "joint_order": {fld: list(GROUPS[group]) for fld, group in GROUP_FIELDS
                        + ((("Legs", "Legs"),) if len(rec.joints) > len(RECORD_JOINTS) else ())},
        "source": rec.source, "config": rec.config,
    }
    text = json.dumps(head, allow_nan=False, sort_keys=False)
    frames = ",\n  ".join(json.dumps(_frame_to_obj(f), allow_nan=False) for f in rec.frames)
    body = f"[\n  {frames}\n]" if rec.frames else "[]"
    return text[:-1] + ', "frames": ' + body + "}\n"


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a valid value")


def _numbers(name: str, obj: Any, field_name: str, count: int, where: str) -> tuple[float, ...]:
    if not isinstance(obj, list):
        raise NarrobError(f"{name}: {where}: {field_name} is not a list")
    if len(obj) != count:
        raise NarrobError(f"{name}: {where}: {field_name} has {len(obj)} values, expected {count}")
    out = []
    for v in obj:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise NarrobError(f"{name}: {where}: {field_name} holds {v!r}, not a finite number")
        out.append(float(v))
    return tuple(out)


def _time(name: str, obj: Any, where: str) -> datetime:
    if not isinstance(obj, str):
        raise NarrobError(f"{name}: {where}: AbsTime is missing or not a string")
    try:
        return datetime.fromisoformat(obj)
    except ValueError:
        raise NarrobError(f"{name}: {where}: AbsTime {obj!r} is not an ISO date and time") from None


def _parse_frame(name: str, obj: Any, index: int, mode: int) -> Frame:
    where = f"frame {index}"
    if not isinstance(obj, dict):
        raise NarrobError(f"{name}: {where}: not a JSON object")
    stamp = _time(name, obj.get("AbsTime"), where)
    if mode == 0:
        missing = [f for f, _ in GROUP_FIELDS if f not in obj]
        if missing:
            raise NarrobError(f"{name}: {where}: missing {', '.join(missing)}")
        legs = _numbers(name, obj["Legs"], "Legs", len(LEG_JOINTS), where) if "Legs" in obj else None
        left, right, head = (_numbers(name, obj[f], f, len(GROUPS[g]), where) for f, g in GROUP_FIELDS)
        return Mode0Frame(stamp, left, right, head, legs=legs)
    values = []
    for f in ERROR_FIELDS:
        if f not in obj:
            raise NarrobError(f"{name}: {where}: missing {f}")
        v = obj[f]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise NarrobError(f"{name}: {where}: {f} holds {v!r}, not a finite number")
        values.append(float(v))
    return Mode1Frame(stamp, *values)


def recording_from_json(text: str, name: str = "<recording>") -> Recording:
    """Parse a recording from its JSON text; ``name`` (a file name) prefixes every error.

    Accepts the full object or a bare JSON array of frames (mode guessed from the fields).
    """
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise NarrobError(f"{name}: line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except RecursionError:
        raise NarrobError(f"{name}: JSON nested too deeply to be a recording") from None
    except ValueError as exc:  # NaN / Infinity constants, an integer of thousands of digits
        raise NarrobError(f"{name}: {str(exc).split(';')[0][:120]}") from None
    mirror, source, mode = False, "", None
    config: dict = {}
    if isinstance(data, dict):
        if data.get("format") != FORMAT:
            raise NarrobError(f"{name}: not a gesture recording (format is {data.get('format')!r}, "
                              f"expected {FORMAT!r})")
        version = data.get("version")
        if isinstance(version, bool) or not isinstance(version, int) or version > VERSION or version < 1:
            raise NarrobError(f"{name}: unsupported recording version {version!r} (this reads {VERSION})")
        mode = data.get("mode", 0)
        if isinstance(mode, bool) or mode not in (0, 1):
            raise NarrobError(f"{name}: mode is {mode!r}, expected 0 or 1")
        if data.get("units", "rad") != "rad":
            raise NarrobError(f"{name}: units are {data.get('units')!r}, only 'rad' is read")
        order = data.get("joint_order")
        if order is not None and not isinstance(order, dict):
            raise NarrobError(f"{name}: joint_order is not a JSON object")
        if order is not None:
            for fld, group in GROUP_FIELDS + (("Legs", "Legs"),):
                if fld in order and (not isinstance(order[fld], list) or order[fld] != list(GROUPS[group])):
                    raise NarrobError(f"{name}: joint_order {fld} is {order[fld]}, expected {list(GROUPS[group])}")
        mirror = bool(data.get("mirror", False))
        source = str(data.get("source", ""))
        config = data.get("config", {}) or {}
        if not isinstance(config, dict):
            raise NarrobError(f"{name}: config is not a JSON object")
        frames_obj = data.get("frames")
        if not isinstance(frames_obj, list):
            raise NarrobError(f"{name}: 'frames' is missing or not a list")
    elif isinstance(data, list):
        frames_obj = data
    else:
        raise NarrobError(f"{name}: expected a JSON object or an array of frames")
    if mode is None:
        first = frames_obj[0] if frames_obj else {}
        mode = 1 if isinstance(first, dict) and ERROR_FIELDS[0] in first else 0
    frames = tuple(_parse_frame(name, obj, i, mode) for i, obj in enumerate(frames_obj))
    for i, frame in enumerate(frames):
        if (getattr(frame, "legs", None) is None) != (getattr(frames[0], "legs", None) is None):
            raise NarrobError(f"{name}: frame {i}: Legs in some frames and not in others")
    for i in range(1, len(frames)):
        if (frames[i].abs_time.utcoffset() is None) != (frames[0].abs_time.utcoffset() is None):
            raise NarrobError(f"{name}: frame {i}: AbsTime {frames[i].abs_time.isoformat()} mixes times with "
                              "and without a UTC offset")
        if frames[i].abs_time < frames[i - 1].abs_time:
            raise NarrobError(f"{name}: frame {i}: AbsTime goes back in time")
    return Recording(frames=frames, mode=mode, mirror=mirror, source=source, config=config)


def save_recording(rec: Recording, path: str | os.PathLike[str]) -> Path:
    """Write ``rec`` to ``path`` atomically; returns the path."""
    target = Path(path)
    try:
        atomic_write_text(target, recording_to_json(rec))
    except OSError as exc:
        raise NarrobError(f"{target}: cannot write the recording ({exc.strerror or exc})") from None
    return target


def load_recording(path: str | os.PathLike[str]) -> Recording:
    """Read a recording; a missing or damaged file raises NarrobError naming it and the fault."""
    target = Path(path)
    if not target.exists() and str(path) != "-":
        raise NarrobError(f"{target}: no such recording")
    # Bounded (``NARROB_MAX_RECORDING_BYTES``): /dev/zero or a huge file is one line, not all the memory.
    text = read_text(target, "recording")
    return recording_from_json(text, target.name)
