"""The 18 CC0 Poly Haven HDRIs of the npm package ``@pmndrs/assets`` 1.7.0: fetched with the ordinary
npm client (``npm pack``, from the registry npm is configured for), checked against npm's pinned
``sha512`` integrity, and decoded from the base64 data URIs of its ``hdri/<name>.exr.js`` modules.

In 1.7.0 every one is an OpenEXR file (half-float RGB, DWAB compression, 512 x 256 equirectangular,
resized by the package from the Poly Haven 1k originals); the bytes are kept as decoded.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import re
import shutil
import subprocess
import tarfile
from dataclasses import dataclass
from pathlib import Path

from lenscope.errors import IntegrityError, UserError

NPM_PACKAGE = "@pmndrs/assets"
NPM_VERSION = "1.7.0"
NPM_SPEC = f"{NPM_PACKAGE}@{NPM_VERSION}"
NPM_TARBALL = "pmndrs-assets-1.7.0.tgz"
#: npm's ``dist.integrity`` of the tarball (``npm view @pmndrs/assets@1.7.0 dist.integrity``)
NPM_INTEGRITY = "sha512-zHmKNS+3Jvu9K3zJBQfYQKT9Pn9IQt8s0q/eJC3CXKpWpyg6IBa+ivN9NgDn+fDT2AVjUh2YRZ//GXUueuAdCg=="
NPM_LICENCE = "CC0-1.0"
#: file stem prefix and id prefix of these HDRIs in the library (Blender's set has a city, a forest...)
PREFIX = "pmndrs_"

#: Poly Haven originals the package's own history names (``src/hdri/<name>.js`` headers of
#: github.com/pmndrs/assets, and drei's environment presets, which the package copied for lobby and
#: park): name -> (Poly Haven asset, author). The other eight (bridge, esplanade, hall, lab, sky,
#: sunrise, venice, workshop) were added as renamed files whose original the package does not record.
ORIGINALS: dict[str, tuple[str, str]] = {
    "apartment": ("lebombo", "Greg Zaal"),
    "city": ("potsdamer_platz", "Greg Zaal"),
    "dawn": ("kiara_1_dawn", "Greg Zaal"),
    "forest": ("forest_slope", "Andreas Mischok"),
    "lobby": ("st_fagans_interior", "Poly Haven"),
    "night": ("dikhololo_night", "Greg Zaal"),
    "park": ("rooitou_park", "Poly Haven"),
    "studio": ("studio_small_03", "Greg Zaal"),
    "sunset": ("venice_sunset", "Greg Zaal"),
    "warehouse": ("empty_warehouse_01", "Sergej Majboroda"),
}

_MODULE = re.compile(r"package/hdri/([A-Za-z0-9_-]+)\.(exr|hdr|jpg|jpeg|png|webp)\.js")
_DATA_URI = re.compile(r"""\s*(?://[^\n]*\n\s*)*export\s+default\s+(['"])data:([\w.+/-]+);base64,([A-Za-z0-9+/=\s]+)\1;?\s*""")
#: leading bytes of each image format the modules may carry
_MAGIC = ((b"v/1\x01", "exr"), (b"#?RADIANCE", "hdr"), (b"#?RGBE", "hdr"), (b"\xff\xd8\xff", "jpg"),
          (b"\x89PNG\r\n\x1a\n", "png"))


@dataclass(frozen=True)
class NpmHdri:
    """One HDRI decoded from the package."""

    name: str  #: the package's name, e.g. ``apartment``
    module: str  #: the .js module it came from, relative to the package root (``hdri/apartment.exr.js``)
    media_type: str  #: the data URI's media type (``application/exr``)
    format: str  #: what the decoded bytes are (``exr``, ``hdr``, ``jpg``, ``png``), by their magic
    data: bytes  #: the decoded file

    @property
    def original(self) -> str | None:
        """The Poly Haven page of the original, where the package records it."""
        o = ORIGINALS.get(self.name)
        return None if o is None else f"https://polyhaven.com/a/{o[0]}"


def npm_available() -> bool:
    """True when the ``npm`` client is on PATH."""
    return shutil.which("npm") is not None


def download_tarball(cache: Path) -> Path:
    """``npm pack @pmndrs/assets@1.7.0`` into ``cache``; returns the tarball's path. UserError when
    npm is missing or the download fails (the message says how to put the file there by hand)."""
    cache.mkdir(parents=True, exist_ok=True)
    target = cache / NPM_TARBALL
    manual = (f"put {NPM_TARBALL} ({NPM_SPEC}, integrity {NPM_INTEGRITY}) at {target} yourself "
              f"(`npm pack {NPM_SPEC}` on a machine with npm) and rerun `lenscope assets fetch`")
    if not npm_available():
        raise UserError(f"npm is not available: {manual}")
    try:
        proc = subprocess.run(["npm", "pack", NPM_SPEC, "--pack-destination", str(cache), "--json"], cwd=cache,
                              capture_output=True, text=True, check=False, timeout=600)
    except subprocess.TimeoutExpired:
        raise UserError(f"npm pack {NPM_SPEC} timed out; {manual}") from None
    if proc.returncode != 0 or not target.is_file():
        lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
        raise UserError(f"npm pack {NPM_SPEC} failed: {lines[-1] if lines else 'no message'}; {manual}")
    return target


def integrity(path: Path) -> str:
    """The npm (Subresource Integrity) ``sha512-<base64>`` string of a file."""
    h = hashlib.sha512()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return "sha512-" + base64.b64encode(h.digest()).decode("ascii")


def check_tarball(path: Path, expected: str = NPM_INTEGRITY) -> None:
    """IntegrityError naming the file when its sha512 integrity is not ``expected``."""
    got = integrity(path)
    if got != expected:
        raise IntegrityError(f"{path}: integrity {got} is not the pinned {expected} of {NPM_SPEC}; delete it and rerun")


def decode_module(text: str, label: str) -> tuple[str, bytes]:
    """The media type and the decoded bytes of an ES module ``export default 'data:<type>;base64,...'``
    (IntegrityError naming ``label`` for any other shape or bad base64)."""
    m = _DATA_URI.fullmatch(text)
    if m is None:
        raise IntegrityError(f"{label}: not an `export default 'data:...;base64,...'` module")
    try:
        data = base64.b64decode("".join(m.group(3).split()), validate=True)
    except binascii.Error as exc:
        raise IntegrityError(f"{label}: bad base64 ({exc})") from None
    return m.group(2), data


def sniff_format(data: bytes) -> str | None:
    """``exr``, ``hdr``, ``jpg`` or ``png`` by the file's leading bytes, None when unknown."""
    return next((fmt for magic, fmt in _MAGIC if data.startswith(magic)), None)


def read_package(tgz: Path) -> tuple[list[NpmHdri], bytes, str]:
    """The HDRIs of the package tarball (sorted by name), its LICENSE file and package.json's licence.
    IntegrityError when the tarball is not the expected package or a module cannot be decoded."""
    hdris: list[NpmHdri] = []
    licence_file, meta = None, None
    with tarfile.open(tgz, "r:gz") as tar:
        for info in tar:
            if not info.isfile():
                continue
            if info.name == "package/LICENSE":
                licence_file = tar.extractfile(info).read()
            elif info.name == "package/package.json":
                meta = json.loads(tar.extractfile(info).read().decode("utf-8"))
            elif m := _MODULE.fullmatch(info.name):
                label = f"{tgz.name}:{info.name}"
                media, data = decode_module(tar.extractfile(info).read().decode("ascii", errors="replace"), label)
                fmt = sniff_format(data)
                if fmt is None:
                    raise IntegrityError(f"{label}: decoded bytes are no EXR, Radiance HDR, JPEG or PNG")
                hdris.append(NpmHdri(m.group(1), info.name.removeprefix("package/"), media, fmt, data))
    if meta is None or meta.get("name") != NPM_PACKAGE or meta.get("version") != NPM_VERSION:
        raise IntegrityError(f"{tgz}: not {NPM_SPEC} (package.json says {None if meta is None else meta.get('name')})")
    if licence_file is None or b"CC0 1.0 Universal" not in licence_file:
        raise IntegrityError(f"{tgz}: its LICENSE is not the CC0 1.0 Universal text")
    return sorted(hdris, key=lambda h: h.name), licence_file, str(meta.get("license"))
