"""The batch contract: one typed batch of ``B`` tuples of ``K`` views (docs/tuples.md, "Batches").

Every batch the trainer sees is a :class:`Batch` built by one producer, :meth:`Batch.from_views`,
from per-view records in the tuple engine's contract (``lenscope.train.engine.tuples.finalise_view``
and ``view_pose``): the shard stream and the synthetic box rooms both go through it, so both carry
the same fields, dtypes and solid-angle weights. The losses, the trainer and inference read it.

Frames and units: rays are unit vectors in each view's OpenCV camera frame; depth is radial (along
the ray), metres, 0 where the mask is clear; poses are camera-to-world in the frame of the tuple's
first view (quaternions w, x, y, z with w >= 0); ``scale`` is the tuple's mean distance of valid
world points to the first view's centre, metres.

One bucket per batch gives (B, K, ...) tensors. With per-view buckets (Stage 2) the dense fields
(``img, rays, depth, mask, weights`` and the labels) are lists of K tensors (B, ...), view ``i`` at
its own shape.

Labels (``[data] labels``; None when off): ``normal`` unit normals in each view's OpenCV camera
frame (x right, y down, z forward; facing the camera, 0 on a miss), ``semantic`` NYU-40 class and
``instance`` id (0: architecture or miss) as int64 (what ``cross_entropy`` takes), ``albedo``
scene-linear diffuse colour channels first like ``img`` (no optics, not normalised).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
import torch
from jaxtyping import Bool, Float, Int
from torch import Tensor

#: the optional per-pixel labels (None when the stream does not make them)
LABEL_FIELDS = ("normal", "semantic", "instance", "albedo")
#: the per-pixel fields (lists of K per-view tensors when the views' shapes differ; so are the labels)
DENSE = ("img", "rays", "depth", "mask", "weights")
#: the fields with a ground truth (absent at inference)
TARGETS = ("rays", "depth", "mask", "weights", "cam_R", "cam_quat", "cam_t", "scale")
_DTYPES = {"img": np.float32, "rays": np.float32, "depth": np.float32, "mask": np.bool_, "weights": np.float32,
           "cam_R": np.float32, "cam_quat": np.float32, "cam_t": np.float32,
           "normal": np.float32, "semantic": np.int64, "instance": np.int64, "albedo": np.float32}


def _stacked(arrays: list[np.ndarray], lead: tuple[int, ...], dtype: type, shared: bool) -> Tensor:
    """``arrays`` (all one shape S) stacked into one tensor (*lead, *S) of ``dtype``, with one copy;
    in shared memory when ``shared`` (what the DataLoader would otherwise copy them into)."""
    shape = (*lead, *np.shape(arrays[0]))
    if shared:
        n = int(np.prod(shape))
        storage = torch.UntypedStorage._new_shared(n * np.dtype(dtype).itemsize)
        out = torch.from_numpy(np.empty(0, dtype)).set_(storage, 0, (n,)).view(shape)  # (the dtype numpy maps to)
    else:  # numpy's allocation: large arrays get huge pages (torch.empty's fault page by page)
        out = torch.from_numpy(np.empty(shape, dtype))
    np.stack(arrays, out=out.numpy().reshape(len(arrays), *shape[len(lead):]))
    return out


@dataclass
class Batch:
    """``B`` tuples of ``K`` views: network inputs, ground truth and what the sampling log needs."""

    img: Float[Tensor, "B K 3 h w"] | list[Float[Tensor, "B 3 hi wi"]]  #: display sRGB, ImageNet-normalised
    aspect: Float[Tensor, "B K"]  #: a_i = log(W_i / H_i) of the native view (log 2 for a full panorama)
    is_pano: Bool[Tensor, "B K"]  #: the view is a full panorama (the dense head's wrap)
    rays: Float[Tensor, "B K h w 3"] | list | None = None  #: unit rays, camera frame
    depth: Float[Tensor, "B K h w"] | list | None = None  #: radial depth, metres, 0 where invalid
    mask: Bool[Tensor, "B K h w"] | list | None = None  #: valid ground truth
    weights: Float[Tensor, "B K h w"] | list | None = None  #: Eq. 2 solid-angle weights (mean 1, clipped)
    cam_R: Float[Tensor, "B K 3 3"] | None = None  #: camera-to-world rotation in the first view's frame
    cam_quat: Float[Tensor, "B K 4"] | None = None  #: the same rotation, (w, x, y, z), w >= 0
    cam_t: Float[Tensor, "B K 3"] | None = None  #: camera centre in the first view's frame, metres
    scale: Float[Tensor, "B"] | None = None  #: metric scale of each tuple, metres  # noqa: F821
    #: unit normals in each view's OpenCV camera frame (x right, y down, z forward), 0 on a miss
    normal: Float[Tensor, "B K h w 3"] | list | None = None
    semantic: Int[Tensor, "B K h w"] | list | None = None  #: NYU-40 class id, int64, 0 on a miss
    instance: Int[Tensor, "B K h w"] | list | None = None  #: object instance id, int64, 0 architecture / miss
    albedo: Float[Tensor, "B K 3 h w"] | list | None = None  #: scene-linear diffuse colour, no optics
    meta: list[dict] = field(default_factory=list)  #: per tuple: scene, poses, mode, views, index, record

    # ------------------------------------------------------------------ the one producer
    @classmethod
    def from_views(cls, tuples: list[list[dict]], metas: list[dict], scales: list[float],
                   shared: bool = False) -> "Batch":
        """Stack ``B`` tuples of ``K`` per-view records (``img`` (3, h, w), ``aspect``, ``is_pano``,
        ``rays`` (h, w, 3), ``depth``, ``mask``, ``weights`` (h, w), ``cam_R``, ``cam_quat``, ``cam_t``)
        with each tuple's ``scales`` (metres) and ``metas``; per-view lists when the shapes differ.
        Labels (``normal`` (h, w, 3), ``semantic``, ``instance`` (h, w), ``albedo`` (3, h, w)) are
        stacked when the first view has them (then every view must).

        ``shared`` stacks the arrays straight into shared memory: a DataLoader worker's batch then
        crosses to the trainer as it is, where it would otherwise be copied there once more."""
        if not tuples or len(tuples) != len(metas) or len(tuples) != len(scales):
            raise ValueError(f"from_views: need matching tuples, metas and scales, got {len(tuples)}, "
                             f"{len(metas)}, {len(scales)}")
        k = len(tuples[0])
        if any(len(t) != k for t in tuples):
            raise ValueError(f"from_views: every tuple needs {k} views, got {[len(t) for t in tuples]}")
        per_view = len({t[i]["depth"].shape for t in tuples for i in range(k)}) > 1

        def stack(key: str):
            if per_view and (key in DENSE or key in LABEL_FIELDS):
                return [_stacked([t[i][key] for t in tuples], (len(tuples),), _DTYPES[key], shared) for i in range(k)]
            return _stacked([v[key] for t in tuples for v in t], (len(tuples), k), _DTYPES[key], shared)

        return cls(
            img=stack("img"),
            aspect=torch.tensor([[v["aspect"] for v in t] for t in tuples], dtype=torch.float32),
            is_pano=torch.tensor([[v["is_pano"] for v in t] for t in tuples], dtype=torch.bool),
            rays=stack("rays"), depth=stack("depth"), mask=stack("mask"), weights=stack("weights"),
            cam_R=stack("cam_R"), cam_quat=stack("cam_quat"), cam_t=stack("cam_t"),
            scale=torch.tensor(scales, dtype=torch.float32), meta=list(metas),
            **{name: stack(name) for name in LABEL_FIELDS if name in tuples[0][0]})

    # ------------------------------------------------------------------ access
    @property
    def k(self) -> int:
        """Views per tuple."""
        return int(self.aspect.shape[1])

    @property
    def per_view(self) -> bool:
        """Whether the dense fields are per-view lists (each view its own bucket)."""
        return isinstance(self.img, list)

    def __getitem__(self, key: str) -> Any:
        """Mapping-style access to a field (``batch["depth"]``), for scripts and tests."""
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def __setitem__(self, key: str, value: Any) -> None:
        """Mapping-style replacement of a field (``batch["weights"] = ...``)."""
        if key not in self.keys():
            raise KeyError(key)
        setattr(self, key, value)

    def keys(self) -> tuple[str, ...]:
        return tuple(f.name for f in fields(self))

    def to(self, device: torch.device | str) -> "Batch":
        """The batch with every tensor (and per-view list of tensors) on ``device``."""
        def move(v: Any) -> Any:
            if torch.is_tensor(v):
                return v.to(device, non_blocking=True)
            if isinstance(v, list) and v and torch.is_tensor(v[0]):
                return [t.to(device, non_blocking=True) for t in v]
            return v

        return replace(self, **{f.name: move(getattr(self, f.name)) for f in fields(self) if f.name != "meta"})

    def digest(self) -> str:
        """sha256 of every tensor (field order fixed) and of the tuples' meta indices (labels that
        are None add nothing, so a batch without labels keeps its digest)."""
        h = hashlib.sha256()
        for name in ("img", "aspect", "is_pano", *TARGETS, *LABEL_FIELDS):
            value = getattr(self, name)
            for t in (value if isinstance(value, list) else [value]):
                if t is None:
                    continue
                t = t.contiguous()
                h.update(name.encode())
                h.update(str(tuple(t.shape)).encode())
                h.update(t.cpu().numpy().tobytes())
        for m in self.meta:
            h.update(repr((m["scene"], m["poses"], m["mode"], m["index"])).encode())
        return h.hexdigest()
