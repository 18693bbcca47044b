"""Skeleton frames to robot commands: map, hold, smooth, mirror, limit.

One object with a streaming path (:meth:`GesturePipeline.step`, used by mimic and pose
mode, one frame at a time) and a batch path (:meth:`GesturePipeline.run`, used by
``narrob map``). Both give the same commands for the same frames. Untracked parts hold
their last value (the rest pose before the first tracked frame), so the output is always
finite and within Pepper's limits.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from narrob_agent.gestures.filters import Limiter, LineOfBestFit
from narrob_agent.gestures.mapping import SkeletonMapper, mirror_angles
from narrob_agent.gestures.parallel import each, each_in_order, idle_processors
from narrob_agent.gestures.records import RECORD_JOINTS
from narrob_agent.gestures.skeleton import MIN_CONFIDENCE, PART_JOINTS, SkeletonFrame, part_valid, stack_frames
from narrob_agent.robot.joints import REST_POSE

_REST = np.array([REST_POSE[n] for n in RECORD_JOINTS])
_PART_COLS = (slice(0, 5), slice(5, 10), slice(10, 12))
#: The joints the mapping reads (the others are never despiked: nothing uses them).
MAPPED_JOINTS: tuple[int, ...] = tuple(sorted(int(j) for j in set().union(*PART_JOINTS.values())))
_MAPPED = np.array(MAPPED_JOINTS)
#: The same as a slice when the joints run on (they are 0..8): positions[:, _RUN] is a view.
_RUN = slice(MAPPED_JOINTS[0], MAPPED_JOINTS[-1] + 1) \
    if MAPPED_JOINTS == tuple(range(MAPPED_JOINTS[0], MAPPED_JOINTS[-1] + 1)) else _MAPPED


@dataclass(frozen=True, eq=False)
class Commands:
    """Commands for a batch of frames: times (n,), angles (n, 12) in record order, tracked (n,)."""

    times_s: np.ndarray
    angles_rad: np.ndarray
    tracked: np.ndarray

    def to_jsonl(self, lo: int = 0, hi: int | None = None) -> bytes:
        """Frames ``lo:hi`` as ``narrob map`` writes them, one JSON object a line:
        ``{"t_s": ..., "tracked": true, "LShoulderPitch": ..., ...}`` (numbers to 1e-6)."""
        return commands_jsonl(self.times_s[lo:hi], self.angles_rad[lo:hi], self.tracked[lo:hi])


_KEYS = tuple(f', "{name}": ' for name in RECORD_JOINTS)


def _fixed_digits(values: np.ndarray) -> np.ndarray | None:
    """ASCII codes (n, m, w) writing each of (n, m) values with six decimals (0 = no character:
    the sign of a positive number, leading zeros), or None when a value is not finite or has
    more than 9 digits before the point (the caller then formats them one by one)."""
    if not np.isfinite(values).all():
        return None
    micro = np.rint(values * 1e6)
    if micro.size and np.abs(micro).max() >= 1e15:
        return None
    mag = np.abs(micro).astype(np.int64)
    whole, frac = np.divmod(mag, 1_000_000)
    digits = len(str(int(whole.max()))) if whole.size else 1
    out = np.zeros(values.shape + (digits + 8,), np.uint8)
    out[..., 0] = np.where(micro < 0, ord("-"), 0)
    for k in range(digits):
        place = 10 ** (digits - 1 - k)
        d = ((whole // place) % 10 + ord("0")).astype(np.uint8)
        out[..., 1 + k] = d if place == 1 else np.where(whole >= place, d, 0)   # no leading zeros
    out[..., digits + 1] = ord(".")
    high, low = np.divmod(frac, 1000)
    out[..., digits + 2:digits + 5] = _THREE[high]
    out[..., digits + 5:digits + 8] = _THREE[low]
    return out


#: "000" to "999" as ASCII codes, for writing decimals three digits at a time.
_THREE = np.array([list(f"{i:03d}".encode()) for i in range(1000)], dtype=np.uint8)
#: The same as little-endian integers (byte 0 the first digit), to be shifted into place.
_THREE_WORD = np.array([int.from_bytes(f"{i:03d}".encode(), "little") for i in range(1000)], dtype=np.uint64)


def _angle_words(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Angles below 10 in size written as a sign (n, m) ('-' or 0 for none) and the eight
    characters ``d.dddddd`` in one little-endian integer each (n, m); None for anything else."""
    micro = np.rint(angles * 1e6)
    size = np.abs(micro)
    if not (size < 1e7).all():   # also NaN
        return None
    # The parts by float division, exact (an integer below 1e7 over 1e6 or 1e3 never rounds
    # up to the next integer) and quicker than integer division, which has no vector form.
    whole = np.floor(size / 1e6)
    frac = size - whole * 1e6
    high = np.floor(frac / 1e3)
    word = (whole.astype(np.uint64) + np.uint64(ord("0"))) | np.uint64(ord(".") << 8)
    word |= _THREE_WORD[high.astype(np.intp)] << np.uint64(16)
    word |= _THREE_WORD[(frac - high * 1e3).astype(np.intp)] << np.uint64(40)
    return np.where(micro < 0, np.uint8(ord("-")), np.uint8(0)), word


def _rows_bytes(t_chars: np.ndarray, ok: np.ndarray, signs: np.ndarray, words: np.ndarray) -> bytes:
    """The JSON lines from their parts: rows copied from one template line, the numbers
    stored into their places, then the 0 bytes (no sign, the fifth letter of "true") taken out
    (``bytes.replace`` copies the runs between them, quicker than ``translate`` byte by byte)."""
    n, width = t_chars.shape
    template, places = bytearray(b'{"t_s": '), []
    t_at = len(template)
    template += bytes(width) + b', "tracked": '
    flag_at = len(template)
    template += bytes(5)
    for key in _KEYS:
        template += key.encode()
        places.append(len(template))
        template += bytes(9)
    template += b"}\n"
    size = len(template)
    buffer = bytearray(template) * n
    table = np.frombuffer(buffer, np.uint8).reshape(n, size)
    table[:, t_at:t_at + width] = t_chars
    table[:, flag_at:flag_at + 5] = np.where(ok[:, None], np.frombuffer(b"true\0", np.uint8),
                                             np.frombuffer(b"false", np.uint8))
    for j, at in enumerate(places):
        table[:, at] = signs[:, j]
        np.ndarray((n,), "<u8", buffer=buffer, offset=at + 1, strides=(size,))[:] = words[:, j]
    return bytes(buffer).replace(b"\0", b"")


def commands_jsonl(times_s: np.ndarray, angles_rad: np.ndarray, tracked: np.ndarray) -> bytes:
    """The JSON lines of :meth:`Commands.to_jsonl`, built as one array of characters
    (formatting 13 numbers a frame in Python was most of ``narrob map``'s time)."""
    times = np.asarray(times_s, dtype=float).reshape(-1)
    angles = np.asarray(angles_rad, dtype=float).reshape(len(times), len(RECORD_JOINTS))
    ok = np.asarray(tracked, dtype=bool).reshape(-1)
    n = len(times)
    if n == 0:
        return b""
    t_chars = _fixed_digits(times[:, None])
    words = _angle_words(angles)   # the usual case: every angle below 10 in size
    if t_chars is not None and words is not None:
        return _rows_bytes(t_chars[:, 0], ok, *words)
    a_chars = _fixed_digits(angles)
    if t_chars is None or a_chars is None:  # not expected (the pipeline's output is finite)
        import json

        return "".join(json.dumps({"t_s": float(t), "tracked": bool(k),
                                   **{name: round(float(a), 6) for name, a in zip(RECORD_JOINTS, row)}}) + "\n"
                       for t, k, row in zip(times, ok, angles)).encode()
    pieces: list[np.ndarray] = []

    def const(text: str) -> None:
        pieces.append(np.broadcast_to(np.frombuffer(text.encode(), np.uint8), (n, len(text))))

    const('{"t_s": ')
    pieces.append(t_chars[:, 0])
    const(', "tracked": ')
    flag = np.where(ok[:, None], np.frombuffer(b"true\0", np.uint8), np.frombuffer(b"false", np.uint8))
    pieces.append(flag)
    for j, key in enumerate(_KEYS):
        const(key)
        pieces.append(a_chars[:, j])
    const("}\n")
    table = np.concatenate(pieces, 1)
    return table[table != 0].tobytes()


class GesturePipeline:
    """Mapper + hold + line of best fit + optional mirror + limiter.

    ``filter_k`` 1 turns smoothing off; ``spike_m`` None turns spike rejection off;
    ``velocity_limits`` False keeps only the joint limits (for inspecting raw mappings).
    """

    def __init__(self, mapper: SkeletonMapper | None = None, filter_k: int = 5, spike_m: float | None = 0.15,
                 mirror: bool = False, velocity_limits: bool = True, initial=None):
        self.mapper = mapper if mapper is not None else SkeletonMapper()
        # Spikes are a joint guessed wrong, so they are caught on the joint positions
        # (metres, against the line through the last 5 positions); smoothing is on angles.
        self.despiker = LineOfBestFit(5, spike_m, max_rejections=2, group_size=3)
        self.smoother = LineOfBestFit(filter_k, None)
        self.mirror = mirror
        self.velocity_limits = velocity_limits
        self.initial = initial
        self.reset()

    def config(self) -> dict:
        """The settings, as recorded in a recording's ``config``."""
        return {"mapping": self.mapper.get_params(), "filter_k": self.smoother.k,
                "spike_m": self.despiker.spike_threshold, "velocity_limits": self.velocity_limits}

    def reset(self) -> GesturePipeline:
        self.mapper.reset()
        self.despiker.reset()
        self.smoother.reset()
        self.limiter = Limiter(RECORD_JOINTS, self.initial, speed_factor=1.0 if self.velocity_limits else 1e9)
        self._held = _REST.copy()
        return self

    def _hold(self, angles: np.ndarray, valid: np.ndarray) -> np.ndarray:
        out = angles.copy()
        for part, cols in enumerate(_PART_COLS):
            if valid[part]:
                self._held[cols] = out[cols]
            else:
                out[cols] = self._held[cols]
        return out

    def _despike(self, t_s: float, positions: np.ndarray, tracked: bool) -> np.ndarray:
        # Only frames with every joint usable enter the despiker's window; others pass as
        # they are (the mapper marks their parts untracked). Only the joints the mapping
        # uses are checked (each joint is checked on its own, so the others change nothing).
        if not tracked or self.despiker.spike_threshold is None:
            return positions
        out = positions.copy()
        out[_MAPPED] = self.despiker.clean(t_s, positions[_MAPPED].reshape(-1)).reshape(-1, 3)
        return out

    def step(self, frame: SkeletonFrame) -> tuple[np.ndarray, bool]:
        """The 12 commands (record order, radians) for one frame, and whether it was tracked."""
        pos = self._despike(frame.t_s, frame.positions_m, frame.tracked)
        if pos is not frame.positions_m:
            frame = SkeletonFrame(frame.t_s, pos, frame.quaternions, frame.position_confidence,
                                  frame.orientation_confidence)
        mapped = self.mapper.map_frame(frame)
        if not mapped.valid[0].any():
            # Nobody there: the robot holds still (the smoother is not fed, so it does not
            # extrapolate the last motion either).
            return self.limiter.step(frame.t_s, np.full(12, np.nan)), False
        held = self._hold(mapped.angles_rad[0], mapped.valid[0])
        smooth = self.smoother.update(frame.t_s, held)
        if self.mirror:
            smooth = mirror_angles(smooth)
        return self.limiter.step(frame.t_s, smooth), bool(mapped.tracked[0])

    def run(self, frames=None, *, times_s=None, positions_m=None, quaternions=None, position_confidence=None,
            orientation_confidence=None, part_validity=None) -> Commands:
        """Batch path over frames (or arrays of them); the pipeline is reset first.

        ``part_validity`` (n, 3) is :func:`~narrob_agent.gestures.skeleton.part_valid` of the
        same positions and confidences, when the caller has it already (a source's arrays)."""
        if frames is not None:
            times_s, positions_m, quaternions, position_confidence, orientation_confidence = stack_frames(frames)
        return self._run(times_s, positions_m, quaternions, position_confidence, orientation_confidence,
                         part_validity).commands

    def _run(self, times_s, positions_m, quaternions, position_confidence, orientation_confidence,
             part_validity) -> _Trace:
        """:meth:`run` on arrays, with what the stages leave behind (for :func:`_continues`)."""
        self.reset()
        positions_m = np.asarray(positions_m, dtype=float)
        times_s = np.asarray(times_s, dtype=float)
        validity = part_valid(positions_m, position_confidence) if part_validity is None \
            else np.asarray(part_validity, dtype=bool)
        usable = validity.all(-1) if self.despiker.spike_threshold is not None else np.zeros(len(positions_m), bool)
        stretches = (np.zeros(0, int), np.zeros(0, int))
        if usable.any():  # only frames with every joint usable are despiked, as in streaming
            rows = np.flatnonzero(usable)
            every = len(rows) == len(positions_m)   # the usual file: no gathers of rows
            raw = (positions_m[:, _RUN] if every else positions_m[rows[:, None], _MAPPED[None, :]]).reshape(len(rows), -1)
            cleaned = self.despiker.clean_batch(times_s if every else times_s[rows], raw)
            # In frames, not despiked rows: the frames from a stretch's first to its last row.
            stretches = (rows[self.despiker.stretches_[0]], rows[self.despiker.stretches_[1] - 1] + 1)
            changed = np.flatnonzero((cleaned != raw).any(1))
            if len(changed):  # a few frames: the caller's array is left as it was
                positions_m = positions_m.copy()
                positions_m[rows[changed][:, None], _MAPPED[None, :]] = cleaned[changed].reshape(len(changed), -1, 3)
        # Despiking replaces samples of fully usable frames by usable ones: validity stands.
        same = self.mapper.min_confidence == MIN_CONFIDENCE
        mapped = self.mapper.map_frames(positions_m, quaternions, position_confidence, orientation_confidence,
                                        part_validity=validity if same else None)
        held = mapped.angles_rad.copy()
        for part, cols in enumerate(_PART_COLS):
            # Forward-fill each untracked part from its last tracked frame (the rest pose first).
            ok = mapped.valid[:, part]
            if ok.all():
                continue
            idx = np.maximum.accumulate(np.where(ok, np.arange(len(ok)), -1))
            held[:, cols] = np.where((idx >= 0)[:, None], mapped.angles_rad[np.maximum(idx, 0), cols], _REST[cols])
        anyone = mapped.valid.any(-1)
        if anyone.all():
            smooth = self.smoother.smooth(times_s, held)
        else:
            smooth = np.full_like(held, np.nan)            # nobody there: the limiter holds
            smooth[anyone] = self.smoother.smooth(times_s[anyone], held[anyone])
        if self.mirror:
            smooth = mirror_angles(smooth)
        commands = Commands(np.asarray(times_s, float), self.limiter.run(times_s, smooth), mapped.tracked)
        return _Trace(commands, stretches, np.asarray(usable) if self.despiker.spike_threshold is not None else None,
                      mapped.angles_rad, mapped.valid, held, np.asarray(anyone))


@dataclass(frozen=True, eq=False)
class _Trace:
    """A batch run's commands and the stages' outputs that decide the state it ends in:
    the despiker's stretches (first and one-past-last frame) and the frames it checked (None:
    no despiking), the mapped angles and parts valid, the held angles and the frames with
    anyone there."""

    commands: Commands
    stretches: tuple[np.ndarray, np.ndarray]
    despiked: np.ndarray | None
    mapped: np.ndarray
    valid: np.ndarray
    held: np.ndarray
    anyone: np.ndarray


#: Frames written at once by :func:`map_to_jsonl` (a closed pipe is noticed early).
MAP_BLOCK = 20_000
#: Frames of a piece of a long file: :func:`map_to_jsonl` runs the pipeline a piece at a
#: time (each piece's arrays a few megabytes, kept in the processor's caches: a third
#: quicker than whole-file arrays, and pieces run side by side on idle processors).
PIECE_FRAMES = 8_000
#: Frames a piece is run from before its first (all tracked): enough for every stage to
#: reach the state the piece before ends in (the despiker's and smoother's windows are a
#: handful of frames; an elbow's held yaw needs one bent frame).
LEAD_IN_FRAMES = 300


def _seams(tracked: np.ndarray, threads: int = 1) -> list[int]:
    """Where pieces start: about every :data:`PIECE_FRAMES` frames (as many pieces as a
    multiple of ``threads``, so that the threads finish together), each at a frame with
    :data:`LEAD_IN_FRAMES` tracked frames before it (a piece runs on when there is none)."""
    n = len(tracked)
    missing = np.concatenate([[0], np.cumsum(~tracked)])
    at = np.arange(LEAD_IN_FRAMES, n - LEAD_IN_FRAMES)
    ok = at[missing[at] == missing[at - LEAD_IN_FRAMES]]
    count = max(round(n / PIECE_FRAMES), 1)
    balanced = -(-count // threads) * threads
    if n / balanced >= PIECE_FRAMES / 2:   # never pieces so small that their lead-ins weigh
        count = balanced
    step = n / count
    seams = [0]
    for want in (round(step * i) for i in range(1, count)):
        near = int(np.searchsorted(ok, want))
        if near < len(ok) and ok[near] >= seams[-1] + step / 2 and ok[near] <= n - step / 2:
            seams.append(int(ok[near]))
    return seams


def _continues(first: _Trace, first_start: int, second: _Trace, second_start: int, seam: int,
               despiker_k: int, smoother_k: int) -> bool:
    """True when ``second`` (a run from frame ``second_start``) is, at some frame ``at`` up to
    ``seam``, in the state that ``first`` (a run from frame ``first_start``, one whole run's
    from before ``at``) is in there: then ``second``'s commands from ``at`` on, and so from
    ``seam`` on, are one whole run's.

    Each stage's state is compared where it is decided: the despiker outside any stretch in
    both, with the ``despiker_k`` frames before ``at`` despiked in both (its window then holds
    the same raw samples), the elbows' held yaw and the parts' held angles by the frame before,
    the smoother by its window of inputs, the limiter by its last command. Tried from
    ``seam`` back (a spike at one frame is passed at the next)."""
    window = max(smoother_k - 1, 1)
    for at in range(seam, max(first_start, second_start) + max(despiker_k, smoother_k), -1):
        a, b = at - first_start, at - second_start
        if all(((trace.stretches[0] >= here) | (trace.stretches[1] < here)).all()
               and (trace.despiked is None or trace.despiked[here - despiker_k:here].all())
               and trace.valid[here - 1].all() and trace.anyone[here - smoother_k:here].all()
               for trace, here in ((first, a), (second, b))) \
                and np.array_equal(first.mapped[a - 1], second.mapped[b - 1], equal_nan=True) \
                and np.array_equal(first.held[a - window:a], second.held[b - window:b], equal_nan=True) \
                and np.array_equal(first.commands.angles_rad[a - 1], second.commands.angles_rad[b - 1]):
            return True
    return False


def map_to_jsonl(source, pipeline: GesturePipeline, write) -> int:
    """``narrob map``: every frame of ``source`` (a :class:`~narrob_agent.gestures.sources.SkeletonSource`,
    untracked frames kept) through ``pipeline``, written as JSON lines with ``write(bytes)``.

    A live source (a pipe, a device, standard input) is answered frame by frame; a file is
    read, mapped and written in vectorised blocks. Returns the number of lines written.
    """
    if getattr(source, "live", False):
        count = 0
        for frame in source:
            angles, tracked = pipeline.step(frame)
            write(commands_jsonl(np.array([frame.t_s]), angles[None], np.array([tracked])))
            count += 1
        return count
    # Only the joints the pipeline reads: a text file's other columns are not converted.
    t, pos, quat, conf, oconf = source.arrays(joints=MAPPED_JOINTS)
    validity = getattr(source, "part_validity", None)
    if validity is None:
        validity = part_valid(pos, conf)
    arrays = (t, pos, quat, conf, oconf, validity)
    idle = idle_processors()
    seams = _seams(np.asarray(validity.all(-1)), idle)
    if len(seams) > 1:
        _write_behind(write, _in_pieces(pipeline, arrays, seams, idle))
        return len(t)
    commands = pipeline._run(*arrays).commands
    starts = list(range(0, len(t), MAP_BLOCK))
    threads = idle if len(starts) > 1 else 1
    if threads == 1:
        for lo in starts:
            write(commands.to_jsonl(lo, lo + MAP_BLOCK))
        return len(t)
    # Processors idle: as many blocks as there are formatted at once, and written (in order)
    # by another thread while the next ones are formatted.
    groups = (each(starts[at:at + threads], lambda lo: commands.to_jsonl(lo, lo + MAP_BLOCK), threads) or []
              for at in range(0, len(starts), threads))
    _write_behind(write, (data for group in groups for data in group))
    return len(t)


def _in_pieces(pipeline: GesturePipeline, arrays: tuple, seams: list[int], threads: int | None = None) -> Iterator[bytes]:
    """The JSON lines of one run of ``pipeline`` over ``arrays`` (times, positions,
    quaternions, both confidences, part validity), made a piece at a time from each of
    ``seams`` (the first 0), side by side on the idle processors: each piece on a twin of
    the pipeline, from :data:`LEAD_IN_FRAMES` before its start. Every stage is causal, so the
    first piece is exactly the one run's; a later one is kept when :func:`_continues` shows
    that its state matches the piece before's, else it is run again from further back, and
    if that does not match either, everything left comes from one run from the start (a few
    spikes or a straight arm across a seam: rare, and the result is the same either way)."""
    n = len(arrays[0])
    ends = seams[1:] + [n]
    ks = (pipeline.despiker.k, pipeline.smoother.k)

    last_limiter: list[Limiter] = []   # the state one run leaves: the run that reaches frame n

    def run(start: int, end: int) -> _Trace:
        twin = copy.deepcopy(pipeline)
        trace = twin._run(*(a[start:end] for a in arrays))
        if end == n:
            last_limiter[:] = [twin.limiter]
        return trace

    def lines(trace: _Trace, start: int, i: int) -> list[bytes]:
        """Piece ``i``'s JSON lines from ``trace``, a run from frame ``start``."""
        return [trace.commands.to_jsonl(lo, lo + MAP_BLOCK) for lo in range(seams[i] - start, ends[i] - start, MAP_BLOCK)]

    def piece(i: int) -> tuple[int, _Trace, list[bytes]]:
        start = max(seams[i] - LEAD_IN_FRAMES, 0) if i else 0
        trace = run(start, ends[i])
        return start, trace, lines(trace, start, i)

    before: tuple[int, _Trace] | None = None
    pieces = each_in_order(range(len(seams)), piece, threads)
    try:
        for i, (start, trace, blocks) in enumerate(pieces):
            seam = seams[i]
            if before is not None and not _continues(before[1], before[0], trace, start, seam, *ks):
                start = max(seam - 8 * LEAD_IN_FRAMES, before[0])
                trace = run(start, ends[i])
                if not _continues(before[1], before[0], trace, start, seam, *ks):
                    # No state to go on from: everything left comes from one run from the start.
                    whole = run(0, n).commands
                    for lo in range(seam, n, MAP_BLOCK):
                        yield whole.to_jsonl(lo, lo + MAP_BLOCK)
                    break
                blocks = lines(trace, start, i)
            yield from blocks
            before = (start, trace)
    finally:   # a reader gone (``narrob map ... | head``): the pieces not started are dropped
        pieces.close()
    pipeline.limiter = last_limiter[0]


def _write_behind(write, blocks) -> None:
    """``write(data)`` of every block of ``blocks`` on a second thread (writing lets go of the
    interpreter lock), so the next blocks are made meanwhile; the first error of ``write``
    (a closed pipe, a full disk) is raised here, and no block after it is written."""
    import queue
    import threading

    pending: queue.Queue = queue.Queue(maxsize=2)
    failed: list[BaseException] = []

    def writer() -> None:
        while (data := pending.get()) is not None:
            if not failed:
                try:
                    write(data)
                except BaseException as exc:  # noqa: BLE001  (raised again in the caller's thread)
                    failed.append(exc)

    thread = threading.Thread(target=writer, daemon=True)
    thread.start()
    try:
        for data in blocks:
            if failed:
                break
            pending.put(data)
    finally:
        pending.put(None)
        thread.join()
    if failed:
        raise failed[0]
