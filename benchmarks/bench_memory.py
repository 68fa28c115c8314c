"""Training memory of the 1.16 B network at 518 px in bf16, with and without activation checkpointing,
and the largest batch that fits an 80 GB and a 141 GB GPU.

No GPU is needed: the activations autograd keeps for the backward pass are *measured* on the CPU
(``torch.autograd.graph.saved_tensors_hooks`` adds up the bytes of every saved tensor, each storage
once) under bf16 autocast, on the published widths (the ``mapanything`` preset) with one encoder
block and two alternating-attention blocks, for one and for two 518 x 518 views. Per block and per
view, activations grow linearly with the number of views (the attention kernels keep no s x s
matrix), so the totals are computed from those measurements:

    activations(N) = N * (24 * a_enc + 16 * a_info + a_rest)       (a_rest: patch embedding, heads, loss)
    checkpointed(N) = N * (24 * x_enc + 16 * x_info + a_rest) + N * max(a_enc, a_info)

where ``x`` is a checkpointed block's kept input (its tokens, in bf16) and the last term the one
block recomputed at a time. Parameters, gradients and AdamW's moments are fp32 (16 bytes a
parameter). CUDA's own context, the allocator's fragmentation and the data pipeline are not counted:
the fits leave 10% of the card free for them.

``make bench-memory`` writes the section "memory" of docs/performance.md; on a GPU machine,
``benchmarks/device_check.sh`` can check the prediction against ``torch.cuda.max_memory_allocated``.
"""

from __future__ import annotations

import argparse

from _perf import machine, table, write_section

SIDE = 518
ENC_DEPTH, INFO_DEPTH = 24, 16
GIB = 2**30
CARDS = {"80 GB (H100)": 80e9, "141 GB (H200)": 141e9}
HEADROOM = 0.10


def saved_bytes(n_views: int, enc_depth: int, info_depth: int, checkpoint: str = "none") -> int:
    """Bytes of the tensors autograd saves in one forward pass (bf16 autocast, CPU) of the published
    widths truncated to ``enc_depth`` / ``info_depth`` blocks, one tuple of ``n_views`` 518 px views."""
    import torch

    from lenscope.train.box_rooms import SyntheticStream
    from lenscope.train.losses import reconstruction_loss
    from lenscope.train.model import build_model, model_config, set_activation_checkpointing

    torch.manual_seed(0)
    cfg = model_config("mapanything", enc_depth=enc_depth, info_depth=info_depth)
    model = build_model(cfg, seed=0)
    set_activation_checkpointing(model, checkpoint)
    batch = SyntheticStream(seed=0, image_budget=n_views, k_min=n_views, k_max=n_views,
                            buckets=[(SIDE, SIDE)]).batch(0)
    seen: dict[tuple, int] = {}

    def pack(t):
        s = t.untyped_storage()
        seen[s.data_ptr()] = max(seen.get(s.data_ptr(), 0), s.nbytes())
        return t

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            pred = model(batch["img"], batch["aspect"], batch["is_pano"])
        loss, _ = reconstruction_loss(pred, batch)
    params = {p.untyped_storage().data_ptr() for p in model.parameters()}
    total = sum(v for ptr, v in seen.items() if ptr not in params)  # bf16 weight copies do count
    del loss
    return total


def measure() -> dict:
    """Per-view activation bytes of one encoder block, one alternating block and the rest."""
    import torch

    torch.set_num_threads(2)
    m = {}
    for n in (1, 2):
        base = saved_bytes(n, 1, 2)
        m[n] = {"base": base, "enc": saved_bytes(n, 2, 2) - base, "info": saved_bytes(n, 1, 4) - base}
    # per view: the slope between one and two views
    a_enc = m[2]["enc"] - m[1]["enc"]
    a_info = (m[2]["info"] - m[1]["info"]) / 2
    a_rest = (m[2]["base"] - m[1]["base"]) - a_enc - 2 * a_info
    tokens = (SIDE // 14) ** 2 + 1
    return {"a_enc": a_enc, "a_info": a_info, "a_rest": a_rest, "x_block": tokens * 1536 * 2, "raw": m}


def predict(meas: dict, n_images: int, checkpointed: bool, n_params: int) -> float:
    """Bytes for a batch of ``n_images`` 518 px views."""
    states = 16 * n_params
    if not checkpointed:
        act = n_images * (ENC_DEPTH * meas["a_enc"] + INFO_DEPTH * meas["a_info"] + meas["a_rest"])
    else:
        act = n_images * ((ENC_DEPTH + INFO_DEPTH) * meas["x_block"] + meas["a_rest"]) \
            + n_images * max(meas["a_enc"], meas["a_info"])
    return states + act


def largest_batch(meas: dict, checkpointed: bool, n_params: int, capacity: float) -> int:
    """The most 518 px images whose predicted memory fits ``capacity`` less the headroom."""
    n = 0
    while predict(meas, n + 1, checkpointed, n_params) <= capacity * (1 - HEADROOM) and n < 10000:
        n += 1
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    import torch

    from lenscope.train.model import LenscopeMapAnything, count_parameters, model_config

    with torch.device("meta"):
        n_params = count_parameters(LenscopeMapAnything(model_config("mapanything")))
    meas = measure()
    rows = []
    for ckpt in (False, True):
        gb = predict(meas, 48, ckpt, n_params) / 1e9
        fits = [largest_batch(meas, ckpt, n_params, c) for c in CARDS.values()]
        rows.append(["all blocks" if ckpt else "none", f"{gb:.1f}", *fits])
    body = (f"Computed from activations measured on the CPU ({machine()}): bf16 autocast, published widths "
            f"(`mapanything`, {n_params / 1e9:.3f} B parameters), 518 x 518 views; per view, one encoder block keeps "
            f"{meas['a_enc'] / 2**20:.1f} MiB, one alternating block {meas['a_info'] / 2**20:.1f} MiB, the rest "
            f"(patch embedding, DPT, heads, loss) {meas['a_rest'] / 2**20:.1f} MiB; a checkpointed block keeps its "
            f"input, {meas['x_block'] / 2**20:.1f} MiB. Parameters, gradients and AdamW moments: "
            f"{16 * n_params / 1e9:.1f} GB. The fits leave {int(HEADROOM * 100)}% of the card free "
            f"(CUDA context, fragmentation). Not yet checked on a GPU.\n\n"
            + table(["activation checkpointing", "48 images (GB)", *[f"largest batch, {k}" for k in CARDS]], rows)
            + "\n\nSet with `[model] activation_checkpointing = \"all\"` (or per block, e.g. "
              "`\"encoder:0-11,info\"`).")
    write_section("memory", "Training memory, 1.16 B model at 518 px (bench_memory.py)", body)
    print(body)


if __name__ == "__main__":
    main()
