"""Render settings and the named presets (`preview` for a CPU laptop, `final` for the dataset,
`gen1` for first-generation render packs; `final-plain` and `gen1-plain` sample without the denoiser).

Pure Python: the pipeline reads these without Blender; the Blender adapter applies them to Cycles.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from lenscope.checks import check_choice
from lenscope.errors import UserError

DEVICES = ("auto", "OPTIX", "CUDA", "HIP", "METAL", "ONEAPI", "CPU")
DENOISE_PASSES = ("RGB", "RGB_ALBEDO", "RGB_ALBEDO_NORMAL")
DENOISE_PREFILTERS = ("NONE", "FAST", "ACCURATE")
DENOISE_QUALITIES = ("HIGH", "BALANCED", "FAST")


@dataclass(frozen=True)
class RenderSettings:
    """How Cycles renders one equirectangular panorama per pose."""

    width: int = 3072  #: panorama width in pixels (height is width / 2)
    height: int = 1536  #: panorama height in pixels
    samples: int = 128  #: samples per pixel (the upper bound when adaptive sampling is on)
    adaptive: bool = False  #: Cycles adaptive sampling
    adaptive_threshold: float = 0.01  #: noise threshold of adaptive sampling
    adaptive_min_samples: int = 0  #: samples before adaptive sampling may stop a pixel (0: Cycles' automatic)
    denoise: bool = False  #: OpenImageDenoise on the final image
    denoise_passes: str = "RGB_ALBEDO_NORMAL"  #: denoiser input passes: RGB, RGB_ALBEDO or RGB_ALBEDO_NORMAL
    denoise_prefilter: str = "ACCURATE"  #: prefilter of the albedo and normal passes: NONE, FAST or ACCURATE
    denoise_quality: str = "HIGH"  #: OpenImageDenoise quality: HIGH, BALANCED or FAST
    light_tree: bool = True  #: Cycles light tree (many-light sampling); off is noisier in lit rooms
    max_bounces: int = 8  #: total light-path bounce limit
    diffuse_bounces: int = 4  #: diffuse bounce limit
    glossy_bounces: int = 4  #: glossy bounce limit
    transmission_bounces: int = 8  #: transmission bounce limit
    clamp_indirect: float = 10.0  #: clamp of indirect samples (0 disables), against fireflies
    seed: int = 0  #: Cycles sampling seed (fixed: renders are reproducible)
    device: str = "auto"  #: auto, OPTIX, CUDA, HIP, METAL, ONEAPI or CPU
    threads: int = 0  #: CPU render threads (0: all cores)
    persistent_data: bool = True  #: keep the scene in memory across the poses of one scene
    pixel_filter_width: float = 1.5  #: Cycles pixel filter width in pixels (RGB only; ground truth is exact)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise UserError(f"render size: width and height must be positive, got {self.width}x{self.height}")
        if self.width != 2 * self.height:
            raise UserError(f"render size: an equirectangular panorama is 2:1, got {self.width}x{self.height}")
        if self.samples < 1:
            raise UserError(f"samples: must be at least 1, got {self.samples}")
        check_choice("device", self.device, DEVICES)
        if not 0.0 < self.adaptive_threshold <= 1.0:
            raise UserError(f"adaptive_threshold: must be in (0, 1], got {self.adaptive_threshold}")
        if not 0 <= self.adaptive_min_samples <= self.samples:
            raise UserError(f"adaptive_min_samples: must be in [0, samples={self.samples}], "
                            f"got {self.adaptive_min_samples}")
        for name, allowed in (("denoise_passes", DENOISE_PASSES), ("denoise_prefilter", DENOISE_PREFILTERS),
                              ("denoise_quality", DENOISE_QUALITIES)):
            check_choice(name, getattr(self, name), allowed)

    def to_dict(self) -> dict:
        """JSON-safe record of the settings."""
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "RenderSettings":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


PRESETS: dict[str, RenderSettings] = {
    "test": RenderSettings(width=64, height=32, samples=4),
    "preview": RenderSettings(width=768, height=384, samples=16, denoise=True),
    # adaptive sampling + OpenImageDenoise (albedo + normal, accurate prefilter): at least the PSNR of the plain
    # render in at most a third of its time (docs/rendering.md, "Sampling and denoising")
    "final": RenderSettings(width=3072, height=1536, samples=16, adaptive=True, denoise=True),
    "gen1": RenderSettings(width=2160, height=1080, samples=8, adaptive=True, denoise=True),
    # plain sampling without the denoiser: the references the two presets above are measured against
    "final-plain": RenderSettings(width=3072, height=1536, samples=128),
    "gen1-plain": RenderSettings(width=2160, height=1080, samples=64),
}


def preset(name: str) -> RenderSettings:
    """The named render preset; a UserError names an unknown one."""
    check_choice("preset", name, PRESETS)
    return PRESETS[name]
