"""The optics layer: camera-like degradations on a scene-linear view, then display sRGB.

Decoupled from geometry (paper, Appendix B): the view's rays and depth are untouched; only its
pixels change. The steps, in the order a camera applies them:

1. modulation-transfer randomisation on half of the views: shrink by a factor log-uniform in
   [0.35, 1] (area filter) and enlarge back (bilinear), so sharpness stops telling the FoV;
2. lateral chromatic aberration: the red and blue planes scaled about the image centre by
   ``1 + ca`` and ``1 - ca`` with ``ca`` uniform in [0, 0.004];
3. cos^4 vignetting: ``1 - s + s cos^4(theta)`` with ``theta`` the angle of the pixel's ray to the
   optical axis (clipped at 80 degrees), strength ``s`` uniform in [0, 0.5] (0 for full panoramas);
4. white balance: grey-world gains (each channel's mean over the valid pixels to the green mean,
   luminance kept), applied with a strength uniform in [0.6, 1] as a camera's imperfect auto white
   balance does, so warm 2700 K interiors are not all orange;
5. exposure: scene-linear times ``2^ev`` with ``ev`` auto-exposing the mean luminance to 0.18 plus
   a uniform offset in [-1.5, 1];
6. sensor noise, Poisson-Gaussian on the exposed signal: variance ``a x + b``, ``a`` log-uniform in
   [1e-4, 1e-2], ``b`` log-uniform in [1e-6, 1e-4]; the normal variates come from a 2^16-level
   quantile table (:data:`NORMAL_LUT`) indexed by 16-bit draws;
7. clip to [0, 1] and the sRGB transfer function (IEC 61966-2-1), ``lenscope.colour``.

Every random value is returned in a JSON-safe record so the sampling log shows what each view got.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtri

from lenscope.colour import LUMA_709, to_display_srgb
from lenscope.colour import srgb_oetf as srgb_encode
from lenscope.train.engine import _kernels, ca_kernels, optics_kernels

#: Rec.709 luminance weights of scene-linear RGB, float32.
LUMA = LUMA_709.astype(np.float32)


@dataclass(frozen=True)
class OpticsConfig:
    """Parameters of the optics layer (the defaults are the paper's and this project's choices)."""

    mtf_prob: float = 0.5  #: share of views that get the modulation-transfer randomisation
    mtf_range: tuple[float, float] = (0.35, 1.0)  #: log-uniform shrink factor range
    ca_max: float = 0.004  #: largest relative scale of red/blue against green
    vignette_max: float = 0.5  #: largest cos^4 vignetting strength
    ev_offset: tuple[float, float] = (-1.5, 1.0)  #: uniform exposure offset around auto-exposure, stops
    key: float = 0.18  #: auto-exposure target of the mean luminance
    shot: tuple[float, float] = (1e-4, 1e-2)  #: log-uniform Poisson gain range
    read: tuple[float, float] = (1e-6, 1e-4)  #: log-uniform read-noise variance range
    wb_strength: tuple[float, float] = (0.6, 1.0)  #: uniform strength of the grey-world white balance
    enabled: bool = True  #: False: exposure + sRGB only (no degradations, fixed ev offset 0)


def masked_channel_means(rgb: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """(3,) float64 per-channel means of ``rgb`` (H, W, 3) over ``mask`` (H, W); all pixels if it is empty.

    One OpenCV pass with double accumulation (no gather of the masked pixels).
    """
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb: expected (H, W, 3), got {rgb.shape}")
    x = np.ascontiguousarray(rgb)
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float32)
    if mask is None or not mask.any():
        return np.array(cv2.mean(x)[:3])
    return np.array(cv2.mean(x, mask=np.ascontiguousarray(mask, dtype=bool).view(np.uint8))[:3])


def auto_exposure_ev(rgb: np.ndarray, mask: np.ndarray | None = None, key: float = 0.18) -> float:
    """Stops that bring the mean luminance of ``rgb`` (over ``mask``) to ``key``.

    The mean luminance is the luminance of the channel means (luminance is linear), in float64.
    """
    mean = float(LUMA_709 @ masked_channel_means(rgb, mask)) if rgb.size else 0.0
    return float(math.log2(key / mean)) if mean > 1e-8 else 0.0


def _loguniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def mtf(rgb: np.ndarray, factor: float) -> np.ndarray:
    """Shrink by ``factor`` (area) and enlarge back (bilinear): a softer modulation transfer."""
    H, W = rgb.shape[:2]
    if factor >= 0.999:
        return rgb
    w, h = max(1, round(W * factor)), max(1, round(H * factor))
    small = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (W, H), interpolation=cv2.INTER_LINEAR)


def lateral_ca(rgb: np.ndarray, ca: float) -> np.ndarray:
    """Scale red by ``1 + ca`` and blue by ``1 - ca`` about the image centre (lateral CA)."""
    if ca <= 0:
        return rgb
    H, W = rgb.shape[:2]
    c = ((W - 1) / 2.0, (H - 1) / 2.0)
    planes = list(cv2.split(np.ascontiguousarray(rgb)))
    for ch, s in ((0, 1.0 + ca), (2, 1.0 - ca)):
        m = cv2.getRotationMatrix2D(c, 0.0, s)
        planes[ch] = cv2.warpAffine(planes[ch], m, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return cv2.merge(planes)


def vignetting(rgb: np.ndarray, rays: np.ndarray, strength: float) -> np.ndarray:
    """Multiply by ``1 - s + s cos^4(theta)``, theta = angle of the ray to +z, clipped at 80 deg."""
    if strength <= 0:
        return rgb
    gain = rays[..., 2].astype(np.float32)  # float32 first: clipping commutes with the rounding
    np.clip(gain, np.float32(math.cos(math.radians(80.0))), np.float32(1.0), out=gain)
    gain *= gain  # cos^2
    c2 = gain.copy()
    gain *= np.float32(strength)
    gain *= c2
    gain += np.float32(1.0 - strength)
    return rgb * gain[..., None]


def white_balance_gains(rgb: np.ndarray, mask: np.ndarray, strength: float) -> np.ndarray:
    """(3,) grey-world gains of ``rgb`` (H, W, 3) over ``mask``, raised to ``strength``, luminance kept."""
    mean = masked_channel_means(rgb, mask)
    if not np.all(mean > 1e-8):
        return np.ones(3, dtype=np.float32)
    gains = (mean[1] / mean) ** float(strength)
    gains /= float(LUMA_709 @ (gains * mean)) / float(LUMA_709 @ mean)
    return gains.astype(np.float32)


#: the standard normal quantized to 2^16 equal-probability levels: ``NORMAL_LUT[k] = Phi^-1((k + 0.5) / 2^16)``
#: (float32; |z| <= 4.17, variance 0.99984). The sensor noise draws one 16-bit index per value from
#: the generator's raw bytes, ~4x cheaper than ``standard_normal(dtype=float32)``.
NORMAL_LUT = ndtri((np.arange(1 << 16) + 0.5) / float(1 << 16)).astype(np.float32)
_LINEAR_LIMIT = np.float32(0.0031308)
#: what the float32 sRGB curve misses at x = 1 (lenscope.colour.srgb_oetf adds it there)
_FIX_AT_ONE = np.float32(1.0) - (np.float32(1.055) * np.power(np.float32(1.0), np.float32(1.0 / 2.4)) - np.float32(0.055))


#: bit generators whose 32-bit stream is each 64-bit output's low then high half (numpy's buffered
#: ``next_uint32``), so that their raw 64-bit words are ``Generator.bytes``' bytes
_HALVING = (np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64)


def noise_draws(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uint16 indices into :data:`NORMAL_LUT`: ``rng.bytes(2 n)`` read little-endian.

    Where the bit generator halves its 64-bit words (:data:`_HALVING`) and has no half-word
    buffered, the same bytes come straight from its raw words (no 32-bit pass and no copies, ~3x
    cheaper), and the generator is left as ``bytes`` leaves it: with the last word's high half
    buffered when ``bytes`` drew an odd number of 32-bit values.
    """
    n = int(n)
    bg = rng.bit_generator
    state = bg.state if isinstance(bg, _HALVING) else None
    if state is None or state.get("has_uint32", 1) or n == 0:  # (bytes(0) draws one 32-bit value)
        return np.frombuffer(rng.bytes(2 * n), dtype="<u2")
    words = bg.random_raw(-(-n // 4)).astype("<u8", copy=False)
    if -(-n // 2) % 2:  # bytes drew ceil(n / 2) 32-bit values: the last word's high half stays buffered
        state = bg.state
        state["has_uint32"], state["uinteger"] = 1, int(words[-1] >> np.uint64(32))
        bg.state = state
    return words.view("<u2")[:n]


def add_noise(x: np.ndarray, shot: float, read: float, draws: np.ndarray) -> np.ndarray:
    """``x + NORMAL_LUT[draws] sqrt(shot max(x, 0) + read)`` (a new float32 array)."""
    noise = NORMAL_LUT[draws].reshape(x.shape)
    sigma = np.maximum(x, np.float32(0.0))
    sigma *= np.float32(shot)
    sigma += np.float32(read)
    np.sqrt(sigma, out=sigma)
    noise *= sigma
    noise += x
    return noise


def sensor_noise(x: np.ndarray, shot: float, read: float, rng: np.random.Generator) -> np.ndarray:
    """Poisson-Gaussian noise (variance ``shot * x + read``) on exposed linear values (a new float32 array)."""
    return add_noise(x, shot, read, noise_draws(rng, x.size))


def apply_optics(rgb: np.ndarray, rays: np.ndarray, mask: np.ndarray, rng: np.random.Generator,
                 config: OpticsConfig = OpticsConfig(), is_pano: bool = False) -> tuple[np.ndarray, dict]:
    """Scene-linear view (H, W, 3) -> display sRGB (H, W, 3) float32 in [0, 1], and its record.

    ``rays`` (H, W, 3) are the view's unit rays (camera frame) for the vignetting; ``mask`` (H, W)
    selects the pixels the auto-exposure meters. All random values come from ``rng``.
    """
    if rgb.shape[:2] != rays.shape[:2] or rgb.shape[:2] != mask.shape:
        raise ValueError(f"rgb {rgb.shape}, rays {rays.shape} and mask {mask.shape} differ in size")
    x = np.ascontiguousarray(rgb, dtype=np.float32)
    ev0 = auto_exposure_ev(x, mask, config.key)
    if not config.enabled:
        return to_display_srgb(x, ev0), {"ev": ev0}
    rec: dict = {}
    rec["mtf"] = _loguniform(rng, *config.mtf_range) if rng.random() < config.mtf_prob else 1.0
    rec["ca"] = float(rng.uniform(0.0, config.ca_max))
    rec["vignette"] = 0.0 if is_pano else float(rng.uniform(0.0, config.vignette_max))
    rec["ev"] = ev0 + float(rng.uniform(*config.ev_offset))
    rec["shot"] = _loguniform(rng, *config.shot)
    rec["read"] = _loguniform(rng, *config.read)
    rec["wb"] = float(rng.uniform(*config.wb_strength))
    x = mtf(x, rec["mtf"])
    if _kernels.AVAILABLE and rec["ca"] > 0 and x.flags.c_contiguous:  # the CA and the vignetting in one pass
        x = ca_kernels.ca_vignette(x, rec["ca"], rays, rec["vignette"])
    else:
        x = lateral_ca(x, rec["ca"])
        x = vignetting(x, rays, rec["vignette"])
    gains = white_balance_gains(x, mask, rec["wb"])
    rec["wb_gains"] = [round(float(g), 5) for g in gains]
    g = gains * np.float32(2.0 ** rec["ev"])  # white balance and exposure in one multiply
    draws = noise_draws(rng, x.size)
    if _kernels.AVAILABLE:  # gains, noise, clip and sRGB in one pass
        if not x.flags.writeable or x is rgb or not x.flags.c_contiguous:
            x = np.array(x, dtype=np.float32, order="C")
        return optics_kernels.optics_tail(x, g, rec["shot"], rec["read"], draws, NORMAL_LUT, _LINEAR_LIMIT, _FIX_AT_ONE), rec
    x = add_noise(x * g, rec["shot"], rec["read"], draws)
    return srgb_encode(x, inplace=True), rec
