"""The robot's voice for narration videos: each sentence spoken by espeak-ng at the rate and
pitch of its mood, laid on one audio track at its cue's time, and muxed into the video with
the ffmpeg that imageio-ffmpeg ships. Optional: without espeak-ng a video has no sound."""

from __future__ import annotations

import shutil
import subprocess
import wave
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.sequencer import SpeechCue

#: espeak-ng's default speed (words per minute) and pitch (0-99) stand for rate and pitch 100 %.
_ESPEAK_WPM = 150
_ESPEAK_PITCH = 50


def available() -> bool:
    return shutil.which("espeak-ng") is not None


def synthesise(texts: Sequence[str], rates: Sequence[int], pitches: Sequence[int], folder: Path,
               voice: str = "en") -> list[Path]:
    """One WAV file per sentence in ``folder``; raises NarrobError when espeak-ng fails."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise NarrobError("espeak-ng is not installed (apt-get install espeak-ng); use --no-voice")
    paths = []
    for i, (text, rate, pitch) in enumerate(zip(texts, rates, pitches)):
        path = folder / f"s{i:05d}.wav"
        speed = max(80, min(450, round(_ESPEAK_WPM * rate / 100)))
        level = max(0, min(99, round(_ESPEAK_PITCH * pitch / 100)))
        # The text goes on standard input: never as an argument espeak-ng could read as an option.
        proc = subprocess.run([exe, "-v", voice, "-s", str(speed), "-p", str(level), "-w", str(path)],
                              input=text.encode("utf-8"), capture_output=True, timeout=60)
        if proc.returncode != 0 or not path.exists():
            raise NarrobError(f"espeak-ng failed on sentence {i + 1}: {proc.stderr.decode(errors='replace').strip()}")
        paths.append(path)
    return paths


def wav_seconds(path: Path) -> float:
    with wave.open(str(path), "rb") as w:
        return w.getnframes() / w.getframerate()


def mix(cues: Sequence[SpeechCue], wavs: Sequence[Path], total_s: float, out: Path) -> None:
    """One mono track of ``total_s`` seconds with each sentence's audio at its cue's start."""
    rate = None
    track = None
    for cue, path in zip(cues, wavs):
        with wave.open(str(path), "rb") as w:
            if rate is None:
                rate = w.getframerate()
                track = np.zeros(int(total_s * rate) + rate, np.int32)
            samples = np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.int32)
        start = int(cue.start_s * rate)
        end = min(start + len(samples), len(track))
        track[start:end] += samples[: end - start]
    if track is None:
        raise NarrobError("no speech to mix")
    with wave.open(str(out), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.clip(track, -32768, 32767).astype("<i2").tobytes())


def mux(video: Path, audio: Path, out: Path) -> None:
    """``out`` = ``video``'s picture + ``audio`` as AAC, written atomically."""
    import imageio_ffmpeg

    from narrob_agent.fileio import atomic_path

    with atomic_path(out) as tmp:
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(video), "-i", str(audio),
               "-c:v", "copy", "-c:a", "aac", "-b:a", "96k", "-shortest", str(tmp)]
        proc = subprocess.run(cmd, capture_output=True, timeout=600)
        if proc.returncode != 0:
            raise NarrobError(f"{out}: could not add the voice ({proc.stderr.decode(errors='replace').strip()})")
