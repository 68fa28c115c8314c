"""The dataset manifest: every shard with its sha256, byte size and scenes; and the dataset fingerprint.

The manifest is canonical JSON (``lenscope.atomic.dumps_json``); the fingerprint is the sha256 of those
bytes, so it changes with any shard's content, name or order. The trainer stores it in checkpoints.
"""

from __future__ import annotations

import json
import os
import posixpath
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import fsspec

from lenscope.atomic import dumps_json, sha256_bytes, sha256_file, write_text
from lenscope.errors import IntegrityError, UserError
from lenscope.shards import format as fmt

MANIFEST_FORMAT = "lenscope.dataset"
MANIFEST_VERSION = 1
MANIFEST_NAME = "manifest.json"


def shard_entry(path: str | os.PathLike, root: str | os.PathLike, sha256: str | None = None) -> dict:
    """The manifest entry of one local shard (its path relative to ``root``, posix separators)."""
    from lenscope.shards.reader import ShardReader

    path = Path(path)
    reader = ShardReader(path, cache_bytes=0)
    return {
        "path": Path(os.path.relpath(path, root)).as_posix(),
        "sha256": sha256 or sha256_file(path),
        "bytes": path.stat().st_size,
        "scenes": len(reader.index["scenes"]),
        "scene_keys": list(reader.index["scenes"]),
        "format_version": reader.index["version"],
        "index_digest": fmt.index_digest(reader.index),
    }


def build_manifest(shard_paths: Sequence[str | os.PathLike], root: str | os.PathLike,
                   known: dict[str, str] | None = None) -> dict:
    """The manifest of local shards, sorted by relative path. ``known`` maps a shard path to a sha256
    already computed (by the writer) so that it is not read again."""
    known = {str(Path(k).resolve()): v for k, v in (known or {}).items()}
    entries = [shard_entry(p, root, known.get(str(Path(p).resolve()))) for p in shard_paths]
    entries.sort(key=lambda e: e["path"])
    return {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "shard_format_version": fmt.VERSION,
        "shards": entries,
        "totals": {"shards": len(entries), "scenes": sum(e["scenes"] for e in entries),
                   "bytes": sum(e["bytes"] for e in entries)},
    }


def fingerprint(manifest: dict) -> str:
    """The dataset fingerprint: sha256 (hex) of the manifest's canonical JSON."""
    return sha256_bytes(dumps_json(manifest).encode("utf-8"))


def write_manifest(path: str | os.PathLike, manifest: dict) -> str:
    """Write the manifest atomically; returns the fingerprint."""
    write_text(path, dumps_json(manifest))
    return fingerprint(manifest)


@dataclass(frozen=True)
class Dataset:
    """A set of shards named by a manifest (local path or fsspec URL)."""

    manifest_url: str
    manifest: dict
    fingerprint: str

    @property
    def shards(self) -> list[dict]:
        """Manifest entries, each with an added ``url`` (the shard's path or URL)."""
        base = posixpath.dirname(self.manifest_url) if "://" in self.manifest_url else os.path.dirname(self.manifest_url)
        join = posixpath.join if "://" in self.manifest_url else os.path.join
        return [{**e, "url": join(base, e["path"])} for e in self.manifest["shards"]]

    def readers(self, cache_bytes: int | None = None, cache=None, **kwargs) -> list:
        """One :class:`ShardReader` per shard, in manifest order, sharing one decoded-array cache of
        ``cache_bytes`` (default ``reader.CACHE_BYTES``), or ``cache`` (an LRUCache) when given; each
        shard's size is checked against the manifest; other kwargs go to ShardReader."""
        from lenscope.shards.reader import CACHE_BYTES, LRUCache, ShardReader

        if cache is None:
            cache = LRUCache(CACHE_BYTES if cache_bytes is None else cache_bytes)
        out = []
        for e in self.shards:
            r = ShardReader(e["url"], cache=cache, **kwargs)
            if r.size != e["bytes"]:
                raise IntegrityError(f"{e['url']}: {r.size} bytes, the manifest says {e['bytes']}")
            out.append(r)
        return out

    def verify_hashes(self) -> list[str]:
        """Re-hash every shard; returns the URLs whose sha256 differs from the manifest."""
        import hashlib

        bad = []
        for e in self.shards:
            h = hashlib.sha256()
            with fsspec.open(e["url"], "rb") as f:
                while block := f.read(1 << 22):
                    h.update(block)
            if h.hexdigest() != e["sha256"]:
                bad.append(e["url"])
        return bad


def read_json_object(url: str, what: str) -> dict:
    """The JSON object at ``url`` (a path or fsspec URL); UserError when it is missing,
    IntegrityError when it is not a JSON object, each naming the file and ``what`` it should be."""
    try:
        with fsspec.open(url, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise UserError(f"{url}: no such {what}") from None
    try:
        doc = json.loads(raw.decode("utf-8"))
    except ValueError:
        raise IntegrityError(f"{url}: not valid JSON") from None
    if not isinstance(doc, dict):
        raise IntegrityError(f"{url}: not a {MANIFEST_FORMAT} {what}" if what == "manifest"
                             else f"{url}: not a {what} (a JSON object is expected)")
    return doc


def open_dataset(manifest_path: str | os.PathLike) -> Dataset:
    """Load a dataset manifest and compute its fingerprint. Raises UserError/IntegrityError naming the file."""
    url = os.fspath(manifest_path)
    manifest = read_json_object(url, "manifest")
    if manifest.get("format") != MANIFEST_FORMAT:
        raise IntegrityError(f"{url}: not a {MANIFEST_FORMAT} manifest")
    if manifest.get("version") != MANIFEST_VERSION:
        raise IntegrityError(f"{url}: unknown manifest version {manifest.get('version')!r}")
    return Dataset(url, manifest, fingerprint(manifest))
