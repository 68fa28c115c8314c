"""Training configuration: TOML files (configs/*.toml) -> :class:`TrainConfig`.

Sections ``[model]``, ``[data]``, ``[optim]``, ``[run]``, ``[loss]``; every field is documented on its dataclass.
Unknown sections or fields are a :class:`lenscope.errors.UserError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lenscope.checks import field_error
from lenscope.config_io import load_dataclass, read_table
from lenscope.errors import UserError


@dataclass
class ModelSection:
    preset: str = "tiny"  #: ModelConfig preset ("tiny", "small", "mapanything")
    overrides: dict = field(default_factory=dict)  #: ModelConfig fields replacing the preset's
    init_checkpoint: str = ""  #: local checkpoint to start from (e.g. the public MapAnything weights)
    activation_checkpointing: str = "none"  #: blocks recomputed in backward: none, all, or e.g. "encoder:0-11,info"


@dataclass
class DataSection:
    source: str = "synthetic"  #: "synthetic" (ray-cast box rooms) or "shards" (lenscope.train.engine.stream)
    shards: list = field(default_factory=list)  #: shards: shard files, dataset folders, manifests, globs or URLs
    split: str = "all"  #: shards: "all", "train", "val" or "test" (the dataset's splits.json, else computed)
    image_budget: int = 48  #: images per batch per rank: floor(image_budget / K) tuples of K views
    k_min: int = 2  #: fewest views per tuple (2..8)
    k_max: int = 8  #: most views per tuple (2..8)
    buckets: list = field(default_factory=list)  #: (h, w) input shapes, multiples of 14 (empty: the ten buckets)
    bucket_long_side: int = 518  #: long side of the ten buckets when ``buckets`` is empty (multiple of 14)
    num_workers: int = 0  #: shards: DataLoader worker processes (0: batches are made in the training process)
    pool: int = 0  #: synthetic: cycle over this many distinct batches (0 = every batch new)
    options: dict = field(default_factory=dict)  #: shards: further StreamConfig fields (e.g. ramp_epochs, tuple)
    #: per-pixel labels every view carries (any of "normal", "semantic", "instance", "albedo"; shards must
    #: have them, synthetic box rooms get two labelled boxes); empty for none
    labels: list = field(default_factory=list)


#: keys of [data] that only one source can use
SOURCE_ONLY = {"shards": "shards", "split": "shards", "num_workers": "shards", "options": "shards",
               "pool": "synthetic"}
#: former keys and what replaced them
RENAMED = {"data.batch_size": "data.image_budget (images per batch; floor(image_budget / K) tuples)"}


@dataclass
class OptimSection:
    lr: float = 1.6e-5  #: peak learning rate of everything but the encoder
    encoder_lr: float = 8e-7  #: peak learning rate of the image encoder
    weight_decay: float = 0.05  #: AdamW weight decay (not on biases, norms, tokens, LayerScale)
    betas: list = field(default_factory=lambda: [0.9, 0.95])  #: AdamW betas
    grad_clip: float = 1.0  #: max gradient norm (0 = off)
    epochs: float = 1.0  #: schedule length in epochs
    steps_per_epoch: int = 416  #: optimiser steps per epoch (per rank)
    warmup_epochs: float = 0.0  #: linear warm-up length in epochs
    final_lr_fraction: float = 0.01  #: cosine decays to this fraction of the peak

    @property
    def total_steps(self) -> int:
        return max(int(round(self.epochs * self.steps_per_epoch)), 1)

    @property
    def warmup_steps(self) -> int:
        return min(int(round(self.warmup_epochs * self.steps_per_epoch)), self.total_steps)


@dataclass
class RunSection:
    out_dir: str = "runs/tiny"  #: checkpoints and logs (relative to the working directory)
    seed: int = 0  #: model init and data stream seed
    checkpoint_every: int = 100  #: steps between checkpoints (and one at the end)
    keep_checkpoints: int = 3  #: newest checkpoints kept
    log_every: int = 1  #: steps between log rows
    bf16: bool = True  #: bf16 autocast (GPU only; the CPU runs fp32)
    device: str = "auto"  #: "auto", "cpu" or "cuda"
    max_steps: int = 0  #: stop after this many steps (0 = the whole schedule)
    segment_epochs: float = 0.0  #: > 0: train in segments of at most this many epochs, each a new run (schedule restarted) from the last one's weights
    data_epoch: int = 0  #: the data stream's first epoch (a later segment continues the stream where the last one ended)


@dataclass
class LossSection:
    solid_angle: bool = True  #: Eq. 2 solid-angle weights (Stage 3); false: every pixel weighs 1 (Stage 2)
    ray: str = "vmf"  #: ray term: "vmf" (Eq. 3, Stage 3) or "robust" (MapAnything's, Stage 2)
    panorama_wrap: bool = True  #: wrap the dense head's token grid on panoramas (Stage 3); false: no wrap

    def loss_config(self):
        """The :class:`lenscope.train.losses.LossConfig` of these switches (other fields: Eq. 4's)."""
        from lenscope.train.losses import LossConfig

        return LossConfig(solid_angle=self.solid_angle, ray=self.ray, panorama_wrap=self.panorama_wrap)


@dataclass
class TrainConfig:
    model: ModelSection = field(default_factory=ModelSection)
    data: DataSection = field(default_factory=DataSection)
    optim: OptimSection = field(default_factory=OptimSection)
    run: RunSection = field(default_factory=RunSection)
    loss: LossSection = field(default_factory=LossSection)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], origin: str = "config") -> "TrainConfig":
        """Build and check a config from its sections' tables; UserError naming ``origin`` and the field."""
        cfg = load_dataclass(cls, d, origin=origin, hints=RENAMED)
        default = DataSection()
        for key in d.get("data", {}):
            needs = SOURCE_ONLY.get(key)
            if needs is not None and needs != cfg.data.source and getattr(cfg.data, key) != getattr(default, key):
                raise UserError(f"{origin}: data.{key} applies to source = {needs!r} only, "
                                f"not to source = {cfg.data.source!r}")
        cfg.validate(origin)
        return cfg

    def validate(self, origin: str = "config") -> None:
        """UserError ``"{origin}: field = value: why"`` for the first value out of its range."""
        def bad(field_: str, value: Any, why: str) -> UserError:
            return field_error(field_, value, why, origin=origin)

        if self.data.source not in ("synthetic", "shards"):
            raise bad("data.source", self.data.source, "must be 'synthetic' or 'shards'")
        d = self.data
        if d.source == "shards" and not d.shards:
            raise bad("data.shards", d.shards, "needs at least one shard, dataset folder, manifest or glob")
        if any(not isinstance(e, str) or not e for e in d.shards):
            raise bad("data.shards", d.shards, "every entry is a non-empty string (a path, glob or URL)")
        if d.split not in ("all", "train", "val", "test"):
            raise bad("data.split", d.split, "must be 'all', 'train', 'val' or 'test'")
        if not 2 <= d.k_min <= d.k_max <= 8:
            raise bad("data.k_min", [d.k_min, d.k_max], "k_min and k_max must satisfy 2 <= k_min <= k_max <= 8")
        if d.image_budget < d.k_max:
            raise bad("data.image_budget", d.image_budget, f"must be at least k_max = {d.k_max} (one tuple)")
        for b in d.buckets:
            if not isinstance(b, list) or len(b) != 2 or \
                    any(not isinstance(v, int) or isinstance(v, bool) or v % 14 or v <= 0 for v in b):
                raise bad("data.buckets", b, "each bucket is [h, w] with sides positive multiples of 14")
        if d.bucket_long_side <= 0 or d.bucket_long_side % 14:
            raise bad("data.bucket_long_side", d.bucket_long_side, "must be a positive multiple of 14")
        if d.num_workers < 0:
            raise bad("data.num_workers", d.num_workers, "must be >= 0")
        if d.pool < 0:
            raise bad("data.pool", d.pool, "must be >= 0")
        if d.labels:  # (the engine imported only when asked for labels)
            from lenscope.train.engine.resample.labels import LABELS

            unknown = [n for n in d.labels if n not in LABELS]
            if unknown:
                raise bad("data.labels", d.labels, f"unknown label {unknown[0]!r} (known: {', '.join(LABELS)})")
            if len(set(d.labels)) != len(d.labels):
                raise bad("data.labels", d.labels, "names a label twice")
        if d.source == "shards":
            from lenscope.train.engine.stream import stream_config

            stream_config(self, origin)  # refuses unknown or misplaced data.options keys
        if self.loss.ray not in ("vmf", "robust"):
            raise bad("loss.ray", self.loss.ray, "must be 'vmf' or 'robust'")
        o = self.optim
        for name in ("lr", "encoder_lr", "weight_decay", "grad_clip"):
            if getattr(o, name) < 0:
                raise bad(f"optim.{name}", getattr(o, name), "must be >= 0")
        if len(o.betas) != 2 or any(not isinstance(b, (int, float)) or not 0 <= b < 1 for b in o.betas):
            raise bad("optim.betas", o.betas, "must be two numbers in [0, 1)")
        if o.epochs <= 0:
            raise bad("optim.epochs", o.epochs, "must be > 0")
        if not 0 <= o.final_lr_fraction <= 1:
            raise bad("optim.final_lr_fraction", o.final_lr_fraction, "must be in [0, 1]")
        for name in ("keep_checkpoints", "log_every"):
            if getattr(self.run, name) < 1:
                raise bad(f"run.{name}", getattr(self.run, name), "must be >= 1")
        if self.run.max_steps < 0:
            raise bad("run.max_steps", self.run.max_steps, "must be >= 0")
        if self.run.segment_epochs < 0:
            raise bad("run.segment_epochs", self.run.segment_epochs, "must be >= 0 (0: one run)")
        if self.run.data_epoch < 0:
            raise bad("run.data_epoch", self.run.data_epoch, "must be >= 0")
        if self.optim.steps_per_epoch < 1:
            raise bad("optim.steps_per_epoch", self.optim.steps_per_epoch, "must be >= 1")
        if self.optim.warmup_epochs < 0 or self.optim.warmup_epochs > self.optim.epochs:
            raise bad("optim.warmup_epochs", self.optim.warmup_epochs, "must be in [0, epochs]")
        if self.run.device not in ("auto", "cpu", "cuda"):
            raise bad("run.device", self.run.device, "must be 'auto', 'cpu' or 'cuda'")
        if self.run.checkpoint_every < 1:
            raise bad("run.checkpoint_every", self.run.checkpoint_every, "must be >= 1")
        from lenscope.train.model import PRESETS

        if self.model.preset not in PRESETS:
            raise bad("model.preset", self.model.preset, f"must be one of {sorted(PRESETS)}")
        from lenscope.train.model import ModelConfig, model_config, parse_block_ranges

        known = {f.name for f in dataclasses.fields(ModelConfig)}
        for key in self.model.overrides:
            if key not in known:
                raise bad(f"model.overrides.{key}", self.model.overrides[key], "not a ModelConfig field")
        try:
            mc = model_config(self.model.preset, **self.model.overrides)
        except (TypeError, ValueError) as exc:
            raise bad("model.overrides", self.model.overrides, str(exc)) from None
        try:
            parse_block_ranges(self.model.activation_checkpointing, mc.enc_depth, mc.info_depth)
        except ValueError as exc:
            raise bad("model.activation_checkpointing", self.model.activation_checkpointing, str(exc)) from None
        if self.model.init_checkpoint and not Path(self.model.init_checkpoint).is_file():
            raise bad("model.init_checkpoint", self.model.init_checkpoint, "no such file")


def load_config(path: str | Path) -> TrainConfig:
    """Read a TOML training config (a relative ``run.out_dir`` is relative to the working directory)."""
    return TrainConfig.from_dict(read_table(path, toml_only=True), origin=str(path))
