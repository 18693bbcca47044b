"""An RGB image as terminal cells: each cell shows two pixels (upper half block, colour
above as foreground, colour below as background), so a small robot camera frame can be seen
in the chat window."""

from __future__ import annotations

import numpy as np
from rich.color import Color
from rich.segment import Segment
from rich.style import Style

UPPER_HALF = "\u2580"


def image_to_lines(image: np.ndarray) -> list[list[Segment]]:
    """``image`` (H x W x 3 uint8, H even) as H/2 lines of W half-block segments."""
    if image.ndim != 3 or image.shape[2] < 3:
        raise ValueError(f"expected an H x W x 3 image, got shape {image.shape}")
    rows = image.shape[0] // 2 * 2
    lines = []
    cache: dict[tuple[int, ...], Style] = {}
    for y in range(0, rows, 2):
        top, bottom = image[y], image[y + 1]
        line = []
        for (r1, g1, b1), (r2, g2, b2) in zip(top[:, :3].tolist(), bottom[:, :3].tolist()):
            key = (r1, g1, b1, r2, g2, b2)
            style = cache.get(key)
            if style is None:
                style = cache[key] = Style(color=Color.from_rgb(r1, g1, b1), bgcolor=Color.from_rgb(r2, g2, b2))
            line.append(Segment(UPPER_HALF, style))
        lines.append(line)
    return lines
