"""Naming data: what a user writes in ``[data] shards`` (or on a command line) -> one set of shards.

An entry is any of, locally or as an fsspec URL (``file://``, ``http(s)://``, ``s3://`` ...):

- a shard file (``*.tar``);
- a dataset manifest (``*.json``, :mod:`lenscope.shards.manifest`);
- a dataset folder: its ``manifest.json`` when it has one, otherwise every ``*.tar`` in it;
- a glob (``out/shards/scene-1*.tar``, ``runs/*/shards``) whose matches are any of the above.

:func:`resolve` turns a list of entries into a :class:`ResolvedData`: the shards' readers (one shared
decoded-array cache), the selected scenes and the dataset fingerprint. The fingerprint comes from the
content only: the shards' index digests (which cover every member's checksum) and the selected scene
keys, so the same shards named by a folder, a manifest, a glob, a list or a URL give the same
fingerprint, the same scene order and so the same training stream.

Splits: :func:`split_scenes` is a seeded function of the scene list (a scene's split depends on a
hash of the split seed and its key only). A dataset folder may carry ``splits.json``
(:func:`write_dataset_index` writes it beside ``manifest.json``); when the resolved entries found
one, its lists are used, otherwise the split is computed from the scene keys.
"""

from __future__ import annotations

import hashlib
import json
import os
import posixpath
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import fsspec

from lenscope.atomic import dumps_json, write_text
from lenscope.errors import IntegrityError, UserError
from lenscope.shards import format as fmt
from lenscope.shards.manifest import MANIFEST_NAME, build_manifest, open_dataset, read_json_object, write_manifest

SPLITS_NAME = "splits.json"
SPLITS_FORMAT = "lenscope.splits"
SPLITS_VERSION = 1
SPLITS = ("train", "val", "test")
#: the paper's split of its 499 scenes: 469 / 15 / 15
PAPER_SPLIT = (469, 15, 15)
#: seed of the default split
SPLIT_SEED = 0
_GLOB_CHARS = "*?["


@dataclass(frozen=True)
class ResolvedData:
    """Shards and scenes named by a list of entries (see the module docstring)."""

    readers: tuple  #: one ShardReader per distinct shard, in canonical (content) order
    scenes: tuple[tuple[int, str], ...]  #: selected (reader position, scene key), in reader order
    fingerprint: str  #: sha256 (hex) of the shards' index digests and the selected scene keys
    split: str  #: "all", "train", "val" or "test"

    @property
    def urls(self) -> list[str]:
        """The shards' paths or URLs, in canonical order."""
        return [r.url for r in self.readers]


def split_counts(n: int, paper: tuple[int, int, int] = PAPER_SPLIT) -> tuple[int, int, int]:
    """(train, val, test) sizes for ``n`` scenes: the paper's 469/15/15 shares, rounded, with at
    least one validation and one test scene once there are three scenes."""
    total = sum(paper)
    n_val = round(n * paper[1] / total)
    n_test = round(n * paper[2] / total)
    if n >= 3:
        n_val, n_test = max(n_val, 1), max(n_test, 1)
    else:
        n_val = n_test = 0
    return n - n_val - n_test, n_val, n_test


def split_scenes(keys: Sequence[str], seed: int = SPLIT_SEED) -> dict[str, list[str]]:
    """Train/val/test lists of the scene ``keys``: scenes ordered by sha256(seed, key); the first
    go to test, the next to val, the rest to train (each list sorted). Independent of the order of
    ``keys``, of PYTHONHASHSEED and of the machine."""
    uniq = sorted(set(keys))
    _, n_val, n_test = split_counts(len(uniq))
    ranked = sorted(uniq, key=lambda k: hashlib.sha256(f"{int(seed)}\0{k}".encode()).hexdigest())
    return {"train": sorted(ranked[n_test + n_val:]), "val": sorted(ranked[n_test:n_test + n_val]),
            "test": sorted(ranked[:n_test])}


def content_fingerprint(selected: Sequence[tuple[str, str]]) -> str:
    """The dataset fingerprint of (shard index digest, scene key) pairs: sha256 of them, sorted."""
    h = hashlib.sha256(b"lenscope.data/1\n")
    for digest, key in sorted(selected):
        h.update(f"{digest} {key}\n".encode())
    return h.hexdigest()


# ------------------------------------------------------------------------------------------ entries
def _is_url(entry: str) -> bool:
    return "://" in entry


def _join(base: str, name: str) -> str:
    return posixpath.join(base.rstrip("/"), name) if _is_url(base) else os.path.join(base, name)


def _exists(fs, path: str) -> bool:
    """Whether ``path`` exists on ``fs``; a server that does not answer is a UserError, not a miss."""
    from lenscope.cli_checks import connection_failed, failure_reason

    try:
        fs.info(path)
        return True
    except FileNotFoundError as exc:
        if connection_failed(exc):
            raise UserError(f"{fs.unstrip_protocol(path)}: cannot connect ({failure_reason(exc)})") from None
        return False


def expand(entry: str) -> list[tuple[str, str]]:
    """``entry`` -> [(kind, path-or-URL)] with kind "shard" or "manifest", without opening a shard
    (what ``lenscope shard verify`` needs for damaged ones); UserError naming the entry."""
    fs, path = fsspec.core.url_to_fs(entry)
    local = not _is_url(entry)
    if any(c in entry for c in _GLOB_CHARS):
        matches = sorted(fs.glob(path))
        if not matches:
            raise UserError(f"{entry}: the pattern matches nothing")
        out = []
        for m in matches:
            out += expand(m if local else fs.unstrip_protocol(m))
        return out
    for suffix, kind in ((".json", "manifest"), (".tar", "shard")):
        if entry.endswith(suffix):
            if local and os.path.isdir(entry):
                raise UserError(f"{entry}: is a folder, not a {kind} file")
            if not _exists(fs, path):
                raise UserError(f"{entry}: no such {kind}")
            return [(kind, entry)]
    if local and os.path.isfile(entry):
        raise UserError(f"{entry}: not a shard (.tar), a manifest (.json) or a dataset folder")
    manifest = _join(entry, MANIFEST_NAME)
    if _exists(fs, fsspec.core.url_to_fs(manifest)[1]):
        return [("manifest", manifest)]
    if local and not os.path.isdir(entry):
        raise UserError(f"{entry}: no such shard, manifest or dataset folder")
    try:
        tars = sorted(p for p in fs.glob(path.rstrip("/") + "/*.tar"))
    except FileNotFoundError:
        tars = []
    if not tars:
        if local:
            raise UserError(f"{entry}: the folder holds no manifest.json and no *.tar shard")
        raise UserError(f"{entry}: no manifest.json and no *.tar shard found there")
    return [("shard", t if local else fs.unstrip_protocol(t)) for t in tars]


def read_splits(url: str) -> dict[str, list[str]]:
    """The split lists of a ``splits.json``; IntegrityError naming the file when it is malformed."""
    doc = read_json_object(url, "split file")
    splits = doc.get("splits")
    if doc.get("format") != SPLITS_FORMAT or not isinstance(splits, dict) or \
            any(not isinstance(splits.get(s), list) for s in SPLITS):
        raise IntegrityError(f"{url}: not a {SPLITS_FORMAT} file with train, val and test lists")
    return {s: [str(k) for k in splits[s]] for s in SPLITS}


def resolve(entries: str | os.PathLike | Sequence[str | os.PathLike], split: str = "all",
            cache_bytes: int | None = None, **reader_kwargs) -> ResolvedData:
    """Resolve ``entries`` (see the module docstring) into readers, selected scenes and fingerprint.

    ``split`` selects "train", "val" or "test" scenes ("all": every scene). A shard named twice (by
    any addresses) is read once. Raises :class:`UserError` naming the entry for anything that cannot
    be read (a missing file, an empty folder, a URL that does not answer, a malformed manifest).
    """
    from lenscope.shards.reader import CACHE_BYTES, LRUCache, ShardReader

    if split not in ("all", *SPLITS):
        raise UserError(f"split: must be 'all', 'train', 'val' or 'test', got {split!r}")
    items = [entries] if isinstance(entries, (str, os.PathLike)) else list(entries)
    if not items:
        raise UserError("shards: name at least one shard, dataset folder, manifest or glob")
    cache = LRUCache(CACHE_BYTES if cache_bytes is None else cache_bytes)
    by_digest: dict[str, ShardReader] = {}
    split_lists: dict[str, set[str]] | None = None
    for item in items:
        entry = os.fspath(item)
        try:
            for kind, url in expand(entry):
                if kind == "manifest":
                    ds = open_dataset(url)
                    readers = ds.readers(cache=cache, **reader_kwargs)
                    splits_url = _join(posixpath.dirname(url) if _is_url(url) else os.path.dirname(url),
                                       SPLITS_NAME)
                    fs, sp = fsspec.core.url_to_fs(splits_url)
                    if _exists(fs, sp):
                        found = read_splits(splits_url)
                        split_lists = split_lists or {s: set() for s in SPLITS}
                        for s in SPLITS:
                            split_lists[s].update(found[s])
                else:
                    readers = [ShardReader(url, cache=cache, **reader_kwargs)]
                for r in readers:
                    by_digest.setdefault(fmt.index_digest(r.index), r)
        except UserError:
            raise
        except (OSError, ValueError) as exc:  # an unreachable URL, a refused connection, a broken file
            raise UserError(f"{entry}: cannot be read: {exc}") from None
    digests = sorted(by_digest)
    readers = tuple(by_digest[d] for d in digests)
    every = [(i, s) for i, r in enumerate(readers) for s in r.scenes()]
    if split == "all":
        keep = every
    else:
        lists = split_lists if split_lists is not None else \
            {k: set(v) for k, v in split_scenes([s for _, s in every]).items()}
        keep = [(i, s) for i, s in every if s in lists[split]]
    if not keep:
        raise UserError(f"shards: the {split!r} split of {', '.join(map(os.fspath, items))} holds no scene")
    fp = content_fingerprint([(digests[i], s) for i, s in keep])
    return ResolvedData(readers=readers, scenes=tuple(keep), fingerprint=fp, split=split)


# ------------------------------------------------------------------------------- dataset folders
def write_dataset_index(folder: str | os.PathLike, known: dict[str, str] | None = None,
                        seed: int = SPLIT_SEED) -> tuple[Path, Path]:
    """Write ``manifest.json`` (every ``*.tar`` of ``folder``) and ``splits.json`` (train/val/test
    lists of its scenes by :func:`split_scenes`) atomically; returns their paths.

    ``known`` maps a shard path to a sha256 already computed; otherwise an entry of the folder's
    previous manifest is reused when the shard's size and index digest are unchanged, so that
    re-indexing a large folder reads only the indexes of the shards that did not change.
    """
    from lenscope.shards.reader import ShardReader

    folder = Path(folder)
    shards = sorted(folder.glob("*.tar"))
    if not shards:
        raise UserError(f"{folder}: the folder holds no *.tar shard")
    known = dict(known or {})
    previous = folder / MANIFEST_NAME
    if previous.is_file():
        try:
            old = {e["path"]: e for e in json.loads(previous.read_text())["shards"]}
        except (ValueError, KeyError, TypeError):
            old = {}
        for p in shards:
            e = old.get(p.name)
            if e and str(p) not in known and e.get("bytes") == p.stat().st_size and "index_digest" in e:
                if fmt.index_digest(ShardReader(p, cache_bytes=0).index) == e["index_digest"]:
                    known[str(p)] = e["sha256"]
    manifest = build_manifest(shards, folder, known)
    keys = [k for e in manifest["shards"] for k in e["scene_keys"]]
    splits = split_scenes(keys, seed)
    doc = {"format": SPLITS_FORMAT, "version": SPLITS_VERSION, "seed": int(seed),
           "counts": {s: len(splits[s]) for s in SPLITS}, "splits": splits}
    write_manifest(previous, manifest)
    write_text(folder / SPLITS_NAME, dumps_json(doc))
    return previous, folder / SPLITS_NAME
