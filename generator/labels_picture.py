"""``docs/labels.png``: one pose's RGB, depth, normal, semantic, instance and albedo side by side
(``make labels-picture``).

``python -m lenscope.generator.labels_picture OUT.png --seed 0 [--preset preview] [--out out]`` makes
what the picture needs of scene ``seed`` through the pipeline (spec, mesh, poses, Blender build, ground
truth, and the Cycles render of the one pose; resumable, nothing else is rendered) and draws it.
:func:`labels_picture` draws an existing render folder.

Display: RGB and albedo in display sRGB (``lenscope.colour.to_display_srgb8``, the previews'
conversion); depth with matplotlib's ``turbo`` map from 0 to its 99th percentile (black: invalid);
normals as ``(n + 1) / 2`` of the world-frame vector (X red, Y green, Z blue; black: miss); classes and
instances in fixed pseudo-random colours per id (black: 0). Pure numpy and PIL apart from the colour
map; the bytes are deterministic for the same files.
"""

from __future__ import annotations

import argparse
import io
import os
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import write_bytes
from lenscope.colour import to_display_srgb8
from lenscope.shards.exr import read_exr
from lenscope.shards.format import decode_u16_png

#: width of one tile (a 2:1 panorama tile is half as high), tiles per row
TILE_WIDTH = 512
PER_ROW = 3
LABEL = 22
GAP = 4
PANELS = ("rgb", "depth", "normal", "semantic", "instance", "albedo")


def id_colours(n: int, salt: int) -> np.ndarray:
    """(n, 3) uint8 colours for ids 0..n-1 from a fixed stream (id 0 black): the same ids, the same colours."""
    rng = np.random.default_rng(np.random.SeedSequence([salt, 7]))
    lut = rng.integers(40, 256, size=(n, 3)).astype(np.uint8)
    lut[0] = 0
    return lut


def _rgb(path: Path) -> np.ndarray:
    ch = read_exr(path, ["R", "G", "B"])
    return np.stack([ch[c] for c in "RGB"], axis=-1).astype(np.float32)


def panels(render_dir: str | os.PathLike) -> dict[str, np.ndarray]:
    """The six display images (H, W, 3) uint8 of one render folder (``renders/<pppp>`` or a view's)."""
    from matplotlib import colormaps

    d = Path(render_dir)
    depth = read_exr(d / sf.DEPTH, ["Z"])["Z"].astype(np.float64)
    valid = depth > 0
    top = float(np.percentile(depth[valid], 99)) if valid.any() else 1.0
    turbo = (np.asarray(colormaps["turbo"](np.linspace(0.0, 1.0, 256)))[:, :3] * 255).round().astype(np.uint8)
    depth_rgb = turbo[np.clip(np.round(depth / top * 255), 0, 255).astype(np.int64)]
    depth_rgb[~valid] = 0
    n = read_exr(d / sf.NORMAL, ["X", "Y", "Z"])
    normal = np.stack([n[c] for c in "XYZ"], axis=-1).astype(np.float64)
    normal_rgb = np.round((normal + 1.0) * 127.5).clip(0, 255).astype(np.uint8)
    normal_rgb[np.all(normal == 0, axis=-1)] = 0
    semantic = decode_u16_png((d / sf.SEMANTIC).read_bytes())
    instance = decode_u16_png((d / sf.INSTANCE).read_bytes())
    return {"rgb": to_display_srgb8(_rgb(d / sf.RGB)), "depth": depth_rgb, "normal": normal_rgb,
            "semantic": id_colours(65536, 1)[semantic], "instance": id_colours(65536, 2)[instance],
            "albedo": to_display_srgb8(_rgb(d / sf.ALBEDO))}


def labels_picture(render_dir: str | os.PathLike, out_png: str | os.PathLike, *, title: str = "") -> Path:
    """Draw one render folder's six images in a 3 x 2 grid with their names; write ``out_png``
    atomically (a 256-colour palette PNG, small enough for the docs). Returns the path."""
    from PIL import Image, ImageDraw

    images = panels(render_dir)
    h0, w0 = images["rgb"].shape[:2]
    tile_h = max(1, round(TILE_WIDTH * h0 / w0))
    rows = (len(PANELS) + PER_ROW - 1) // PER_ROW
    head = LABEL if title else 0
    sheet = Image.new("RGB", (PER_ROW * TILE_WIDTH + (PER_ROW - 1) * GAP, head + rows * (LABEL + tile_h + GAP)),
                      (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    if title:
        draw.text((4, 4), title, fill=(230, 230, 230))
    for i, name in enumerate(PANELS):
        # label images are resampled with NEAREST (ids and normals are not blended), photos with LANCZOS
        resample = Image.Resampling.LANCZOS if name in ("rgb", "albedo") else Image.Resampling.NEAREST
        tile = Image.fromarray(images[name]).resize((TILE_WIDTH, tile_h), resample)
        x, y = (i % PER_ROW) * (TILE_WIDTH + GAP), head + (i // PER_ROW) * (LABEL + tile_h + GAP)
        draw.text((x + 4, y + 4), {"rgb": "rgb.exr", "depth": "depth.exr", "normal": "normal.exr",
                                   "semantic": "semantic.png", "instance": "instance.png",
                                   "albedo": "albedo.exr"}[name], fill=(230, 230, 230))
        sheet.paste(tile, (x, y + LABEL))
    buf = io.BytesIO()
    sheet.quantize(256).save(buf, format="PNG", optimize=True)
    write_bytes(out_png, buf.getvalue())
    return Path(out_png)


def make_pose(seed: int, out: str | os.PathLike = "out", *, preset: str = "preview", pose: int = 0,
              device: str = "auto", show: bool = True) -> Path:
    """Scene ``seed``'s render folder of ``pose`` with its ground truth, labels and Cycles render, made
    through the pipeline (resumable); only that pose is rendered. Returns the folder."""
    from lenscope.errors import UserError
    from lenscope.generator.pipeline import make_job, run_scene
    from lenscope.generator.pose_steps import step_render
    from lenscope.generator.scene_steps import Scene

    job = make_job(seed, preset=preset, out=out, device=device)
    run_scene(job, ["spec", "mesh", "poses", "blend", "groundtruth"], show=show)
    scene = Scene(job)
    if not 0 <= pose < len(scene.c2w()):
        raise UserError(f"pose: expected 0 to {len(scene.c2w()) - 1}, got {pose}")
    step_render(scene, block=[pose])
    return job.scene_dir / sf.pose_dir(pose)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("png", help="output PNG (docs/labels.png)")
    ap.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    ap.add_argument("--preset", default="preview", help="render preset (default preview)")
    ap.add_argument("--pose", type=int, default=0, help="pose index (default 0)")
    ap.add_argument("--out", default="out", help="output root of the scene (default out)")
    ap.add_argument("--device", default="auto", help="Cycles device (default auto)")
    args = ap.parse_args(argv)
    from lenscope.errors import UserError

    try:
        folder = make_pose(args.seed, args.out, preset=args.preset, pose=args.pose, device=args.device)
    except UserError as exc:
        print(f"error: {exc}")
        return 2
    path = labels_picture(folder, args.png, title=f"seed {args.seed}, pose {args.pose}, preset {args.preset}")
    print(f"{path}: {path.stat().st_size // 1024} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
