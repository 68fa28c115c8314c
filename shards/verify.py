"""Full verification of a shard: checksums of every member, the tar layout, and the geometry.

Geometry checks: rays are unit length; depth is finite and > 0 where the mask is set and 0 elsewhere;
pose rotations are orthonormal with determinant +1 and the last row is ``[0, 0, 0, 1]``; the
covisibility matrix is ``(K, K)``, symmetric, in ``[0, 1]`` with ones on the diagonal; every level has
the shape its factor gives. Direct views (format version 3, generation-1 scenes): every view has the
shape of its camera, its depth, mask and rays pass the same checks (rays only where the camera model
has a ray; the mask is clear where it has none), its c2w is a rigid pose centred at its pose's centre,
and the view covisibility is ``(V, V)``, symmetric, in ``[0, 1]`` with ones on the diagonal. Labels
(format version 4): every label the metadata lists has the shape of its level or view, normals are
unit length where non-zero, semantic ids are class ids (NYU-40 and the generator's), instance ids are
0 or ids of the scene's objects.json, the low levels of normal, semantic and instance are the nearest
samples of level 0, no pixel has exact labels where a view's camera has no ray, and there is no label member
the metadata does not list.
"""

from __future__ import annotations

import os
import tarfile
from collections.abc import Callable
from dataclasses import dataclass

import fsspec
import numpy as np

from lenscope.errors import IntegrityError
from lenscope.shards import format as fmt
from lenscope.shards.labels import check_labels, check_nearest, check_objects
from lenscope.shards.reader import ShardReader

RAY_NORM_TOL = 1e-4
ROTATION_TOL = 1e-5
#: largest distance (m) between a direct view's optical centre and its pose's centre
CENTRE_TOL = 1e-6


@dataclass(frozen=True)
class Problem:
    """One failed check: where (shard, scene, member) and what."""

    shard: str
    scene: str | None
    member: str | None
    message: str

    def __str__(self) -> str:
        where = ": ".join(x for x in (self.shard, self.scene, self.member) if x)
        return f"{where}: {self.message}"


def check_pose(c2w: np.ndarray) -> str | None:
    """Why a camera-to-world matrix is not a rigid pose, or None."""
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.shape != (4, 4) or not np.all(np.isfinite(c2w)):
        return "not a finite 4x4 matrix"
    r = c2w[:3, :3]
    if np.abs(r.T @ r - np.eye(3)).max() > ROTATION_TOL:
        return "rotation not orthonormal"
    if abs(np.linalg.det(r) - 1.0) > ROTATION_TOL:
        return "rotation determinant is not +1"
    if np.abs(c2w[3] - [0, 0, 0, 1]).max() > 0:
        return "last row is not [0, 0, 0, 1]"
    return None


def check_covisibility(cov: np.ndarray, k_count: int) -> str | None:
    """Why an offline covisibility matrix is invalid, or None."""
    if cov.shape != (k_count, k_count):
        return f"shape {cov.shape}, expected ({k_count}, {k_count})"
    if not np.all(np.isfinite(cov)) or cov.min() < 0 or cov.max() > 1:
        return "values outside [0, 1]"
    if not np.array_equal(cov, cov.T):
        return f"not symmetric (max |c - c^T| = {np.abs(cov - cov.T).max():.3g})"
    if not np.all(np.diag(cov) == 1):
        return "diagonal is not 1"
    return None


def check_view(depth: np.ndarray, mask: np.ndarray, rays: np.ndarray | None,
               valid: np.ndarray | None = None) -> list[str]:
    """Why one view's depth, mask and rays are inconsistent (empty if fine). ``valid (H, W)`` bool, when
    given, is where the camera model has a ray: rays are checked there only, and the mask must be clear
    elsewhere."""
    out = []
    if not np.all(np.isfinite(depth[mask])) or np.any(depth[mask] <= 0):
        out.append("depth not finite and > 0 where the mask is set")
    if np.any(depth[~mask] != 0):
        out.append("depth not 0 where the mask is clear")
    if valid is not None and np.any(mask & ~valid):
        out.append("mask set where the camera has no ray")
    if rays is not None:
        r = rays if valid is None else rays[valid]
        err = np.abs(np.linalg.norm(r.astype(np.float64), axis=-1) - 1.0).max() if r.size else 0.0
        if not err <= RAY_NORM_TOL:
            out.append(f"rays not unit length (max error {err:.3g})")
    return out


def _check_views(reader: ShardReader, scene: str, meta: dict) -> list[Problem]:
    """The geometry of a scene's direct views and their covisibility (members already verified)."""
    from lenscope.camera_models import camera_from_dict

    url, probs = reader.url, []
    views = meta.get("views", [])
    meta_name = fmt.member_name(scene, "meta")
    known = {(v["pose"], v["name"]) for v in views}
    for e in reader.members(scene):
        if e.get("view") is not None and (e["pose"], e["view"]) not in known:
            probs.append(Problem(url, scene, e["name"], "member of a view that the metadata does not list"))
    if not views:
        return probs
    why = check_covisibility(reader.view_covisibility(scene), len(views))
    if why:
        probs.append(Problem(url, scene, fmt.member_name(scene, "view_covisibility"), why))
    for v in views:
        depth_name = fmt.member_name(scene, "depth", v["pose"], 0, v["name"])
        at = f"views[{v['index']}] ({v['name']} of pose {v['pose']})"
        why = check_pose(np.asarray(v["c2w"]))
        if why:
            probs.append(Problem(url, scene, meta_name, f"{at}: {why}"))
        elif np.abs(np.asarray(v["c2w"])[:3, 3] - np.asarray(meta["poses"][v["pose"]]["c2w"])[:3, 3]).max() > CENTRE_TOL:
            probs.append(Problem(url, scene, meta_name, f"{at}: optical centre is not its pose's centre"))
        try:
            cam = camera_from_dict(v["camera"])
        except ValueError as exc:
            probs.append(Problem(url, scene, meta_name, f"{at}: not a camera record ({exc})"))
            continue
        if (cam.width, cam.height) != (v["width"], v["height"]):
            probs.append(Problem(url, scene, meta_name, f"{at}: {v['width']}x{v['height']}, its camera is {cam.width}x{cam.height}"))
        got = reader.read_views(scene, [v["index"]], ("depth", "mask", "rays"))
        depth, mask, rays = got["depth"][0], got["mask"][0], got["rays"][0]
        if depth.shape != (cam.height, cam.width) or mask.shape != depth.shape or rays.shape != (*depth.shape, 3):
            probs.append(Problem(url, scene, depth_name, f"shape {depth.shape}, its camera needs {(cam.height, cam.width)}"))
            continue
        for why in check_view(depth, mask, rays, cam.ray_grid()[1]):
            probs.append(Problem(url, scene, depth_name, why))
    return probs


def _check_labels(reader: ShardReader, scene: str, meta: dict) -> list[Problem]:
    """The labels of every pose, level and direct view of a scene (members already verified)."""
    from lenscope.camera_models import camera_from_dict

    url, probs = reader.url, []
    kinds = reader.label_modalities(scene)
    for e in reader.members(scene):
        if e["kind"] in fmt.LABEL_MODALITIES and e["kind"] not in kinds:
            probs.append(Problem(url, scene, e["name"], f"{e['kind']} member, but the metadata lists no {e['kind']} labels"))
    if not kinds:
        return probs
    object_ids = None
    if "instance" in kinds:
        objects = (meta.get("objects") or {}).get("objects")
        why = "no objects.json" if not isinstance(objects, list) else check_objects(objects)
        if why:
            probs.append(Problem(url, scene, fmt.member_name(scene, "meta"), f"objects: {why}"))
        object_ids = {o.get("id") for o in objects or [] if isinstance(o, dict)}

    def report(found: list[tuple[str, str]], pose: int, level: int = 0, view: str | None = None) -> None:
        for kind, why in found:
            probs.append(Problem(url, scene, fmt.member_name(scene, kind, pose, level, view), why))

    for p in range(len(meta["poses"])):
        full = {k: v[0] for k, v in reader.read(scene, [p], kinds, level=0).items()}
        for lv, f in sorted(fmt.LEVEL_FACTORS.items()):
            got = full if lv == 0 else {k: v[0] for k, v in reader.read(scene, [p], kinds, level=lv).items()}
            info = meta["levels"][lv]
            report([(k, f"shape {a.shape[:2]}, level {lv} needs {(info['height'], info['width'])}") for k, a in got.items()
                    if a.shape[:2] != (info["height"], info["width"])], p, lv)
            report(check_labels(got, object_ids), p, lv)
            if lv:
                report(check_nearest(full, got, f), p, lv)
    for v in meta.get("views", []):
        got = {k: a[0] for k, a in reader.read_views(scene, [v["index"]], kinds).items()}
        shape = (v["height"], v["width"])
        bad = [(k, f"shape {a.shape[:2]}, the view is {shape}") for k, a in got.items() if a.shape[:2] != shape]
        report(bad, v["pose"], view=v["name"])
        if not bad:
            report(check_labels(got, object_ids, camera_from_dict(v["camera"]).ray_grid()[1]), v["pose"], view=v["name"])
    return probs


def _check_tar_layout(reader: ShardReader) -> list[Problem]:
    """The tar headers (read with Python's tarfile) must list exactly the index's members, in place."""
    probs = []
    expected = {e["name"]: (e["offset"], e["length"]) for e in reader.members()}
    seen = {}
    try:
        with fsspec.open(reader.url, "rb") as f, tarfile.open(fileobj=f, mode="r:") as tf:
            for ti in tf:
                seen[ti.name] = (ti.offset_data, ti.size)
    except (tarfile.TarError, OSError, EOFError) as exc:
        return [Problem(reader.url, None, None, f"tar structure unreadable ({exc})")]
    for name, where in expected.items():
        if seen.get(name) != where:
            probs.append(Problem(reader.url, None, name, f"tar header {seen.get(name)} differs from the index {where}"))
    extra = sorted(set(seen) - set(expected) - {fmt.INDEX_MEMBER})
    for name in extra:
        probs.append(Problem(reader.url, None, name, "member not in the index"))
    return probs


def verify_shard(path: str | os.PathLike, geometry: bool = True,
                 progress: Callable[[], None] | None = None) -> list[Problem]:
    """Every problem found in the shard at ``path`` (empty when it verifies). ``progress`` is called
    once per pose."""
    url = os.fspath(path)
    try:
        reader = ShardReader(url, cache_bytes=0)
    except IntegrityError as exc:
        return [Problem(url, None, None, str(exc))]
    probs = _check_tar_layout(reader)
    for scene in reader.scenes():
        try:
            meta = reader.metadata(scene)
            cov = reader.covisibility(scene)
            reader.view_covisibility(scene)
            reader.verify_members(scene)
        except IntegrityError as exc:
            probs.append(Problem(url, scene, None, str(exc)))
            continue
        if not geometry:
            continue
        k_count = len(meta["poses"])
        why = check_covisibility(cov, k_count)
        if why:
            probs.append(Problem(url, scene, fmt.member_name(scene, "covisibility"), why))
        for i, p in enumerate(meta["poses"]):
            why = check_pose(np.asarray(p["c2w"]))
            if why:
                probs.append(Problem(url, scene, fmt.member_name(scene, "meta"), f"poses[{i}]: {why}"))
        for p in range(k_count):
            for lv in sorted(fmt.LEVEL_FACTORS):
                got = reader.read(scene, [p], ("depth", "mask", "rays"), level=lv)
                info = meta["levels"][lv]
                if got["depth"].shape[1:] != (info["height"], info["width"]):
                    probs.append(Problem(url, scene, fmt.member_name(scene, "depth", p, lv),
                                         f"shape {got['depth'].shape[1:]}, level {lv} needs {(info['height'], info['width'])}"))
                for why in check_view(got["depth"][0], got["mask"][0], got["rays"][0]):
                    probs.append(Problem(url, scene, fmt.member_name(scene, "depth", p, lv), why))
            if progress:
                progress()
        for check in (_check_views, _check_labels):
            try:
                probs += check(reader, scene, meta)
            except IntegrityError as exc:
                probs.append(Problem(url, scene, None, str(exc)))
    return probs
