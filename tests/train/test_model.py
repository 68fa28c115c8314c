"""The network: shapes and ranges, the zero-initialised aspect embedding, the panorama wrap, the
published size, loading weights by name."""

import json
import math
from pathlib import Path

import pytest
import torch

from lenscope.train.box_rooms import SyntheticStream
from lenscope.train.model import (
    LenscopeMapAnything,
    build_model,
    count_parameters,
    load_checkpoint_by_name,
    model_config,
    plan_load,
)

pytestmark = pytest.mark.usefixtures("one_thread")  # tests/train/conftest.py


def _batch():
    return SyntheticStream(seed=3, image_budget=6, k_min=3, k_max=3, buckets=[(28, 56)]).batch(0)


def test_outputs_have_the_contract_shapes_and_ranges():
    b = _batch()
    out = build_model("tiny", seed=0)(b["img"], b["aspect"], b["is_pano"])
    assert out["rays"].shape == (2, 3, 28, 56, 3)
    assert torch.allclose(out["rays"].norm(dim=-1), torch.ones(2, 3, 28, 56), atol=1e-5)
    assert (out["depth"] > 0).all() and (out["conf"] >= 1).all()
    assert torch.allclose(out["quat"].norm(dim=-1), torch.ones(2, 3), atol=1e-6)
    assert (out["quat"][..., 0] > 0.999).all()  # (w, x, y, z): a fresh pose head starts at the identity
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


MAPANYTHING_KEYS = Path(__file__).parent / "data" / "mapanything_keys.json"
#: the published model's geometric-input encoders (rays, depth, pose inputs): unused with images only
GEOMETRIC = ("ray_dirs_encoder.", "depth_encoder.", "depth_scale_encoder.", "cam_rot_encoder.",
             "cam_trans_encoder.", "cam_trans_scale_encoder.")


def test_published_size_and_aspect_share():
    cfg = model_config("mapanything")
    assert (cfg.enc_dim, cfg.enc_depth, cfg.enc_heads, cfg.info_dim, cfg.info_depth, cfg.info_heads) == \
        (1536, 24, 24, 1536, 16, 24)
    with torch.device("meta"):
        net = LenscopeMapAnything(cfg)
    share = count_parameters(net.aspect_encoder) / count_parameters(net)
    assert 0.0006 < share < 0.001  # the paper: 0.08 %
    names = set(net.state_dict())
    assert "encoder.model.blocks.24.norm1.weight" not in names and "encoder.model.norm.weight" not in names


def test_the_published_checkpoint_loads_by_name_and_shape():
    """Every tensor of facebook/map-anything's model.safetensors (names and shapes as its code builds
    them, tests/train/data) finds its place; only Lenscope's aspect MLP is new."""
    theirs = json.loads(MAPANYTHING_KEYS.read_text())["keys"]
    with torch.device("meta"):
        net = LenscopeMapAnything(model_config("mapanything"))
        src = {n.replace("dense_head.0.", "dpt_feature_head.").replace("dense_head.1.", "dpt_regressor_head."):
               torch.empty(shape) for n, shape in theirs.items()}
    report, plan = plan_load(net.state_dict(keep_vars=True), src)
    assert report.mismatched == []
    assert report.missing and all(n.startswith("aspect_encoder.") for n in report.missing)
    assert report.unexpected and all(n.startswith(GEOMETRIC) for n in report.unexpected)
    # nothing extra, nothing left: the same number of values (parameters and buffers, shared ones once)
    ours = {id(t): t.numel() for n, t in net.state_dict(keep_vars=True).items() if not n.startswith("aspect_encoder.")}
    assert sum(ours.values()) == sum(math.prod(s) for n, s in theirs.items() if not n.startswith(GEOMETRIC))


def test_a_safetensors_file_with_shared_tensors_saved_once_loads(tmp_path):
    """safetensors keeps one name per shared tensor (as the Hugging Face weights are saved): the
    other names of uniception's DPT convs are filled through it, and the outputs are the source's."""
    from safetensors.torch import save_model

    src, dst = build_model("tiny", seed=5).eval(), build_model("tiny", seed=6).eval()
    save_model(src, str(tmp_path / "model.safetensors"))
    rep = load_checkpoint_by_name(dst, tmp_path / "model.safetensors")
    assert rep.missing == [] and rep.unexpected == [] and rep.mismatched == []
    assert "dpt_feature_head.scratch.layer1_rn.weight" in rep.loaded
    b = _batch()
    with torch.no_grad():
        want, got = src(b["img"], b["aspect"], b["is_pano"]), dst(b["img"], b["aspect"], b["is_pano"])
    assert all(torch.equal(want[k], got[k]) for k in want)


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


def test_activation_checkpointing_recomputes_blocks_and_keeps_the_gradients():
    from lenscope.train.model import parse_block_ranges, set_activation_checkpointing

    assert parse_block_ranges("none", 4, 2) == ([], [])
    assert parse_block_ranges("all", 4, 2) == ([0, 1, 2, 3], [0, 1])
    assert parse_block_ranges("encoder:1-2,info:1", 4, 2) == ([1, 2], [1])
    for bad in ("decoder", "encoder:3-9", "info:x"):
        with pytest.raises(ValueError):
            parse_block_ranges(bad, 4, 2)
    torch.manual_seed(0)
    b = _batch()
    model = build_model("tiny", seed=0)
    names = [n for n, _ in model.named_parameters()]

    def grads():
        model.zero_grad(set_to_none=True)
        out = model(b["img"], b["aspect"], b["is_pano"])
        (out["world_points"].square().mean() + out["quat"].sum()).backward()
        return [None if p.grad is None else p.grad.clone() for p in model.parameters()]

    calls = []
    hook = model.encoder.model.blocks[0].attn.register_forward_hook(lambda *a: calls.append(1))  # inside the block
    plain = grads()
    assert len(calls) == 1
    assert set_activation_checkpointing(model, "encoder:0,info") == ([0], [0, 1])
    assert [n for n, _ in model.named_parameters()] == names  # the same parameter names
    calls.clear()
    ckpt = grads()
    assert len(calls) == 2  # forward, then recomputed in backward
    assert sum(g is not None for g in plain) > 0.9 * len(plain)
    for g0, g1 in zip(plain, ckpt):
        assert (g0 is None) == (g1 is None)
        if g0 is not None:
            torch.testing.assert_close(g0, g1, rtol=1e-5, atol=1e-7)
    set_activation_checkpointing(model, "none")
    calls.clear()
    grads()
    assert len(calls) == 1
    hook.remove()


def test_per_view_shapes_give_the_one_shape_outputs_when_shapes_agree():
    from lenscope.train.model import info_sharing_per_view_shapes

    model = build_model("tiny", 3).eval()
    g = torch.Generator().manual_seed(0)
    img = torch.randn(2, 3, 3, 28, 42, generator=g)
    aspect = torch.randn(2, 3, generator=g)
    pano = torch.tensor([[False, True, False], [True, False, False]])
    with torch.no_grad():
        one = model(img, aspect, pano)
        per = model(list(img.unbind(1)), aspect, pano)
        for key in ("rays", "depth", "conf", "mask_logit", "world_points"):
            torch.testing.assert_close(torch.stack(per[key], 1), one[key], atol=1e-4, rtol=1e-4)
        for key in ("quat", "trans", "scale"):
            torch.testing.assert_close(per[key], one[key], atol=1e-5, rtol=1e-5)
        # the transformer alone against uniception's forward
        from uniception.models.info_sharing.base import MultiViewTransformerInput

        grids = [torch.randn(2, model.cfg.enc_dim, 2, 3, generator=g) for _ in range(3)]
        toks = [torch.randn(2, model.cfg.enc_dim, 1, generator=g) for _ in range(3)]
        glob = torch.randn(2, model.cfg.enc_dim, 1, generator=g)
        ref, inter = model.info_sharing(MultiViewTransformerInput(features=grids, additional_input_tokens=glob,
                                                                  additional_input_tokens_per_view=toks))
        final, taps, out_glob = info_sharing_per_view_shapes(model.info_sharing, grids, toks, glob)
        for a, b in zip(final, ref.features):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
        for tap, r in zip(taps, inter):
            for a, b in zip(tap, r.features):
                torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(out_glob, ref.additional_token_features, atol=1e-5, rtol=1e-5)


def test_views_of_different_shapes_run_forward_and_backward():
    model = build_model("tiny", 0)
    shapes = [(28, 56), (42, 28), (28, 28)]
    img = [torch.randn(2, 3, h, w) for h, w in shapes]
    out = model(img, torch.zeros(2, 3), torch.tensor([[True, False, False], [False, False, True]]))
    assert [tuple(t.shape) for t in out["depth"]] == [(2, h, w) for h, w in shapes]
    assert out["quat"].shape == (2, 3, 4) and out["scale"].shape == (2,)
    sum(t.sum() for t in out["world_points"]).backward()
    assert model.info_sharing.self_attention_blocks[1].attn.qkv.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="multiples of"):
        model([torch.randn(2, 3, 30, 28)] * 2, torch.zeros(2, 2), torch.zeros(2, 2, dtype=torch.bool))


def _relative_error_of_world_points(out: dict, per_view: bool) -> float:
    """max |world - R (d r) + t| / max |world|, the reference composed in float64 from the outputs."""
    from lenscope.train.model import quat_to_rotmat

    rot = quat_to_rotmat(out["quat"].double())
    if per_view:
        ref = [torch.einsum("bij,bhwj->bhwi", rot[:, i], c.double()) + out["trans"][:, i, None, None].double()
               for i, c in enumerate(out["cam_points"])]
        got = out["world_points"]
        assert all(w.dtype == torch.float32 for w in got)
        return max(float((w.double() - r).abs().max() / r.abs().max()) for w, r in zip(got, ref))
    ref = torch.einsum("bkij,bkhwj->bkhwi", rot, out["cam_points"].double()) + out["trans"][:, :, None, None].double()
    assert out["world_points"].dtype == torch.float32
    return float((out["world_points"].double() - ref).abs().max() / ref.abs().max())


def test_world_points_are_composed_in_float32_under_bf16_autocast():
    model = build_model("tiny", 5).eval()
    g = torch.Generator().manual_seed(1)
    img = torch.randn(2, 3, 3, 28, 42, generator=g)
    aspect = torch.randn(2, 3, generator=g)
    pano = torch.tensor([[False, True, False], [True, False, False]])
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        one = model(img, aspect, pano)
        per = model(list(img.unbind(1)), aspect, pano)
    for out, per_view in ((one, False), (per, True)):
        for key in ("trans", "quat", "scale"):
            assert out[key].dtype == torch.float32, key
        # bf16 composition puts 0.3-0.6 % on them; float32 composition leaves float32 rounding only
        assert _relative_error_of_world_points(out, per_view) < 1e-5
