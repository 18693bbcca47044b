"""The gesture module (paper section 3.1): from a tracked person to Pepper's arms and head.

Sources of skeleton frames (a NiTE stream, JSON lines, Kinect v2/v1 files, built-in demo
performers) feed a mapping from joint positions to NAOqi angles (Pepper's exact kinematics
or the paper's equations 1-5), a line-of-best-fit smoother with spike rejection, the
mirror, and Pepper's joint and velocity limits. On top: the three modes (mimic, pose,
playback), the records they write and read, and DTW distances between gestures.

>>> from narrob_agent.gestures import open_source, GesturePipeline
>>> commands = GesturePipeline().run(list(open_source("demo:wave")))   # doctest: +SKIP
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from narrob_agent._lazy import lazy_exports

if TYPE_CHECKING:
    from narrob_agent.gestures.commands import CommandConfig, CommandEvent, CommandRecognizer
    from narrob_agent.gestures.dtw import closest_gesture, dtw_distance, rank_gestures
    from narrob_agent.gestures.filters import Limiter, LineOfBestFit
    from narrob_agent.gestures.mapping import SkeletonMapper, mirror_angles
    from narrob_agent.gestures.modes import TPOSE, mimic, playback, pose, pose_distance
    from narrob_agent.gestures.pipeline import GesturePipeline
    from narrob_agent.gestures.records import (
        Mode0Frame, Mode1Frame, Recording, load_recording, recording_from_json, recording_to_json, save_recording,
    )
    from narrob_agent.gestures.skeleton import NITE_JOINTS, SkeletonFrame
    from narrob_agent.gestures.sources import open_source

#: Where each public name lives. Modules load on first use, so ``narrob map`` (sources,
#: pipeline) does not pay for the modes, the recognizer and DTW at start-up.
_HOME = {
    "CommandConfig": "commands", "CommandEvent": "commands", "CommandRecognizer": "commands",
    "closest_gesture": "dtw", "dtw_distance": "dtw", "rank_gestures": "dtw",
    "Limiter": "filters", "LineOfBestFit": "filters", "SkeletonMapper": "mapping", "mirror_angles": "mapping",
    "TPOSE": "modes", "mimic": "modes", "playback": "modes", "pose": "modes", "pose_distance": "modes",
    "GesturePipeline": "pipeline", "Mode0Frame": "records", "Mode1Frame": "records", "Recording": "records",
    "load_recording": "records", "recording_from_json": "records", "recording_to_json": "records",
    "save_recording": "records", "NITE_JOINTS": "skeleton", "SkeletonFrame": "skeleton", "open_source": "sources",
}


__getattr__, __dir__ = lazy_exports(__name__, _HOME)


__all__ = [
    "open_source", "SkeletonFrame", "NITE_JOINTS", "SkeletonMapper", "LineOfBestFit", "Limiter",
    "GesturePipeline", "mirror_angles", "Recording", "Mode0Frame", "Mode1Frame", "load_recording",
    "save_recording", "recording_from_json", "recording_to_json", "mimic", "pose", "playback",
    "pose_distance", "TPOSE", "dtw_distance", "closest_gesture", "rank_gestures",
    "CommandConfig", "CommandEvent", "CommandRecognizer",
]
# The open-hand classifier (narrob_agent.gestures.hand) needs scikit-learn: import it from there.
