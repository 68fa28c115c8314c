"""The library's ledger, ``DIR/ledger.json``: every asset, its licence and source, and the sha256 of
every one of its files (paths relative to ``DIR``). Canonical JSON, written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path

from lenscope.atomic import sha256_bytes, sha256_file, write_json
from lenscope.errors import IntegrityError, UserError

LEDGER_FILE = "ledger.json"
LEDGER_FORMAT = "lenscope-assets/1"


def file_record(path: str, data: bytes) -> dict:
    """The ledger's record of one file: ``{"path", "sha256", "bytes"}``."""
    return {"path": path, "sha256": sha256_bytes(data), "bytes": len(data)}


def read_ledger(root: str | os.PathLike) -> dict:
    """Read ``root/ledger.json`` (UserError when missing, IntegrityError when unreadable or of
    another format)."""
    path = Path(root) / LEDGER_FILE
    if not path.is_file():
        raise UserError(f"{path}: no asset library here (run `lenscope assets fetch --dir {root}`)")
    try:
        ledger = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise IntegrityError(f"{path}: unreadable ledger ({exc})") from None
    if not isinstance(ledger, dict) or ledger.get("format") != LEDGER_FORMAT:
        raise IntegrityError(f"{path}: not a {LEDGER_FORMAT} ledger")
    return ledger


def write_ledger(root: str | os.PathLike, ledger: dict) -> Path:
    """Write ``ledger`` to ``root/ledger.json`` atomically (assets sorted by kind and id)."""
    ledger = dict(ledger, format=LEDGER_FORMAT)
    ledger["assets"] = sorted(ledger["assets"], key=lambda a: (a["kind"], a["id"]))
    path = Path(root) / LEDGER_FILE
    write_json(path, ledger)
    return path


def ledger_files(ledger: dict) -> dict[str, str]:
    """Every file the ledger lists: relative path -> sha256 (a file shared by assets appears once)."""
    out: dict[str, str] = {}
    for asset in ledger.get("assets", []):
        for f in asset.get("files", []):
            out[f["path"]] = f["sha256"]
    return out


def verify_files(root: str | os.PathLike, files: dict[str, str]) -> list[tuple[str, str]]:
    """Check files against their sha256: ``[(relative path, "missing" | "sha256 mismatch")]`` for the
    bad ones, sorted by path."""
    root = Path(root)
    bad = []
    for rel in sorted(files):
        path = root / rel
        if not path.is_file():
            bad.append((rel, "missing"))
        elif sha256_file(path) != files[rel]:
            bad.append((rel, "sha256 mismatch"))
    return bad
