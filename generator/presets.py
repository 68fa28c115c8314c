"""Render settings and the named presets (`preview` for a CPU laptop, `final` for the dataset).

Pure Python: the pipeline reads these without Blender; the Blender adapter applies them to Cycles.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from lenscope.errors import UserError

DEVICES = ("auto", "OPTIX", "CUDA", "HIP", "METAL", "ONEAPI", "CPU")


@dataclass(frozen=True)
class RenderSettings:
    """How Cycles renders one equirectangular panorama per pose."""

    width: int = 3072  #: panorama width in pixels (height is width / 2)
    height: int = 1536  #: panorama height in pixels
    samples: int = 128  #: samples per pixel (the upper bound when adaptive sampling is on)
    adaptive: bool = False  #: Cycles adaptive sampling
    adaptive_threshold: float = 0.01  #: noise threshold of adaptive sampling
    denoise: bool = False  #: OpenImageDenoise on the final image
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
        if self.device not in DEVICES:
            raise UserError(f"device: unknown {self.device!r}, expected one of {', '.join(DEVICES)}")

    def to_dict(self) -> dict:
        """JSON-safe record of the settings."""
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "RenderSettings":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


PRESETS: dict[str, RenderSettings] = {
    "test": RenderSettings(width=64, height=32, samples=4),
    "preview": RenderSettings(width=768, height=384, samples=16, denoise=True),
    "final": RenderSettings(width=3072, height=1536, samples=128),
}


def preset(name: str) -> RenderSettings:
    """The named render preset; a UserError names an unknown one."""
    try:
        return PRESETS[name]
    except KeyError:
        raise UserError(f"preset: unknown {name!r}, expected one of {', '.join(PRESETS)}") from None
