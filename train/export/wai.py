"""MapAnything's WAI scene folder: ``scene_meta.json``, ``images/``, ``depth/``, ``masks/``, ``covisibility/``.

Conventions (MapAnything's ``mapanything/utils/wai``): ``camera_convention`` "opencv" (camera-to-world
``transform_matrix``, OpenCV camera frame, world frame metres), ``scale_type`` "metric", per-frame
intrinsics ``fl_x fl_y cx cy w h`` with pixel (0, 0)'s centre at (0, 0) (its unprojection uses
``u = arange(W)``), per-frame ``camera_model`` PINHOLE, OPENCV or OPENCV_FISHEYE (the distortion keys in
the frame only: a scene-level k1 would make its PINHOLE frames fail). ``depth/*.exr`` holds planar depth
(camera z, metres; float32 channel Y: WAI reads EXR with OpenCV), 0 where invalid, which includes rays
more than 90 degrees off axis; ``masks/*.png`` is that validity. ``covisibility/v0/`` holds the
frames' (N, N) covisibility (:func:`.files.covisibility`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from lenscope.atomic import write_json
from lenscope.train.engine.rng import counter_rng
from lenscope.train.export import files
from lenscope.train.export.cameras import exported_camera, wai_camera
from lenscope.train.export.source import RNG_FINGERPRINT, SceneFrames

DATASET = "lenscope"
VERSION = "0.1"
FRAME_MODALITIES = {
    "image": {"frame_key": "image", "format": "image"},
    "depth": {"frame_key": "depth", "format": "depth"},
    "mask": {"frame_key": "mask_path", "format": "binary"},
}


def frame_count(scene: SceneFrames, n_draws: int) -> int:
    """How many frames :func:`write_scene` writes."""
    return scene.count_direct(lambda c: wai_camera(c) is not None) + n_draws


def write_scene(scene: SceneFrames, out: Path, draws: list, seed: int, step: Callable[[], None]) -> int:
    """Write scene ``scene``'s direct views (those WAI holds) and manifold ``draws`` into the WAI folder
    ``out``; ``step()`` after each frame. Returns the number of frames."""
    frames, covis = [], []
    rng = counter_rng(RNG_FINGERPRINT, seed, 0, scene.scene, "wai-covisibility")
    direct = scene.direct_views(lambda c: wai_camera(c) is not None)
    drawn = scene.manifold_views(draws, lambda c: exported_camera(c, "wai"))
    for source in (direct, drawn):
        for f in source:
            z, ok = files.z_depth(f.depth, f.rays, f.mask)
            entry = {"frame_name": f.name, "image": f"images/{f.name}.png", "file_path": f"images/{f.name}.png",
                     "depth": f"depth/{f.name}.exr", "mask_path": f"masks/{f.name}.png",
                     "transform_matrix": np.asarray(f.c2w, dtype=np.float64).tolist(), **wai_camera(f.camera),
                     "lenscope_kind": f.kind, "lenscope_pose": f.pose}
            files.write_rgb_png(out / entry["image"], f.rgb)
            files.write_depth_exr(out / entry["depth"], z)
            files.write_mask_png(out / entry["mask_path"], ok)
            frames.append(entry)
            covis.append(files.covis_frame(f, rng))
            step()
    n = len(frames)
    if n:
        cov = files.covisibility(covis)
        path = out / "covisibility" / "v0" / f"pairwise_covisibility--{n}x{n}.npy"
        files.write_npy(path, cov)
    write_json(out / "scene_meta.json", {
        "scene_name": scene.scene, "dataset_name": DATASET, "version": VERSION, "shared_intrinsics": False,
        "camera_model": "PINHOLE", "camera_convention": "opencv", "scale_type": "metric",
        "frames": frames, "frame_modalities": FRAME_MODALITIES, "scene_modalities": {},
        "_applied_transform": np.eye(4).tolist(), "_applied_transforms": {},
    })
    return n
