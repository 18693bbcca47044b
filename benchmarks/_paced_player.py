"""A sound player for machines without a sound device: reads a WAV on standard input and
"plays" it at the pace of its sample rate (writing it to a file), so a live voice takes as
long as it would through a loudspeaker.

    espeak-ng --stdout ... | python _paced_player.py OUT.wav

eval_live.py gives it to :class:`~narrob_agent.narrate.storyteller.EspeakVoice` as its player.
"""

from __future__ import annotations

import struct
import sys
import time


def main() -> None:
    out = open(sys.argv[1], "ab") if len(sys.argv) > 1 else None  # noqa: SIM115 - kept open while playing
    stdin = sys.stdin.buffer
    header = stdin.read(44)
    if len(header) < 44:
        return
    rate = struct.unpack("<I", header[24:28])[0] or 22050
    bytes_per_s = rate * max(struct.unpack("<H", header[32:34])[0], 1)
    started = time.perf_counter()
    played = 0
    while True:
        chunk = stdin.read(2048)
        if not chunk:
            break
        if out is not None:
            out.write(chunk)
        played += len(chunk)
        ahead = played / bytes_per_s - (time.perf_counter() - started)
        if ahead > 0:
            time.sleep(ahead)


if __name__ == "__main__":
    main()
