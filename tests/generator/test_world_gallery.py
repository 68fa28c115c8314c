"""The world gallery: the picture's layout (the cells' renders are the pipeline's; seeds parse as the farm's)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from lenscope.generator.world_gallery import gallery_png


def test_gallery_png_lays_out_every_cell():
    rng = np.random.default_rng(0)
    cells = [{"seed": s, "caption": f"seed {s}", "preview": rng.integers(0, 255, (32, 64, 3), dtype=np.uint8),
              "plan": rng.integers(0, 255, (40, 40, 3), dtype=np.uint8)} for s in range(3)]
    png = gallery_png(cells, per_row=2)
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert img.ndim == 3 and img.shape[1] > img.shape[0]  # two rows of two seeds: wider than tall
    assert img.std() > 10  # the cells' pixels are there, not a blank page
