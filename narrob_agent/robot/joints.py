"""Pepper's joints as NAOqi names them: limits, velocity limits and joint groups.

Numbers from ``shared/reference/pepper-kinematics.md`` (Pepper 1.0 URDF). Angles in
radians, velocities in rad/s. Everything that sends angles to a robot clamps with these.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import MappingProxyType

import numpy as np

from narrob_agent.errors import NarrobError

#: (lower, upper) in radians, for the 15 joints the project drives.
JOINT_LIMITS = MappingProxyType({
    "HeadYaw": (-2.08567, 2.08567),
    "HeadPitch": (-0.706858, 0.637045),
    "LShoulderPitch": (-2.08567, 2.08567),
    "LShoulderRoll": (0.00872665, 1.56207),
    "LElbowYaw": (-2.08567, 2.08567),
    "LElbowRoll": (-1.56207, -0.00872665),
    "LWristYaw": (-1.82387, 1.82387),
    "RShoulderPitch": (-2.08567, 2.08567),
    "RShoulderRoll": (-1.56207, -0.00872665),
    "RElbowYaw": (-2.08567, 2.08567),
    "RElbowRoll": (0.00872665, 1.56207),
    "RWristYaw": (-1.82387, 1.82387),
    "HipRoll": (-0.514872, 0.514872),
    "HipPitch": (-1.03847, 1.03847),
    "KneePitch": (-0.514872, 0.514872),
})

#: Maximum joint speeds in rad/s.
VELOCITY_LIMITS = MappingProxyType({
    "HeadYaw": 7.34, "HeadPitch": 9.23,
    "LShoulderPitch": 7.34, "LShoulderRoll": 9.23, "LElbowYaw": 7.34, "LElbowRoll": 9.23,
    "LWristYaw": 17.38,
    "RShoulderPitch": 7.34, "RShoulderRoll": 9.23, "RElbowYaw": 7.34, "RElbowRoll": 9.23,
    "RWristYaw": 17.38,
    "HipRoll": 2.27, "HipPitch": 2.93, "KneePitch": 2.93,
})

JOINT_NAMES: tuple[str, ...] = tuple(JOINT_LIMITS)

#: The joint groups of the gesture pipeline (as in the ROS pepper_dcm bridge).
GROUPS = MappingProxyType({
    "Head": ("HeadYaw", "HeadPitch"),
    "LeftArm": ("LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw"),
    "RightArm": ("RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw"),
    "Legs": ("HipRoll", "HipPitch", "KneePitch"),
})

#: The rest pose: arms down beside the body, elbows slightly bent.
REST_POSE = MappingProxyType({
    "HeadYaw": 0.0, "HeadPitch": -0.2,
    "LShoulderPitch": 1.56, "LShoulderRoll": 0.14, "LElbowYaw": -1.22, "LElbowRoll": -0.52,
    "LWristYaw": 0.0,
    "RShoulderPitch": 1.56, "RShoulderRoll": -0.14, "RElbowYaw": 1.22, "RElbowRoll": 0.52,
    "RWristYaw": 0.0,
    "HipRoll": 0.0, "HipPitch": -0.03, "KneePitch": 0.0,
})

LOWER = np.array([JOINT_LIMITS[n][0] for n in JOINT_NAMES])
UPPER = np.array([JOINT_LIMITS[n][1] for n in JOINT_NAMES])
MAX_SPEED = np.array([VELOCITY_LIMITS[n] for n in JOINT_NAMES])


def resolve(names_or_group: str | Sequence[str]) -> tuple[str, ...]:
    """A group name, a joint name or a list of joint names, as a tuple of joint names."""
    if isinstance(names_or_group, str):
        if names_or_group in GROUPS:
            return GROUPS[names_or_group]
        names: tuple[str, ...] = (names_or_group,)
    else:
        names = tuple(names_or_group)
    for name in names:
        if name not in JOINT_LIMITS:
            raise NarrobError(f"unknown joint or group {name!r}; known groups: {', '.join(GROUPS)}")
    return names


def clamp(name: str, angle: float) -> float:
    """``angle`` clamped to the limits of joint ``name``; NaN or infinity is refused."""
    if not math.isfinite(angle):
        raise NarrobError(f"joint {name}: target {angle!r} is not a finite angle")
    lower, upper = JOINT_LIMITS[name]
    return min(max(float(angle), lower), upper)
