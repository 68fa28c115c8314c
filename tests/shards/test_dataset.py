"""Naming data: every form of a `shards` entry, locally and over HTTP, one content fingerprint, splits."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from lenscope.errors import UserError
from lenscope.shards import dataset as dsm
from lenscope.shards.dataset import resolve, split_counts, split_scenes, write_dataset_index
from lenscope.shards.writer import write_shard

from http_range import serve

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def folder(scene_root, tmp_path_factory) -> Path:
    """A dataset folder of three one-scene shards with manifest.json and splits.json."""
    d = tmp_path_factory.mktemp("dataset") / "shards"
    d.mkdir()
    for name in ("scene-a", "scene-b", "scene-c"):
        write_shard([scene_root / name], d / f"{name}.tar")
    write_dataset_index(d)
    return d


def _keys(data) -> list[str]:
    return [s for _, s in data.scenes]


def test_every_local_form_gives_the_same_data(folder, tmp_path):
    bare = tmp_path / "bare"  # the same shards without manifest.json: every *.tar is read
    bare.mkdir()
    for t in folder.glob("*.tar"):
        shutil.copyfile(t, bare / t.name)
    forms = {
        "folder": [str(folder)],
        "folder/": [str(folder) + "/"],
        "manifest": [str(folder / "manifest.json")],
        "bare folder": [str(bare)],
        "glob": [str(folder / "scene-*.tar")],
        "files": sorted(str(t) for t in folder.glob("*.tar")),
        "files reversed": sorted((str(t) for t in folder.glob("*.tar")), reverse=True),
        "file url": [f"file://{folder}"],
        "twice": [str(folder), str(folder / "scene-a.tar")],  # a shard named twice is read once
    }
    got = {name: resolve(entries) for name, entries in forms.items()}
    ref = got["folder"]
    assert sorted(_keys(ref)) == ["scene-a", "scene-b", "scene-c"]
    for name, data in got.items():
        assert data.fingerprint == ref.fingerprint, name
        assert _keys(data) == _keys(ref), name
        assert len(data.readers) == 3, name


def test_every_form_over_http_gives_the_local_fingerprint(folder):
    local = resolve(str(folder))
    with serve(folder.parent) as (base, handler):
        url = f"{base}/{folder.name}"
        for entries in ([url], [url + "/manifest.json"], [url + "/scene-*.tar"], [url + "/scene-b.tar", url]):
            data = resolve(entries)
            assert data.fingerprint == local.fingerprint, entries
            assert _keys(data) == _keys(local), entries
        assert handler.ranges  # shards are read by byte ranges


def test_the_fingerprint_follows_the_content(folder, scene_root, tmp_path):
    ref = resolve(str(folder))
    other = tmp_path / "other"
    shutil.copytree(folder, other)
    assert resolve(str(other)).fingerprint == ref.fingerprint  # the address does not count
    write_shard([scene_root / "scene-a", scene_root / "scene-b"], other / "scene-a.tar")  # new content
    (other / "manifest.json").unlink()
    assert resolve(str(other)).fingerprint != ref.fingerprint
    assert resolve(str(folder), split="train").fingerprint != ref.fingerprint  # so does the selection


def test_splits_are_a_seeded_function_of_the_scene_list():
    keys = [f"scene-{i}" for i in range(499)]
    s = split_scenes(keys)
    assert tuple(len(s[k]) for k in ("train", "val", "test")) == (469, 15, 15)  # the paper's split
    assert split_scenes(list(reversed(keys))) == s  # independent of the order
    assert split_scenes(keys, seed=1) != s
    assert set(s["train"]) | set(s["val"]) | set(s["test"]) == set(keys)
    assert not set(s["train"]) & set(s["test"]) and not set(s["val"]) & set(s["test"])
    assert split_counts(3) == (1, 1, 1) and split_counts(2) == (2, 0, 0) and split_counts(1) == (1, 0, 0)
    # adding scenes keeps the earlier test scenes in test while the count stays
    assert set(split_scenes(keys[:480])["test"]) & set(s["test"])


def test_a_config_picks_a_split(folder, tmp_path):
    doc = json.loads((folder / "splits.json").read_text())
    assert doc["counts"] == {"train": 1, "val": 1, "test": 1}
    for split in ("train", "val", "test"):
        assert _keys(resolve(str(folder), split=split)) == doc["splits"][split]
    # without splits.json the split is computed the same way
    assert _keys(resolve(sorted(str(t) for t in folder.glob("*.tar")), split="test")) == doc["splits"]["test"]
    # an edited splits.json is honoured
    edited = tmp_path / "edited"
    shutil.copytree(folder, edited)
    doc["splits"] = {"train": ["scene-a", "scene-b"], "val": [], "test": ["scene-c"]}
    (edited / "splits.json").write_text(json.dumps(doc))
    # in the dataset's scene order (shards sorted by index digest), not the list's
    assert _keys(resolve(str(edited), split="train")) == [k for k in _keys(resolve(str(edited))) if k != "scene-c"]
    with pytest.raises(UserError, match="'val' split"):
        resolve(str(edited), split="val")


def test_reindexing_reuses_unchanged_entries(folder, tmp_path, monkeypatch):
    d = tmp_path / "d"
    shutil.copytree(folder, d)
    before = (d / "manifest.json").read_bytes()
    calls = []
    import lenscope.shards.manifest as manifest

    real = manifest.sha256_file
    monkeypatch.setattr(manifest, "sha256_file", lambda p: calls.append(p) or real(p))
    write_dataset_index(d)
    assert calls == [] and (d / "manifest.json").read_bytes() == before
    shutil.copyfile(d / "scene-a.tar", d / "scene-z.tar")
    write_dataset_index(d)
    assert [Path(c).name for c in calls] == ["scene-z.tar"]


@pytest.mark.parametrize("make, message", [
    (lambda t: t / "missing", "no such shard, manifest or dataset folder"),
    (lambda t: t / "missing.tar", "no such shard"),
    (lambda t: t / "missing.json", "no such manifest"),
    (lambda t: (t / "empty").mkdir() or t / "empty", "holds no manifest.json and no"),
    (lambda t: (t / "dir.tar").mkdir() or t / "dir.tar", "is a folder, not a shard file"),
    (lambda t: (t / "notes.txt").write_text("x") and t / "notes.txt", "not a shard"),
    (lambda t: (t / "bad.json").write_text("{") and t / "bad.json", "not valid JSON"),
    (lambda t: (t / "list.json").write_text("[]") and t / "list.json", "not a lenscope.dataset manifest"),
    (lambda t: (t / "junk.tar").write_bytes(b"x" * 10) and t / "junk.tar", "junk.tar"),
    (lambda t: str(t / "nothing-*.tar"), "matches nothing"),
    (lambda t: "http://127.0.0.1:9/x.tar", "127.0.0.1:9"),
    (lambda t: "http://127.0.0.1:9/ds", "127.0.0.1:9"),
])
def test_bad_entries_are_named(tmp_path, make, message):
    entry = str(make(tmp_path))
    with pytest.raises(UserError, match=message.replace("(", r"\(")):
        resolve([entry])


def test_a_split_name_is_checked(folder):
    with pytest.raises(UserError, match="split"):
        resolve(str(folder), split="holdout")
    with pytest.raises(UserError, match="at least one"):
        resolve([])
    assert dsm.SPLITS == ("train", "val", "test")
