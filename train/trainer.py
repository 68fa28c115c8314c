"""The fine-tuning loop: AdamW with a separate encoder rate, warm-up + cosine, bf16 autocast on GPU,
gradient clipping, variable-K batches, DDP under torchrun, resumable checkpoints, tqdm + CSV
(+ TensorBoard when installed) logs.

Data comes from a *stream*: an iterable of batches (docs/tuples.md) with ``state_dict()``,
``load_state_dict(state)`` and a ``fingerprint`` string attribute. ``lenscope.train.engine.stream`` provides
the shard-backed one (rank-aware: it is built with ``rank`` and ``world_size``, so no
DistributedSampler); :class:`lenscope.train.box_rooms.SyntheticStream` renders tiny ray-cast box
rooms for CPU runs and tests. The run's log is :mod:`lenscope.train.run_log`.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import torch

from lenscope.errors import UserError
from lenscope.train.batch import Batch
from lenscope.train.box_rooms import SyntheticStream
from lenscope.train.checkpoint import (
    check_fingerprint,
    checkpoint_path,
    latest_checkpoint,
    load_checkpoint,
    prune_checkpoints,
    save_checkpoint,
)
from lenscope.train.config import TrainConfig
from lenscope.train.losses import reconstruction_loss
from lenscope.train.model import (
    LenscopeMapAnything,
    build_model,
    load_checkpoint_by_name,
    model_config,
    set_activation_checkpointing,
)
from lenscope.train.run_log import RunLogger, plot_log
from lenscope.train.schedule import warmup_cosine

# ----------------------------------------------------------------------------------------------------
# Trainer
# ----------------------------------------------------------------------------------------------------
#: the sampling log beside the checkpoints (one per rank under DDP: sampling-rank<r>.jsonl)
SAMPLING_LOG = "sampling.jsonl"
_NO_DECAY = ("bias", "gamma", "cls_token", "pos_embed", "scale_token")


def param_groups(model: LenscopeMapAnything, lr: float, encoder_lr: float, weight_decay: float) -> list[dict]:
    """AdamW groups: encoder / rest x decay / no decay (biases, norms, tokens, LayerScale)."""
    groups = {(enc, dec): [] for enc in (True, False) for dec in (True, False)}
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        leaf = name.rsplit(".", 1)[-1]
        decay = p.ndim > 1 and leaf not in _NO_DECAY
        groups[(name.startswith("encoder."), decay)].append(p)
    out = []
    for (enc, dec), params in groups.items():
        if params:
            out.append({"params": params, "lr": encoder_lr if enc else lr, "weight_decay": weight_decay if dec else 0.0,
                        "name": f"{'encoder' if enc else 'rest'}{'' if dec else '_nodecay'}"})
    return out


def _dist_env() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def build_stream(cfg: TrainConfig, rank: int, world_size: int):
    """The data stream named by ``cfg.data`` (the same keys mean the same for both sources)."""
    d = cfg.data
    if d.source == "synthetic":
        from lenscope.train.engine import buckets as bk

        buckets = [tuple(b) for b in d.buckets] or bk.buckets(d.bucket_long_side)
        stream = SyntheticStream(seed=cfg.run.seed, image_budget=d.image_budget, k_min=d.k_min, k_max=d.k_max,
                                 buckets=buckets, pool=d.pool, rank=rank, world_size=world_size,
                                 labels=tuple(d.labels), objects=2 if d.labels else 0)
        stream.index = cfg.run.data_epoch * cfg.optim.steps_per_epoch
        return stream
    from lenscope.train.engine import stream as stream_mod

    ts = stream_mod.TupleStream(list(d.shards), stream_mod.stream_config(cfg), rank=rank, world_size=world_size,
                                split=d.split, epoch=cfg.run.data_epoch)
    loader = stream_mod.StreamLoader(ts, num_workers=d.num_workers)
    loader.fingerprint = ts.fingerprint
    return loader


def forever(stream):
    """Batches from ``stream`` without end (an epoch-wise iterable is iterated again and again)."""
    while True:
        empty = True
        for batch in stream:
            empty = False
            yield batch
        if empty:
            raise UserError("the data stream yielded no batch")


class Trainer:
    """One training run in ``cfg.run.out_dir``; resumes from the newest checkpoint there by itself."""

    def __init__(self, cfg: TrainConfig, stream=None, progress: bool = True):
        self.cfg = cfg
        self.rank, self.world_size, local_rank = _dist_env()
        self.distributed = self.world_size > 1
        want = cfg.run.device
        use_cuda = torch.cuda.is_available() and want in ("auto", "cuda")
        if want == "cuda" and not torch.cuda.is_available():
            raise UserError("run.device = 'cuda' but no CUDA device is available")
        if self.distributed and not torch.distributed.is_initialized():
            torch.distributed.init_process_group(backend="nccl" if use_cuda else "gloo")
        self.device = torch.device(f"cuda:{local_rank}" if use_cuda else "cpu")
        if use_cuda:
            torch.cuda.set_device(self.device)
        self.amp = use_cuda and cfg.run.bf16
        self.loss_cfg = cfg.loss.loss_config()
        self.out_dir = Path(cfg.run.out_dir)
        self.is_main = self.rank == 0
        self.progress = progress and self.is_main
        self.model = build_model(model_config(cfg.model.preset, **cfg.model.overrides), seed=cfg.run.seed)
        if cfg.model.init_checkpoint:
            report = load_checkpoint_by_name(self.model, cfg.model.init_checkpoint)
            self._say(f"init from {cfg.model.init_checkpoint}: {report.summary()}")
        set_activation_checkpointing(self.model, cfg.model.activation_checkpointing)
        self.model.to(self.device)
        self.net = self.model
        if self.distributed:
            self.net = torch.nn.parallel.DistributedDataParallel(
                self.model, device_ids=[self.device.index] if use_cuda else None)
        o = cfg.optim
        self.optimizer = torch.optim.AdamW(param_groups(self.model, o.lr, o.encoder_lr, o.weight_decay),
                                           betas=tuple(o.betas))
        self.scheduler = warmup_cosine(self.optimizer, o.warmup_steps, o.total_steps, o.final_lr_fraction)
        self.stream = stream if stream is not None else build_stream(cfg, self.rank, self.world_size)
        if stream is None and cfg.data.source == "shards":
            self._warm_up_engine()
        self.step = 0
        self.resumed_from: Path | None = None
        self._resume()
        from lenscope.train.engine.sampling_log import SamplingLog

        name = SAMPLING_LOG if self.world_size == 1 else SAMPLING_LOG.replace(".jsonl", f"-rank{self.rank}.jsonl")
        self.sampling = SamplingLog(self.out_dir / name)
        self.sampling.keep_until_step(self.step)  # a crash after the checkpoint logged tuples that come again

    # -- bookkeeping --------------------------------------------------------------------------------
    def _say(self, msg: str) -> None:
        if self.is_main:
            print(f"lenscope train: {msg}", file=sys.stderr)

    def _warm_up_engine(self) -> None:
        """Compile the tuple engine's passes here, announced, before the DataLoader workers start:
        they then load them from numba's cache instead of each compiling them inside its first batch."""
        from lenscope.train.engine import warmup

        self._say(warmup.ANNOUNCE)
        res = warmup.warm_up(self.stream.stream.config.tuple, seed=self.cfg.run.seed)
        if res is not None:
            self._say(res.summary())

    def _resume(self) -> None:
        path = latest_checkpoint(self.out_dir)
        if path is None:
            return
        ck = load_checkpoint(path)
        check_fingerprint(ck, self.stream.fingerprint, path)
        self.model.load_state_dict(ck["model"])
        self.optimizer.load_state_dict(ck["optimizer"])
        self.scheduler.load_state_dict(ck["scheduler"])
        torch.set_rng_state(ck["rng"]["torch"])
        if ck["rng"].get("cuda") is not None and self.device.type == "cuda":
            torch.cuda.set_rng_state(ck["rng"]["cuda"], self.device)
        states = ck["data_state"]
        self.stream.load_state_dict(states[self.rank] if isinstance(states, list) else states)
        self.step = int(ck["step"])
        self.resumed_from = path
        self._say(f"resumed from {path} at step {self.step}")

    def _gather_data_states(self):
        state = self.stream.state_dict()
        if not self.distributed:
            return state
        out = [None] * self.world_size
        torch.distributed.all_gather_object(out, state)
        return out

    def save(self) -> Path | None:
        data_state = self._gather_data_states()
        if not self.is_main:
            return None
        state = {
            "step": self.step, "model": self.model.state_dict(), "model_config": self.model.cfg.to_dict(),
            "optimizer": self.optimizer.state_dict(), "scheduler": self.scheduler.state_dict(),
            "rng": {"torch": torch.get_rng_state(),
                    "cuda": torch.cuda.get_rng_state(self.device) if self.device.type == "cuda" else None},
            "data_state": data_state, "fingerprint": self.stream.fingerprint, "config": self.cfg.to_dict(),
        }
        path = save_checkpoint(checkpoint_path(self.out_dir, self.step), state)
        prune_checkpoints(self.out_dir, self.cfg.run.keep_checkpoints)
        return path

    # -- one step -----------------------------------------------------------------------------------
    def predict(self, batch: Batch) -> dict:
        """The network's outputs for a batch on the device; panoramas get the wrap only when
        ``[loss] panorama_wrap`` is on."""
        wrap = batch.is_pano if self.loss_cfg.panorama_wrap else torch.zeros_like(batch.is_pano)
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.amp):
            return self.net(batch.img, batch.aspect, wrap)

    def train_step(self, batch: Batch) -> dict[str, float]:
        self.net.train()
        batch = batch.to(self.device)
        pred = self.predict(batch)
        loss, terms = reconstruction_loss(pred, batch, self.loss_cfg)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite loss at step {self.step}: "
                                     + ", ".join(f"{k}={v.item():.4g}" for k, v in terms.items()))
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        gnorm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.optim.grad_clip or float("inf"))
        self.optimizer.step()
        self.scheduler.step()
        self.step += 1
        if self.distributed:  # log the mean over ranks
            loss = loss.detach().clone()
            torch.distributed.all_reduce(loss)
            loss /= self.world_size
        row = {"step": self.step, "loss": loss.item(), "grad_norm": float(gnorm), "k": batch.k,
               "lr": self.optimizer.param_groups[-1]["lr"]}
        row.update({f"loss_{k}": v.item() for k, v in terms.items()})
        return row

    # -- the loop -----------------------------------------------------------------------------------
    def fit(self, max_steps: int | None = None) -> list[dict]:
        """Train until ``max_steps`` (default ``run.max_steps`` or the whole schedule); returns the rows
        logged in this call."""
        total = self.cfg.optim.total_steps
        stop = max_steps or self.cfg.run.max_steps or total
        stop = min(stop, total)
        logger = RunLogger(self.out_dir, self.step, enabled=self.is_main)
        rows = []
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=stop, initial=self.step, desc="train", unit="step", dynamic_ncols=True)
        batches = forever(self.stream)
        try:
            while self.step < stop:
                batch = next(batches)
                row = self.train_step(batch)
                self.sampling.write({**m["record"], "step": self.step} for m in batch.meta if "record" in m)
                rows.append(row)
                if self.step % self.cfg.run.log_every == 0 or self.step == stop:
                    logger.log(row)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(loss=f"{row['loss']:.4f}", k=row["k"])
                if self.step % self.cfg.run.checkpoint_every == 0 or self.step == stop:
                    self.save()
        finally:
            if bar is not None:
                bar.close()
            logger.close()
        if self.is_main and logger.path.exists():
            plot_log(logger.path, self.out_dir / "loss.png")
        if self.is_main and self.sampling.path.exists():
            from lenscope.train.engine.sampling_log import read_log
            from lenscope.train.sampling_stats import plot, summarise

            plot(summarise(read_log(self.sampling.path)), self.sampling.path.with_suffix(".png"))
        return rows

