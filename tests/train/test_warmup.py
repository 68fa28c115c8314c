"""The tuple engine's warm-up: it compiles every numba pass that making tuples calls."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lenscope.train.engine import _kernels
from lenscope.train.engine.tuples import TupleConfig
from lenscope.train.engine.warmup import box_room_panoramas, compiled_passes, warm_up

from tuple_scenes import make_shard

pytestmark = pytest.mark.skipif(not _kernels.AVAILABLE, reason="numba is part of the train extra")

HERE = Path(__file__).resolve().parent

# In a fresh process (no pass compiled or loaded yet): warm up, then make tuples of every kind the
# manifold draws; no dispatcher may meet a signature that the warm-up did not already compile.
_CHILD = """
import json, sys
import numpy as np
from lenscope.shards.reader import ShardReader
from lenscope.train.engine.tuples import PanoramaCache, TupleConfig, make_tuple
from lenscope.train.engine.warmup import compiled_passes, warm_up

cfg = TupleConfig(long_side=112, check_long_side=96)
res = warm_up(cfg)
passes = compiled_passes()
after_warm_up = {n: list(map(str, d.signatures)) for n, d in passes.items()}
reader = ShardReader(sys.argv[1])
scene = reader.scenes()[0]
cache = PanoramaCache(1 << 30)
models = set()
for i in range(int(sys.argv[2])):
    views, rec = make_tuple(reader, scene, np.random.default_rng(i), cfg, K=4, bucket=(56, 112), cache=cache)
    models.update(v["model"] for v in rec["views"])
new = {n: [s for s in map(str, d.signatures) if s not in after_warm_up[n]] for n, d in passes.items()}
print(json.dumps({"new": {n: s for n, s in new.items() if s}, "models": sorted(models),
                  "warm_up_models": sorted(res.models), "compiled": res.compiled, "loaded": res.loaded,
                  "used": sorted(n for n, s in after_warm_up.items() if s),
                  "signatures": sum(map(len, after_warm_up.values()))}))
"""


@pytest.mark.timeout(600)  # a cold numba cache compiles every pass: about a minute on two cores
def test_warm_up_compiles_every_pass_that_tuples_call(tmp_path):
    shard = make_shard(tmp_path, n_scenes=1, n_poses=4, width=256)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(HERE.parent / "fixtures")]))
    out = subprocess.run([sys.executable, "-c", _CHILD, str(shard), "24"], env=env, capture_output=True,
                         text=True, timeout=540)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["new"] == {}, f"passes compiled after the warm-up: {got['new']}"
    # the tuples met several models; the warm-up rendered every one the manifold draws
    assert len(got["models"]) >= 4 and set(got["models"]) <= set(got["warm_up_models"])
    assert set(got["warm_up_models"]) == {m for m, w in TupleConfig().manifold.weights.items() if w > 0}
    # each compiled signature was either compiled or loaded from the cache by the warm-up
    assert got["compiled"] + got["loaded"] == got["signatures"] >= len(got["used"]) > 10


def test_warm_up_reports_and_is_idempotent():
    first = warm_up(TupleConfig(long_side=112))
    again = warm_up(TupleConfig(long_side=112))
    # a second call in the same process finds every pass compiled: nothing compiled or loaded again
    assert again.compiled == 0 and again.loaded == 0 and again.models == first.models
    assert "ready in" in again.summary() and "already in this process" in again.summary()
    assert all(n.startswith(("lenscope.train.engine.", "lenscope.camera_models.compiled.")) for n in compiled_passes())


def test_box_room_panoramas_are_exact():
    full, low = box_room_panoramas(256)
    from lenscope.camera_models import Equirectangular

    rays, _ = Equirectangular(width=256, height=128).ray_grid()
    depth = full.depth[1:-1, 1:-1]
    pts = rays * depth[..., None]
    ok = depth > 0
    # every valid point lies on a wall of the room: one coordinate at the box's bound, the others inside
    lo, hi = np.array([-3.0, -2.0, -1.5]), np.array([4.0, 2.5, 1.2])
    on_wall = np.isclose(pts, lo, atol=1e-4) | np.isclose(pts, hi, atol=1e-4)
    inside = (pts >= lo - 1e-4) & (pts <= hi + 1e-4)
    assert on_wall[ok].any(axis=-1).all() and inside[ok].all()
    assert 0.9 < ok.mean() < 1.0  # the masked window
    assert (full.width, full.height, low.width, low.height) == (256, 128, 64, 32)
