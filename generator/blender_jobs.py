"""The Blender worker's jobs, typed, and their one launcher (no bpy here: the pipeline builds the jobs).

A job is one of :class:`BuildJob`, :class:`RenderJob`, :class:`ViewsJob` and :class:`PreviewJob`.
:func:`run_worker` writes it to ``<workdir>/.work/<name>.json`` (``to_json``: its fields and its
``kind``) and runs ``python -m lenscope.generator.blender.worker JOB.json`` in a fresh process, which
reads it back through :func:`job_from_json` (the same classes, every field checked). Paths are
strings, matrices camera-to-world 4x4 lists (OpenCV camera axes, world frame, metres).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

from lenscope import scene_folder as sf
from lenscope.atomic import write_json

WORKER = "lenscope.generator.blender.worker"


@dataclass(frozen=True)
class _Job:
    kind: ClassVar[str] = ""
    #: field -> the JSON types it may hold (None: JSON null)
    types: ClassVar[dict[str, tuple]] = {}

    def to_json(self) -> dict:
        """The job file's record: ``{"kind": ..., <field>: <value>, ...}``."""
        return {"kind": self.kind, **{f.name: getattr(self, f.name) for f in fields(self)}}

    @classmethod
    def from_json(cls, record: dict) -> "_Job":
        """The job of a job-file record; ValueError names the first bad field."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(record) - names - {"kind"})
        if unknown:
            raise ValueError(f"{cls.kind} job: unknown field {unknown[0]!r}")
        for key, value in record.items():
            allowed = cls.types.get(key, ())
            if key == "kind" or (value is None and None in allowed):
                continue
            if isinstance(value, bool) and bool not in allowed or not isinstance(value, tuple(t for t in allowed if t)):
                raise ValueError(f"{cls.kind} job: field {key!r}: unexpected {type(value).__name__}")
        try:
            return cls(**{k: v for k, v in record.items() if k != "kind"})
        except TypeError as exc:  # a required field is absent
            raise ValueError(f"{cls.kind} job: {exc}") from None


@dataclass(frozen=True)
class BuildJob(_Job):
    """Build ``scene.blend`` from the spec and the mesh (``asset_root`` None: the default asset library,
    for catalog images and the HDRI)."""

    kind: ClassVar[str] = "build"
    types: ClassVar[dict[str, tuple]] = {"spec": (str, dict), "mesh": (str,), "out": (str,),
                                         "texture_root": (str, None), "asset_root": (str, None),
                                         "exposure": (bool,), "result": (str, None)}
    spec: str | dict  #: scene.json's path, or the spec itself
    mesh: str  #: mesh.npz's path
    out: str  #: the .blend to write
    texture_root: str | None = None  #: the CC0 texture library
    asset_root: str | None = None  #: the CC0 asset library
    exposure: bool = True  #: set the scene's exposure from its lights
    result: str | None = None  #: where the worker writes its result record


@dataclass(frozen=True)
class RenderJob(_Job):
    """Cycles panoramas of ``poses`` into ``out_dir/<name>/`` (``albedo``: also ``albedo.exr``, Cycles'
    diffuse-colour pass, beside ``rgb.exr``)."""

    kind: ClassVar[str] = "render"
    types: ClassVar[dict[str, tuple]] = {"blend": (str,), "poses": (str, list), "out_dir": (str,),
                                         "settings": (dict,), "names": (list, None), "cycles_depth": (bool,),
                                         "albedo": (bool,), "result": (str, None)}
    blend: str  #: the .blend to open
    poses: str | list  #: a poses.npy path, or [[4x4], ...]
    out_dir: str  #: the renders' folder
    settings: dict = field(default_factory=dict)  #: RenderSettings fields
    names: list | None = None  #: each pose's folder name (None: its number)
    cycles_depth: bool = False  #: also write Cycles' own depth pass
    albedo: bool = True  #: also write albedo.exr
    result: str | None = None


@dataclass(frozen=True)
class ViewsJob(_Job):
    """Cycles direct views, each at its camera's size, into ``out_dir/<dir>/``."""

    kind: ClassVar[str] = "views"
    types: ClassVar[dict[str, tuple]] = {"blend": (str,), "views": (list,), "out_dir": (str,), "settings": (dict,),
                                         "cycles_depth": (bool,), "albedo": (bool,), "result": (str, None)}
    blend: str
    views: list  #: [{"dir", "camera", "c2w"}, ...]: folder, camera record, camera-to-world 4x4
    out_dir: str
    settings: dict = field(default_factory=dict)
    cycles_depth: bool = False
    albedo: bool = True
    result: str | None = None


@dataclass(frozen=True)
class PreviewJob(_Job):
    """A small Cycles panorama at ``c2w`` (None: the scene's own camera) written to ``out`` (PNG)."""

    kind: ClassVar[str] = "preview"
    types: ClassVar[dict[str, tuple]] = {"blend": (str,), "out": (str,), "c2w": (list, None), "width": (int,),
                                         "height": (int,), "samples": (int,), "device": (str,), "threads": (int,),
                                         "result": (str, None)}
    blend: str
    out: str
    c2w: list | None = None
    width: int = 256  #: px
    height: int = 128  #: px
    samples: int = 16
    device: str = "CPU"
    threads: int = 0  #: 0: Blender's default
    result: str | None = None


JOBS: dict[str, type[_Job]] = {cls.kind: cls for cls in (BuildJob, RenderJob, ViewsJob, PreviewJob)}
WorkerJob = BuildJob | RenderJob | ViewsJob | PreviewJob


def job_from_json(record: Any) -> WorkerJob:
    """The typed job of a job file's record; ValueError for an unknown kind or a bad field."""
    kind = record.get("kind") if isinstance(record, dict) else None
    if kind not in JOBS:
        raise ValueError(f"job kind: unknown {kind!r}, expected {', '.join(JOBS)}")
    return JOBS[kind].from_json(record)  # type: ignore[return-value]


# ------------------------------------------------------------------------------------ launcher
def bpy_command(code: str) -> list[str]:
    """The command line that runs Python ``code`` where ``import bpy`` works.

    Normally this interpreter (the bpy module is installed beside lenscope). Inside a Blender
    application, whose bundled Python cannot import bpy in a child process, the add-on sets
    ``LENSCOPE_BLENDER`` to Blender's executable and the code runs in ``blender --background``.
    """
    blender = os.environ.get("LENSCOPE_BLENDER")
    if blender:
        return [blender, "--background", "--factory-startup", "--python-exit-code", "1", "--python-expr", code]
    return [sys.executable, "-c", code]


def blender_version() -> str:
    """Blender's version string, asked of a fresh process (bpy is imported only in generator/blender)."""
    try:
        r = subprocess.run(bpy_command("import bpy; print(bpy.app.version_string)"),
                           capture_output=True, text=True, timeout=300)
        return r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_worker(job: WorkerJob | dict, workdir: str | os.PathLike, name: str | None = None,
               on_line: Callable[[str], None] | None = None, *, timeout: float | None = None,
               env: dict | None = None) -> dict:
    """Run one Blender worker job (:mod:`lenscope.generator.blender.worker`) in a fresh process.

    The one launcher of Blender work: the pipeline, the farm, the add-on (through ``LENSCOPE_BLENDER``,
    :func:`bpy_command`), the benchmarks and the tests use it. ``job`` is a typed job or its job-file
    record (which the worker checks as it reads it). The job goes to ``<workdir>/.work/<name>.json``
    (``name`` defaults to the job's kind), the worker's output to ``<workdir>/.logs/<name>.log`` and,
    line by line, to ``on_line``. Returns the job's result record (its ``result``, by default
    ``<workdir>/.work/<name>.result.json``). A failed or timed-out job raises RuntimeError with the
    worker's ``error:`` line and the log's tail.
    """
    workdir = Path(workdir)
    record = job if isinstance(job, dict) else job.to_json()
    name = name or str(record.get("kind", "job"))
    work, logs = workdir / sf.WORK, workdir / sf.LOGS
    work.mkdir(parents=True, exist_ok=True)
    logs.mkdir(parents=True, exist_ok=True)
    result = str(record.get("result") or work / f"{name}.result.json")
    record = {**record, "result": result}
    job_path = work / f"{name}.json"
    write_json(job_path, record)
    log_path = logs / f"{name}.log"
    lines: list[str] = []
    code = (f"import runpy, sys; sys.argv = ['worker', {str(job_path)!r}]; "
            f"runpy.run_module({WORKER!r}, run_name='__main__')")
    with open(log_path, "w") as log:
        proc = subprocess.Popen(bpy_command(code), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                bufsize=1, env=None if env is None else {**os.environ, **env})
        timer = threading.Timer(timeout, proc.kill) if timeout else None
        if timer is not None:
            timer.start()
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                log.write(line)
                log.flush()
                lines.append(line)
                if on_line is not None:
                    on_line(line.rstrip("\n"))
            rc = proc.wait()
        finally:
            if timer is not None:
                timer.cancel()
    if rc != 0:
        errors = [ln.strip() for ln in lines if ln.startswith("error:")]
        why = errors[-1] if errors else (f"killed after {timeout} s" if timeout and rc < 0 else "no error line")
        raise RuntimeError(f"blender worker {name!r} failed with exit code {rc}: {why} (log {log_path})\n"
                           + "".join(lines[-20:]))
    return json.loads(Path(result).read_text("utf-8"))

