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

import contextlib
import io
import json
import math
import mmap
import os
import stat
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from narrob_agent import fileio
from narrob_agent.errors import NarrobError
from narrob_agent.gestures.skeleton import NITE_JOINTS, PART_JOINTS, SkeletonFrame, part_valid, stack_frames
from narrob_agent.gestures.textnum import delimited_columns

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
#: The joints that decide whether a frame is tracked (always read).
_PART_JOINTS = frozenset(int(j) for js in PART_JOINTS.values() for j in js)
#: Kinect tracking state (0 not tracked, 1 inferred, 2 tracked) as a confidence.
_STATE_CONFIDENCE = np.array([0.0, 0.5, 1.0])

SCHEMES = ("nite", "jsonl", "kinect2", "kinect1", "demo")


class SkeletonSource:
    """An iterator of :class:`SkeletonFrame` with counts of what it read and dropped.

    Attributes (updated while iterating): ``frames_read`` (all frames, tracked or not),
    ``skipped`` (frames without a usable user), ``truncated_bytes`` (a partial binary frame
    at the end of a NiTE stream), ``part_validity`` (the (n, 3)
    :func:`~narrob_agent.gestures.skeleton.part_valid` of the frames :meth:`arrays` last gave
    from a file read whole, else None), ``timeline`` (the timestamp checks: the unit taken and what
    was repaired), ``live`` (a pipe or device: frames arrive while the source is read).
    Notes (the time unit taken, timestamps repaired) go to ``report`` (default: standard error).
    """

    def __init__(self, spec: str, frames: Iterator[SkeletonFrame], keep_untracked: bool = False,
                 read_arrays=None, timeline: Timeline | None = None, live: bool = False):
        self.spec = spec
        self._frames = frames
        self._read_arrays = read_arrays
        self.keep_untracked = keep_untracked
        self.timeline = timeline
        self.live = live
        self.frames_read = 0
        self.skipped = 0
        self.truncated_bytes = 0
        self.part_validity: np.ndarray | None = None
        self.report = _note

    def arrays(self, joints: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                                   np.ndarray]:
        """All the (remaining) frames at once, as :func:`~narrob_agent.gestures.skeleton.stack_frames`
        gives them: times (n,), positions (n, 15, 3), quaternions (n, 15, 4), both confidences.

        Files are parsed in one vectorised pass where the format allows (Kinect v2/v1 text);
        anything irregular is read line by line instead, with the same errors. Counts as iterating.
        ``joints`` (NiTE indices) are the joints the caller uses: those always include every
        joint of :data:`~narrob_agent.gestures.skeleton.PART_JOINTS` (which decide whether a frame
        is tracked); a text file's other joints may be left unread (NaN, confidence 0), their
        columns checked only to hold the bytes of numbers.
        """
        got = None
        self.part_validity = None
        if self._read_arrays is not None and self.frames_read == 0:
            try:
                got = self._read_arrays(None if joints is None else sorted(set(joints) | _PART_JOINTS))
            except OSError as exc:
                raise NarrobError(f"source {self.spec!r}: cannot read ({exc.strerror or exc})") from None
        if got is None:
            return stack_frames(self)
        self._frames = iter(())
        if self.timeline is not None:
            times, keep = self.timeline.run(got[0])
            got = (times,) + tuple(a[keep] for a in got[1:]) if not keep.all() else (times,) + tuple(got[1:])
            self._say_repairs()
        validity = part_valid(got[1], got[3])
        tracked: np.ndarray = np.asarray(validity.all(-1))
        self.frames_read += len(tracked) + (self.timeline.dropped if self.timeline is not None else 0)
        self.skipped += int((~tracked).sum())
        if self.keep_untracked:
            self.part_validity = validity
            return got
        self.part_validity = validity[tracked]
        return tuple(a[tracked] for a in got)

    def __iter__(self) -> Iterator[SkeletonFrame]:
        try:
            yield from self._read()
        except UnicodeDecodeError as exc:
            raise NarrobError(f"source {self.spec!r}: byte {exc.start}: not UTF-8 text") from None
        except OSError as exc:
            raise NarrobError(f"source {self.spec!r}: cannot read ({exc.strerror or exc})") from None

    def _read(self) -> Iterator[SkeletonFrame]:
        frames = self._frames if self.timeline is None else self.timeline.frames(self._frames, self)
        for frame in frames:
            self.frames_read += 1
            if not frame.tracked:
                self.skipped += 1
                if not self.keep_untracked:
                    continue
            yield frame
        if self.timeline is not None:
            self.frames_read += self.timeline.dropped
        self._say_repairs()

    def _say_repairs(self) -> None:
        if self.timeline is not None and self.timeline.repairs():
            self.report(f"{self.spec}: timestamps {self.timeline.repairs()}")

    def summary(self) -> str:
        extra = f", {self.truncated_bytes} bytes of a truncated last frame" if self.truncated_bytes else ""
        unit = ""
        if self.timeline is not None:
            if self.timeline.unit and not self.timeline.retimed_all:
                unit = f" (timestamps in {_UNIT_NAMES[self.timeline.unit]})"
            if self.timeline.repairs():
                extra += f"; timestamps {self.timeline.repairs()}"
        return f"{self.spec}: {self.frames_read} frames{unit}, {self.skipped} without a tracked user{extra}"


def _note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


# ---------------------------------------------------------------------------------------
# Timestamps: the unit, and repairs


#: Time units a source's timestamps may be in (``?time_unit=``), in seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "100ns": 1e-7}
#: The unit each format is documented to use (taken when ``?time_unit=`` says so).
DEFAULT_TIME_UNIT = {"jsonl": "s", "kinect2": "100ns", "kinect1": "ms"}
#: The frame rate a skeleton sensor runs at (Kinect v1 and v2: 30 frames/s).
SENSOR_FPS = 30.0
#: Frame rates a skeleton stream can plausibly have; outside them no unit is believed.
PLAUSIBLE_FPS = (0.5, 2000.0)
#: Frames looked at to decide the unit (a third of a second at 30 frames/s).
DECIDE_FRAMES = 11
#: A step back of more than this (s), or forward of more than :data:`MAX_GAP_S`, is a clock
#: jump (a restarted clock, two takes joined, a broken value): the frames after it continue
#: one frame interval later. Smaller steps back, and repeats, are frames out of order: dropped.
CLOCK_BACK_S = 1.0
#: The longest gap in a recording kept as a gap (s); the modes never simulate more than
#: half a second for one frame however long the gap (see ``narrob_agent.gestures.modes``).
MAX_GAP_S = 3600.0


class Timeline:
    """Checks a source's timestamps: decides their unit, makes them seconds from the first
    frame, drops frames out of order and closes clock jumps; the same in one pass over an
    array (:meth:`run`) and frame by frame (:meth:`frames`)."""

    def __init__(self, spec: str, unit: str | None):
        self.spec = spec
        self.unit = unit                 # None: decide from the median frame interval
        self.scale = TIME_UNITS[unit] if unit else None
        self.step_s = 1.0 / SENSOR_FPS    # the nominal frame interval, once decided
        self.retimed_all = False
        self.dropped = 0
        self.jumps = 0
        self.note: str | None = None
        self._say = _note

    def _decide(self, raw: np.ndarray) -> None:
        with np.errstate(all="ignore"):
            steps = np.diff(raw[:DECIDE_FRAMES])
        positive = steps[np.isfinite(steps) & (steps > 0)]
        if len(steps) and len(positive) * 2 < len(steps):
            self.retimed_all = True
            self.scale = self.scale or 1.0
            return
        if not len(positive):
            self.scale = self.scale or 1.0
            return
        median = _median(positive)
        if self.scale is None:
            self.unit = min(TIME_UNITS, key=lambda u: abs(math.log(median * TIME_UNITS[u] * SENSOR_FPS)))
            self.scale = TIME_UNITS[self.unit]
            fps = 1.0 / (median * self.scale)
            if not PLAUSIBLE_FPS[0] <= fps <= PLAUSIBLE_FPS[1]:
                raise NarrobError(f"source {self.spec!r}: timestamps step by {median:g} a frame: no time unit "
                                  f"gives a frame rate of {PLAUSIBLE_FPS[0]:g} to {PLAUSIBLE_FPS[1]:g} frames/s; "
                                  f"give ?time_unit= ({', '.join(TIME_UNITS)})")
            # Said when it is not the format's documented unit (MSRC-12's microseconds in
            # Kinect v1 text); the summary always names it.
            scheme = self.spec.partition(":")[0]
            if self.unit != DEFAULT_TIME_UNIT.get(scheme):
                self.note = (f"{self.spec}: timestamps taken as {_UNIT_NAMES[self.unit]} (median frame interval "
                             f"{median:g}, {fps:.1f} frames/s), not {_UNIT_NAMES[DEFAULT_TIME_UNIT[scheme]]}; "
                             "give ?time_unit= to choose")
        step = median * self.scale
        self.step_s = step if 0 < step <= CLOCK_BACK_S else 1.0 / SENSOR_FPS

    def _step(self, raw_step: float) -> tuple[float, bool]:
        step = raw_step * (self.scale or 1.0)
        if not (-CLOCK_BACK_S <= step <= MAX_GAP_S):   # also NaN and inf (an overflowing difference)
            return self.step_s, True
        return step, False

    def run(self, raw_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Seconds from the first frame (of the frames kept) and which frames are kept."""
        raw = np.asarray(raw_times, dtype=float)
        n = len(raw)
        self._decide(raw)
        if self.note:
            self._say(self.note)
        if self.retimed_all:
            return np.arange(n) / SENSOR_FPS, np.ones(n, bool)
        if n == 0:
            return raw.copy(), np.ones(0, bool)
        with np.errstate(all="ignore"):
            steps = np.diff(raw) * self.scale
        jump = ~((steps >= -CLOCK_BACK_S) & (steps <= MAX_GAP_S))
        self.jumps = int(jump.sum())
        t = np.concatenate([[0.0], np.cumsum(np.where(jump, self.step_s, steps))])
        keep = np.ones(n, bool)
        keep[1:] = t[1:] > np.maximum.accumulate(t)[:-1]
        self.dropped = int(n - keep.sum())
        return t[keep], keep

    def frames(self, frames: Iterator[SkeletonFrame], source: SkeletonSource) -> Iterator[SkeletonFrame]:
        """The same as :meth:`run`, frame by frame (the first :data:`DECIDE_FRAMES` are read
        before the first is given, to decide the unit)."""
        self._say = source.report
        it = iter(frames)
        head = []
        for frame in it:
            head.append(frame)
            if len(head) >= DECIDE_FRAMES:
                break
        self._decide(np.array([f.t_s for f in head]))
        if self.note:
            self._say(self.note)
        t = latest = 0.0
        prev_raw = None
        index = 0
        for frame in _chain(head, it):
            if self.retimed_all:
                t = index / SENSOR_FPS
            elif prev_raw is not None:
                with np.errstate(all="ignore"):
                    step, jumped = self._step(float(np.float64(frame.t_s) - np.float64(prev_raw)))
                self.jumps += jumped
                t = t + step
            prev_raw = frame.t_s
            index += 1
            if index > 1 and not self.retimed_all and not t > latest:
                self.dropped += 1
                continue
            latest = max(latest, t)
            yield SkeletonFrame(t, frame.positions_m, frame.quaternions, frame.position_confidence,
                                frame.orientation_confidence)

    def repairs(self) -> str:
        """What was repaired, in words ("" for nothing)."""
        if self.retimed_all:
            return f"do not advance; frames re-timed at {SENSOR_FPS:g} frames/s"
        done = []
        if self.dropped:
            done.append(f"{self.dropped} frame{'s' if self.dropped != 1 else ''} dropped (time repeated or "
                        "went back)")
        if self.jumps:
            done.append(f"{self.jumps} clock jump{'s' if self.jumps != 1 else ''} closed (more than "
                        f"{CLOCK_BACK_S:g} s back or {MAX_GAP_S:g} s ahead)")
        return "repaired: " + ", ".join(done) if done else ""


_UNIT_NAMES = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "100ns": "100-ns ticks"}


def _median(values: np.ndarray) -> float:
    """``np.median`` of a non-empty array without NaN, as it computes it (the middle value,
    or the mean of the two middle ones), without the import of ``numpy.ma`` that it makes:
    a hundredth of a second of every ``narrob map``."""
    half = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, half)[half])
    low, high = np.partition(values, [half - 1, half])[half - 1:half + 1]
    return float((low + high) / 2)


def _chain(head: list, rest: Iterator) -> Iterator:
    yield from head
    yield from rest


def open_source(spec: str, keep_untracked: bool = False, **options) -> SkeletonSource:
    """Open a source by ``SCHEME:ARG`` (``"demo:wave"``, ``"kinect2:Ges01.csv"``, ``"nite:-"``).

    ``options`` go to the demo performer (``duration_s``, ``fps``, ``seed``, ``noise_m``).
    Sources with timestamps (``jsonl``, ``kinect2``, ``kinect1``) take ``?time_unit=`` (``s``,
    ``ms``, ``us``, ``100ns`` or ``auto``, the default: decided from the median frame interval).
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
    query = ""
    if "?" in arg and not os.path.exists(arg):
        arg, _, query = arg.partition("?")
    unit = _time_unit(spec, scheme, query)
    if scheme == "nite":
        live = arg == "-" or fileio.is_stream(arg)
        source = SkeletonSource(spec, iter(()), keep_untracked, live=live)
        source._frames = _nite_frames(arg, source)
        return source
    if arg == "-":
        raise NarrobError(f"source {spec!r}: only nite: reads standard input; give a file or a named pipe")
    path = Path(arg)
    if not path.exists():
        raise NarrobError(f"source {spec!r}: no such file {arg}")
    if path.is_dir():
        raise NarrobError(f"source {spec!r}: cannot read {arg} (a folder, not a file)")
    live = fileio.is_stream(path)
    reader = {"jsonl": _jsonl_frames, "kinect2": _kinect2_frames, "kinect1": _kinect1_frames}[scheme]
    fast = {"kinect2": _kinect2_arrays, "kinect1": _kinect1_arrays}.get(scheme)
    if live or fast is None or path.stat().st_size > fileio.limit("skeleton"):
        fast = None  # a stream (or a file too big to hold) is read frame by frame
    return SkeletonSource(spec, reader(path), keep_untracked,
                          read_arrays=None if fast is None else (lambda joints: fast(path, joints)),
                          timeline=Timeline(spec, unit), live=live)


def _time_unit(spec: str, scheme: str, query: str) -> str | None:
    unit = None
    for item in filter(None, query.split("&")):
        key, eq, value = item.partition("=")
        if key != "time_unit" or not eq or (value not in TIME_UNITS and value != "auto"):
            raise NarrobError(f"source {spec!r}: option {item!r}; sources with timestamps take "
                              f"time_unit={'|'.join(TIME_UNITS)}|auto")
        if scheme == "nite":
            raise NarrobError(f"source {spec!r}: nite: frames carry no timestamps (a file is read at "
                              f"{NITE_FILE_FPS:g} frames/s, a pipe timed by arrival); no time_unit")
        unit = None if value == "auto" else value
    return unit


_DEMO_OPTIONS = {"duration_s": float, "fps": float, "seed": int, "noise_m": float, "spike_rate": float}


def _demo_options(spec: str, query: str) -> dict:
    """``demo:wave?duration_s=6&seed=2`` -> {"duration_s": 6.0, "seed": 2}."""
    out = {}
    for item in filter(None, query.split("&")):
        key, sep, value = item.partition("=")
        if key not in _DEMO_OPTIONS or not sep:
            raise NarrobError(f"source {spec!r}: option {item!r}; demo options are "
                              f"{', '.join(k + '=N' for k in _DEMO_OPTIONS)}")
        if len(value) > 40:
            raise NarrobError(f"source {spec!r}: {key} value of {len(value)} characters is not a number")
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
        handle, timed_by_arrival, close = fileio.stdin_binary(), True, False
    else:
        try:
            mode = os.stat(arg).st_mode
        except FileNotFoundError:
            raise NarrobError(f"source nite:{arg}: no such file or pipe") from None
        if stat.S_ISDIR(mode):
            raise NarrobError(f"source nite:{arg}: cannot read (a folder, not a file or pipe)")
        # A pipe carries a live stream (time it by arrival); a file is a recording at 30 fps.
        timed_by_arrival = stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode)
        # closed in the finally below (the generator may be left early)
        handle = open(arg, "rb", buffering=0 if timed_by_arrival else io.DEFAULT_BUFFER_SIZE)  # noqa: SIM115
        close = True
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
    """Frames of a JSON-lines file or stream; ``t_s`` as written (the source's timeline makes it
    seconds from the first frame)."""
    with open(path, "rb") as handle:
        for lineno, line in fileio.bounded_lines(handle, path.name):
            if not line.strip():
                continue
            where = f"{path.name}: line {lineno}"
            try:
                obj = json.loads(line, parse_constant=_no_constant)
            except json.JSONDecodeError as exc:
                raise NarrobError(f"{where} column {exc.colno}: {exc.msg}") from None
            except RecursionError:
                raise NarrobError(f"{where}: JSON nested too deeply") from None
            except ValueError as exc:  # NaN/Infinity, an integer of thousands of digits
                raise NarrobError(f"{where}: {_short(exc)}") from None
            if not isinstance(obj, dict):
                raise NarrobError(f"{where}: a frame must be a JSON object")
            t = obj.get("t_s")
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
                raise NarrobError(f"{where}: t_s is missing or not a finite number")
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


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def _short(exc: Exception) -> str:
    text = str(exc).split(";")[0]
    return text if len(text) < 120 else text[:117] + "..."


# ---------------------------------------------------------------------------------------
# Kinect v2 CSV and Kinect v1 text


def _number_rows(path: Path, sep: str | None, counts: tuple[int, ...]):
    """(line number, values) of each data line; ``counts`` are the accepted numbers of values.

    A first line of column names (not numbers, but as many fields as a frame) is a header and
    skipped; any other line that is not numbers is an error naming it.
    """
    with open(path, "rb") as handle:
        for lineno, line in fileio.bounded_lines(handle, path.name):
            text = line.strip()
            if not text:
                continue
            fields = [f.strip() for f in (text.split(sep) if sep else text.split())]
            if sep and fields and fields[-1] == "":
                fields = fields[:-1]          # the trailing comma of the LabanotationSuite files
            if lineno == 1 and _is_header(fields, counts):
                continue
            if len(fields) not in counts:
                expected = " or ".join(str(c) for c in counts)
                raise NarrobError(f"{path.name}: line {lineno}: {len(fields)} values, expected {expected}")
            try:
                yield lineno, np.array([float(f) for f in fields])
            except ValueError:
                bad = next(i for i, f in enumerate(fields) if not _is_float(f))
                shown = fields[bad] if len(fields[bad]) <= 40 else fields[bad][:37] + "..."
                raise NarrobError(f"{path.name}: line {lineno}: value {bad + 1} ({shown!r}) "
                                  "is not a number") from None


def _is_header(fields: list[str], counts: tuple[int, ...]) -> bool:
    """A header line: as many fields as a frame, the first a name (not a number)."""
    return (len(fields) in counts and bool(fields) and not _is_float(fields[0])
            and any(c.isalpha() for c in fields[0]))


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
    raw = np.asarray(states, dtype=float)
    if ((raw == 2) | (raw == 1) | (raw == 0)).all():  # the usual file: states only
        return raw * 0.5
    values = np.nan_to_num(raw, nan=0.0, posinf=0.0, neginf=0.0)
    whole = values == np.round(values)
    idx = np.clip(values.round(), 0, 2).astype(int)
    return np.where(whole, _STATE_CONFIDENCE[idx], np.clip(values, 0.0, 1.0))


def _kinect_frames(path: Path, sep: str | None, joints: int, index: np.ndarray):
    # Each joint is x, y, z and a tracking state; files with x, y, z only are read as tracked.
    # Times stay in the file's unit: the source's timeline decides it and makes them seconds.
    for lineno, row in _number_rows(path, sep, (1 + joints * 4, 1 + joints * 3)):
        if not math.isfinite(row[0]):
            raise NarrobError(f"{path.name}: line {lineno}: timestamp {float(row[0])!r} is not a finite number")
        width = 4 if len(row) == 1 + joints * 4 else 3
        values = row[1:].reshape(joints, width)
        conf = _state_conf(values[index, 3]) if width == 4 else np.ones(15)
        yield SkeletonFrame.from_positions(row[0], values[index, :3], conf)


def _kinect2_frames(path: Path) -> Iterator[SkeletonFrame]:
    return _kinect_frames(path, ",", 25, KINECT2_INDEX)


def _kinect1_frames(path: Path) -> Iterator[SkeletonFrame]:
    return _kinect_frames(path, None, 20, KINECT1_INDEX)


#: Bytes a file of numbers holds (with nan and inf); anything else sends it line by line.
_NUMBER_BYTES = b"0123456789.-+eE,; \t\r\nnaifNAIFtyTY"


def _kinect_arrays(path: Path, sep: str | None, joints: int, index: np.ndarray, wanted: list[int] | None = None):
    """:func:`_kinect_frames` for a whole regular file at once, or None when it is not regular
    (mixed widths, a value that is not a number, a non-finite time, not UTF-8): the
    line-by-line reader then gives the answer or the error, naming the line.

    Only the columns of the ``wanted`` NiTE joints (None: all 15) are converted (by
    :mod:`~narrob_agent.gestures.textnum` for the usual regular file, else numpy's C parser);
    the others are checked to hold only the bytes of numbers, and the joints not wanted are
    NaN with confidence 0.
    """
    picked = np.arange(15) if wanted is None else np.asarray(wanted, dtype=np.intp)
    index = index[picked]
    data = _file_bytes(path)
    # Where the numbers start (after a byte order mark, a header): an offset, not a copy.
    start = 3 if data[:3] == b"\xef\xbb\xbf" else 0
    counts_ok = (1 + joints * 4, 1 + joints * 3)
    first_end = data.find(b"\n", start)
    first = data[start:first_end if first_end >= 0 else len(data)]
    if first.strip() and first.translate(None, _NUMBER_BYTES):
        try:
            fields = [f.strip() for f in (first.decode().split(sep) if sep else first.decode().split())]
        except UnicodeDecodeError:
            return None
        if sep and fields and fields[-1] == "":
            fields = fields[:-1]
        if not _is_header(fields, counts_ok):
            return None
        start = first_end + 1 if first_end >= 0 else len(data)   # a header (only ever the first line)
    k = len(picked)
    # Joints 0..k-1 (the pipeline's are 0..8) lead the positions: the number reader leaves
    # room after them, and the positions are a view of its rows (no 40 MB copy).
    leading = bool(np.array_equal(picked, np.arange(k)))
    rows = _regular_rows(data, start, sep, joints, index, pad=leading)
    if rows is None:
        rows = _loadtxt_rows(data[start:], sep, joints, index)
    # Columns: the joints' tracking states (if the file has them), the time, their x y z
    # (then NaN up to 15 joints, when padded).
    states_in = rows is not None and rows.shape[1] in (k + 46, 1 + 4 * k)
    ns = k if states_in else 0
    if rows is None or not len(rows) or not np.isfinite(rows[:, ns]).all():
        return None
    n = len(rows)
    times = rows[:, ns].copy()
    states = _state_conf(rows[:, :ns]) if ns else np.ones((n, k))
    if rows.shape[1] == ns + 46:    # the positions as they are laid out in the rows
        pos = rows[:, ns + 1:].reshape(n, 15, 3)
        conf = states if k == 15 else np.concatenate([states, np.zeros((n, 15 - k))], 1)
    else:
        read = rows[:, ns + 1:].reshape(n, k, 3)
        # Each value written once: the joints read from the file, NaN (confidence 0) for the others.
        pos, conf = np.empty((n, 15, 3)), np.empty((n, 15))
        lead = int(picked[0])
        # A run of joints (the pipeline's are 0..8) is one slice: many times quicker than a gather.
        if np.array_equal(picked, np.arange(lead, lead + k)):
            pos[:, lead:lead + k], conf[:, lead:lead + k] = read, states
            pos[:, :lead], conf[:, :lead] = np.nan, 0.0
            pos[:, lead + k:], conf[:, lead + k:] = np.nan, 0.0
        else:
            others = np.setdiff1d(np.arange(15), picked)
            pos[:, picked], conf[:, picked] = read, states
            pos[:, others], conf[:, others] = np.nan, 0.0
    # No orientations in these files: identity, confidence 0 (read-only views, not 100 MB of copies).
    quat = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), (n, 15, 4))
    return times, pos, quat, conf, np.broadcast_to(0.0, (n, 15))


#: Files at least this big are mapped into memory rather than read.
_MAP_BYTES = 1 << 20


def _file_bytes(path: Path) -> bytes | mmap.mmap:
    """A regular file's bytes: a big one mapped read-only as it is when opened (the page
    cache's own pages: a read would copy 75 MB into fresh memory, a page fault every 4 kB, a
    tenth of a second on a virtual machine; what is appended later is not read, and a file
    another program cuts shorter meanwhile ends the process with a bus error), a small one in
    one read of its size (fileio's bounded reader gathers chunks and joins them: a second
    copy); a small file that grew past its size is read that way."""
    with open(path, "rb", buffering=0) as handle:
        size = os.fstat(handle.fileno()).st_size
        if _MAP_BYTES <= size <= fileio.limit("skeleton"):
            with contextlib.suppress(OSError, ValueError):   # a file system that cannot map: read it
                return mmap.mmap(handle.fileno(), size, access=mmap.ACCESS_READ)
        data = handle.read(size + 1) if size <= fileio.limit("skeleton") else b""
    return data if 0 < len(data) <= size else fileio.read_bytes(path, "skeleton", path.name)


def _columns(joints: int, index: np.ndarray, width: int) -> list[int] | None:
    """The columns of a line of ``width`` values that are read, in the order the rows hold
    them: the ``index`` joints' tracking states (if the file has them), the time, their
    x y z (None: not a frame)."""
    if width not in (1 + joints * 4, 1 + joints * 3):
        return None
    per = 4 if width == 1 + joints * 4 else 3
    states = [1 + int(k) * per + 3 for k in index] if per == 4 else []
    return states + [0] + [1 + int(k) * per + c for k in index for c in range(3)]


def _regular_rows(data: bytes | mmap.mmap, start: int, sep: str | None, joints: int,
                  index: np.ndarray, pad: bool = False) -> np.ndarray | None:
    """The used columns of the lines from ``data[start]`` on when every line has the same
    fields, one separator between them (a comma, or for whitespace one space):
    :func:`~narrob_agent.gestures.textnum.delimited_columns`, the quick path; None for anything else.
    With ``pad`` the rows go on with NaN up to x y z for all 15 joints."""
    cut = b"," if sep else b" "
    end = data.find(b"\n", start, start + (1 << 16))
    first = data[start:end if end >= 0 else start + (1 << 16)]
    width = first.count(cut) + (0 if first.endswith(cut) else 1)
    columns = _columns(joints, index, width)
    if columns is None:
        return None
    return delimited_columns(data, cut, columns, width, start, len(columns) + 3 * (15 - len(index)) if pad else None)


def _loadtxt_rows(data: bytes, sep: str | None, joints: int, index: np.ndarray) -> np.ndarray | None:
    """The used columns by numpy's text reader (any whitespace, spaces around values, blank
    lines, nan); None when the file is not regular."""
    if data.translate(None, _NUMBER_BYTES):
        return None
    raw = data.decode("ascii").split("\n")
    del data
    lines = [line for line in raw if line.strip()]
    del raw
    if not lines:
        return None
    if sep:  # the trailing comma of the LabanotationSuite files
        # One count over the whole text (a line of another width makes the totals differ);
        # line by line only when it does not add up.
        joined = "\n".join(lines) + "\n"
        trailing = joined.count(sep + "\n")
        width = lines[0].count(sep) + (0 if lines[0].endswith(sep) else 1)
        if joined.count(sep) - trailing == len(lines) * (width - 1) and trailing in (0, len(lines)):
            counts = {width}
        else:
            counts = {line.count(sep) + (0 if line.rstrip().endswith(sep) else 1) for line in lines}
        del joined
    else:
        counts = {len(line.split()) for line in lines}
    if len(counts) != 1:
        return None
    columns = _columns(joints, index, counts.pop())
    if columns is None:
        return None
    try:
        rows = np.loadtxt(lines, delimiter=sep, usecols=columns, comments=None, ndmin=2, dtype=float)
    except ValueError:
        return None
    return rows if len(rows) == len(lines) else None


def _kinect2_arrays(path: Path, wanted: list[int] | None = None):
    return _kinect_arrays(path, ",", 25, KINECT2_INDEX, wanted)


def _kinect1_arrays(path: Path, wanted: list[int] | None = None):
    return _kinect_arrays(path, None, 20, KINECT1_INDEX, wanted)
