"""The starting library the project makes itself: designed key poses, their recordings, the
labels and emotions of each gesture, and the story domain of ``kb/stories/``.

Each gesture is a list of key poses (joint angles in NAOqi names, each relative to the
previous pose, starting and ending at the rest pose) with the time to reach it. The
recording interpolates between key poses with a minimum-jerk profile at 30 frames/s; a
segment too short for its joints' speed limits is stretched so no joint moves faster than
:data:`SPEED_SHARE` of its limit. Nothing is copied from existing animations.

``build_library(folder)`` writes a complete knowledge base (``narrob.owl`` plus
``recordings/``) into ``folder``; ``scripts/make_gesture_library.py`` calls it for
``kb/owl/``. Output is reproducible: fixed times, fixed evaluators, fixed order.

Recordings hold the arms and the head, and the hip and knee of a design that moves them (the
bow bends from the hip, a small gesture crouches a little): the record format's optional
``Legs``, which the player and the NAOqi simulator's animations move like any other joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.robot.joints import GROUPS, JOINT_LIMITS, REST_POSE, VELOCITY_LIMITS

#: Frames per second of the generated recordings.
FPS = 30
#: Share of each joint's speed limit a designed gesture may use.
SPEED_SHARE = 0.6
#: Capture time of every generated recording's first frame (keeps the output reproducible).
START = datetime(2026, 12, 13, 9, 0, 0)
#: Who labelled the starting library (two designers, so agreement is visible).
EVALUATORS = ("designer-a", "designer-b")

_REST = dict(REST_POSE)


@dataclass(frozen=True)
class Design:
    """One designed gesture: key poses and what it means."""

    name: str
    labels: tuple[tuple[str, str], ...]   # (label text, evaluator)
    types: tuple[str, ...]
    emotions: tuple[str, ...]
    keys: tuple[tuple[float, dict], ...]  # (seconds to reach the pose, joint overrides)
    description: str
    synsets: tuple[tuple[str, str], ...] = ()  # (label text, pinned synset) where WordNet's first sense misleads


A, B = EVALUATORS

# Right-arm poses used by several gestures (NAOqi signs: RShoulderRoll < 0 is outward,
# RElbowRoll > 0 bends the elbow, ShoulderPitch 0 is arm forward, negative raises it).
_R_RAISED = {"RShoulderPitch": -0.6, "RShoulderRoll": -0.45, "RElbowYaw": 1.6, "RElbowRoll": 0.5, "RWristYaw": 0.0}
_R_FORWARD = {"RShoulderPitch": 0.15, "RShoulderRoll": -0.08, "RElbowYaw": 1.3, "RElbowRoll": 0.05}
# Found by a numerical inverse kinematics over robot.kinematics (hand site at a target point):
# the hand high beside the head; low and forward, palm up; curled back to the chest; a fist
# forward at head height; flat at the brow.
_R_HIGH = {"RShoulderPitch": -0.9, "RShoulderRoll": -0.7, "RElbowYaw": 1.6, "RElbowRoll": 0.45, "RWristYaw": -0.3}
_R_LOW_PALM_UP = {"RShoulderPitch": 0.75, "RShoulderRoll": -0.1, "RElbowYaw": 1.9, "RElbowRoll": 0.26,
                  "RWristYaw": 1.5}
_R_CURLED = {"RShoulderPitch": 0.67, "RShoulderRoll": -0.3, "RElbowYaw": 1.9, "RElbowRoll": 1.5, "RWristYaw": 1.5}
_R_KNOCK = {"RShoulderPitch": -0.33, "RShoulderRoll": -0.01, "RElbowYaw": -0.36, "RElbowRoll": 0.42,
            "RWristYaw": 1.65}
_R_BROW = {"RShoulderPitch": -1.11, "RShoulderRoll": -0.1, "RElbowYaw": -0.32, "RElbowRoll": 1.04, "RWristYaw": -1.47}


def _both(pitch: float, roll: float, yaw: float, elbow: float, wrist: float = 0.0) -> dict:
    """A symmetric pose of both arms, given in left-arm signs."""
    return {"LShoulderPitch": pitch, "LShoulderRoll": roll, "LElbowYaw": yaw, "LElbowRoll": elbow,
            "LWristYaw": wrist, "RShoulderPitch": pitch, "RShoulderRoll": -roll, "RElbowYaw": -yaw,
            "RElbowRoll": -elbow, "RWristYaw": -wrist}


DESIGNS: tuple[Design, ...] = (
    Design("WaveGesture", (("hello", A), ("wave", B), ("hello", B), ("goodbye", A), ("farewell", B),
                           ("good day", A), ("good morning", B), ("good morrow", A), ("greet", B),
                           ("take leave", A), ("welcome", B)), ("emblem",), ("joy",),
           ((0.5, _R_HIGH), (0.3, {"RShoulderRoll": -0.95, "RElbowRoll": 0.7}),
            (0.3, {"RShoulderRoll": -0.45, "RElbowRoll": 0.2}), (0.3, {"RShoulderRoll": -0.95, "RElbowRoll": 0.7}),
            (0.3, {"RShoulderRoll": -0.45, "RElbowRoll": 0.2}), (0.5, _REST)),
           "Right hand high beside the head, palm to the listener, swung from side to side."),
    Design("ComeHereGesture", (("come here", A), ("come here", B), ("beckon", B), ("come", A), ("come in", B),
                               ("come with me", A), ("come along", B), ("invite", B)), ("emblem", "deictic"),
           ("joy", "neutral"),
           ((0.45, _R_LOW_PALM_UP), (0.3, _R_CURLED), (0.3, _R_LOW_PALM_UP), (0.3, _R_CURLED), (0.45, _REST)),
           "Right forearm low and forward, palm up, curled back towards the chest twice."),
    Design("ThunderGesture", (("thunder", A), ("thunder", B), ("storm", B), ("lightning", A), ("tempest", B)),
           ("iconic", "metaphoric"), ("fear", "anger", "surprise"),
           ((0.45, {**_both(-1.1, 1.0, -0.5, -0.05), "HeadPitch": -0.3}),
            (0.15, {"LShoulderRoll": 1.1, "RShoulderRoll": -1.1}),
            (0.15, {"LShoulderRoll": 0.95, "RShoulderRoll": -0.95}),
            (0.3, {}), (0.6, _REST)),
           "Both arms thrown up and apart, head up, a short shudder, then down."),
    Design("HearGesture", (("hear", A), ("listen", B), ("listen", A), ("hark", B)), ("iconic",),
           ("surprise", "fear", "neutral"),
           ((0.6, {"RShoulderPitch": -0.7, "RShoulderRoll": -0.4, "RElbowYaw": 1.08, "RElbowRoll": 1.56,
                   "RWristYaw": 0.0, "HeadYaw": 0.4, "HeadPitch": 0.05}),
            (0.8, {"HeadYaw": 0.5}), (0.6, _REST)),
           "Right hand cupped behind the right ear, the head turned to offer that ear, held while listening."),
    Design("CryGesture", (("cry", A), ("cry", B), ("weep", B), ("sob", A), ("tears", B), ("bewail", A),
                          ("lament", B)), ("iconic",), ("sadness",),
           ((0.6, {**_both(-0.98, 0.21, 0.27, -1.45, 1.39), "HeadPitch": 0.35, "HipPitch": -0.15}),
            (0.3, {"HeadPitch": 0.45, "LShoulderPitch": -0.9, "RShoulderPitch": -0.9}),
            (0.3, {"HeadPitch": 0.32, "LShoulderPitch": -1.0, "RShoulderPitch": -1.0}),
            (0.3, {"HeadPitch": 0.45}), (0.6, _REST)),
           "Both hands to the face, head down, the shoulders shaking with sobs.",
           synsets=(("cry", "cry.v.02"),)),
    Design("PointGesture", (("point", A), ("point", B), ("look there", A)), ("deictic",), ("neutral", "anger"),
           ((0.5, {**_R_FORWARD, "RShoulderPitch": 0.05, "HeadYaw": -0.2}), (0.6, {}), (0.5, _REST)),
           "Right arm stretched forward at shoulder height, head turned the same way."),
    Design("BowGesture", (("bow", A), ("bow", B), ("thank", B), ("curtsey", A), ("kneel", B)), ("emblem",),
           ("neutral", "joy"),
           ((0.6, {"RShoulderPitch": 0.9, "RShoulderRoll": -0.1, "RElbowYaw": 1.6, "RElbowRoll": 1.4,
                   "LShoulderPitch": 1.7, "HeadPitch": 0.15, "HipPitch": -0.55, "KneePitch": 0.12}),
            (0.7, {"HeadPitch": 0.3}), (0.6, _REST)),
           "A bow from the hip (HipPitch forward, the knee balancing), right hand to the chest, head low."),
    Design("YesGesture", (("yes", A), ("nod", B), ("yes", B)), ("emblem",), ("joy", "neutral"),
           ((0.3, {"HeadPitch": 0.3}), (0.3, {"HeadPitch": -0.1}), (0.3, {"HeadPitch": 0.3}),
            (0.3, {"HeadPitch": -0.1}), (0.4, _REST)),
           "The head nods twice."),
    Design("NoGesture", (("no", A), ("no", B), ("refuse", B), ("shake head", A)), ("emblem",), ("anger", "disgust"),
           ((0.3, {"HeadYaw": 0.5}), (0.35, {"HeadYaw": -0.5}), (0.35, {"HeadYaw": 0.5}),
            (0.35, {"HeadYaw": -0.5}), (0.35, _REST)),
           "The head shakes twice."),
    Design("ThinkGesture", (("think", A), ("think", B), ("wonder", B), ("ponder", A)), ("metaphoric",), ("neutral",),
           ((0.7, {"RShoulderPitch": -0.08, "RShoulderRoll": -0.01, "RElbowYaw": 0.6, "RElbowRoll": 1.56,
                   "RWristYaw": -1.75, "LShoulderPitch": 1.2, "LElbowRoll": -1.1, "HeadPitch": -0.15,
                   "HeadYaw": 0.2}),
            (0.8, {"HeadYaw": 0.1}), (0.6, _REST)),
           "Right hand to the chin, left arm folded under it, head tilted up and aside."),
    Design("BigGesture", (("big", A), ("big", B), ("large", B), ("huge", A), ("enormous", B), ("great", A)),
           ("iconic",), ("surprise", "joy"),
           ((0.6, _both(0.25, 1.3, -1.5, -0.05)), (0.5, {}), (0.6, _REST)),
           "Both arms spread wide in front, palms forward."),
    Design("SmallGesture", (("small", A), ("small", B), ("tiny", A)), ("iconic",), ("neutral",),
           ((0.6, {**_both(0.6, 0.01, -1.2, -1.05), "HeadPitch": 0.25, "HipPitch": -0.18}),
            (0.5, {"LElbowRoll": -1.2, "RElbowRoll": 1.2}), (0.5, _REST)),
           "Both hands close together in front of the body, head bent to look at them."),
    Design("StopGesture", (("stop", A), ("stop", B), ("wait", B), ("halt", A), ("keep away", B), ("stay", A)), ("emblem",),
           ("anger", "fear"),
           ((0.45, {**_both(-0.15, 0.01, 0.53, -0.3, 1.7), "HeadPitch": -0.1}), (0.7, {}), (0.5, _REST)),
           "Both arms pushed straight forward at chest height, palms out to the listener, held."),
    Design("FollowGesture", (("follow", A), ("follow", B), ("this way", A), ("lead", B)), ("deictic",),
           ("neutral", "joy"),
           ((0.5, {**_R_FORWARD, "HeadYaw": -0.1}),
            (0.6, {"RShoulderPitch": 0.5, "RShoulderRoll": -1.0, "RElbowRoll": 0.6, "HeadYaw": -0.6}),
            (0.5, _REST)),
           "Right arm sweeping forward, then out and back over the shoulder, the head following it."),
    Design("CheerGesture", (("cheer", A), ("hooray", B), ("celebrate", B), ("rejoice", A), ("for joy", B),
                            ("with joy", A)),
           ("emblem", "metaphoric"), ("joy", "surprise"),
           ((0.5, {**_both(-1.5, 0.3, -1.0, -0.3), "HeadPitch": -0.25, "HipPitch": 0.05}),
            (0.3, {"LElbowRoll": -0.7, "RElbowRoll": 0.7}), (0.3, {"LElbowRoll": -0.2, "RElbowRoll": 0.2}),
            (0.5, _REST)),
           "Both arms raised high, pumping once."),
    Design("ShrugGesture", (("shrug", A), ("i don't know", B), ("know not", A), ("hardly know", B)), ("emblem",),
           ("neutral", "surprise"),
           ((0.45, {**_both(1.0, 0.35, -1.7, -1.1, -1.2), "HeadPitch": 0.05, "HeadYaw": 0.15}),
            (0.5, {}), (0.45, _REST)),
           "Elbows bent, forearms out with palms up, head tilted."),
    Design("EmphasisGesture", (("stress", A), ("emphasise", B)), ("beat",), ("anger", "neutral"),
           ((0.45, {"RShoulderPitch": 0.8, "RShoulderRoll": -0.15, "RElbowYaw": 1.4, "RElbowRoll": 1.0}),
            (0.2, {"RShoulderPitch": 1.0}), (0.2, {"RShoulderPitch": 0.8}), (0.2, {"RShoulderPitch": 1.0}),
            (0.2, {"RShoulderPitch": 0.8}), (0.5, _REST)),
           "Short downward strokes of the right hand that mark the rhythm of speech."),
    Design("KnockGesture", (("knock", A), ("knock", B), ("rap", B)), ("iconic",), ("neutral", "fear"),
           ((0.45, {**_R_KNOCK, "HeadYaw": -0.1}), (0.15, {"RElbowRoll": 0.75}), (0.15, {"RElbowRoll": 0.4}),
            (0.15, {"RElbowRoll": 0.75}), (0.15, {"RElbowRoll": 0.4}), (0.15, {"RElbowRoll": 0.75}),
            (0.15, {"RElbowRoll": 0.4}), (0.5, _REST)),
           "Right fist raised in front at head height, rapping forward three times on a door."),
    Design("RaiseHandGesture", (("raise hand", A), ("raise hand", B), ("lift hand", A), ("hold up hand", B),
                                ("stretch out hand", A), ("reach up", B), ("raise arm", A)), ("emblem", "iconic"),
           ("neutral", "joy"),
           ((0.6, {"RShoulderPitch": -1.45, "RShoulderRoll": -0.15, "RElbowYaw": 1.3, "RElbowRoll": 0.1,
                   "RWristYaw": 0.0, "HeadPitch": -0.3}), (0.6, {}), (0.6, _REST)),
           "Right arm raised straight up above the head, the eyes following it, held."),
    Design("LookGesture", (("look", A), ("look", B), ("behold", A), ("lo and behold", B), ("gaze", A), ("peer", B),
                           ("see", A)), ("deictic", "iconic"), ("surprise", "neutral"),
           ((0.45, {**_R_BROW, "HeadYaw": 0.35, "HeadPitch": -0.05, "HipRoll": 0.06}), (0.5, {"HeadYaw": -0.35}),
            (0.4, {"HeadYaw": 0.1}), (0.45, _REST)),
           "Right hand flat at the brow shading the eyes, the head scanning from side to side."),
)


def _min_jerk(s: np.ndarray) -> np.ndarray:
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def key_poses(design: Design, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The key poses of ``design`` (k, len(joints)) and the time of each (s), speed-stretched.

    The timing is that of all of the design's joints (the legs too), so the arms' recording
    and the key poses with the hip keep one clock.
    """
    every = tuple(REST_POSE)
    current = {j: _REST[j] for j in every}
    poses = [np.array([current[j] for j in every])]
    times = [0.0]
    max_speed = np.array([VELOCITY_LIMITS[j] for j in every]) * SPEED_SHARE
    for seconds, overrides in design.keys:
        for joint, angle in overrides.items():
            if joint not in current:
                raise NarrobError(f"{design.name}: unknown joint {joint!r}")
            lo, hi = JOINT_LIMITS[joint]
            if not lo <= angle <= hi:
                raise NarrobError(f"{design.name}: {joint} {angle} outside its limits [{lo}, {hi}]")
            current[joint] = angle
        pose = np.array([current[j] for j in every])
        # Minimum jerk peaks at 1.875 times the mean speed.
        needed = float(np.max(1.875 * np.abs(pose - poses[-1]) / max_speed))
        times.append(times[-1] + max(seconds, needed))
        poses.append(pose)
    columns = [every.index(j) for j in joints]
    return np.array(poses)[:, columns], np.array(times)


def trajectory(design: Design, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (s) and angles (n, len(joints)) of ``design`` at :data:`FPS`."""
    poses, key_times = key_poses(design, joints)
    frame_times = np.round(np.arange(0.0, key_times[-1] + 1e-9, 1.0 / FPS), 6)
    if frame_times[-1] < key_times[-1] - 1e-9:
        frame_times = np.append(frame_times, round(float(key_times[-1]), 6))
    segment = np.clip(np.searchsorted(key_times, frame_times, side="right") - 1, 0, len(key_times) - 2)
    t0, t1 = key_times[segment], key_times[segment + 1]
    s = _min_jerk(np.clip((frame_times - t0) / (t1 - t0), 0.0, 1.0))[:, None]
    angles = poses[segment] + (poses[segment + 1] - poses[segment]) * s
    return frame_times, angles


def recording_of(design: Design, index: int = 0):
    """The generated ``Recording`` of ``design``."""
    from narrob_agent.gestures.records import LEG_JOINTS, RECORD_JOINTS, Recording

    # The hip and knee are in the recording when the design moves them (the bow bends from the hip).
    legs = any(abs(pose.get(j, _REST[j]) - _REST[j]) > 1e-9 for _s, pose in design.keys for j in LEG_JOINTS)
    times, angles = trajectory(design, RECORD_JOINTS + (LEG_JOINTS if legs else ()))
    return Recording.from_angles(times, angles, start=START + timedelta(minutes=index),
                                 source=f"designed:{design.name}",
                                 config={"generator": "narrob_agent.ontology.library", "fps": FPS,
                                         "interpolation": "minimum-jerk", "speed_share": SPEED_SHARE})


# ------------------------------------------------------------------------------ stories

#: (name, kind, label, description, appears in, located in, involves, suggested gestures, file)
CONCEPTS: tuple[tuple, ...] = (
    ("StormAtGreywater", "Story", "The Storm at Greywater Castle",
     "On a night of thunder a lost girl knocks at the castle door; her warning saves the village from the rising lake.",
     (), (), (), ("ThunderGesture",), "storm-castle.txt"),
    ("LostKitten", "Story", "The Kitten Who Got Lost",
     "A curious kitten follows a dog out of the market into the dark wood, and the boy who loves him finds him by his bell.",
     (), (), (), ("CryGesture",), "lost-kitten.txt"),
    ("MagicShoe", "Story", "Mira and the Magic Shoe",
     "A cobbler's daughter finds a silver shoe that grants wishes, and gives it back to the sad Queen who lost it.",
     (), (), (), ("BowGesture",), "magic-shoe.txt"),
    # The storm at Greywater Castle
    ("GreywaterCastle", "Place", "Greywater Castle",
     "A big castle with tall towers on a hill above a dark lake.", ("StormAtGreywater",), (), (), ("BigGesture",), None),
    ("GreatHall", "Place", "the great hall",
     "The castle's hall, where a fire burns every night and the villagers shelter from the storm.",
     ("StormAtGreywater",), ("GreywaterCastle",), (), (), None),
    ("ForestRoad", "Place", "the forest road", "The road through the forest where Pip's wagon broke.",
     ("StormAtGreywater",), (), (), (), None),
    ("KingAldric", "Character", "King Aldric",
     "The old, kind king of Greywater Castle, who opens the door himself on the night of the storm.",
     ("StormAtGreywater",), ("GreywaterCastle",), (), ("BowGesture",), None),
    ("PrincessRowan", "Character", "Princess Rowan",
     "The king's daughter; frightened by the thunder, but the first to welcome Pip by the fire.",
     ("StormAtGreywater",), ("GreywaterCastle",), (), ("ComeHereGesture",), None),
    ("Pip", "Character", "Pip",
     "A small girl in a wet grey cloak who lost her way in the storm and sees the lake rising.",
     ("StormAtGreywater",), ("GreywaterCastle",), (), ("PointGesture",), None),
    ("Tomas", "Character", "Tomas the guard",
     "The castle guard, careful and strong, who rings the golden bell in the tower.",
     ("StormAtGreywater",), ("GreywaterCastle",), (), ("StopGesture",), None),
    ("GoldenBell", "Object", "the golden bell",
     "The bell in the castle tower that wakes the village.", ("StormAtGreywater",), ("GreywaterCastle",), (), (), None),
    ("TheStorm", "Event", "the storm",
     "Thunder and wind in the night, and the lake rising up the hill.",
     ("StormAtGreywater",), ("GreywaterCastle",), ("KingAldric", "PrincessRowan"), ("ThunderGesture",), None),
    ("KnockAtTheDoor", "Event", "the knock at the door",
     "Pip knocks at the castle door in the rain, and Rowan hears it first.",
     ("StormAtGreywater",), ("GreywaterCastle",), ("Pip", "PrincessRowan", "KingAldric"), ("HearGesture",), None),
    ("RingingTheBell", "Event", "ringing the bell",
     "Tomas rings the golden bell so the villagers climb to the castle and are saved.",
     ("StormAtGreywater",), ("GreywaterCastle",), ("Tomas", "GoldenBell"), ("WaveGesture",), None),
    # The kitten who got lost
    ("BlueCottage", "Place", "the blue cottage", "Grandma Nell's cottage at the edge of the village.",
     ("LostKitten",), (), (), (), None),
    ("VillageMarket", "Place", "the village market", "A busy market of fish, cheese, apples and bread.",
     ("LostKitten",), (), (), ("BigGesture",), None),
    ("DarkWood", "Place", "the dark wood", "A quiet wood of tall trees at the end of a narrow lane.",
     ("LostKitten",), (), (), (), None),
    ("Milo", "Character", "Milo the kitten",
     "A very small, very curious grey kitten with a red ribbon and a silver bell.",
     ("LostKitten",), ("BlueCottage",), (), ("SmallGesture",), None),
    ("Sam", "Character", "Sam", "Grandma Nell's grandson, who loves Milo and finds him in the wood.",
     ("LostKitten",), ("BlueCottage",), (), ("ComeHereGesture",), None),
    ("GrandmaNell", "Character", "Grandma Nell", "A wise grandmother who thinks before she searches.",
     ("LostKitten",), ("BlueCottage",), (), ("ThinkGesture",), None),
    ("WiseOwl", "Character", "the old owl", "An owl in the dark wood who tells Milo to listen and follow the voice.",
     ("LostKitten",), ("DarkWood",), (), ("HearGesture",), None),
    ("RedRibbon", "Object", "the red ribbon", "Milo's ribbon with a tiny silver bell, so he can always be heard.",
     ("LostKitten",), (), (), (), None),
    ("MarketBasket", "Object", "the basket", "Grandma Nell's market basket, where Milo hides.",
     ("LostKitten",), ("VillageMarket",), (), (), None),
    ("MiloIsLost", "Event", "Milo gets lost",
     "Milo chases a butterfly and a dog out of the market and cannot find his way back.",
     ("LostKitten",), ("DarkWood",), ("Milo",), ("CryGesture",), None),
    ("FindingMilo", "Event", "Sam finds Milo",
     "Sam calls, Milo follows his voice and jumps into his arms.",
     ("LostKitten",), ("DarkWood",), ("Sam", "Milo", "WiseOwl"), ("FollowGesture",), None),
    # Mira and the magic shoe
    ("CobblerShop", "Place", "the cobbler's shop", "Old Bram's little shop by the stone bridge.",
     ("MagicShoe",), (), (), (), None),
    ("PalaceBallroom", "Place", "the palace ballroom", "A big golden ballroom full of music.",
     ("MagicShoe",), (), (), ("BigGesture",), None),
    ("StoneBridge", "Place", "the stone bridge", "The bridge beside the cobbler's shop.", ("MagicShoe",), (), (), (), None),
    ("Mira", "Character", "Mira", "The cobbler's daughter, honest and kind, with only one pair of worn shoes.",
     ("MagicShoe",), ("CobblerShop",), (), ("WaveGesture",), None),
    ("OldBram", "Character", "Old Bram", "The cobbler, Mira's father, who mends everyone's shoes.",
     ("MagicShoe",), ("CobblerShop",), (), ("ThinkGesture",), None),
    ("TheQueen", "Character", "the Queen", "The Queen, sad because she lost her mother's silver shoe.",
     ("MagicShoe",), ("PalaceBallroom",), (), ("BowGesture",), None),
    ("SilverShoe", "Object", "the magic silver shoe", "A small shining shoe that carries its wearer wherever she wishes.",
     ("MagicShoe",), (), (), ("PointGesture",), None),
    ("TinyKey", "Object", "the tiny key", "A key on the shoe's buckle that brings back its pair.",
     ("MagicShoe",), (), (), ("SmallGesture",), None),
    ("FindingTheShoe", "Event", "finding the shoe", "Mira finds the silver shoe under the workbench.",
     ("MagicShoe",), ("CobblerShop",), ("Mira", "SilverShoe", "OldBram"), ("PointGesture",), None),
    ("GivingItBack", "Event", "giving the shoe back",
     "Mira gives the shoe to the crying Queen instead of wishing for gold; they dance together.",
     ("MagicShoe",), ("PalaceBallroom",), ("Mira", "TheQueen", "SilverShoe"), ("BowGesture",), None),
)


def build_library(folder: str | Path):
    """Write the starting knowledge base into the empty or missing ``folder``; returns it open."""
    from narrob_agent.gestures.records import RECORD_JOINTS
    from narrob_agent.ontology.kb import KnowledgeBase

    folder = Path(folder)
    kb = KnowledgeBase.create(folder)
    for index, design in enumerate(DESIGNS):
        when = START + timedelta(minutes=index)
        pinned = dict(design.synsets)
        first_text, first_evaluator = design.labels[0]
        kb.add_gesture(recording_of(design, index), label=first_text, evaluator=first_evaluator,
                       type=list(design.types), name=design.name, emotions=design.emotions,
                       synset=pinned.get(first_text), created=when, description=design.description)
        for k, (text, who) in enumerate(design.labels[1:], start=1):
            kb.add_label(design.name, text, evaluator=who, synset=pinned.get(text),
                         created=when + timedelta(seconds=k))
        # The key poses name every joint the design moves, the legs too (as its recording does).
        moved = RECORD_JOINTS + tuple(j for j in GROUPS["Legs"] if any(j in o for _s, o in design.keys))
        poses, times = key_poses(design, moved)
        for pose, t in zip(poses[1:-1], times[1:-1]):
            kb.add_key_pose(design.name, float(t), dict(zip(moved, pose.tolist())))
    for name, kind, label, description, appears, located, involves, gestures, story_file in CONCEPTS:
        kb.add_concept(name, kind, label, description, appears_in=appears, located_in=located,
                       involves=involves, gestures=gestures, story_file=story_file)
    kb.save()
    return kb
