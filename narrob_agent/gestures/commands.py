"""Follow and Stop: the two body-gesture commands of Medina-Catzin et al. (a service robot).

From skeleton positions (Kinect camera frame, metres, the person's own left and right):

- **Follow** (a salute): the hand and the elbow of the arm lie in the plane through the
  torso and the two shoulders (point-plane distance, the paper's equations 3-7), the elbow
  angle phi between the upper arm and the forearm is about 90 degrees, and the angle alpha
  between the upper arm and the shoulder-to-torso line is about 135 degrees.
- **Stop** (a hand held out at the robot): the arm is stretched, the elbow angle a1 is
  about 180 degrees, and the angle a2 between the upper arm and the line from the shoulder
  to the sensor is about 0. The paper also needs an *open hand*; that is judged elsewhere
  (:mod:`narrob_agent.gestures.hand`) and passed to :class:`CommandRecognizer` as a callable.

All angles are the paper's equation 8 (the angle between two vectors, in degrees). The
batch path (:func:`measure`) is vectorised over frames; :class:`CommandRecognizer` is the
streaming path, which turns poses held for ``hold_s`` into one event each.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.skeleton import J, SkeletonFrame, joint_valid

__all__ = ["CommandConfig", "CommandMeasures", "CommandEvent", "CommandRecognizer", "measure",
           "plane_distance_m", "angle_deg"]

_ARMS = {"right": (J.RIGHT_SHOULDER, J.RIGHT_ELBOW, J.RIGHT_HAND),
         "left": (J.LEFT_SHOULDER, J.LEFT_ELBOW, J.LEFT_HAND)}


@dataclass(frozen=True)
class CommandConfig:
    """Thresholds of the two gestures (the paper gives the targets, not the tolerances).

    Attributes:
        arm: ``"right"`` (the paper's), ``"left"`` or ``"either"``.
        plane_max_m: Largest hand and elbow distance from the torso-shoulders plane for Follow
            ("approximately 0 cm"; 10 cm allows for the sensor's noise and a forearm's thickness).
        phi_target_deg, phi_tol_deg: Follow's elbow angle.
        alpha_target_deg, alpha_tol_deg: Follow's angle between upper arm and shoulder-to-torso.
        a1_min_deg: Stop's elbow angle must be at least this (180 is straight).
        a2_max_deg: Stop's angle between the upper arm and the line to the sensor, at most.
        sensor_m: Where the sensor is in the camera frame (the origin).
        hold_s: A pose must hold this long before it counts (one noisy frame is no command).
    """

    arm: str = "right"
    plane_max_m: float = 0.10
    phi_target_deg: float = 90.0
    phi_tol_deg: float = 25.0
    alpha_target_deg: float = 135.0
    alpha_tol_deg: float = 25.0
    a1_min_deg: float = 150.0
    a2_max_deg: float = 15.0
    sensor_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hold_s: float = 0.4

    def __post_init__(self) -> None:
        if self.arm not in ("right", "left", "either"):
            raise NarrobError(f"CommandConfig: arm must be right, left or either; got {self.arm!r}")
        for name in ("plane_max_m", "phi_tol_deg", "alpha_tol_deg", "a2_max_deg", "hold_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise NarrobError(f"CommandConfig: {name} must be a finite number >= 0; got {value!r}")
        for name in ("phi_target_deg", "alpha_target_deg", "a1_min_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 <= value <= 180):
                raise NarrobError(f"CommandConfig: {name} must be in [0, 180] degrees; got {value!r}")
        if len(self.sensor_m) != 3 or not all(math.isfinite(v) for v in self.sensor_m):
            raise NarrobError(f"CommandConfig: sensor_m must be three finite numbers; got {self.sensor_m!r}")

    @property
    def arms(self) -> tuple[str, ...]:
        return ("right", "left") if self.arm == "either" else (self.arm,)


@dataclass(frozen=True, eq=False)
class CommandMeasures:
    """What the recogniser measured, per frame (arrays of shape (n,); NaN where not tracked).

    ``*_m`` are metres, ``*_deg`` degrees; ``arm`` is the arm each row describes (the one
    that came closest to a gesture when ``arm="either"``).
    """

    hand_plane_m: np.ndarray
    elbow_plane_m: np.ndarray
    phi_deg: np.ndarray
    alpha_deg: np.ndarray
    a1_deg: np.ndarray
    a2_deg: np.ndarray
    follow: np.ndarray          # bool: the Follow pose
    stop_arm: np.ndarray        # bool: the Stop arm pose (the open hand is judged apart)
    arm: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.follow)

    def row(self, i: int) -> dict:
        """Frame ``i`` as plain numbers (for printing)."""
        return {"arm": self.arm[i], "hand_plane_m": float(self.hand_plane_m[i]),
                "elbow_plane_m": float(self.elbow_plane_m[i]), "phi_deg": float(self.phi_deg[i]),
                "alpha_deg": float(self.alpha_deg[i]), "a1_deg": float(self.a1_deg[i]),
                "a2_deg": float(self.a2_deg[i])}


@dataclass(frozen=True)
class CommandEvent:
    """A recognised command: ``"follow"`` or ``"stop"``, when, and what was measured then."""

    kind: str
    t_s: float
    arm: str
    hand_plane_m: float
    elbow_plane_m: float
    phi_deg: float
    alpha_deg: float
    a1_deg: float
    a2_deg: float
    hand_open: bool | None = None   # Stop: the classifier's answer (None: assumed, not looked at)

    def describe(self) -> str:
        if self.kind == "follow":
            return (f"{self.t_s:7.2f} s  FOLLOW ({self.arm} arm: phi {self.phi_deg:.0f} deg, alpha "
                    f"{self.alpha_deg:.0f} deg, hand {self.hand_plane_m * 100:.1f} cm and elbow "
                    f"{self.elbow_plane_m * 100:.1f} cm from the body plane)")
        hand = {True: "open hand", False: "hand not open", None: "hand assumed open"}[self.hand_open]
        return (f"{self.t_s:7.2f} s  STOP ({self.arm} arm: a1 {self.a1_deg:.0f} deg, a2 "
                f"{self.a2_deg:.0f} deg, {hand})")


def plane_distance_m(points: np.ndarray, torso: np.ndarray, left_shoulder: np.ndarray,
                     right_shoulder: np.ndarray) -> np.ndarray:
    """Distance (..., ) of ``points`` (..., 3) from the plane through torso and shoulders.

    The paper's equations 3-7: the plane's normal is TR x TL. A degenerate plane (the
    three points in a line) gives NaN.
    """
    normal = np.cross(right_shoulder - torso, left_shoulder - torso)       # (A, B, C)
    norm = np.linalg.norm(normal, axis=-1)
    d = np.abs(np.einsum("...i,...i->...", normal, points - torso))        # |Ax + By + Cz - D|
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 1e-9, d / np.where(norm > 1e-9, norm, 1.0), np.nan)


def angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The angle between vectors (..., 3) in degrees (equation 8); NaN for a zero vector."""
    nu, nv = np.linalg.norm(u, axis=-1), np.linalg.norm(v, axis=-1)
    ok = (nu > 1e-9) & (nv > 1e-9)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("...i,...i->...", u, v) / np.where(ok, nu * nv, 1.0)
    return np.where(ok, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), np.nan)


def _measure_arm(pos: np.ndarray, valid: np.ndarray, side: str, config: CommandConfig) -> dict:
    s_i, e_i, h_i = _ARMS[side]
    torso, ls, rs = pos[:, J.TORSO], pos[:, J.LEFT_SHOULDER], pos[:, J.RIGHT_SHOULDER]
    shoulder, elbow, hand = pos[:, s_i], pos[:, e_i], pos[:, h_i]
    ok = valid[:, [J.TORSO, J.LEFT_SHOULDER, J.RIGHT_SHOULDER, s_i, e_i, h_i]].all(-1)
    out = {
        "hand_plane_m": plane_distance_m(hand, torso, ls, rs),
        "elbow_plane_m": plane_distance_m(elbow, torso, ls, rs),
        "phi_deg": angle_deg(shoulder - elbow, hand - elbow),     # the elbow's inner angle
        "alpha_deg": angle_deg(elbow - shoulder, torso - shoulder),
        "a2_deg": angle_deg(elbow - shoulder, np.asarray(config.sensor_m) - shoulder),
    }
    out = {k: np.where(ok, v, np.nan) for k, v in out.items()}
    out["a1_deg"] = out["phi_deg"]           # the same elbow angle; the paper names it twice
    with np.errstate(invalid="ignore"):
        out["follow"] = ((out["hand_plane_m"] <= config.plane_max_m) & (out["elbow_plane_m"] <= config.plane_max_m)
                         & (np.abs(out["phi_deg"] - config.phi_target_deg) <= config.phi_tol_deg)
                         & (np.abs(out["alpha_deg"] - config.alpha_target_deg) <= config.alpha_tol_deg))
        out["stop_arm"] = (out["a1_deg"] >= config.a1_min_deg) & (out["a2_deg"] <= config.a2_max_deg)
    # How close to either gesture (for choosing between arms): 0 is a perfect pose.
    with np.errstate(invalid="ignore"):
        miss_f = np.abs(out["phi_deg"] - config.phi_target_deg) + np.abs(out["alpha_deg"] - config.alpha_target_deg)
        miss_s = (180.0 - out["a1_deg"]) + out["a2_deg"]
    out["_score"] = np.nan_to_num(np.fmin(miss_f, miss_s), nan=1e9) - 1e6 * (out["follow"] | out["stop_arm"])
    return out


def measure(positions_m: np.ndarray, config: CommandConfig = CommandConfig(),
            confidence: np.ndarray | None = None) -> CommandMeasures:
    """Measure both gestures on a batch of skeletons (n, 15, 3), vectorised over frames."""
    pos = np.asarray(positions_m, dtype=float)
    if pos.ndim == 2:
        pos = pos[None]
    if pos.ndim != 3 or pos.shape[1:] != (15, 3):
        raise NarrobError(f"measure: positions must be (n, 15, 3) metres; got shape {pos.shape}")
    valid = joint_valid(pos, confidence)
    per_arm = {side: _measure_arm(pos, valid, side, config) for side in config.arms}
    if len(per_arm) == 1:
        side, best = next(iter(per_arm.items()))
        arms = (side,) * len(pos)
    else:
        r, l = per_arm["right"], per_arm["left"]
        take_left = l["_score"] < r["_score"]
        best = {k: np.where(take_left, l[k], r[k]) for k in r}
        arms = tuple("left" if x else "right" for x in take_left)
    return CommandMeasures(best["hand_plane_m"], best["elbow_plane_m"], best["phi_deg"], best["alpha_deg"],
                           best["a1_deg"], best["a2_deg"], best["follow"].astype(bool),
                           best["stop_arm"].astype(bool), arms)


@dataclass
class _Hold:
    since_s: float | None = None
    fired: bool = False


@dataclass
class CommandRecognizer:
    """Streaming Follow/Stop recognition: feed frames, get events.

    A pose must be held ``config.hold_s`` to give one event; it fires again only after the
    pose was let go. A Stop arm pose becomes a Stop event only when ``hand_open(frame)``
    says the hand is open (True); ``None`` as the callable means "assume it is open"
    (a source with no depth images), and the event then says so.

    Example:
        >>> rec = CommandRecognizer()
        >>> events = [e for f in open_source("demo:follow") for e in rec.update(f)]  # doctest: +SKIP
    """

    config: CommandConfig = field(default_factory=CommandConfig)
    hand_open: Callable[[SkeletonFrame], bool] | None = None
    _holds: dict = field(default_factory=lambda: {"follow": _Hold(), "stop": _Hold()}, repr=False)

    def reset(self) -> None:
        self._holds = {"follow": _Hold(), "stop": _Hold()}

    def update(self, frame: SkeletonFrame) -> list[CommandEvent]:
        """The events this frame completes (usually none)."""
        m = measure(frame.positions_m[None], self.config, frame.position_confidence[None])
        events = []
        for kind, on in (("follow", bool(m.follow[0])), ("stop", bool(m.stop_arm[0]))):
            hold = self._holds[kind]
            if not on:
                hold.since_s, hold.fired = None, False
                continue
            if hold.since_s is None or frame.t_s < hold.since_s:
                hold.since_s = frame.t_s
            if hold.fired or frame.t_s - hold.since_s + 1e-9 < self.config.hold_s:
                continue
            opened = None
            if kind == "stop" and self.hand_open is not None:
                opened = bool(self.hand_open(frame))
                if not opened:
                    continue        # the paper's "false Stop": keep looking while the arm is held
            hold.fired = True
            events.append(CommandEvent(kind, frame.t_s, hand_open=opened, **m.row(0)))
        return events
