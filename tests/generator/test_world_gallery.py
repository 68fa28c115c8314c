"""The world gallery: seed parsing and the picture's layout (the cells' renders are the pipeline's)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from lenscope.errors import UserError
from lenscope.generator.world_gallery import gallery_png, parse_seeds


def test_parse_seeds_ranges_and_lists():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("1,4,7-8") == [1, 4, 7, 8]
    for bad in ("a-b", "", "3-1"):
        with pytest.raises(UserError, match="--seeds"):
            parse_seeds(bad)


def test_gallery_png_lays_out_every_cell():
    rng = np.random.default_rng(0)
    cells = [{"seed": s, "caption": f"seed {s}", "preview": rng.integers(0, 255, (32, 64, 3), dtype=np.uint8),
              "plan": rng.integers(0, 255, (40, 40, 3), dtype=np.uint8)} for s in range(3)]
    png = gallery_png(cells, per_row=2)
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert img.ndim == 3 and img.shape[1] > img.shape[0]  # two rows of two seeds: wider than tall
    assert img.std() > 10  # the cells' pixels are there, not a blank page
