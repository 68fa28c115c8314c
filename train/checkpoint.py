"""Training checkpoints: atomic writes with a sha256 sidecar, latest-checkpoint discovery, resume
checks and weight interpolation.

A checkpoint ``<out>/checkpoints/step_<000000123>.pt`` is a ``torch.save`` dict with
``format``, ``step``, ``model`` (state dict), ``model_config``, ``optimizer``, ``scheduler``,
``rng`` (torch CPU and CUDA generator states), ``data_state`` (the stream's ``state_dict()``),
``fingerprint`` (the dataset's) and ``config`` (the training config). ``step_....pt.sha256`` holds
the file's hex sha256; readers verify it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import torch

from lenscope.atomic import atomic_path, sha256_file, write_text
from lenscope.errors import IntegrityError, UserError

FORMAT = "lenscope-train-ckpt/1"
_NAME = re.compile(r"^step_(\d{9})\.pt$")


def checkpoint_path(out_dir: str | Path, step: int) -> Path:
    return Path(out_dir) / "checkpoints" / f"step_{step:09d}.pt"


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` atomically to ``path`` and its sha256 sidecar (written after the file)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save({"format": FORMAT, **state}, tmp)
    write_text(path.with_name(path.name + ".sha256"), sha256_file(path) + "\n")
    return path


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint after verifying its sidecar checksum (when present)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: checkpoint not found")
    side = path.with_name(path.name + ".sha256")
    if side.exists() and side.read_text().strip() != sha256_file(path):
        raise IntegrityError(f"{path}: sha256 does not match {side.name}")
    obj = torch.load(path, map_location=map_location, weights_only=False)
    if not isinstance(obj, dict) or "model" not in obj:
        raise UserError(f"{path}: not a checkpoint (no 'model' entry)")
    return obj


def list_checkpoints(out_dir: str | Path) -> list[tuple[int, Path]]:
    """Complete checkpoints (file and sidecar present) under ``out_dir/checkpoints``, oldest first."""
    folder = Path(out_dir) / "checkpoints"
    if not folder.is_dir():
        return []
    found = []
    for p in folder.iterdir():
        m = _NAME.match(p.name)
        if m and p.with_name(p.name + ".sha256").exists():
            found.append((int(m.group(1)), p))
    return sorted(found)


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    found = list_checkpoints(out_dir)
    return found[-1][1] if found else None


def prune_checkpoints(out_dir: str | Path, keep: int) -> None:
    """Delete all but the newest ``keep`` checkpoints."""
    found = list_checkpoints(out_dir)
    for _, p in found[: max(len(found) - keep, 0)]:
        p.unlink(missing_ok=True)
        p.with_name(p.name + ".sha256").unlink(missing_ok=True)


def check_fingerprint(ckpt: dict, fingerprint: str, path: str | Path) -> None:
    """Refuse to resume on another dataset."""
    saved = ckpt.get("fingerprint")
    if saved is not None and saved != fingerprint:
        raise UserError(f"{path}: checkpoint was trained on dataset {saved[:16]}..., "
                        f"this run's dataset is {fingerprint[:16]}...; use another run.out_dir")


def interpolate_state_dicts(states: list[dict[str, torch.Tensor]], weights: list[float]) -> dict[str, torch.Tensor]:
    """``sum_j w_j * state_j`` for floating tensors (the weights must sum to 1); other tensors are
    taken from the first state and must be equal in all."""
    if len(states) != len(weights) or len(states) < 2:
        raise ValueError("need at least two states and one weight per state")
    if abs(sum(weights) - 1.0) > 1e-6:
        raise ValueError(f"weights must sum to 1, got {sum(weights)}")
    keys = list(states[0])
    for s in states[1:]:
        if set(s) != set(keys):
            diff = sorted(set(s) ^ set(keys))
            raise ValueError(f"the checkpoints hold different parameters, e.g. {diff[:3]}")
    out = {}
    for k in keys:
        ts = [s[k] for s in states]
        if any(t.shape != ts[0].shape for t in ts):
            raise ValueError(f"parameter {k} has different shapes")
        if ts[0].is_floating_point():
            acc = torch.zeros_like(ts[0], dtype=torch.float64)
            for w, t in zip(weights, ts):
                acc += w * t.double()
            out[k] = acc.to(ts[0].dtype)
        else:
            out[k] = ts[0].clone()
    return out
