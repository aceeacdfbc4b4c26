"""The pixel measure of a panel's drawing area: the share of its pixels that are colored.

What the app draws for data in these panels is colored: plot series (blue, orange, ...), state
transition bars, and the 3D scene's lines, cubes and frame axes. What it draws with no data is
grey: the background, grid lines, axes, tick labels and toolbars, and the 3D panel's grid, a
blue so pale (its color #248eff at 20 % opacity) that it stays under the threshold. The legend's
color swatches are colored in an empty plot too: they are part of the empty level that the
tests calibrate against (the same panel drawn on a log without its topics).

A pixel is colored when its chroma, max(R, G, B) - min(R, G, B), is at least CHROMA (0-255).
"""

from __future__ import annotations

from io import BytesIO

import numpy as np
from PIL import Image

CHROMA = 80  # the 3D grid's lines have a chroma of about 45; the series colors of the app, 140 to 200


def colored_share(png: bytes, box: dict | None = None) -> float:
    """The share (0 to 1) of the image's pixels whose chroma is at least CHROMA; in `box` (x, y,
    width, height, in pixels of the image) if given, else in the whole image."""
    image = Image.open(BytesIO(png)).convert("RGB")
    if box is not None:
        left, top = round(box["x"]), round(box["y"])
        image = image.crop((left, top, left + round(box["width"]), top + round(box["height"])))
    rgb = np.asarray(image, dtype=np.int16)
    chroma = rgb.max(axis=2) - rgb.min(axis=2)
    return float((chroma >= CHROMA).mean())
