"""Learning-rate schedule: linear warm-up, then cosine decay to a fraction of the peak."""

from __future__ import annotations

import math

import torch


def lr_factor(step: int, warmup_steps: int, total_steps: int, final_fraction: float = 0.01) -> float:
    """Multiplier of the peak learning rate at optimiser step ``step`` (0-based).

    Warm-up rises linearly from ``1/warmup_steps`` to 1 over ``warmup_steps`` steps, then a cosine
    decays from 1 to ``final_fraction`` at ``total_steps``; later steps stay at ``final_fraction``.
    """
    if total_steps <= 0:
        raise ValueError(f"total_steps must be > 0, got {total_steps}")
    if warmup_steps < 0 or warmup_steps > total_steps:
        raise ValueError(f"warmup_steps must be in [0, total_steps], got {warmup_steps}")
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    span = max(total_steps - warmup_steps, 1)
    progress = min((step - warmup_steps) / span, 1.0)
    return final_fraction + (1.0 - final_fraction) * 0.5 * (1.0 + math.cos(math.pi * progress))


def warmup_cosine(optimizer: torch.optim.Optimizer, warmup_steps: int, total_steps: int,
                  final_fraction: float = 0.01) -> torch.optim.lr_scheduler.LambdaLR:
    """A LambdaLR applying :func:`lr_factor` to every parameter group's peak rate."""
    lr_factor(0, warmup_steps, total_steps, final_fraction)  # validates
    return torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, warmup_steps, total_steps, final_fraction))
