"""Child processes of the add-on: the command line, its environment, its progress and its log.

Pure Python (no bpy), so the progress parser and the process wrapper are usable and testable outside
Blender. The add-on runs ``python -m lenscope scene ... --steps ...`` in a child process; the child
prints tqdm bars (``scene 7:  33%|###  | 1/3 [..., render]`` for the steps and
``  render:  50%|#####  | 2/4`` for the poses of a step) that :class:`ProgressParser` turns into one
fraction in [0, 1].
"""

from __future__ import annotations

import codecs
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path

_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
#: outer bar of run_scene: "scene 7:  33%|###   | 1/3 [00:01<00:02, 1.0s/step, render]"
_OUTER = re.compile(r"scene \d+:\s*\d+%\|[^|]*\|\s*(\d+)/(\d+)(?:\s*\[[^\]]*?,\s*([a-z_]+)\])?")
#: inner per-pose bar of a step: "  render:  50%|#####  | 2/4 [...]"
_INNER = re.compile(r"^\s*([a-z_]+):\s*\d+%\|[^|]*\|\s*(\d+)/(\d+)")


class ProgressParser:
    """Incremental parser of a child's tqdm output: ``fraction`` in [0, 1] and a short ``label``.

    ``fraction = (finished steps + finished poses / poses of the running step) / steps``; it never
    decreases. Feed it any chunks of text (bars are separated by carriage returns or newlines).
    """

    def __init__(self) -> None:
        self.fraction = 0.0
        self.label = ""
        self._buf = ""
        self._steps_done = 0
        self._steps_total = 0
        self._step = ""
        self._inner = 0.0

    def feed(self, text: str) -> None:
        """Consume ``text`` and update ``fraction`` and ``label``."""
        self._buf += text
        *segments, self._buf = re.split(r"[\r\n]", self._buf)
        for seg in segments:
            self._segment(_ANSI.sub("", seg))

    def _segment(self, seg: str) -> None:
        m = _OUTER.search(seg)
        if m:
            done, total, step = int(m.group(1)), int(m.group(2)), m.group(3) or ""
            if done != self._steps_done or step != self._step:
                self._inner = 0.0
            self._steps_done, self._steps_total, self._step = done, max(total, 1), step
            self._update(f"{step} ({done}/{total} steps)" if step else f"{done}/{total} steps")
            return
        m = _INNER.search(seg)
        if m and self._steps_total and m.group(1) == self._step:
            i, n = int(m.group(2)), max(int(m.group(3)), 1)
            self._inner = min(i / n, 1.0)
            self._update(f"{self._step} {i}/{n}")

    def _update(self, label: str) -> None:
        frac = (self._steps_done + self._inner) / self._steps_total
        self.fraction = max(self.fraction, min(frac, 1.0))
        self.label = label


def parse_progress(text: str) -> float:
    """The progress fraction at the end of a child's complete output ``text``."""
    p = ProgressParser()
    p.feed(text + "\n")
    return p.fraction


def child_pythonpath(paths: Iterable[str], exclude: Sequence[str] = ()) -> str:
    """``PYTHONPATH`` for a child Python: the parent's ``sys.path`` (where Blender installed the
    extension's wheels) without empty entries and without anything under ``exclude`` (Blender's own
    script folders, whose ``bpy`` package must not shadow the bpy module)."""
    roots = [os.path.normcase(os.path.abspath(e)) for e in exclude if e]
    out: list[str] = []
    for p in paths:
        if not p:
            continue
        norm = os.path.normcase(os.path.abspath(p))
        if any(norm == r or norm.startswith(r + os.sep) for r in roots) or p in out:
            continue
        out.append(p)
    return os.pathsep.join(out)


def scene_command(seed: int, *, density: str, preset: str, out: str | os.PathLike, device: str,
                  steps: Sequence[str], config: str | os.PathLike | None = None,
                  python: str | None = None, generation: int = 2) -> list[str]:
    """The ``python -m lenscope scene`` command line that runs ``steps`` of one scene."""
    cmd = [python or sys.executable, "-m", "lenscope", "scene", "--seed", str(int(seed)), "--density", density,
           "--preset", preset, "--out", str(out), "--device", device, "--steps", ",".join(steps),
           "--generation", str(int(generation))]
    if config is not None:
        cmd += ["--config", str(config)]
    return cmd


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except ProcessLookupError:
        pass


def _group_alive(pgid: int) -> bool:
    """True while any process of group ``pgid`` exists (zombies of other parents included)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class ChildProcess:
    """A child process whose merged stdout/stderr goes to ``log_path``, parsed for progress on the fly.

    The child gets its own process group (POSIX) or process group (Windows), so that :meth:`cancel`
    stops it together with the Blender worker it started.
    """

    def __init__(self, cmd: Sequence[str], log_path: str | os.PathLike, env: dict | None = None,
                 tail_lines: int = 40) -> None:
        self.cmd = list(cmd)
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.progress = ProgressParser()
        self.cancelled = False
        self._tail: deque[str] = deque(maxlen=tail_lines)
        self._lock = threading.Lock()
        kwargs: dict = {}
        if os.name == "posix":
            kwargs["start_new_session"] = True
        else:
            kwargs["creationflags"] = getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)
        self._log = open(self.log_path, "w", encoding="utf-8")
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env, bufsize=0, **kwargs)
        self._reader = threading.Thread(target=self._read, name="lenscope-child-reader", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
        partial = ""
        fd = self.proc.stdout.fileno()
        while True:
            chunk = os.read(fd, 65536)
            text = decoder.decode(chunk, final=not chunk)
            with self._lock:
                self._log.write(text)
                self._log.flush()
                self.progress.feed(text)
                *lines, partial = re.split(r"[\r\n]", partial + text)
                self._tail.extend(s for s in (_ANSI.sub("", ln).strip() for ln in lines) if s)
            if not chunk:
                break
        with self._lock:
            if partial.strip():
                self._tail.append(_ANSI.sub("", partial).strip())
            self._log.close()

    @property
    def fraction(self) -> float:
        with self._lock:
            return self.progress.fraction

    @property
    def label(self) -> str:
        with self._lock:
            return self.progress.label

    def poll(self) -> int | None:
        """The exit code once the child has exited and its output is read, else None."""
        rc = self.proc.poll()
        if rc is None:
            return None
        self._reader.join(timeout=5.0)
        return rc

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the child to exit; returns its exit code."""
        rc = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5.0)
        return rc

    def cancel(self, grace: float = 10.0) -> int:
        """Stop the child and its own children (SIGTERM, then SIGKILL after ``grace`` seconds).

        Returns once the child has exited and, on POSIX, no process of its group is left.
        """
        self.cancelled = True
        if self.proc.poll() is None:
            if os.name != "posix":
                subprocess.run(["taskkill", "/T", "/F", "/PID", str(self.proc.pid)], capture_output=True)
            else:
                _signal_group(self.proc.pid, signal.SIGTERM)
        if os.name == "posix":
            deadline = time.monotonic() + grace
            while (self.proc.poll() is None or _group_alive(self.proc.pid)) and time.monotonic() < deadline:
                time.sleep(0.05)
            if _group_alive(self.proc.pid):
                _signal_group(self.proc.pid, signal.SIGKILL)
                while _group_alive(self.proc.pid) and time.monotonic() < deadline + grace:
                    time.sleep(0.05)
        return self.wait()

    def tail(self, n: int = 3) -> list[str]:
        """The last ``n`` non-empty lines of output that are not progress bars."""
        with self._lock:
            lines = [ln for ln in self._tail if not (_OUTER.search(ln) or _INNER.search(ln))]
        return lines[-n:]

    def failure(self, rc: int) -> str:
        """One line for the user: the exit code, the last error lines and where the log is."""
        lines = self.tail(3)
        errors = [ln for ln in lines if "error" in ln.lower()]
        detail = " | ".join(errors[-1:] or lines) or "(no output)"
        return f"exit code {rc}: {detail} (log {self.log_path})"
