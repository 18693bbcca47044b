"""Skeleton frames to robot commands: map, hold, smooth, mirror, limit.

One object with a streaming path (:meth:`GesturePipeline.step`, used by mimic and pose
mode, one frame at a time) and a batch path (:meth:`GesturePipeline.run`, used by
``narrob map``). Both give the same commands for the same frames. Untracked parts hold
their last value (the rest pose before the first tracked frame), so the output is always
finite and within Pepper's limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from narrob_agent.gestures.filters import Limiter, LineOfBestFit
from narrob_agent.gestures.mapping import SkeletonMapper, mirror_angles
from narrob_agent.gestures.records import RECORD_JOINTS
from narrob_agent.gestures.skeleton import SkeletonFrame, part_valid, stack_frames
from narrob_agent.robot.joints import REST_POSE

_REST = np.array([REST_POSE[n] for n in RECORD_JOINTS])
_PART_COLS = (slice(0, 5), slice(5, 10), slice(10, 12))


@dataclass(frozen=True, eq=False)
class Commands:
    """Commands for a batch of frames: times (n,), angles (n, 12) in record order, tracked (n,)."""

    times_s: np.ndarray
    angles_rad: np.ndarray
    tracked: np.ndarray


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

    def reset(self) -> "GesturePipeline":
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
        # they are (the mapper marks their parts untracked).
        if not tracked or self.despiker.spike_threshold is None:
            return positions
        return self.despiker.clean(t_s, positions.reshape(-1)).reshape(15, 3)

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
            orientation_confidence=None) -> Commands:
        """Batch path over frames (or arrays of them); the pipeline is reset first."""
        if frames is not None:
            times_s, positions_m, quaternions, position_confidence, orientation_confidence = stack_frames(frames)
        self.reset()
        positions_m = np.array(positions_m, dtype=float)
        times_s = np.asarray(times_s, dtype=float)
        usable = part_valid(positions_m, position_confidence).all(-1) \
            if self.despiker.spike_threshold is not None and len(positions_m) else np.zeros(0, bool)
        if usable.any():  # only frames with every joint usable are despiked, as in streaming
            positions_m[usable] = self.despiker.clean_batch(
                times_s[usable], positions_m[usable].reshape(-1, 45)).reshape(-1, 15, 3)
        mapped = self.mapper.map_frames(positions_m, quaternions, position_confidence, orientation_confidence)
        held = mapped.angles_rad.copy()
        for part, cols in enumerate(_PART_COLS):
            # Forward-fill each untracked part from its last tracked frame (the rest pose first).
            ok = mapped.valid[:, part]
            idx = np.maximum.accumulate(np.where(ok, np.arange(len(ok)), -1))
            held[:, cols] = np.where((idx >= 0)[:, None], mapped.angles_rad[np.maximum(idx, 0), cols], _REST[cols])
        anyone = mapped.valid.any(-1)
        smooth = np.full_like(held, np.nan)            # nobody there: the limiter holds
        smooth[anyone] = self.smoother.smooth(times_s[anyone], held[anyone])
        if self.mirror:
            smooth = mirror_angles(smooth)
        return Commands(np.asarray(times_s, float), self.limiter.run(times_s, smooth), mapped.tracked)
