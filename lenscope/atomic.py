"""Atomic writes: every output is written under a temporary name and renamed into place."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: what every temporary name holds: ``.<name>.tmp-<pid>`` (hidden, so no manifest lists it)
TMP_MARK = ".tmp-"


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")


def is_temporary(path: str | os.PathLike) -> bool:
    """True for a file name of a write in flight: hidden and holding :data:`TMP_MARK`."""
    name = Path(path).name
    return name.startswith(".") and TMP_MARK in name


def sweep_temporaries(root: str | os.PathLike) -> list[Path]:
    """Remove the temporary files under ``root`` (:func:`is_temporary`) and return them.

    A write killed between its temporary file and the rename (SIGKILL, a lost machine) leaves the
    temporary behind; call this only where no writer is active under ``root`` (a scene's finish).
    """
    gone = []
    for p in sorted(Path(root).rglob(f"*{TMP_MARK}*")):
        if p.is_file() and is_temporary(p):
            p.unlink(missing_ok=True)
            gone.append(p)
    return gone


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched, so a reader never
    sees a partial file under the final name.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (fsync before the rename)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def dumps_json(obj: Any) -> str:
    """Canonical JSON: sorted keys, two-space indent, trailing newline (byte-stable across runs)."""
    return json.dumps(obj, sort_keys=True, indent=2, ensure_ascii=True, allow_nan=False) + "\n"


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as canonical JSON to ``path`` atomically."""
    write_text(path, dumps_json(obj))


def write_figure(fig: Any, path: str | os.PathLike, **savefig: Any) -> Path:
    """Lay out a matplotlib figure, save it as PNG to ``path`` atomically (``savefig`` keywords such
    as ``dpi`` pass through) and close it. Returns the path."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", **savefig)
    plt.close(fig)
    return path


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()
