"""The CC0 asset library: a fake Debian package built here (ar + data.tar.xz + sh3f zip) stands in for
Debian's sweethome3d-furniture, and a fake npm tarball (package/hdri/*.js data-URI modules) for
@pmndrs/assets, so these tests never need the network."""

from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lenscope.atomic import sha256_bytes, sha256_file
from lenscope.cli import main
from lenscope.errors import IntegrityError, UserError
from lenscope.generator.assets import AssetLibrary, default_library, npm_hdris, sources
from lenscope.generator.assets.convert import convex_hull_2d
from lenscope.generator.assets.fetch import fetch
from lenscope.generator.assets.sh3f_catalog import parse_licence, parse_properties
from lenscope.shards.exr import encode_exr, read_exr

ROOT = Path(__file__).resolve().parents[2]

# -- the fake catalog ---------------------------------------------------------------------------------
CC0_TXT = """------
Thank you for downloading "{title}" by {author}
Released under
Creative Commons Zero (Public Domain)
Downloaded from http://www.blendswap.com/blends/view/{n}
------
"""
CC0_HTML = ('<!DOCTYPE html><html><head><title>{n} - {title} - Downloaded from Blend Swap</title>'
            '<style>body {{color: #666;}}</style></head><body><h1><a href="http://www.blendswap.com/blends/view/{n}">'
            'Blend #{n}: {title}</a></h1><h4>Released under '
            '<a href="https://creativecommons.org/publicdomain/zero/1.0/">Creative Commons Zero 1.0</a></h4></body></html>')
BY_HTML = CC0_HTML.replace("publicdomain/zero/1.0/", "licenses/by/3.0/").replace("Creative Commons Zero 1.0",
                                                                                "Creative Commons Attribution 3.0")

# a prism in Sweet Home 3D's frame (Y up, +Z front, cm): 200 wide, 50 high at the back (z = 0) only,
# 100 deep; in the furniture frame its ridge must be at the back (y = -depth / 2)
PRISM_V = [(0, 0, 0), (200, 0, 0), (200, 0, 100), (0, 0, 100), (0, 50, 0), (200, 50, 0)]
PRISM_F = [(1, 3, 2), (1, 4, 3), (1, 2, 6), (1, 6, 5), (4, 5, 6), (4, 6, 3), (1, 5, 4), (2, 3, 6)]
PROPERTIES = r"""# fake catalog
id=Fake#Catalog
name=Fake
id#1=Blend Swap CC-0#prism
name#1=Prism \u00e9
category#1=Living room
model#1=/blendswap-cc-0/prism/prism.obj
width#1=100
depth#1=40
height#1=80
creator#1=Catalog Person
elevation#1=10
lightSourceX#1=50
lightSourceY#1=0
lightSourceZ#1=80

id#2=Blend Swap CC-0#lamp
name#2=Lamp
category#2=Lights
model#2=/blendswap-cc-0/lamp/lamp.obj
width#2=20
depth#2=60
height#2=50
modelRotation#2=1 0 0 0 0 1 0 -1 0
creator#2=Lamp Maker

id#3=Blend Swap CC-0#attributed
name#3=Attributed chair
category#3=Office
model#3=/blendswap-cc-0/attributed/attributed.obj
width#3=50
depth#3=50
height#3=90
creator#3=Someone

id#4=Blend Swap CC-0#unlicensed
name#4=Unlicensed stool
category#4=Office
model#4=/blendswap-cc-0/unlicensed/unlicensed.obj
width#4=40
depth#4=40
height#4=45
creator#4=Nobody

id#5=Blend Swap CC-0#evidenced
name#5=Evidenced stool
category#5=Office
model#5=/blendswap-cc-0/evidenced/evidenced.obj
width#5=40
depth#5=40
height#5=45
creator#5=Somebody
license#5=CC0 (Creative Commons Zero)
"""


def _obj(vertices, faces, mtl: str, groups: list[tuple[str, list]], uvs: bool) -> bytes:
    lines = [f"mtllib {mtl}"] + [f"v {x} {y} {z}" for x, y, z in vertices]
    if uvs:
        lines += [f"vt {(i % 2) * 1.0} {(i // 2 % 2) * 1.0}" for i in range(len(vertices))]
    for material, fs in groups:
        lines.append(f"usemtl {material}")
        lines += ["f " + " ".join(f"{i}/{i}" if uvs else str(i) for i in f) for f in fs]
    return ("\n".join(lines) + "\n").encode()


def _png() -> bytes:
    buf = io.BytesIO()
    rgb = np.array([[[200, 40, 40], [40, 200, 40]], [[40, 40, 200], [200, 200, 40]]], np.uint8)
    Image.fromarray(rgb).save(buf, "PNG")
    return buf.getvalue()


def _sh3f() -> bytes:
    box = [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1), (0, 2, 0), (1, 2, 0), (1, 2, 1), (0, 2, 1)]
    box_f = [(1, 2, 3), (1, 3, 4), (5, 7, 6), (5, 8, 7), (1, 5, 6), (1, 6, 2), (2, 6, 7), (2, 7, 3),
             (3, 7, 8), (3, 8, 4), (4, 8, 5), (4, 5, 1)]
    files = {
        "PluginFurnitureCatalog.properties": PROPERTIES.encode("latin-1"),
        "blendswap-cc-0/prism/prism.obj": _obj(PRISM_V, PRISM_F, "prism.mtl", [("Wood", PRISM_F)], uvs=True),
        "blendswap-cc-0/prism/prism.mtl": b"newmtl Wood\nKd 0.8 0.6 0.4\nd 1\nmap_Kd C:\\Users\\x\\wood.png\n",
        "blendswap-cc-0/prism/wood.png": _png(),
        "blendswap-cc-0/prism/BLENDSWAP_LICENSE.txt": CC0_TXT.format(title="Prism set", author="prismauthor",
                                                                     n=101).encode(),
        # Z-up in the file; the catalog's modelRotation turns it Y up
        "blendswap-cc-0/lamp/lamp.obj": _obj([(x * 2, y * 3, z * 5) for x, y, z in box], box_f, "lamp.mtl",
                                             [("Metal", box_f[:8]), ("Glass", box_f[8:])], uvs=False),
        "blendswap-cc-0/lamp/lamp.mtl": b"newmtl Metal\nKd 0.2 0.2 0.25\nd 1\nnewmtl Glass\nKd 0.9 0.9 1\nd 0.3\n",
        "blendswap-cc-0/lamp/202 - LICENSE.html": CC0_HTML.format(title="Lamp", n=202).encode(),
        "blendswap-cc-0/attributed/attributed.obj": _obj(box, box_f, "a.mtl", [("A", box_f)], uvs=False),
        "blendswap-cc-0/attributed/303 - LICENSE.html": BY_HTML.format(title="Chair", n=303).encode(),
        "blendswap-cc-0/unlicensed/unlicensed.obj": _obj(box, box_f, "u.mtl", [("U", box_f)], uvs=False),
        "blendswap-cc-0/evidenced/evidenced.obj": _obj(box, box_f, "e.mtl", [("E", box_f)], uvs=False),
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name in sorted(files):
            zf.writestr(zipfile.ZipInfo(name, (2020, 1, 1, 0, 0, 0)), files[name])
    return buf.getvalue()


def _tar_xz(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:xz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def _exr(compression: str, seed: int) -> bytes:
    """A small equirectangular HDR image (half-float RGB, 32 x 16) with a bright spot."""
    rgb = np.random.default_rng(seed).uniform(0.1, 1.0, (16, 32, 3)).astype(np.float32)
    rgb[4, 8] = 500.0
    return encode_exr({c: rgb[..., i].astype(np.float16) for i, c in enumerate("RGB")}, compression)


def _js(data: bytes, media: str, comment: str = "") -> bytes:
    """An ES module of @pmndrs/assets' shape: ``export default 'data:<media>;base64,...'``."""
    return (comment + f"export default 'data:{media};base64," + base64.b64encode(data).decode() + "'\n").encode()


def _npm_tgz(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, data in members.items():
            info = tarfile.TarInfo("package/" + name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


NPM_MEMBERS = {
    "package.json": json.dumps({"name": "@pmndrs/assets", "version": "1.7.0", "license": "CC0-1.0"}).encode(),
    "LICENSE": b"Creative Commons Legal Code\n\nCC0 1.0 Universal\n",
    "hdri/city.exr.js": _js(_exr("dwab", 1), "application/exr"),
    "hdri/sky.exr.js": _js(_exr("zip", 2), "application/exr", "// a comment line before the export\n"),
    "hdri/glow.hdr.js": _js(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 1\n\0\0\0\0", "image/vnd.radiance"),
    "hdri/city.exr.d.ts": b"declare const s: string\nexport default s\n",
    "fonts/inter.woff.js": _js(b"wOFF", "font/woff"),
}


def _ar(members: dict[str, bytes]) -> bytes:
    out = [b"!<arch>\n"]
    for name, data in members.items():
        out.append(f"{name + '/':<16}{0:<12}{0:<6}{0:<6}{100644:<8}{len(data):<10}`\n".encode())
        out.append(data + (b"\n" if len(data) % 2 else b""))
    return b"".join(out)


@pytest.fixture(scope="module")
def fake(tmp_path_factory) -> dict:
    """A fake .deb (its path and sha256) and a fake studio-light folder."""
    base = tmp_path_factory.mktemp("fake")
    data = _tar_xz({"./usr/share/doc/sweethome3d-furniture/copyright": b"public domain\n",
                    "./" + sources.SH3F_MEMBER: _sh3f()})
    deb = base / sources.DEB_FILE
    deb.write_bytes(_ar({"debian-binary": b"2.0\n", "control.tar.xz": _tar_xz({"./control": b"Package: x\n"}),
                         "data.tar.xz": data}))
    world = base / "world"
    world.mkdir()
    (world / "license.txt").write_text("All HDRIs are licensed as CC0.\n\nThese were created by Greg Zaal "
                                       "(Poly Haven https://polyhaven.com).\n- Alpha: https://polyhaven.com/a/alpha\n")
    (world / "alpha.exr").write_bytes(b"not really an exr, copied as bytes")
    (world / "beta.exr").write_bytes(b"neither is this one")
    tgz = base / npm_hdris.NPM_TARBALL
    tgz.write_bytes(_npm_tgz(NPM_MEMBERS))
    return {"deb": deb, "sha256": sha256_file(deb), "world": world, "tgz": tgz, "integrity": npm_hdris.integrity(tgz)}


def _fetch(root: Path, fake: dict, log: list | None = None, **kw):
    return fetch(root, deb=fake["deb"], deb_sha256=fake["sha256"], hdri_dir=fake["world"], npm_tgz=fake["tgz"],
                 npm_integrity=fake["integrity"], show=False, log=(log.append if log is not None else lambda m: None),
                 **kw)


@pytest.fixture(scope="module")
def library(tmp_path_factory, fake) -> Path:
    root = tmp_path_factory.mktemp("lib") / "assets"
    _fetch(root, fake)
    return root


def _snapshot(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "cache" not in p.relative_to(root).parts}


# -- parsing ---------------------------------------------------------------------------------------------
@pytest.mark.timeout(10)
def test_properties_parser_handles_escapes_continuations_and_separators() -> None:
    props = parse_properties("# c\n! c\na=1\nb : two words\nc\\ d=e\\u00e9\nlong=x\\\n   y\nempty\n")
    assert props == {"a": "1", "b": "two words", "c d": "e\u00e9", "long": "xy", "empty": ""}


@pytest.mark.timeout(10)
def test_licence_parser_reads_the_three_blend_swap_layouts() -> None:
    txt = parse_licence("BLENDSWAP_LICENSE.txt", CC0_TXT.format(title="Desk", author="Razi", n=7).encode())
    assert (txt.spdx, txt.title, txt.author) == ("CC0-1.0", "Desk", "Razi")
    assert txt.url == "http://www.blendswap.com/blends/view/7"
    new = parse_licence("8 - LICENSE.html", CC0_HTML.format(title="Table", n=8).encode())
    assert (new.spdx, new.name, new.title) == ("CC0-1.0", "Creative Commons Zero 1.0", "Table")
    old = parse_licence("Box - License.html", (
        "<html><head><title>Ammo Box by mahesh - 72801 - Creative Commons License</title></head><body>"
        "<p>This file has been released by <a href='u'>mahesh</a> under the following license:</p><h2>"
        "<a href='http://creativecommons.org/publicdomain/mark/1.0/'>Creative Commons Zero (Public Domain)</a></h2>"
        "<a href='http://www.blendswap.com/blends/view/72801'>x</a></body></html>").encode())
    assert (old.spdx, old.title, old.author) == ("CC0-1.0", "Ammo Box", "mahesh")
    by = parse_licence("9 - LICENSE.html", BY_HTML.format(title="Sofa", n=9).encode())
    assert by.spdx is None and by.name == "Creative Commons Attribution 3.0"


@pytest.mark.timeout(10)
def test_convex_hull_is_counter_clockwise_and_drops_inner_points() -> None:
    pts = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0.5], [1, 0], [0.5, 0.2]], dtype=float)
    hull = convex_hull_2d(pts)
    assert hull.tolist() == [[0, 0], [2, 0], [2, 1], [0, 1]]


@pytest.mark.timeout(20)
def test_deb_reader_finds_the_catalog_and_checks_the_pin(fake, tmp_path) -> None:
    with open(fake["deb"], "rb") as f:
        assert sorted(sources.ar_members(f)) == ["control.tar.xz", "data.tar.xz", "debian-binary"]
    out = sources.extract_member(fake["deb"], sources.SH3F_MEMBER, tmp_path / "x.sh3f")
    assert zipfile.is_zipfile(out)
    with pytest.raises(IntegrityError, match=str(fake["deb"])):
        sources.check_deb(sources.DebSource(fake["deb"], "0" * 64))


@pytest.mark.timeout(10)
def test_without_apt_get_the_error_describes_the_manual_download(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(sources.shutil, "which", lambda name: None)
    with pytest.raises(UserError) as err:
        sources.download_deb(tmp_path / "cache")
    msg = str(err.value)
    assert sources.DEB_PACKAGE in msg and sources.DEB_VERSION in msg and sources.DEB_SHA256 in msg
    assert str(tmp_path / "cache" / sources.DEB_FILE) in msg and "\n" not in msg


# -- fetch -----------------------------------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_ledger_lists_cc0_assets_with_their_files_and_sha256(library) -> None:
    ledger = json.loads((library / "ledger.json").read_text())
    by_id = {a["id"]: a for a in ledger["assets"]}
    assert sorted(by_id) == ["evidenced", "hdri_alpha", "hdri_beta", "hdri_pmndrs_city", "hdri_pmndrs_sky", "lamp",
                             "prism"]
    assert {a["licence"] for a in ledger["assets"]} == {"CC0-1.0"}
    prism = by_id["prism"]
    assert (prism["kind"], prism["title"], prism["creator"], prism["category"]) == (
        "furniture", "Prism set", "prismauthor", "Living room")
    assert prism["name"] == "Prism \u00e9" and prism["catalog_creator"] == "Catalog Person"
    assert prism["source"] == "http://www.blendswap.com/blends/view/101"
    assert prism["size_m"] == [1.0, 0.4, 0.8] and prism["elevation_m"] == 0.1
    assert prism["light_sources_m"] == [[0.0, -0.2, 0.8]]
    assert [f["path"] for f in prism["files"]] == [
        "furniture/prism/LICENSE.txt", "furniture/prism/mesh.npz", "furniture/prism/wood.png"]
    assert by_id["lamp"]["creator"] == "Lamp Maker"  # the HTML layout without an author: the catalog's
    assert by_id["hdri_alpha"]["source"] == "Poly Haven via Blender"
    assert by_id["hdri_alpha"]["original"] == "https://polyhaven.com/a/alpha"
    for a in ledger["assets"]:
        for f in a["files"]:
            data = (library / f["path"]).read_bytes()
            assert (sha256_bytes(data), len(data)) == (f["sha256"], f["bytes"]), f["path"]


@pytest.mark.timeout(30)
def test_models_without_a_cc0_licence_file_are_excluded(library) -> None:
    ledger = json.loads((library / "ledger.json").read_text())
    reasons = {e["id"]: e["reason"] for e in ledger["excluded"]}
    assert sorted(reasons) == ["attributed", "unlicensed"]
    assert "Attribution" in reasons["attributed"] and reasons["unlicensed"].startswith("no licence file")
    assert not (library / "furniture" / "attributed").exists()
    assert ledger["failed"] == []


@pytest.mark.timeout(30)
def test_meshes_are_rescaled_to_the_catalog_size_in_the_furniture_frame(library) -> None:
    lib = AssetLibrary.open(library)
    prism = lib.load_mesh("prism")
    np.testing.assert_allclose(prism.bounds, [[-0.5, -0.2, 0.0], [0.5, 0.2, 0.8]], atol=1e-6)
    v = prism.vertices
    assert np.all(np.abs(v[v[:, 2] > 0.79, 1] + 0.2) < 1e-6)  # the ridge (SH3D back, z = 0) is at -Y
    np.testing.assert_allclose(lib.entry("prism").record["scale"], [0.005, 0.004, 0.016], rtol=1e-6)
    (g,) = prism.groups
    assert g.uvs is not None and g.uvs.shape == (len(g.vertices), 2) and g.texture.name == "wood.png"
    assert g.texture.is_file() and g.texture_mean is not None and g.faces.dtype == np.int32
    assert prism.footprint.shape[1] == 2 and len(prism.footprint) == 4
    lamp = lib.load_mesh("lamp")
    np.testing.assert_allclose(lamp.bounds, [[-0.1, -0.3, 0.0], [0.1, 0.3, 0.5]], atol=1e-6)
    assert [(g.name, g.transparent, g.uvs is None) for g in lamp.groups] == [
        ("Glass", True, True), ("Metal", False, True)]
    assert lib.entry("lamp").record["anisotropy"] == pytest.approx(0.0, abs=1e-6)  # needs modelRotation
    assert lamp.faces.max() < len(lamp.vertices) and len(lamp.face_group) == len(lamp.faces) == 12


@pytest.mark.timeout(30)
def test_second_fetch_is_up_to_date_and_changes_nothing(library, fake) -> None:
    before = _snapshot(library)
    log: list[str] = []
    report = _fetch(library, fake, log)
    assert report.up_to_date and report.rebuilt == [] and log == []
    assert (report.furniture, report.hdris, report.npm_hdris) == (3, 4, 2)
    assert _snapshot(library) == before


@pytest.mark.timeout(30)
def test_fetch_is_deterministic(tmp_path, fake, library) -> None:
    _fetch(tmp_path / "again", fake)
    assert _snapshot(tmp_path / "again") == _snapshot(library)


@pytest.mark.timeout(30)
def test_corrupted_and_missing_files_are_named_and_rebuilt(tmp_path, fake, library) -> None:
    root = tmp_path / "assets"
    shutil.copytree(library, root)
    good = _snapshot(root)
    with open(root / "furniture/prism/mesh.npz", "r+b") as f:
        f.seek(100)
        f.write(b"corrupt")
    (root / "furniture/lamp/mesh.npz").unlink()
    (root / "hdri/beta.exr").unlink()
    shutil.rmtree(root / "cache")  # forces a fresh extraction from the .deb
    log: list[str] = []
    report = _fetch(root, fake, log)
    assert not report.up_to_date
    assert "furniture/prism/mesh.npz: sha256 mismatch, rebuilding" in log
    assert "furniture/lamp/mesh.npz: missing, rebuilding" in log
    assert "hdri/beta.exr: missing, rebuilding" in log
    assert report.rebuilt == ["furniture/lamp/mesh.npz", "furniture/prism/mesh.npz", "hdri/beta.exr"]
    assert _snapshot(root) == good


@pytest.mark.timeout(30)
def test_a_wrong_deb_sha256_is_an_error_naming_the_file(tmp_path, fake) -> None:
    with pytest.raises(IntegrityError, match=f"{fake['deb']}: sha256"):
        fetch(tmp_path / "a", deb=fake["deb"], deb_sha256="0" * 64, hdri_dir=fake["world"], show=False)


# -- library API and CLI ---------------------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_library_api(library, tmp_path, monkeypatch) -> None:
    lib = AssetLibrary.open(library)
    assert [e.id for e in lib.furniture()] == ["evidenced", "lamp", "prism"]
    assert [e.id for e in lib.furniture("living room")] == ["prism"]
    assert [e.id for e in lib.hdris()] == ["hdri_alpha", "hdri_beta", "hdri_pmndrs_city", "hdri_pmndrs_sky"]
    assert lib.hdri_path("hdri_alpha").read_bytes() == b"not really an exr, copied as bytes"
    assert lib.verify() == []
    with pytest.raises(UserError, match="hdri"):
        lib.load_mesh("hdri_alpha")
    with pytest.raises(UserError, match="nothing"):
        lib.entry("nothing")
    with pytest.raises(UserError, match="no asset library"):
        AssetLibrary.open(tmp_path / "none")
    monkeypatch.setenv("LENSCOPE_ASSETS", str(tmp_path / "none"))
    assert default_library() is None
    monkeypatch.setenv("LENSCOPE_ASSETS", str(library))
    assert len(default_library()) == 7


@pytest.mark.timeout(30)
def test_cli_ls_table_and_json(library, capsys) -> None:
    assert main(["assets", "ls", "--dir", str(library)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:4] == ["id", "kind", "category", "size"]
    assert "1.00 x 0.40 x 0.80" in out and "prismauthor" in out and out.rstrip().endswith("7 assets")
    assert main(["assets", "ls", "--json", "--dir", str(library)]) == 0
    entries = json.loads(capsys.readouterr().out)
    assert entries == json.loads((library / "ledger.json").read_text())["assets"]


@pytest.mark.timeout(60)
def test_cli_gallery_writes_a_png(library, tmp_path, capsys) -> None:
    out = tmp_path / "gallery.png"
    assert main(["assets", "gallery", "--dir", str(library), "--png", str(out), "--size", "48", "--quiet"]) == 0
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 100 and img.shape[1] > 100 and (img < 200).any(axis=-1).mean() > 0.01


@pytest.mark.timeout(30)
def test_cli_errors_are_one_line_exit_2(tmp_path, fake, capsys) -> None:
    assert main(["assets", "ls", "--dir", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lenscope assets: error: ") and "no asset library" in err and err.count("\n") == 1
    assert main(["assets", "gallery", "--dir", str(tmp_path / "missing"), "--png", str(tmp_path / "g.png")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["assets", "fetch", "--dir", str(tmp_path / "x"), "--deb", str(fake["deb"]), "--deb-sha256",
                 "0" * 64, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(fake["deb"]) in err and err.count("\n") == 1


@pytest.mark.timeout(30)
def test_cli_fetch_reports(tmp_path, fake, capsys, monkeypatch) -> None:
    monkeypatch.setattr(sources, "bpy_world_dir", lambda: fake["world"])
    args = ["assets", "fetch", "--dir", str(tmp_path / "lib"), "--deb", str(fake["deb"]), "--deb-sha256",
            fake["sha256"], "--npm-tgz", str(fake["tgz"]), "--npm-integrity", fake["integrity"], "--quiet"]
    assert main(args) == 0
    assert "3 CC0 furniture models, 4 HDRIs (2 from @pmndrs/assets)" in capsys.readouterr().out
    assert main(args) == 0
    assert "up to date" in capsys.readouterr().out


@pytest.mark.timeout(30)
def test_the_asset_package_never_imports_bpy() -> None:
    code = ("import sys, lenscope.generator.assets, lenscope.generator.assets.cli, lenscope.generator.assets.gallery;"
            "from lenscope.generator.assets import sources; sources.bpy_world_dir();"
            "assert 'bpy' not in sys.modules and 'trimesh' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


# -- the real library when installed, else the fake one ------------------------------------------------
@pytest.mark.timeout(120)
def test_installed_library_is_all_cc0_and_verifies(library) -> None:
    """Uses the real library (the default folder, as `lenscope assets fetch` writes it) when present,
    else the fake one: every entry CC0, every file's sha256 as ledgered, every mesh as big as its catalog
    entry."""
    from lenscope.generator.assets.fetch import default_dir

    real = default_dir()
    root, minimum = (real, 150) if (real / "ledger.json").is_file() else (library, 2)
    lib = AssetLibrary.open(root)
    furniture = lib.furniture()
    assert len(furniture) >= minimum
    assert {e.licence for e in lib.entries} == {"CC0-1.0"}
    assert all(e.source for e in lib.entries) and all(e.creator for e in lib.entries)
    assert lib.verify() == []
    ledger = json.loads((root / "ledger.json").read_text())
    ids = {e.id for e in lib.entries}
    assert ids.isdisjoint(e["id"] for e in ledger["excluded"])
    for e in furniture:
        evidence = e.record.get("licence_evidence", "")
        assert any(f.path.endswith(("LICENSE.txt", "LICENSE.html")) for f in e.files) or (
            evidence.startswith("PluginFurnitureCatalog.properties: ") and "CC0" in evidence.upper()), e.id
        bounds = lib.load_mesh(e.id).bounds.astype(np.float64)
        np.testing.assert_allclose(bounds[1] - bounds[0], e.size_m, atol=1e-5, err_msg=e.id)
        np.testing.assert_allclose(bounds[0, :2], -bounds[1, :2], atol=1e-5, err_msg=e.id)
        assert abs(bounds[0, 2]) < 1e-6, e.id


# -- the npm HDRIs and the licence evidence rule ---------------------------------------------------------
@pytest.mark.timeout(10)
def test_npm_modules_decode_to_the_bytes_they_carry() -> None:
    exr = _exr("dwab", 3)
    assert npm_hdris.decode_module(_js(exr, "application/exr").decode(), "x.js") == ("application/exr", exr)
    assert npm_hdris.decode_module(_js(b"abc", "image/jpeg", "// c\n").decode(), "y.js") == ("image/jpeg", b"abc")
    assert [npm_hdris.sniff_format(d) for d in (exr, b"#?RADIANCE\n", b"\xff\xd8\xff\xe0", b"GIF89a")] == [
        "exr", "hdr", "jpg", None]
    with pytest.raises(IntegrityError, match="x.js: not an `export default"):
        npm_hdris.decode_module("module.exports = 'data:application/exr;base64,AAAA'", "x.js")
    with pytest.raises(IntegrityError, match="z.js: bad base64"):
        npm_hdris.decode_module("export default 'data:application/exr;base64,AAA'", "z.js")


@pytest.mark.timeout(30)
def test_npm_hdris_are_ledgered_with_source_format_and_sha256(library, fake) -> None:
    ledger = json.loads((library / "ledger.json").read_text())
    assert ledger["sources"]["pmndrs-assets"] == {
        "package": "@pmndrs/assets", "version": "1.7.0", "integrity": fake["integrity"], "licence": "CC0-1.0",
        "tarball": "pmndrs-assets-1.7.0.tgz", "hdris": 2}
    by_id = {a["id"]: a for a in ledger["assets"]}
    city, sky = by_id["hdri_pmndrs_city"], by_id["hdri_pmndrs_sky"]
    assert (city["licence"], city["source"], city["format"], city["compression"], city["resolution"]) == (
        "CC0-1.0", "npm:@pmndrs/assets@1.7.0/hdri/city.exr.js", "exr", "dwab", [32, 16])
    assert (city["original"], city["upstream"]) == ("https://polyhaven.com/a/potsdamer_platz", "potsdamer_platz")
    assert (sky["compression"], sky["original"], sky["creator"]) == ("zip", None, "Poly Haven")
    assert [f["path"] for f in city["files"]] == ["hdri/pmndrs_LICENSE.txt", "hdri/pmndrs_city.exr"]
    decoded = base64.b64decode(NPM_MEMBERS["hdri/city.exr.js"].decode().split(",", 1)[1].rstrip("'\n"))
    assert (library / "hdri/pmndrs_city.exr").read_bytes() == decoded
    assert read_exr(library / "hdri/pmndrs_city.exr")["R"].shape == (16, 32)
    assert (library / "hdri/pmndrs_LICENSE.txt").read_bytes() == NPM_MEMBERS["LICENSE"]
    assert "hdri_pmndrs_glow" not in by_id  # a Radiance .hdr module: only EXR enters the library
    assert AssetLibrary.open(library).hdri_path("hdri_pmndrs_sky") == library / "hdri/pmndrs_sky.exr"


@pytest.mark.timeout(30)
def test_a_model_without_licence_file_enters_only_with_a_cc0_statement_of_its_own(library) -> None:
    ledger = json.loads((library / "ledger.json").read_text())
    by_id = {a["id"]: a for a in ledger["assets"]}
    ev = by_id["evidenced"]
    assert ev["licence_evidence"] == "PluginFurnitureCatalog.properties: license#5=CC0 (Creative Commons Zero)"
    assert (ev["licence"], ev["creator"], ev["source"]) == ("CC0-1.0", "Somebody",
                                                             "PluginFurnitureCatalog.properties: Blend Swap CC-0#evidenced")
    assert [f["path"] for f in ev["files"]] == ["furniture/evidenced/mesh.npz"]  # no licence file to copy
    assert "licence_evidence" not in by_id["prism"]
    assert "unlicensed" in {e["id"] for e in ledger["excluded"]}  # its entry states no licence: still out


@pytest.mark.timeout(10)
def test_licence_evidence_reads_only_the_models_own_licence_fields() -> None:
    from lenscope.generator.assets.sh3f_catalog import catalog_models, licence_evidence

    base = "id#1=C#a\nmodel#1=/a/a.obj\nwidth#1=1\ndepth#1=1\nheight#1=1\ncreator#1=CC0 fan\n"
    def evidence(extra: str) -> str | None:
        (m,) = catalog_models(parse_properties("license=CC0\n" + base + extra))
        return licence_evidence(m)
    assert evidence("") is None  # the catalog-wide license and the creator are not the model's licence
    assert evidence("license#1=Public domain\n") is None
    assert evidence("information#1=Released under Creative Commons Zero\n") == (
        "PluginFurnitureCatalog.properties: information#1=Released under Creative Commons Zero")
    assert evidence("license#1=CC-BY 3.0\n") is None


@pytest.mark.timeout(30)
def test_a_wrong_npm_integrity_is_an_error_naming_the_tarball(tmp_path, fake, capsys) -> None:
    with pytest.raises(IntegrityError, match=f"{fake['tgz']}: integrity sha512-"):
        fetch(tmp_path / "a", deb=fake["deb"], deb_sha256=fake["sha256"], hdri_dir=fake["world"],
              npm_tgz=fake["tgz"], npm_integrity="sha512-AAAA", show=False, log=lambda m: None)


@pytest.mark.timeout(60)
def test_without_npm_the_library_is_built_without_its_hdris(tmp_path, fake, monkeypatch, capsys) -> None:
    monkeypatch.setattr(npm_hdris.shutil, "which", lambda name: None)
    root = tmp_path / "lib"
    log: list[str] = []
    common = {"deb": fake["deb"], "deb_sha256": fake["sha256"], "hdri_dir": fake["world"], "show": False}
    report = fetch(root, log=log.append, **common)
    assert (report.furniture, report.hdris, report.npm_hdris) == (3, 2, 0)
    assert any(m.startswith("npm is not available") and npm_hdris.NPM_TARBALL in m for m in log)
    log.clear()
    again = fetch(root, log=log.append, **common)
    assert again.up_to_date and log == ["npm is not available: the HDRIs of @pmndrs/assets@1.7.0 are left out "
                                        "(install npm and rerun)"]
    with pytest.raises(UserError, match="npm is not available"):
        fetch(root, strict=True, log=lambda m: None, **common)
    args = ["assets", "fetch", "--dir", str(root), "--deb", str(fake["deb"]), "--deb-sha256", fake["sha256"], "--quiet"]
    monkeypatch.setattr(sources, "bpy_world_dir", lambda: fake["world"])
    assert main(args) == 0 and "up to date" in capsys.readouterr().out
    assert main(args + ["--strict"]) == 2 and capsys.readouterr().err.count("\n") == 1


@pytest.mark.timeout(60)
def test_an_older_ledger_is_brought_up_to_date_without_reconverting(tmp_path, fake, library) -> None:
    root = tmp_path / "lib"
    _fetch(root, fake, npm=False)
    ledger = json.loads((root / "ledger.json").read_text())
    assert "pmndrs-assets" not in ledger["sources"]
    ledger["selection"] = 1
    (root / "ledger.json").write_text(json.dumps(ledger))
    log: list[str] = []
    report = _fetch(root, fake, log)
    assert not report.up_to_date and report.npm_hdris == 2
    assert any("selection rule 1" in m for m in log) and any("no HDRIs of @pmndrs/assets" in m for m in log)
    assert not any(r.startswith("furniture/") for r in report.rebuilt)  # furniture kept as it was
    assert _snapshot(root) == _snapshot(library)


@pytest.mark.timeout(30)
def test_cli_ls_excluded_lists_the_reasons(library, capsys) -> None:
    assert main(["assets", "ls", "--excluded", "--dir", str(library)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "2 catalog models excluded"
    assert any(ln.startswith("unlicensed") and "no licence file" in ln for ln in lines)
