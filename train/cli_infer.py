"""``lenscope infer IMAGES... --checkpoint C --out DIR``: pointmaps (PLY) and poses (JSON) of a tuple."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("images", nargs="+", help="the views of one tuple (first = reference frame)")
    parser.add_argument("--checkpoint", required=True, help="lenscope train checkpoint or a state dict")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--preset", default=None, help="model preset for checkpoints without a config")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--bucket-scale", type=float, default=1.0, help="scale the 518 px buckets (CPU tests)")
    parser.add_argument("--id", default="tuple_000", help="tuple id written to poses.json")


def run(args) -> int:
    from lenscope.train.infer import load_inference_model, read_image, reconstruct, write_outputs

    images = [read_image(p) for p in args.images]
    model = load_inference_model(args.checkpoint, args.preset, args.device)
    result = reconstruct(model, images, bucket_scale=args.bucket_scale, device=args.device)
    path = write_outputs(result, args.out, args.images, args.id)
    flags = ", ".join(f"{'pano' if d.is_pano else 'view'}" for d in result["detections"])
    print(f"wrote {path} (bucket {result['bucket'][0]}x{result['bucket'][1]}, {flags})")
    return 0
