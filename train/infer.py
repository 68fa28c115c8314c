"""Inference on a tuple of real images (paper, Section 3.4).

All N images are resized anisotropically (no crop) to the bucket whose log aspect is closest to
the mean of the tuple's a_i, where ``a_i = log(W_i / H_i)`` of the native shape, or ``log 2`` for an
image the detector (Appendix C) flags as a full panorama; ``pi_i`` is the detector's flag. One
forward pass gives metric pointmaps in the first view's frame and camera-to-world poses (OpenCV
axes). :func:`write_outputs` writes one PLY point cloud per view and ``poses.json``::

    {"format": "lenscope-poses/1",
     "tuples": [{"id", "bucket": [h, w], "scale",
                 "views": [{"image", "c2w" (4x4, metres), "is_pano", "aspect", "ply",
                            "detector": {"rho_seam", "rho_pole", "eta"}}]}]}

``lenscope eval`` reads that file (ground truth in the same schema; only ``id`` and ``c2w`` are used).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import cv2
import numpy as np
import torch

from lenscope.atomic import write_bytes, write_json
from lenscope.config_io import load_dataclass
from lenscope.errors import UserError
from lenscope.train.batch import Batch
from lenscope.train.detector import PanoDetection, detect_panorama
from lenscope.train.engine import buckets as bk
from lenscope.train.engine.tuples import IMAGENET_MEAN, IMAGENET_STD
from lenscope.train.model import (
    LenscopeMapAnything,
    ModelConfig,
    build_model,
    load_checkpoint_by_name,
    model_config,
    quat_to_rotmat,
)

log = logging.getLogger(__name__)

POSES_FORMAT = "lenscope-poses/1"


def _imread(path: Path) -> tuple[np.ndarray | None, str]:
    """``cv2.imread`` of ``path`` and what its decoders printed on stderr meanwhile.

    OpenCV's decoders (libpng, libjpeg) report a damaged file on file descriptor 2 and return None;
    that text is caught here so that the caller can put it into one error message.
    """
    import os
    import sys
    import tempfile

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        return cv2.imread(str(path), cv2.IMREAD_UNCHANGED), ""
    with tempfile.TemporaryFile() as said:
        os.dup2(said.fileno(), 2)
        try:
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        said.seek(0)
        text = said.read().decode("utf-8", errors="replace")
    if img is not None and text:
        sys.stderr.write(text)
    return img, text


def read_image(path: str | Path) -> np.ndarray:
    """An 8- or 16-bit image file as display RGB float32 (H, W, 3) in [0, 1]."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p}: is a folder, expected an image file")
    if not p.is_file():
        raise UserError(f"{p}: no such image file")
    img, said = _imread(p)
    if img is None or img.size == 0:
        why = [line.strip() for line in said.splitlines() if line.strip()]
        raise UserError(f"{p}: not a readable image" + (f" ({why[-1]})" if why else " (unknown or damaged format)"))
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    elif img.shape[2] < 3:  # grey + alpha
        img = np.repeat(img[..., :1], 3, axis=-1)
    img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    scale = float(np.iinfo(img.dtype).max) if np.issubdtype(img.dtype, np.integer) else 1.0
    return np.clip(img.astype(np.float32) / scale, 0.0, 1.0)


def native_aspect(img: np.ndarray, detection: PanoDetection) -> float:
    """a_i: log(W/H) of the native shape, log 2 for a detected full panorama."""
    h, w = img.shape[:2]
    return math.log(2.0) if detection.is_pano else math.log(w / h)


def choose_bucket(aspects, scale: float = 1.0) -> tuple[int, int]:
    """The bucket (h, w) of the tuple engine's ten (``lenscope.train.engine.buckets``, long side 518 px, or
    ``518 * scale`` rounded to a multiple of 14 for small CPU runs) whose log(w/h) is closest to the
    mean of the log aspects ``aspects``."""
    long_side = max(14, 14 * int(round(518 * scale / 14)))
    mean = float(np.mean(aspects))
    return min(bk.buckets(long_side), key=lambda b: abs(math.log(b[1] / b[0]) - mean))


def prepare(images: list[np.ndarray], bucket: tuple[int, int] | None = None, bucket_scale: float = 1.0) -> Batch:
    """The network's input :class:`~lenscope.train.batch.Batch` of one tuple of display images: the
    normalised (1, N, 3, h, w) images, a_i and the detector's panorama flags; no ground truth. Its
    one ``meta`` record holds the detections, the bucket and the resized display images."""
    if not images:
        raise ValueError("images must hold at least one image")
    dets = [detect_panorama(im) for im in images]
    aspects = [native_aspect(im, d) for im, d in zip(images, dets)]
    h, w = bucket or choose_bucket(aspects, scale=bucket_scale)
    resized = [cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA) for im in images]
    img = np.stack([(r - IMAGENET_MEAN) / IMAGENET_STD for r in resized]).transpose(0, 3, 1, 2)
    return Batch(img=torch.from_numpy(np.ascontiguousarray(img)).float()[None],
                 aspect=torch.tensor([aspects], dtype=torch.float32),
                 is_pano=torch.tensor([[d.is_pano for d in dets]]),
                 meta=[{"detections": dets, "bucket": (h, w), "rgb": np.stack(resized)}])


def load_inference_model(checkpoint: str | Path, preset: str | None = None, device: str = "cpu") -> LenscopeMapAnything:
    """A network from a ``lenscope train`` checkpoint (its model config is inside) or, with ``preset``,
    from any state dict matched by name (e.g. the public MapAnything weights)."""
    path = Path(checkpoint)
    if not path.is_file():
        raise UserError(f"{path}: checkpoint not found")
    obj = torch.load(path, map_location="cpu", weights_only=False) if path.suffix != ".safetensors" else None
    if isinstance(obj, dict) and "model_config" in obj and preset is None:
        model = build_model(load_dataclass(ModelConfig, obj["model_config"], origin=f"{path}: model_config"), seed=0)
        model.load_state_dict(obj["model"])
    else:
        if preset is None:
            raise UserError(f"{path}: no model config inside; pass --preset")
        model = build_model(model_config(preset), seed=0)
        report = load_checkpoint_by_name(model, path)
        if report.missing:
            log.warning("lenscope infer: %s", report.summary())  # stderr: stdout carries results
    return model.to(device).eval()


@torch.no_grad()
def reconstruct(model: torch.nn.Module, images: list[np.ndarray], bucket=None, bucket_scale: float = 1.0,
                device: str = "cpu") -> dict:
    """One forward pass: metric points (N, h, w, 3) in view 0's frame, colours, validity, c2w (N, 4, 4)."""
    dev = torch.device(device)
    inp = prepare(images, bucket, bucket_scale).to(dev)
    info = inp.meta[0]
    use_amp = dev.type == "cuda"
    with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=use_amp):
        out = model(inp.img, inp.aspect, inp.is_pano)
    scale = out["scale"][0].float()
    c2w = torch.eye(4).repeat(len(images), 1, 1)
    c2w[:, :3, :3] = quat_to_rotmat(out["quat"][0].float()).cpu()
    c2w[:, :3, 3] = (out["trans"][0].float() * scale).cpu()
    valid = (torch.sigmoid(out["mask_logit"][0].float()) > 0.5).cpu().numpy()
    return {"points": out["metric_world_points"][0].float().cpu().numpy(), "rgb": info["rgb"], "valid": valid,
            "conf": out["conf"][0].float().cpu().numpy(), "c2w": c2w.numpy(), "scale": float(scale),
            "detections": info["detections"], "aspect": inp.aspect[0].tolist(), "bucket": info["bucket"]}


def ply_bytes(points: np.ndarray, rgb: np.ndarray) -> bytes:
    """A binary PLY point cloud (trimesh) of (M, 3) points with (M, 3) colours in [0, 1]."""
    import trimesh

    colours = np.concatenate([np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8),
                              np.full((len(rgb), 1), 255, np.uint8)], axis=1)
    return trimesh.PointCloud(vertices=points.astype(np.float64), colors=colours).export(file_type="ply")


def write_outputs(result: dict, out_dir: str | Path, names: list[str], tuple_id: str = "tuple_000") -> Path:
    """Write ``view_<i>.ply`` (valid pixels), ``pointmaps.npz`` and ``poses.json`` into ``out_dir``;
    returns the JSON path.

    ``pointmaps.npz`` holds per view i ``points_<iii>`` (h, w, 3) float32, the metric points in
    view 0's frame (metres) on the bucket grid, and ``valid_<iii>`` (h, w) bool, the pixels whose
    validity probability is above 0.5; the tuple in ``poses.json`` names it (``"pointmaps"``).
    """
    import io

    out = Path(out_dir)
    arrays = {}
    for i in range(len(names)):
        arrays[f"points_{i:03d}"] = np.asarray(result["points"][i], np.float32)
        arrays[f"valid_{i:03d}"] = np.asarray(result["valid"][i], bool)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    write_bytes(out / "pointmaps.npz", buf.getvalue())
    views = []
    for i, name in enumerate(names):
        m = result["valid"][i]
        ply = f"view_{i:03d}.ply"
        write_bytes(out / ply, ply_bytes(result["points"][i][m], result["rgb"][i][m]))
        d = result["detections"][i]
        views.append({"image": str(name), "c2w": result["c2w"][i].tolist(), "is_pano": bool(d.is_pano),
                      "aspect": float(result["aspect"][i]), "ply": ply,
                      "detector": {"rho_seam": d.rho_seam, "rho_pole": d.rho_pole, "eta": d.eta}})
    doc = {"format": POSES_FORMAT, "tuples": [{"id": tuple_id, "bucket": list(result["bucket"]),
                                               "scale": result["scale"], "views": views,
                                               "pointmaps": "pointmaps.npz"}]}
    path = out / "poses.json"
    write_json(path, doc)
    return path


def read_poses(path: str | Path) -> dict[str, np.ndarray]:
    """``{tuple id: (N, 4, 4) c2w}`` from a poses JSON file; UserError naming the file and the field
    for anything that is not that schema."""
    from lenscope.cli_checks import read_json

    path = Path(path)
    doc = read_json(path, dict, "poses file")
    if doc.get("format") != POSES_FORMAT:
        raise UserError(f"{path}: format must be {POSES_FORMAT!r}, got {doc.get('format')!r}")
    tuples = doc.get("tuples", [])
    if not isinstance(tuples, list):
        raise UserError(f"{path}: tuples: expected a list, got {type(tuples).__name__}")
    out = {}
    for i, t in enumerate(tuples):
        if not isinstance(t, dict):
            raise UserError(f"{path}: tuples[{i}]: expected an object, got {type(t).__name__}")
        try:
            views = t["views"]
            if not isinstance(views, list) or not views:
                raise UserError(f"{path}: tuple {t.get('id')!r}: views must be a non-empty list")
            c2w = np.array([v["c2w"] for v in views], dtype=np.float64)
            key = str(t["id"])
        except KeyError as exc:
            raise UserError(f"{path}: tuple {t.get('id')!r}: missing field {exc}") from None
        except TypeError:
            raise UserError(f"{path}: tuple {t.get('id')!r}: views must be objects with a 'c2w' field") from None
        except ValueError:
            raise UserError(f"{path}: tuple {t.get('id')!r}: c2w must be 4x4 matrices of numbers") from None
        if c2w.shape[1:] != (4, 4) or not np.all(np.isfinite(c2w)):
            raise UserError(f"{path}: tuple {t['id']!r}: c2w must be finite 4x4 matrices")
        out[key] = c2w
    return out
