"""Pack rendered scene directories into a shard (format: docs/shard_format.md).

A scene directory (docs/architecture.md) holds ``poses.json``, ``renders/<iiii>/{rgb,depth,rays}.exr``
and ``mask.png``, ``covisibility.npy`` and optionally ``scene.json``, ``manifest.json`` and ``mesh.npz``;
a generation-1 scene also has ``views.json`` and its direct views in ``renders/<iiii>/views/<name>/``.
The writer streams one pose (or one view) at a time, so memory stays at a few poses whatever the scene
size; it is atomic (the shard and its sidecar index appear under their final names only when complete)
and deterministic (same inputs and software versions, same bytes). A full-resolution source EXR that already
has the shard's compression, channels and dtype is copied into the shard as it is (after a full decode
that validates it and feeds the low-resolution levels); any other is re-encoded. The per-pixel labels
(``normal.exr``, ``semantic.png``, ``instance.png``, ``albedo.exr`` and ``objects.json``,
:mod:`lenscope.shards.labels`) go in when the scene has them, after every other member.

Over 500 lines on purpose: one writer of the current format version, member by member in the
order the format fixes.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import lenscope
from lenscope import scene_folder as sf
from lenscope.atomic import atomic_path, write_bytes
from lenscope.errors import UserError
from lenscope.scene_records import PoseRecord, check_view_camera, pose_matrices, read_poses, read_views
from lenscope.shards import format as fmt
from lenscope.shards.exr import decode_exr, read_exr
from lenscope.shards.labels import LABEL_FILES, load_render_labels, reduce_label, scene_labels

log = logging.getLogger(__name__)

#: largest deviation (per component) between a stored ray and the analytic model to call it analytic
RAY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ShardInfo:
    """What the writer produced: path, sha256 of the whole file, its size and its scene keys; and how
    many full-resolution EXR members were copied from the sources as they are or re-encoded."""

    path: Path
    sha256: str
    bytes: int
    scenes: list[str] = field(default_factory=list)
    copied: int = 0
    encoded: int = 0


def scene_key(scene_dir: str | os.PathLike) -> str:
    """The scene key of a scene directory: its name, with characters outside ``[A-Za-z0-9_-]`` -> ``_``."""
    name = Path(scene_dir).resolve().name
    return fmt.check_scene_key(re.sub(r"[^A-Za-z0-9_-]", "_", name)[:64] or "scene")


def _load_optional_json(path: Path) -> dict | None:
    """An optional JSON file of the scene (scene.json, manifest.json); None when absent."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc})") from None


def _is_equirectangular(cam) -> bool:
    return type(cam).__name__ == "Equirectangular"


def _read_source(path: Path, seen: dict[Path, str] | None = None) -> bytes:
    """A source file's bytes. With ``seen``, the file's checksum is recorded on its first read and must
    be the same on every later one (the writer reads some sources in more than one pass)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: missing") from None
    except OSError as exc:
        raise UserError(f"{path}: not readable ({exc})") from None
    if seen is not None:
        digest = fmt.checksum(data)
        if seen.setdefault(path, digest) != digest:
            raise UserError(f"{path}: changed while the shard was being written")
    return data


def _read_mask(path: Path, shape: tuple[int, int], seen: dict[Path, str] | None = None) -> np.ndarray:
    import io

    from PIL import Image

    data = _read_source(path, seen)
    try:
        with Image.open(io.BytesIO(data)) as im:
            arr = np.asarray(im)
    except OSError as exc:
        raise UserError(f"{path}: not a readable PNG ({exc})") from None
    if arr.ndim == 3:
        arr = arr[..., 0]
    if arr.shape != shape:
        raise UserError(f"{path}: shape {arr.shape}, expected {shape}")
    return arr > 127 if arr.dtype == np.uint8 else arr > 0.5


def _load_source_exr(path: Path, kind: str, shape: tuple[int, int],
                     seen: dict[Path, str] | None = None) -> tuple[list[np.ndarray], bytes | None]:
    """A source image of ``kind`` (rgb, depth, rays), decoded and checked (shape, channels): its channels
    in array order, each ``(H, W)`` in the shard's dtype; and the file's bytes when the shard can store
    them as they are: one scanline part, exactly the kind's channels, all in the kind's dtype,
    unsubsampled, compressed with the shard's codec. ``seen``: see :func:`_read_source`."""
    data = _read_source(path, seen)
    names = list(fmt.EXR_CHANNELS[kind])
    ch, info = decode_exr(data, names, label=str(path))
    for c in names:
        if ch[c].shape != shape:
            raise UserError(f"{path}: channel {c} has shape {ch[c].shape}, expected {shape}")
    dtype = fmt.EXR_DTYPES[kind]
    copyable = (info.parts == 1 and info.scanline and not info.subsampled and info.shape == shape
                and info.compression == fmt.EXR_COMPRESSION[kind]
                and info.channels == {c: dtype for c in sorted(names)})
    return [ch[c].astype(dtype, copy=False) for c in names], (data if copyable else None)


def _stack(channels: list[np.ndarray]) -> np.ndarray:
    return channels[0] if len(channels) == 1 else np.stack(channels, axis=-1)


def _level0_member(kind: str, shape: tuple[int, int], value, src: bytes | None) -> tuple[fmt.Encoded, bool]:
    """A full-resolution image member of ``kind`` and image shape ``(H, W)``, and whether it is copied: a
    conforming source's own bytes ``src`` (:func:`_load_source_exr`, a label PNG's
    :func:`lenscope.shards.labels.read_u16_source`) when there are any, else ``value`` (a list of
    decoded channels, or the array) encoded with the shard's codec."""
    if src is not None:
        return (fmt.u16_member(shape, src) if kind in fmt.U16_KINDS else fmt.exr_member(kind, shape, src)), True
    return fmt.encode_member(kind, _stack(value) if isinstance(value, list) else value), False


def _floorplan(mesh_path: Path, height: float) -> np.ndarray | None:
    """Line segments ``(M, 2, 2)`` (x, y metres) of a horizontal cut through the scene mesh."""
    if not mesh_path.exists():
        return None
    import trimesh

    from lenscope.shards.covisibility import load_scene_mesh

    vertices, faces, _ = load_scene_mesh(mesh_path)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    seg = trimesh.intersections.mesh_plane(mesh, plane_normal=[0, 0, 1], plane_origin=[0, 0, height])
    return np.round(np.asarray(seg, dtype=np.float64)[:, :, :2], 3).astype(np.float32).reshape(-1, 2, 2)


class _TarStream:
    """Sequential deterministic tar writer that records each member's data offset and hashes all bytes."""

    def __init__(self, f):
        self.f = f
        self.pos = 0
        self.sha = hashlib.sha256()

    def _write(self, data: bytes) -> None:
        self.f.write(data)
        self.sha.update(data)
        self.pos += len(data)

    def add(self, name: str, data: bytes) -> int:
        if len(name) > 100:
            raise UserError(f"member name {name!r}: longer than 100 characters")
        self._write(fmt.tar_header(name, len(data)))
        offset = self.pos
        self._write(data)
        self._write(b"\0" * (fmt.padded(len(data)) - len(data)))
        return offset

    def close(self) -> None:
        self._write(fmt.TAR_END)


class _SceneWriter:
    """Writes the members of one scene and collects their index entries."""

    def __init__(self, tar: _TarStream, key: str):
        self.tar, self.key, self.entries = tar, key, []
        self.copied = self.encoded = 0  # level-0 EXR members stored as they are / re-encoded

    def add(self, kind: str, value, pose: int | None = None, level: int = 0) -> None:
        self.add_encoded(kind, fmt.encode_member(kind, value), pose, level)

    def add_encoded(self, kind: str, enc: fmt.Encoded, pose: int | None, level: int, data: bytes | None = None,
                    view: str | None = None) -> None:
        data = enc.data if data is None else data
        name = fmt.member_name(self.key, kind, pose, level, view)
        offset = self.tar.add(name, data)
        entry = {"name": name, "scene": self.key, "kind": kind, "pose": pose, "level": level, "view": view,
                 "offset": offset, "length": len(data), "codec": enc.codec,
                 fmt.CHECKSUM: fmt.checksum(data), "shape": enc.shape, "dtype": enc.dtype}
        entry.update(enc.extra)
        self.entries.append(entry)

    def add_level0(self, kind: str, enc: fmt.Encoded, pose: int, copied: bool, data: bytes | None = None,
                   view: str | None = None) -> None:
        """A full-resolution member; an EXR is counted as copied from its source or re-encoded."""
        if enc.codec == "exr":
            self.copied += copied
            self.encoded += not copied
        self.add_encoded(kind, enc, pose, 0, data, view)


def _load_covisibility(scene_dir: Path, poses: list[PoseRecord], seed: int) -> np.ndarray:
    """covisibility.npy, or computed from mesh.npz when the scene has none."""
    path = scene_dir / sf.COVISIBILITY
    k_count = len(poses)
    if path.exists():
        cov = np.load(path, allow_pickle=False).astype(np.float32)
    elif (scene_dir / sf.MESH).exists():
        from lenscope.shards.covisibility import load_scene_mesh, offline_covisibility

        centres = pose_matrices(poses)[:, :3, 3]
        cov = offline_covisibility(*load_scene_mesh(scene_dir / sf.MESH), centres, seed=seed)
    else:
        raise UserError(f"{path}: missing (and no mesh.npz to compute it from)")
    if cov.shape != (k_count, k_count):
        raise UserError(f"{path}: shape {cov.shape}, expected ({k_count}, {k_count}) for {k_count} poses")
    return cov


def _rays_are_analytic(cam, render_dirs: list[Path], shape: tuple[int, int]) -> tuple[bool, float]:
    """Whether every stored ray grid equals the camera model's to RAY_TOLERANCE (Equirectangular only),
    and the largest difference seen."""
    analytic = _is_equirectangular(cam)
    max_err = 0.0
    if analytic:
        grid = cam.ray_grid()[0]
        grid = [np.ascontiguousarray(grid[..., i], dtype=np.float64) for i in range(3)]
        for d in render_dirs:
            if (d / sf.RAYS).exists():
                path = d / sf.RAYS
                ch = read_exr(path, ["X", "Y", "Z"])
                for c, g in zip("XYZ", grid):  # channel by channel: no (H, W, 3) stack of the file
                    if ch[c].shape != shape:
                        raise UserError(f"{path}: channel {c} has shape {ch[c].shape}, expected {shape}")
                    max_err = float(np.maximum(max_err, np.abs(ch[c] - g).max()))  # a NaN propagates
                if not max_err <= RAY_TOLERANCE:
                    analytic = False
                    break
    if not analytic:
        missing = [str(d / sf.RAYS) for d in render_dirs if not (d / sf.RAYS).exists()]
        if missing:
            raise UserError(f"{missing[0]}: missing (rays are not analytic for this camera)")
    return analytic, max_err


def _write_renders(sw: _SceneWriter, render_dirs: list[Path], shape: tuple[int, int], analytic: bool,
                   progress: Callable[[], None] | None) -> None:
    """All per-pose members: low levels first (small, read together by the online check), then level 0.

    One pass over the renders: each pose's full arrays live only until its levels are reduced and its
    level-0 members encoded. Conforming source EXRs are stored as they are: they are re-read at the end
    and must still have the checksum seen in the first pass. Re-encoded level-0 members are spooled to a
    temporary directory until the low levels are in the tar.
    """
    full_members: list[tuple] = []  # (pose, kind, path, Encoded without data, checksum or None)
    low: dict[int, list[tuple]] = {lv: [] for lv in fmt.LEVEL_FACTORS if lv}
    with tempfile.TemporaryDirectory(prefix="lenscope-shard-") as tmp:
        for p, d in enumerate(render_dirs):
            rgb, rgb_src = _load_source_exr(d / sf.RGB, "rgb", shape)
            (depth,), depth_src = _load_source_exr(d / sf.DEPTH, "depth", shape)
            mask = _read_mask(d / sf.MASK, shape)
            rays, rays_src = (None, None) if analytic else _load_source_exr(d / sf.RAYS, "rays", shape)
            rays = None if rays is None else _stack(rays)
            for lv in low:
                f = fmt.LEVEL_FACTORS[lv]
                d_l, m_l = fmt.reduce_depth_mask(depth, mask, f)
                rgb_l = np.stack([fmt.reduce_rgb(c, f) for c in rgb], axis=-1)  # per channel: small stack only
                low[lv].append((p, rgb_l.astype(np.float16), d_l, m_l,
                                None if rays is None else fmt.reduce_rays(rays, f)))
            for kind, value, src in (("rgb", rgb, rgb_src), ("depth", depth, depth_src), ("mask", mask, None),
                                     ("rays", rays, rays_src)):
                if value is not None:
                    full_members.append(_stage_level0(p, kind, shape, value, src, d / f"{kind}.exr", Path(tmp)))
            del rgb, depth, mask, rays, rgb_src, depth_src, rays_src
            if progress:
                progress()
        for lv in sorted(low, reverse=True):
            for p, rgb_l, d_l, m_l, r_l in low[lv]:
                sw.add("rgb", rgb_l, p, lv)
                sw.add("depth", d_l, p, lv)
                sw.add("mask", m_l, p, lv)
                if r_l is not None:
                    sw.add("rays", r_l, p, lv)
        _write_staged(sw, full_members)


def _stage_level0(pose: int, kind: str, shape: tuple[int, int], value, src: bytes | None, source: Path,
                  tmp: Path) -> tuple:
    """A full-resolution member to write later: ``(pose, kind, path, Encoded without data, checksum or
    None)``; a copied source stays where it is (its checksum is checked again when it is written), a
    re-encoded member is spooled to ``tmp``."""
    enc, copied = _level0_member(kind, shape, value, src)
    if copied:
        return pose, kind, source, replace(enc, data=b""), fmt.checksum(src)
    path = tmp / f"{pose:06d}.{kind}"
    path.write_bytes(enc.data)
    return pose, kind, path, replace(enc, data=b""), None


def _write_staged(sw: _SceneWriter, staged: list[tuple]) -> None:
    """Write the members of :func:`_stage_level0` in order."""
    for p, kind, path, enc, seen in staged:
        data = path.read_bytes()
        if seen is not None and fmt.checksum(data) != seen:
            raise UserError(f"{path}: changed while the shard was being written")
        sw.add_level0(kind, enc, p, seen is not None, data=data)


def _write_labels(sw: _SceneWriter, render_dirs: list[Path], views: list | None, shape: tuple[int, int],
                  kinds: tuple[str, ...]) -> None:
    """The label members (after every other member of the scene): every pose's level 2, then level 1
    (nearest samples; albedo's area mean), then every pose's level 0, then every direct view's (level 0).
    One render's full-resolution labels in memory at a time, as for the renders; the low levels wait
    encoded (compressed), not as arrays."""
    def load(d: Path, shp: tuple[int, int]) -> dict:
        return load_render_labels(d, kinds, shp, _load_source_exr, _read_source)

    low: dict[int, list[tuple]] = {lv: [] for lv in fmt.LEVEL_FACTORS if lv}
    staged: list[tuple] = []
    with tempfile.TemporaryDirectory(prefix="lenscope-shard-") as tmp:
        for p, d in enumerate(render_dirs):
            got = load(d, shape)
            for lv in low:
                low[lv].append((p, {k: fmt.encode_member(k, reduce_label(k, a, fmt.LEVEL_FACTORS[lv]))
                                    for k, (a, _) in got.items()}))
            for kind, (arr, src) in got.items():
                staged.append(_stage_level0(p, kind, shape, arr, src, d / LABEL_FILES[kind], Path(tmp)))
            del got
        for lv in sorted(low, reverse=True):
            for p, encoded in low[lv]:
                for kind in kinds:
                    sw.add_encoded(kind, encoded[kind], p, lv)
        _write_staged(sw, staged)
    for v in views or []:
        for kind, (arr, src) in load(v.directory, v.shape).items():
            enc, copied = _level0_member(kind, v.shape, arr, src)
            sw.add_level0(kind, enc, v.pose, copied, view=v.name)


# ------------------------------------------------------------------------------ direct views
@dataclass
class _View:
    """One direct view of a generation-1 scene: its views.json entry, checked against its camera.json."""

    index: int  #: position in views.json (the row of the view covisibility)
    pose: int  #: position of its pose in the scene's pose list
    name: str
    kind: str
    record: dict  #: the camera record, as in views.json
    camera: object  #: the camera model (lenscope.camera_models)
    c2w: np.ndarray  #: (4, 4) camera-to-world, world frame, metres
    directory: Path
    analytic: bool = True
    max_err: float = 0.0

    @property
    def shape(self) -> tuple[int, int]:
        """The image shape ``(H, W)`` of the view's camera."""
        return int(self.camera.height), int(self.camera.width)


def _read_views(scene_dir: Path, poses: list[PoseRecord]) -> list[_View] | None:
    """The direct views of views.json (None when the scene has none: generation 2), checked by
    :func:`lenscope.scene_records.read_views`, each with a name a shard member can carry and a
    camera.json identical to its entry. Raises UserError naming the file at fault."""
    from lenscope.camera_models import camera_from_dict

    if not (scene_dir / sf.VIEWS).exists():
        return None
    position = {p.index: i for i, p in enumerate(poses)}
    views: list[_View] = []
    for i, v in enumerate(read_views(scene_dir, poses, camera_from_dict)):
        try:
            fmt.check_view_name(v.name)
        except ValueError as exc:
            raise UserError(f"{scene_dir / sf.VIEWS}: views[{i}].name: {exc}") from None
        check_view_camera(scene_dir, v, camera_from_dict)
        views.append(_View(i, position[v.pose], v.name, v.kind, v.camera, camera_from_dict(v.camera), v.c2w,
                           scene_dir / v.dir))
    return views


def _view_rays(view: _View, seen: dict[Path, str]) -> np.ndarray:
    """The rays ``(H, W, 3)`` float32 the shard gives the view (camera frame): its camera model's
    (``ray_grid``, as the reader computes them) when rays.exr is absent or equals the model to
    RAY_TOLERANCE where the model's grid is valid; else the file's. Sets ``view.analytic`` and
    ``view.max_err``."""
    grid, valid = view.camera.ray_grid()
    path = view.directory / sf.RAYS
    view.analytic, view.max_err = True, 0.0
    if path.exists():
        channels, _ = _load_source_exr(path, "rays", view.shape, seen)
        if valid.any():
            for c, ch in enumerate(channels):  # np.maximum: a NaN in the file makes the rays stored
                view.max_err = float(np.maximum(view.max_err, np.abs(ch[valid] - grid[..., c][valid]).max()))
        if not view.max_err <= RAY_TOLERANCE:
            view.analytic = False
            return _stack(channels)
    return np.asarray(grid, dtype=np.float32)


def _view_depth_mask(view: _View, seen: dict[Path, str]) -> tuple[np.ndarray, np.ndarray]:
    (depth,), _ = _load_source_exr(view.directory / sf.DEPTH, "depth", view.shape, seen)
    return depth, _read_mask(view.directory / sf.MASK, view.shape, seen)


def _scan_views(views: list[_View], seed: int, seen: dict[Path, str]) -> np.ndarray:
    """The views' ``(V, V)`` covisibility (:func:`lenscope.shards.covisibility.view_covisibility`) in two
    passes over the files, one view's arrays at a time: first each view's sampled world points (and its
    rays' analytic check), then each view's depth and mask against the points of all views."""
    from lenscope.shards.covisibility import sample_view_points, view_covisibility_from_points

    points = []
    for v in views:
        rays = _view_rays(v, seen)
        depth, mask = _view_depth_mask(v, seen)
        points.append(sample_view_points(depth, mask, rays, v.c2w, v.index, seed=seed))
        del rays, depth, mask

    def targets() -> Iterator[tuple]:
        for v in views:
            yield (*_view_depth_mask(v, seen), v.c2w, v.camera)

    return view_covisibility_from_points(points, targets())


def _write_views(sw: _SceneWriter, views: list[_View], seen: dict[Path, str]) -> None:
    """Every view's level-0 members (rgb, depth, mask, and rays when not analytic), one view at a time;
    conforming source EXRs are copied as they are (:func:`_level0_member`)."""
    for v in views:
        d = v.directory
        rgb, rgb_src = _load_source_exr(d / sf.RGB, "rgb", v.shape)
        (depth,), depth_src = _load_source_exr(d / sf.DEPTH, "depth", v.shape, seen)
        mask = _read_mask(d / sf.MASK, v.shape, seen)
        rays, rays_src = (None, None) if v.analytic else _load_source_exr(d / sf.RAYS, "rays", v.shape, seen)
        for kind, value, src in (("rgb", rgb, rgb_src), ("depth", depth, depth_src), ("mask", mask, None),
                                 ("rays", None if rays is None else _stack(rays), rays_src)):
            if value is None:
                continue
            enc, copied = _level0_member(kind, v.shape, value, src)
            sw.add_level0(kind, enc, v.pose, copied, view=v.name)
        del rgb, depth, mask, rays, rgb_src, depth_src, rays_src


def _view_meta(v: _View) -> dict:
    return {"index": v.index, "pose": v.pose, "name": v.name, "kind": v.kind, "camera": v.record,
            "c2w": v.c2w.tolist(), "width": v.shape[1], "height": v.shape[0], "rays_analytic": v.analytic,
            "rays_max_abs_error": v.max_err if v.analytic else None}


def _write_scene(tar: _TarStream, scene_dir: Path, key: str, progress: Callable[[], None] | None) -> _SceneWriter:
    """Write every member of one scene; returns its writer (index entries, copy counts)."""
    from lenscope.camera_models import camera_from_dict

    camera, poses = read_poses(scene_dir, camera_from_dict)
    spec = _load_optional_json(scene_dir / sf.SPEC) or {}
    manifest = _load_optional_json(scene_dir / sf.MANIFEST) or {}
    cam = camera_from_dict(camera.record)
    width, height = int(cam.width), int(cam.height)
    if width % 8 or height % 8:
        raise UserError(f"{scene_dir / 'poses.json'}: camera {width}x{height}: width and height must be multiples of 8")
    cov = _load_covisibility(scene_dir, poses, int(spec.get("seed", 0) or 0))
    render_dirs = [scene_dir / sf.pose_dir(p.index) for p in poses]
    analytic, max_err = _rays_are_analytic(cam, render_dirs, (height, width))
    views = _read_views(scene_dir, poses)
    labels, objects = scene_labels(scene_dir, render_dirs + [v.directory for v in views or []])
    seen: dict[Path, str] = {}  # checksums of the view sources read in more than one pass
    view_cov = _scan_views(views, int(spec.get("seed", 0) or 0), seen) if views else None
    centre_z = float(np.mean([p.c2w[2, 3] for p in poses]))
    plan = _floorplan(scene_dir / sf.MESH, centre_z)
    meta = {
        "format": fmt.FORMAT, "version": fmt.VERSION, "scene": key, "source": scene_dir.name,
        "seed": spec.get("seed", manifest.get("seed")),
        "generator_version": spec.get("generator_version"),
        "versions": manifest.get("versions"), "settings": manifest.get("settings"),
        "device": manifest.get("device"),
        "provenance": spec.get("provenance", manifest.get("provenance", [])),
        "camera": camera.record, "width": width, "height": height,
        "poses": [p.to_dict() for p in poses],
        "rays": {"analytic": analytic, "max_abs_error": max_err if analytic else None},
        "levels": [{"level": lv, "factor": f, "width": width // f, "height": height // f}
                   for lv, f in sorted(fmt.LEVEL_FACTORS.items())],
        "reductions": fmt.REDUCTIONS,
        "floorplan": None if plan is None else {"z": round(centre_z, 6), "segments": int(plan.shape[0])},
        "generation": 2 if views is None else 1,
        "views": [_view_meta(v) for v in views or []],
        "labels": list(labels), "objects": objects,
        "writer": {"lenscope": lenscope.__version__, "exr_compression": fmt.EXR_COMPRESSION},
        "spec": spec, "scene_manifest": manifest,
    }
    sw = _SceneWriter(tar, key)
    sw.add("meta", meta)
    sw.add("covisibility", cov)
    if view_cov is not None:
        sw.add("view_covisibility", view_cov)
    if plan is not None:
        sw.add("floorplan", plan)
    _write_renders(sw, render_dirs, (height, width), analytic, progress)
    if views:
        _write_views(sw, views, seen)
    if labels:
        _write_labels(sw, render_dirs, views, (height, width), labels)
    return sw


def _finish_index(tar: _TarStream, scenes: list[str], members: list[dict]) -> bytes:
    """Index bytes whose ``shard_bytes`` field equals the final size (fixed point over its digit count)."""
    index_offset = tar.pos + 512
    index = {"format": fmt.FORMAT, "version": fmt.VERSION, "scenes": scenes, "members": members,
             "index_offset": index_offset, "shard_bytes": 0}
    for _ in range(4):
        data = fmt.encode_index(index)
        total = index_offset + fmt.padded(len(data)) + len(fmt.TAR_END)
        if total == index["shard_bytes"]:
            return data
        index["shard_bytes"] = total
    return fmt.encode_index(index)


def write_shard(
    scene_dirs: Sequence[str | os.PathLike],
    out_path: str | os.PathLike,
    progress: Callable[[], None] | None = None,
) -> ShardInfo:
    """Write the scenes of ``scene_dirs`` (in the given order) into one shard at ``out_path``.

    Also writes the sidecar index ``<out_path>.index.json``. Returns the shard's :class:`ShardInfo`.
    ``progress`` is called once per pose written. Raises :class:`UserError` naming the file at fault.
    """
    out_path = Path(out_path)
    dirs = [Path(d) for d in scene_dirs]
    if not dirs:
        raise ValueError("scene_dirs: at least one scene directory is needed")
    keys = [scene_key(d) for d in dirs]
    dupes = sorted({k for k in keys if keys.count(k) > 1})
    if dupes:
        raise UserError(f"scene_dirs: scene key {dupes[0]!r} appears twice (directory names must differ)")
    for d in dirs:
        if not d.is_dir():
            raise UserError(f"{d}: not a scene directory")
    members: list[dict] = []
    copied = encoded = 0
    with atomic_path(out_path) as tmp:
        with open(tmp, "wb") as f:
            tar = _TarStream(f)
            for d, key in zip(dirs, keys):
                sw = _write_scene(tar, d, key, progress)
                members += sw.entries
                copied, encoded = copied + sw.copied, encoded + sw.encoded
            index_bytes = _finish_index(tar, keys, members)
            tar.add(fmt.INDEX_MEMBER, index_bytes)
            tar.close()
            f.flush()
            os.fsync(f.fileno())
        write_bytes(str(out_path) + fmt.SIDECAR_SUFFIX, index_bytes)
    log.info("wrote %s (%d scenes, %d bytes; %d EXR members copied, %d re-encoded)", out_path, len(keys),
             tar.pos, copied, encoded)
    return ShardInfo(out_path, tar.sha.hexdigest(), tar.pos, keys, copied, encoded)
