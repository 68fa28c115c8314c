"""Up-front checks of command-line inputs: each failure is a :class:`UserError` naming the input.

The subcommands call these before they create anything, so that bad input ends as one line
``lenscope <cmd>: error: <input>: <what is wrong>`` (exit code 2) and leaves no file behind.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

from lenscope.checks import check_choice
from lenscope.errors import UserError


def terse_errors(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Make ``parser`` report a bad argument as one line ``<prog>: error: <message>`` (exit code 2),
    without the usage block; ``--help`` still prints the usage."""

    def error(message: str) -> NoReturn:
        parser.exit(2, f"{parser.prog}: error: {message}\n")

    parser.error = error  # type: ignore[method-assign]
    return parser


def is_url(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a URL (``scheme://...``) rather than a local path."""
    return "://" in os.fspath(path)


def _a(what: str) -> str:
    """``what`` with its indefinite article."""
    return f"{'an' if what[:1].lower() in 'aeiou' else 'a'} {what}"


def existing_file(path: str | os.PathLike, what: str = "file") -> Path:
    """``path`` as a Path if it is an existing file; else a UserError naming it."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p}: is a folder, expected {_a(what)}")
    if not p.exists():
        raise UserError(f"{p}: no such {what}")
    if not os.access(p, os.R_OK):
        raise UserError(f"{p}: cannot read the {what} (permission denied)")
    return p


def existing_dir(path: str | os.PathLike, what: str = "folder") -> Path:
    """``path`` as a Path if it is an existing folder; else a UserError naming it."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{p}: is a file, expected {_a(what)}")
    if not p.exists():
        raise UserError(f"{p}: no such {what}")
    return p


def _writable_parent(p: Path) -> None:
    """The nearest existing ancestor of ``p`` must be a writable folder (the rest can be created)."""
    parent = p.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{p}: cannot create it, {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"{p}: cannot write in {parent} (permission denied)")


def output_file(path: str | os.PathLike) -> Path:
    """``path`` as a Path if a file can be written there: not a folder, and its parent exists or can
    be created. Creates nothing."""
    p = Path(path)
    if p.is_dir() or os.fspath(path).endswith(("/", os.sep)):
        raise UserError(f"{p}: is a folder, expected an output file path")
    _writable_parent(p)
    return p


def output_dir(path: str | os.PathLike) -> Path:
    """``path`` as a Path if it is a folder or can be created as one. Creates nothing."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{p}: is a file, expected an output folder")
    if not p.exists():
        _writable_parent(p)
    elif not os.access(p, os.W_OK | os.X_OK):
        raise UserError(f"{p}: cannot write in it (permission denied)")
    return p


def first_missing(path: str | os.PathLike) -> Path | None:
    """The outermost folder on the way to ``path`` (``path`` included) that does not exist yet: what
    creating ``path`` would add, and so what to remove to undo it. None if ``path`` exists."""
    p = Path(path)
    if p.exists():
        return None
    while not p.parent.exists():
        p = p.parent
    return p


def read_text(path: str | os.PathLike, what: str = "file") -> str:
    """The UTF-8 text of an existing file."""
    p = existing_file(path, what)
    try:
        return p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{p}: not UTF-8 text") from None
    except OSError as exc:
        raise UserError(f"{p}: cannot read ({exc.strerror or exc})") from None


_JSON_TYPES = {dict: "a JSON object", list: "a JSON array"}


def _json_kind(value: Any) -> str:
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(value), "a number")


def read_json(path: str | os.PathLike, expect: type | None = dict, what: str = "JSON file") -> Any:
    """The parsed JSON of an existing UTF-8 file; with ``expect`` (dict or list) the top level must be
    of that type."""
    p = Path(path)
    text = read_text(p, what)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if expect is not None and not isinstance(doc, expect):
        raise UserError(f"{p}: expected {_JSON_TYPES.get(expect, expect.__name__)} at the top level, "
                        f"got {_json_kind(doc)}")
    return doc


def failure_reason(exc: BaseException) -> str:
    """The innermost cause of a failed request, in words."""
    inner = exc
    while (nxt := inner.__cause__ or inner.__context__) is not None:
        inner = nxt
    if isinstance(inner, TimeoutError):
        return "timed out"
    if isinstance(inner, OSError) and inner.errno and inner.errno > 0:
        return os.strerror(inner.errno)
    return str(inner).splitlines()[0] if str(inner) else type(inner).__name__


def connection_failed(exc: BaseException) -> bool:
    """Whether a FileNotFoundError from fsspec hides a connection failure rather than a 404."""
    inner: BaseException | None = exc.__cause__ or exc.__context__
    while inner is not None:
        if isinstance(inner, (ConnectionError, TimeoutError)) or type(inner).__name__.startswith("ClientConnector"):
            return True
        inner = inner.__cause__ or inner.__context__
    return False


def reachable_url(url: str) -> str:
    """``url`` if it names an object that answers (fsspec); else a UserError saying why not."""
    import fsspec

    try:
        fs, p = fsspec.core.url_to_fs(url)
        if fs.info(p).get("type") == "directory":
            raise UserError(f"{url}: is a folder, expected a file")
    except UserError:
        raise
    except FileNotFoundError as exc:
        if connection_failed(exc):
            raise UserError(f"{url}: cannot connect ({failure_reason(exc)})") from None
        raise UserError(f"{url}: not found") from None
    except ImportError as exc:
        raise UserError(f"{url}: this kind of URL needs a package that is not installed ({exc.name})") from None
    except ValueError as exc:
        raise UserError(f"{url}: not a usable URL ({exc})") from None
    except Exception as exc:  # network and protocol errors of any fsspec backend
        raise UserError(f"{url}: cannot read ({failure_reason(exc)})") from None
    return url


def file_or_url(path: str | os.PathLike, what: str = "file") -> str:
    """A local file that exists or a URL that answers, as a string."""
    if is_url(path):
        return reachable_url(os.fspath(path))
    return str(existing_file(path, what))


def checkpoint_file(path: str | os.PathLike) -> Path:
    """An existing file that looks like a checkpoint: a torch file (zip or pickle) or safetensors."""
    p = existing_file(path, "checkpoint")
    with open(p, "rb") as f:
        head = f.read(16)
    if p.suffix == ".safetensors":
        n = int.from_bytes(head[:8], "little") if len(head) >= 9 else 0
        if not (0 < n <= p.stat().st_size - 8 and head[8:9] == b"{"):
            raise UserError(f"{p}: not a safetensors file")
    elif not (zipfile.is_zipfile(p) or head[:1] == b"\x80"):
        raise UserError(f"{p}: not a checkpoint (neither a torch file nor safetensors)")
    return p


@contextlib.contextmanager
def loading(path: str | os.PathLike, what: str = "checkpoint") -> Iterator[None]:
    """Turn the errors of reading a damaged or foreign file (torch.load, safetensors, zip, pickle)
    inside the block into a UserError ``<path>: cannot load the <what> (...)``."""
    import pickle

    try:
        yield
    except UserError:
        raise
    except (pickle.UnpicklingError, EOFError, RuntimeError, ValueError, KeyError, zipfile.BadZipFile, OSError,
            AttributeError, ImportError) as exc:
        raise UserError(f"{path}: cannot load the {what} ({_first_line(exc)})") from None
    except Exception as exc:
        if type(exc).__name__ != "SafetensorError":
            raise
        raise UserError(f"{path}: cannot load the {what} ({_first_line(exc)})") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def in_range(name: str, value: float, lo: float | None = None, hi: float | None = None) -> float:
    """``value`` if ``lo <= value <= hi`` (either bound may be None) and finite; else a UserError
    ``<name>: must be ...``."""
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (lo is None or value >= lo) and (hi is None or value <= hi)
    if not ok:
        if lo is not None and hi is not None:
            want = f"{lo:g}-{hi:g}"
        elif lo is not None:
            want = f"at least {lo:g}"
        elif hi is not None:
            want = f"at most {hi:g}"
        else:
            want = "a finite number"
        raise UserError(f"{name}: must be {want}, got {value:g}" if isinstance(value, (int, float))
                        else f"{name}: must be {want}, got {value!r}")
    return value


def one_of(name: str, value: str, choices: tuple[str, ...] | list[str]) -> str:
    """``value`` if it is one of ``choices``; else a UserError listing them (:func:`lenscope.checks.check_choice`)."""
    check_choice(name, value, choices)
    return value


def check_device(device: str) -> str:
    """``device`` if it is ``cpu``, ``cuda`` or ``cuda:N`` and present on this machine."""
    if not re.fullmatch(r"cpu|cuda(:\d+)?", device):
        raise UserError(f"--device: unknown {device!r}, expected cpu, cuda or cuda:N")
    if device.startswith("cuda"):
        import torch

        n = torch.cuda.device_count() if torch.cuda.is_available() else 0
        index = int(device.split(":")[1]) if ":" in device else 0
        if index >= n:
            raise UserError(f"--device: {device} is not available (this machine has {n} CUDA device(s))")
    return device
