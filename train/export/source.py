"""The frames an export writes, read from a scene folder or a shard through one interface.

:func:`open_source` opens either (a scene folder is packed into a temporary shard first, so both are
read by :class:`lenscope.shards.ShardReader`); :class:`SceneFrames` yields one scene's frames: its
panoramas, its direct views (generation 1) and ``n`` manifold views drawn by the tuple engine from a
seed and resampled from the full-resolution panoramas. Every frame carries the exact ground truth:
unit rays (OpenCV camera frame), radial depth (metres, 0 where invalid) and the validity mask.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.camera_models import CameraModel, camera_from_dict
from lenscope.errors import UserError
from lenscope.scene_records import read_poses

#: the tuple size of the manifold draws (the engine's Algorithm 1 plans K >= 2 poses per tuple)
DRAW_K = 4
#: the counter-RNG fingerprint of the export's manifold draws
RNG_FINGERPRINT = "lenscope.export"
#: tuples (times those needed) the manifold draws may spend passing over fallback tuples
FALLBACK_TRIES = 4
#: a panorama pixel whose depth's second difference (along x or y) exceeds ``DISCONTINUITY_M`` plus
#: ``DISCONTINUITY_REL`` times its depth times the square of the panorama's pixel angle (radians) is at a
#: discontinuity, which a manifold view's depth is not interpolated across (the engine's ``mixed_depth``
#: test; a smooth surface's second difference grows as that square). 768 px wide: 0.002 m + 0.1 %.
DISCONTINUITY_M = 0.002
DISCONTINUITY_REL = 15.0


@dataclass
class Frame:
    """One exported image and its exact ground truth.

    ``name``: file stem; ``kind``: "panorama", "direct" or "manifold"; ``pose``: the panorama pose it
    belongs to; ``camera``: its Lenscope model; ``c2w``: (4, 4) camera-to-world, OpenCV camera frame,
    world frame metres; ``rgb`` (H, W, 3) float32 scene-linear; ``depth`` (H, W) float32 radial metres
    (0 invalid); ``mask`` (H, W) bool; ``rays`` (H, W, 3) float32 unit camera-frame rays.
    """

    name: str
    kind: str
    pose: int
    camera: CameraModel
    c2w: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    rays: np.ndarray


def _is_scene_folder(path: Path) -> bool:
    return (path / sf.POSES).is_file()


def check_renders(scene_dir: Path) -> int:
    """The number of poses of the scene folder; UserError unless each has its rendered files."""
    _, poses = read_poses(scene_dir)
    for k in range(len(poses)):
        for name in (sf.RGB, sf.DEPTH, sf.MASK):
            p = scene_dir / sf.pose_dir(k) / name
            if not p.is_file():
                raise UserError(f"{scene_dir}: the scene has no renders ({sf.pose_dir(k)}/{name} is missing)")
    return len(poses)


@contextlib.contextmanager
def open_source(path: str | Path, progress: bool = False) -> Iterator:
    """A :class:`ShardReader` over ``path``: a shard file, or a scene folder packed into a temporary
    shard (removed on exit; a progress bar per pose with ``progress``). Raises UserError for a missing
    path, a folder that is no scene folder, or a scene without renders."""
    from tqdm import tqdm

    from lenscope.shards import ShardReader, write_shard

    p = Path(path)
    if not p.exists():
        raise UserError(f"{p}: no such scene folder or shard")
    if p.is_dir():
        if not _is_scene_folder(p):
            raise UserError(f"{p}: not a scene folder (no {sf.POSES}) and not a shard")
        n_poses = check_renders(p)
        with tempfile.TemporaryDirectory(prefix="lenscope-export-") as tmp:
            shard = Path(tmp) / f"{p.resolve().name}.tar"
            with tqdm(total=n_poses, desc="export: reading the scene", unit="pose", disable=not progress) as bar:
                write_shard([p], shard, progress=bar.update)
            reader = ShardReader(shard)
            try:
                yield reader
            finally:
                reader.close()
        return
    reader = ShardReader(p)  # a file that is no shard: an IntegrityError (a UserError) naming it
    try:
        yield reader
    finally:
        reader.close()


class SceneFrames:
    """The frames of scene ``scene`` of ``reader`` (a :class:`ShardReader`)."""

    def __init__(self, reader, scene: str):
        self.reader = reader
        self.scene = scene
        self.poses = reader.poses(scene)

    def panoramas(self) -> Iterator[Frame]:
        """Every pose's panorama (equirectangular, full resolution)."""
        cam = camera_from_dict(self.reader.camera(self.scene))
        for k in range(len(self.poses)):
            a = self.reader.read(self.scene, [k], ("rgb", "depth", "mask", "rays"), level=0)
            yield Frame(f"pano_{k:04d}", "panorama", k, cam, self.poses[k].copy(), a["rgb"][0], a["depth"][0],
                        a["mask"][0], a["rays"][0])

    def direct_views(self, keep: Callable[[CameraModel], bool] = lambda cam: True) -> Iterator[Frame]:
        """The direct views (generation 1; none for generation 2) whose camera ``keep`` accepts."""
        views = self.reader.views(self.scene)
        for i, v in enumerate(views):
            cam = camera_from_dict(v["camera"])
            if not keep(cam):
                continue
            a = self.reader.read_views(self.scene, [i], ("rgb", "depth", "mask", "rays"))
            yield Frame(f"view_{v['pose']:04d}_{v['name']}", "direct", int(v["pose"]), cam,
                        np.asarray(v["c2w"], dtype=np.float64), a["rgb"][0], a["depth"][0], a["mask"][0], a["rays"][0])

    def count_direct(self, keep: Callable[[CameraModel], bool] = lambda cam: True) -> int:
        """How many direct views :meth:`direct_views` yields with ``keep``."""
        return sum(1 for v in self.reader.views(self.scene) if keep(camera_from_dict(v["camera"])))

    def manifold_draws(self, n: int, seed: int, long_side: int) -> list[tuple[int, CameraModel, np.ndarray]]:
        """``n`` manifold views ``(pose, drawn camera, camera-to-world (4, 4))`` of the tuple engine's
        Algorithm 1 (plans, camera draws, online covisibility repair), all from ``seed``: the draws of
        consecutive tuples of up to ``DRAW_K`` views (the last one cut to ``n``). Tuples that fell back
        to whole panoramas are passed over while ``FALLBACK_TRIES`` times the tuples needed are not spent."""
        from lenscope.train.engine.rng import counter_rng
        from lenscope.train.engine.tuples import TupleConfig, make_tuple

        if n <= 0:
            return []
        config = TupleConfig(long_side=long_side, pack_sources=False, mixed_depth=None)
        K = max(2, min(DRAW_K, len(self.poses)))
        patience = FALLBACK_TRIES * -(-n // K)
        out: list[tuple[int, CameraModel, np.ndarray]] = []
        t = 0
        while len(out) < n:
            rng = counter_rng(RNG_FINGERPRINT, seed, 0, self.scene, "manifold", t)
            views, record = make_tuple(self.reader, self.scene, rng, config, K=K)
            t += 1
            if record["fallback"] and t <= patience:
                continue
            for v, k in zip(views, record["poses"]):
                if len(out) < n:
                    out.append((int(k), camera_from_dict(v["camera"]), np.asarray(v["world_c2w"], dtype=np.float64)))
        return out

    def manifold_views(self, draws: list[tuple[int, CameraModel, np.ndarray]],
                       camera_for: Callable[[CameraModel], CameraModel]) -> Iterator[Frame]:
        """The drawn views rendered from their pose's full-resolution panorama with ``camera_for(drawn
        camera)`` (the drawn model, or a stand-in a format can hold): the resampler's 2x supersampled
        RGB, the camera's own rays, and the depth of each ray by :func:`panorama_depth` (valid where its
        panorama neighbours lie on one smooth surface and the resampler's mask holds)."""
        from lenscope.train.engine.resample import prepare_panorama, resample

        for j, (k, drawn, c2w) in enumerate(draws):
            cam = camera_for(drawn)
            a = self.reader.read(self.scene, [k], ("rgb", "depth", "mask"), level=0)
            pano = prepare_panorama(a["rgb"][0], a["depth"][0], a["mask"][0])
            R = self.poses[k][:3, :3].T @ c2w[:3, :3]
            out = resample(pano, cam, R, supersample=2, with_rays=True)
            rays, valid = cam.ray_grid()
            valid = np.asarray(valid, bool) & out["valid"]
            depth, ok = panorama_depth(pano, rays @ R.T)
            mask = out["mask"] & valid & ok
            depth = np.where(mask, depth, 0.0).astype(np.float32)
            rays = np.where(valid[..., None], rays, 0.0).astype(np.float32)
            yield Frame(f"draw_{j:04d}", "manifold", k, cam, c2w.copy(), out["rgb"], depth, mask, rays)


def panorama_depth(pano, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radial depth (metres) along unit ``rays`` (..., 3) of the panorama's camera frame, bilinear in the
    padded panorama ``pano`` (a ``Panorama``), and where it holds: the four panorama pixels around the
    ray are valid and none is at a depth discontinuity (``DISCONTINUITY_M``, ``DISCONTINUITY_REL``), so
    they lie on one smooth surface. The resampler takes the nearest pixel instead (its depth belongs
    to a ray up to half a panorama pixel away: centimetres on a slanted wall); bilinear is within about
    a millimetre there."""
    from lenscope.train.engine.resample.panorama import rays_to_equirect
    from lenscope.train.engine.tuples import mixed_depth

    d = pano.depth
    pixel_rad = 2.0 * np.pi / pano.width
    smooth = (d > 0) & ~mixed_depth(d, d > 0, DISCONTINUITY_M, DISCONTINUITY_REL * pixel_rad ** 2)
    ue, ve = rays_to_equirect(np.asarray(rays, np.float64), pano.width, pano.height)
    x = np.clip(ue + 1.0, 0.0, pano.width + 1.0)  # the padded panorama's coordinates
    y = np.clip(ve + 1.0, 0.0, pano.height + 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), pano.width)
    y0 = np.minimum(np.floor(y).astype(np.int64), pano.height)
    fx, fy = x - x0, y - y0
    ok = smooth[y0, x0] & smooth[y0, x0 + 1] & smooth[y0 + 1, x0] & smooth[y0 + 1, x0 + 1]
    top = (1.0 - fx) * d[y0, x0] + fx * d[y0, x0 + 1]
    bottom = (1.0 - fx) * d[y0 + 1, x0] + fx * d[y0 + 1, x0 + 1]
    return np.where(ok, (1.0 - fy) * top + fy * bottom, 0.0), ok
