"""The Lenscope shard format, version 4: member names, codecs, checksums, the tar layout and the index.

The normative description is ``docs/shard_format.md``; this module is its one implementation, shared by
the writer, the reader and the verifier.
"""

from __future__ import annotations

import io
import re
import tarfile
import zlib
from dataclasses import dataclass

import numpy as np
import xxhash

from lenscope.atomic import dumps_json
from lenscope.errors import IntegrityError
from lenscope.shards.exr import encode_exr, read_exr

FORMAT = "lenscope.shard"
#: the shard format version written by this code (version 3 added the direct views of generation-1
#: scenes, version 4 the per-pixel labels; see docs/shard_format.md, "Versions")
VERSION = 4
#: the versions a reader reads: version 3 is version 4 without labels, version 2 is version 3 without
#: views (version 1 used sha256 member checksums and is refused)
READ_VERSIONS = (2, 3, 4)
#: the per-member (and index) checksum: a fast non-cryptographic 128-bit hash, checked on every read.
#: Tamper evidence is the whole shard's sha256 in the dataset manifest, not this.
CHECKSUM = "xxh3_128"
#: index field holding the index's own checksum
INDEX_CHECKSUM = "index_xxh3_128"
#: name of the index member (the last member of the tar; webdataset skips ``__*__`` names)
INDEX_MEMBER = "__index__"
#: suffix of the sidecar index next to a shard
SIDECAR_SUFFIX = ".index.json"
#: low-resolution levels: level -> downsampling factor
LEVEL_FACTORS: dict[int, int] = {0: 1, 1: 4, 2: 8}
#: the per-pixel labels (version 4): present in a scene for all of its renders or for none
LABEL_MODALITIES = ("normal", "semantic", "instance", "albedo")
#: per-pose modalities a reader can ask for
MODALITIES = ("rgb", "depth", "mask", "rays", *LABEL_MODALITIES)
#: the label modalities stored as 16-bit greyscale PNGs (codec ``png16``)
U16_KINDS = ("semantic", "instance")
#: the largest semantic class id: NYU-40 (1-40) and the generator's classes 41-47 (generator/semantics.py
#: ``CLASSES``; a test keeps the two in step), 0 unlabelled
SEMANTIC_MAX = 47
#: EXR compression per image modality, chosen by measurement (docs/performance.md, bench_shards)
EXR_COMPRESSION = {"rgb": "zstd", "depth": "zstd", "rays": "zstd", "normal": "zstd", "albedo": "zstd"}
#: EXR channel names per image modality (in array order) and their stored dtype
EXR_CHANNELS = {"rgb": ("R", "G", "B"), "depth": ("Z",), "rays": ("X", "Y", "Z"), "normal": ("X", "Y", "Z"),
                "albedo": ("R", "G", "B")}
EXR_DTYPES = {"rgb": "float16", "depth": "float32", "rays": "float32", "normal": "float32", "albedo": "float16"}
#: how each modality is reduced to a low-resolution level (documented in docs/shard_format.md)
REDUCTIONS = {"rgb": "area-mean", "depth": "min-valid", "mask": "any", "rays": "mean-normalised",
              "normal": "nearest", "semantic": "nearest", "instance": "nearest", "albedo": "area-mean"}

_KEY_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_VIEW_RE = re.compile(r"^[a-z0-9]{1,16}$")
_LEVEL_RE = re.compile(r"^l[0-9]+$")
_BLOCK = 512


def check_scene_key(key: str) -> str:
    """A scene key names a webdataset sample: 1-64 characters of ``[A-Za-z0-9_-]`` (no dots)."""
    if not _KEY_RE.match(key):
        raise ValueError(f"scene key: {key!r} must be 1-64 characters of [A-Za-z0-9_-]")
    return key


def check_view_name(name: str) -> str:
    """A direct view's name: 1-16 characters of ``[a-z0-9]``, not of the form ``l<digits>`` (the member
    names of low-resolution levels)."""
    if not isinstance(name, str) or not _VIEW_RE.match(name) or _LEVEL_RE.match(name):
        raise ValueError(f"view name: {name!r} must be 1-16 characters of [a-z0-9] and not l<digits>")
    return name


def member_name(scene: str, kind: str, pose: int | None = None, level: int = 0, view: str | None = None) -> str:
    """The tar member name of one member: ``<scene>.<kind>.<ext>``, ``<scene>.<pppp>[.l<n>].<kind>.<ext>``
    (panorama) or ``<scene>.<pppp>.<view>.<kind>.<ext>`` (a direct view of pose ``pppp``, level 0 only)."""
    ext = {"meta": "json", "covisibility": "npy", "view_covisibility": "npy", "floorplan": "npy", "rgb": "exr",
           "depth": "exr", "rays": "exr", "mask": "png", "normal": "exr", "semantic": "png", "instance": "png",
           "albedo": "exr"}[kind]
    if pose is None:
        return f"{scene}.{kind}.{ext}"
    if view is not None:
        if level != 0:
            raise ValueError(f"level: direct views have level 0 only, got {level}")
        return f"{scene}.{pose:04d}.{check_view_name(view)}.{kind}.{ext}"
    lvl = "" if level == 0 else f".l{level}"
    return f"{scene}.{pose:04d}{lvl}.{kind}.{ext}"


def checksum(data: bytes | memoryview) -> str:
    """The member checksum (:data:`CHECKSUM`, hex) of a bytes-like buffer, computed in place."""
    return xxhash.xxh3_128_hexdigest(data)


# ----------------------------------------------------------------------------------------- codecs
def encode_json(obj: object) -> bytes:
    """Canonical JSON (sorted keys) as UTF-8 bytes."""
    return dumps_json(obj).encode("utf-8")


def encode_npy(arr: np.ndarray) -> bytes:
    """The bytes of a ``.npy`` file (format 1.0, no pickles)."""
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(arr), version=(1, 0), allow_pickle=False)
    return buf.getvalue()


def decode_npy(data: bytes) -> np.ndarray:
    return np.lib.format.read_array(io.BytesIO(data), allow_pickle=False)


def _png_chunk(tag: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + tag + body + zlib.crc32(tag + body).to_bytes(4, "big")


def encode_mask_png(mask: np.ndarray) -> bytes:
    """A boolean ``(H, W)`` mask as a 1-bit greyscale PNG (filter 0, zlib level 9): standard and compact."""
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"mask: expected (H, W) bool, got {mask.shape} {mask.dtype}")
    h, w = mask.shape
    rows = np.packbits(mask, axis=1)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()
    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([1, 0, 0, 0, 0])
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(raw, 9)) + _png_chunk(b"IEND", b"")


def _png_chunks(data: memoryview) -> tuple[memoryview | None, bytes]:
    """The IHDR body and the joined IDAT bodies of a PNG (bytes-like)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos, ihdr, idat = 8, None, []
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            ihdr = body
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
    return ihdr, (bytes(idat[0]) if len(idat) == 1 else b"".join(idat))


def encode_u16_png(labels: np.ndarray) -> bytes:
    """A ``(H, W)`` uint16 label image (class or instance ids) as a 16-bit greyscale PNG (filter 0,
    zlib level 9): PIL, OpenCV and every image viewer read it."""
    if labels.ndim != 2 or labels.dtype != np.uint16:
        raise ValueError(f"labels: expected (H, W) uint16, got {labels.shape} {labels.dtype}")
    h, w = labels.shape
    rows = np.ascontiguousarray(labels, dtype=">u2").view(np.uint8).reshape(h, 2 * w)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()
    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([16, 0, 0, 0, 0])
    return b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(raw, 9)) + _png_chunk(b"IEND", b"")


def decode_u16_png(data: bytes | memoryview) -> np.ndarray:
    """Decode a PNG written by :func:`encode_u16_png` (bytes-like) into an ``(H, W)`` uint16 array."""
    ihdr, idat = _png_chunks(memoryview(data).cast("B"))
    if ihdr is None or ihdr[8:13] != bytes([16, 0, 0, 0, 0]):
        raise ValueError("not a 16-bit greyscale non-interlaced PNG")
    w, h = int.from_bytes(ihdr[0:4], "big"), int.from_bytes(ihdr[4:8], "big")
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 2 * w + 1)
    if np.any(rows[:, 0] != 0):
        raise ValueError("unsupported PNG row filter")
    return np.ascontiguousarray(rows[:, 1:]).view(">u2").astype(np.uint16)


def decode_mask_png(data: bytes | memoryview) -> np.ndarray:
    """Decode a PNG written by :func:`encode_mask_png` (bytes-like, read in place) into an ``(H, W)`` bool array."""
    ihdr, idat = _png_chunks(memoryview(data).cast("B"))
    if ihdr is None or ihdr[8:13] != bytes([1, 0, 0, 0, 0]):
        raise ValueError("not a 1-bit greyscale non-interlaced PNG")
    w, h = int.from_bytes(ihdr[0:4], "big"), int.from_bytes(ihdr[4:8], "big")
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, -1)
    if np.any(rows[:, 0] != 0):
        raise ValueError("unsupported PNG row filter")
    return np.unpackbits(rows[:, 1:], axis=1, count=w).astype(bool)


@dataclass(frozen=True)
class Encoded:
    """One member's bytes and its self-description (codec, decoded shape and dtype)."""

    data: bytes
    codec: str
    shape: list[int] | None
    dtype: str | None
    extra: dict


def encode_member(kind: str, value) -> Encoded:
    """Encode one member's value with the codec of its kind."""
    if kind == "meta":
        return Encoded(encode_json(value), "json", None, None, {})
    if kind in ("covisibility", "view_covisibility", "floorplan"):
        arr = np.ascontiguousarray(value, dtype=np.float32)
        return Encoded(encode_npy(arr), "npy", list(arr.shape), "float32", {})
    if kind == "mask":
        return Encoded(encode_mask_png(value), "png1", list(value.shape), "bool", {})
    if kind in U16_KINDS:
        return u16_member(value.shape, encode_u16_png(value))
    if kind in EXR_CHANNELS:
        names = EXR_CHANNELS[kind]
        arr = np.asarray(value, dtype=EXR_DTYPES[kind])
        channels = {names[0]: arr} if len(names) == 1 else {c: arr[..., i] for i, c in enumerate(names)}
        head = exr_member(kind, arr.shape[:2])
        return Encoded(encode_exr(channels, EXR_COMPRESSION[kind]), head.codec, head.shape, head.dtype, head.extra)
    raise ValueError(f"kind: unknown member kind {kind!r}")


def exr_member(kind: str, shape: tuple[int, int], data: bytes = b"") -> Encoded:
    """The self-description of an image member of ``kind`` and image shape ``(H, W)`` (with ``data``, the
    EXR bytes, when they exist already: the writer copies conforming source files as they are)."""
    names = EXR_CHANNELS[kind]
    full = [int(shape[0]), int(shape[1])] + ([] if len(names) == 1 else [len(names)])
    return Encoded(data, "exr", full, EXR_DTYPES[kind], {"compression": EXR_COMPRESSION[kind], "channels": list(names)})


def u16_member(shape: tuple[int, int], data: bytes) -> Encoded:
    """The self-description of a 16-bit label member (semantic, instance) of image shape ``(H, W)`` with
    its PNG bytes ``data`` (any PNG :func:`decode_u16_png` reads)."""
    return Encoded(data, "png16", [int(shape[0]), int(shape[1])], "uint16", {})


def decode_member(entry: dict, data: bytes):
    """Decode a member's bytes as its index entry describes; checks the decoded shape and dtype.

    Raises ``ValueError`` when the bytes do not decode to what the entry says (the caller names the
    shard and member).
    """
    codec = entry["codec"]
    if codec == "json":
        import json

        return json.loads(bytes(data).decode("utf-8"))
    if codec == "npy":
        arr = decode_npy(bytes(data))  # small members (covisibility, view covisibility, floorplan)
    elif codec == "png1":
        arr = decode_mask_png(data)
    elif codec == "png16":
        arr = decode_u16_png(data)
    elif codec == "exr":
        try:
            ch = read_exr(data, entry["channels"])
        except IntegrityError as exc:
            raise ValueError(str(exc)) from None
        names = entry["channels"]
        arr = ch[names[0]] if len(names) == 1 else np.stack([ch[c] for c in names], axis=-1)
    else:
        raise ValueError(f"unknown codec {codec!r}")
    if list(arr.shape) != entry["shape"] or arr.dtype.name != entry["dtype"]:
        raise ValueError(f"decoded {arr.dtype.name}{list(arr.shape)}, index says {entry['dtype']}{entry['shape']}")
    return arr


# -------------------------------------------------------------------------------- low-res levels
def _blocks(arr: np.ndarray, f: int) -> np.ndarray:
    h, w = arr.shape[:2]
    return arr.reshape(h // f, f, w // f, f, *arr.shape[2:])


def _block_reduce(arr: np.ndarray, f: int, op=np.add) -> np.ndarray:
    """``op`` over the ``f x f`` blocks of the first two axes, as ``2 (f - 1)`` whole-array operations on
    strided rows, then columns (fast: no small inner loops), accumulating in float32."""
    out = None
    for axis in (0, 1):
        src = arr if out is None else out
        index = [slice(None)] * src.ndim

        def part(i: int) -> np.ndarray:
            index[axis] = slice(i, None, f)
            return src[tuple(index)]

        acc = part(0).astype(np.float32)  # a copy, also when already float32
        for i in range(1, f):
            op(acc, part(i), out=acc)
        out = acc
    return out


def reduce_rgb(rgb: np.ndarray, f: int) -> np.ndarray:
    """Area average of ``f x f`` blocks (float32 accumulation: rows, then columns)."""
    return _block_reduce(rgb, f) / np.float32(f * f)


def reduce_depth_mask(depth: np.ndarray, mask: np.ndarray, f: int) -> tuple[np.ndarray, np.ndarray]:
    """Depth: the minimum over the valid children (never a blend across a depth edge), 0 where none is
    valid; mask: any child valid."""
    d = np.where(mask, depth.astype(np.float32, copy=False), np.float32(np.inf))
    dmin = _block_reduce(d, f, np.minimum)
    m = np.isfinite(dmin)
    return np.where(m, dmin, np.float32(0.0)), m


def nearest_source(f: int) -> int:
    """The offset, in level-0 pixels, of the source pixel of a level pixel of factor ``f`` within its
    ``f x f`` block, on each axis: the centre of level pixel ``i`` lies at ``f i + f / 2`` in level-0
    pixel units, which is the left edge of pixel ``f i + f // 2`` (for even ``f``, the four central pixels
    are equally near it; the one whose half-open square holds it is taken)."""
    return f // 2


def reduce_nearest(arr: np.ndarray, f: int) -> np.ndarray:
    """The nearest sample (:func:`nearest_source`) of every ``f x f`` block of the first two axes: labels
    are never blended (normals stay unit, ids stay ids)."""
    o = nearest_source(f)
    return np.ascontiguousarray(arr[o::f, o::f])


def reduce_rays(rays: np.ndarray, f: int) -> np.ndarray:
    """Mean of the children's unit rays, renormalised (only for non-analytic rays)."""
    r = _blocks(rays.astype(np.float64), f).mean(axis=(1, 3))
    return (r / np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), 1e-12)).astype(np.float32)


# ------------------------------------------------------------------------------------------- tar
def tar_header(name: str, size: int) -> bytes:
    """A deterministic ustar header: mode 0644, uid/gid 0, no user names, mtime 0."""
    info = tarfile.TarInfo(name)
    info.size = size
    info.mtime = 0
    info.mode = 0o644
    info.uid = info.gid = 0
    info.uname = info.gname = ""
    info.type = tarfile.REGTYPE
    return info.tobuf(format=tarfile.USTAR_FORMAT, encoding="utf-8", errors="strict")


def padded(n: int) -> int:
    """``n`` rounded up to whole 512-byte tar blocks."""
    return (n + _BLOCK - 1) // _BLOCK * _BLOCK


TAR_END = b"\0" * (2 * _BLOCK)


def parse_header(block: bytes | memoryview) -> tuple[str, int] | None:
    """(name, size) of a ustar header block (bytes-like), or None when it is not one.

    The fast path reads the name and octal size fields in place (it runs once per member read); headers
    with a name prefix or a base-256 size (other writers' long names, huge members) go to ``tarfile``.
    """
    if len(block) != _BLOCK or block[257:262] != b"ustar":
        return None
    if block[345] != 0 or block[124] & 0x80:
        try:
            info = tarfile.TarInfo.frombuf(bytes(block), "utf-8", "strict")
        except tarfile.HeaderError:
            return None
        return info.name, info.size
    raw = bytes(block[:136])
    try:
        name = raw[:100].split(b"\0", 1)[0].decode("utf-8")
        size = int(raw[124:136].split(b"\0", 1)[0].strip() or b"0", 8)
    except ValueError:
        return None
    return name, size


# ----------------------------------------------------------------------------------------- index
def index_digest(index: dict) -> str:
    """The checksum (:data:`CHECKSUM`) of the canonical JSON of the index without its own checksum field."""
    body = {k: v for k, v in index.items() if k != INDEX_CHECKSUM}
    return checksum(encode_json(body))


def encode_index(index: dict) -> bytes:
    """The index bytes with its self-digest filled in."""
    index = dict(index)
    index[INDEX_CHECKSUM] = index_digest(index)
    return encode_json(index)


def check_index(index: object, label: str) -> dict:
    """Validate a decoded index (format, a version of :data:`READ_VERSIONS`, self-digest); raises
    IntegrityError naming ``label``."""
    if not isinstance(index, dict) or index.get("format") != FORMAT:
        raise IntegrityError(f"{label}: member {INDEX_MEMBER}: not a {FORMAT} index")
    version = index.get("version")
    if version == 1:
        raise IntegrityError(
            f"{label}: member {INDEX_MEMBER}: shard format version 1 (sha256 member checksums) is no longer "
            f"read; this reader reads versions {_versions()}: rewrite the shard with `lenscope shard write`"
        )
    if isinstance(version, bool) or version not in READ_VERSIONS:
        raise IntegrityError(
            f"{label}: member {INDEX_MEMBER}: unknown shard format version {version!r} "
            f"(this reader knows versions {_versions()})"
        )
    if index.get(INDEX_CHECKSUM) != index_digest(index):
        raise IntegrityError(f"{label}: member {INDEX_MEMBER}: index checksum mismatch")
    return index


def _versions() -> str:
    *head, last = (str(v) for v in READ_VERSIONS)
    return f"{', '.join(head)} and {last}" if head else last
