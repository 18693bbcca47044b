"""Skeleton sources: where frames come from, chosen by ``SCHEME:ARG``.

- ``nite:PATH``   the paper's Viewer stream: frames of 15 x 9 little-endian float64
  (1,080 bytes); PATH is a file, a named pipe or ``-`` (standard input).
- ``jsonl:PATH``  one JSON frame per line (the layout is in ``docs/mapping.md``).
- ``kinect2:PATH`` Kinect v2 CSV (25 joints, the LabanotationSuite layout).
- ``kinect1:PATH`` Kinect v1 SDK skeleton text (20 joints).
- ``demo:NAME``   a built-in synthetic performer (:mod:`narrob_agent.gestures.demo`);
  ``demo:NAME?duration_s=6&seed=2&fps=30&noise_m=0.006&spike_rate=0.01`` sets its options.

Every source converts to metres in the Kinect camera frame and yields
:class:`~narrob_agent.gestures.skeleton.SkeletonFrame`. Frames without a usable user are
skipped (or, with ``keep_untracked``, passed on marked so) and counted; a malformed line
raises :class:`~narrob_agent.errors.NarrobError` naming the file and line.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.skeleton import NITE_JOINTS, SkeletonFrame, part_valid, stack_frames

#: Bytes of one NiTE frame: 15 joints x 9 float64.
NITE_FRAME_BYTES = 15 * 9 * 8
#: Frame rate assumed for a NiTE *file* (a pipe is timed by arrival).
NITE_FILE_FPS = 30.0

#: Kinect v2's 25 joints, in the CSV order.
KINECT2_JOINTS = (
    "SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft", "AnkleLeft",
    "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder", "HandTipLeft",
    "ThumbLeft", "HandTipRight", "ThumbRight",
)
#: Kinect v1's 20 joints, in the SDK order.
KINECT1_JOINTS = (
    "HipCenter", "Spine", "ShoulderCenter", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft", "AnkleLeft",
    "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight",
)
# NiTE's HAND sits at the wrist end of the forearm and its FOOT at the ankle, so the
# forearm direction comes from elbow -> wrist, not from the hand's centre.
_NITE_FROM_KINECT2 = {
    "HEAD": "Head", "NECK": "Neck", "LEFT_SHOULDER": "ShoulderLeft", "RIGHT_SHOULDER": "ShoulderRight",
    "LEFT_ELBOW": "ElbowLeft", "RIGHT_ELBOW": "ElbowRight", "LEFT_HAND": "WristLeft",
    "RIGHT_HAND": "WristRight", "TORSO": "SpineMid", "LEFT_HIP": "HipLeft", "RIGHT_HIP": "HipRight",
    "LEFT_KNEE": "KneeLeft", "RIGHT_KNEE": "KneeRight", "LEFT_FOOT": "AnkleLeft", "RIGHT_FOOT": "AnkleRight",
}
_NITE_FROM_KINECT1 = dict(_NITE_FROM_KINECT2, NECK="ShoulderCenter", TORSO="Spine")
KINECT2_INDEX = np.array([KINECT2_JOINTS.index(_NITE_FROM_KINECT2[n]) for n in NITE_JOINTS])
KINECT1_INDEX = np.array([KINECT1_JOINTS.index(_NITE_FROM_KINECT1[n]) for n in NITE_JOINTS])
#: Kinect tracking state (0 not tracked, 1 inferred, 2 tracked) as a confidence.
_STATE_CONFIDENCE = np.array([0.0, 0.5, 1.0])

SCHEMES = ("nite", "jsonl", "kinect2", "kinect1", "demo")


class SkeletonSource:
    """An iterator of :class:`SkeletonFrame` with counts of what it read and dropped.

    Attributes (updated while iterating): ``frames_read`` (all frames, tracked or not),
    ``skipped`` (frames without a usable user), ``truncated_bytes`` (a partial binary frame
    at the end of a NiTE stream).
    """

    def __init__(self, spec: str, frames: Iterator[SkeletonFrame], keep_untracked: bool = False,
                 read_arrays=None):
        self.spec = spec
        self._frames = frames
        self._read_arrays = read_arrays
        self.keep_untracked = keep_untracked
        self.frames_read = 0
        self.skipped = 0
        self.truncated_bytes = 0

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """All the (remaining) frames at once, as :func:`~narrob_agent.gestures.skeleton.stack_frames`
        gives them: times (n,), positions (n, 15, 3), quaternions (n, 15, 4), both confidences.

        Files are parsed in one vectorised pass where the format allows (Kinect v2/v1 text);
        anything irregular is read line by line instead, with the same errors. Counts as iterating.
        """
        got = None
        if self._read_arrays is not None and self.frames_read == 0:
            try:
                got = self._read_arrays()
            except UnicodeDecodeError as exc:
                raise NarrobError(f"source {self.spec!r}: byte {exc.start}: not UTF-8 text") from None
            except OSError as exc:
                raise NarrobError(f"source {self.spec!r}: cannot read ({exc.strerror or exc})") from None
        if got is None:
            return stack_frames(self)
        tracked = part_valid(got[1], got[3]).all(-1)
        self.frames_read += len(tracked)
        self.skipped += int((~tracked).sum())
        self._frames = iter(())
        return got if self.keep_untracked else tuple(a[tracked] for a in got)

    def __iter__(self) -> Iterator[SkeletonFrame]:
        try:
            for frame in self._read():
                yield frame
        except UnicodeDecodeError as exc:
            raise NarrobError(f"source {self.spec!r}: byte {exc.start}: not UTF-8 text") from None
        except OSError as exc:
            raise NarrobError(f"source {self.spec!r}: cannot read ({exc.strerror or exc})") from None

    def _read(self) -> Iterator[SkeletonFrame]:
        for frame in self._frames:
            self.frames_read += 1
            if not frame.tracked:
                self.skipped += 1
                if not self.keep_untracked:
                    continue
            yield frame

    def summary(self) -> str:
        extra = f", {self.truncated_bytes} bytes of a truncated last frame" if self.truncated_bytes else ""
        return f"{self.spec}: {self.frames_read} frames, {self.skipped} without a tracked user{extra}"


def open_source(spec: str, keep_untracked: bool = False, **options) -> SkeletonSource:
    """Open a source by ``SCHEME:ARG`` (``"demo:wave"``, ``"kinect2:Ges01.csv"``, ``"nite:-"``).

    ``options`` go to the demo performer (``duration_s``, ``fps``, ``seed``, ``noise_m``).
    """
    scheme, sep, arg = spec.partition(":")
    if not sep or scheme not in SCHEMES or not arg:
        raise NarrobError(f"source {spec!r}: expected SCHEME:ARG with SCHEME one of {', '.join(SCHEMES)}")
    if scheme == "demo":
        from narrob_agent.gestures.demo import performer_frames

        name, _, query = arg.partition("?")
        return SkeletonSource(spec, performer_frames(name, **{**_demo_options(spec, query), **options}),
                              keep_untracked)
    if options:
        raise NarrobError(f"source {spec!r}: options {sorted(options)} only apply to demo: sources")
    if scheme == "nite":
        source = SkeletonSource(spec, iter(()), keep_untracked)
        source._frames = _nite_frames(arg, source)
        return source
    path = Path(arg)
    if not path.exists():
        raise NarrobError(f"source {spec!r}: no such file {arg}")
    reader = {"jsonl": _jsonl_frames, "kinect2": _kinect2_frames, "kinect1": _kinect1_frames}[scheme]
    fast = {"kinect2": _kinect2_arrays, "kinect1": _kinect1_arrays}.get(scheme)
    return SkeletonSource(spec, reader(path), keep_untracked,
                          read_arrays=None if fast is None else (lambda: fast(path)))


_DEMO_OPTIONS = {"duration_s": float, "fps": float, "seed": int, "noise_m": float, "spike_rate": float}


def _demo_options(spec: str, query: str) -> dict:
    """``demo:wave?duration_s=6&seed=2`` -> {"duration_s": 6.0, "seed": 2}."""
    out = {}
    for item in filter(None, query.split("&")):
        key, sep, value = item.partition("=")
        if key not in _DEMO_OPTIONS or not sep:
            raise NarrobError(f"source {spec!r}: option {item!r}; demo options are "
                              f"{', '.join(k + '=N' for k in _DEMO_OPTIONS)}")
        try:
            out[key] = _DEMO_OPTIONS[key](value)
        except ValueError:
            raise NarrobError(f"source {spec!r}: {key} must be a number, not {value!r}") from None
    return out


# ---------------------------------------------------------------------------------------
# NiTE binary stream


def nite_frame_from_bytes(data: bytes, t_s: float) -> SkeletonFrame:
    """Decode one 1,080-byte NiTE frame (millimetres) into a :class:`SkeletonFrame` (metres)."""
    values = np.frombuffer(data, dtype="<f8", count=15 * 9).reshape(15, 9)
    return SkeletonFrame(t_s, values[:, 0:3] / 1000.0, values[:, 3:7].copy(), values[:, 7].copy(),
                         values[:, 8].copy())


def nite_frame_to_bytes(frame: SkeletonFrame) -> bytes:
    """Encode a frame as the Viewer sends it (millimetres, little-endian float64)."""
    values = np.concatenate([frame.positions_m * 1000.0, frame.quaternions,
                             frame.position_confidence[:, None], frame.orientation_confidence[:, None]], 1)
    return values.astype("<f8").tobytes()


def _read_exact(handle, size: int) -> bytes:
    chunks, got = [], 0
    while got < size:
        chunk = handle.read(size - got)
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _nite_frames(arg: str, source: SkeletonSource) -> Iterator[SkeletonFrame]:
    if arg == "-":
        handle, timed_by_arrival, close = sys.stdin.buffer, True, False
    else:
        try:
            mode = os.stat(arg).st_mode
        except FileNotFoundError:
            raise NarrobError(f"source nite:{arg}: no such file or pipe") from None
        # A pipe carries a live stream (time it by arrival); a file is a recording at 30 fps.
        timed_by_arrival = stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode)
        handle, close = open(arg, "rb", buffering=0 if timed_by_arrival else io.DEFAULT_BUFFER_SIZE), True
    try:
        index, start = 0, None
        while True:
            data = _read_exact(handle, NITE_FRAME_BYTES)
            if len(data) < NITE_FRAME_BYTES:
                source.truncated_bytes = len(data)
                if data:
                    print(f"warning: nite:{arg}: stream ended inside a frame ({len(data)} of "
                          f"{NITE_FRAME_BYTES} bytes after frame {index}); dropped it", file=sys.stderr)
                return
            if timed_by_arrival:
                now = time.monotonic()
                start = now if start is None else start
                t_s = now - start
            else:
                t_s = index / NITE_FILE_FPS
            index += 1
            yield nite_frame_from_bytes(data, t_s)
    finally:
        if close:
            handle.close()


# ---------------------------------------------------------------------------------------
# JSON lines


def _json_array(name: str, obj, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.array(obj, dtype=float)
    except (TypeError, ValueError):
        raise NarrobError(f"{where}: {name} is not an array of numbers") from None
    if arr.shape != shape:
        raise NarrobError(f"{where}: {name} has shape {arr.shape}, expected {shape}")
    return arr


def frame_to_json(frame: SkeletonFrame) -> str:
    """One line of the ``jsonl:`` format (NaN written as null)."""
    def clean(a):
        return [[None if not math.isfinite(v) else round(float(v), 6) for v in row] for row in a] if a.ndim == 2 \
            else [None if not math.isfinite(v) else round(float(v), 6) for v in a]
    return json.dumps({"t_s": frame.t_s, "positions_m": clean(frame.positions_m),
                       "quaternions": clean(frame.quaternions),
                       "position_confidence": clean(frame.position_confidence),
                       "orientation_confidence": clean(frame.orientation_confidence)})


def _jsonl_frames(path: Path) -> Iterator[SkeletonFrame]:
    with open(path, encoding="utf-8") as handle:
        for lineno, line in enumerate(handle, 1):
            if not line.strip():
                continue
            where = f"{path.name}: line {lineno}"
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise NarrobError(f"{where} column {exc.colno}: {exc.msg}") from None
            except RecursionError:
                raise NarrobError(f"{where}: JSON nested too deeply") from None
            if not isinstance(obj, dict):
                raise NarrobError(f"{where}: a frame must be a JSON object")
            t = obj.get("t_s")
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
                raise NarrobError(f"{where}: t_s is missing or not a number")
            if "positions_m" in obj:
                raw = obj["positions_m"]
            elif "joints" in obj and isinstance(obj["joints"], dict):
                raw = [obj["joints"].get(n, [None, None, None]) for n in NITE_JOINTS]
            else:
                raise NarrobError(f"{where}: needs positions_m (15 x [x, y, z]) or joints {{NAME: [x, y, z]}}")
            raw = [[np.nan if v is None else v for v in row] if isinstance(row, list) else row for row in raw] \
                if isinstance(raw, list) else raw
            pos = _json_array("positions_m", raw, (15, 3), where)
            quat = _json_array("quaternions", obj["quaternions"], (15, 4), where) if "quaternions" in obj else None
            raw_conf = obj.get("position_confidence")
            if isinstance(raw_conf, list):  # null: a joint without a confidence counts as untracked
                raw_conf = [np.nan if v is None else v for v in raw_conf]
            conf = _json_array("position_confidence", raw_conf, (15,), where) \
                if "position_confidence" in obj else None
            oconf = _json_array("orientation_confidence", obj["orientation_confidence"], (15,), where) \
                if "orientation_confidence" in obj else None
            yield SkeletonFrame.from_positions(float(t), pos, conf, quat, oconf)


# ---------------------------------------------------------------------------------------
# Kinect v2 CSV and Kinect v1 text


def _number_rows(path: Path, sep: str | None, counts: tuple[int, ...]):
    """(line number, values) of each data line; ``counts`` are the accepted numbers of values.

    A first line that is not numbers (a header of column names) is skipped.
    """
    with open(path, encoding="utf-8") as handle:
        for lineno, line in enumerate(handle, 1):
            text = line.strip()
            if not text:
                continue
            fields = [f.strip() for f in (text.split(sep) if sep else text.split())]
            if sep and fields and fields[-1] == "":
                fields = fields[:-1]          # the trailing comma of the LabanotationSuite files
            if lineno == 1 and fields and not _is_float(fields[0]) and any(c.isalpha() for c in fields[0]):
                continue                      # a header line
            if len(fields) not in counts:
                expected = " or ".join(str(c) for c in counts)
                raise NarrobError(f"{path.name}: line {lineno}: {len(fields)} values, expected {expected}")
            try:
                yield lineno, np.array([float(f) for f in fields])
            except ValueError:
                bad = next(i for i, f in enumerate(fields) if not _is_float(f))
                raise NarrobError(f"{path.name}: line {lineno}: value {bad + 1} ({fields[bad]!r}) "
                                  "is not a number") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _state_conf(states: np.ndarray) -> np.ndarray:
    """A joint's fourth value as a confidence: a tracking state 0, 1, 2 (not tracked,
    inferred, tracked) gives 0, 0.5, 1; a fractional value is a confidence already (some
    Kinect v1 exports write one) and is kept, within [0, 1]."""
    values = np.nan_to_num(np.asarray(states, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)
    whole = values == np.round(values)
    idx = np.clip(values.round(), 0, 2).astype(int)
    return np.where(whole, _STATE_CONFIDENCE[idx], np.clip(values, 0.0, 1.0))


def _kinect_frames(path: Path, sep: str | None, joints: int, index: np.ndarray, tick_s: float):
    # Each joint is x, y, z and a tracking state; files with x, y, z only are read as tracked.
    first = None
    for lineno, row in _number_rows(path, sep, (1 + joints * 4, 1 + joints * 3)):
        if not math.isfinite(row[0]):
            raise NarrobError(f"{path.name}: line {lineno}: timestamp {float(row[0])!r} is not a finite number")
        first = row[0] if first is None else first
        width = 4 if len(row) == 1 + joints * 4 else 3
        values = row[1:].reshape(joints, width)
        conf = _state_conf(values[index, 3]) if width == 4 else np.ones(15)
        yield SkeletonFrame.from_positions((row[0] - first) * tick_s, values[index, :3], conf)


def _kinect2_frames(path: Path) -> Iterator[SkeletonFrame]:
    return _kinect_frames(path, ",", 25, KINECT2_INDEX, 1e-7)      # 100-ns ticks


def _kinect1_frames(path: Path) -> Iterator[SkeletonFrame]:
    return _kinect_frames(path, None, 20, KINECT1_INDEX, 1e-3)      # milliseconds


def _kinect_arrays(path: Path, sep: str | None, joints: int, index: np.ndarray, tick_s: float):
    """:func:`_kinect_frames` for a whole regular file at once, or None when it is not regular
    (mixed widths, a value that is not a number, a non-finite time): the line-by-line
    reader then gives the answer or the error, naming the line."""
    raw = path.read_text(encoding="utf-8").splitlines()
    if raw and raw[0].strip():
        first_field = (raw[0].split(sep) if sep else raw[0].split())[0].strip()
        if not _is_float(first_field) and any(c.isalpha() for c in first_field):
            raw = raw[1:]                     # a header line (only ever the file's first line)
    lines = [line.strip() for line in raw if line.strip()]
    if not lines:
        return None
    if sep:  # the trailing comma of the LabanotationSuite files
        lines = [line[:-1] if line.endswith(sep) else line for line in lines]
        counts = {line.count(sep) + 1 for line in lines}
        text = sep.join(lines)
    else:
        counts = {len(line.split()) for line in lines}
        text = " ".join(lines)
    if len(counts) != 1:
        return None
    width = counts.pop()
    if width not in (1 + joints * 4, 1 + joints * 3):
        return None
    try:
        values = np.fromstring(text, sep=sep or " ")
    except ValueError:
        return None
    if values.size != len(lines) * width:
        return None
    rows = values.reshape(len(lines), width)
    if not np.isfinite(rows[:, 0]).all():
        return None
    per = 4 if width == 1 + joints * 4 else 3
    table = rows[:, 1:].reshape(len(rows), joints, per)
    n = len(rows)
    times = (rows[:, 0] - rows[0, 0]) * tick_s
    pos = table[:, index, :3].copy()
    conf = _state_conf(table[:, index, 3]) if per == 4 else np.ones((n, 15))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 15, 1))
    return times, pos, quat, conf, np.zeros((n, 15))


def _kinect2_arrays(path: Path):
    return _kinect_arrays(path, ",", 25, KINECT2_INDEX, 1e-7)


def _kinect1_arrays(path: Path):
    return _kinect_arrays(path, None, 20, KINECT1_INDEX, 1e-3)


def read_kinect2_array(path: str | os.PathLike[str]):
    """The whole Kinect v2 file at once: times (n,), positions (n, 15, 3), confidence (n, 15)."""
    frames = list(_kinect2_frames(Path(path)))
    return (np.array([f.t_s for f in frames]), np.stack([f.positions_m for f in frames]),
            np.stack([f.position_confidence for f in frames]))
