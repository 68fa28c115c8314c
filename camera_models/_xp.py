"""A minimal array namespace over numpy and torch, so that every camera formula is written once.

``ns(x)`` returns the namespace of ``x`` (numpy module wrapper or torch wrapper). The functions take
and return arrays of that library; Python floats broadcast. torch is imported lazily, so importing
camera_models does not import torch.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np


def is_torch(x: Any) -> bool:
    """True when ``x`` is a torch tensor (without importing torch if nobody else has)."""
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


class _Numpy:
    name = "numpy"
    pi = np.pi

    def __init__(self) -> None:
        self.sqrt = np.sqrt
        self.sin = np.sin
        self.cos = np.cos
        self.tan = np.tan
        self.atan = np.arctan
        self.atan2 = np.arctan2
        self.asin = np.arcsin
        self.acos = np.arccos
        self.abs = np.abs
        self.exp = np.exp
        self.log = np.log
        self.isfinite = np.isfinite
        self.minimum = np.minimum
        self.maximum = np.maximum
        self.zeros_like = np.zeros_like
        self.ones_like = np.ones_like
        self.logical_and = np.logical_and
        self.logical_not = np.logical_not

    def stack(self, xs, axis=-1):
        return np.stack(xs, axis=axis)

    def where(self, c, a, b):
        return np.where(c, a, b)

    def clip(self, x, lo=None, hi=None):
        return np.clip(x, lo, hi)

    def full_like(self, x, v, dtype=None):
        return np.full_like(x, v, dtype=dtype)

    def sum(self, x, axis=None, keepdims=False):
        return np.sum(x, axis=axis, keepdims=keepdims)

    def any(self, x):
        return bool(np.any(x))

    def max(self, x):
        return float(np.max(x)) if x.size else 0.0

    def detach(self, x):
        return x

    def asarray(self, x, like):
        return np.asarray(x, dtype=like.dtype)

    def arange(self, n, like):
        return np.arange(n, dtype=like.dtype)

    def meshgrid(self, a, b):
        return np.meshgrid(a, b, indexing="xy")

    def cross(self, a, b):
        return np.cross(a, b)

    def eps(self, x) -> float:
        return float(np.finfo(x.dtype).eps)

    def tiny(self, x) -> float:
        return float(np.finfo(x.dtype).tiny)


class _Torch:
    name = "torch"
    pi = np.pi

    def __init__(self) -> None:
        import torch

        self.t = torch
        self.sqrt = torch.sqrt
        self.sin = torch.sin
        self.cos = torch.cos
        self.tan = torch.tan
        self.atan = torch.atan
        self.atan2 = torch.atan2
        self.asin = torch.asin
        self.acos = torch.acos
        self.abs = torch.abs
        self.exp = torch.exp
        self.log = torch.log
        self.isfinite = torch.isfinite
        self.logical_and = torch.logical_and
        self.logical_not = torch.logical_not
        self.zeros_like = torch.zeros_like
        self.ones_like = torch.ones_like

    def _t(self, v, like):
        return v if isinstance(v, self.t.Tensor) else self.t.as_tensor(v, dtype=like.dtype, device=like.device)

    def minimum(self, a, b):
        like = a if isinstance(a, self.t.Tensor) else b
        return self.t.minimum(self._t(a, like), self._t(b, like))

    def maximum(self, a, b):
        like = a if isinstance(a, self.t.Tensor) else b
        return self.t.maximum(self._t(a, like), self._t(b, like))

    def stack(self, xs, axis=-1):
        return self.t.stack(xs, dim=axis)

    def where(self, c, a, b):
        like = a if isinstance(a, self.t.Tensor) else b if isinstance(b, self.t.Tensor) else None
        if like is None:
            raise TypeError("where needs at least one tensor operand")
        return self.t.where(c, self._t(a, like), self._t(b, like))

    def clip(self, x, lo=None, hi=None):
        return self.t.clamp(x, min=lo, max=hi)

    def full_like(self, x, v, dtype=None):
        return self.t.full_like(x, v, dtype=dtype)

    def sum(self, x, axis=None, keepdims=False):
        return self.t.sum(x) if axis is None else self.t.sum(x, dim=axis, keepdim=keepdims)

    def any(self, x):
        return bool(self.t.any(x))

    def max(self, x):
        return float(self.t.max(x.detach())) if x.numel() else 0.0

    def detach(self, x):
        return x.detach()

    def asarray(self, x, like):
        return self.t.as_tensor(np.asarray(x), dtype=like.dtype, device=like.device)

    def arange(self, n, like):
        return self.t.arange(n, dtype=like.dtype, device=like.device)

    def meshgrid(self, a, b):
        return self.t.meshgrid(a, b, indexing="xy")

    def cross(self, a, b):
        return self.t.linalg.cross(a, b, dim=-1)

    def eps(self, x) -> float:
        return float(self.t.finfo(x.dtype).eps)

    def tiny(self, x) -> float:
        return float(self.t.finfo(x.dtype).tiny)


_NP = _Numpy()
_TORCH: _Torch | None = None


def ns(x: Any):
    """The namespace for ``x``: torch for tensors, numpy for everything else."""
    global _TORCH
    if is_torch(x):
        if _TORCH is None:
            _TORCH = _Torch()
        return _TORCH
    return _NP


def as_float(x: Any, last_dim: int | None, name: str):
    """``x`` as a floating array (numpy float64 unless already floating) with a shape check."""
    if is_torch(x):
        if not x.is_floating_point():
            x = x.double()
    else:
        x = np.asarray(x)
        if x.dtype not in (np.float32, np.float64):
            x = x.astype(np.float64)
    if last_dim is not None and (x.ndim == 0 or x.shape[-1] != last_dim):
        raise ValueError(f"{name} must have shape [..., {last_dim}], got {tuple(x.shape)}")
    return x


def like_template(like: Any):
    """A 0-d array carrying the type, dtype and device that results built 'like' ``like`` take."""
    if like is None:
        return np.zeros((), dtype=np.float64)
    if is_torch(like):
        import torch

        dtype = like.dtype if like.is_floating_point() else torch.float64
        return torch.zeros((), dtype=dtype, device=like.device)
    arr = np.asarray(like)
    return np.zeros((), dtype=arr.dtype if arr.dtype in (np.float32, np.float64) else np.float64)


def safe_sqrt(xp, x):
    """sqrt with a finite gradient at 0 (the argument is clamped to the dtype's tiny value)."""
    return xp.sqrt(xp.maximum(x, xp.tiny(x)))
