"""Where the library's files come from: Debian's ``sweethome3d-furniture`` package (via ``apt-get
download``, read as an ``ar`` archive in Python) and the CC0 studio-light HDRIs inside the bpy wheel.

Nothing here downloads from any host other than the Debian archive that apt is configured for.
"""

from __future__ import annotations

import importlib.util
import io
import os
import re
import shutil
import subprocess
import tarfile
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from lenscope.atomic import atomic_path, sha256_file
from lenscope.errors import IntegrityError, UserError

DEB_PACKAGE = "sweethome3d-furniture"
DEB_VERSION = "1.8-1"
DEB_FILE = f"{DEB_PACKAGE}_{DEB_VERSION}_all.deb"
DEB_SHA256 = "3ccb90c63f9525e887a767b9cd5c8b6933b8b6b2973a615a5359ee68a2118668"
SH3F_MEMBER = "usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f"
SH3F_FILE = "BlendSwap-CC-0.sh3f"
HDRI_SOURCE = "Poly Haven via Blender"

_AR_MAGIC = b"!<arch>\n"
_AR_HEADER = 60


@dataclass(frozen=True)
class DebSource:
    """A pinned Debian package file."""

    path: Path  #: where the .deb is (or will be downloaded to)
    sha256: str  #: its expected sha256 (hex)
    package: str = DEB_PACKAGE  #: Debian package name
    version: str = DEB_VERSION  #: Debian version


@dataclass(frozen=True)
class Hdri:
    """One of Blender's studio-light world HDRIs."""

    name: str  #: file stem, e.g. ``courtyard``
    path: Path  #: the .exr inside the bpy wheel
    original: str | None  #: the Poly Haven page it was made from, as Blender's license.txt gives it


def download_deb(cache: Path) -> Path:
    """``apt-get download`` the pinned package into ``cache``; returns the .deb's path.

    Runs ``apt-get update`` once when apt does not know the package (an empty package list), then
    retries. UserError when apt-get is missing or the download fails.
    """
    cache.mkdir(parents=True, exist_ok=True)
    target = cache / DEB_FILE
    if shutil.which("apt-get") is None:
        raise UserError(f"apt-get is not available: download Debian's package {DEB_PACKAGE} version "
                        f"{DEB_VERSION} ({DEB_FILE}, sha256 {DEB_SHA256}) from a Debian mirror "
                        f"yourself, put it at {target} and rerun `lenscope assets fetch`")
    spec = f"{DEB_PACKAGE}={DEB_VERSION}"
    proc = _apt(["apt-get", "download", spec], cache)
    if proc.returncode != 0 and re.search(r"Unable to locate|Can't select|has no installation candidate",
                                          proc.stderr):
        update = _apt(["apt-get", "update"], cache)
        if update.returncode != 0:
            raise UserError(f"apt-get update failed: {_last_line(update.stderr)}")
        proc = _apt(["apt-get", "download", spec], cache)
    if proc.returncode != 0 or not target.is_file():
        raise UserError(f"apt-get download {spec} failed: {_last_line(proc.stderr)}; put {DEB_FILE} "
                        f"(sha256 {DEB_SHA256}) at {target} yourself and rerun")
    return target


def _apt(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip() and not ln.startswith("W:")]
    return lines[-1] if lines else "no message"


def check_deb(source: DebSource) -> None:
    """IntegrityError naming the file when its sha256 is not the pinned one."""
    got = sha256_file(source.path)
    if got != source.sha256:
        raise IntegrityError(f"{source.path}: sha256 {got} is not the pinned {source.sha256} of "
                             f"{source.package} {source.version}; delete it and rerun")


def ar_members(f: BinaryIO) -> dict[str, tuple[int, int]]:
    """Members of an ``ar`` archive (a .deb): name -> (byte offset of the data, size)."""
    if f.read(8) != _AR_MAGIC:
        raise IntegrityError("not an ar archive (a .deb starts with '!<arch>')")
    members: dict[str, tuple[int, int]] = {}
    while header := f.read(_AR_HEADER):
        if len(header) < _AR_HEADER or header[58:60] != b"`\n":
            raise IntegrityError("truncated or corrupt ar header")
        name = header[:16].decode("ascii").strip().rstrip("/")
        size = int(header[48:58].decode("ascii").strip())
        members[name] = (f.tell(), size)
        f.seek(size + (size & 1), io.SEEK_CUR)
    return members


class _Slice(io.RawIOBase):
    """A read-only window ``[offset, offset + size)`` onto a binary file."""

    def __init__(self, f: BinaryIO, offset: int, size: int):
        self._f, self._start, self._size, self._pos = f, offset, size, 0

    def readable(self) -> bool:
        return True

    def readinto(self, b) -> int:
        n = min(len(b), self._size - self._pos)
        if n <= 0:
            return 0
        self._f.seek(self._start + self._pos)
        data = self._f.read(n)
        b[:len(data)] = data
        self._pos += len(data)
        return len(data)


def _open_data_tar(f: BinaryIO, members: dict[str, tuple[int, int]]) -> tarfile.TarFile:
    names = sorted(n for n in members if n.startswith("data.tar"))
    if not names:
        raise IntegrityError("the .deb has no data.tar member")
    name = names[0]
    raw = io.BufferedReader(_Slice(f, *members[name]), buffer_size=1 << 20)
    if name.endswith(".zst"):
        try:
            import zstandard
        except ImportError:
            raise UserError(f"{name} needs the zstandard module (pip install zstandard)") from None
        return tarfile.open(fileobj=zstandard.ZstdDecompressor().stream_reader(raw), mode="r|")
    mode = {".xz": "r|xz", ".gz": "r|gz", ".bz2": "r|bz2", ".tar": "r|"}.get(Path(name).suffix)
    if mode is None:
        raise IntegrityError(f"unknown .deb payload {name}")
    return tarfile.open(fileobj=raw, mode=mode)


def extract_member(deb: Path, member: str, out: Path) -> Path:
    """Copy one file of a .deb's data archive (path without the leading ``./``) to ``out``, atomically."""
    with open(deb, "rb") as f:
        members = ar_members(f)
        with _open_data_tar(f, members) as tar:
            for info in tar:
                if info.name.removeprefix("./") == member:
                    if not info.isfile():
                        break
                    src = tar.extractfile(info)
                    with atomic_path(out) as tmp, open(tmp, "wb") as dst:
                        shutil.copyfileobj(src, dst, 1 << 20)
                    return out
    raise IntegrityError(f"{deb}: no {member} in its data archive")


def bpy_world_dir() -> Path | None:
    """Blender's studio-light world folder inside the installed bpy wheel (found without importing
    bpy), or None when bpy is not installed or has none."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        return None
    found = sorted(Path(spec.origin).parent.glob("*/datafiles/studiolights/world"))
    return found[-1] if found else None


def hdri_licence(world: Path) -> tuple[str, dict[str, str]]:
    """Check Blender's ``license.txt`` of the studio lights says CC0; returns (creator, name -> Poly
    Haven page). UserError when it does not."""
    path = world / "license.txt"
    if not path.is_file():
        raise UserError(f"{path}: missing; the studio-light HDRIs cannot be checked as CC0")
    text = path.read_text(encoding="utf-8", errors="replace")
    if not re.search(r"licensed as CC0", text):
        raise UserError(f"{path}: does not say the HDRIs are CC0")
    m = re.search(r"created by (.+?) \(", text)
    originals = {k.strip().lower(): url for k, url in re.findall(r"^-\s*([^:\n]+):.*?(https://\S+)", text, re.M)}
    return (m.group(1).strip() if m else "Poly Haven"), originals


def list_hdris(world: Path) -> list[Hdri]:
    """The .exr files of the studio-light folder, sorted by name."""
    _, originals = hdri_licence(world)
    return [Hdri(p.stem, p, originals.get(p.stem.lower())) for p in sorted(world.glob("*.exr"))]


def cache_dir(root: Path) -> Path:
    """The library's download cache (deletable; refetched when needed)."""
    return root / "cache"


def deb_source(root: Path, deb: str | os.PathLike | None = None, sha256: str | None = None) -> DebSource:
    """The .deb to use: ``deb`` when given (its sha256 ``sha256`` or the pinned one), else the pinned
    package in the cache."""
    if deb is not None:
        return DebSource(Path(deb), (sha256 or DEB_SHA256).lower())
    return DebSource(cache_dir(root) / DEB_FILE, DEB_SHA256)
