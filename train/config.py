"""Training configuration: TOML files (configs/*.toml) -> :class:`TrainConfig`.

Sections ``[model]``, ``[data]``, ``[optim]``, ``[run]``; every field is documented on its dataclass.
Unknown sections or fields are a :class:`lenscope.errors.UserError` naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lenscope.errors import UserError


@dataclass
class ModelSection:
    preset: str = "tiny"  #: ModelConfig preset ("tiny", "small", "mapanything")
    overrides: dict = field(default_factory=dict)  #: ModelConfig fields replacing the preset's
    init_checkpoint: str = ""  #: local checkpoint to start from (e.g. the public MapAnything weights)


@dataclass
class DataSection:
    source: str = "synthetic"  #: "synthetic" (ray-cast box rooms) or "shards" (lenscope.train.stream)
    shards: list = field(default_factory=list)  #: shard paths or URLs (source = "shards")
    batch_size: int = 2  #: synthetic: tuples per batch per rank (shards: set options.image_budget)
    k_min: int = 2  #: fewest views per tuple
    k_max: int = 3  #: most views per tuple
    buckets: list = field(default_factory=lambda: [[28, 56], [42, 42], [28, 42]])  #: (h, w) buckets (synthetic)
    pool: int = 0  #: synthetic only: cycle over this many distinct batches (0 = every batch new)
    options: dict = field(default_factory=dict)  #: shards: StreamConfig fields (e.g. image_budget) and num_workers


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


@dataclass
class TrainConfig:
    model: ModelSection = field(default_factory=ModelSection)
    data: DataSection = field(default_factory=DataSection)
    optim: OptimSection = field(default_factory=OptimSection)
    run: RunSection = field(default_factory=RunSection)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any], origin: str = "config") -> "TrainConfig":
        sections = {"model": ModelSection, "data": DataSection, "optim": OptimSection, "run": RunSection}
        unknown = set(d) - set(sections)
        if unknown:
            raise UserError(f"{origin}: unknown section [{sorted(unknown)[0]}]")
        built = {}
        for name, kind in sections.items():
            values = d.get(name, {})
            if not isinstance(values, dict):
                raise UserError(f"{origin}: [{name}] must be a table")
            names = {f.name: f for f in dataclasses.fields(kind)}
            for key in values:
                if key not in names:
                    raise UserError(f"{origin}: unknown field {name}.{key}")
            try:
                built[name] = kind(**values)
            except TypeError as exc:
                raise UserError(f"{origin}: [{name}]: {exc}") from exc
        cfg = cls(**built)
        cfg.validate(origin)
        return cfg

    def validate(self, origin: str = "config") -> None:
        def bad(field_: str, value: Any, why: str) -> UserError:
            return UserError(f"{origin}: {field_} = {value!r}: {why}")

        if self.data.source not in ("synthetic", "shards"):
            raise bad("data.source", self.data.source, "must be 'synthetic' or 'shards'")
        if self.data.source == "shards" and not self.data.shards:
            raise bad("data.shards", self.data.shards, "needs at least one shard")
        if self.data.batch_size < 1:
            raise bad("data.batch_size", self.data.batch_size, "must be >= 1")
        if not 1 <= self.data.k_min <= self.data.k_max:
            raise bad("data.k_min", self.data.k_min, "must satisfy 1 <= k_min <= k_max")
        for b in self.data.buckets:
            if len(b) != 2 or any(int(s) % 14 or int(s) <= 0 for s in b):
                raise bad("data.buckets", b, "each bucket is [h, w] with sides multiples of 14")
        for name in ("lr", "encoder_lr"):
            if getattr(self.optim, name) < 0:
                raise bad(f"optim.{name}", getattr(self.optim, name), "must be >= 0")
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


def load_config(path: str | Path) -> TrainConfig:
    """Read a TOML training config (a relative ``run.out_dir`` is relative to the working directory)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: config file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: invalid TOML: {exc}") from exc
    return TrainConfig.from_dict(raw, origin=str(path))
