"""Whether a change keeps every seed-determined output: spec, meshes, renders, shards, tuples, batches.

For each seed it runs ``lenscope scene`` as a user would: the spec, mesh and poses of dense and sparse
scenes at every seed of ``--spec-seeds``, and whole test-preset scenes of generation 1 (ground truth,
labels, direct views, Cycles renders, covisibility) at ``--render-seeds``. Every file is compared by
sha256, except what Cycles renders (``rgb.exr``, ``albedo.exr``, ``preview.png``, ``contact.png``):
two Cycles runs of one ``scene.blend`` on a busy machine already differ in some files (4 samples:
PSNR down to 36 dB measured), so those are compared by PSNR against the reference, at least
``CYCLES_PSNR`` dB (a changed material, light or camera gives far less). Shards are then
written with ``lenscope shard write`` from the scene folders with the reference's Cycles files in
place, so that the shards and the trainer's batches read from them (two batches each, with and
without labels; and the synthetic box rooms) compare bit for bit. Files that record a run rather than
its seed (receipts, logs, the worker's scratch files, the manifest, ``scene.blend``) are left out.

    python benchmarks/identity_digests.py --write REF_DIR      # on the old commit
    python benchmarks/identity_digests.py --compare REF_DIR    # on the new one: exit 1 on a change

``REF_DIR`` holds ``digests.json`` (``{"files": {name: sha256}, "batches": {name: digest}}``) and the
Cycles files and manifests of the rendered seeds under ``cycles/``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: folders and files of a scene folder that record a run rather than its seed (Blender writes build
#: details into scene.blend: ``lenscope verify`` reports it only, docs/rendering.md)
SKIP = (".receipts", ".logs", ".work", "manifest.json", "scene.blend")
#: what Cycles writes (compared by PSNR, then replaced by the reference's before sharding)
CYCLES = ("rgb.exr", "albedo.exr", "preview.png", "contact.png")
#: the least PSNR (dB) of a Cycles file against the reference: below Cycles' own run-to-run noise
CYCLES_PSNR = 30.0
LABELS = ["normal", "semantic", "instance", "albedo"]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _files(root: Path) -> list[str]:
    """The compared files of a scene folder, relative, sorted."""
    out = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_file() and not any(rel == s or rel.startswith(s + "/") for s in SKIP):
            out.append(rel)
    return out


def _run(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "lenscope", *args], check=True, stdout=subprocess.DEVNULL)


def _batches(shards: Path) -> dict[str, str]:
    from lenscope.train.config import TrainConfig
    from lenscope.train.trainer import build_stream

    out = {}
    sources = {
        "shards": {"source": "shards", "shards": [str(shards)], "image_budget": 8, "num_workers": 0},
        "shards-labels": {"source": "shards", "shards": [str(shards)], "image_budget": 8, "num_workers": 0,
                          "labels": LABELS},
        "synthetic": {"source": "synthetic", "image_budget": 8},
        "synthetic-labels": {"source": "synthetic", "image_budget": 8, "labels": LABELS},
    }
    for name, data in sources.items():
        it = iter(build_stream(TrainConfig.from_dict({"data": data}, "identity"), 0, 1))
        for i in range(2):
            out[f"{name}/{i}"] = next(it).digest()
    return out


def _psnr(ref: Path, new: Path) -> float:
    from lenscope.generator.verify import _image, psnr

    return psnr(_image(ref), _image(new))


def run(ref: Path, spec_seeds: list[int], render_seeds: list[int], write: bool) -> int:
    """Build, render and shard the seeds; write the reference to ``ref`` or compare with it.
    Returns the number of differences (0 when writing)."""
    want = None if write else json.loads((ref / "digests.json").read_text())
    files: dict[str, str] = {}
    bad, worst = 0, float("inf")
    with tempfile.TemporaryDirectory(prefix="lenscope-identity-") as tmp:
        tmp = Path(tmp)
        scenes = []
        for density in ("dense", "sparse"):
            for s in spec_seeds:
                root = tmp / f"spec-{density}"
                _run("scene", "--seed", str(s), "--out", str(root), "--quiet", "--density", density,
                     "--steps", "spec,mesh,poses")
                scenes.append((f"spec-{density}/{s}", root / "scenes" / str(s)))
        for s in render_seeds:
            root = tmp / "render"
            _run("scene", "--seed", str(s), "--out", str(root), "--quiet", "--preset", "test", "--generation", "1")
            scenes.append((f"render/{s}", root / "scenes" / str(s)))
        for name, folder in scenes:
            keep = ref / "cycles" / name
            for rel in _files(folder):
                if Path(rel).name in CYCLES:
                    if write:
                        (keep / rel).parent.mkdir(parents=True, exist_ok=True)
                        shutil.copyfile(folder / rel, keep / rel)
                    else:
                        db = _psnr(keep / rel, folder / rel) if (keep / rel).is_file() else float("-inf")
                        worst = min(worst, db)
                        if db < CYCLES_PSNR:
                            bad += 1
                            print(f"differs: {name}/{rel}: PSNR {db:.1f} dB against the reference")
                        shutil.copyfile(keep / rel, folder / rel)
                    files[f"{name}/{rel}"] = "cycles"
                else:
                    files[f"{name}/{rel}"] = _sha(folder / rel)
            if (folder / "manifest.json").is_file():
                if write:
                    shutil.copyfile(folder / "manifest.json", keep / "manifest.json")
                else:
                    shutil.copyfile(keep / "manifest.json", folder / "manifest.json")
        rendered = [str(f) for n, f in scenes if n.startswith("render/")]
        if rendered:
            _run("shard", "write", "--out", str(tmp / "dataset"), *rendered)
            for p in sorted((tmp / "dataset").iterdir()):
                files[f"dataset/{p.name}"] = _sha(p)
            batches = _batches(tmp / "dataset")
        else:
            batches = {}
    got = {"files": files, "batches": batches}
    if write:
        (ref / "digests.json").write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"{len(files)} files, {len(batches)} batches: {ref}")
        return 0
    for part in ("files", "batches"):
        for k in sorted(set(want[part]) | set(got[part])):
            if want[part].get(k) != got[part].get(k):
                bad += 1
                print(f"differs: {part} {k}: {want[part].get(k)} -> {got[part].get(k)}")
    n = len(files) + len(batches)
    print(f"{n} files and batches compared: " + (f"{bad} differ" if bad else "all identical")
          + f" (Cycles files: PSNR at least {worst:.1f} dB against the reference)")
    return bad


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(t) for t in text.split(",") if t]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec-seeds", default="0-5", help="seeds of the spec, mesh and poses (a-b or a,b,c)")
    ap.add_argument("--render-seeds", default="0,1", help="seeds rendered whole at the test preset")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, metavar="REF_DIR", help="write the reference into this folder")
    g.add_argument("--compare", type=Path, metavar="REF_DIR", help="compare with the reference in this folder")
    a = ap.parse_args(argv)
    if a.write:
        a.write.mkdir(parents=True, exist_ok=True)
    elif not (a.compare / "digests.json").is_file():
        print(f"{a.compare / 'digests.json'}: missing (write the reference first with --write)", file=sys.stderr)
        return 2
    bad = run(a.write or a.compare, _seeds(a.spec_seeds), _seeds(a.render_seeds), write=bool(a.write))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
