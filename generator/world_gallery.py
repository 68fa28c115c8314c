"""A picture of the generated world: each seed's Cycles preview beside its floor plan, in one PNG.

Each seed runs the pipeline's steps up to the preview (spec, mesh, poses, plan, Blender build, the
probe pose's preview render) in a temporary folder with the default dense config and the installed
CC0 library, then the previews and plans are laid out two seeds a row with their seed, building kind
and room types. ``make gallery`` writes ``docs/world_gallery.png``::

    python -m lenscope.generator.world_gallery docs/world_gallery.png --seeds 0-11
"""

from __future__ import annotations

import argparse
import io
import tempfile
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.atomic import write_bytes
from lenscope.errors import UserError

from .farm import parse_seeds
from .spec import SceneSpec
from .vocabulary import DENSITIES

#: pipeline steps a gallery cell needs (no panoramas, no ground truth)
STEPS = ("spec", "mesh", "poses", "plan", "blend", "preview")


def render_cells(seeds: list[int], work: Path, *, density: str = "dense", show: bool = True) -> list[dict]:
    """Run the gallery steps of every seed under ``work``; per seed its preview and plan images (RGB
    uint8 arrays) and a caption."""
    from PIL import Image
    from tqdm import tqdm

    from .pipeline import make_scene

    cells = []
    for seed in tqdm(seeds, desc="gallery", unit="scene", disable=not show):
        scene_dir = make_scene(seed, density=density, preset="preview", out=work, steps=STEPS)
        spec = SceneSpec.load(scene_dir / sf.SPEC)
        kind = spec.building.kind
        types = ", ".join(r.type.replace("_", " ") for r in spec.rooms)
        cells.append({"seed": seed, "caption": f"seed {seed} ({kind}): {types}",
                      "preview": np.asarray(Image.open(scene_dir / "preview.png").convert("RGB")),
                      "plan": np.asarray(Image.open(scene_dir / "plan.png").convert("RGB"))})
    return cells


def gallery_png(cells: list[dict], per_row: int = 2) -> bytes:
    """The cells laid out ``per_row`` seeds a row (preview, then plan), as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = (len(cells) + per_row - 1) // per_row
    fig, axes = plt.subplots(rows, 2 * per_row, figsize=(6.4 * per_row, 1.75 * rows),
                             gridspec_kw={"width_ratios": [2, 1] * per_row}, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for i, cell in enumerate(cells):
        r, c = divmod(i, per_row)
        axes[r, 2 * c].imshow(cell["preview"])
        axes[r, 2 * c].set_title(cell["caption"], fontsize=6, loc="left")
        axes[r, 2 * c + 1].imshow(cell["plan"])
    fig.tight_layout(pad=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    from PIL import Image

    out = io.BytesIO()  # a 256-colour palette: a third of the bytes, for a picture in the docs
    Image.open(io.BytesIO(buf.getvalue())).convert("RGB").quantize(256).save(out, format="PNG", optimize=True)
    return out.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="PNG to write (docs/world_gallery.png)")
    ap.add_argument("--seeds", default="0-11")
    ap.add_argument("--density", choices=DENSITIES, default="dense")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        with tempfile.TemporaryDirectory(prefix="lenscope-gallery-") as tmp:
            cells = render_cells(seeds, Path(tmp), density=args.density)
        write_bytes(args.out, gallery_png(cells))
    except UserError as exc:
        print(f"world_gallery: error: {exc}")
        return 2
    print(f"wrote {args.out} ({len(cells)} scenes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
