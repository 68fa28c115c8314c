"""Previews of the same seeds with and without the CC0 asset library, side by side (docs picture).

``python -m lenscope.generator.blender.asset_previews docs/generator_assets.png [--seeds 60 61]
[--density dense] [--width 512] [--samples 16]`` generates each seed twice, with ``SceneConfig.assets``
``"none"`` (procedural furniture and materials, the procedural sky) and ``"auto"`` (the installed
library: catalog furniture, the catalog's photo textures on texturable materials, an HDRI through
the windows), builds both in fresh Blender workers (exposure rule on) and renders the probe-pose
preview of each (equirectangular, display sRGB). Rows are seeds; left ``none``, right ``auto``.
Pure Python here: Blender runs only in the worker processes.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

from lenscope.atomic import write_bytes
from lenscope.errors import UserError
from lenscope.generator.vocabulary import DENSITIES


def make_preview(seed: int, density: str, assets: str, workdir: Path, width: int, samples: int) -> dict:
    """Spec, mesh, scene.blend and preview.png of one seed in ``workdir``; returns what was made and
    the seconds of the build and of the preview render."""
    from lenscope.generator.asset_furniture import resolve_library
    from lenscope.generator.blender_jobs import BuildJob, PreviewJob, run_worker
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.spec import generate_spec
    from lenscope.generator.textures import scene_textures

    config = SceneConfig(density=density).replace(assets=assets)
    library = resolve_library(config.assets)
    spec = generate_spec(seed, config, library=library, textures=scene_textures(None, library))
    workdir.mkdir(parents=True, exist_ok=True)
    spec.save(workdir / "scene.json")
    build_meshes(spec).save(workdir / "mesh.npz")
    t0 = time.perf_counter()
    run_worker(BuildJob(spec=str(workdir / "scene.json"), mesh=str(workdir / "mesh.npz"), out=str(workdir / "scene.blend"),
                        asset_root=None if library is None else str(library.root)), workdir)
    t1 = time.perf_counter()
    run_worker(PreviewJob(blend=str(workdir / "scene.blend"), out=str(workdir / "preview.png"), width=width,
                          height=width // 2, samples=samples), workdir)
    hdri = spec.environment.get("hdri")
    return {"png": workdir / "preview.png", "seed": seed, "assets": assets,
            "catalog_pieces": sum(1 for ob in spec.objects if "asset" in ob.params),
            "textured": sum(1 for m in spec.materials if m.texture and m.family != "asset"),
            "hdri": None if hdri is None else hdri["asset"], "seconds_build": round(t1 - t0, 1),
            "seconds_preview": round(time.perf_counter() - t1, 1)}


def caption(p: dict) -> str:
    """One line under a preview: seed, setting and what the library added."""
    if p["assets"] == "none":
        return f"seed {p['seed']}, assets none: procedural furniture and materials, sky"
    return (f"seed {p['seed']}, assets auto: {p['catalog_pieces']} catalog pieces, {p['textured']} photo-textured "
            f"materials, {p['hdri']}")


def compose(previews: list[list[dict]], out_png: str | Path) -> None:
    """Grid of previews (rows of dicts from :func:`make_preview`) with a caption under each, as PNG."""
    from PIL import Image, ImageDraw

    images = [[Image.open(p["png"]).convert("RGB") for p in row] for row in previews]
    w, h = images[0][0].size
    pad, text_h = 6, 16
    sheet = Image.new("RGB", (len(images[0]) * (w + pad) + pad, len(images) * (h + text_h + pad) + pad), "white")
    draw = ImageDraw.Draw(sheet)
    for r, row in enumerate(images):
        for c, img in enumerate(row):
            x, y = pad + c * (w + pad), pad + r * (h + text_h + pad)
            sheet.paste(img, (x, y))
            draw.text((x + 2, y + h + 2), caption(previews[r][c]), fill=(0, 0, 0))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    write_bytes(out_png, buf.getvalue())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lenscope.generator.blender.asset_previews", description=__doc__)
    parser.add_argument("out", help="the PNG to write")
    parser.add_argument("--seeds", type=int, nargs="+", default=[60, 61])
    parser.add_argument("--density", default="dense", choices=DENSITIES)
    parser.add_argument("--width", type=int, default=512, help="preview width (height: half)")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--workdir", help="keep the scenes here (default: a temporary folder)")
    args = parser.parse_args(argv)
    from lenscope.generator.asset_furniture import resolve_library

    if resolve_library("auto") is None:
        raise UserError("asset library: none installed (lenscope assets fetch); the picture compares with it")
    with tempfile.TemporaryDirectory(prefix="lenscope-previews-") as tmp:
        root = Path(args.workdir or tmp)
        rows = []
        for seed in args.seeds:
            row = [make_preview(seed, args.density, assets, root / f"{seed}_{assets}", args.width, args.samples)
                   for assets in ("none", "auto")]
            for p in row:
                print(f"seed {p['seed']} assets {p['assets']}: build {p['seconds_build']} s, "
                      f"preview {p['seconds_preview']} s ({caption(p)})", flush=True)
            rows.append(row)
        compose(rows, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
