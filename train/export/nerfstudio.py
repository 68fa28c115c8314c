"""nerfstudio datasets: one folder with its ``transforms.json`` per camera model.

nerfstudio takes one ``camera_model`` per transforms file, so a scene becomes up to four datasets:
``equirectangular/`` (the panoramas), ``pinhole/``, ``opencv/``, ``opencv_fisheye/`` and ``fisheye624/``
(the direct views and the manifold draws of each model; a draw of a model nerfstudio cannot hold is
rendered as its pinhole stand-in). Conventions (nerfstudio 1.1.5's ``NerfstudioDataParser`` and
``Cameras.generate_rays``): ``transform_matrix`` is camera-to-world in OpenGL axes (x right, y up, z
back), world frame metres; per-frame ``fl_x fl_y cx cy w h`` (and ``k1 k2 k3 p1 p2`` or ``k1..k4``) with
the top-left pixel's centre at (0.5, 0.5); ``applied_transform`` is the identity. ``depth/*.png`` is
16-bit millimetres (the dataparser's default ``depth_unit_scale_factor`` 1e-3): planar z for PINHOLE,
OPENCV and FISHEYE624 (nerfstudio multiplies it by the ray's ``directions_norm``, and its FISHEYE624 rays
lie on the z = 1 plane), the distance along the ray for OPENCV_FISHEYE and EQUIRECTANGULAR (unit
directions); 0 where invalid. ``masks/*.png`` marks the pixels
the camera has a ray for (0 outside a fisheye's image circle).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from lenscope.atomic import write_json
from lenscope.train.export import files
from lenscope.train.export.cameras import exported_camera, nerfstudio_camera
from lenscope.train.export.source import Frame, SceneFrames

#: OpenCV camera axes -> OpenGL camera axes (right-multiplied onto a camera-to-world matrix)
CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
#: nerfstudio models whose unnormalised rays lie on the z = -1 plane (their depth files are planar:
#: nerfstudio multiplies a depth by the ray's ``directions_norm``)
PLANAR = ("PINHOLE", "OPENCV", "FISHEYE624")


def frame_count(scene: SceneFrames, n_draws: int) -> int:
    """How many frames :func:`write_scene` writes."""
    return len(scene.poses) + scene.count_direct(lambda c: nerfstudio_camera(c) is not None) + n_draws


def _write_frame(out: Path, f: Frame, datasets: dict[str, list]) -> None:
    fields = nerfstudio_camera(f.camera)
    model = fields["camera_model"]
    folder = out / model.lower()
    has_ray = np.any(f.rays != 0, axis=-1)
    if model in PLANAR:
        depth, _ = files.z_depth(f.depth, f.rays, f.mask)
    else:
        depth = np.where(f.mask, f.depth, np.float32(0.0))
    entry = {"file_path": f"images/{f.name}.png", "depth_file_path": f"depth/{f.name}.png",
             "mask_path": f"masks/{f.name}.png", "transform_matrix": (f.c2w @ CV_TO_GL).tolist(),
             **{k: v for k, v in fields.items() if k != "camera_model"},
             "lenscope_kind": f.kind, "lenscope_pose": f.pose}
    files.write_rgb_png(folder / entry["file_path"], f.rgb)
    files.write_depth_png_mm(folder / entry["depth_file_path"], depth)
    files.write_mask_png(folder / entry["mask_path"], has_ray)
    datasets.setdefault(model, []).append(entry)


def write_scene(scene: SceneFrames, out: Path, draws: list, seed: int, step: Callable[[], None]) -> int:
    """Write scene ``scene``'s panoramas, direct views (those nerfstudio holds) and manifold ``draws``
    into ``out/<camera model>/``; ``step()`` after each frame. Returns the number of frames."""
    datasets: dict[str, list] = {}
    sources = (scene.panoramas(), scene.direct_views(lambda c: nerfstudio_camera(c) is not None),
               scene.manifold_views(draws, lambda c: exported_camera(c, "nerfstudio")))
    n = 0
    for source in sources:
        for f in source:
            _write_frame(out, f, datasets)
            n += 1
            step()
    for model, frames in sorted(datasets.items()):
        write_json(out / model.lower() / "transforms.json", {
            "camera_model": model, "applied_transform": np.eye(4)[:3].tolist(), "frames": frames})
    return n
