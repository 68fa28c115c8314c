"""The tuple stream: a deterministic, resumable torch ``IterableDataset`` of batches (docs/tuples.md).

Batches are numbered per epoch: global batch ``g`` belongs to DDP rank ``g % world_size`` and each
rank gets exactly ``steps_per_epoch`` of them (no rank runs out first, so no end-of-epoch hang).
Inside a rank, DataLoader worker ``w`` of ``n`` builds the rank's batches ``w, w + n, ...``; the
DataLoader hands them out round-robin, i.e. in order. Everything random in batch ``g`` comes from
``counter_rng(fingerprint, seed, epoch, "batch", g)`` (tuple size K and bucket) and
``counter_rng(fingerprint, seed, epoch, "tuple", g, j)`` (tuple j), so the stream is a pure
function of (dataset fingerprint, seed, epoch, index) for any number of workers and ranks.

Scenes: an epoch visits the scenes in a permutation drawn from ``(fingerprint, seed, epoch)``;
batch g uses ``scenes_per_batch`` consecutive scenes of it, so a worker keeps to a few scenes at a
time and the reader's and the panorama cache's byte-bounded LRUs hit.

Tuple sizes: the first epoch uses K = 4 only, then a cosine ramp over ``ramp_epochs`` epochs moves
the distribution to the target shares (K = 2..8: 0.08, 0.12, 0.15, 0.18, 0.18, 0.15, 0.14); a
batch holds ``floor(image_budget / K)`` tuples; the bucket is drawn per batch.

Resume: ``state_dict()`` is ``{fingerprint, seed, epoch, cursor}`` with ``cursor`` the number of
this rank's batches of the epoch already consumed (kept up to date by :class:`StreamLoader`);
``load_state_dict`` continues with exactly the batches that would have followed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterator, Sequence

import numpy as np

from lenscope.train.engine import buckets as bk
from lenscope.train.engine.rng import counter_rng
from lenscope.train.engine.tuples import LabelsMissing, PanoramaCache, TupleConfig, make_tuple, require_labels

if TYPE_CHECKING:  # the batches need torch; the engine itself does not
    from lenscope.train.batch import Batch

K_VALUES = (2, 3, 4, 5, 6, 7, 8)
K_TARGET = (0.08, 0.12, 0.15, 0.18, 0.18, 0.15, 0.14)

try:  # torch is a training dependency; the stream is a torch dataset when it is installed
    from torch.utils.data import IterableDataset as _Base
except ImportError:  # pragma: no cover - torch missing
    _Base = object


@dataclass(frozen=True)
class StreamConfig:
    """Parameters of the stream (defaults: the paper's Appendix B)."""

    seed: int = 0  #: stream seed (with the dataset fingerprint, epoch and index: every draw)
    steps_per_epoch: int = 416  #: batches per rank and epoch
    image_budget: int = 48  #: images per batch: floor(image_budget / K) tuples
    k_first: int = 4  #: the only tuple size of the first epoch (clamped into [k_min, k_max])
    k_min: int = 2  #: fewest views per tuple (2..8): shares of smaller K are dropped
    k_max: int = 8  #: most views per tuple (2..8): shares of larger K are dropped
    k_target: tuple[float, ...] = K_TARGET  #: target shares of K = 2..8
    ramp_epochs: int = 15  #: cosine ramp length (epochs) from K = 4 to the target shares
    scenes_per_batch: int = 2  #: scenes one batch draws its tuples from
    bucket_long_side: int = 518  #: long side of the ten buckets (multiple of 14)
    buckets: tuple[tuple[int, int], ...] = ()  #: (h, w) buckets replacing the ten (empty: the ten)
    per_view_buckets: bool = False  #: Stage 2: view i of every tuple of a batch gets bucket (b + i) mod n
    cache_bytes: int = 1 << 30  #: per worker: decoded panorama cache (and the reader's)
    tuple: TupleConfig = field(default_factory=TupleConfig)  #: one tuple's parameters


#: StreamConfig fields that [data] sets directly (not through data.options)
DATA_KEYS = ("image_budget", "k_min", "k_max", "buckets", "bucket_long_side")
#: StreamConfig fields that other sections set
RUN_KEYS = {"seed": "run.seed", "steps_per_epoch": "optim.steps_per_epoch"}


def stream_config(cfg: Any, origin: str = "config") -> StreamConfig:
    """The :class:`StreamConfig` of a training config (``lenscope.train.config.TrainConfig``):
    ``[data]`` keys mean what they mean for the synthetic stream; ``data.options`` may set the other
    StreamConfig fields (a ``tuple`` table sets TupleConfig fields). UserError naming a bad key."""
    from lenscope.config_io import load_dataclass
    from lenscope.errors import UserError

    d = cfg.data
    opts = dict(d.options)
    for key in sorted(opts):  # fields that another section or [data] itself sets
        if key in DATA_KEYS or key == "num_workers":
            raise UserError(f"{origin}: data.options.{key}: set data.{key} instead")
        if key in RUN_KEYS:
            raise UserError(f"{origin}: data.options.{key}: set {RUN_KEYS[key]} instead")
    if isinstance(opts.get("tuple"), dict) and "labels" in opts["tuple"]:
        raise UserError(f"{origin}: data.options.tuple.labels: set data.labels instead")
    labels = list(getattr(d, "labels", []) or [])
    if labels:
        opts["tuple"] = {**opts.get("tuple", {}), "labels": labels}
    table = {**opts, "seed": cfg.run.seed, "steps_per_epoch": cfg.optim.steps_per_epoch,
             "image_budget": d.image_budget, "k_min": d.k_min, "k_max": d.k_max, "buckets": d.buckets,
             "bucket_long_side": d.bucket_long_side}
    return load_dataclass(StreamConfig, table, origin=origin, prefix="data.options.")


def k_probabilities(epoch: int, config: StreamConfig = StreamConfig()) -> np.ndarray:
    """Shares of K = 2..8 in ``epoch``: K = k_first only in epoch 0, cosine ramp to the target after;
    K outside [k_min, k_max] gets no share (the others are renormalised)."""
    if not K_VALUES[0] <= config.k_min <= config.k_max <= K_VALUES[-1]:
        raise ValueError(f"k_min, k_max must satisfy 2 <= k_min <= k_max <= 8, got {config.k_min}, {config.k_max}")
    first = min(max(config.k_first, config.k_min), config.k_max)
    one = np.array([1.0 if k == first else 0.0 for k in K_VALUES])
    target = np.asarray(config.k_target, dtype=np.float64)
    if len(target) != len(K_VALUES) or abs(target.sum() - 1.0) > 1e-6:
        raise ValueError(f"k_target must have {len(K_VALUES)} shares summing to 1, got {config.k_target}")
    if epoch <= 0:
        return one
    inside = np.array([config.k_min <= k <= config.k_max for k in K_VALUES], dtype=np.float64)
    a = 0.5 * (1.0 - math.cos(math.pi * min(epoch, config.ramp_epochs) / config.ramp_epochs))
    p = ((1.0 - a) * one + a * target) * inside
    return p / p.sum()


def dist_rank_world() -> tuple[int, int]:
    """(rank, world size) of torch.distributed when it is initialised, else (0, 1)."""
    try:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            return dist.get_rank(), dist.get_world_size()
    except ImportError:  # pragma: no cover
        pass
    return 0, 1


class TupleStream(_Base):
    """Batches of tuples from the shards named by ``sources``: shard files, dataset folders,
    manifests, globs or URLs of any of these (:func:`lenscope.shards.dataset.resolve`), restricted
    to ``split`` ("all", "train", "val" or "test").

    ``rank``/``world_size`` default to torch.distributed's when it is initialised.
    """

    def __init__(self, sources: str | os.PathLike | Sequence[str | os.PathLike], config: StreamConfig = StreamConfig(),
                 rank: int | None = None, world_size: int | None = None, epoch: int = 0, split: str = "all"):
        from lenscope.shards.dataset import resolve

        data = resolve(sources, split=split, cache_bytes=config.cache_bytes)
        self.readers = list(data.readers)
        self.fingerprint = data.fingerprint
        self.scenes = list(data.scenes)
        r0, w0 = dist_rank_world()
        self.rank = r0 if rank is None else int(rank)
        self.world_size = w0 if world_size is None else int(world_size)
        if not 0 <= self.rank < self.world_size:
            raise ValueError(f"rank must be in [0, world_size), got {self.rank} of {self.world_size}")
        self.config = config
        self.epoch = int(epoch)
        self.cursor = 0
        self.buckets = [tuple(int(v) for v in b) for b in config.buckets] or bk.buckets(config.bucket_long_side)
        self._cache: PanoramaCache | None = None
        if config.tuple.labels:  # one scene per shard (a shard's scenes share its writer; make_tuple checks each)
            from lenscope.errors import UserError

            first = {}
            for ri, scene in self.scenes:
                first.setdefault(ri, scene)
            for ri, scene in sorted(first.items()):
                try:
                    require_labels(self.readers[ri], scene, config.tuple.labels)
                except LabelsMissing as exc:
                    raise UserError(f"data.labels = {list(config.tuple.labels)}: {exc}") from None

    def __getstate__(self) -> dict:
        # DataLoader workers get the stream without the parent's decoded panoramas
        state = dict(self.__dict__)
        state["_cache"] = None
        return state

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """``{"fingerprint", "seed", "epoch", "cursor"}``: where this rank's stream stands."""
        return {"fingerprint": self.fingerprint, "seed": self.config.seed, "epoch": self.epoch, "cursor": self.cursor}

    def load_state_dict(self, state: dict) -> None:
        """Continue from ``state`` (same dataset and seed, else ValueError naming the field)."""
        for k in ("fingerprint", "seed", "epoch", "cursor"):
            if k not in state:
                raise ValueError(f"state_dict: missing field {k!r}")
        if state["fingerprint"] != self.fingerprint:
            raise ValueError(f"state_dict: fingerprint {state['fingerprint']!r} is not this dataset's {self.fingerprint!r}")
        if int(state["seed"]) != self.config.seed:
            raise ValueError(f"state_dict: seed {state['seed']} differs from the stream's {self.config.seed}")
        self.epoch = int(state["epoch"])
        self.cursor = int(state["cursor"])

    def set_epoch(self, epoch: int) -> None:
        """Start ``epoch`` from its first batch."""
        self.epoch = int(epoch)
        self.cursor = 0

    def __len__(self) -> int:
        return self.config.steps_per_epoch

    # ------------------------------------------------------------------ batches
    def scene_order(self, epoch: int) -> np.ndarray:
        """The epoch's permutation of the scene list."""
        return counter_rng(self.fingerprint, self.config.seed, epoch, "scenes").permutation(len(self.scenes))

    def make_batch(self, epoch: int, g: int, order: np.ndarray | None = None) -> Batch:
        """Global batch ``g`` of ``epoch`` (a pure function of fingerprint, seed, epoch and g)."""
        from lenscope.train.batch import Batch

        cfg = self.config
        if self._cache is None:
            self._cache = PanoramaCache(cfg.cache_bytes)
        order = self.scene_order(epoch) if order is None else order
        brng = counter_rng(self.fingerprint, cfg.seed, epoch, "batch", g)
        K = int(K_VALUES[int(brng.choice(len(K_VALUES), p=k_probabilities(epoch, cfg)))])
        first = int(brng.integers(len(self.buckets)))
        bucket = view_buckets(self.buckets, first, K) if cfg.per_view_buckets else self.buckets[first]
        B = max(1, cfg.image_budget // K)
        S = len(self.scenes)
        spb = max(1, min(cfg.scenes_per_batch, S))
        batch_scenes = [self.scenes[int(order[(g * spb + j) % S])] for j in range(spb)]
        tuples, metas = [], []
        for j in range(B):
            trng = counter_rng(self.fingerprint, cfg.seed, epoch, "tuple", g, j)
            ri, scene = batch_scenes[int(trng.integers(spb))]
            views, rec = make_tuple(self.readers[ri], scene, trng, cfg.tuple, K=K, bucket=bucket, cache=self._cache)
            rec["index"] = [epoch, g, j]
            tuples.append(views)
            metas.append({"scene": scene, "poses": rec["poses"], "mode": rec["mode"],
                          "views": [v["camera"] for v in views], "index": [epoch, g, j], "record": rec})
        return Batch.from_views(tuples, metas, [m["record"]["scale"] for m in metas], shared=_in_worker())

    def _local_positions(self) -> list[int]:
        positions = list(range(self.cursor, self.config.steps_per_epoch))
        info = _worker_info()
        if info is not None:
            positions = positions[info.id::info.num_workers]
        return positions

    def __iter__(self) -> Iterator[Batch]:
        epoch = self.epoch
        order = self.scene_order(epoch)
        for local in self._local_positions():
            batch = self.make_batch(epoch, local * self.world_size + self.rank, order)
            for m in batch.meta:
                m["position"] = local
            yield batch


def _worker_info():
    """torch's DataLoader worker info in a worker process, else None."""
    try:
        from torch.utils.data import get_worker_info
    except ImportError:  # pragma: no cover
        return None
    return get_worker_info()


def _in_worker() -> bool:
    """Whether this process is a DataLoader worker (its batches cross to the trainer)."""
    return _worker_info() is not None


def view_buckets(buckets: list[tuple[int, int]], first: int, K: int) -> list[tuple[int, int]]:
    """Stage 2's per-view buckets: view ``i`` of every tuple in the batch gets bucket ``(first + i) mod n``
    of the list, a fixed pattern set by the batch's bucket and K."""
    return [tuple(buckets[(first + i) % len(buckets)]) for i in range(K)]


#: modules imported once by the forkserver, so that each worker forks with them already loaded
WORKER_PRELOAD = ("lenscope.train.engine.stream",)


def worker_context():
    """The multiprocessing context of DataLoader workers: ``forkserver``.

    A plain ``fork`` copies the parent's thread pools (OpenCV's, OpenMP's) in whatever state they
    are; a worker that then touches them can deadlock (``cv2.setNumThreads`` waits forever in
    ``pthread_cond_destroy``). The forkserver is a fresh interpreter that never ran a parallel
    operation: workers fork from it, single-threaded, with the stream's modules preloaded.
    """
    import multiprocessing

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


def one_thread_per_worker(_worker_id: int = 0) -> None:
    """Keep a DataLoader worker on one core: torch, OpenCV and the BLAS under numpy single-threaded.

    Workers are the parallelism; letting each one also spread its small matrix products and remaps
    over every core only oversubscribes the machine.
    """
    import cv2
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    threadpool_limits(1)


class StreamLoader:
    """A DataLoader over a :class:`TupleStream` that keeps the stream's cursor and writes the log.

    Iterating yields the rest of the current epoch, then moves the stream to the next epoch.
    ``state_dict()`` / ``load_state_dict()`` pass through to the stream, so a checkpoint taken
    after any batch resumes with exactly the following batches.
    """

    def __init__(self, stream: TupleStream, num_workers: int = 0, log_path: str | os.PathLike | None = None,
                 prefetch_factor: int = 2):
        self.stream = stream
        self.num_workers = int(num_workers)
        self.prefetch_factor = prefetch_factor
        self.log = None
        if log_path is not None:
            from lenscope.train.engine.sampling_log import SamplingLog

            self.log = SamplingLog(log_path)

    def state_dict(self) -> dict:
        return self.stream.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.stream.load_state_dict(state)

    def __len__(self) -> int:
        return self.stream.config.steps_per_epoch - self.stream.cursor

    def __iter__(self) -> Iterator[Batch]:
        from torch.utils.data import DataLoader

        kw: dict = {"batch_size": None, "num_workers": self.num_workers}
        if self.num_workers > 0:
            kw["prefetch_factor"] = self.prefetch_factor
            kw["worker_init_fn"] = one_thread_per_worker
            kw["multiprocessing_context"] = worker_context()
        loader = DataLoader(self.stream, **kw)
        for batch in loader:
            self.stream.cursor = int(batch.meta[0]["position"]) + 1
            if self.log is not None:
                self.log.write([m["record"] for m in batch.meta])
            yield batch
        if self.stream.cursor >= self.stream.config.steps_per_epoch:
            self.stream.set_epoch(self.stream.epoch + 1)
