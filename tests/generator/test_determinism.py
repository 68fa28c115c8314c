"""The same seed gives the same bytes of scene.json and mesh.npz in processes with different
PYTHONHASHSEED values (no dependence on hash(), set order or time)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = """
import sys
from pathlib import Path
from lenscope.generator.config import SceneConfig
from lenscope.generator.spec import generate_spec
from lenscope.generator.meshes import build_meshes
out = Path(sys.argv[1])
spec = generate_spec(int(sys.argv[2]), SceneConfig(density=sys.argv[3]))
spec.save(out / "scene.json")
build_meshes(spec).save(out / "mesh.npz")
"""


def _run(tmp: Path, hashseed: str, seed: int, density: str) -> dict[str, str]:
    tmp.mkdir(parents=True)
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    subprocess.run([sys.executable, "-c", SCRIPT, str(tmp), str(seed), density], check=True, env=env,
                   timeout=240)
    return {n: hashlib.sha256((tmp / n).read_bytes()).hexdigest() for n in ("scene.json", "mesh.npz")}


def test_bytes_identical_across_hash_seeds(tmp_path):
    a = _run(tmp_path / "a", "0", 17, "dense")
    b = _run(tmp_path / "b", "4242", 17, "dense")
    assert a == b
    c = _run(tmp_path / "c", "0", 18, "dense")
    assert c["scene.json"] != a["scene.json"] and c["mesh.npz"] != a["mesh.npz"]


def test_in_process_matches_subprocess(tmp_path):
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.spec import generate_spec

    sub = _run(tmp_path / "s", "99", 5, "sparse")
    spec = generate_spec(5, SceneConfig(density="sparse"))
    assert hashlib.sha256(spec.to_json().encode()).hexdigest() == sub["scene.json"]
    assert hashlib.sha256(build_meshes(spec).to_bytes()).hexdigest() == sub["mesh.npz"]
