"""Seeded random streams: one numpy SeedSequence per scene seed, a named child per stage.

Each stage (floor plan, furniture, materials, ...) draws from its own Generator, so changing one
stage's code or draw count does not reshuffle the others. The child key is a stable hash of the stage
name (sha256), never Python's ``hash()``.
"""

from __future__ import annotations

import hashlib
import numbers

import numpy as np

from lenscope.errors import UserError

#: The generator's stages, in pipeline order.
STAGES: tuple[str, ...] = ("floorplan", "furniture", "clutter", "materials", "lights", "environment", "poses", "views")


def check_seed(seed: object) -> int:
    """Return ``seed`` as an int if it is a non-negative integer (not a bool); else raise UserError."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise UserError(f"seed: expected a non-negative integer, got {seed!r}")
    if int(seed) >= 2**63:
        raise UserError(f"seed: must be below 2**63, got {seed!r}")
    return int(seed)


def stage_key(stage: str) -> int:
    """Stable 64-bit key of a stage name: the first 8 bytes of sha256(name), big-endian."""
    return int.from_bytes(hashlib.sha256(stage.encode("utf-8")).digest()[:8], "big")


def stage_seed_sequence(seed: int, stage: str, *extra: int) -> np.random.SeedSequence:
    """The SeedSequence of ``stage`` (optionally a sub-stream ``extra``, e.g. a room or pose index)."""
    if stage not in STAGES:
        raise ValueError(f"stage: unknown {stage!r} (one of {', '.join(STAGES)})")
    return np.random.SeedSequence(entropy=check_seed(seed), spawn_key=(stage_key(stage), *map(int, extra)))


def stage_rng(seed: int, stage: str, *extra: int) -> np.random.Generator:
    """A PCG64 Generator for ``stage`` of scene ``seed`` (same inputs, same stream, any process)."""
    return np.random.Generator(np.random.PCG64(stage_seed_sequence(seed, stage, *extra)))
