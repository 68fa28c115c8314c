"""The network: shapes and ranges, the zero-initialised aspect embedding, the panorama wrap, the
published size, loading weights by name."""

import math

import pytest
import torch

from lenscope.train.model import (LenscopeMapAnything, build_model, count_parameters, load_checkpoint_by_name,
                                  model_config)
from lenscope.train.trainer import SyntheticStream


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


def _batch():
    return SyntheticStream(seed=3, batch_size=2, k_min=3, k_max=3, buckets=[(28, 56)]).batch(0)


def test_outputs_have_the_contract_shapes_and_ranges():
    b = _batch()
    out = build_model("tiny", seed=0)(b["img"], b["aspect"], b["is_pano"])
    assert out["rays"].shape == (2, 3, 28, 56, 3)
    assert torch.allclose(out["rays"].norm(dim=-1), torch.ones(2, 3, 28, 56), atol=1e-5)
    assert (out["depth"] > 0).all() and (out["conf"] >= 1).all()
    assert torch.allclose(out["quat"].norm(dim=-1), torch.ones(2, 3), atol=1e-6)
    assert out["scale"].shape == (2,) and (out["scale"] > 0).all()
    x = torch.einsum("bkij,bkhwj->bkhwi", _rot(out["quat"]), out["cam_points"]) + out["trans"][:, :, None, None]
    assert torch.allclose(x, out["world_points"], atol=1e-5)


def _rot(q):
    from lenscope.train.model import quat_to_rotmat

    return quat_to_rotmat(q)


def test_aspect_embedding_starts_at_exactly_zero():
    m = build_model("tiny", seed=1)
    a = torch.tensor([[0.0, math.log(2.0), -0.7, 1.1]])
    assert torch.equal(m.aspect_encoder(a), torch.zeros(1, 4, m.cfg.enc_dim))
    b = _batch()
    o1 = m(b["img"], b["aspect"], b["is_pano"])
    o2 = m(b["img"], b["aspect"] + 0.5, b["is_pano"])
    assert torch.equal(o1["depth"], o2["depth"]) and torch.equal(o1["quat"], o2["quat"])
    # the embedding is trainable: its last layer receives gradient
    o1["depth"].mean().backward()
    assert m.aspect_encoder.mlp[-1].weight.grad.abs().sum() > 0


def test_panorama_wrap_links_the_left_and_right_borders():
    m = build_model("tiny", seed=0).eval()
    g = torch.Generator().manual_seed(0)
    feats = [torch.randn(1, 64, 2, 12, generator=g) for _ in range(4)]
    moved = [f.clone() for f in feats]
    for f in moved:
        f[..., -1] += 1.0  # change the right-most token column only
    with torch.no_grad():
        plain = (m._dense(feats, (28, 168), False) - m._dense(moved, (28, 168), False))[..., :14].abs().max()
        wrapped = (m._dense(feats, (28, 168), True) - m._dense(moved, (28, 168), True))[..., :14].abs().max()
    assert plain < 1e-5 < 1e-3 < wrapped
    assert sum(p.numel() for n, p in m.named_parameters() if "wrap" in n) == 0


def test_pano_flag_changes_only_the_flagged_view():
    m = build_model("tiny", seed=0).eval()
    b = _batch()
    flags = torch.zeros(2, 3, dtype=torch.bool)
    with torch.no_grad():
        o1 = m(b["img"], b["aspect"], flags)
        flags2 = flags.clone()
        flags2[0, 1] = True
        o2 = m(b["img"], b["aspect"], flags2)
    assert torch.allclose(o1["depth"][0, 0], o2["depth"][0, 0], atol=1e-6)
    assert torch.allclose(o1["depth"][1], o2["depth"][1], atol=1e-6)
    assert not torch.allclose(o1["depth"][0, 1], o2["depth"][0, 1], atol=1e-6)


def test_published_size_and_aspect_share():
    cfg = model_config("mapanything")
    assert (cfg.enc_dim, cfg.enc_depth, cfg.enc_heads, cfg.info_dim, cfg.info_depth, cfg.info_heads) == \
        (1536, 24, 24, 1536, 16, 24)
    with torch.device("meta"):
        net = LenscopeMapAnything(cfg)
    share = count_parameters(net.aspect_encoder) / count_parameters(net)
    assert 0.0006 < share < 0.001  # the paper: 0.08 %
    names = set(net.state_dict())
    for n in ("encoder.model.patch_embed.proj.weight", "encoder.model.cls_token", "encoder.model.pos_embed",
              "encoder.model.blocks.23.ls2.gamma", "encoder.model.blocks.0.mlp.w12.weight", "encoder.model.norm.weight",
              "info_sharing.self_attention_blocks.15.attn.qkv.weight", "scale_token", "pose_head.fc_rot.weight",
              "scale_head.output_proj.weight"):
        assert n in names, n
    assert "encoder.model.blocks.24.norm1.weight" not in names


def test_load_by_name_reports_missing_and_unexpected(tmp_path):
    src = build_model("tiny", seed=5)
    dst = build_model("tiny", seed=6)
    state = dict(src.state_dict())
    w = state.pop("pose_head.fc_t.weight")
    state["something.else"] = torch.zeros(3)
    state["dense_head.1.conv1.weight"] = state.pop("dpt_regressor_head.conv1.weight")  # MapAnything alias
    torch.save({"model": state}, tmp_path / "ck.pt")
    rep = load_checkpoint_by_name(dst, tmp_path / "ck.pt")
    assert rep.missing == ["pose_head.fc_t.weight"] and rep.unexpected == ["something.else"]
    assert torch.equal(dst.dpt_regressor_head.conv1.weight, src.dpt_regressor_head.conv1.weight)
    assert torch.equal(dst.encoder.model.pos_embed, src.encoder.model.pos_embed)
    assert not torch.equal(dst.pose_head.fc_t.weight, w)


def test_init_is_deterministic_per_seed():
    a, b, c = build_model("tiny", 7), build_model("tiny", 7), build_model("tiny", 8)
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))
    assert not torch.equal(a.encoder.model.blocks[0].attn.qkv.weight, c.encoder.model.blocks[0].attn.qkv.weight)
