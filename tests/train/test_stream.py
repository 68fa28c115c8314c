"""The stream: K schedule, ranks and workers, deterministic resume, the sampling log."""

import numpy as np
import pytest
import torch

from lenscope.train.engine.sampling_log import read_log
from lenscope.train.engine.stream import (
    K_TARGET,
    StreamConfig,
    StreamLoader,
    TupleStream,
    k_probabilities,
)
from lenscope.train.engine.tuples import TupleConfig

from http_range import serve
from tuple_scenes import make_shard

CFG = StreamConfig(steps_per_epoch=3, image_budget=4, bucket_long_side=56, scenes_per_batch=1,
                   tuple=TupleConfig(long_side=56, check_long_side=96, check_level=0, step=4))


@pytest.fixture(scope="module")
def shard(tmp_path_factory):
    return make_shard(tmp_path_factory.mktemp("stream"), n_scenes=2, n_poses=5, width=128)


def test_k_schedule():
    np.testing.assert_allclose(k_probabilities(0), [0, 0, 1, 0, 0, 0, 0])
    np.testing.assert_allclose(k_probabilities(15), K_TARGET)
    np.testing.assert_allclose(k_probabilities(40), K_TARGET)
    p4 = [k_probabilities(e)[2] for e in range(16)]
    assert all(a >= b for a, b in zip(p4, p4[1:]))  # K = 4's share falls monotonically
    assert all(abs(k_probabilities(e).sum() - 1) < 1e-12 for e in range(20))
    with pytest.raises(ValueError, match="k_target"):
        k_probabilities(3, StreamConfig(k_target=(0.5, 0.5)))


def test_batch_contract(shard):
    s = TupleStream([shard], CFG)
    b = s.make_batch(0, 0)
    B, K = b["img"].shape[:2]
    assert K == 4 and B == 1  # first epoch: K = 4, floor(4 / 4) tuples
    h, w = b["img"].shape[-2:]
    assert h % 14 == 0 and w % 14 == 0
    assert b["rays"].shape == (B, K, h, w, 3) and b["depth"].shape == (B, K, h, w)
    assert b["mask"].dtype == torch.bool and b["is_pano"].dtype == torch.bool
    assert b["cam_R"].shape == (B, K, 3, 3) and b["cam_quat"].shape == (B, K, 4) and b["scale"].shape == (B,)
    assert set(b["meta"][0]) >= {"scene", "poses", "mode", "views", "index"}
    torch.testing.assert_close(b["cam_R"][:, 0], torch.eye(3).expand(B, 3, 3), atol=1e-6, rtol=0)


def _run(loader, n=None):
    out = []
    for b in loader:
        out.append(b.digest())
        if n is not None and len(out) == n:
            break
    return out


@pytest.fixture(scope="module")
def reference(shard):
    ref = StreamLoader(TupleStream([shard], CFG), num_workers=0)
    return _run(ref) + _run(ref)  # two epochs, in the main process


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:This DataLoader will create")
@pytest.mark.parametrize("workers", [1, 3])
def test_interrupt_and_resume_gives_the_same_batches(shard, reference, workers):
    want = reference
    assert len(want) == 6 and len(set(want)) == 6
    s1 = TupleStream([shard], CFG)
    l1 = StreamLoader(s1, num_workers=workers)
    got = _run(l1, n=2)
    state = l1.state_dict()
    assert state == {"fingerprint": s1.fingerprint, "seed": 0, "epoch": 0, "cursor": 2}
    s2 = TupleStream([shard], CFG)
    l2 = StreamLoader(s2, num_workers=workers)
    l2.load_state_dict(state)
    got += _run(l2) + _run(l2)
    assert got == want


def test_stream_over_http_gives_the_local_batches(shard, reference, tmp_path):
    root = tmp_path / "www"
    root.mkdir()
    (root / shard.name).write_bytes(shard.read_bytes())  # no sidecar: the reader takes the tail index
    with serve(root) as (base, handler):
        s = TupleStream([f"{base}/{shard.name}"], CFG)
        assert s.fingerprint == TupleStream([shard], CFG).fingerprint  # the content, not the address
        got = _run(StreamLoader(s, num_workers=0))
        assert handler.ranges  # read by byte ranges
    assert got == reference[:3]


def test_ranks_split_the_batches(shard):
    cfg = StreamConfig(**{**CFG.__dict__, "steps_per_epoch": 2})
    single = TupleStream([shard], cfg, rank=0, world_size=1)
    r0 = TupleStream([shard], cfg, rank=0, world_size=2)
    r1 = TupleStream([shard], cfg, rank=1, world_size=2)
    i0 = [m["index"] for b in r0 for m in b["meta"]]
    i1 = [m["index"] for b in r1 for m in b["meta"]]
    assert len(list(r0)) == len(list(r1)) == 2  # the same number of batches on every rank
    assert {tuple(x) for x in i0}.isdisjoint({tuple(x) for x in i1})
    assert [x[1] for x in i0] == [0, 2] and [x[1] for x in i1] == [1, 3]
    assert single.make_batch(0, 1).digest() == next(iter(r1)).digest()


def test_state_dict_checks_dataset_and_seed(shard, tmp_path):
    s = TupleStream([shard], CFG)
    with pytest.raises(ValueError, match="fingerprint"):
        s.load_state_dict({"fingerprint": "x", "seed": 0, "epoch": 0, "cursor": 0})
    with pytest.raises(ValueError, match="seed"):
        s.load_state_dict({"fingerprint": s.fingerprint, "seed": 9, "epoch": 0, "cursor": 0})
    with pytest.raises(ValueError, match="cursor"):
        s.load_state_dict({"fingerprint": s.fingerprint, "seed": 0, "epoch": 0})
    with pytest.raises(ValueError, match="rank"):
        TupleStream([shard], CFG, rank=2, world_size=2)


def test_sampling_log_has_a_line_per_tuple(shard, tmp_path):
    log = tmp_path / "log.jsonl"
    loader = StreamLoader(TupleStream([shard], CFG), num_workers=0, log_path=log)
    n = sum(len(b["meta"]) for b in loader)
    recs = read_log(log)
    assert len(recs) == n == 3
    for r in recs:
        assert {"scene", "poses", "mode", "views", "fallback", "covisibility", "index"} <= set(r)
        for v in r["views"]:
            assert {"model", "fov_deg", "roll_deg", "tilt_deg", "pp_offset", "aspect", "repair_steps"} <= set(v)


def test_stats_cli_plots_a_real_log(shard, tmp_path, capsys):
    from lenscope.cli import main

    log = tmp_path / "log.jsonl"
    loader = StreamLoader(TupleStream([shard], CFG), num_workers=0, log_path=log)
    for _ in loader:
        pass
    png = tmp_path / "stats.png"
    assert main(["stats", str(log), "--png", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "3 tuples, 12 views" in printed and "camera families: " in printed
    from lenscope.train.sampling_stats import summarise

    s = summarise(read_log(log))
    assert sum(s["model_share"].values()) + s["fallback_views"] == s["views"] == 12
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    assert main(["stats", str(empty), "--png", str(png)]) == 2
    assert main(["stats", str(tmp_path / "missing.jsonl"), "--png", str(png)]) == 2


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.filterwarnings("ignore:This DataLoader will create")
def test_worker_pools_start_and_stop_many_times_without_a_deadlock(shard):
    """Twenty pools of two workers, each started right after OpenCV's and torch's thread pools ran in
    this process (what made forked workers hang in ``cv2.setNumThreads``); the time limit is the
    watchdog."""
    import cv2

    cv2.setNumThreads(2)
    torch.set_num_threads(2)
    img = np.random.default_rng(0).random((512, 512, 3), dtype=np.float32)
    loader = StreamLoader(TupleStream([shard], CFG), num_workers=2)
    first = None
    for i in range(20):
        cv2.resize(img, (700, 700), interpolation=cv2.INTER_CUBIC)  # OpenCV's pool busy before each start
        torch.ones(256, 256) @ torch.ones(256, 256)
        digest = next(iter(loader)).digest()  # start the pool, take one batch, drop the pool
        first = first or digest
        assert digest == first, i
        loader.load_state_dict({**loader.state_dict(), "cursor": 0})


def test_k_range_and_buckets_apply_to_the_shard_stream(shard):
    cfg = StreamConfig(**{**CFG.__dict__, "k_min": 2, "k_max": 3, "k_first": 4, "image_budget": 6,
                          "buckets": ((28, 56),)})
    assert k_probabilities(0, cfg)[1] == 1.0  # K = 4 is out of range: epoch 0 uses the nearest, 3
    p = k_probabilities(5, cfg)
    assert p[2:].sum() == 0 and abs(p.sum() - 1) < 1e-12
    s = TupleStream([shard], cfg)
    for e in (0, 5):
        for g in range(3):
            b = s.make_batch(e, g)
            K = b["img"].shape[1]
            assert 2 <= K <= 3 and b["img"].shape[0] == 6 // K and tuple(b["img"].shape[-2:]) == (28, 56)


@pytest.mark.slow
def test_per_view_buckets_follow_a_fixed_pattern_and_train(shard):
    from lenscope.train.engine.stream import view_buckets
    from lenscope.train.losses import reconstruction_loss
    from lenscope.train.model import build_model

    buckets = ((28, 56), (42, 42), (56, 28), (42, 56))
    assert view_buckets(list(buckets), 3, 3) == [(42, 56), (28, 56), (42, 42)]
    cfg = StreamConfig(**{**CFG.__dict__, "k_min": 3, "k_max": 3, "image_budget": 6, "buckets": buckets,
                          "per_view_buckets": True})
    s = TupleStream([shard], cfg)
    b = s.make_batch(1, 0)
    K = len(b["img"])
    assert K == 3 and all(len(b[k]) == K for k in ("img", "rays", "depth", "mask", "weights"))
    shapes = [tuple(t.shape[-2:]) for t in b["img"]]
    first = buckets.index(shapes[0])
    assert shapes == view_buckets(list(buckets), first, K)
    for i, (h, w) in enumerate(shapes):
        assert b["img"][i].shape == (2, 3, h, w) and b["rays"][i].shape == (2, h, w, 3)
        assert b["mask"][i].dtype == torch.bool and b["weights"][i].shape == (2, h, w)
    assert b["cam_t"].shape == (2, K, 3) and b["aspect"].shape == (2, K)
    for m in b["meta"]:
        assert m["record"]["bucket"] == [list(x) for x in shapes]
    assert b.digest() == TupleStream([shard], cfg).make_batch(1, 0).digest()  # a pure function
    model = build_model("tiny", 0)
    loss, _ = reconstruction_loss(model(b["img"], b["aspect"], b["is_pano"]), b)
    loss.backward()
    assert torch.isfinite(loss) and model.encoder.model.patch_embed.proj.weight.grad.abs().sum() > 0
    # without the switch the same seeds give one bucket per batch, as before
    one = TupleStream([shard], StreamConfig(**{**cfg.__dict__, "per_view_buckets": False})).make_batch(1, 0)
    assert torch.is_tensor(one["img"]) and tuple(one["img"].shape[-2:]) == shapes[0]
