"""Forward kinematics of Pepper, computed by MuJoCo from ``pepper.xml``.

The points are sites of the simulated robot, so what this module says is where the
rendered hand is: there is no second, hand-written chain to drift from the model.
One cached model and its data run ``mj_kinematics`` only (no dynamics, no rendering),
behind a lock so threads may share it.

Frames: ``"torso"`` (the default) is Pepper's torso frame: X forward, Y the robot's left,
Z up, metres, origin at the torso joint centre (0.820 m above the floor at the zero pose).
Leg joints do not move torso-frame points; ``"base"`` is the frame of the base on the
floor (X forward, Y left, Z up, origin under the knee), in which they do.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.robot.joints import JOINT_LIMITS, JOINT_NAMES, LOWER, REST_POSE, UPPER, clamp
from narrob_agent.robot.model import EXTRA_POINTS, FK_POINTS, ids, load_model, mujoco

FRAMES: tuple[str, ...] = ("torso", "base")
_REST = np.array([REST_POSE[n] for n in JOINT_NAMES])


class _Kinematics:
    """The cached model, its data and the addresses forward kinematics needs."""

    def __init__(self) -> None:
        self.model = load_model()
        self.data = mujoco.MjData(self.model)
        joints = ids(self.model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAMES)
        self.qpos = self.model.jnt_qposadr[joints].copy()
        names = FK_POINTS + EXTRA_POINTS
        self.sites = dict(zip(names, ids(self.model, mujoco.mjtObj.mjOBJ_SITE, names)))
        self.torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "Torso")
        self.lock = threading.Lock()

    def site_ids(self, points: Sequence[str]) -> list[int]:
        try:
            return [self.sites[p] for p in points]
        except KeyError as exc:
            raise NarrobError(f"forward kinematics: unknown point {exc.args[0]!r}; "
                              f"known: {', '.join(self.sites)}") from None

    def points(self, q: np.ndarray, site_ids: list[int], frame: str) -> np.ndarray:
        """The sites' positions (len(site_ids) x 3) for joint vector ``q``; hold the lock."""
        d = self.data
        d.qpos[self.qpos] = q
        mujoco.mj_kinematics(self.model, d)
        pos = d.site_xpos[site_ids]
        if frame == "base":  # the base joints stay at zero here: world frame == base frame
            return pos.copy()
        # world -> torso: R^T (p - o), written for row vectors as (p - o) @ R
        return (pos - d.xpos[self.torso]) @ d.xmat[self.torso].reshape(3, 3)


_state: _Kinematics | None = None
_state_lock = threading.Lock()


def _kinematics() -> _Kinematics:
    global _state
    if _state is None:
        with _state_lock:
            if _state is None:
                _state = _Kinematics()
    return _state


def _check_frame(frame: str) -> None:
    if frame not in FRAMES:
        raise NarrobError(f"forward kinematics: unknown frame {frame!r}; known: {', '.join(FRAMES)}")


def joint_vector(angles: Mapping[str, float]) -> np.ndarray:
    """Angles by name as a vector in JOINT_NAMES order: REST_POSE where missing, clamped.

    Unknown joint names and NaN or infinite angles raise :class:`NarrobError`.
    """
    q = _REST.copy()
    for name, angle in angles.items():
        if name not in JOINT_LIMITS:
            raise NarrobError(f"forward kinematics: unknown joint {name!r}")
        q[JOINT_NAMES.index(name)] = clamp(name, angle)
    return q


def forward_kinematics(angles: Mapping[str, float], *, points: Sequence[str] = FK_POINTS,
                       frame: str = "torso") -> dict[str, np.ndarray]:
    """Where Pepper's head, neck, torso, shoulders, elbows, wrists and hands are.

    Args:
        angles: NAOqi joint angles in radians by name; missing joints take REST_POSE
            values, out-of-range ones are clamped to the limits (as the robot would).
        points: Which points: by default :data:`~narrob_agent.robot.model.FK_POINTS`
            (Head, Neck, Torso, L/R Shoulder, Elbow, Wrist, Hand); also any of
            :data:`~narrob_agent.robot.model.EXTRA_POINTS` (Face, LThumb, RThumb, Base).
        frame: ``"torso"`` or ``"base"`` (see the module docstring).

    Returns:
        Each point's position, a length-3 array in metres.

    Raises:
        NarrobError: an unknown joint, point or frame, or a NaN or infinite angle.
    """
    _check_frame(frame)
    q = joint_vector(angles)
    kin = _kinematics()
    sites = kin.site_ids(points)
    with kin.lock:
        pos = kin.points(q, sites, frame)
    return {name: pos[i] for i, name in enumerate(points)}


def forward_kinematics_batch(poses: np.ndarray | Iterable[Mapping[str, float]], *,
                             points: Sequence[str] = FK_POINTS,
                             frame: str = "torso") -> dict[str, np.ndarray]:
    """:func:`forward_kinematics` for many poses at once: each point as an N x 3 array.

    ``poses`` is an N x 15 array of angles in JOINT_NAMES order (clamped; NaN refused)
    or an iterable of mappings as :func:`forward_kinematics` takes.
    """
    _check_frame(frame)
    if isinstance(poses, np.ndarray):
        q = np.asarray(poses, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(JOINT_NAMES):
            raise NarrobError(f"forward kinematics: poses of shape {q.shape}, expected N x {len(JOINT_NAMES)}")
        if not np.isfinite(q).all():
            row = int(np.argwhere(~np.isfinite(q))[0][0])
            raise NarrobError(f"forward kinematics: pose {row} has a NaN or infinite angle")
        q = np.clip(q, LOWER, UPPER)
    else:
        q = np.array([joint_vector(p) for p in poses]).reshape(-1, len(JOINT_NAMES))
    kin = _kinematics()
    sites = kin.site_ids(points)
    out = np.empty((len(points), len(q), 3))
    with kin.lock:
        for row, vector in enumerate(q):
            out[:, row] = kin.points(vector, sites, frame)
    return {name: out[i] for i, name in enumerate(points)}
