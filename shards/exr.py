"""OpenEXR reading and writing: the one place where Lenscope touches EXR files.

Images are ``(H, W)`` numpy arrays per channel; half (float16) or float32. Writes are atomic and
deterministic (same arrays, same bytes). Readers accept a path or the file's bytes.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import OpenEXR

from lenscope.atomic import write_bytes
from lenscope.errors import IntegrityError

#: compression name -> OpenEXR constant
COMPRESSIONS: dict[str, object] = {
    "none": OpenEXR.NO_COMPRESSION,
    "zip": OpenEXR.ZIP_COMPRESSION,
    "zips": OpenEXR.ZIPS_COMPRESSION,
    "piz": OpenEXR.PIZ_COMPRESSION,
    "zstd": OpenEXR.ZSTD_COMPRESSION,
    "htj2k": OpenEXR.HTJ2K256_COMPRESSION,
}
_DTYPES = (np.dtype(np.float16), np.dtype(np.float32))


def _check_channels(channels: Mapping[str, np.ndarray]) -> tuple[int, int]:
    if not channels:
        raise ValueError("channels: at least one channel is needed")
    shape = None
    for name, arr in channels.items():
        if arr.ndim != 2:
            raise ValueError(f"channel {name!r}: expected shape (H, W), got {arr.shape}")
        if arr.dtype not in _DTYPES:
            raise ValueError(f"channel {name!r}: dtype must be float16 or float32, got {arr.dtype}")
        if shape is not None and arr.shape != shape:
            raise ValueError(f"channel {name!r}: shape {arr.shape} differs from {shape}")
        shape = arr.shape
    return shape  # type: ignore[return-value]


def encode_exr(channels: Mapping[str, np.ndarray], compression: str = "zip") -> bytes:
    """Encode named ``(H, W)`` float16/float32 channels as the bytes of a scanline EXR file."""
    _check_channels(channels)
    if compression not in COMPRESSIONS:
        raise ValueError(f"compression: unknown {compression!r}, expected one of {sorted(COMPRESSIONS)}")
    header = {"compression": COMPRESSIONS[compression], "type": OpenEXR.scanlineimage}
    data = {k: np.ascontiguousarray(v) for k, v in sorted(channels.items())}
    # OpenEXR's Python binding writes to a path only; a temporary file keeps this function pure.
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "x.exr")
        OpenEXR.File(header, data).write(path)
        return Path(path).read_bytes()


def write_exr(path: str | os.PathLike, channels: Mapping[str, np.ndarray], compression: str = "zip") -> None:
    """Write named ``(H, W)`` channels to an EXR file at ``path`` atomically."""
    write_bytes(path, encode_exr(channels, compression))


def read_exr(source: str | os.PathLike | bytes, channels: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read an EXR file (path or bytes) into ``{channel: (H, W) array}`` in its stored dtype.

    Raises :class:`IntegrityError` naming the file when it cannot be decoded or lacks a channel.
    """
    label = "<bytes>" if isinstance(source, (bytes, bytearray, memoryview)) else str(source)
    try:
        handle = io.BytesIO(bytes(source)) if isinstance(source, (bytes, bytearray, memoryview)) else str(source)
        f = OpenEXR.File(handle, separate_channels=True)
        out = {name: np.asarray(ch.pixels) for name, ch in f.channels().items()}
    except FileNotFoundError:
        raise IntegrityError(f"{label}: no such EXR file") from None
    except Exception as exc:  # OpenEXR raises plain RuntimeError/OSError for damaged files
        raise IntegrityError(f"{label}: not a readable EXR file ({exc})") from None
    if channels is not None:
        missing = [c for c in channels if c not in out]
        if missing:
            raise IntegrityError(f"{label}: missing channel(s) {missing}, has {sorted(out)}")
        out = {c: out[c] for c in channels}
    return out
