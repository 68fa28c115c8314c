"""Receipts of the pipeline's steps and the scene manifest (`manifest.json`).

A **receipt** (``<scene>/.receipts/<step>.json``) is written atomically after a step's outputs are
in place. It records the step's *key* (sha256 of the canonical JSON of everything the step depends
on: seed, settings, the hashes of its input files) and the sha256 of every output. A step is done when
its receipt exists, its key equals the key the current inputs give, and every output still hashes to
the recorded value; otherwise it runs again. Because every output is written to a temporary name and
renamed into place, and the receipt comes last, a killed step leaves either nothing or a finished file
without a receipt (which is redone), never a partial file under the final name.

The **manifest** is the scene's public receipt: versions, device, seed, settings and the sha256 of
every output of the scene directory (``manifest.json`` and ``.receipts/`` excluded).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from lenscope import scene_folder as sf
from lenscope.atomic import dumps_json, sha256_bytes, sha256_file, write_json
from lenscope.errors import IntegrityError

MANIFEST_SCHEMA = "lenscope.manifest/1"
RECEIPTS = sf.RECEIPTS


def step_key(inputs: Any) -> str:
    """sha256 of the canonical JSON of a step's inputs."""
    return sha256_bytes(dumps_json(inputs).encode("utf-8"))


class Receipts:
    """The receipts of one scene directory."""

    def __init__(self, scene_dir: str | os.PathLike) -> None:
        self.root = Path(scene_dir)
        self.dir = self.root / RECEIPTS
        self._hash_cache: dict[tuple[str, int, int], str] = {}

    def path(self, step: str) -> Path:
        return self.dir / f"{step}.json"

    def load(self, step: str) -> dict | None:
        """The receipt of ``step``, or None when missing or unreadable."""
        try:
            return json.loads(self.path(step).read_text())
        except (OSError, ValueError):
            return None

    def sha(self, rel: str) -> str | None:
        """sha256 of an output (relative to the scene directory, or absolute), None when missing."""
        p = self.root / rel
        try:
            st = p.stat()
        except OSError:
            return None
        key = (str(p), st.st_mtime_ns, st.st_size)
        if key not in self._hash_cache:
            self._hash_cache[key] = sha256_file(p)
        return self._hash_cache[key]

    def done(self, step: str, key: str) -> bool:
        """True when ``step`` has a receipt for ``key`` and all its outputs verify."""
        r = self.load(step)
        if r is None or r.get("key") != key:
            return False
        return all(self.sha(rel) == sha for rel, sha in r.get("outputs", {}).items())

    def write(self, step: str, key: str, outputs: list[str], seconds: float, **extra: Any) -> dict:
        """Hash ``outputs`` (paths relative to the scene directory) and write the receipt of ``step``."""
        hashes = {}
        for rel in outputs:
            sha = self.sha(rel)
            if sha is None:
                raise IntegrityError(f"{self.root / rel}: step {step!r} finished without writing it")
            hashes[rel] = sha
        rec = {"step": step, "key": key, "outputs": hashes, "seconds": round(float(seconds), 3), **extra}
        write_json(self.path(step), rec)
        return rec

    def all(self) -> dict[str, dict]:
        """Every readable receipt, by step name (sorted)."""
        out = {}
        if self.dir.is_dir():
            for p in sorted(self.dir.glob("*.json")):
                r = self.load(p.stem)
                if r is not None:
                    out[p.stem] = r
        return out


def scene_outputs(scene_dir: str | os.PathLike) -> dict[str, str]:
    """sha256 of every file of a scene directory (relative POSIX paths, sorted), without the manifest,
    receipts, logs and temporary files."""
    root = Path(scene_dir)
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if not p.is_file() or rel == sf.MANIFEST or any(part.startswith(".") for part in Path(rel).parts):
            continue
        out[rel] = sha256_file(p)
    return out


def build_manifest(scene_dir: str | os.PathLike, meta: dict) -> dict:
    """The manifest document: ``meta`` (versions, device, seed, settings, ...) plus output hashes."""
    return {"schema": MANIFEST_SCHEMA, **meta, "outputs": scene_outputs(scene_dir)}


def write_manifest(scene_dir: str | os.PathLike, meta: dict) -> dict:
    """Write ``manifest.json`` atomically (unchanged bytes when nothing changed); returns it."""
    doc = build_manifest(scene_dir, meta)
    path = Path(scene_dir) / sf.MANIFEST
    if not path.exists() or path.read_text() != dumps_json(doc):
        write_json(path, doc)
    return doc


def load_manifest(scene_dir: str | os.PathLike) -> dict:
    """Read ``manifest.json``; IntegrityError naming the file when missing or unreadable."""
    path = Path(scene_dir) / sf.MANIFEST
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise IntegrityError(f"{path}: no manifest (the scene is not complete)") from None
    except ValueError as exc:
        raise IntegrityError(f"{path}: not valid JSON ({exc})") from None
    if doc.get("schema") != MANIFEST_SCHEMA:
        raise IntegrityError(f"{path}: schema {doc.get('schema')!r}, expected {MANIFEST_SCHEMA!r}")
    return doc


def check_outputs(scene_dir: str | os.PathLike) -> list[str]:
    """Outputs of a scene directory that are missing or differ from its manifest (empty: all verify)."""
    doc = load_manifest(scene_dir)
    root = Path(scene_dir)
    bad = []
    for rel, sha in doc["outputs"].items():
        p = root / rel
        if not p.is_file():
            bad.append(f"{rel}: missing")
        elif sha256_file(p) != sha:
            bad.append(f"{rel}: sha256 differs from the manifest")
    return bad


class Timer:
    """Wall-clock seconds of a block (for receipts and progress, never for anything produced)."""

    def __enter__(self) -> "Timer":
        self.start = time.perf_counter()
        self.seconds = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self.start
