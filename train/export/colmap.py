"""A COLMAP text model: ``sparse/0/cameras.txt``, ``images.txt``, ``points3D.txt`` and ``images/``.

Only the rectilinear frames: the direct pinhole views and the manifold draws as PINHOLE, OPENCV or
FULL_OPENCV (a draw of another model is rendered as its pinhole stand-in). Conventions (COLMAP):
``images.txt`` holds world-to-camera poses, quaternion ``QW QX QY QZ`` (Hamilton) and translation
``TX TY TZ`` (metres, OpenCV camera frame, world frame metres); pixel coordinates put the top-left
pixel's centre at (0.5, 0.5). Frames with the same intrinsics share a camera. ``points3D.txt`` holds
``POINTS_PER_VIEW`` points of each image sampled (seeded) from its valid pixels and placed at their exact
depth, each observed by that image (its ``POINTS2D`` at the pixel centre), colour from the image,
error 0.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from lenscope.atomic import write_text
from lenscope.camera_models.rotations import matrix_to_quaternion
from lenscope.colour import to_display_srgb8
from lenscope.train.engine.rng import counter_rng
from lenscope.train.export import files
from lenscope.train.export.cameras import HALF_PIXEL, colmap_camera, exported_camera
from lenscope.train.export.source import RNG_FINGERPRINT, SceneFrames

POINTS_PER_VIEW = 256  #: points3D sampled per image (fewer where it has fewer valid pixels)


def frame_count(scene: SceneFrames, n_draws: int) -> int:
    """How many frames :func:`write_scene` writes."""
    return scene.count_direct(lambda c: colmap_camera(c) is not None) + n_draws


def _num(x: float) -> str:
    return repr(float(x))


def write_scene(scene: SceneFrames, out: Path, draws: list, seed: int, step: Callable[[], None],
                points_per_view: int = POINTS_PER_VIEW) -> int:
    """Write the COLMAP model of scene ``scene`` (direct pinholes and manifold ``draws``) into ``out``;
    ``step()`` after each image. Returns the number of images."""
    cameras: dict[tuple, int] = {}
    image_lines, point_lines = [], []
    next_point = 1
    direct = scene.direct_views(lambda c: colmap_camera(c) is not None)
    drawn = scene.manifold_views(draws, lambda c: exported_camera(c, "colmap"))
    image_id = 0
    for source in (direct, drawn):
        for f in source:
            image_id += 1
            model, params = colmap_camera(f.camera)
            key = (model, int(f.camera.width), int(f.camera.height), *(float(p) for p in params))
            cam_id = cameras.setdefault(key, len(cameras) + 1)
            R_wc = f.c2w[:3, :3].T
            t_wc = -R_wc @ f.c2w[:3, 3]
            q = matrix_to_quaternion(R_wc)
            name = f"{f.name}.png"
            files.write_rgb_png(out / "images" / name, f.rgb)
            rng = counter_rng(RNG_FINGERPRINT, seed, 0, scene.scene, "colmap-points", image_id)
            valid = np.flatnonzero(f.mask.reshape(-1))
            if len(valid) > points_per_view:
                valid = np.sort(rng.choice(valid, points_per_view, replace=False))
            xyz = files.world_points(f.rays, f.depth, f.c2w, valid)
            colours = to_display_srgb8(f.rgb).reshape(-1, 3)[valid]
            w = f.depth.shape[1]
            obs = []
            for j, (p, c, flat) in enumerate(zip(xyz, colours, valid)):
                u, v = flat % w + HALF_PIXEL, flat // w + HALF_PIXEL
                obs.append(f"{_num(u)} {_num(v)} {next_point}")
                point_lines.append(f"{next_point} {_num(p[0])} {_num(p[1])} {_num(p[2])} "
                                   f"{int(c[0])} {int(c[1])} {int(c[2])} 0.0 {image_id} {j}")
                next_point += 1
            image_lines.append(f"{image_id} {' '.join(_num(x) for x in q)} {' '.join(_num(x) for x in t_wc)} "
                               f"{cam_id} {name}")
            image_lines.append(" ".join(obs))
            step()
    camera_lines = [f"{cid} {key[0]} {key[1]} {key[2]} {' '.join(_num(p) for p in key[3:])}"
                    for key, cid in cameras.items()]
    sparse = out / "sparse" / "0"
    write_text(sparse / "cameras.txt", "# Camera list with one line of data per camera:\n"
               "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n" + "".join(line + "\n" for line in camera_lines))
    write_text(sparse / "images.txt", "# Image list with two lines of data per image:\n"
               "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
               "#   POINTS2D[] as (X, Y, POINT3D_ID)\n" + "".join(line + "\n" for line in image_lines))
    write_text(sparse / "points3D.txt", "# 3D point list with one line of data per point:\n"
               "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
               + "".join(line + "\n" for line in point_lines))
    return image_id
