"""``narrob mimic | pose | playback | compare | map``: the gesture module on the command line.

A thin layer over :mod:`narrob_agent.gestures`; the simulated Pepper (MuJoCo) is imported
inside the commands that drive it, so ``narrob --help`` stays fast.
"""

from __future__ import annotations

import os
import sys

import click

from narrob_agent.cli._common import SOURCE_HELP as _SOURCE_HELP
from narrob_agent.cli._common import VideoHook as _VideoHook
from narrob_agent.cli._common import robot_option as _robot_option
from narrob_agent.cli._common import robot_session as _robot_session
from narrob_agent.errors import NarrobError


@click.command("map")
@click.option("--source", "source_spec", required=True, help=_SOURCE_HELP)
@click.option("-o", "--output", type=click.Path(dir_okay=False, allow_dash=True),
              help="Write the JSON lines here (atomically; - is standard output, a device or FIFO gets a stream).")
@click.option("--mirror", is_flag=True, help="Mirror the angles (arms swapped).")
@click.option("--variant", type=click.Choice(["exact", "paper"]), default="exact", show_default=True,
              help="Pepper's exact kinematics, or the paper's equations 1-5 as printed.")
@click.option("--filter-k", type=int, default=5, show_default=True, help="Line-of-best-fit window (1: off).")
@click.option("--raw", is_flag=True, help="No smoothing, no spike rejection, no velocity limit (joint limits stay).")
@click.option("--pepper-offsets", is_flag=True, help="Also undo Pepper's elbow offset and pitched elbow frame.")
def map_cmd(source_spec: str, output: str | None, mirror: bool, variant: str, filter_k: int, raw: bool,
            pepper_offsets: bool) -> None:
    """Map a skeleton source to Pepper joint angles: one JSON line per input frame (radians)."""
    if "numpy" not in sys.modules:
        # The map uses no threaded linear algebra, and OpenBLAS's idle threads spin for a
        # while after numpy loads: a tenth of a second of processor time at every start.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from narrob_agent.fileio import atomic_open, is_stdout, output_target
    from narrob_agent.gestures import GesturePipeline, SkeletonMapper, open_source
    from narrob_agent.gestures.pipeline import map_to_jsonl

    if sys.platform.startswith("linux"):
        # glibc gives every freed array over 32 MB back to the kernel, and the next one is
        # faulted in again page by page: a third of this command's time on a long file.
        # This process ends after the map, so freed memory is kept for reuse instead, in one
        # heap for all threads (each thread's own heap would be fresh pages again).
        import ctypes

        try:
            libc = ctypes.CDLL(None)
            libc.mallopt(-3, 1 << 30)   # M_MMAP_THRESHOLD: up to 1 GB from the heap
            libc.mallopt(-1, 1 << 31)   # M_TRIM_THRESHOLD: keep freed heap memory
            libc.mallopt(-8, 1)         # M_ARENA_MAX: the pieces' threads share the main heap
        except (OSError, AttributeError):  # another C library: no such tuning, nothing lost
            pass
    # The process ends after the map: at exit, Python's last collections need not walk every
    # object it made (0.02 s of a long file's map); the memory goes back to the system at once.
    import atexit
    import gc

    atexit.unregister(gc.freeze)   # once, however many maps a process runs (tests do)
    atexit.register(gc.freeze)
    source = open_source(source_spec, keep_untracked=True)
    pipe = GesturePipeline(SkeletonMapper(variant, pepper_offsets=pepper_offsets), filter_k=1 if raw else filter_k,
                           spike_m=None if raw else 0.15, mirror=mirror, velocity_limits=not raw)
    if output is None or is_stdout(output):
        out = _stdout_bytes()

        def write(data: bytes) -> None:
            out.write(data)
            out.flush()

        try:
            map_to_jsonl(source, pipe, write)
        except BrokenPipeError:  # the reader went away (``narrob map ... | head``): stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return
        except OSError as exc:  # reading errors are NarrobErrors already: this is standard output
            raise NarrobError(f"standard output: cannot write ({exc.strerror or exc})") from None
    else:
        output_target(output)  # a link to nothing or a folder: refused before any work
        try:
            with atomic_open(output, "wb", encoding=None) as handle:
                map_to_jsonl(source, pipe, handle.write)
        except OSError as exc:
            raise NarrobError(f"{output}: cannot write ({exc.strerror or exc})") from None
    click.echo(source.summary(), err=True)


def _stdout_bytes():
    out = sys.stdout
    if out is None or not hasattr(out, "buffer") or getattr(out, "closed", False):
        raise NarrobError("standard output is closed; nowhere to write the angles")
    out.flush()
    return out.buffer


@click.command()
@click.option("--source", "source_spec", required=True, help=_SOURCE_HELP)
@click.option("--mirror", is_flag=True, help="Mirror the user (and record the mirrored movement).")
@click.option("--record", type=click.Path(dir_okay=False), help="Record the angles sent to the robot (JSON).")
@click.option("--video", type=click.Path(dir_okay=False), help="Render the robot to a video (MP4).")
@click.option("--variant", type=click.Choice(["exact", "paper"]), default="exact", show_default=True)
@click.option("--realtime", is_flag=True, help="Keep the simulation at wall-clock pace.")
@click.option("--checkpoint-s", type=float, default=2.0, show_default=True,
              help="Rewrite the recording (atomically) every this many seconds of gesture.")
@click.option("--pepper-offsets", is_flag=True, help="Also undo Pepper's elbow offset and pitched elbow frame.")
@_robot_option
def mimic(source_spec, mirror, record, video, variant, realtime, checkpoint_s, pepper_offsets, robot_spec,
          max_speed) -> None:
    """Mode 0: Pepper (simulated, or --robot naoqi:URL) follows the user."""
    import numpy as np

    from narrob_agent.gestures import GesturePipeline, SkeletonMapper, open_source
    from narrob_agent.gestures import mimic as run_mimic

    source = open_source(source_spec)
    with _VideoHook(video) as hook, _robot_session(robot_spec, max_speed, video=video) as robot:
        result = run_mimic(source, robot, mirror=mirror, record=record,
                           pipeline=GesturePipeline(SkeletonMapper(variant, pepper_offsets=pepper_offsets),
                                                    mirror=mirror),
                           on_frame=hook if video else None, realtime=realtime, checkpoint_s=checkpoint_s)
        hook.write()
    lat = result.latencies_s * 1e3
    stats = (f"latency frame->command p50 {np.percentile(lat, 50):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms"
             if len(lat) else "no frames")
    click.echo(f"{result.source_summary}; {result.frames_sent} commands sent; {stats}")
    if record and result.recording is not None:
        click.echo(f"recorded {result.recording.frame_count} frames to {record}")


@click.command()
@click.option("--source", "source_spec", required=True, help=_SOURCE_HELP)
@click.option("--pose", "pose_spec", default="tpose", show_default=True,
              help="tpose, or a JSON file: {LA_jpos, RA_jpos, Hjpos}, joint names, or a recording (last frame).")
@click.option("--mirror", is_flag=True, help="The user copies the mirror image of the shown pose.")
@click.option("--record", type=click.Path(dir_okay=False), help="Record the distances per frame (JSON).")
@click.option("--threshold", multiple=True, metavar="PART=VALUE",
              help="Pass threshold of a part (Error_Head, Error_Left_Arm_Shoulder, ...); repeatable.")
@_robot_option
def pose(source_spec, pose_spec, mirror, record, threshold, robot_spec, max_speed) -> None:
    """Mode 1: Pepper shows a pose and measures how close the user comes."""
    from narrob_agent.gestures import TPOSE, open_source
    from narrob_agent.gestures import pose as run_pose
    from narrob_agent.gestures.modes import load_pose
    from narrob_agent.gestures.records import ERROR_FIELDS

    target = dict(TPOSE) if pose_spec == "tpose" else load_pose(pose_spec)
    limits = {}
    for item in threshold:
        part, sep, value = item.partition("=")
        try:
            limits[part] = float(value)
        except ValueError:
            raise NarrobError(f"--threshold {item!r}: expected PART=NUMBER") from None
        if not sep:
            raise NarrobError(f"--threshold {item!r}: expected PART=NUMBER")
    with _robot_session(robot_spec, max_speed) as robot:
        result = run_pose(open_source(source_spec), robot, target=target, mirror=mirror, thresholds=limits,
                          record=record)
    best = result.best
    for name, value in zip(ERROR_FIELDS, best):
        click.echo(f"{name:<26} best {value:.4f}  threshold {result.thresholds[name]:.4f}")
    if result.first_pass_s is None:
        click.echo(f"not passed ({len(result.distances)} frames)")
    else:
        click.echo(f"passed at {result.first_pass_s:.2f} s ({int(result.passed.sum())} of "
                   f"{len(result.passed)} frames pass)")


@click.command()
@click.argument("recording", type=click.Path(dir_okay=False))
@click.option("--video", type=click.Path(dir_okay=False), help="Render the robot to a video (MP4).")
@click.option("--realtime", is_flag=True, help="Keep the simulation at wall-clock pace.")
@_robot_option
def playback(recording, video, realtime, robot_spec, max_speed) -> None:
    """Mode 2: replay a recorded gesture on Pepper with its own timing."""
    from narrob_agent.gestures import load_recording
    from narrob_agent.gestures import playback as run_playback

    rec = load_recording(recording)
    with _VideoHook(video) as hook, _robot_session(robot_spec, max_speed, video=video) as robot:
        result = run_playback(rec, robot, on_frame=hook if video else None, realtime=realtime)
        hook.write()
    click.echo(f"played {result.frames_played} frames over {result.duration_s:.2f} s; "
               f"final error {result.final_error_rad:.4f} rad")


@click.command()
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--band", type=click.IntRange(min=0), default=None,
              help="Allow at most this many frames of warping (needed for very long gestures).")
def compare(a, b, band) -> None:
    """DTW distance between recording A and B (or, with several B, which is closest)."""
    import math

    from narrob_agent.gestures import load_recording, rank_gestures

    query = load_recording(a)
    library = {path: load_recording(path) for path in b}
    for name, dist in rank_gestures(query, library, band):
        click.echo(f"{dist:.4f} rad ({math.degrees(dist):.1f} deg)  {name}")


COMMANDS = [map_cmd, mimic, pose, playback, compare]
