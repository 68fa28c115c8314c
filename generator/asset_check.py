"""Does a scene's catalog furniture still exist, byte for byte, in an asset library?

A scene spec names each catalog object's asset and the sha256 of its ``mesh.npz`` (and, in its
``asset`` materials, the sha256 of each image); :func:`check_assets` compares those with the
library's ledger and with the files on disk, so that ``lenscope verify`` can name what went missing
or changed before it regenerates anything.
"""

from __future__ import annotations

from pathlib import Path

from lenscope.atomic import sha256_file


def check_assets(spec: dict, library) -> list[str]:
    """One line per catalog object of ``spec`` (a scene.json dict) whose asset is missing from
    ``library`` (an AssetLibrary, or None for none installed) or whose ``mesh.npz`` or images differ
    from what the spec recorded; [] when every catalog object checks out (or there is none)."""
    objects = [ob for ob in spec.get("objects", []) if "asset" in ob]
    if library is None:
        return [f"{_name(ob)}: asset {ob['asset']!r} missing (no asset library installed; lenscope assets fetch)"
                for ob in objects]
    images = _images_by_material(spec)
    hashes: dict[Path, str | None] = {}
    problems = []
    for ob in objects:
        problem = _mesh_problem(ob, library, hashes)
        if problem is None:
            problem = _image_problem(ob, library, images, hashes)
        if problem is not None:
            problems.append(f"{_name(ob)}: {problem}")
    return problems


def _name(ob: dict) -> str:
    return f"object {ob['id']} ({ob.get('category', '?')})"


def _file_sha(path: Path, hashes: dict[Path, str | None]) -> str | None:
    """sha256 of a file, None when it is missing (hashed once per check)."""
    if path not in hashes:
        hashes[path] = sha256_file(path) if path.is_file() else None
    return hashes[path]


def _mesh_problem(ob: dict, library, hashes: dict[Path, str | None]) -> str | None:
    asset, want = ob["asset"], ob.get("asset_sha256")
    entry = next((e for e in library.furniture() if e.id == asset), None)
    if entry is None:
        return f"asset {asset!r} missing from the asset library {library.root}"
    ledger = next((f for f in entry.files if f.path.endswith("/mesh.npz")), None)
    if ledger is None or ledger.sha256 != want:
        got = "none" if ledger is None else ledger.sha256[:12] + "..."
        return f"asset {asset!r}: the ledger's mesh.npz sha256 is {got}, the scene's {str(want)[:12]}..."
    got = _file_sha(library.path(ledger), hashes)
    if got is None:
        return f"asset {asset!r}: {library.path(ledger)} missing (lenscope assets fetch)"
    if got != want:
        return f"asset {asset!r}: {library.path(ledger)} sha256 {got[:12]}... differs from the scene's {want[:12]}..."
    return None


def _images_by_material(spec: dict) -> dict[int, dict]:
    """Material id -> its ``asset_image`` texture record (catalog images only)."""
    out = {}
    for m in spec.get("materials", []):
        tex = m.get("texture")
        if isinstance(tex, dict) and tex.get("kind") == "asset_image":
            out[int(m["id"])] = tex
    return out


def _image_problem(ob: dict, library, images: dict[int, dict], hashes: dict[Path, str | None]) -> str | None:
    for mid in sorted(set(ob.get("materials", {}).values())):
        tex = images.get(int(mid))
        if tex is None:
            continue
        got = _file_sha(library.root / tex["path"], hashes)
        if got is None:
            return f"asset {ob['asset']!r}: image {tex['path']} missing from the asset library {library.root}"
        if got != tex.get("sha256"):
            return f"asset {ob['asset']!r}: image {tex['path']} sha256 {got[:12]}... differs from the scene's"
    return None
