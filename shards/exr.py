"""OpenEXR reading and writing: the one place where Lenscope touches EXR files.

Images are ``(H, W)`` numpy arrays per channel; half (float16) or float32. Writes are atomic and
deterministic (same arrays, same bytes). Readers accept a path or the file's bytes (``bytes`` or a
``memoryview``, read in place without copying the whole buffer).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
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
    "dwab": OpenEXR.DWAB_COMPRESSION,  # lossy; the HDRIs of @pmndrs/assets come so
}
_DTYPES = (np.dtype(np.float16), np.dtype(np.float32))
_BUFFERS = (bytes, bytearray, memoryview)


@dataclass(frozen=True)
class ExrInfo:
    """What an EXR file's header says: compression name (a key of COMPRESSIONS, else the OpenEXR name),
    channel name -> numpy dtype name, image shape (H, W), number of parts, scanline (not tiled), and
    whether any channel is subsampled."""

    compression: str
    channels: dict[str, str]
    shape: tuple[int, int]
    parts: int
    scanline: bool
    subsampled: bool


class _BufferStream:
    """A read-only binary stream over a bytes-like buffer: OpenEXR reads its chunks straight from the
    caller's buffer (no copy of the whole file first)."""

    def __init__(self, buf: bytes | bytearray | memoryview):
        self._mv = memoryview(buf).cast("B")
        self._pos = 0

    def read(self, n: int = -1) -> bytes:
        end = len(self._mv) if n is None or n < 0 else min(len(self._mv), self._pos + n)
        out = self._mv[self._pos:end].tobytes()
        self._pos = max(self._pos, end)
        return out

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = 0) -> int:
        base = {0: 0, 1: self._pos, 2: len(self._mv)}[whence]
        self._pos = max(0, base + offset)
        return self._pos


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


#: default compression: the shard codec (shards/format.py EXR_COMPRESSION), so that the shard writer
#: stores renders as they are instead of re-encoding them
DEFAULT_COMPRESSION = "zstd"


def encode_exr(channels: Mapping[str, np.ndarray], compression: str = DEFAULT_COMPRESSION) -> bytes:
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


def write_exr(path: str | os.PathLike, channels: Mapping[str, np.ndarray], compression: str = DEFAULT_COMPRESSION) -> None:
    """Write named ``(H, W)`` channels to an EXR file at ``path`` atomically."""
    write_bytes(path, encode_exr(channels, compression))


def _compression_name(value) -> str:
    for name, const in COMPRESSIONS.items():
        if value == const:
            return name
    return str(getattr(value, "name", value))


def decode_exr(source: str | os.PathLike | bytes | memoryview, channels: list[str] | None = None,
               label: str | None = None) -> tuple[dict[str, np.ndarray], ExrInfo]:
    """Decode an EXR file (path or bytes-like) into ``{channel: (H, W) array}`` in its stored dtype, and
    its header as :class:`ExrInfo`. ``channels`` selects (and requires) channels.

    Raises :class:`IntegrityError` naming ``label`` (default: the path, or ``<bytes>``) when the file
    cannot be decoded or lacks a channel.
    """
    is_buf = isinstance(source, _BUFFERS)
    label = label or ("<bytes>" if is_buf else str(source))
    try:
        f = OpenEXR.File(_BufferStream(source) if is_buf else str(source), separate_channels=True)
        header = f.header()
        out = {name: np.asarray(ch.pixels) for name, ch in f.channels().items()}
        subsampled = any(ch.xSampling != 1 or ch.ySampling != 1 for ch in f.channels().values())
        parts = len(f.parts)
    except FileNotFoundError:
        raise IntegrityError(f"{label}: no such EXR file") from None
    except Exception as exc:  # OpenEXR raises plain RuntimeError/OSError for damaged files
        raise IntegrityError(f"{label}: not a readable EXR file ({exc})") from None
    lo, hi = header["dataWindow"]
    info = ExrInfo(
        compression=_compression_name(header.get("compression")),
        channels={k: v.dtype.name for k, v in sorted(out.items())},
        shape=(int(hi[1] - lo[1] + 1), int(hi[0] - lo[0] + 1)),
        parts=parts,
        scanline=header.get("type") == OpenEXR.scanlineimage,
        subsampled=subsampled,
    )
    if channels is not None:
        missing = [c for c in channels if c not in out]
        if missing:
            raise IntegrityError(f"{label}: missing channel(s) {missing}, has {sorted(out)}")
        out = {c: out[c] for c in channels}
    return out, info


def read_exr(source: str | os.PathLike | bytes | memoryview, channels: list[str] | None = None) -> dict[str, np.ndarray]:
    """Read an EXR file (path or bytes-like) into ``{channel: (H, W) array}`` in its stored dtype.

    Raises :class:`IntegrityError` naming the file when it cannot be decoded or lacks a channel.
    """
    return decode_exr(source, channels)[0]


def read_exr_parts(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All channels of every part of a multi-part EXR (Blender 5 writes one part per render pass).

    Returns ``{channel: (H, W) array}``; raises :class:`IntegrityError` naming the file when it
    cannot be decoded.
    """
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        return {name: np.asarray(ch.pixels) for part in f.parts for name, ch in part.channels.items()}
    except FileNotFoundError:
        raise IntegrityError(f"{path}: no such EXR file") from None
    except Exception as exc:  # OpenEXR raises plain RuntimeError/OSError for damaged files
        raise IntegrityError(f"{path}: not a readable EXR file ({exc})") from None
