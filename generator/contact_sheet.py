"""A contact sheet of one pose's first-generation pack: the panorama above its direct views.

Every image is shown in display sRGB (``lenscope.colour.to_display_srgb8``, the previews' conversion)
and labelled with its camera: model, FoV, angular resolution and size. Pure Python (PIL); the bytes
are deterministic for the same renders.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import write_bytes
from lenscope.colour import to_display_srgb8
from lenscope.shards.exr import read_exr

#: width of the sheet in pixels, and the height of a view tile
SHEET_WIDTH = 1536
TILE_HEIGHT = 256
LABEL = 30
GAP = 6


def _rgb(path: Path) -> np.ndarray:
    ch = read_exr(path, ["R", "G", "B"])
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1).astype(np.float32)


def _tile(image: np.ndarray, height: int):
    from PIL import Image

    im = Image.fromarray(to_display_srgb8(image))
    width = max(1, round(im.width * height / im.height))
    return im.resize((width, height), Image.Resampling.LANCZOS)


def contact_sheet(scene_dir: str | os.PathLike, views: list[dict], pose: int = 0) -> bytes:
    """PNG bytes of pose ``pose``'s panorama and direct views (``views``: records of ``views.json``)."""
    from PIL import Image, ImageDraw

    scene_dir = Path(scene_dir)
    own = [v for v in views if int(v["pose"]) == pose]
    pano = _tile(_rgb(scene_dir / sf.pose_dir(pose) / sf.RGB), SHEET_WIDTH // 2)
    pano = pano.resize((SHEET_WIDTH, SHEET_WIDTH // 2), Image.Resampling.LANCZOS)
    tiles = [(_tile(_rgb(scene_dir / sf.view_dir(pose, v["name"]) / sf.RGB), TILE_HEIGHT), v)
             for v in own]
    rows: list[list] = [[]]
    x = 0
    for tile, v in tiles:
        if rows[-1] and x + tile.width > SHEET_WIDTH:
            rows.append([])
            x = 0
        rows[-1].append((tile, v))
        x += tile.width + GAP
    height = LABEL + pano.height + GAP + len(rows) * (TILE_HEIGHT + LABEL + GAP)
    sheet = Image.new("RGB", (SHEET_WIDTH, height), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    draw.text((4, 8), f"pose {pose:04d}: panorama {pano.width}x{pano.height} (shown), equirectangular 360 deg",
              fill=(230, 230, 230))
    sheet.paste(pano, (0, LABEL))
    y = LABEL + pano.height + GAP
    for row in rows:
        x = 0
        for tile, v in row:
            cam = v["camera"]
            label = (f"{v['name']} ({cam['model']})\n{v['fov_deg']:.0f} deg  {v['px_per_deg']:.1f} px/deg  "
                     f"{cam['width']}x{cam['height']}")
            draw.text((x + 2, y + 2), label, fill=(230, 230, 230))
            sheet.paste(tile, (x, y + LABEL))
            x += tile.width + GAP
        y += TILE_HEIGHT + LABEL + GAP
    buf = io.BytesIO()
    sheet.save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_contact_sheet(scene_dir: str | os.PathLike, views: list[dict], out_png: str | os.PathLike,
                        pose: int = 0) -> None:
    """Write :func:`contact_sheet` atomically to ``out_png``."""
    write_bytes(out_png, contact_sheet(scene_dir, views, pose))
