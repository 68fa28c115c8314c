"""``lenscope infer IMAGES... --checkpoint C --out DIR``: pointmaps (one PLY per view and
``pointmaps.npz``, the metric grids ``lenscope eval`` scores) and poses (JSON) of a tuple."""

from __future__ import annotations

import argparse

from lenscope.cli_checks import (
    check_device,
    checkpoint_file,
    existing_file,
    in_range,
    loading,
    one_of,
    output_dir,
    terse_errors,
)
from lenscope.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    terse_errors(parser)
    parser.add_argument("images", nargs="+", help="the views of one tuple (first = reference frame)")
    parser.add_argument("--checkpoint", required=True, help="lenscope train checkpoint or a state dict")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--preset", default=None, help="model preset for checkpoints without a config")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--bucket-scale", type=float, default=1.0, help="scale the 518 px buckets (CPU tests)")
    parser.add_argument("--id", default="tuple_000", help="tuple id written to poses.json")




def run(args) -> int:
    # the checks that need no torch come first: bad input fails before the slow imports
    in_range("--bucket-scale", args.bucket_scale, 0.01, 4)
    if not args.id.strip():
        raise UserError("--id: must not be empty")
    output_dir(args.out)
    for p in args.images:
        existing_file(p, "image")
    checkpoint_file(args.checkpoint)
    check_device(args.device)

    from lenscope.train.infer import load_inference_model, read_image, reconstruct, write_outputs
    from lenscope.train.model import PRESETS

    if args.preset is not None:
        one_of("--preset", args.preset, sorted(PRESETS))
    images = [read_image(p) for p in args.images]
    with loading(args.checkpoint):
        model = load_inference_model(args.checkpoint, args.preset, args.device)
    result = reconstruct(model, images, bucket_scale=args.bucket_scale, device=args.device)
    path = write_outputs(result, args.out, args.images, args.id)
    flags = ", ".join(f"{'pano' if d.is_pano else 'view'}" for d in result["detections"])
    print(f"wrote {path} and {path.with_name('pointmaps.npz')} (bucket {result['bucket'][0]}x{result['bucket'][1]}, "
          f"{flags})")
    return 0
