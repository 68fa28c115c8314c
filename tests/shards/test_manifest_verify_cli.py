"""Dataset manifest and fingerprint, full verification, the `lenscope shard` command and inspection."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest

from lenscope.atomic import dumps_json
from lenscope.cli import main
from lenscope.errors import IntegrityError
from lenscope.shards.exr import read_exr, write_exr
from lenscope.shards.manifest import build_manifest, fingerprint, open_dataset, write_manifest
from lenscope.shards.verify import check_covisibility, check_pose, verify_shard
from lenscope.shards.writer import write_shard


def test_manifest_and_fingerprint(shard_path, scene_root, tmp_path) -> None:
    d = tmp_path / "ds"
    d.mkdir()
    shutil.copyfile(shard_path, d / "s0.tar")
    write_shard([scene_root / "scene-c"], d / "s1.tar")
    manifest = build_manifest(sorted(d.glob("*.tar")), d)
    fp = write_manifest(d / "manifest.json", manifest)
    assert fp == hashlib.sha256((d / "manifest.json").read_bytes()).hexdigest() == fingerprint(manifest)
    ds = open_dataset(d / "manifest.json")
    assert ds.fingerprint == fp
    assert [(s["path"], s["scenes"]) for s in ds.shards] == [("s0.tar", 2), ("s1.tar", 1)]
    assert ds.shards[0]["sha256"] == hashlib.sha256(shard_path.read_bytes()).hexdigest()
    assert ds.shards[1]["bytes"] == (d / "s1.tar").stat().st_size
    readers = ds.readers(cache_bytes=1 << 20)
    assert [r.scenes() for r in readers] == [["scene-a", "scene-b"], ["scene-c"]]
    assert readers[0].cache is readers[1].cache  # one byte budget for the whole dataset
    readers[0].read("scene-a", [0], ("depth",))
    readers[1].read("scene-c", [0], ("depth",))
    assert len(readers[1].cache) == 2
    assert ds.verify_hashes() == []
    # any change of content changes the fingerprint
    write_shard([scene_root / "scene-b"], d / "s1.tar")
    assert fingerprint(build_manifest(sorted(d.glob("*.tar")), d)) != fp
    assert ds.verify_hashes() == [str(d / "s1.tar")]
    with pytest.raises(IntegrityError, match="bytes"):
        ds.readers()


def test_verify_accepts_a_good_shard(shard_path) -> None:
    assert verify_shard(shard_path) == []


def test_verify_finds_geometry_problems(scene_root, tmp_path) -> None:
    bad = tmp_path / "scene-bad"
    shutil.copytree(scene_root / "scene-a", bad)
    cov = np.load(bad / "covisibility.npy")
    cov[0, 1] = 0.2
    cov[1, 0] = 0.7
    np.save(bad / "covisibility.npy", cov)
    depth = read_exr(bad / "renders" / "0001" / "depth.exr")["Z"].copy()
    from PIL import Image

    with Image.open(bad / "renders" / "0001" / "mask.png") as im:
        mask = np.asarray(im) > 127
    depth[np.argwhere(mask)[0][0], np.argwhere(mask)[0][1]] = -1.0
    write_exr(bad / "renders" / "0001" / "depth.exr", {"Z": depth})
    poses = json.loads((bad / "poses.json").read_text())
    poses["poses"][2]["c2w"][0][0] *= 1.1
    (bad / "poses.json").write_text(dumps_json(poses))
    write_shard([bad], tmp_path / "bad.tar")
    text = "\n".join(str(p) for p in verify_shard(tmp_path / "bad.tar"))
    assert "not symmetric" in text
    assert "scene-bad.0001.depth.exr: depth not finite and > 0" in text
    assert "poses[2]: rotation not orthonormal" in text


def test_geometry_checks() -> None:
    assert check_pose(np.eye(4)) is None
    flip = np.diag([1.0, 1.0, -1.0, 1.0])
    assert "determinant" in check_pose(flip)
    assert check_covisibility(np.eye(3, dtype=np.float32), 3) is None
    assert "[0, 1]" in check_covisibility(np.full((2, 2), 1.5, np.float32), 2)
    assert "shape" in check_covisibility(np.eye(2, dtype=np.float32), 3)


def test_verify_finds_damage(shard_copy) -> None:
    index = json.loads(open(str(shard_copy) + ".index.json").read())
    e = next(x for x in index["members"] if x["name"] == "scene-a.0000.l1.rgb.exr")
    with open(shard_copy, "r+b") as f:
        f.seek(e["offset"] + 7)
        f.write(b"\xff")
    problems = verify_shard(shard_copy)
    assert len(problems) == 1 and "scene-a.0000.l1.rgb.exr" in str(problems[0])


def test_cli_write_ls_verify_inspect(scene_root, tmp_path, capsys) -> None:
    out = tmp_path / "shards"
    dirs = [str(scene_root / s) for s in ("scene-a", "scene-b", "scene-c")]
    assert main(["shard", "write", *dirs, "--out", str(out), "--scenes-per-shard", "2"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "manifest.json", "shard-000000.tar", "shard-000000.tar.index.json", "shard-000001.tar",
        "shard-000001.tar.index.json", "splits.json"]
    assert open_dataset(out / "manifest.json").manifest["totals"]["scenes"] == 3
    assert main(["shard", "ls", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fingerprint" in text and "scene-c  2 poses" in text
    assert main(["shard", "verify", str(out / "manifest.json")]) == 0
    png = tmp_path / "sheet.png"
    assert main(["shard", "inspect", str(out / "shard-000000.tar"), "--png", str(png), "--scene", "scene-b"]) == 0
    assert "scene-b" in capsys.readouterr().out
    import matplotlib.image

    img = matplotlib.image.imread(png)
    assert img.shape[0] > 500 and img.shape[1] > 1000 and img[..., :3].std() > 0.05
    # a damaged shard makes verify fail with exit code 1; bad input is a one-line error, exit 2
    with open(out / "shard-000001.tar", "r+b") as f:
        f.seek(4000)
        f.write(b"\x00\x01\x02")
    assert main(["shard", "verify", str(out)]) == 1
    assert main(["shard", "write", str(tmp_path / "nope"), "--out", str(out)]) == 2
    assert "nope" in capsys.readouterr().err
