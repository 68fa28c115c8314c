"""Long runs in segments (paper, Appendix A: the long Stage-3 run trains in segments of at most 125
epochs; each segment is a new run started from the weights of the one before, so the learning-rate
schedule, warm-up included, restarts in every segment).

Segment ``i`` of a run in ``out_dir`` trains in ``out_dir/segment_<iii>``, for ``segment_epochs``
epochs (the last one for what is left), from the newest checkpoint of segment ``i - 1`` (its model
weights only). Its data stream starts at the epoch where the last one ended, so the tuples go on
rather than repeat. A finished segment is skipped; an interrupted one resumes from its own newest
checkpoint; ``segments.json`` in ``out_dir`` lists every segment and its final checkpoint.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

from lenscope.atomic import write_json
from lenscope.train.checkpoint import checkpoint_path, latest_checkpoint
from lenscope.train.config import TrainConfig


def segment_configs(cfg: TrainConfig) -> list[TrainConfig]:
    """The configs of the segments of ``cfg`` (one, unchanged, when ``run.segment_epochs`` is 0 or
    covers the whole run). ``init_checkpoint`` of segment i > 0 is filled in by :func:`train_segments`."""
    seg, total = cfg.run.segment_epochs, cfg.optim.epochs
    if seg <= 0 or seg >= total:
        return [cfg]
    n = math.ceil(total / seg - 1e-9)
    out = []
    for i in range(n):
        c = copy.deepcopy(cfg)
        c.optim.epochs = min(seg, total - i * seg)
        c.optim.warmup_epochs = min(cfg.optim.warmup_epochs, c.optim.epochs)
        c.run.out_dir = str(Path(cfg.run.out_dir) / f"segment_{i:03d}")
        c.run.segment_epochs = 0.0
        c.run.data_epoch = cfg.run.data_epoch + int(round(i * seg))
        out.append(c)
    return out


def train_segments(cfg: TrainConfig, max_steps: int | None = None, progress: bool = True) -> tuple[object, list[dict]]:
    """Train every segment of ``cfg`` in order; returns the last segment's Trainer and the rows it
    logged. ``max_steps`` stops inside the segment that reaches it (counted per segment)."""
    from lenscope.train.trainer import Trainer

    segments = segment_configs(cfg)
    if len(segments) == 1:
        trainer = Trainer(cfg, progress=progress)
        return trainer, trainer.fit(max_steps)
    record, trainer, rows, previous = [], None, [], None
    for i, c in enumerate(segments):
        if previous is not None:
            c.model.init_checkpoint = str(previous)
        final = checkpoint_path(c.run.out_dir, c.optim.total_steps)
        if final.is_file() and final.with_name(final.name + ".sha256").is_file():
            previous = final
        else:
            trainer = Trainer(c, progress=progress)
            trainer._say(f"segment {i + 1} of {len(segments)}: {c.optim.epochs:g} epochs in {c.run.out_dir}")
            rows = trainer.fit(max_steps)
            previous = latest_checkpoint(c.run.out_dir)
            if trainer.step < c.optim.total_steps:  # stopped early (max_steps): the next segment waits
                break
        record.append({"segment": i, "out_dir": c.run.out_dir, "epochs": c.optim.epochs,
                       "data_epoch": c.run.data_epoch, "final": str(previous)})
    if trainer is None or trainer.is_main:
        write_json(Path(cfg.run.out_dir) / "segments.json", {"segments": record})
    return trainer, rows
