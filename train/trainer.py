"""The fine-tuning loop: AdamW with a separate encoder rate, warm-up + cosine, bf16 autocast on GPU,
gradient clipping, variable-K batches, DDP under torchrun, resumable checkpoints, tqdm + CSV
(+ TensorBoard when installed) logs.

Data comes from a *stream*: an iterable of batches (docs/tuples.md) with ``state_dict()``,
``load_state_dict(state)`` and a ``fingerprint`` string attribute. ``lenscope.train.stream`` provides
the shard-backed one (rank-aware: it is built with ``rank`` and ``world_size``, so no
DistributedSampler); :class:`SyntheticStream` renders tiny ray-cast box rooms for CPU runs and tests.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from lenscope.atomic import write_text
from lenscope.camera_models import Equirectangular, Fisheye624, Pinhole
from lenscope.camera_models.base import centred
from lenscope.camera_models.rotations import axis_angle, look_at, matrix_to_quaternion
from lenscope.colour import srgb_oetf
from lenscope.errors import UserError
from lenscope.train.checkpoint import (
    check_fingerprint,
    checkpoint_path,
    latest_checkpoint,
    load_checkpoint,
    prune_checkpoints,
    save_checkpoint,
)
from lenscope.train.config import TrainConfig
from lenscope.train.losses import reconstruction_loss, solid_angle_weights
from lenscope.train.model import (
    LenscopeMapAnything,
    build_model,
    load_checkpoint_by_name,
    model_config,
    set_activation_checkpointing,
)
from lenscope.train.schedule import warmup_cosine
from lenscope.train.tuples import IMAGENET_MEAN, IMAGENET_STD

# ----------------------------------------------------------------------------------------------------
# Synthetic box rooms: exact ray-cast geometry for CPU training and tests
# ----------------------------------------------------------------------------------------------------
#: OpenCV camera axes of a camera looking along world +X, Z up (docs/conventions.md)
_R_BASE = look_at(np.array([1.0, 0.0, 0.0]))
_AXES = np.eye(3)


def camera_rays(kind: str, h: int, w: int, fov_deg: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Rays (h, w, 3) (OpenCV frame), validity (h, w) and native log aspect of a camera whose full
    native image is resized anisotropically to (h, w). ``kind``: "pinhole" (native 4:3, horizontal
    FoV), "fisheye" (equidistant circular image inscribed in a 1:1 frame, FoV of the circle) or
    "equirect" (full 360 x 180 panorama, native 2:1). The models are ``lenscope.camera_models``'."""
    cx, cy = centred(w, h)
    if kind == "pinhole":
        tx = math.tan(math.radians(fov_deg) / 2)
        rays, _ = Pinhole(width=w, height=h, fx=w / (2 * tx), fy=h / (1.5 * tx), cx=cx, cy=cy).ray_grid()
        return rays, np.ones((h, w), bool), math.log(4 / 3)
    if kind == "fisheye":
        fov = math.radians(fov_deg)
        cam = Fisheye624(width=w, height=h, fx=w / fov, fy=h / fov, cx=cx, cy=cy, max_fov_deg=fov_deg)
        pix = cam.pixel_grid()
        c = np.array([cx, cy])
        r = np.linalg.norm((pix - c) / (np.array([w, h]) / 2), axis=-1)  # 1 on the image circle
        # pixels outside the circle keep the ray of the rim point in their direction (a smooth ray field)
        rays, _ = cam.unproject(c + (pix - c) / np.maximum(r, 1.0)[..., None])
        return rays, r <= 1.0, 0.0
    if kind == "equirect":
        rays, _ = Equirectangular(width=w, height=h).ray_grid()
        return rays, np.ones((h, w), bool), math.log(2.0)
    raise ValueError(f"kind must be pinhole, fisheye or equirect, got {kind!r}")


@dataclass(frozen=True)
class BoxRoom:
    """An axis-aligned room ``[-ext, ext]`` (world, Z up, metres) with a procedural texture."""

    ext: np.ndarray  #: half extents (3,)
    colours: np.ndarray  #: base linear colour of the six faces (6, 3): -x, +x, -y, +y, -z, +z
    freq: np.ndarray  #: stripe frequency of each face, cycles per metre (6,)

    @classmethod
    def random(cls, rng: np.random.Generator) -> "BoxRoom":
        # walls carry stripes of 0.8-2.5 cycles/m; floor and ceiling a slow 0.2-0.6 cycles/m pattern
        # (plain painted ceilings, large floor tiles)
        freq = np.concatenate([rng.uniform(0.8, 2.5, 4), rng.uniform(0.2, 0.6, 2)])
        return cls(ext=rng.uniform([1.5, 1.5, 1.2], [3.0, 3.0, 1.6]), colours=rng.uniform(0.1, 0.9, (6, 3)), freq=freq)

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances along unit world rays (..., 3) from an inside ``origin`` and display-sRGB colours."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axis = (np.sign(dirs) * self.ext - origin) / dirs
        t_axis = np.where(np.abs(dirs) > 1e-12, t_axis, np.inf)
        axis = np.argmin(t_axis, axis=-1)
        t = np.take_along_axis(t_axis, axis[..., None], -1)[..., 0]
        hit = origin + t[..., None] * dirs
        face = 2 * axis + (np.take_along_axis(dirs, axis[..., None], -1)[..., 0] > 0)
        # in-plane coordinates of the hit point on its face
        a = np.take_along_axis(hit, ((axis + 1) % 3)[..., None], -1)[..., 0]
        b = np.take_along_axis(hit, ((axis + 2) % 3)[..., None], -1)[..., 0]
        f = self.freq[face]
        pattern = 0.7 + 0.3 * np.sin(2 * math.pi * f * a) * np.cos(2 * math.pi * f * b)
        rgb = srgb_oetf(self.colours[face] * pattern[..., None]).astype(np.float64)
        return t, rgb


def box_room_view(room: BoxRoom, c2w: np.ndarray, kind: str, h: int, w: int, fov_deg: float) -> dict[str, np.ndarray]:
    """One view of ``room``: display RGB (h, w, 3) in [0, 1], rays, radial depth, mask, log aspect."""
    rays, valid, aspect = camera_rays(kind, h, w, fov_deg)
    dirs = rays @ c2w[:3, :3].T
    depth, rgb = room.cast(c2w[:3, 3], dirs)
    rgb = np.where(valid[..., None], rgb, 0.0)
    return {"rgb": rgb, "rays": rays, "depth": np.where(valid, depth, 0.0), "mask": valid, "aspect": aspect}


def random_pose(rng: np.random.Generator, room: BoxRoom, margin: float = 0.5, pitch_deg: float = 20.0,
                roll_deg: float = 10.0) -> np.ndarray:
    """A camera-to-world 4x4 inside ``room``: random yaw, pitch within ``pitch_deg``, roll within ``roll_deg``."""
    yaw = axis_angle(_AXES[2], rng.uniform(-math.pi, math.pi))
    pitch = axis_angle(_AXES[1], math.radians(rng.uniform(-pitch_deg, pitch_deg)))
    roll = axis_angle(_AXES[0], math.radians(rng.uniform(-roll_deg, roll_deg)))
    rot = yaw @ pitch @ roll @ _R_BASE
    t = rng.uniform(-(room.ext - margin), room.ext - margin)
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rot, t
    return out


def box_room_batch(rng: np.random.Generator, batch_size: int, k: int, bucket: tuple[int, int],
                   kinds: tuple[str, ...] = ("pinhole", "fisheye", "equirect")) -> dict:
    """A batch in the docs/tuples.md contract from random box rooms (one room per tuple)."""
    h, w = bucket
    mean = torch.tensor(IMAGENET_MEAN).view(3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(3, 1, 1)
    fields: dict[str, list] = {n: [] for n in ("img", "aspect", "is_pano", "rays", "depth", "mask", "cam_R", "cam_t")}
    meta = []
    for bi in range(batch_size):
        room = BoxRoom.random(rng)
        poses = [random_pose(rng, room) for _ in range(k)]
        ref_inv = np.linalg.inv(poses[0])
        views = []
        for i, pose in enumerate(poses):
            kind = kinds[(bi + i) % len(kinds)] if i < len(kinds) else kinds[int(rng.integers(len(kinds)))]
            fov = {"pinhole": rng.uniform(60, 90), "fisheye": rng.uniform(160, 200), "equirect": 360.0}[kind]
            v = box_room_view(room, pose, kind, h, w, fov)
            rel = ref_inv @ pose
            fields["img"].append((torch.from_numpy(v["rgb"]).float().permute(2, 0, 1) - mean) / std)
            fields["aspect"].append(v["aspect"])
            fields["is_pano"].append(kind == "equirect")
            fields["rays"].append(torch.from_numpy(v["rays"]).float())
            fields["depth"].append(torch.from_numpy(v["depth"]).float())
            fields["mask"].append(torch.from_numpy(v["mask"]))
            fields["cam_R"].append(torch.from_numpy(rel[:3, :3]).float())
            fields["cam_t"].append(torch.from_numpy(rel[:3, 3]).float())
            views.append({"model": kind, "fov_deg": float(fov)})
        meta.append({"scene": "boxroom", "poses": list(range(k)), "mode": "synthetic", "views": views, "index": bi})
    batch = {}
    for name, vals in fields.items():
        if torch.is_tensor(vals[0]):
            batch[name] = torch.stack(vals).reshape(batch_size, k, *vals[0].shape)
        else:
            batch[name] = torch.tensor(vals).reshape(batch_size, k)
    batch["aspect"] = batch["aspect"].float()
    batch["cam_quat"] = torch.from_numpy(matrix_to_quaternion(batch["cam_R"].double().numpy())).float()
    batch["weights"] = solid_angle_weights(batch["rays"])
    x = torch.einsum("bkij,bkhwj->bkhwi", batch["cam_R"], batch["depth"][..., None] * batch["rays"]) \
        + batch["cam_t"][:, :, None, None]
    m = batch["mask"].float()
    batch["scale"] = (x.norm(dim=-1) * m).sum((1, 2, 3)) / m.sum((1, 2, 3))
    batch["meta"] = meta
    return batch


class SyntheticStream:
    """Deterministic, resumable, rank-aware stream of box-room batches.

    Batch ``n`` of rank ``r`` is a pure function of (seed, n * world_size + r); with ``pool > 0`` the
    stream cycles over the first ``pool`` batches. ``K`` is drawn per batch in ``[k_min, k_max]``, the
    bucket from ``buckets``; a batch holds ``floor(image_budget / K)`` tuples (at least one).
    """

    def __init__(self, seed: int = 0, image_budget: int = 6, k_min: int = 2, k_max: int = 3,
                 buckets=((28, 56),), pool: int = 0, rank: int = 0, world_size: int = 1):
        self.seed, self.image_budget, self.k_min, self.k_max = seed, image_budget, k_min, k_max
        self.buckets = [tuple(int(s) for s in b) for b in buckets]
        self.pool, self.rank, self.world_size = pool, rank, world_size
        self.index = 0
        desc = json.dumps({"kind": "boxroom/2", "seed": seed, "image_budget": image_budget, "k": [k_min, k_max],
                           "buckets": self.buckets, "pool": pool}, sort_keys=True)
        self.fingerprint = hashlib.sha256(desc.encode()).hexdigest()
        self._cache: dict[int, dict] = {}

    def batch(self, n: int) -> dict:
        n = n % self.pool if self.pool else n
        if n in self._cache:
            return self._cache[n]
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, n * self.world_size + self.rank]))
        k = int(rng.integers(self.k_min, self.k_max + 1))
        bucket = self.buckets[int(rng.integers(len(self.buckets)))]
        out = box_room_batch(rng, max(1, self.image_budget // k), k, bucket)
        if self.pool:
            self._cache[n] = out
        return out

    def __iter__(self):
        return self

    def __next__(self) -> dict:
        out = self.batch(self.index)
        self.index += 1
        return out

    def state_dict(self) -> dict:
        return {"index": self.index}

    def load_state_dict(self, state: dict) -> None:
        self.index = int(state["index"])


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


def batch_to(batch: dict, device: torch.device) -> dict:
    """The batch's tensors (and lists of per-view tensors) on ``device``; other values as they are."""
    def move(v):
        if torch.is_tensor(v):
            return v.to(device, non_blocking=True)
        if isinstance(v, list) and v and torch.is_tensor(v[0]):
            return [t.to(device, non_blocking=True) for t in v]
        return v

    return {k: move(v) for k, v in batch.items()}


def _dist_env() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return int(os.environ.get("RANK", "0")), world, int(os.environ.get("LOCAL_RANK", "0"))


def build_stream(cfg: TrainConfig, rank: int, world_size: int):
    """The data stream named by ``cfg.data`` (the same keys mean the same for both sources)."""
    d = cfg.data
    if d.source == "synthetic":
        from lenscope.train import buckets as bk

        buckets = [tuple(b) for b in d.buckets] or bk.buckets(d.bucket_long_side)
        stream = SyntheticStream(seed=cfg.run.seed, image_budget=d.image_budget, k_min=d.k_min, k_max=d.k_max,
                                 buckets=buckets, pool=d.pool, rank=rank, world_size=world_size)
        stream.index = cfg.run.data_epoch * cfg.optim.steps_per_epoch
        return stream
    from lenscope.train import stream as stream_mod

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
        self.step = 0
        self.resumed_from: Path | None = None
        self._resume()
        from lenscope.train.sampling_log import SamplingLog

        name = SAMPLING_LOG if self.world_size == 1 else SAMPLING_LOG.replace(".jsonl", f"-rank{self.rank}.jsonl")
        self.sampling = SamplingLog(self.out_dir / name)
        self.sampling.keep_until_step(self.step)  # a crash after the checkpoint logged tuples that come again

    # -- bookkeeping --------------------------------------------------------------------------------
    def _say(self, msg: str) -> None:
        if self.is_main:
            print(f"lenscope train: {msg}", file=sys.stderr)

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
    def predict(self, batch: dict) -> dict:
        """The network's outputs for a batch on the device; panoramas get the wrap only when
        ``[loss] panorama_wrap`` is on."""
        wrap = batch["is_pano"] if self.loss_cfg.panorama_wrap else torch.zeros_like(batch["is_pano"])
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.amp):
            return self.net(batch["img"], batch["aspect"], wrap)

    def train_step(self, batch: dict) -> dict[str, float]:
        self.net.train()
        batch = batch_to(batch, self.device)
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
        row = {"step": self.step, "loss": loss.item(), "grad_norm": float(gnorm), "k": int(batch["cam_t"].shape[1]),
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
                self.sampling.write({**m["record"], "step": self.step} for m in batch["meta"] if "record" in m)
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
            from lenscope.train.cli_stats import plot, summarise
            from lenscope.train.sampling_log import read_log

            plot(summarise(read_log(self.sampling.path)), self.sampling.path.with_suffix(".png"))
        return rows


def plot_log(csv_path: Path, png_path: Path) -> None:
    """A PNG of the total loss and the largest terms against the step, from ``log.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lenscope.atomic import write_figure

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    steps = [int(float(r["step"])) for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    ax.plot(steps, [float(r["loss"]) for r in rows], label="total", color="black", lw=1.5)
    for key in ("loss_world", "loss_ray", "loss_cam", "loss_quat", "loss_trans"):
        if key in rows[0]:
            ax.plot(steps, [float(r[key]) for r in rows], label=key[5:], lw=0.8)
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    write_figure(fig, png_path)


class RunLogger:
    """CSV log ``<out>/log.csv`` (on a resume, rows after the resume step are dropped first, by an
    atomic rewrite; then rows are appended) and TensorBoard when the ``tensorboard`` package is
    installed (``torch.utils.tensorboard`` needs it)."""

    def __init__(self, out_dir: Path, start_step: int, enabled: bool = True):
        self.enabled = enabled
        self.path = Path(out_dir) / "log.csv"
        self.fields: list[str] | None = None
        self.tb = None
        if not enabled:
            return
        if self.path.exists():
            with open(self.path, newline="") as f:
                reader = csv.DictReader(f)
                self.fields = reader.fieldnames
                keep = [r for r in reader if int(float(r["step"])) <= start_step]
            buf = io.StringIO()
            wr = csv.DictWriter(buf, fieldnames=self.fields or [])
            wr.writeheader()
            wr.writerows(keep)
            write_text(self.path, buf.getvalue())
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(Path(out_dir) / "tensorboard"))
        except ImportError:
            print("lenscope train: tensorboard is not installed; logging to CSV only", file=sys.stderr)

    def log(self, row: dict) -> None:
        if not self.enabled:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = self.fields is None
        if new:
            self.fields = list(row)
        with open(self.path, "a", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                wr.writeheader()
            wr.writerow(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "step":
                    self.tb.add_scalar(k, float(v), int(row["step"]))

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
