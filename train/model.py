"""The MapAnything-architecture reconstruction network with Lenscope's two additions.

Structure and parameter names follow MapAnything (facebookresearch/map-anything) so that its public
checkpoint loads by name (:func:`load_checkpoint_by_name` reports what did not match):

``encoder.model.*``         DINOv2 ViT (patch_embed.proj, cls_token, pos_embed, mask_token,
                            blocks.N.{norm1, attn.qkv, attn.proj, ls1.gamma, norm2, mlp.*, ls2.gamma}, norm);
                            written here because uniception's DINOv2 encoder fetches code via torch.hub.
``aspect_encoder.*``        Lenscope: MLP g(a_i), zero-initialised last layer, added to every patch token.
``fusion_norm_layer``       LayerNorm after the fusion (addition) of the encoder tokens and the embeddings.
``scale_token``             the learnable scale token that joins global attention.
``info_sharing.*``          alternating-attention transformer (even layers global, odd layers frame),
                            blocks are uniception's ``SelfAttentionBlock``.
``dpt_feature_head.*``, ``dpt_regressor_head.*``  DPT dense head: rays, depth along the ray, confidence,
                            validity logit; with the panorama wrap (Lenscope, no parameters).
``pose_head.*``             conv pooling + MLP per view: unit quaternion (w, x, y, z) and translation.
``scale_head.*``            MLP on the scale token: metric scale s (exp).

All frames are OpenCV camera axes; poses are camera-to-world in the frame of a tuple's first view;
depth, translations and points are in the network's normalised scene units (metric = ``scale`` times).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F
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
    enc_ffn: str = "mlp"  #: "mlp" (fc1/fc2) or "swiglufused" (w12/w3, DINOv2 ViT-G)
    enc_pos_grid: int = 4  #: side of the pretrained position-embedding grid (37 for 518 px)
    enc_layerscale: float = 1e-5  #: LayerScale init
    info_dim: int = 64  #: alternating-attention width
    info_depth: int = 2  #: alternating-attention layers (even index global, odd index frame)
    info_heads: int = 2  #: alternating-attention heads
    aspect_hidden: int = 16  #: hidden width of the aspect MLP g
    dpt_layer_dims: tuple[int, int, int, int] = (16, 32, 48, 64)  #: DPT reassemble widths
    dpt_feature_dim: int = 32  #: DPT fusion width
    dpt_hidden_dim: int = 16  #: DPT regressor hidden width
    pose_dim: int = 64  #: pose-head width (MapAnything: 4 * patch_size**2)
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

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        d = dict(d)
        if "dpt_layer_dims" in d:
            d["dpt_layer_dims"] = tuple(d["dpt_layer_dims"])
        return cls(**d)


PRESETS: dict[str, ModelConfig] = {
    "tiny": ModelConfig(),
    "small": ModelConfig(
        enc_dim=192, enc_depth=6, enc_heads=3, enc_pos_grid=16, info_dim=192, info_depth=4, info_heads=3,
        aspect_hidden=64, dpt_layer_dims=(48, 96, 192, 192), dpt_feature_dim=96, dpt_hidden_dim=32,
        pose_dim=256, scale_hidden=128,
    ),
    # The published model: first 24 layers of DINOv2 ViT-G/14, 16 alternating layers of width 1536.
    "mapanything": ModelConfig(
        enc_dim=1536, enc_depth=24, enc_heads=24, enc_ffn="swiglufused", enc_pos_grid=37,
        info_dim=1536, info_depth=16, info_heads=24, aspect_hidden=464,
        dpt_layer_dims=(256, 512, 1024, 1024), dpt_feature_dim=256, dpt_hidden_dim=32,
        pose_dim=4 * 14 * 14, pose_resconv_blocks=2, scale_hidden=1536, scale_mlp_layers=2,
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
    """DINOv2 vision transformer trunk (no register tokens), truncated to ``depth`` blocks."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.enc_dim
        self.patch_size = cfg.patch_size
        self.pos_grid = cfg.enc_pos_grid
        self.patch_embed = PatchEmbed(cfg.patch_size, d)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, d))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + cfg.enc_pos_grid**2, d))
        # unused (no masked-token training here); kept frozen so DINOv2 weights load by name
        self.mask_token = nn.Parameter(torch.zeros(1, d), requires_grad=False)
        mlp_layer = SwiGLUFFNFused if cfg.enc_ffn == "swiglufused" else Mlp
        norm = partial(nn.LayerNorm, eps=1e-6)
        self.blocks = nn.ModuleList(
            SelfAttentionBlock(d, cfg.enc_heads, mlp_ratio=4.0, qkv_bias=True, init_values=cfg.enc_layerscale,
                               norm_layer=norm, mlp_layer=mlp_layer)
            for _ in range(cfg.enc_depth)
        )
        self.norm = norm(d)

    def interpolated_pos_embed(self, ht: int, wt: int) -> torch.Tensor:
        """The position embedding resized bicubically from the pretrained grid to ``(ht, wt)`` tokens."""
        cls_pe, patch_pe = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        if (ht, wt) != (self.pos_grid, self.pos_grid):
            g = patch_pe.reshape(1, self.pos_grid, self.pos_grid, -1).permute(0, 3, 1, 2)
            g = F.interpolate(g.float(), size=(ht, wt), mode="bicubic", align_corners=False)
            patch_pe = g.to(self.pos_embed.dtype).permute(0, 2, 3, 1).reshape(1, ht * wt, -1)
        return torch.cat([cls_pe, patch_pe], dim=1)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
        """``img`` (N, 3, h, w) normalised RGB -> patch tokens (N, h/p * w/p, enc_dim) after ``norm``."""
        n, _, h, w = img.shape
        ht, wt = h // self.patch_size, w // self.patch_size
        x = self.patch_embed(img)
        x = torch.cat([self.cls_token.expand(n, -1, -1), x], dim=1) + self.interpolated_pos_embed(ht, wt)
        for blk in self.blocks:
            x = blk(x)
        return self.norm(x)[:, 1:]


class ImageEncoder(nn.Module):
    """Wrapper giving the ``encoder.model.*`` prefix of uniception's DINOv2 encoder."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.model = DinoV2ViT(cfg)

    def forward(self, img: torch.Tensor) -> torch.Tensor:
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
# Alternating-attention multi-view transformer
# ----------------------------------------------------------------------------------------------------
def sinusoid_table(n: int, dim: int, base: float = 10000.0) -> torch.Tensor:
    """Sinusoidal encodings (n, dim) (as in uniception's reference-view encoding)."""
    pos = torch.arange(n, dtype=torch.float64)[:, None]
    i = torch.arange(dim, dtype=torch.float64)[None]
    angle = pos / base ** (2 * (i // 2) / dim)
    table = torch.where(i % 2 == 0, torch.sin(angle), torch.cos(angle))
    return table.float()


class AlternatingAttention(nn.Module):
    """Even-index layers attend globally over all views' tokens plus extra tokens (the scale token);
    odd-index layers attend within each view. Returns the normed output and intermediate outputs."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.dim = cfg.info_dim
        self.depth = cfg.info_depth
        self.proj_embed = nn.Linear(cfg.enc_dim, cfg.info_dim) if cfg.enc_dim != cfg.info_dim else nn.Identity()
        norm = partial(nn.LayerNorm, eps=1e-6)
        self.self_attention_blocks = nn.ModuleList(
            SelfAttentionBlock(cfg.info_dim, cfg.info_heads, mlp_ratio=4.0, qkv_bias=True, norm_layer=norm,
                               mlp_layer=Mlp)
            for _ in range(cfg.info_depth)
        )
        self.norm = norm(cfg.info_dim)
        self.register_buffer("view_pos_table", sinusoid_table(1, cfg.info_dim))
        # the DPT taps: two intermediate layers and the final output
        self.taps = (max(self.depth // 2 - 1, 0), max(3 * self.depth // 4 - 1, 1))

    def forward(self, views: torch.Tensor, extra: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, list]:
        """``views`` (B, K, T, C_enc), ``extra`` (B, E, C_enc) -> (views (B, K, T, C), extra (B, E, C), taps)."""
        b, k, t, _ = views.shape
        x = self.proj_embed(torch.cat([views.reshape(b, k * t, -1), extra], dim=1))
        ref = torch.zeros_like(x)
        ref[:, :t] = self.view_pos_table[0]
        x = x + ref  # marks the reference (first) view
        taps = []
        for i, blk in enumerate(self.self_attention_blocks):
            if i % 2 == 0:
                x = blk(x)
            else:
                v, ex = x[:, : k * t], x[:, k * t:]
                v = blk(v.reshape(b * k, t, self.dim)).reshape(b, k * t, self.dim)
                x = torch.cat([v, ex], dim=1)
            if i in self.taps:
                taps.append(x[:, : k * t].reshape(b, k, t, self.dim))
        x = self.norm(x)
        return x[:, : k * t].reshape(b, k, t, self.dim), x[:, k * t:], taps


# ----------------------------------------------------------------------------------------------------
# DPT dense head
# ----------------------------------------------------------------------------------------------------
class ResidualConvUnit(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv1 = nn.Conv2d(dim, dim, 3, padding=1)
        self.conv2 = nn.Conv2d(dim, dim, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv2(F.relu(self.conv1(F.relu(x))))


class FeatureFusionBlock(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.resConfUnit1 = ResidualConvUnit(dim)
        self.resConfUnit2 = ResidualConvUnit(dim)
        self.out_conv = nn.Conv2d(dim, dim, 1)

    def forward(self, x: torch.Tensor, skip: torch.Tensor | None, size: tuple[int, int]) -> torch.Tensor:
        if skip is not None:
            x = x + self.resConfUnit1(skip)
        x = self.resConfUnit2(x)
        x = F.interpolate(x, size=size, mode="bilinear", align_corners=True)
        return self.out_conv(x)


class DPTScratch(nn.Module):
    """``layer{1..4}_rn`` (also listed as ``layer_rn``) and the fusion blocks ``refinenet{1..4}``."""

    def __init__(self, layer_dims, feature_dim: int):
        super().__init__()
        for i, c in enumerate(layer_dims):
            setattr(self, f"layer{i + 1}_rn", nn.Conv2d(c, feature_dim, 3, padding=1, bias=False))
        self.layer_rn = nn.ModuleList(getattr(self, f"layer{i + 1}_rn") for i in range(4))
        self.refinenet1 = FeatureFusionBlock(feature_dim)
        self.refinenet2 = FeatureFusionBlock(feature_dim)
        self.refinenet3 = FeatureFusionBlock(feature_dim)
        self.refinenet4 = FeatureFusionBlock(feature_dim)
        del self.refinenet4.resConfUnit1  # the deepest block has no skip input (as in DPT / uniception)


class DPTFeature(nn.Module):
    """Reassembles four token maps at 4x, 2x, 1x and 1/2x the token grid and fuses them bottom-up.

    ``input_process.i`` = Sequential(reassemble convs, ``scratch.layer{i+1}_rn``), as in uniception.
    """

    def __init__(self, input_dims, layer_dims, feature_dim: int):
        super().__init__()
        l0, l1, l2, l3 = layer_dims
        self.scratch = DPTScratch(layer_dims, feature_dim)
        act = [
            nn.Sequential(nn.Conv2d(input_dims[0], l0, 1), nn.ConvTranspose2d(l0, l0, 4, stride=4)),
            nn.Sequential(nn.Conv2d(input_dims[1], l1, 1), nn.ConvTranspose2d(l1, l1, 2, stride=2)),
            nn.Sequential(nn.Conv2d(input_dims[2], l2, 1)),
            nn.Sequential(nn.Conv2d(input_dims[3], l3, 1), nn.Conv2d(l3, l3, 3, stride=2, padding=1)),
        ]
        self.input_process = nn.ModuleList(nn.Sequential(a, rn) for a, rn in zip(act, self.scratch.layer_rn))

    def forward(self, feats: list[torch.Tensor]) -> torch.Tensor:
        """``feats``: four (N, C_i, ht, wt) maps -> (N, feature_dim, 8 ht, 8 wt)."""
        ht, wt = feats[0].shape[-2:]
        lv = [proc(f) for f, proc in zip(feats, self.input_process)]
        s = self.scratch
        p = s.refinenet4(lv[3], None, lv[2].shape[-2:])
        p = s.refinenet3(p, lv[2], lv[1].shape[-2:])
        p = s.refinenet2(p, lv[1], lv[0].shape[-2:])
        return s.refinenet1(p, lv[0], (8 * ht, 8 * wt))


class DPTRegressionProcessor(nn.Module):
    """Feature map -> ``output_dim`` channels at the full image resolution."""

    def __init__(self, feature_dim: int, hidden_dim: int, output_dim: int):
        super().__init__()
        self.conv1 = nn.Conv2d(feature_dim, feature_dim // 2, 3, padding=1)
        self.conv2 = nn.Sequential(nn.Conv2d(feature_dim // 2, hidden_dim, 3, padding=1), nn.ReLU(),
                                   nn.Conv2d(hidden_dim, output_dim, 1))

    def forward(self, x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        x = F.interpolate(self.conv1(x), size=size, mode="bilinear", align_corners=True)
        return self.conv2(x)


# ----------------------------------------------------------------------------------------------------
# Pose and scale heads
# ----------------------------------------------------------------------------------------------------
class ResConvBlock(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.head_skip = nn.Identity()
        self.res_conv1 = nn.Conv2d(dim, dim, 1)
        self.res_conv2 = nn.Conv2d(dim, dim, 1)
        self.res_conv3 = nn.Conv2d(dim, dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.res_conv3(F.relu(self.res_conv2(F.relu(self.res_conv1(x))))))
        return self.head_skip(x) + y


class PoseHead(nn.Module):
    """Per-view tokens (N, C, ht, wt) -> unit quaternion (N, 4) (w, x, y, z) and translation (N, 3)."""

    def __init__(self, input_dim: int, dim: int, blocks: int):
        super().__init__()
        self.proj = nn.Conv2d(input_dim, dim, 1)
        self.res_conv = nn.ModuleList(ResConvBlock(dim) for _ in range(blocks))
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.more_mlps = nn.Sequential(nn.Linear(dim, dim), nn.ReLU(), nn.Linear(dim, dim), nn.ReLU())
        self.fc_t = nn.Linear(dim, 3)
        self.fc_rot = nn.Linear(dim, 4)

    def forward(self, feat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.proj(feat)
        for blk in self.res_conv:
            x = blk(x)
        x = self.more_mlps(self.avgpool(x).flatten(1))
        q = self.fc_rot(x)
        q = q + torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=q.dtype, device=q.device)  # bias towards identity
        return F.normalize(q, dim=-1, eps=1e-8), self.fc_t(x)


class MLPHead(nn.Module):
    def __init__(self, input_dim: int, hidden: int, layers: int, output_dim: int):
        super().__init__()
        self.proj = nn.Linear(input_dim, hidden)
        self.mlp = nn.ModuleList(nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU()) for _ in range(layers))
        self.output_proj = nn.Linear(hidden, output_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.proj(x))
        for layer in self.mlp:
            x = layer(x)
        return self.output_proj(x)


# ----------------------------------------------------------------------------------------------------
# Geometry helpers
# ----------------------------------------------------------------------------------------------------
def quat_to_rotmat(q: torch.Tensor) -> torch.Tensor:
    """Quaternions (..., 4) (w, x, y, z), Hamilton, normalised -> rotation matrices (..., 3, 3)
    (``lenscope.camera_models.rotations.quaternion_to_matrix``, differentiable)."""
    return quaternion_to_matrix(q)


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
        self.info_sharing = AlternatingAttention(cfg)
        dims = [cfg.enc_dim, cfg.info_dim, cfg.info_dim, cfg.info_dim]
        self.dpt_feature_head = DPTFeature(dims, cfg.dpt_layer_dims, cfg.dpt_feature_dim)
        self.dpt_regressor_head = DPTRegressionProcessor(cfg.dpt_feature_dim, cfg.dpt_hidden_dim, 6)
        self.pose_head = PoseHead(cfg.info_dim, cfg.pose_dim, cfg.pose_resconv_blocks)
        self.scale_head = MLPHead(cfg.info_dim, cfg.scale_hidden, cfg.scale_mlp_layers, 1)

    # -- initialisation ---------------------------------------------------------------------------
    @torch.no_grad()
    def reset_parameters(self, seed: int) -> None:
        """Deterministic random init from ``seed`` (truncated normal 0.02 for weights, zero biases,
        unit norms, LayerScale at its init value, the aspect MLP's last layer zero)."""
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

    # -- forward ----------------------------------------------------------------------------------
    def _dense(self, feats: list[torch.Tensor], size: tuple[int, int], wrap: bool) -> torch.Tensor:
        """DPT on four (N, C, ht, wt) maps; with ``wrap`` the token grids are padded circularly by
        :data:`PANO_WRAP_COLUMNS` columns on each side and the output is cropped back."""
        h, w = size
        p = self.cfg.patch_size
        n = PANO_WRAP_COLUMNS
        if wrap:
            feats = [wrap_columns(f, n) for f in feats]
            w = w + 2 * n * p
        out = self.dpt_regressor_head(self.dpt_feature_head(feats), (h, w))
        return out[..., n * p: w - n * p] if wrap else out

    def forward(self, img: torch.Tensor, aspect: torch.Tensor, is_pano: torch.Tensor) -> dict[str, torch.Tensor]:
        if img.ndim != 5 or img.shape[2] != 3:
            raise ValueError(f"img must be (B, K, 3, h, w), got {tuple(img.shape)}")
        b, k, _, h, w = img.shape
        p = self.cfg.patch_size
        if h % p or w % p:
            raise ValueError(f"image sides must be multiples of {p}, got {h}x{w}")
        if aspect.shape != (b, k) or is_pano.shape != (b, k):
            raise ValueError("aspect and is_pano must be (B, K)")
        ht, wt = h // p, w // p
        tok = self.encoder(img.reshape(b * k, 3, h, w)).reshape(b, k, ht * wt, -1)
        enc_tok = tok
        tok = self.fusion_norm_layer(tok + self.aspect_encoder(aspect.to(tok.dtype)).unsqueeze(2))
        extra = self.scale_token.to(tok.dtype).reshape(1, 1, -1).expand(b, 1, -1)
        views, extra_out, taps = self.info_sharing(tok, extra)

        def grid(x: torch.Tensor) -> torch.Tensor:  # (B, K, T, C) -> (B*K, C, ht, wt)
            return x.reshape(b * k, ht, wt, -1).permute(0, 3, 1, 2)

        feats = [grid(enc_tok), grid(taps[0]), grid(taps[1]), grid(views)]
        pano = is_pano.reshape(b * k).bool()
        out = feats[0].new_zeros(b * k, 6, h, w)
        for flag in (False, True):
            idx = torch.nonzero(pano == flag).flatten()
            if idx.numel():
                out = out.index_copy(0, idx, self._dense([f[idx] for f in feats], (h, w), wrap=flag).to(out.dtype))
        out = out.float().reshape(b, k, 6, h, w).permute(0, 1, 3, 4, 2)
        rays = F.normalize(out[..., 0:3], dim=-1, eps=1e-8)
        depth = torch.exp(out[..., 3].clamp(max=20.0))
        conf = 1.0 + torch.exp(out[..., 4].clamp(max=20.0))
        mask_logit = out[..., 5]
        quat, trans = self.pose_head(feats[3])
        quat = quat.float().reshape(b, k, 4)
        trans = trans.float().reshape(b, k, 3)
        scale = torch.exp(self.scale_head(extra_out[:, 0]).float().squeeze(-1).clamp(max=20.0))
        cam_points = depth.unsqueeze(-1) * rays
        rot = quat_to_rotmat(quat)
        world = torch.einsum("bkij,bkhwj->bkhwi", rot, cam_points) + trans[:, :, None, None, :]
        return {
            "rays": rays, "depth": depth, "conf": conf, "mask_logit": mask_logit, "quat": quat, "trans": trans,
            "cam_points": cam_points, "world_points": world, "scale": scale,
            "metric_world_points": scale[:, None, None, None, None] * world,
        }


def build_model(cfg: ModelConfig | str = "tiny", seed: int = 0, device: str | torch.device = "cpu") -> LenscopeMapAnything:
    """Build the network from a config or preset name with deterministic init from ``seed``."""
    cfg = model_config(cfg) if isinstance(cfg, str) else cfg
    model = LenscopeMapAnything(cfg)
    if torch.device(device).type != "meta":
        model.reset_parameters(seed)
    return model.to(device)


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
        return (f"loaded {len(self.loaded)}, missing {len(self.missing)}, unexpected {len(self.unexpected)}, "
                f"shape mismatches {len(self.mismatched)}")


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


def load_checkpoint_by_name(model: nn.Module, path: str | Path, strict_shapes: bool = True) -> LoadReport:
    """Copy the tensors of a local checkpoint file (torch or safetensors) into ``model`` by parameter
    name. Never downloads. Returns the :class:`LoadReport` of missing and unexpected keys."""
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
    own = model.state_dict()
    report = LoadReport()
    new_state = {}
    for name, t in own.items():
        if name not in src:
            report.missing.append(name)
        elif src[name].shape != t.shape:
            if name.endswith("pos_embed"):  # other pretrained grid: interpolate
                new_state[name] = _resize_pos_embed(src[name], t.shape)
                report.loaded.append(name)
            else:
                report.mismatched.append(name)
        else:
            new_state[name] = src[name].to(t.dtype)
            report.loaded.append(name)
    report.unexpected = sorted(set(src) - set(own))
    if strict_shapes and report.mismatched:
        raise UserError(f"{path}: shape mismatch for {report.mismatched[:3]} ... ({len(report.mismatched)} tensors)")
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
        rays = torch.stack([p["ray_directions"] for p in preds], 1)
        depth = torch.stack([p["depth_along_ray"][..., 0] for p in preds], 1)
        quat_xyzw = torch.stack([p["cam_quats"] for p in preds], 1)
        quat = torch.cat([quat_xyzw[..., 3:], quat_xyzw[..., :3]], -1)
        trans = torch.stack([p["cam_trans"] for p in preds], 1)
        scale = preds[0]["metric_scaling_factor"].reshape(b)
        cam_points = depth.unsqueeze(-1) * rays
        world = torch.einsum("bkij,bkhwj->bkhwi", quat_to_rotmat(quat), cam_points) + trans[:, :, None, None]
        conf = torch.stack([p.get("conf", torch.ones_like(depth[:, 0])) for p in preds], 1)
        return {"rays": rays, "depth": depth, "conf": conf, "mask_logit": torch.zeros_like(depth), "quat": quat,
                "trans": trans, "cam_points": cam_points, "world_points": world, "scale": scale,
                "metric_world_points": scale[:, None, None, None, None] * world}


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
