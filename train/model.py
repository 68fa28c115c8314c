"""The MapAnything-architecture reconstruction network with Lenscope's two additions.

Built from MapAnything's own parts (facebookresearch/map-anything, configs/model/mapanything.yaml):
uniception's alternating-attention transformer, DPT head, pose head and MLP scale head, composed as
MapAnything composes them, so that its public checkpoint loads by name
(:func:`load_checkpoint_by_name` reports what did not match; tests/train/data/mapanything_keys.json
lists the published names and shapes):

``encoder.model.*``         DINOv2 ViT (patch_embed.proj, cls_token, pos_embed,
                            blocks.N.{norm1, attn.qkv, attn.proj, ls1.gamma, norm2, mlp.*, ls2.gamma}; no final
                            norm, no mask token, as uniception's encoder with norm_returned_features=False);
                            written here because uniception's DINOv2 encoder fetches code via torch.hub.
``aspect_encoder.*``        Lenscope: MLP g(a_i), zero-initialised last layer, added to every patch token.
``fusion_norm_layer``       LayerNorm after the fusion (addition) of the encoder tokens and the embeddings.
``scale_token``             the learnable scale token that joins global attention.
``info_sharing.*``          uniception's MultiViewAlternatingAttentionTransformerIFR; each view's CLS token
                            rides along as a per-view token, the scale token as a global one.
``dpt_feature_head.*``, ``dpt_regressor_head.*``  uniception's DPTFeature + DPTRegressionProcessor: rays,
                            depth along the ray, confidence, validity logit; with the panorama wrap
                            (Lenscope, no parameters).
``pose_head.*``             uniception's PoseHead: translation and quaternion (x, y, z, w on the wire).
``scale_head.*``            uniception's MLPHead on the scale token: metric scale s (exp).

All frames are OpenCV camera axes; poses are camera-to-world in the frame of a tuple's first view;
depth, translations and points are in the network's normalised scene units (metric = ``scale`` times).

Over 500 lines on purpose: MapAnything's assembly and the two additions are one forward pass;
splitting it would scatter one data flow across files.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F
from uniception.models.info_sharing.alternating_attention_transformer import (
    MultiViewAlternatingAttentionTransformerIFR,
)
from uniception.models.info_sharing.base import MultiViewTransformerInput
from uniception.models.prediction_heads.base import PredictionHeadInput, PredictionHeadLayeredInput
from uniception.models.prediction_heads.dpt import DPTFeature, DPTRegressionProcessor
from uniception.models.prediction_heads.mlp_head import MLPHead
from uniception.models.prediction_heads.pose_head import PoseHead
from uniception.models.utils.transformer_blocks import Mlp, SelfAttentionBlock, SwiGLUFFNFused

from lenscope.camera_models.rotations import quaternion_to_matrix
from lenscope.errors import UserError

#: circular token columns added on each side of a panorama's token grid by the dense head
PANO_WRAP_COLUMNS = 3


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the network; presets in :data:`PRESETS`."""

    patch_size: int = 14  #: pixels per patch side
    enc_dim: int = 64  #: encoder width
    enc_depth: int = 2  #: encoder layers used (the published model keeps the first 24 of ViT-G's 40)
    enc_heads: int = 2  #: encoder attention heads
    enc_ffn: str = "mlp"  #: FFN of the encoder and the alternating transformer: "mlp" (fc1/fc2) or "swiglufused" (w12/w3, DINOv2 ViT-G)
    enc_pos_grid: int = 4  #: side of the pretrained position-embedding grid (37 for 518 px)
    enc_layerscale: float = 1e-5  #: LayerScale init (encoder and alternating transformer)
    info_dim: int = 64  #: alternating-attention width
    info_depth: int = 2  #: alternating-attention layers (even index global, odd index frame)
    info_heads: int = 2  #: alternating-attention heads
    aspect_hidden: int = 16  #: hidden width of the aspect MLP g
    dpt_layer_dims: tuple[int, int, int, int] = (16, 32, 48, 64)  #: DPT reassemble widths
    dpt_feature_dim: int = 32  #: DPT fusion width
    dpt_hidden_dim: int = 16  #: DPT regressor hidden width (after the first conv, which halves dpt_feature_dim)
    pose_dim: int = 64  #: pose-head width, 4 k^2 for an integer k (MapAnything: 4 * patch_size**2)
    pose_resconv_blocks: int = 2  #: residual 1x1-conv blocks in the pose head
    scale_hidden: int = 32  #: scale-head width
    scale_mlp_layers: int = 1  #: scale-head hidden layers

    def __post_init__(self) -> None:
        if self.enc_dim % self.enc_heads or self.info_dim % self.info_heads:
            raise ValueError("enc_dim/info_dim must be divisible by enc_heads/info_heads")
        if self.enc_ffn not in ("mlp", "swiglufused"):
            raise ValueError(f"enc_ffn must be 'mlp' or 'swiglufused', got {self.enc_ffn!r}")
        if self.info_depth < 2:
            raise ValueError("info_depth must be >= 2 (one global and one frame layer)")
        k = math.isqrt(self.pose_dim // 4)
        if 4 * k * k != self.pose_dim:
            raise ValueError(f"pose_dim must be 4 k^2 (uniception's pose head), got {self.pose_dim}")

    def to_dict(self) -> dict:
        """JSON-safe record (a checkpoint's ``model_config``); ``config_io.load_dataclass`` reads it back."""
        return asdict(self)


PRESETS: dict[str, ModelConfig] = {
    "tiny": ModelConfig(),
    "small": ModelConfig(
        enc_dim=192, enc_depth=6, enc_heads=3, enc_pos_grid=16, info_dim=192, info_depth=4, info_heads=3,
        aspect_hidden=64, dpt_layer_dims=(48, 96, 192, 192), dpt_feature_dim=96, dpt_hidden_dim=32,
        pose_dim=256, scale_hidden=128,
    ),
    # The published model (configs/model/mapanything.yaml): first 24 layers of DINOv2 ViT-G/14, 16
    # alternating SwiGLU layers of width 1536, DPT 96/192/384/768 -> 256, regressor 128, pose 784, scale 196.
    "mapanything": ModelConfig(
        enc_dim=1536, enc_depth=24, enc_heads=24, enc_ffn="swiglufused", enc_pos_grid=37,
        info_dim=1536, info_depth=16, info_heads=24, aspect_hidden=464,
        dpt_layer_dims=(96, 192, 384, 768), dpt_feature_dim=256, dpt_hidden_dim=128,
        pose_dim=4 * 14 * 14, pose_resconv_blocks=2, scale_hidden=196, scale_mlp_layers=2,
    ),
}


def model_config(preset: str = "tiny", **overrides) -> ModelConfig:
    """A preset's :class:`ModelConfig` with field overrides."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    return replace(PRESETS[preset], **overrides)


# ----------------------------------------------------------------------------------------------------
# Encoder: DINOv2-style ViT with DINOv2's parameter names
# ----------------------------------------------------------------------------------------------------
class PatchEmbed(nn.Module):
    """Non-overlapping patches -> tokens (``patch_embed.proj``)."""

    def __init__(self, patch_size: int, dim: int):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch_size, stride=patch_size)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)


class DinoV2ViT(nn.Module):
    """DINOv2 vision transformer trunk (no register tokens), truncated to ``depth`` blocks, without
    the final norm and the mask token (uniception's encoder with ``norm_returned_features=False``)."""

    #: DINOv2's ``interpolate_offset``: the position grid is resized by (n + 0.1) / grid
    POS_OFFSET = 0.1

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.enc_dim
        self.patch_size = cfg.patch_size
        self.pos_grid = cfg.enc_pos_grid
        self.patch_embed = PatchEmbed(cfg.patch_size, d)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, d))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + cfg.enc_pos_grid**2, d))
        mlp_layer = SwiGLUFFNFused if cfg.enc_ffn == "swiglufused" else Mlp
        norm = partial(nn.LayerNorm, eps=1e-6)
        self.blocks = nn.ModuleList(
            SelfAttentionBlock(d, cfg.enc_heads, mlp_ratio=4.0, qkv_bias=True, init_values=cfg.enc_layerscale,
                               norm_layer=norm, mlp_layer=mlp_layer)
            for _ in range(cfg.enc_depth)
        )

    def interpolated_pos_embed(self, ht: int, wt: int) -> torch.Tensor:
        """The position embedding resized bicubically from the pretrained grid to ``(ht, wt)`` tokens,
        as DINOv2's ``interpolate_pos_encoding`` does (scale factors (n + 0.1) / grid, no antialiasing)."""
        m = self.pos_grid
        if (ht, wt) == (m, m):
            return self.pos_embed
        cls_pe, patch_pe = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        g = patch_pe.float().reshape(1, m, m, -1).permute(0, 3, 1, 2)
        scale = ((ht + self.POS_OFFSET) / m, (wt + self.POS_OFFSET) / m)
        g = F.interpolate(g, scale_factor=scale, mode="bicubic", antialias=False)
        if g.shape[-2:] != (ht, wt):
            raise ValueError(f"position grid {m} resized to {tuple(g.shape[-2:])}, wanted {(ht, wt)}")
        patch_pe = g.permute(0, 2, 3, 1).reshape(1, ht * wt, -1)
        return torch.cat([cls_pe.float(), patch_pe], dim=1).to(self.pos_embed.dtype)

    def forward(self, img: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``img`` (N, 3, h, w) normalised RGB -> (patch tokens (N, h/p * w/p, enc_dim), CLS tokens (N, enc_dim))."""
        n, _, h, w = img.shape
        ht, wt = h // self.patch_size, w // self.patch_size
        x = self.patch_embed(img)
        x = torch.cat([self.cls_token.expand(n, -1, -1), x], dim=1) + self.interpolated_pos_embed(ht, wt)
        for blk in self.blocks:
            x = blk(x)
        return x[:, 1:], x[:, 0]


class ImageEncoder(nn.Module):
    """Wrapper giving the ``encoder.model.*`` prefix of uniception's DINOv2 encoder."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.model = DinoV2ViT(cfg)

    def forward(self, img: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.model(img)


class AspectEncoder(nn.Module):
    """g(a): MLP from the log aspect ratio a_i = log(W_i/H_i) to a token-sized vector.

    The last layer is zero-initialised, so a fresh embedding leaves the network unchanged.
    """

    def __init__(self, hidden: int, dim: int):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(1, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU(),
                                 nn.Linear(hidden, dim))
        self.zero_last()

    def zero_last(self) -> None:
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def forward(self, aspect: torch.Tensor) -> torch.Tensor:
        """``aspect`` (...,) -> (..., dim)."""
        return self.mlp(aspect.unsqueeze(-1))


# ----------------------------------------------------------------------------------------------------
# MapAnything's parts (uniception), built as MapAnything builds them
# ----------------------------------------------------------------------------------------------------
def info_sharing_taps(depth: int) -> list[int]:
    """The two intermediate layers the DPT reads (MapAnything: 7 and 11 of 16)."""
    return [max(depth // 2 - 1, 0), max(3 * depth // 4 - 1, 1)]


def build_info_sharing(cfg: ModelConfig) -> MultiViewAlternatingAttentionTransformerIFR:
    """uniception's alternating-attention transformer with MapAnything's arguments
    (configs/model/info_sharing/aat_ifr_16_layers_vitg_dim.yaml at full size)."""
    return MultiViewAlternatingAttentionTransformerIFR(
        name="aat_ifr", input_embed_dim=cfg.enc_dim, depth=cfg.info_depth, dim=cfg.info_dim,
        num_heads=cfg.info_heads, mlp_ratio=4.0, qkv_bias=True, qk_norm=False, init_values=cfg.enc_layerscale,
        mlp_layer=SwiGLUFFNFused if cfg.enc_ffn == "swiglufused" else Mlp,
        distinguish_ref_and_non_ref_views=True, use_pe_for_non_reference_views=False,
        indices=info_sharing_taps(cfg.info_depth), norm_intermediate=True, gradient_checkpointing=False)


# ----------------------------------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------------------------------
def quat_to_rotmat(q: torch.Tensor) -> torch.Tensor:
    """Quaternions (..., 4) (w, x, y, z), Hamilton, normalised -> rotation matrices (..., 3, 3)
    (``lenscope.camera_models.rotations.quaternion_to_matrix``, differentiable)."""
    return quaternion_to_matrix(q)


def info_sharing_per_view_shapes(aat: MultiViewAlternatingAttentionTransformerIFR, grids: list[torch.Tensor],
                                 view_tokens: list[torch.Tensor], global_tokens: torch.Tensor
                                 ) -> tuple[list[torch.Tensor], list[list[torch.Tensor]], torch.Tensor]:
    """uniception's alternating-attention forward (the IFR variant as MapAnything configures it: one
    token per view, global tokens, the reference-view embedding, normalised intermediates) for views
    whose token grids differ in shape, with the same modules and parameters.

    ``grids``: K maps (B, C, ht_i, wt_i); ``view_tokens``: K (B, C, 1); ``global_tokens`` (B, C, T).
    Global blocks attend over every token of the tuple; frame blocks over each view's tokens (its
    grid and its own token). Returns the final view maps (B, dim, ht_i, wt_i), the intermediate maps
    at the IFR's taps, and the final global tokens (B, dim, T). Equal shapes give uniception's result.
    """
    from uniception.models.utils.intermediate_feature_return import feature_take_indices

    b = grids[0].shape[0]
    sizes = [g.shape[-2] * g.shape[-1] + t.shape[-1] for g, t in zip(grids, view_tokens)]
    x = torch.cat([torch.cat([g.reshape(b, g.shape[1], -1), t], dim=2) for g, t in zip(grids, view_tokens)]
                  + [global_tokens], dim=2).transpose(1, 2)
    x = aat.proj_embed(x)
    n_views = sum(sizes)
    ref = aat.view_pos_table[0].clone().detach().reshape(1, 1, aat.dim)
    x = torch.cat([x[:, :sizes[0]] + ref, x[:, sizes[0]:]], dim=1)
    take, _ = feature_take_indices(aat.depth, aat.indices)
    taps = []
    for d in range(aat.depth):
        block = aat.self_attention_blocks[d]
        if d % 2 == 0:
            x = block(x, None)
        else:
            parts = list(x[:, :n_views].split(sizes, dim=1))
            x = torch.cat([block(p.contiguous(), None) for p in parts] + [x[:, n_views:]], dim=1)
        if d in take:
            taps.append(aat.norm(x) if aat.norm_intermediate else x)

    def split(y: torch.Tensor) -> list[torch.Tensor]:
        out = []
        for g, part in zip(grids, y[:, :n_views].split(sizes, dim=1)):
            ht, wt = g.shape[-2:]
            out.append(part[:, :ht * wt].transpose(1, 2).reshape(b, aat.dim, ht, wt).contiguous())
        return out

    final = aat.norm(x)
    return split(final), [split(t) for t in taps], final[:, n_views:].transpose(1, 2).contiguous()


def wrap_columns(x: torch.Tensor, n: int) -> torch.Tensor:
    """Pad the last axis of ``x`` circularly with ``n`` columns on each side."""
    return torch.cat([x[..., -n:], x, x[..., :n]], dim=-1)


# ----------------------------------------------------------------------------------------------------
# The network
# ----------------------------------------------------------------------------------------------------
class LenscopeMapAnything(nn.Module):
    """MapAnything network + aspect-ratio embedding + panorama wrap.

    ``forward(img, aspect, is_pano)``: ``img`` (B, K, 3, h, w) normalised RGB (sides multiples of the
    patch size), ``aspect`` (B, K) a_i = log(W_i/H_i), ``is_pano`` (B, K) bool. Returns a dict:
    ``rays`` (B,K,h,w,3) unit, camera frame; ``depth`` (B,K,h,w) along the ray, > 0; ``conf`` (B,K,h,w) >= 1;
    ``mask_logit`` (B,K,h,w); ``quat`` (B,K,4) and ``trans`` (B,K,3) camera-to-world in the shared frame;
    ``cam_points`` = depth * rays; ``world_points`` = R cam_points + t (normalised units);
    ``scale`` (B,) metric scale; ``metric_world_points`` = scale * world_points.
    """

    def __init__(self, cfg: ModelConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or ModelConfig()
        self.encoder = ImageEncoder(cfg)
        self.aspect_encoder = AspectEncoder(cfg.aspect_hidden, cfg.enc_dim)
        self.fusion_norm_layer = nn.LayerNorm(cfg.enc_dim, eps=1e-6)
        self.scale_token = nn.Parameter(torch.zeros(cfg.enc_dim))
        self.info_sharing = build_info_sharing(cfg)
        self.dpt_feature_head = DPTFeature(
            patch_size=cfg.patch_size, hooks=[0, 1, 2, 3], input_feature_dims=[cfg.enc_dim] + [cfg.info_dim] * 3,
            layer_dims=list(cfg.dpt_layer_dims), feature_dim=cfg.dpt_feature_dim)
        self.dpt_regressor_head = DPTRegressionProcessor(
            input_feature_dim=cfg.dpt_feature_dim, output_dim=6,
            hidden_dims=[cfg.dpt_feature_dim // 2, cfg.dpt_hidden_dim])
        self.pose_head = PoseHead(patch_size=math.isqrt(cfg.pose_dim // 4), input_feature_dim=cfg.info_dim,
                                  num_resconv_block=cfg.pose_resconv_blocks, rot_representation_dim=4)
        self.scale_head = MLPHead(input_feature_dim=cfg.info_dim, output_dim=1,
                                  num_mlp_layers=cfg.scale_mlp_layers, hidden_dim=cfg.scale_hidden)

    # -- initialisation ---------------------------------------------------------------------------
    @torch.no_grad()
    def reset_parameters(self, seed: int) -> None:
        """Deterministic random init from ``seed`` (truncated normal 0.02 for weights, zero biases,
        unit norms, LayerScale at its init value, the aspect MLP's last layer zero, and the pose
        head's rotation bias at the identity quaternion)."""
        g = torch.Generator(device="cpu").manual_seed(int(seed))
        for name, p in self.named_parameters():
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":
                p.fill_(self.cfg.enc_layerscale)
            elif leaf == "bias":
                p.zero_()
            elif p.ndim == 1 and leaf == "weight":  # LayerNorm
                p.fill_(1.0)
            else:
                t = torch.empty(p.shape, dtype=torch.float32)
                if p.ndim == 4:  # convolutions: PyTorch default (Kaiming uniform, a = sqrt 5)
                    nn.init.kaiming_uniform_(t, a=math.sqrt(5), generator=g)
                else:
                    nn.init.trunc_normal_(t, std=0.02, a=-0.04, b=0.04, generator=g)
                p.copy_(t.to(p.dtype))
        self.aspect_encoder.zero_last()
        self.pose_head.fc_rot.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 1.0]))  # (x, y, z, w): identity

    # -- forward ----------------------------------------------------------------------------------
    def _dense(self, feats: list[torch.Tensor], size: tuple[int, int], wrap: bool) -> torch.Tensor:
        """DPT on four (N, C, ht, wt) maps -> (N, 6, h, w); with ``wrap`` the token grids are padded
        circularly by :data:`PANO_WRAP_COLUMNS` columns on each side and the output is cropped back."""
        h, w = size
        p = self.cfg.patch_size
        n = PANO_WRAP_COLUMNS
        if wrap:
            feats = [wrap_columns(f, n) for f in feats]
            w = w + 2 * n * p
        out = self.dpt_regressor_head(self.dpt_feature_head(PredictionHeadLayeredInput(feats, (h, w)))).decoded_channels
        return out[..., n * p: w - n * p] if wrap else out

    @staticmethod
    def _decode_dense(out: torch.Tensor) -> dict[str, torch.Tensor]:
        """The dense head's six channels (..., 6) -> unit rays, depth > 0, confidence >= 1, mask logit."""
        return {"rays": F.normalize(out[..., 0:3], dim=-1, eps=1e-8), "depth": torch.exp(out[..., 3].clamp(max=20.0)),
                "conf": 1.0 + torch.exp(out[..., 4].clamp(max=20.0)), "mask_logit": out[..., 5]}

    @staticmethod
    def _decode_pose(pose: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Pose head (B, K, 7) and scale head outputs -> translation, quaternion (w, x, y, z), scale (B,)."""
        quat = F.normalize(pose[..., [6, 3, 4, 5]], dim=-1, eps=1e-8)  # (x, y, z, w) -> (w, x, y, z)
        return pose[..., :3], quat, torch.exp(s.decoded_channels[:, 0, 0].clamp(max=20.0))

    def forward(self, img: torch.Tensor | list[torch.Tensor], aspect: torch.Tensor,
                is_pano: torch.Tensor) -> dict[str, torch.Tensor | list[torch.Tensor]]:
        if isinstance(img, (list, tuple)):
            return self._forward_per_view(list(img), aspect, is_pano)
        if img.ndim != 5 or img.shape[2] != 3:
            raise ValueError(f"img must be (B, K, 3, h, w), got {tuple(img.shape)}")
        b, k, _, h, w = img.shape
        p = self.cfg.patch_size
        if h % p or w % p:
            raise ValueError(f"image sides must be multiples of {p}, got {h}x{w}")
        if aspect.shape != (b, k) or is_pano.shape != (b, k):
            raise ValueError("aspect and is_pano must be (B, K)")
        ht, wt = h // p, w // p
        # views major, as MapAnything stacks them: row v * b + i is view v of tuple i
        tok, cls = self.encoder(img.transpose(0, 1).reshape(k * b, 3, h, w))
        emb = self.aspect_encoder(aspect.transpose(0, 1).reshape(k * b).to(tok.dtype))
        tok = self.fusion_norm_layer(tok + emb.unsqueeze(1))
        # (K*B, C, ht, wt), contiguous as MapAnything's (the DPT's convolutions then sum in its order)
        grid = tok.transpose(1, 2).reshape(k * b, -1, ht, wt).contiguous()
        inp = MultiViewTransformerInput(
            features=list(grid.chunk(k)),
            additional_input_tokens=self.scale_token.to(tok.dtype).reshape(1, -1, 1).expand(b, -1, 1),
            additional_input_tokens_per_view=[c.unsqueeze(-1) for c in cls.chunk(k)])
        final, inter = self.info_sharing(inp)
        feats = [grid, torch.cat(inter[0].features), torch.cat(inter[1].features), torch.cat(final.features)]
        dev = img.device.type
        with torch.autocast(dev, enabled=False):  # the heads run in float32, as in MapAnything
            feats = [f.float() for f in feats]
            pano = is_pano.transpose(0, 1).reshape(k * b).bool()
            out = feats[0].new_zeros(k * b, 6, h, w)
            for flag in (False, True):
                idx = torch.nonzero(pano == flag).flatten()
                if idx.numel():
                    out = out.index_copy(0, idx, self._dense([f[idx] for f in feats], (h, w), wrap=flag))
            pose = self.pose_head(PredictionHeadInput(last_feature=feats[3])).decoded_channels  # (K*B, 3 + 4)
            s = self.scale_head(PredictionHeadInput(last_feature=final.additional_token_features.float()))
            # decoding and every geometric composition in float32 too (an autocast einsum would run in bf16)
            dense = self._decode_dense(out.reshape(k, b, 6, h, w).permute(1, 0, 3, 4, 2))
            trans, quat, scale = self._decode_pose(pose.reshape(k, b, 7).transpose(0, 1), s)
            cam_points = dense["depth"].unsqueeze(-1) * dense["rays"]
            rot = quat_to_rotmat(quat)
            world = torch.einsum("bkij,bkhwj->bkhwi", rot, cam_points) + trans[:, :, None, None, :]
        return {
            **dense, "quat": quat, "trans": trans,
            "cam_points": cam_points, "world_points": world, "scale": scale,
            "metric_world_points": scale[:, None, None, None, None] * world,
        }

    def _forward_per_view(self, img: list[torch.Tensor], aspect: torch.Tensor,
                          is_pano: torch.Tensor) -> dict[str, torch.Tensor | list[torch.Tensor]]:
        """``forward`` for views of different shapes: ``img`` is K tensors (B, 3, h_i, w_i); the dense
        outputs are lists of K per-view tensors ((B, h_i, w_i, ...)), the poses and scale tensors."""
        k, p = len(img), self.cfg.patch_size
        if k < 1 or any(t.ndim != 4 or t.shape[1] != 3 or t.shape[0] != img[0].shape[0] for t in img):
            raise ValueError(f"img: expected K tensors (B, 3, h_i, w_i), got {[tuple(t.shape) for t in img]}")
        b = img[0].shape[0]
        if any(t.shape[2] % p or t.shape[3] % p for t in img):
            raise ValueError(f"image sides must be multiples of {p}, got {[tuple(t.shape[2:]) for t in img]}")
        if aspect.shape != (b, k) or is_pano.shape != (b, k):
            raise ValueError("aspect and is_pano must be (B, K)")
        grids, clss = [], []
        for i, view in enumerate(img):
            tok, cls = self.encoder(view)
            tok = self.fusion_norm_layer(tok + self.aspect_encoder(aspect[:, i].to(tok.dtype)).unsqueeze(1))
            grids.append(tok.transpose(1, 2).reshape(b, -1, view.shape[2] // p, view.shape[3] // p).contiguous())
            clss.append(cls)
        final, taps, glob = info_sharing_per_view_shapes(
            self.info_sharing, grids, [c.unsqueeze(-1) for c in clss],
            self.scale_token.to(grids[0].dtype).reshape(1, -1, 1).expand(b, -1, 1))
        outs, poses = [], []
        with torch.autocast(img[0].device.type, enabled=False):
            for i, view in enumerate(img):
                feats = [f.float() for f in (grids[i], taps[0][i], taps[1][i], final[i])]
                size = tuple(view.shape[2:])
                out = feats[0].new_zeros(b, 6, *size)
                for flag in (False, True):
                    idx = torch.nonzero(is_pano[:, i].bool() == flag).flatten()
                    if idx.numel():
                        out = out.index_copy(0, idx, self._dense([f[idx] for f in feats], size, wrap=flag))
                outs.append(out.permute(0, 2, 3, 1))
                poses.append(self.pose_head(PredictionHeadInput(last_feature=feats[3])).decoded_channels)
            s = self.scale_head(PredictionHeadInput(last_feature=glob.float()))
            trans, quat, scale = self._decode_pose(torch.stack(poses, dim=1), s)
            rot = quat_to_rotmat(quat)
            res: dict[str, list[torch.Tensor]] = {key: [] for key in ("rays", "depth", "conf", "mask_logit",
                                                                       "cam_points", "world_points",
                                                                       "metric_world_points")}
            for i, out in enumerate(outs):
                dense = self._decode_dense(out)
                cam = dense["depth"].unsqueeze(-1) * dense["rays"]
                world = torch.einsum("bij,bhwj->bhwi", rot[:, i], cam) + trans[:, i, None, None, :]
                for key, value in {**dense, "cam_points": cam, "world_points": world,
                                   "metric_world_points": scale[:, None, None, None] * world}.items():
                    res[key].append(value)
        return {**res, "quat": quat, "trans": trans, "scale": scale}


def build_model(cfg: ModelConfig | str = "tiny", seed: int = 0, device: str | torch.device = "cpu") -> LenscopeMapAnything:
    """Build the network from a config or preset name with deterministic init from ``seed``."""
    cfg = model_config(cfg) if isinstance(cfg, str) else cfg
    model = LenscopeMapAnything(cfg)
    if torch.device(device).type != "meta":
        model.reset_parameters(seed)
    return model.to(device)


# ----------------------------------------------------------------------------------------------------
# Activation checkpointing
# ----------------------------------------------------------------------------------------------------
def parse_block_ranges(spec: str, enc_depth: int, info_depth: int) -> tuple[list[int], list[int]]:
    """Encoder and alternating-transformer block indices from ``spec``: "none", "all", or a comma
    list of ``encoder`` / ``info`` (every block of that part) and ``encoder:a-b`` / ``info:i``
    (blocks a..b inclusive, or block i). ValueError naming the bad item."""
    enc: set[int] = set()
    info: set[int] = set()
    spec = spec.strip()
    if spec in ("", "none"):
        return [], []
    if spec == "all":
        return list(range(enc_depth)), list(range(info_depth))
    for item in spec.split(","):
        part, _, rng = item.strip().partition(":")
        if part not in ("encoder", "info"):
            raise ValueError(f"{item.strip()!r}: expected encoder[:a-b] or info[:a-b]")
        depth, out = (enc_depth, enc) if part == "encoder" else (info_depth, info)
        if not rng:
            out.update(range(depth))
            continue
        try:
            a, _, b = rng.partition("-")
            lo, hi = int(a), int(b or a)
        except ValueError:
            raise ValueError(f"{item.strip()!r}: block range must be a or a-b") from None
        if not 0 <= lo <= hi < depth:
            raise ValueError(f"{item.strip()!r}: {part} has blocks 0-{depth - 1}")
        out.update(range(lo, hi + 1))
    return sorted(enc), sorted(info)


def set_activation_checkpointing(model: "LenscopeMapAnything", spec: str) -> tuple[list[int], list[int]]:
    """Recompute the activations of the blocks named by ``spec`` (:func:`parse_block_ranges`) in the
    backward pass instead of keeping them (``torch.utils.checkpoint``, non-reentrant), only while
    training with gradients on; other blocks run as usual. Parameter names do not change. Returns the
    (encoder, info) block indices now checkpointed."""
    enc_blocks = model.encoder.model.blocks
    info_blocks = model.info_sharing.self_attention_blocks
    enc, info = parse_block_ranges(spec, len(enc_blocks), len(info_blocks))
    for chosen, blocks in ((enc, enc_blocks), (info, info_blocks)):
        for i, block in enumerate(blocks):
            block.__dict__.pop("forward", None)  # back to the class's forward
            if i in chosen:
                block.forward = _checkpointed(block)
    return enc, info


def _checkpointed(block: nn.Module):
    forward = block.forward

    def run(*args, **kwargs):
        if block.training and torch.is_grad_enabled():
            return torch.utils.checkpoint.checkpoint(forward, *args, use_reentrant=False, **kwargs)
        return forward(*args, **kwargs)

    return run


# ----------------------------------------------------------------------------------------------------
# Checkpoints from other sources
# ----------------------------------------------------------------------------------------------------
@dataclass
class LoadReport:
    """What :func:`load_checkpoint_by_name` did."""

    loaded: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)  #: model parameters the file lacks
    unexpected: list[str] = field(default_factory=list)  #: file entries the model has no place for
    mismatched: list[str] = field(default_factory=list)  #: same name, other shape

    def summary(self) -> str:
        def some(names: list[str]) -> str:
            if not names:
                return ""
            return " (" + ", ".join(names[:3]) + (", ..." if len(names) > 3 else "") + ")"

        return (f"loaded {len(self.loaded)}, missing {len(self.missing)}{some(self.missing)}, unexpected "
                f"{len(self.unexpected)}{some(self.unexpected)}, shape mismatches {len(self.mismatched)}"
                f"{some(self.mismatched)}")


def _extract_state_dict(obj) -> dict[str, torch.Tensor]:
    for key in ("model", "state_dict", "module"):
        if isinstance(obj, dict) and key in obj and isinstance(obj[key], dict):
            obj = obj[key]
    if not isinstance(obj, dict):
        raise UserError("checkpoint holds no state dict")
    out = {}
    for name, v in obj.items():
        if not torch.is_tensor(v):
            continue
        name = name.removeprefix("module.")
        # MapAnything registers its DPT twice (dense_head = Sequential(feature, regressor))
        name = name.replace("dense_head.0.", "dpt_feature_head.").replace("dense_head.1.", "dpt_regressor_head.")
        out[name] = v
    return out


def plan_load(own: dict[str, torch.Tensor], src: dict[str, torch.Tensor]) -> tuple[LoadReport, dict[str, str]]:
    """Match a model's ``state_dict(keep_vars=True)`` against a source state dict by name and shape
    (shapes only: meta tensors work). Names that share one tensor (uniception's DPT lists its convs
    twice) form one group, satisfied by any of its names. Returns the report and, per loadable
    model name, the source name to copy (a ``pos_embed`` of another grid is marked for resizing)."""
    groups: dict[int, list[str]] = {}
    for name, t in own.items():
        groups.setdefault(id(t), []).append(name)
    report, plan = LoadReport(), {}
    for names in groups.values():
        t = own[names[0]]
        hits = [n for n in names if n in src]
        if not hits:
            report.missing.extend(names)
        elif src[hits[0]].shape == t.shape or (names[0].endswith("pos_embed") and src[hits[0]].ndim == 3
                                               and src[hits[0]].shape[-1] == t.shape[-1]):
            plan[names[0]] = hits[0]
            report.loaded.extend(names)
        else:
            report.mismatched.extend(names)
    report.unexpected = sorted(set(src) - set(own))
    return report, plan


def load_checkpoint_by_name(model: nn.Module, path: str | Path, strict_shapes: bool = True) -> LoadReport:
    """Copy the tensors of a local checkpoint file (torch or safetensors) into ``model`` by parameter
    name (:func:`plan_load`). Never downloads. Returns the :class:`LoadReport`."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: checkpoint file not found")
    if path.suffix == ".safetensors":
        try:
            from safetensors.torch import load_file
        except ImportError as exc:
            raise UserError(f"{path}: reading .safetensors needs the safetensors package") from exc
        raw = load_file(str(path))
    else:
        raw = torch.load(path, map_location="cpu", weights_only=False)
    src = _extract_state_dict(raw)
    own = model.state_dict(keep_vars=True)
    report, plan = plan_load(own, src)
    if strict_shapes and report.mismatched:
        raise UserError(f"{path}: shape mismatch for {report.mismatched[:3]} ... ({len(report.mismatched)} tensors)")
    new_state = {}
    for name, from_name in plan.items():
        t, v = own[name], src[from_name]
        if v.shape != t.shape:  # a pos_embed of another pretrained grid: interpolate
            v = _resize_pos_embed(v, t.shape)
        new_state[name] = v.to(t.dtype)
    model.load_state_dict(new_state, strict=False)
    return report


def _resize_pos_embed(pe: torch.Tensor, shape: torch.Size) -> torch.Tensor:
    n_src, n_dst = int(math.isqrt(pe.shape[1] - 1)), int(math.isqrt(shape[1] - 1))
    g = pe[:, 1:].reshape(1, n_src, n_src, -1).permute(0, 3, 1, 2).float()
    g = F.interpolate(g, size=(n_dst, n_dst), mode="bicubic", align_corners=False)
    return torch.cat([pe[:, :1].float(), g.permute(0, 2, 3, 1).reshape(1, n_dst * n_dst, -1)], dim=1)


class OfficialMapAnythingAdapter(nn.Module):
    """Wraps the official ``mapanything`` package (if the user installed it) behind this module's
    forward signature. Loads only from a local path or an already-cached Hugging Face id; nothing is
    downloaded unless ``allow_download`` is set. The aspect embedding and panorama wrap are not
    part of the official model: ``aspect`` and ``is_pano`` are ignored."""

    def __init__(self, name_or_path: str, allow_download: bool = False):
        super().__init__()
        try:
            from mapanything.models import MapAnything  # type: ignore[import-not-found]
        except ImportError as exc:
            raise UserError("the official model needs the mapanything package "
                            "(pip install from github.com/facebookresearch/map-anything)") from exc
        import os

        if not allow_download:
            os.environ.setdefault("HF_HUB_OFFLINE", "1")
        self.net = MapAnything.from_pretrained(name_or_path)

    def forward(self, img: torch.Tensor, aspect: torch.Tensor, is_pano: torch.Tensor) -> dict[str, torch.Tensor]:
        b, k = img.shape[:2]
        views = [{"img": img[:, i], "data_norm_type": ["dinov2"] * b} for i in range(k)]
        preds = self.net(views)
        with torch.autocast(img.device.type, enabled=False):  # the geometry in float32, as MapAnything composes it
            return self._compose([{n: v.float() if torch.is_tensor(v) else v for n, v in p.items()} for p in preds], b)

    @staticmethod
    def _compose(preds: list[dict], b: int) -> dict[str, torch.Tensor]:
        """The official per-view predictions -> this module's outputs (normalised depth and translations)."""
        scale = preds[0]["metric_scaling_factor"].reshape(b)
        # the official depth and translations come out metric (times the scale); ours are normalised
        rays = torch.stack([p["ray_directions"] for p in preds], 1)
        depth = torch.stack([p["depth_along_ray"][..., 0] for p in preds], 1) / scale[:, None, None, None]
        quat_xyzw = torch.stack([p["cam_quats"] for p in preds], 1)
        quat = torch.cat([quat_xyzw[..., 3:], quat_xyzw[..., :3]], -1)
        trans = torch.stack([p["cam_trans"] for p in preds], 1) / scale[:, None, None]
        cam_points = depth.unsqueeze(-1) * rays
        world = torch.einsum("bkij,bkhwj->bkhwi", quat_to_rotmat(quat), cam_points) + trans[:, :, None, None]
        conf = torch.stack([p.get("conf", torch.ones_like(depth[:, 0])) for p in preds], 1)
        mask_logit = torch.stack([p["non_ambiguous_mask_logits"] for p in preds], 1) \
            if "non_ambiguous_mask_logits" in preds[0] else torch.zeros_like(depth)
        return {"rays": rays, "depth": depth, "conf": conf, "mask_logit": mask_logit, "quat": quat,
                "trans": trans, "cam_points": cam_points, "world_points": world, "scale": scale,
                "metric_world_points": scale[:, None, None, None, None] * world}


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
