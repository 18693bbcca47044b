"""Pieces the gesture commands share (``narrob mimic``, ``playback``, ``follow`` ...).

Private to the CLI: its name starts with ``_`` so no commands are looked for here.
"""

from __future__ import annotations

import click

from narrob_agent.errors import NarrobError

SOURCE_HELP = ("Skeleton source SCHEME:ARG: nite:PATH|- (NiTE binary stream), jsonl:PATH, kinect2:PATH, "
               "kinect1:PATH, demo:NAME (wave, come-here, arms-up, t-pose, point, rest, follow, stop, "
               "follow-stop).")


def sim():
    try:
        from narrob_agent.robot.sim import SimPepper
    except ImportError as exc:  # pragma: no cover - depends on the robot package being present
        raise NarrobError(f"the simulated robot is not available ({exc})") from None
    return SimPepper()


class VideoHook:
    """Renders the robot at each frame of the gesture (at most ``fps`` frames a second).

    Frames are encoded as they are rendered (a long gesture is never held in memory);
    the video appears at ``path`` on :meth:`write`, and :meth:`abort` leaves no file.
    """

    def __init__(self, path: str | None, fps: float = 30.0, width: int = 640, height: int = 480):
        self.path, self.fps, self.width, self.height = path, fps, width, height
        self.frames = 0
        self._writer = None
        self._next_t = 0.0
        if path is not None:
            from narrob_agent.robot.video import VideoWriter

            self._writer = VideoWriter(path, fps)

    def __call__(self, robot, t_s: float) -> None:
        if self._writer is None or t_s + 1e-9 < self._next_t:
            return
        self._writer.append(robot.render(self.width, self.height))
        self.frames += 1
        self._next_t = t_s + 1.0 / self.fps

    def write(self) -> None:
        if self._writer is None:
            return
        self._writer.close()
        click.echo(f"video: {self.path} ({self.frames} frames)", err=True)

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.abort()

    def __enter__(self) -> "VideoHook":
        return self

    def __exit__(self, kind, exc, tb) -> None:
        if kind is not None:
            self.abort()
