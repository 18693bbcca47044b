"""``narrob tell``: NarRob tells a story on the simulated Pepper (moods, gestures, voice)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import click


def _story_text(kb, story: str) -> tuple[str, str]:
    """(title, text) of a story in the knowledge base or of a text file."""
    from narrob_agent.errors import NarrobError
    from narrob_agent.narrate.batch import decode_story

    path = Path(story)
    if path.is_file():
        text, _warning = decode_story(path.read_bytes(), path.name)
        return path.stem, text
    wanted = story.casefold()
    for concept in kb.stories():
        if wanted in (concept.name.casefold(), concept.label.casefold()):
            return concept.label, kb.story_text(concept.name)
    known = ", ".join(c.label for c in kb.stories())
    raise NarrobError(f"{story}: neither a text file nor a story in the knowledge base ({known})")


@click.command()
@click.argument("story")
@click.option("--kb", type=click.Path(file_okay=False, path_type=Path),
              help="Knowledge base folder (default: your per-user copy).")
@click.option("--video", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the narration to this MP4 (or GIF).")
@click.option("--voice/--no-voice", default=True, show_default=True,
              help="Speak with espeak-ng into the video, when it is installed.")
@click.option("--timeline", "timeline_out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the timeline of cues as JSON.")
@click.option("--fps", default=25.0, show_default=True, type=click.FloatRange(1, 60))
@click.option("--size", default="480x360", show_default=True, help="Video frame size WIDTHxHEIGHT.")
@click.option("--realtime", is_flag=True, help="Keep pace with the wall clock (without --video).")
def tell(story: str, kb: Path | None, video: Path | None, voice: bool, timeline_out: Path | None,
         fps: float, size: str, realtime: bool) -> None:
    """Tell STORY (a title from the knowledge base or a text file) on the simulated Pepper."""
    import json

    from narrob_agent.errors import NarrobError
    from narrob_agent.fileio import atomic_write_text
    from narrob_agent.narrate import Annotator
    from narrob_agent.narrate import voice as speech
    from narrob_agent.narrate.player import perform
    from narrob_agent.narrate.sequencer import GestureCue, SpeechCue, sequence
    from narrob_agent.ontology import open_kb
    from narrob_agent.robot.sim import SimPepper
    from narrob_agent.robot.video import VideoWriter

    try:
        width, height = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise NarrobError(f"--size: expected WIDTHxHEIGHT such as 480x360; got {size!r}") from None
    started = time.perf_counter()
    base = open_kb(kb)
    title, text = _story_text(base, story)
    annotations = Annotator(base.labels()).annotate_text(text)
    if not annotations:
        raise NarrobError(f"{story}: no sentences to tell")
    durations = {g.name: g.duration_s for g in base.gestures() if g.recording}
    with tempfile.TemporaryDirectory(prefix="narrob-tell-") as tmp:
        folder = Path(tmp)
        wavs = None
        if video is not None and voice and speech.available():
            from narrob_agent.narrate.formats import voice_for

            voices = [voice_for(a.mood) for a in annotations]
            wavs = speech.synthesise([" ".join(a.text.split()) for a in annotations],
                                     [r for r, _ in voices], [p for _, p in voices], folder)
        timeline = sequence(annotations, durations,
                            speech_durations=[speech.wav_seconds(w) for w in wavs] if wavs else None)
        used = {c.gesture for c in timeline.of(GestureCue)}
        recordings = {name: base.load_recording(name) for name in used}
        if timeline_out is not None:
            atomic_write_text(timeline_out, json.dumps(timeline.to_json(), indent=1) + "\n")
        with SimPepper() as robot:
            if video is None:
                frames = perform(timeline, robot, recordings, fps=fps, realtime=realtime,
                                 on_frame=None)
            else:
                silent = folder / f"silent{video.suffix}" if wavs else video
                with VideoWriter(silent, fps) as writer:
                    frames = perform(timeline, robot, recordings, fps=fps,
                                     on_frame=lambda _t: writer.append(robot.render(width, height, camera="front")))
                if wavs:
                    track = folder / "voice.wav"
                    speech.mix(timeline.of(SpeechCue), wavs, frames / fps, track)
                    speech.mux(silent, track, video)
    gestures = timeline.of(GestureCue)
    click.echo(f"told {title!r}: {len(annotations)} sentences, {len(gestures)} gestures, "
               f"{timeline.duration_s:.1f} s of story ({frames} frames) in {time.perf_counter() - started:.1f} s")
    if video is not None:
        click.echo(f"video: {video}" + (" (with voice)" if wavs else " (no voice)"))


COMMANDS = [tell]
