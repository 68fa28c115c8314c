"""The per-pixel labels of a scene folder in a shard (format version 4): which ones a scene has, their
sources, and the checks ``lenscope shard verify`` runs on them.

Per render folder (a panorama pose's ``renders/<pppp>/`` or a direct view's ``renders/<pppp>/views/<name>/``):
``normal.exr`` (float32 X, Y, Z: unit world-frame normal of the hit face, facing the camera; 0 on a
miss), ``semantic.png`` and ``instance.png`` (16-bit greyscale: class id, instance id), ``albedo.exr``
(half R, G, B: the diffuse colour, scene-linear); per scene ``objects.json`` (instance id -> object).
The exact labels (normal, semantic, instance: ``scene_folder.LABELS``, written together by the ground
truth step) and albedo (a render pass) each come for every render of a scene or for none.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lenscope import scene_folder as sf
from lenscope.errors import UserError
from lenscope.shards import format as fmt

#: the source file of each label modality in a render folder
LABEL_FILES = {"normal": sf.NORMAL, "semantic": sf.SEMANTIC, "instance": sf.INSTANCE, "albedo": sf.ALBEDO}
#: label modalities that come together: a scene has all of a group for every render, or none of it
LABEL_GROUPS = (("normal", "semantic", "instance"), ("albedo",))
#: objects.json's format tag
OBJECTS_FORMAT = "lenscope-objects/1"
#: largest deviation of a non-zero normal's length from 1 (the normals are float32)
NORMAL_TOL = 1e-4


def scene_labels(scene_dir: Path, render_dirs: Sequence[Path]) -> tuple[tuple[str, ...], dict | None]:
    """The label modalities of a scene (in :data:`lenscope.shards.format.LABEL_MODALITIES` order) and
    its objects.json document (None when the scene has no semantic and instance labels).

    ``render_dirs``: every render folder of the scene (panorama poses, then direct views). A group of
    :data:`LABEL_GROUPS` that some render has must be complete in every render; raises UserError naming
    the first missing file otherwise, and for a missing or malformed objects.json.
    """
    present: list[str] = []
    for group in LABEL_GROUPS:
        files = [LABEL_FILES[k] for k in group]
        if not any((d / f).exists() for d in render_dirs for f in files):
            continue
        for d in render_dirs:
            for f in files:
                if not (d / f).exists():
                    raise UserError(f"{d / f}: missing (other renders of the scene have {', '.join(files)}: a shard "
                                    f"takes them from every render or from none)")
        present += group
    if "instance" not in present:
        return tuple(present), None
    return tuple(present), read_objects(scene_dir / sf.OBJECTS)


def read_objects(path: Path) -> dict:
    """objects.json, checked: ``{"format": "lenscope-objects/1", "objects": [{"id", "object", "class",
    ...}, ...]}`` with instance ids >= 1, unique and ascending. Raises UserError naming the file."""
    if not path.exists():
        raise UserError(f"{path}: missing (the scene has instance labels, whose ids it defines)")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != OBJECTS_FORMAT or not isinstance(doc.get("objects"), list):
        raise UserError(f"{path}: expected {{'format': {OBJECTS_FORMAT!r}, 'objects': [...]}}")
    why = check_objects(doc["objects"])
    if why:
        raise UserError(f"{path}: {why}")
    return doc


def check_objects(objects: list) -> str | None:
    """Why an objects.json ``objects`` list is malformed, or None."""
    ids = []
    for i, o in enumerate(objects):
        oid = o.get("id") if isinstance(o, dict) else None
        if isinstance(oid, bool) or not isinstance(oid, int) or not 1 <= oid <= 0xFFFF:
            return f"objects[{i}].id: {oid!r} is not an instance id in [1, 65535]"
        cls = o.get("class")
        if isinstance(cls, bool) or not isinstance(cls, int) or not 0 <= cls <= fmt.SEMANTIC_MAX:
            return f"objects[{i}].class: {cls!r} is not a class id in [0, {fmt.SEMANTIC_MAX}]"
        ids.append(oid)
    if ids != sorted(set(ids)):
        return "objects: ids must be unique and ascending"
    return None


def read_u16_source(data: bytes, path: Path, shape: tuple[int, int]) -> tuple[np.ndarray, bytes | None]:
    """A 16-bit label image's array ``(H, W)`` uint16 from its file bytes ``data``, and the bytes when the
    shard can store them as they are (a PNG :func:`lenscope.shards.format.decode_u16_png` reads: 16-bit
    greyscale, no interlace, row filter 0). Other greyscale PNGs (8 or 16 bit, any filter) are decoded
    with Pillow and re-encoded by the writer. Raises UserError naming ``path``."""
    try:
        arr, src = fmt.decode_u16_png(data), data
    except Exception:  # noqa: BLE001 - any PNG it does not take (other filters, bit depths) goes to Pillow
        arr, src = _pillow_u16(data, path), None
    if arr.shape != shape:
        raise UserError(f"{path}: shape {arr.shape}, expected {shape}")
    return arr, src


def _pillow_u16(data: bytes, path: Path) -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as im:
            mode = im.mode
            arr = np.asarray(im)
    except OSError as exc:
        raise UserError(f"{path}: not a readable PNG ({exc})") from None
    if mode not in ("L", "I;16", "I;16B", "I;16L", "I") or arr.ndim != 2:
        raise UserError(f"{path}: a {mode} image, expected 16-bit greyscale")
    if arr.size and (arr.min() < 0 or arr.max() > 0xFFFF):
        raise UserError(f"{path}: values outside [0, 65535]")
    return arr.astype(np.uint16)


def reduce_label(kind: str, arr: np.ndarray, f: int) -> np.ndarray:
    """A label image reduced by factor ``f``: the nearest sample for normal, semantic and instance
    (:func:`lenscope.shards.format.reduce_nearest`), the area mean (as rgb, stored as half) for albedo."""
    if kind == "albedo":
        return fmt.reduce_rgb(arr, f).astype(np.float16)
    return fmt.reduce_nearest(arr, f)


# ----------------------------------------------------------------------------------------- checks
def check_labels(arrays: dict[str, np.ndarray], object_ids: set[int] | None,
                 valid: np.ndarray | None = None) -> list[tuple[str, str]]:
    """``(kind, why)`` for every label image of one render that breaks its contract: normals unit length
    where non-zero (to :data:`NORMAL_TOL`) and finite, semantic ids in ``[0, SEMANTIC_MAX]``, instance
    ids 0 or an id of objects.json, albedo finite and >= 0. ``valid (H, W)`` bool, when given, is where
    the camera has a ray: the exact labels (normal, semantic, instance: ray-cast) are 0 elsewhere
    (albedo is a render pass, whatever the renderer leaves there)."""
    out = []
    n = arrays.get("normal")
    if n is not None:
        n64 = n.astype(np.float64)
        nz = np.any(n64 != 0, axis=-1)
        err = np.abs(np.linalg.norm(n64[nz], axis=-1) - 1.0).max() if nz.any() else 0.0
        if not err <= NORMAL_TOL:
            out.append(("normal", f"normals not unit length where non-zero (max error {err:.3g})"))
    s = arrays.get("semantic")
    if s is not None and s.size and int(s.max()) > fmt.SEMANTIC_MAX:
        out.append(("semantic", f"class id {int(s.max())} outside [0, {fmt.SEMANTIC_MAX}] (NYU-40 and the generator's)"))
    i = arrays.get("instance")
    if i is not None:
        unknown = sorted(set(np.unique(i).tolist()) - {0} - (object_ids or set()))
        if unknown:
            out.append(("instance", f"instance ids {unknown[:5]} not in objects.json"))
    a = arrays.get("albedo")
    if a is not None and (not np.all(np.isfinite(a)) or np.any(a < 0)):
        out.append(("albedo", "albedo not finite and >= 0"))
    if valid is not None:
        for kind, arr in arrays.items():
            if kind == "albedo":
                continue
            outside = arr[~valid]
            if outside.size and np.any(outside != 0):
                out.append((kind, f"{kind} not 0 where the camera has no ray"))
    return out


def check_nearest(level0: dict[str, np.ndarray], level: dict[str, np.ndarray], f: int) -> list[tuple[str, str]]:
    """``(kind, why)`` for every nearest-sampled label (normal, semantic, instance) of a level of factor
    ``f`` that is not the nearest sample of its level-0 image."""
    out = []
    for kind, arr in level.items():
        if fmt.REDUCTIONS[kind] == "nearest" and kind in level0 and \
                not np.array_equal(fmt.reduce_nearest(level0[kind], f), arr):
            out.append((kind, f"not the nearest sample of level 0 (factor {f})"))
    return out


def load_render_labels(d: Path, kinds: Sequence[str], shape: tuple[int, int],
                       load_exr: Callable, read_bytes: Callable) -> dict[str, tuple[np.ndarray, bytes | None]]:
    """The label images of render folder ``d`` (``kinds``) as ``kind -> (array, bytes to copy or None)``:
    normal ``(H, W, 3)`` float32, albedo ``(H, W, 3)`` float16, semantic and instance ``(H, W)`` uint16.
    ``load_exr(path, kind, shape)`` and ``read_bytes(path)`` are the writer's checked source readers."""
    out = {}
    for kind in kinds:
        path = d / LABEL_FILES[kind]
        if kind in fmt.U16_KINDS:
            out[kind] = read_u16_source(read_bytes(path), path, shape)
        else:
            channels, src = load_exr(path, kind, shape)
            out[kind] = (np.stack(channels, axis=-1), src)
    return out
