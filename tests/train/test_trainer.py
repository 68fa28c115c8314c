"""Real training steps of the tiny model on ray-cast box-room batches (pinhole, fisheye, panorama)."""

import json
import math
from pathlib import Path

import pytest
import torch

from lenscope.cli import main
from lenscope.errors import UserError
from lenscope.train.box_rooms import SyntheticStream
from lenscope.train.config import TrainConfig, load_config
from lenscope.train.engine.sampling_log import read_log
from lenscope.train.model import build_model
from lenscope.train.schedule import lr_factor
from lenscope.train.trainer import Trainer, param_groups

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


def _cfg(out, steps, **data):
    d = {"image_budget": 6, "k_min": 2, "k_max": 3, "buckets": [[28, 56], [28, 42]], "pool": 6}
    d.update(data)
    return TrainConfig.from_dict({
        "data": d,
        "optim": {"lr": 2e-3, "encoder_lr": 1e-3, "epochs": 1, "steps_per_epoch": steps, "warmup_epochs": 0.1},
        "run": {"out_dir": str(out), "checkpoint_every": 1000, "bf16": False, "seed": 0},
    })


@pytest.mark.slow
def test_tiny_model_learns_with_panoramas_and_fisheyes(tmp_path):
    cfg = _cfg(tmp_path / "run", 50)
    stream = SyntheticStream(seed=0, image_budget=6, k_min=2, k_max=3, buckets=[(28, 56), (28, 42)], pool=6)
    kinds = {v["model"] for n in range(6) for m in stream.batch(n)["meta"] for v in m["views"]}
    assert {"pinhole", "fisheye", "equirect"} <= kinds
    assert any(stream.batch(n)["is_pano"].any() for n in range(6))
    rows = Trainer(cfg, stream=stream, progress=False).fit()
    losses = [r["loss"] for r in rows]
    assert len(losses) == 50 and all(math.isfinite(v) for v in losses)
    assert len({r["k"] for r in rows}) == 2  # variable K
    first, last = sum(losses[:5]) / 5, sum(losses[-5:]) / 5
    assert last < 0.7 * first, (first, last)
    log = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert len(log) == 51 and log[0].startswith("step,loss")
    assert (tmp_path / "run" / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_interrupt_and_resume_is_bit_identical(tmp_path):
    a = Trainer(_cfg(tmp_path / "a", 6), progress=False)
    a.fit(3)  # "interrupted" after step 3 (checkpoint at the stop)
    b = Trainer(_cfg(tmp_path / "a", 6), progress=False)  # a new process: resumes by itself
    assert b.step == 3 and b.resumed_from is not None
    b.fit()
    ref = Trainer(_cfg(tmp_path / "ref", 6), progress=False)
    ref.fit()
    for (name, x), y in zip(b.model.state_dict().items(), ref.model.state_dict().values()):
        assert torch.equal(x, y), name
    sa, sr = b.optimizer.state_dict()["state"], ref.optimizer.state_dict()["state"]
    assert all(torch.equal(sa[i]["exp_avg_sq"], sr[i]["exp_avg_sq"]) for i in sr)
    assert b.scheduler.get_last_lr() == ref.scheduler.get_last_lr()
    rows = (tmp_path / "a" / "log.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1", "2", "3", "4", "5", "6"]


def test_resume_refuses_another_dataset(tmp_path):
    Trainer(_cfg(tmp_path / "r", 4), progress=False).fit(1)
    with pytest.raises(UserError, match="dataset"):
        Trainer(_cfg(tmp_path / "r", 4, buckets=[[42, 42]]), progress=False)


def test_schedule_warmup_then_cosine_to_one_percent():
    assert lr_factor(0, 10, 110) == pytest.approx(0.1)
    assert lr_factor(9, 10, 110) == pytest.approx(1.0)
    assert lr_factor(10, 10, 110) == pytest.approx(1.0)
    assert lr_factor(60, 10, 110) == pytest.approx(0.01 + 0.99 * 0.5)  # half way: cos = 0
    assert lr_factor(110, 10, 110) == pytest.approx(0.01)
    assert lr_factor(500, 10, 110) == pytest.approx(0.01)


def test_encoder_has_its_own_learning_rate_and_no_decay_on_norms():
    groups = param_groups(build_model("tiny", 0), lr=1.6e-5, encoder_lr=8e-7, weight_decay=0.05)
    by = {g["name"]: g for g in groups}
    assert by["encoder"]["lr"] == 8e-7 and by["rest"]["lr"] == 1.6e-5
    assert by["encoder_nodecay"]["weight_decay"] == 0.0 and by["rest"]["weight_decay"] == 0.05


def test_presets_carry_the_papers_numbers():
    s2, s3 = load_config("configs/stage2.toml"), load_config("configs/stage3.toml")
    for c in (s2, s3):
        assert (c.optim.lr, c.optim.encoder_lr, c.optim.weight_decay, c.run.bf16) == (1.6e-5, 8e-7, 0.05, True)
        assert c.optim.final_lr_fraction == 0.01 and c.model.preset == "mapanything"
    assert (s2.optim.epochs, s2.optim.warmup_epochs, s3.optim.warmup_epochs) == (100, 15, 1)
    assert s2.data.options["per_view_buckets"] is True and "per_view_buckets" not in s3.data.options
    s1 = load_config("configs/stage1.toml")
    assert (s1.optim.lr, s1.optim.encoder_lr, s1.optim.epochs, s1.optim.warmup_epochs) == (1e-4, 5e-6, 35, 7)
    assert s1.data.options["tuple"]["direct_tuples"] == 1.0
    assert (s1.loss.solid_angle, s1.loss.ray, s1.loss.panorama_wrap) == (False, "robust", False)


def test_bad_config_names_the_field(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[optim]\nlr = 1e-4\nlearning_rate = 3\n")
    with pytest.raises(UserError, match="optim.learning_rate"):
        load_config(p)
    p.write_text("[data]\nbuckets = [[30, 56]]\n")
    with pytest.raises(UserError, match="data.buckets"):
        load_config(p)


def test_cli_train_and_interpolate(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[data]\nimage_budget = 6\nk_max = 3\nbuckets = [[28, 28]]\npool = 2\n[optim]\nlr = 1e-3\nencoder_lr = 1e-3\nsteps_per_epoch = 4\n'
                   f'[run]\nout_dir = "{tmp_path / "run"}"\ncheckpoint_every = 2\nbf16 = false\n')
    assert main(["train", str(cfg), "--no-progress"]) == 0
    ck = sorted((tmp_path / "run" / "checkpoints").glob("step_*.pt"))
    assert [c.name for c in ck] == ["step_000000002.pt", "step_000000004.pt"]
    out = tmp_path / "mix.pt"
    assert main(["interpolate", str(ck[0]), str(ck[1]), "--weights", "0.25", "0.75", "--out", str(out)]) == 0
    a, b, c = (torch.load(p, weights_only=False)["model"] for p in (ck[0], ck[1], out))
    name = "encoder.model.blocks.0.attn.qkv.weight"
    assert torch.allclose(c[name], 0.25 * a[name] + 0.75 * b[name], atol=1e-7)
    assert not torch.equal(a[name], b[name])
    assert main(["interpolate", str(ck[0]), str(ck[1]), "--weights", "0.5", "0.6", "--out", str(out)]) == 2


# ------------------------------------------------------------------ the tuple stream over a real shard
def _shard_cfg(out, shard, steps_per_epoch=2, epochs=2):
    return TrainConfig.from_dict({
        "data": {"source": "shards", "shards": [str(shard)],
                 "image_budget": 4, "k_max": 4, "bucket_long_side": 56,
                 "options": {"scenes_per_batch": 1,
                             "tuple": {"long_side": 56, "check_long_side": 96, "check_level": 0, "step": 4}}},
        "optim": {"lr": 2e-3, "encoder_lr": 1e-3, "epochs": epochs, "steps_per_epoch": steps_per_epoch},
        "run": {"out_dir": str(out), "checkpoint_every": 100, "bf16": False},
    })


@pytest.mark.slow
def test_stream_over_a_real_shard_trains_and_resumes_bit_identically(tmp_path):
    from tuple_scenes import make_shard

    shard = make_shard(tmp_path / "shard", n_scenes=2, n_poses=5, width=128)
    a = Trainer(_shard_cfg(tmp_path / "a", shard), progress=False)
    rows = a.fit(3)  # stops inside the second epoch
    assert all(math.isfinite(r["loss"]) for r in rows)
    b = Trainer(_shard_cfg(tmp_path / "a", shard), progress=False)
    assert b.step == 3
    b.fit()
    ref = Trainer(_shard_cfg(tmp_path / "ref", shard), progress=False)
    ref.fit()
    for (name, x), y in zip(b.model.state_dict().items(), ref.model.state_dict().values()):
        assert torch.equal(x, y), name
    # the sampling log beside the checkpoints: every tuple once, as in the uninterrupted run
    log, ref_log = read_log(tmp_path / "a" / "sampling.jsonl"), read_log(tmp_path / "ref" / "sampling.jsonl")
    assert log == ref_log and sorted({r["step"] for r in log}) == [1, 2, 3, 4]
    assert len({tuple(r["index"]) for r in log}) == len(log)
    assert (tmp_path / "a" / "sampling.png").read_bytes()[:4] == b"\x89PNG"
    other = make_shard(tmp_path / "other", n_scenes=1, n_poses=5, width=128)
    with pytest.raises(UserError, match="dataset"):
        Trainer(_shard_cfg(tmp_path / "a", other), progress=False)


@pytest.mark.slow
def test_ddp_under_torchrun_on_cpu(tmp_path):
    """Two gloo ranks under torchrun: one run, rank 0 writes checkpoints holding both ranks' stream states."""
    import os
    import socket
    import subprocess
    import sys
    from pathlib import Path

    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[data]\nimage_budget = 6\nk_max = 3\nbuckets = [[28, 28]]\npool = 2\n[optim]\nlr = 1e-3\nencoder_lr = 1e-3\nsteps_per_epoch = 2\n'
                   f'[run]\nout_dir = "{tmp_path / "run"}"\ncheckpoint_every = 2\nbf16 = false\n')
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    torchrun = Path(sys.executable).with_name("torchrun")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([str(torchrun), "--nproc_per_node", "2", "--master_addr", "127.0.0.1", "--master_port",
                          str(port), "-m", "lenscope.cli", "train", str(cfg), "--no-progress"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    ck = torch.load(tmp_path / "run" / "checkpoints" / "step_000000002.pt", weights_only=False)
    assert isinstance(ck["data_state"], list) and [s["index"] for s in ck["data_state"]] == [2, 2]


def test_the_panorama_wrap_switch(tmp_path):
    """[loss] panorama_wrap = false feeds every view to the dense head without the wrap."""
    stream = SyntheticStream(seed=0, image_budget=6, k_min=3, k_max=3, buckets=[(28, 56)], pool=1)
    batch = stream.batch(0)
    assert batch["is_pano"].any()
    cfg = _cfg(tmp_path / "a", 1)
    off = TrainConfig.from_dict({**cfg.to_dict(), "loss": {"panorama_wrap": False}})
    on, no_wrap = Trainer(cfg, stream=stream, progress=False), Trainer(off, stream=stream, progress=False)
    with torch.no_grad():
        wrapped, plain = on.predict(batch)["depth"], no_wrap.predict(batch)["depth"]
        direct = on.model(batch["img"], batch["aspect"], torch.zeros_like(batch["is_pano"]))["depth"]
    assert torch.equal(plain, direct)  # same seed, same weights: only the wrap differs
    pano = batch["is_pano"]
    assert not torch.allclose(wrapped[pano], plain[pano]) and torch.equal(wrapped[~pano], plain[~pano])
    with pytest.raises(UserError, match="loss.ray"):
        TrainConfig.from_dict({"loss": {"ray": "cosine"}})
    with pytest.raises(UserError, match="loss.wrap"):
        TrainConfig.from_dict({"loss": {"wrap": True}})


@pytest.mark.parametrize("data, message", [
    ({"source": "synthetic", "shards": ["out/shards"]}, "data.shards applies to source = 'shards' only"),
    ({"source": "synthetic", "num_workers": 2}, "data.num_workers applies to source = 'shards' only"),
    ({"source": "synthetic", "split": "train"}, "data.split applies"),
    ({"source": "shards", "shards": ["x"], "pool": 4}, "data.pool applies to source = 'synthetic' only"),
    ({"batch_size": 2}, "use data.image_budget"),
    ({"source": "shards", "shards": ["x"], "options": {"image_budget": 4}}, "set data.image_budget instead"),
    ({"source": "shards", "shards": ["x"], "options": {"num_workers": 4}}, "set data.num_workers instead"),
    ({"source": "shards", "shards": ["x"], "options": {"seed": 4}}, "set run.seed instead"),
    ({"source": "shards", "shards": ["x"], "options": {"frob": 1}}, "unknown field 'data.options.frob'"),
    ({"source": "shards", "shards": ["x"], "options": {"tuple": {"frob": 1}}}, "data.options.tuple"),
    ({"k_min": 1}, "2 <= k_min <= k_max <= 8"),
    ({"k_max": 9}, "2 <= k_min <= k_max <= 8"),
    ({"image_budget": 3, "k_max": 4}, "at least k_max"),
    ({"buckets": [[28, 30]]}, "multiples of 14"),
    ({"image_budget": "48"}, "data.image_budget = '48': must be an integer"),
    ({"split": "holdout", "source": "shards", "shards": ["x"]}, "data.split"),
])
def test_data_keys_mean_one_thing_or_are_refused(data, message):
    with pytest.raises(UserError, match=message.replace("(", r"\(").replace("[", r"\[")):
        TrainConfig.from_dict({"data": data})


def test_image_budget_k_range_and_buckets_drive_the_synthetic_stream_as_the_shard_stream():
    from lenscope.train.trainer import build_stream

    cfg = TrainConfig.from_dict({"data": {"image_budget": 7, "k_min": 3, "k_max": 3, "buckets": [[14, 42]]}})
    b = next(iter(build_stream(cfg, 0, 1)))
    assert tuple(b["img"].shape) == (2, 3, 3, 14, 42)  # floor(7 / 3) tuples of K = 3 in the one bucket
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg  # a checkpoint's config round-trips


def test_a_long_run_in_segments(tmp_path):
    """run.segment_epochs: each segment a new run from the last one's weights, schedule restarted,
    the data stream going on; a finished segment is skipped."""
    import csv

    from lenscope.train.segments import segment_configs, train_segments

    cfg = _cfg(tmp_path / "long", 2)
    cfg = TrainConfig.from_dict({**cfg.to_dict(), "optim": {**cfg.to_dict()["optim"], "epochs": 2.5,
                                                            "warmup_epochs": 0.5},
                                 "run": {**cfg.to_dict()["run"], "segment_epochs": 1.0}})
    segs = segment_configs(cfg)
    assert [s.optim.epochs for s in segs] == [1.0, 1.0, 0.5] and [s.run.data_epoch for s in segs] == [0, 1, 2]
    trainer, _ = train_segments(cfg, progress=False)
    doc = json.loads((tmp_path / "long" / "segments.json").read_text())
    assert [Path(s["final"]).name for s in doc["segments"]] == ["step_000000002.pt"] * 2 + ["step_000000001.pt"]
    lrs = []
    for i in range(3):
        with open(tmp_path / "long" / f"segment_{i:03d}" / "log.csv", newline="") as f:
            lrs.append([float(r["lr"]) for r in csv.DictReader(f)])
    assert lrs[0] == lrs[1]  # the schedule restarts: the same warm-up and decay in every full segment
    first = torch.load(doc["segments"][0]["final"], weights_only=False)["model"]
    seg1 = Trainer(segs[1].__class__.from_dict({**segs[1].to_dict(), "model": {
        **segs[1].to_dict()["model"], "init_checkpoint": doc["segments"][0]["final"]},
        "run": {**segs[1].to_dict()["run"], "out_dir": str(tmp_path / "probe")}}), progress=False)
    assert all(torch.equal(first[k], v) for k, v in seg1.model.state_dict().items())  # starts from segment 0
    mtime = (tmp_path / "long" / "segment_000" / "log.csv").stat().st_mtime_ns
    train_segments(cfg, progress=False)  # everything done: nothing is trained again
    assert (tmp_path / "long" / "segment_000" / "log.csv").stat().st_mtime_ns == mtime
