"""``fetch``: build or repair the asset library in a folder.

Layout of the folder (``DIR``)::

    ledger.json                      every asset, its licence, source and files with sha256
    furniture/<id>/mesh.npz          converted model (see convert.py), furniture frame, metres
    furniture/<id>/<texture files>   the model's texture images, as the catalog has them
    furniture/<id>/LICENSE.txt|html  the model's Blend Swap licence file
    hdri/<name>.exr, hdri/license.txt  Blender's CC0 studio-light HDRIs and their licence
    hdri/pmndrs_<name>.exr           the CC0 HDRIs of the npm package @pmndrs/assets (npm_hdris.py)
    hdri/pmndrs_LICENSE.txt          that package's CC0 licence text
    cache/                           the .deb, the extracted .sh3f and the npm tarball (deletable)

Rerunning checks every ledger file's sha256 and rebuilds only the assets with a missing or changed
file; when everything verifies (and the ledger was made by this selection rule, with the npm HDRIs
or without npm to fetch them), it returns without opening the catalog.
"""

from __future__ import annotations

import os
import sys
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from lenscope.atomic import sha256_file, write_bytes
from lenscope.errors import IntegrityError, UserError

from . import npm_hdris, sources
from .convert import CONVERTER_VERSION, Conversion, convert_model
from .ledger import LEDGER_FORMAT, file_record, ledger_files, read_ledger, verify_files, write_ledger
from .sh3f_catalog import (
    CATALOG_NAME,
    CC0,
    CatalogModel,
    catalog_models,
    licence_evidence,
    licence_files,
    parse_licence,
    parse_properties,
)

FURNITURE_SOURCE = "sweethome3d-furniture"
HDRI_SOURCE_KEY = "blender-studiolights"
NPM_SOURCE_KEY = "pmndrs-assets"
NPM_ID_PREFIX = "hdri_" + npm_hdris.PREFIX
#: version of the rules that choose what enters the library (licence evidence, sources); a ledger of
#: another version is brought up to date (verified assets are kept, the selection is redone)
SELECTION_VERSION = 2
ENV_DIR = "LENSCOPE_ASSETS"


@dataclass
class FetchReport:
    """What one ``fetch`` did."""

    root: Path  #: the library folder
    up_to_date: bool  #: True when every ledger file verified and nothing was rebuilt
    furniture: int  #: CC0 furniture models in the library
    hdris: int  #: HDRIs in the library
    files: int  #: files the ledger lists
    bytes: int  #: their total size
    npm_hdris: int = 0  #: HDRIs of those from @pmndrs/assets
    excluded: list[dict] = field(default_factory=list)  #: ``{"id", "reason"}`` of catalog models left out
    failed: list[dict] = field(default_factory=list)  #: ``{"id", "error"}`` of CC0 models that did not convert
    rebuilt: list[str] = field(default_factory=list)  #: files rewritten as missing or changed (none on a first fetch)
    seconds: float = 0.0  #: wall time


def default_dir() -> Path:
    """The library folder: ``$LENSCOPE_ASSETS`` if set, else ``${XDG_CACHE_HOME:-~/.cache}/lenscope/assets``
    (never relative to the working directory, so scenes do not depend on where a command runs)."""
    env = os.environ.get(ENV_DIR)
    if env:
        return Path(env).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "lenscope" / "assets"


def fetch(root: str | os.PathLike | None = None, *, deb: str | os.PathLike | None = None,
          deb_sha256: str | None = None, hdri_dir: str | os.PathLike | None = None, npm: bool = True,
          npm_tgz: str | os.PathLike | None = None, npm_integrity: str | None = None, strict: bool = False, show: bool = True, log: Callable[[str], None] | None = None) -> FetchReport:
    """Fetch, check, convert and ledger the library in ``root`` (default :func:`default_dir`).

    ``deb``/``deb_sha256``: use this local .deb (and expect this sha256) instead of the pinned Debian
    package in ``root/cache`` (downloaded with ``apt-get download`` when absent). ``hdri_dir``: the
    studio-light folder (default: the one in the installed bpy wheel; skipped when bpy is absent).
    ``npm``: also the HDRIs of ``@pmndrs/assets`` (``npm pack`` into ``root/cache`` when the tarball is
    not there; without npm they are left out with a message, or a UserError when ``strict``);
    ``npm_tgz``/``npm_integrity``: use this local tarball (and expect this sha512 integrity) instead.
    ``log`` receives one line per problem (default: stderr).
    """
    t0 = time.perf_counter()
    root = Path(root) if root is not None else default_dir()
    log = log or (lambda msg: print(f"assets: {msg}", file=sys.stderr))
    source = sources.deb_source(root, deb, deb_sha256)
    world = Path(hdri_dir) if hdri_dir is not None else sources.bpy_world_dir()
    old = _previous_ledger(root, source, log)
    bad = verify_files(root, ledger_files(old)) if old else []
    tgz = _NpmTarball(Path(npm_tgz) if npm_tgz is not None else sources.cache_dir(root) / npm_hdris.NPM_TARBALL,
                      npm_integrity or npm_hdris.NPM_INTEGRITY, npm_tgz is None)
    stale = _stale(old, tgz, npm, strict, log) if old else []
    if old and not bad and not stale:
        return _report(root, old, True, [], t0)
    for why in stale:
        log(f"{root / 'ledger.json'}: {why}, updating")
    for rel, why in bad:
        log(f"{rel}: {why}, rebuilding")
    bad_paths = {rel for rel, _ in bad}
    keep = {a["id"]: a for a in (old or {}).get("assets", [])
            if not any(f["path"] in bad_paths for f in a["files"])}

    sh3f, sh3f_sha = _catalog_file(root, source, (old or {}).get("sources", {}).get(FURNITURE_SOURCE), log)
    rebuilt: list[str] = []
    with zipfile.ZipFile(sh3f) as zf:
        names = sorted(zf.namelist())
        if CATALOG_NAME not in names:
            raise IntegrityError(f"{sh3f}: no {CATALOG_NAME}")
        models = catalog_models(parse_properties(zf.read(CATALOG_NAME).decode("latin-1")))
        licensed, excluded = _cc0_models(models, names, zf.read)
        furniture, failed = _furniture(root, licensed, names, zf.read, keep, rebuilt, show, log)
    hdris = _hdris(root, world, keep, rebuilt, log)
    old_npm = (old or {}).get("sources", {}).get(NPM_SOURCE_KEY)
    npm_entries, npm_source = _npm_hdris(root, tgz, old_npm, keep, rebuilt, log, strict) if npm else ([], None)
    ledger = {
        "format": LEDGER_FORMAT,
        "converter": CONVERTER_VERSION,
        "selection": SELECTION_VERSION,
        "sources": {
            FURNITURE_SOURCE: {"package": source.package, "version": source.version, "deb_sha256": source.sha256,
                               "member": sources.SH3F_MEMBER, "sh3f_sha256": sh3f_sha},
            HDRI_SOURCE_KEY: {"source": sources.HDRI_SOURCE, "folder": None if world is None else _world_label(world)},
            **({NPM_SOURCE_KEY: npm_source} if npm_source is not None else {}),
        },
        "excluded": excluded,
        "failed": failed,
        "assets": furniture + hdris + npm_entries,
    }
    write_ledger(root, ledger)
    return _report(root, ledger, False, sorted(rebuilt) if old else [], t0)


def _previous_ledger(root: Path, source: sources.DebSource, log: Callable[[str], None]) -> dict | None:
    """The existing ledger when it was made from the same pinned sources by this converter, else None."""
    try:
        ledger = read_ledger(root)
    except IntegrityError as exc:
        log(f"{exc}; rebuilding the library")
        return None
    except UserError:
        return None
    src = ledger.get("sources", {}).get(FURNITURE_SOURCE, {})
    if ledger.get("converter") != CONVERTER_VERSION or src.get("deb_sha256") != source.sha256:
        log(f"{root / 'ledger.json'}: made from other sources or by another converter; rebuilding")
        return None
    return ledger


@dataclass(frozen=True)
class _NpmTarball:
    path: Path  #: the @pmndrs/assets tarball
    integrity: str  #: its expected npm integrity
    download: bool  #: fetch it with ``npm pack`` when absent (False for a tarball given by the user)

    def available(self) -> bool:
        return self.path.is_file() or (self.download and npm_hdris.npm_available())


def _stale(old: dict, tgz: _NpmTarball, npm: bool, strict: bool, log: Callable[[str], None]) -> list[str]:
    """Why a ledger whose files verify is still to be updated: made by another selection rule, or
    without the npm HDRIs while npm (or the cached tarball) can provide them. Without either, a
    message says so (UserError when ``strict``) and the library counts as up to date."""
    why = []
    if old.get("selection") != SELECTION_VERSION:
        why.append(f"made by selection rule {old.get('selection', 1)}, not {SELECTION_VERSION}")
    previous = old.get("sources", {}).get(NPM_SOURCE_KEY)
    if npm and previous is not None and previous.get("integrity") != tgz.integrity:
        why.append(f"its HDRIs of {npm_hdris.NPM_SPEC} come from another tarball")
    elif npm and previous is None:
        if tgz.available():
            why.append(f"no HDRIs of {npm_hdris.NPM_SPEC} yet")
        elif strict:
            raise UserError(f"npm is not available: the HDRIs of {npm_hdris.NPM_SPEC} cannot be fetched")
        else:
            log(f"npm is not available: the HDRIs of {npm_hdris.NPM_SPEC} are left out (install npm and rerun)")
    return why


def _report(root: Path, ledger: dict, up_to_date: bool, rebuilt: list[str], t0: float) -> FetchReport:
    assets = ledger["assets"]
    files = {f["path"]: f["bytes"] for a in assets for f in a["files"]}
    return FetchReport(root=root, up_to_date=up_to_date,
                       furniture=sum(a["kind"] == "furniture" for a in assets),
                       hdris=sum(a["kind"] == "hdri" for a in assets),
                       npm_hdris=sum(a["id"].startswith(NPM_ID_PREFIX) for a in assets), files=len(files),
                       bytes=sum(files.values()), excluded=ledger.get("excluded", []),
                       failed=ledger.get("failed", []), rebuilt=rebuilt, seconds=time.perf_counter() - t0)


def _catalog_file(root: Path, source: sources.DebSource, previous: dict | None,
                  log: Callable[[str], None]) -> tuple[Path, str]:
    """The extracted .sh3f and its sha256: the cached copy when it matches the previous ledger, else
    freshly extracted from the (checked, downloaded if needed) .deb."""
    cache = sources.cache_dir(root)
    sh3f = cache / sources.SH3F_FILE
    if previous and sh3f.is_file():
        sha = sha256_file(sh3f)
        if sha == previous.get("sh3f_sha256"):
            return sh3f, sha
        log(f"{sh3f}: sha256 mismatch, extracting it again")
    if not source.path.is_file():
        if source.path != cache / sources.DEB_FILE:
            raise UserError(f"{source.path}: no such .deb")
        log(f"downloading {sources.DEB_PACKAGE} {sources.DEB_VERSION} with apt-get into {cache}")
        sources.download_deb(cache)
    sources.check_deb(source)
    sources.extract_member(source.path, sources.SH3F_MEMBER, sh3f)
    return sh3f, sha256_file(sh3f)


def _cc0_models(models: list[CatalogModel], names: list[str],
                read: Callable[[str], bytes]) -> tuple[list[tuple[CatalogModel, list, str | None]], list[dict]]:
    """Split the catalog into CC0 models (with their licences, and the catalog's own statement for
    a model without a licence file: :func:`catalog.licence_evidence`) and the excluded rest (with
    the reason)."""
    ok, excluded = [], []
    for m in models:
        files = licence_files(names, m.folder)
        licences = [parse_licence(f, read(f)) for f in files]
        not_cc0 = [lic for lic in licences if lic.spdx != CC0]
        if not licences:
            evidence = licence_evidence(m)
            if evidence is None:
                excluded.append({"id": m.id, "reason": "no licence file, and its catalog entry states no licence "
                                                       "(the catalog-wide license=Public domain is no evidence for one model)"})
            else:
                ok.append((m, [], evidence))
        elif not_cc0:
            excluded.append({"id": m.id, "reason": f"licence {not_cc0[0].name or 'not stated'} "
                                                   f"({PurePosixPath(not_cc0[0].file).name}) is not CC0"})
        else:
            ok.append((m, licences, None))
    return ok, excluded


def _furniture(root: Path, licensed: list[tuple[CatalogModel, list, str | None]], names: list[str],
               read: Callable[[str], bytes], keep: dict[str, dict], rebuilt: list[str], show: bool,
               log: Callable[[str], None]) -> tuple[list[dict], list[dict]]:
    from tqdm import tqdm

    entries, failed = [], []
    todo = [(m, lic, ev) for m, lic, ev in licensed if m.id not in keep]
    entries += [keep[m.id] for m, _, _ in licensed if m.id in keep]
    for m, licences, evidence in tqdm(todo, desc="assets: converting", unit="model", disable=not show or not todo):
        try:
            conv = convert_model(m, read, names)
        except (IntegrityError, ValueError) as exc:
            failed.append({"id": m.id, "error": str(exc)})
            log(f"{m.id}: conversion failed: {exc}")
            continue
        files = dict(conv.files)
        for lic in licences:
            files["LICENSE" + PurePosixPath(lic.file).suffix.lower()] = read(lic.file)
        folder = f"furniture/{m.id}"
        rebuilt += _write_files(root, folder, files)
        entries.append(_furniture_entry(m, licences, evidence, conv, folder, files))
    return entries, failed


def _write_files(root: Path, folder: str, files: dict[str, bytes]) -> list[str]:
    """Write the files that are missing or differ (atomically); returns their relative paths."""
    written = []
    for name in sorted(files):
        rel = f"{folder}/{name}"
        path = root / rel
        data = files[name]
        if path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data:
            continue
        write_bytes(path, data)
        written.append(rel)
    return written


def _furniture_entry(m: CatalogModel, licences: list, evidence: str | None, conv: Conversion, folder: str,
                     files: dict[str, bytes]) -> dict:
    lic = licences[0] if licences else None
    w, d, _ = m.size_m
    return {
        "id": m.id,
        "kind": "furniture",
        "name": m.name,
        "title": (lic.title if lic else None) or m.name,
        "creator": (lic.author if lic else None) or m.creator,
        "catalog_creator": m.creator,
        "licence": CC0,
        "licence_text": lic.name if lic else evidence.split(": ", 1)[1],
        **({} if evidence is None else {"licence_evidence": evidence}),
        "source": (lic.url if lic else None) or f"{CATALOG_NAME}: {m.catalog_id}",
        "category": m.category,
        "catalog_id": m.catalog_id,
        "size_m": [round(v, 6) for v in m.size_m],
        "elevation_m": round(m.elevation_m, 6),
        "drop_on_top_m": None if m.drop_on_top_m is None else round(m.drop_on_top_m, 6),
        "door_or_window": m.door_or_window,
        "movable": m.movable,
        # catalog: cm from the piece's left, back and bottom sides; here: the furniture frame, metres
        "light_sources_m": [[round(w / 2 - x / 100, 6), round(y / 100 - d / 2, 6), round(z / 100, 6)]
                            for x, y, z in m.light_sources_cm],
        "scale": [float(f"{s:.9g}") for s in conv.scale],
        "anisotropy": round(conv.anisotropy, 6),
        "size_error_m": float(f"{conv.size_error_m:.3g}"),
        "triangles": conv.triangles,
        "warnings": list(conv.warnings),
        "files": [file_record(f"{folder}/{n}", files[n]) for n in sorted(files)],
    }


def _world_label(world: Path) -> str:
    parts = world.parts
    return "/".join(parts[parts.index("bpy"):]) if "bpy" in parts else world.name


def _hdris(root: Path, world: Path | None, keep: dict[str, dict], rebuilt: list[str],
           log: Callable[[str], None]) -> list[dict]:
    """Copy the CC0 studio-light HDRIs and their licence into ``root/hdri``; one entry each."""
    if world is None:
        log("bpy is not installed: HDRIs not fetched")
        return [a for a in keep.values() if a["kind"] == "hdri" and not a["id"].startswith(NPM_ID_PREFIX)]
    creator, _ = sources.hdri_licence(world)
    hdris = sources.list_hdris(world)
    licence = (world / "license.txt").read_bytes()
    entries = []
    for h in hdris:
        aid = f"hdri_{h.name}"
        if aid in keep:
            entries.append(keep[aid])
            continue
        files = {f"{h.name}.exr": h.path.read_bytes(), "license.txt": licence}
        rebuilt += _write_files(root, "hdri", files)
        entries.append({
            "id": aid,
            "kind": "hdri",
            "name": h.name,
            "title": h.name.capitalize(),
            "creator": creator,
            "licence": CC0,
            "licence_text": "CC0 (Blender's studiolights/world/license.txt)",
            "source": sources.HDRI_SOURCE,
            "original": h.original,
            "category": "world",
            "size_m": None,
            "files": [file_record(f"hdri/{n}", files[n]) for n in sorted(files)],
        })
    return entries



def _npm_hdris(root: Path, tgz: _NpmTarball, previous: dict | None, keep: dict[str, dict], rebuilt: list[str],
               log: Callable[[str], None], strict: bool) -> tuple[list[dict], dict | None]:
    """The HDRIs of @pmndrs/assets (entries, and the ledger's source record): the kept entries when
    all of the previous fetch verify, else decoded from the (checked, downloaded if needed) tarball.
    Without npm or network: the kept entries and a message (UserError when ``strict``)."""
    kept = [keep[k] for k in sorted(keep) if k.startswith(NPM_ID_PREFIX)]
    if previous is not None and previous.get("integrity") == tgz.integrity and len(kept) == previous.get("hdris"):
        return kept, previous
    if not tgz.path.is_file():
        if not tgz.download:
            raise UserError(f"{tgz.path}: no such tarball")
        try:
            if npm_hdris.npm_available():
                log(f"downloading {npm_hdris.NPM_SPEC} with npm pack into {tgz.path.parent}")
            npm_hdris.download_tarball(tgz.path.parent)
        except UserError as exc:
            if strict:
                raise
            log(f"{exc}; its HDRIs are left out")
            return kept, (previous if kept else None)
    npm_hdris.check_tarball(tgz.path, tgz.integrity)
    found, licence, meta_licence = npm_hdris.read_package(tgz.path)
    if meta_licence != npm_hdris.NPM_LICENCE:
        raise IntegrityError(f"{tgz.path}: package.json's licence is {meta_licence!r}, not {npm_hdris.NPM_LICENCE}")
    entries = []
    licence_name = f"hdri/{npm_hdris.PREFIX}LICENSE.txt"
    for h in found:
        if h.format != "exr":
            log(f"{h.module}: a {h.format} file, not EXR: left out")
            continue
        stem = npm_hdris.PREFIX + h.name
        files = {f"{stem}.exr": h.data, f"{npm_hdris.PREFIX}LICENSE.txt": licence}
        rebuilt += _write_files(root, "hdri", files)
        entries.append(_npm_entry(h, stem, files, licence_name))
    source = {"package": npm_hdris.NPM_PACKAGE, "version": npm_hdris.NPM_VERSION, "integrity": tgz.integrity,
              "tarball": npm_hdris.NPM_TARBALL, "licence": meta_licence, "hdris": len(entries)}
    return entries, source


def _npm_entry(h: "npm_hdris.NpmHdri", stem: str, files: dict[str, bytes], licence_name: str) -> dict:
    from lenscope.shards.exr import decode_exr

    _, info = decode_exr(h.data, ["R", "G", "B"], label=h.module)
    original = npm_hdris.ORIGINALS.get(h.name)
    return {
        "id": "hdri_" + stem,
        "kind": "hdri",
        "name": stem,
        "title": h.name.capitalize(),
        "creator": original[1] if original else "Poly Haven",
        "licence": CC0,
        "licence_text": f"CC0-1.0 ({npm_hdris.NPM_SPEC} package.json; {licence_name} is its CC0 1.0 Universal text)",
        "source": f"npm:{npm_hdris.NPM_SPEC}/{h.module}",
        "original": h.original,
        "upstream": original[0] if original else None,
        "format": h.format,
        "media_type": h.media_type,
        "compression": info.compression.removesuffix("_COMPRESSION").lower(),
        "resolution": [info.shape[1], info.shape[0]],
        "channels": info.channels,
        "category": "world",
        "size_m": None,
        "files": [file_record(f"hdri/{n}", files[n]) for n in sorted(files)],
    }
