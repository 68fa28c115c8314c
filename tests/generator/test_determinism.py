"""The same seed gives the same bytes of scene.json, mesh.npz and objects.json in processes with different
PYTHONHASHSEED values (no dependence on hash(), set order or time)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow]

SCRIPT = """
import sys
from pathlib import Path
from lenscope.generator.config import SceneConfig
from lenscope.generator.spec import generate_spec
from lenscope.generator.meshes import build_meshes
out = Path(sys.argv[1])
spec = generate_spec(int(sys.argv[2]), SceneConfig(density=sys.argv[3]))
spec.save(out / "scene.json")
mesh = build_meshes(spec)
mesh.save(out / "mesh.npz")
from lenscope.generator.objects_index import write_objects
write_objects(out / "objects.json", spec, mesh)
"""


def _run(tmp: Path, hashseed: str, seed: int, density: str) -> dict[str, str]:
    tmp.mkdir(parents=True)
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    subprocess.run([sys.executable, "-c", SCRIPT, str(tmp), str(seed), density], check=True, env=env,
                   timeout=240)
    return {n: hashlib.sha256((tmp / n).read_bytes()).hexdigest() for n in ("scene.json", "mesh.npz", "objects.json")}


def test_bytes_identical_across_hash_seeds_and_in_process(tmp_path):
    from lenscope.generator.config import SceneConfig
    from lenscope.generator.meshes import build_meshes
    from lenscope.generator.spec import generate_spec

    a = _run(tmp_path / "a", "0", 17, "dense")
    b = _run(tmp_path / "b", "4242", 17, "dense")
    assert a == b
    spec = generate_spec(17, SceneConfig(density="dense"))
    assert hashlib.sha256(spec.to_json().encode()).hexdigest() == a["scene.json"]
    assert hashlib.sha256(build_meshes(spec).to_bytes()).hexdigest() == a["mesh.npz"]
    other = generate_spec(18, SceneConfig(density="dense"))
    assert hashlib.sha256(other.to_json().encode()).hexdigest() != a["scene.json"]
    assert hashlib.sha256(build_meshes(other).to_bytes()).hexdigest() != a["mesh.npz"]
