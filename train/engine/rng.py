"""Counter-based random numbers for the tuple stream.

Every tuple (and every per-batch choice) is a pure function of the dataset fingerprint, the seed,
the epoch and an index path: the key of a Philox generator is the first 128 bits of the sha256 of
those values. There is no state carried from one tuple to the next, so the stream is the same for
any number of DataLoader workers or DDP ranks and after a resume.
"""

from __future__ import annotations

import hashlib

import numpy as np


def counter_key(fingerprint: str, seed: int, epoch: int, *index: int | str) -> np.ndarray:
    """The Philox key (2 uint64) for ``(fingerprint, seed, epoch, *index)``."""
    if not isinstance(fingerprint, str):
        raise ValueError(f"fingerprint must be a str, got {type(fingerprint).__name__}")
    parts = [fingerprint, int(seed), int(epoch), *index]
    text = "\x1f".join(str(p) for p in parts).encode("utf-8")
    digest = hashlib.sha256(text).digest()
    return np.frombuffer(digest[:16], dtype="<u8").astype(np.uint64)


def counter_rng(fingerprint: str, seed: int, epoch: int, *index: int | str) -> np.random.Generator:
    """A fresh ``np.random.Generator(Philox)`` keyed by ``(fingerprint, seed, epoch, *index)``.

    Example: ``counter_rng(fp, 0, 3, "tuple", 17, 2)`` is the generator of tuple 2 of batch 17 of
    epoch 3; the same arguments give the same numbers in any process.
    """
    return np.random.Generator(np.random.Philox(key=counter_key(fingerprint, seed, epoch, *index)))


def child_rng(rng: np.random.Generator, name: str) -> np.random.Generator:
    """A named child generator drawn from ``rng`` (consumes one 128-bit draw of ``rng``)."""
    words = rng.integers(0, 2**63, size=2, dtype=np.int64)
    digest = hashlib.sha256(f"{name}\x1f{int(words[0])}\x1f{int(words[1])}".encode()).digest()
    return np.random.Generator(np.random.Philox(key=np.frombuffer(digest[:16], dtype="<u8").astype(np.uint64)))
