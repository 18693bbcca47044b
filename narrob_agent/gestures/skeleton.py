"""The skeleton frame of the paper: 15 NiTE joints, each a position, an orientation and two confidences.

The Viewer of the paper sends 15 x 9 values a frame; the Gesture_Brain splits them into
coordinates, quaternions and confidences. :class:`SkeletonFrame` is that split, in metres,
in the Kinect camera frame every source shares: x toward the sensor's left (the person's
right when they face it), y up, z away from the sensor. Left and right are the person's own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: NiTE's joint order (the order of the binary stream).
NITE_JOINTS: tuple[str, ...] = (
    "HEAD", "NECK", "LEFT_SHOULDER", "RIGHT_SHOULDER", "LEFT_ELBOW", "RIGHT_ELBOW",
    "LEFT_HAND", "RIGHT_HAND", "TORSO", "LEFT_HIP", "RIGHT_HIP", "LEFT_KNEE", "RIGHT_KNEE",
    "LEFT_FOOT", "RIGHT_FOOT",
)


class J:
    """Indices of the 15 joints (``positions_m[:, J.LEFT_ELBOW]``)."""

    HEAD, NECK, LEFT_SHOULDER, RIGHT_SHOULDER, LEFT_ELBOW, RIGHT_ELBOW = 0, 1, 2, 3, 4, 5
    LEFT_HAND, RIGHT_HAND, TORSO, LEFT_HIP, RIGHT_HIP, LEFT_KNEE, RIGHT_KNEE = 6, 7, 8, 9, 10, 11, 12
    LEFT_FOOT, RIGHT_FOOT = 13, 14


#: The joints each mapped part needs, tracked, to be computed.
PART_JOINTS = {
    "left_arm": (J.LEFT_SHOULDER, J.RIGHT_SHOULDER, J.NECK, J.TORSO, J.LEFT_ELBOW, J.LEFT_HAND),
    "right_arm": (J.LEFT_SHOULDER, J.RIGHT_SHOULDER, J.NECK, J.TORSO, J.RIGHT_ELBOW, J.RIGHT_HAND),
    "head": (J.LEFT_SHOULDER, J.RIGHT_SHOULDER, J.NECK, J.TORSO, J.HEAD),
}

#: Below this position confidence a joint counts as not tracked. Kinect "inferred" joints
#: (0.5) pass: the sensor already drops the worst, as the paper notes.
MIN_CONFIDENCE = 0.5


@dataclass(frozen=True, eq=False)
class SkeletonFrame:
    """One frame of a tracked (or untracked) user.

    Arrays are in NiTE joint order. Quaternions are (w, x, y, z), rotating each joint's own
    frame into the camera frame (identity: facing the sensor). Confidences are in [0, 1].
    """

    t_s: float
    positions_m: np.ndarray            # (15, 3)
    quaternions: np.ndarray            # (15, 4)
    position_confidence: np.ndarray    # (15,)
    orientation_confidence: np.ndarray  # (15,)

    @classmethod
    def from_positions(cls, t_s: float, positions_m, confidence=None, quaternions=None,
                       orientation_confidence=None) -> SkeletonFrame:
        """A frame from positions alone (orientation unknown: identity with confidence 0)."""
        pos = np.asarray(positions_m, dtype=float).reshape(15, 3)
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (15, 1)) if quaternions is None else \
            np.asarray(quaternions, dtype=float).reshape(15, 4)
        conf = np.ones(15) if confidence is None else np.asarray(confidence, dtype=float).reshape(15)
        oconf = np.zeros(15) if orientation_confidence is None else \
            np.asarray(orientation_confidence, dtype=float).reshape(15)
        return cls(float(t_s), pos, quat, conf, oconf)

    def joint_valid(self) -> np.ndarray:
        """(15,) True where a joint is usable: finite, not the all-zero "no user" point, confident."""
        return joint_valid(self.positions_m[None], self.position_confidence[None])[0]

    @property
    def tracked(self) -> bool:
        """True when every joint the mapping uses is usable."""
        valid = self.joint_valid()
        return bool(all(valid[list(js)].all() for js in PART_JOINTS.values()))


def joint_valid(positions_m: np.ndarray, confidence: np.ndarray | None = None,
                min_confidence: float = MIN_CONFIDENCE) -> np.ndarray:
    """(n, 15) usability of each joint of a batch of positions (n, 15, 3)."""
    pos = np.asarray(positions_m, dtype=float)
    # |x| + |y| + |z| is NaN or infinite when a coordinate is (one pass, not three).
    size = np.abs(pos[..., 0]) + np.abs(pos[..., 1]) + np.abs(pos[..., 2])
    ok = np.isfinite(size) & (size > 1e-9)
    if confidence is not None:
        ok &= np.asarray(confidence, dtype=float) >= min_confidence   # NaN compares False
    return ok


def part_valid(positions_m: np.ndarray, confidence: np.ndarray | None = None,
               min_confidence: float = MIN_CONFIDENCE) -> np.ndarray:
    """(n, 3) usability of the left arm, right arm and head of a batch."""
    # Only the parts' joints (the first nine: a slice) are checked; the legs never count.
    pos = np.asarray(positions_m, dtype=float)[:, :_PARTS_END]
    conf = None if confidence is None else np.asarray(confidence, dtype=float)[:, :_PARTS_END]
    valid = joint_valid(pos, conf, min_confidence)
    return np.stack([valid[:, list(js)].all(-1) for js in PART_JOINTS.values()], -1)


#: One past the highest joint any part uses.
_PARTS_END = 1 + max(int(j) for js in PART_JOINTS.values() for j in js)


def stack_frames(frames) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Times (n,), positions (n, 15, 3), quaternions (n, 15, 4) and both confidences of frames."""
    frames = list(frames)
    if not frames:
        return np.zeros(0), np.zeros((0, 15, 3)), np.zeros((0, 15, 4)), np.zeros((0, 15)), np.zeros((0, 15))
    return (np.array([f.t_s for f in frames]), np.stack([f.positions_m for f in frames]),
            np.stack([f.quaternions for f in frames]), np.stack([f.position_confidence for f in frames]),
            np.stack([f.orientation_confidence for f in frames]))
