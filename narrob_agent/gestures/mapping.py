"""From skeleton positions to Pepper joint angles (paper section 3.1.1).

Two variants, both vectorised over (n, 15, 3) batches:

- ``exact`` (the default): Pepper's own arm kinematics. A body frame is built from the
  shoulders and the torso (X forward, Y the person's left, Z up; the Kinect camera's axes
  for a person facing it are -z, -x, +y), each upper arm and forearm is expressed in it and
  inverted through the chain pitch(Y) -> roll(Z) -> elbow yaw(X') -> elbow roll(Z'). Head yaw
  comes from the head's orientation quaternion when its confidence allows (positions alone
  cannot see it). Where an angle is undefined, shoulder pitch with the arm straight out
  sideways fades to 0 and elbow yaw with the arm straight holds its previous value.
- ``paper``: equations 1-5 exactly as printed, in the camera frame (the right arm by the
  paper's "same with some signs changed", i.e. the left-arm equations on the mirrored
  skeleton, mirrored back). ``docs/mapping.md`` measures where it disagrees with Pepper.

Angles come out in the record order (LeftArm 5, RightArm 5, Head 2), NaN for a part whose
joints are not tracked; :class:`~narrob_agent.gestures.pipeline.GesturePipeline` holds,
smooths, mirrors and limits them before anything reaches a robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.gestures.records import RECORD_JOINTS
from narrob_agent.gestures.skeleton import MIN_CONFIDENCE, PART_JOINTS, J, SkeletonFrame, part_valid

VARIANTS = ("exact", "paper")
#: Pepper's arm, beyond straight links (pepper-kinematics.md): the elbow sits 15 mm out from
#: the upper-arm axis (an angle of atan(0.015 / 0.1812) seen from the shoulder) and the elbow
#: frame is pitched by -0.157079 rad. Used with ``pepper_offsets=True``.
_ELBOW_OFFSET_ANGLE = math.atan2(0.015, 0.1812)
_ELBOW_FRAME_PITCH = 0.157079
#: Column of each joint in a (n, 12) angle array.
COL = {name: i for i, name in enumerate(RECORD_JOINTS)}


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / norm


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _hold(values: np.ndarray, hold: np.ndarray, previous: float | None,
          usable: np.ndarray | None = None) -> np.ndarray:
    """Forward-fill ``values`` where ``hold`` is set (from ``previous`` before the first good one).

    As in streaming, with no ``previous`` the first ``usable`` value is kept and held from.
    """
    if not hold.any():
        return values
    if (previous is None or not math.isfinite(previous)) and usable is not None and usable.any():
        hold = hold.copy()
        hold[int(np.argmax(usable))] = False
    n = len(values)
    idx = np.where(~hold, np.arange(n), -1)
    idx = np.maximum.accumulate(idx)
    out = values[np.maximum(idx, 0)]
    if previous is not None and math.isfinite(previous):
        out = np.where(idx < 0, previous, out)
    else:
        out = np.where(idx < 0, values, out)   # nothing to hold yet: keep what was measured
    return out


def body_frames(pos: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations whose rows are the body's X (forward), Y (left), Z (up) in camera axes."""
    y = _unit(pos[:, J.LEFT_SHOULDER] - pos[:, J.RIGHT_SHOULDER])
    up = pos[:, J.NECK] - pos[:, J.TORSO]
    z = _unit(up - _dot(up, y)[:, None] * y)
    x = np.cross(y, z)
    return np.stack([x, y, z], 1)


def mirror_angles(angles):
    """The mirror image of a pose: arms swapped, every angle but shoulder pitch negated.

    Head yaw is negated; head pitch (a nod) is its own mirror image and is kept. Accepts a
    (..., 12) array in record order or a mapping of NAOqi joint names to angles.
    """
    if isinstance(angles, dict) or hasattr(angles, "keys"):
        out = {}
        for name, value in angles.items():
            if name.startswith(("L", "R")) and name[1:] in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw",
                                                            "ElbowRoll", "WristYaw", "Hand"):
                other = ("R" if name[0] == "L" else "L") + name[1:]
                keep = name.endswith("ShoulderPitch") or name.endswith("Hand")
                out[other] = value if keep else -value
            elif name == "HeadYaw":
                out[name] = -value
            else:
                out[name] = value
        return out
    a = np.asarray(angles, dtype=float)
    if a.shape[-1] != 12:
        raise NarrobError(f"mirror_angles: expected 12 angles in record order, got shape {a.shape}")
    out = np.empty_like(a)
    out[..., 0:5] = -a[..., 5:10]
    out[..., 5:10] = -a[..., 0:5]
    out[..., 0] = a[..., 5]
    out[..., 5] = a[..., 0]
    out[..., 10] = -a[..., 10]
    out[..., 11] = a[..., 11]
    return out


@dataclass(frozen=True, eq=False)
class MappedFrames:
    """Angles (n, 12) in record order (NaN for untracked parts) and validity (n, 3): left arm, right arm, head."""

    angles_rad: np.ndarray
    valid: np.ndarray

    @property
    def tracked(self) -> np.ndarray:
        return np.asarray(self.valid.all(-1))


def _identity_quaternions(n: int) -> np.ndarray:
    quat = np.zeros((n, 15, 4))
    quat[:, :, 0] = 1.0
    return quat


class SkeletonMapper:
    """Skeleton positions to Pepper angles, estimator-style: the constructor only stores settings.

    Parameters
    ----------
    variant : "exact" (Pepper's kinematics, default) or "paper" (equations 1-5 as printed).
    wrist_yaw_rad : the wrist yaw sent for both arms (the paper sets 0).
    head_pitch : "zero" (the paper) or "orientation" (from the head quaternion when trusted).
    min_confidence : joints below this position confidence count as untracked.
    min_orientation_confidence : the head quaternion is used at or above this confidence;
        otherwise head yaw is 0 (positions cannot show it).
    singular_roll_rad : with |shoulder roll| above this the arm points almost straight
        sideways and shoulder pitch is undefined; the exact variant fades it to 0 over the
        next 0.1 rad (stateless, continuous; elbow yaw compensates).
    straight_elbow_rad : with the elbow bent less than this, elbow yaw is undefined; held.
    pepper_offsets : also undo Pepper's elbow offset and pitched elbow frame (exact variant),
        so that the real (and simulated) robot's segments point along the person's; off by
        default, as the paper and the straight-link round trip leave them out.
    """

    def __init__(self, variant: str = "exact", wrist_yaw_rad: float = 0.0, head_pitch: str = "zero",
                 min_confidence: float = MIN_CONFIDENCE, min_orientation_confidence: float = 0.5,
                 singular_roll_rad: float = 1.40, straight_elbow_rad: float = 0.15,
                 pepper_offsets: bool = False):
        self.variant = variant
        self.wrist_yaw_rad = wrist_yaw_rad
        self.head_pitch = head_pitch
        self.min_confidence = min_confidence
        self.min_orientation_confidence = min_orientation_confidence
        self.singular_roll_rad = singular_roll_rad
        self.straight_elbow_rad = straight_elbow_rad
        self.pepper_offsets = pepper_offsets
        self._previous: np.ndarray | None = None

    def get_params(self) -> dict:
        return {k: getattr(self, k) for k in ("variant", "wrist_yaw_rad", "head_pitch", "min_confidence",
                                              "min_orientation_confidence", "singular_roll_rad",
                                              "straight_elbow_rad", "pepper_offsets")}

    def _check(self) -> None:
        if self.variant not in VARIANTS:
            raise NarrobError(f"mapping variant {self.variant!r}: expected one of {', '.join(VARIANTS)}")
        if self.head_pitch not in ("zero", "orientation"):
            raise NarrobError(f"head_pitch {self.head_pitch!r}: expected 'zero' or 'orientation'")

    def reset(self) -> SkeletonMapper:
        """Forget the held values of the streaming path."""
        self._previous = None
        return self

    # -- public paths -------------------------------------------------------------------

    def map_frames(self, positions_m, quaternions=None, position_confidence=None,
                   orientation_confidence=None, part_validity: np.ndarray | None = None) -> MappedFrames:
        """Map a batch (a time sequence) of skeletons: positions (n, 15, 3) in metres.

        ``part_validity`` (n, 3) is :func:`~narrob_agent.gestures.skeleton.part_valid` of the
        same frames at this mapper's ``min_confidence``, when the caller has it already."""
        return self._map(positions_m, quaternions, position_confidence, orientation_confidence, None,
                         part_validity)

    def map_frame(self, frame: SkeletonFrame) -> MappedFrames:
        """Map one frame of a stream, holding undefined angles from the previous frame."""
        if self.variant == "exact":
            # The live path: the same formulas on Python floats, several times quicker than
            # numpy on 1-row arrays (tests check it against the batch path).
            self._check()
            out = self._exact_one(frame)
        else:
            out = self._map(frame.positions_m[None], frame.quaternions[None], frame.position_confidence[None],
                            frame.orientation_confidence[None], self._previous)
        row = out.angles_rad[0]
        if self._previous is None:
            self._previous = row.copy()
        else:
            self._previous = np.where(np.isfinite(row), row, self._previous)
        return out

    # -- the work -----------------------------------------------------------------------

    def _map(self, positions_m, quaternions, position_confidence, orientation_confidence,
             previous: np.ndarray | None, part_validity: np.ndarray | None = None) -> MappedFrames:
        self._check()
        pos = np.asarray(positions_m, dtype=float)
        if pos.ndim != 3 or pos.shape[1:] != (15, 3):
            raise NarrobError(f"skeleton positions have shape {pos.shape}, expected (n, 15, 3)")
        n = len(pos)
        valid = part_valid(pos, position_confidence, self.min_confidence) if part_validity is None \
            else np.array(part_validity, dtype=bool)
        quat = _identity_quaternions(n) if quaternions is None else np.asarray(quaternions, float)
        oconf = np.zeros((n, 15)) if orientation_confidence is None else np.asarray(orientation_confidence, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            if self.variant == "exact":
                angles = self._exact(pos, quat, oconf, previous, valid)
            else:
                angles = self._paper(pos)
        angles[:, COL["LWristYaw"]] = self.wrist_yaw_rad
        angles[:, COL["RWristYaw"]] = self.wrist_yaw_rad
        for part, cols in ((0, slice(0, 5)), (1, slice(5, 10)), (2, slice(10, 12))):
            bad = ~valid[:, part] | ~np.isfinite(angles[:, cols]).all(-1)
            angles[bad, cols] = np.nan
            valid[:, part] &= ~bad
        return MappedFrames(angles, valid)

    def _exact(self, pos: np.ndarray, quat: np.ndarray, oconf: np.ndarray, previous, valid) -> np.ndarray:
        # On x, y, z columns of (n,) arrays: the same formulas as _exact_one, and several
        # times quicker than (n, 3) arrays with einsum and norms (``narrob map`` runs this).
        n = len(pos)

        def joint(j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return pos[:, j, 0], pos[:, j, 1], pos[:, j, 2]

        def sub(a, b):
            return a[0] - b[0], a[1] - b[1], a[2] - b[2]

        def dot(a, b):
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

        def unit(a):
            norm = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
            return a[0] / norm, a[1] / norm, a[2] / norm

        ls, rs = joint(J.LEFT_SHOULDER), joint(J.RIGHT_SHOULDER)
        y = unit(sub(ls, rs))
        up = sub(joint(J.NECK), joint(J.TORSO))
        k = dot(up, y)
        z = unit((up[0] - k * y[0], up[1] - k * y[1], up[2] - k * y[2]))
        x = (y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0])

        def body(v):
            return dot(x, v), dot(y, v), dot(z, v)

        out = np.zeros((n, 12))
        for side, (s_i, e_i, h_i), base in (("L", (J.LEFT_SHOULDER, J.LEFT_ELBOW, J.LEFT_HAND), 0),
                                            ("R", (J.RIGHT_SHOULDER, J.RIGHT_ELBOW, J.RIGHT_HAND), 5)):
            elbow = joint(e_i)
            u = unit(body(sub(elbow, joint(s_i))))
            f = unit(body(sub(joint(h_i), elbow)))
            roll = np.arcsin(np.clip(u[1], -1.0, 1.0))
            pitch = np.arctan2(-u[2], u[0])
            # Arm straight out sideways: the pitch axis and the arm nearly coincide and pitch
            # is noise. Fade it to 0 (the paper's choice, right for a T-pose) across
            # [singular_roll_rad, +0.1]; elbow yaw below is computed with the pitch actually
            # used, so the forearm still points where the person's does.
            fade = np.clip((np.abs(roll) - self.singular_roll_rad) / 0.1, 0.0, 1.0)
            pitch = pitch * (1.0 - fade * fade * (3 - 2 * fade))
            if self.pepper_offsets:
                # Aim the robot's shoulder->elbow line (15 mm off its roll axis) along u.
                roll = roll - (_ELBOW_OFFSET_ANGLE if side == "L" else -_ELBOW_OFFSET_ANGLE)
            # Forearm in the upper-arm frame: undo pitch (about Y) then roll (about Z).
            cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
            fx1 = cp * f[0] - sp * f[2]
            lz = sp * f[0] + cp * f[2]
            ly = -sr * fx1 + cr * f[1]
            if self.pepper_offsets:
                # Undo the elbow frame's pitch too; the bend is then measured from its axis.
                lx = cr * fx1 + sr * f[1]
                ct, st = math.cos(_ELBOW_FRAME_PITCH), math.sin(_ELBOW_FRAME_PITCH)
                lx, lz = ct * lx + st * lz, -st * lx + ct * lz
                bend = np.arccos(np.clip(lx, -1.0, 1.0))
            else:
                # The bend is the angle between the measured segments themselves (not the
                # faded pitch's frame), so elbow roll stays exact where pitch was faded.
                bend = np.arccos(np.clip(dot(u, f), -1.0, 1.0))
            if side == "L":
                elbow_roll, elbow_yaw = -bend, np.arctan2(-lz, -ly)
            else:
                elbow_roll, elbow_yaw = bend, np.arctan2(lz, ly)
            straight = ~(bend >= self.straight_elbow_rad)
            prev = None if previous is None else previous[base + 2]
            # Hold from the last frame where this arm was tracked and bent.
            usable = np.isfinite(elbow_yaw) & valid[:, base // 5]
            elbow_yaw = _hold(elbow_yaw, straight | ~usable, prev, usable)
            out[:, base + 0] = pitch
            out[:, base + 1] = roll
            out[:, base + 2] = elbow_yaw
            out[:, base + 3] = elbow_roll
        # Head: the facing direction is the quaternion's image of "toward the sensor" (-z).
        trusted = oconf[:, J.HEAD] >= self.min_orientation_confidence
        if trusted.any():
            qw, qx, qy, qz = (quat[:, J.HEAD, i] for i in range(4))
            fb = body((-2 * (qx * qz + qw * qy), -2 * (qy * qz - qw * qx), -(1 - 2 * (qx * qx + qy * qy))))
            out[:, 10] = np.where(trusted, np.arctan2(fb[1], fb[0]), 0.0)
            if self.head_pitch == "orientation":
                out[:, 11] = np.where(trusted, np.arctan2(-fb[2], np.hypot(fb[0], fb[1])), 0.0)
        return out

    def _exact_one(self, frame: SkeletonFrame) -> MappedFrames:
        pos = frame.positions_m.tolist()
        conf = frame.position_confidence.tolist()
        ok = [all(math.isfinite(c) for c in p) and abs(p[0]) + abs(p[1]) + abs(p[2]) > 1e-9
              and (conf[i] if math.isfinite(conf[i]) else 0.0) >= self.min_confidence
              for i, p in enumerate(pos)]
        valid = [all(ok[j] for j in PART_JOINTS[part]) for part in ("left_arm", "right_arm", "head")]
        nan = float("nan")
        out = [nan] * 12

        def sub(a, b):
            return (a[0] - b[0], a[1] - b[1], a[2] - b[2])

        def dot(a, b):
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

        def unit(a):
            n = math.sqrt(dot(a, a))
            return (a[0] / n, a[1] / n, a[2] / n) if n > 0 else (nan, nan, nan)

        if any(valid):
            y = unit(sub(pos[J.LEFT_SHOULDER], pos[J.RIGHT_SHOULDER]))
            up = sub(pos[J.NECK], pos[J.TORSO])
            k = dot(up, y)
            z = unit((up[0] - k * y[0], up[1] - k * y[1], up[2] - k * y[2]))
            x = (y[1] * z[2] - y[2] * z[1], y[2] * z[0] - y[0] * z[2], y[0] * z[1] - y[1] * z[0])

            def body(v):
                return (dot(x, v), dot(y, v), dot(z, v))

            prev = self._previous
            for part, (s_i, e_i, h_i), base, left in ((0, (J.LEFT_SHOULDER, J.LEFT_ELBOW, J.LEFT_HAND), 0, True),
                                                      (1, (J.RIGHT_SHOULDER, J.RIGHT_ELBOW, J.RIGHT_HAND), 5, False)):
                if not valid[part]:
                    continue
                u = unit(body(sub(pos[e_i], pos[s_i])))
                f = unit(body(sub(pos[h_i], pos[e_i])))
                if not all(math.isfinite(c) for c in u + f):
                    continue
                roll = math.asin(min(1.0, max(-1.0, u[1])))
                pitch = math.atan2(-u[2], u[0])
                fade = min(1.0, max(0.0, (abs(roll) - self.singular_roll_rad) / 0.1))
                pitch *= 1.0 - fade * fade * (3 - 2 * fade)
                if self.pepper_offsets:
                    roll -= _ELBOW_OFFSET_ANGLE if left else -_ELBOW_OFFSET_ANGLE
                cp, sp, cr, sr = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
                fx1 = cp * f[0] - sp * f[2]
                lz = sp * f[0] + cp * f[2]
                ly = -sr * fx1 + cr * f[1]
                if self.pepper_offsets:
                    lx = cr * fx1 + sr * f[1]
                    ct, st = math.cos(_ELBOW_FRAME_PITCH), math.sin(_ELBOW_FRAME_PITCH)
                    lx, lz = ct * lx + st * lz, -st * lx + ct * lz
                    bend = math.acos(min(1.0, max(-1.0, lx)))
                else:
                    bend = math.acos(min(1.0, max(-1.0, dot(u, f))))
                yaw = math.atan2(-lz, -ly) if left else math.atan2(lz, ly)
                if not bend >= self.straight_elbow_rad and prev is not None and math.isfinite(prev[base + 2]):
                    yaw = float(prev[base + 2])
                out[base:base + 5] = [pitch, roll, yaw, -bend if left else bend, self.wrist_yaw_rad]
            if valid[2]:
                qw, qx, qy, qz = frame.quaternions[J.HEAD].tolist()
                facing = (-2 * (qx * qz + qw * qy), -2 * (qy * qz - qw * qx), -(1 - 2 * (qx * qx + qy * qy)))
                fb = body(facing)
                trusted = frame.orientation_confidence[J.HEAD] >= self.min_orientation_confidence
                out[10] = math.atan2(fb[1], fb[0]) if trusted else 0.0
                if self.head_pitch == "orientation" and trusted:
                    out[11] = math.atan2(-fb[2], math.hypot(fb[0], fb[1]))
                else:
                    out[11] = 0.0
        angles = np.array([out])
        flags = np.array([valid])
        for part, cols in ((0, slice(0, 5)), (1, slice(5, 10)), (2, slice(10, 12))):
            if not np.isfinite(angles[0, cols]).all():
                angles[0, cols] = np.nan
                flags[0, part] = False
        return MappedFrames(angles, flags)

    @staticmethod
    def _paper_left(pos: np.ndarray, s_i: int, e_i: int, w_i: int) -> np.ndarray:
        """Equations 1-4 as printed, camera frame, for the arm (shoulder, elbow, wrist) given."""
        se = _unit(pos[:, e_i] - pos[:, s_i])
        ew = _unit(pos[:, w_i] - pos[:, e_i])
        sr = np.pi / 2 - np.arccos(np.clip(-se[:, 0], -1, 1))                               # (1)
        sp = np.pi - np.mod(1.5 * np.pi + np.arctan2(se[:, 2], se[:, 1]), 2 * np.pi)        # (2)
        sp = np.where(sr > 1.3, 0.0, sp)                                                    # the SR > 1.3 rule
        er = np.pi / 2 + np.arccos(np.clip(_dot(ew, se), -1, 1))                             # (3)
        ey = np.pi - np.mod(1.5 * np.pi + np.arctan2(ew[:, 2], ew[:, 1]), 2 * np.pi) - sp   # (4)
        return np.stack([sp, sr, ey, er], -1)

    def _paper(self, pos: np.ndarray) -> np.ndarray:
        n = len(pos)
        out = np.zeros((n, 12))
        out[:, 0:4] = self._paper_left(pos, J.LEFT_SHOULDER, J.LEFT_ELBOW, J.LEFT_HAND)
        # "The right arm is almost the same ... some angles have the opposite sign": the
        # left-arm equations on the mirror image (x -> -x), then the mirror's sign changes.
        flipped = pos * np.array([-1.0, 1.0, 1.0])
        right = self._paper_left(flipped, J.RIGHT_SHOULDER, J.RIGHT_ELBOW, J.RIGHT_HAND)
        out[:, 5] = right[:, 0]
        out[:, 6:9] = -right[:, 1:4]
        hn = pos[:, J.HEAD] - pos[:, J.NECK]
        out[:, 10] = -np.arctan2(hn[:, 2], hn[:, 1]) - np.pi / 2                              # (5)
        out[:, 11] = 0.0
        return out
