"""One Blender job in a fresh process: ``python -m lenscope.generator.blender.worker JOB.json``.

Job kinds (JSON object):

- ``{"kind": "build", "spec": "scene.json", "mesh": "mesh.npz", "out": "scene.blend",
  "texture_root": null, "asset_root": null, "exposure": true, "result": "build.json"}`` (``asset_root``
  null: the default asset library, for catalog images and the HDRI)
- ``{"kind": "render", "blend": "scene.blend", "poses": "poses.npy" | [[4x4], ...], "out_dir": "...",
  "settings": {RenderSettings fields}, "names": null, "cycles_depth": false, "albedo": true,
  "result": "render.json"}`` (``albedo``: write ``albedo.exr``, Cycles' diffuse-colour pass, beside ``rgb.exr``)
- ``{"kind": "views", "blend": "scene.blend", "views": [{"dir", "camera", "c2w"}, ...], "out_dir": "...",
  "settings": {RenderSettings fields}, "cycles_depth": false, "albedo": true, "result": "views.json"}``
  (direct views, each at its camera's size)
- ``{"kind": "preview", "blend": "scene.blend", "c2w": null | [[4x4]], "out": "preview.png",
  "width": 256, "height": 128, "samples": 16, "device": "CPU"}``

Prints ``progress i/n`` lines on stdout; writes the optional ``result`` JSON atomically; exits 0, or
prints one ``error: ...`` line on stderr and exits 1. It is started by
:func:`lenscope.generator.pipeline.run_worker`, the one launcher of Blender work.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from lenscope.atomic import write_json


def _load_mesh(path: str):
    try:
        from lenscope.generator.meshes import SceneMesh  # the layout helper's loader, when present

        return SceneMesh.load(path)
    except ImportError:
        return path


def _progress(i: int, n: int) -> None:
    print(f"progress {i}/{n}", flush=True)


def run_job(job: dict) -> dict:
    """Run one job dict in this process (imports bpy) and return its result record."""
    kind = job.get("kind")
    if kind == "build":
        from lenscope.generator.blender.build import build_blend
        from lenscope.generator.spec import SceneSpec

        spec = SceneSpec.load(job["spec"])
        _progress(0, 1)
        res = build_blend(spec, _load_mesh(job["mesh"]), job["out"], texture_root=job.get("texture_root"),
                          asset_root=job.get("asset_root"), exposure=bool(job.get("exposure", True)))
        _progress(1, 1)
        return res
    if kind == "render":
        from lenscope.generator.blender.render import render_panoramas
        from lenscope.generator.presets import RenderSettings

        poses = job["poses"]
        poses = np.load(poses) if isinstance(poses, str) else np.asarray(poses, dtype=np.float64)
        info: dict = {}
        paths = render_panoramas(job["blend"], poses, job["out_dir"], RenderSettings(**job.get("settings", {})),
                                 names=job.get("names"), progress=_progress,
                                 cycles_depth=bool(job.get("cycles_depth", False)),
                                 albedo=bool(job.get("albedo", True)), info=info)
        info["outputs"] = [str(p) for p in paths]
        print(f"device {info['device']}", flush=True)
        return info
    if kind == "views":
        from lenscope.generator.blender.render import render_views
        from lenscope.generator.presets import RenderSettings

        info = {}
        paths = render_views(job["blend"], job["views"], job["out_dir"], RenderSettings(**job.get("settings", {})),
                             progress=_progress, cycles_depth=bool(job.get("cycles_depth", False)),
                             albedo=bool(job.get("albedo", True)), info=info)
        info["outputs"] = [str(p) for p in paths]
        print(f"device {info['device']}", flush=True)
        return info
    if kind == "preview":
        from lenscope.generator.blender.render import render_preview

        c2w = job.get("c2w")
        _progress(0, 1)
        render_preview(job["blend"], None if c2w is None else np.asarray(c2w, dtype=np.float64), job["out"],
                       int(job.get("width", 256)), int(job.get("height", 128)), int(job.get("samples", 16)),
                       device=job.get("device", "CPU"), threads=int(job.get("threads", 0)))
        _progress(1, 1)
        return {"out": job["out"]}
    raise ValueError(f"job kind: unknown {kind!r}, expected build, render, views or preview")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("error: usage: python -m lenscope.generator.blender.worker JOB.json", file=sys.stderr)
        return 1
    try:
        job = json.loads(Path(argv[0]).read_text("utf-8"))
        result = run_job(job)
        if job.get("result"):
            write_json(job["result"], result)
    except Exception as exc:  # one line for the farm's log tail
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        print(f"error: {msg}", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
