"""Text bands for figures and videos: a strip of labels drawn with PIL's built-in font."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

BAND = 14
"""Height in pixels of a label band."""


def label_band(width: int, labels: list[str], height: int = BAND) -> np.ndarray:
    """uint8 (height, width, 3): black band with `labels` centred over equal-width columns, white text."""
    band = Image.new("RGB", (width, height))
    draw = ImageDraw.Draw(band)
    column = width / max(len(labels), 1)
    for i, text in enumerate(labels):
        left, top, right, bottom = draw.textbbox((0, 0), text)
        x = i * column + (column - (right - left)) / 2
        draw.text((x, (height - (bottom - top)) / 2 - top), text, fill=(255, 255, 255))
    return np.asarray(band, dtype=np.uint8)


def label_column(height: int, labels: list[str], width: int = 44) -> np.ndarray:
    """uint8 (height, width, 3): black column with `labels` centred in equal-height rows, white text."""
    band = Image.new("RGB", (width, height))
    draw = ImageDraw.Draw(band)
    row = height / max(len(labels), 1)
    for i, text in enumerate(labels):
        left, top, right, bottom = draw.textbbox((0, 0), text)
        draw.text(((width - (right - left)) / 2 - left, i * row + (row - (bottom - top)) / 2 - top), text,
                  fill=(255, 255, 255))
    return np.asarray(band, dtype=np.uint8)
