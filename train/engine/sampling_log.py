"""The sampling log: one JSON line per tuple, as fed to the trainer.

Each line holds ``scene``, ``poses``, ``mode`` (aimed, native or fallback), ``K``, ``tau`` (the
walk's threshold), ``converge`` (aimed: converging or parallel), ``attempts``, ``fallback``,
``covisibility`` (the K x K online matrix, or the offline one for a fallback), ``scale``,
``bucket`` (h, w), ``index`` (epoch, batch, tuple) and ``views``: per view ``model``, ``fov_deg``,
``roll_deg``, ``tilt_deg``, ``pp_offset`` (fractions of the image size), ``aspect`` (W/H),
``width``, ``height``, ``repair_steps``, ``is_pano`` and the ``optics`` parameters. The trainer
adds ``step``: the optimiser step that consumed the tuple.

Lines are appended with one ``os.write`` each on a file opened with ``O_APPEND`` (atomic per line
on POSIX), so a crash never leaves half a record; :func:`read_log` skips a torn last line.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

from lenscope.errors import UserError


class SamplingLog:
    """Append-only JSON-lines log of tuple records."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)

    def write(self, records: Iterable[dict]) -> None:
        """Append one line per record (the folder is made on the first write)."""
        data = "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in records).encode()
        if not data:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, data)
        finally:
            os.close(fd)


    def keep_until_step(self, step: int) -> int:
        """Drop the records of training steps after ``step`` (and a torn last line) by an atomic
        rewrite: a run resumed from the checkpoint of ``step`` then appends each later tuple once.
        Returns the number of records kept."""
        if not self.path.exists():
            return 0
        from lenscope.atomic import write_text

        kept = [r for r in read_log(self.path) if int(r.get("step", 0)) <= step]
        write_text(self.path, "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in kept))
        return len(kept)


def read_log(path: str | os.PathLike) -> list[dict]:
    """The records of a sampling log; UserError naming the file and line for a corrupt line."""
    p = Path(path)
    if not p.exists():
        raise UserError(f"{p}: no such sampling log")
    lines = p.read_text().splitlines()
    out = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except ValueError:
            if i == len(lines) - 1:
                break  # a torn last line
            raise UserError(f"{p}: line {i + 1} is not valid JSON") from None
    return out
