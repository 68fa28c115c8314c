"""Contact sheet of the procedural finishes: every finish family at a few seeds (pure numpy + Pillow).

``python -m lenscope.generator.finishes_gallery OUT.png [--seeds 3] [--size 112]`` writes a PNG grid:
one row per family of ``FAMILY_PATTERN`` (its parameters drawn as a scene would), one column per seed
showing 2 x 2 repeats (the seams between them are the texture's own edges) lit by a raking light
through the normal map, then the roughness and normal maps of the first seed. No Blender.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lenscope.atomic import write_bytes

from .materials import sample_material
from .procedural_textures import render_texture, texture_record
from .vocabulary import MaterialFamily

#: the rows of the sheet: one family per procedural finish pattern (wood_panel beside parquet's planks)
ROWS: tuple[MaterialFamily, ...] = (
    MaterialFamily.TILES, MaterialFamily.BRICK, MaterialFamily.PARQUET, MaterialFamily.WOOD_PANEL,
    MaterialFamily.WALLPAPER, MaterialFamily.CONCRETE, MaterialFamily.CARPET, MaterialFamily.VINYL,
    MaterialFamily.CEILING_PANELS, MaterialFamily.MARBLE)
#: Direction towards the raking light in tangent space (from the upper left, low).
LIGHT = np.array([-0.6, 0.5, 0.62])


def _relit(color: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The sRGB colour map shaded by its OpenGL normal map under LIGHT (uint8)."""
    n = normal.astype(np.float64) / 255.0 * 2.0 - 1.0
    shade = np.clip(n @ (LIGHT / np.linalg.norm(LIGHT)), 0.0, 1.0) / (LIGHT[2] / np.linalg.norm(LIGHT))
    return np.clip(color.astype(np.float64) * (0.25 + 0.75 * shade[..., None]), 0, 255).astype(np.uint8)


def _cell(img: np.ndarray, size: int) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.fromarray(img).resize((size, size), Image.Resampling.LANCZOS).convert("RGB"))


def finishes_sheet(seeds: int = 3, size: int = 112) -> np.ndarray:
    """The contact sheet as an RGB uint8 array (rows: ROWS; columns: seeds, roughness, normal)."""
    rows = []
    for fam in ROWS:
        cells, first = [], None
        for seed in range(seeds):
            params = sample_material(fam, np.random.default_rng([seed, 31]))["params"]
            rec = texture_record(fam, params, np.random.default_rng([seed, 32]), size=256)
            m = render_texture(rec["pattern"], rec["params"], rec["seed"], rec["size_px"], scale_m=rec["scale_m"])
            first = first or m
            cells.append(_cell(np.tile(_relit(m.color, m.normal), (2, 2, 1)), size))
        cells.append(_cell(np.repeat(first.roughness[..., None], 3, axis=-1), size))
        cells.append(_cell(first.normal, size))
        rows.append(np.concatenate([np.pad(c, ((2, 2), (2, 2), (0, 0)), constant_values=255) for c in cells], axis=1))
    return np.concatenate(rows, axis=0)


def _label(sheet: np.ndarray, size: int) -> np.ndarray:
    from PIL import Image, ImageDraw

    im = Image.fromarray(np.pad(sheet, ((0, 0), (110, 0), (0, 0)), constant_values=255))
    draw = ImageDraw.Draw(im)
    for i, fam in enumerate(ROWS):
        draw.text((6, i * (size + 4) + size // 2 - 6), fam, fill=(0, 0, 0))
    return np.asarray(im)


def main(argv: list[str] | None = None) -> int:
    from io import BytesIO

    from PIL import Image

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--size", type=int, default=112)
    args = ap.parse_args(argv)
    sheet = _label(finishes_sheet(args.seeds, args.size), args.size)
    buf = BytesIO()
    Image.fromarray(sheet).save(buf, format="PNG", optimize=True)
    write_bytes(args.out, buf.getvalue())
    print(f"{args.out}: {sheet.shape[1]}x{sheet.shape[0]}, {len(buf.getvalue()) // 1024} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
