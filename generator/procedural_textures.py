"""Seeded procedural texture maps of the project's own (pure numpy, no Blender): architectural finishes.

``render_texture(pattern, params, seed, size)`` is a pure function of its arguments that returns the
image maps of one square, **tileable** repeat of a finish (Infinigen-style: cell layouts with grout
or mortar, bevels, per-cell colour and roughness variation, surface noise as height -> normal):

* ``color``: (S, S, 3) uint8, sRGB-encoded base colour;
* ``roughness``: (S, S) uint8, linear 0..1;
* ``normal``: (S, S, 3) uint8, tangent-space normal, **OpenGL convention** (green = +V).

Arrays are in image order (row 0 is the top row, +V points up the image, +U to the right). One repeat
covers ``scale_m`` metres in U and V (architecture UVs are 1 unit = 1 m, so the Blender graph scales
UVs by ``1 / scale_m``). Every layout has an integer number of cells per repeat and all noise is
periodic (filtered white noise in the Fourier domain), so the left/right and top/bottom edges continue.

``texture_record(family, material_params, rng, along_u=True)`` draws the spec's record
``{"kind": "procedural", "pattern", "seed", "scale_m", "rotation_deg", "size_px", "params"}`` of a
material (colours linear Rec.709; lengths metres); ``maps_of(record)`` renders it (cached).

Over 500 lines on purpose: one pattern per finish family, all on the same seeded noise and
tiling primitives of this module.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

import numpy as np

#: The patterns, and the material families each serves.
PATTERNS: tuple[str, ...] = ("tiles", "brick", "planks", "wallpaper", "concrete", "carpet", "vinyl",
                             "ceiling_panels", "stone")
FAMILY_PATTERN: dict[str, str] = {
    "tiles": "tiles", "brick": "brick", "parquet": "planks", "wood_oak": "planks", "wood_walnut": "planks",
    "wood_panel": "planks", "wallpaper": "wallpaper", "concrete": "concrete", "carpet": "carpet",
    "vinyl": "vinyl", "ceiling_panels": "ceiling_panels", "marble": "stone",
}
#: Default edge length of the maps in pixels (one repeat).
DEFAULT_SIZE = 512
SIZES = (128, 256, 512, 1024)


@dataclass(frozen=True)
class TextureMaps:
    """The maps of one repeat (image order; see the module docstring)."""

    color: np.ndarray  #: (S, S, 3) uint8 sRGB
    roughness: np.ndarray  #: (S, S) uint8, linear 0..1
    normal: np.ndarray  #: (S, S, 3) uint8, OpenGL tangent space


# ----------------------------------------------------------------------------------------------
# building blocks: periodic noise, cell layouts, height -> normal
# ----------------------------------------------------------------------------------------------
def _noise(rng: np.random.Generator, size: int, sigma_u: float, sigma_v: float | None = None) -> np.ndarray:
    """Periodic Gaussian-filtered white noise (zero mean, unit std); sigmas in pixels along U and V."""
    sigma_v = sigma_u if sigma_v is None else sigma_v
    w = rng.standard_normal((size, size))
    fv = np.fft.fftfreq(size)[:, None]
    fu = np.fft.rfftfreq(size)[None, :]
    filt = np.exp(-2.0 * np.pi ** 2 * ((sigma_u * fu) ** 2 + (sigma_v * fv) ** 2))
    out = np.fft.irfft2(np.fft.rfft2(w) * filt, s=(size, size))
    out -= out.mean()
    sd = out.std()
    return out / sd if sd > 0 else out


def _fbm(rng: np.random.Generator, size: int, sigma: float, octaves: int = 3) -> np.ndarray:
    """Sum of periodic noise octaves (sigma halving, amplitude halving), unit std."""
    out = sum(0.5 ** k * _noise(rng, size, max(sigma * 0.5 ** k, 0.5)) for k in range(octaves))
    return out / out.std()


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / max(e1 - e0, 1e-12), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass
class _Cells:
    ident: np.ndarray  #: (S, S) cell index in [0, nx * ny)
    edge_m: np.ndarray  #: (S, S) distance to the cell's border in metres
    fu: np.ndarray  #: (S, S) position in the cell along U, 0..1
    fv: np.ndarray  #: (S, S) position in the cell along V (0 at the cell's top in image order), 0..1
    n: int  #: number of cells


def _cells(size: int, scale_m: float, nx: int, ny: int, row_shift: np.ndarray) -> _Cells:
    """A running-bond layout of ``nx`` x ``ny`` cells per repeat; row ``r`` is shifted by
    ``row_shift[r]`` cells along U (any shift stays periodic: each row wraps on its own)."""
    p = (np.arange(size) + 0.5) / size
    yc = np.broadcast_to(p[:, None] * ny, (size, size))
    r = np.floor(yc).astype(np.int64)
    fv = yc - r
    xc = p[None, :] * nx - row_shift[r]
    c = np.floor(xc).astype(np.int64)
    fu = xc - c
    ident = r * nx + np.mod(c, nx)
    cw, ch = scale_m / nx, scale_m / ny
    edge = np.minimum(np.minimum(fu, 1.0 - fu) * cw, np.minimum(fv, 1.0 - fv) * ch)
    return _Cells(ident=ident, edge_m=edge, fu=fu, fv=np.ascontiguousarray(fv), n=nx * ny)


def _bond_shifts(ny: int, offset: float) -> np.ndarray:
    return np.mod(np.arange(ny) * offset, 1.0)


def _bond_rows(ny: int, offset: float) -> int:
    """Rows rounded up so that a regular bond (offset 1/2, 1/3, 1/4) closes across the seam."""
    if offset <= 0:
        return max(1, ny)
    k = int(round(1.0 / offset))
    return max(k, int(np.ceil(ny / k)) * k)


def _shifted(field: np.ndarray, cells: _Cells, rng: np.random.Generator) -> np.ndarray:
    """``field`` sampled with a random periodic offset per cell (each cell shows its own piece)."""
    size = field.shape[0]
    dy = rng.integers(0, size, cells.n)[cells.ident]
    dx = rng.integers(0, size, cells.n)[cells.ident]
    rows = (np.arange(size)[:, None] + dy) % size
    cols = (np.arange(size)[None, :] + dx) % size
    return field[rows, cols]


def _normal_map(height_m: np.ndarray, texel_m: float) -> np.ndarray:
    """OpenGL tangent-space normals of a periodic height field (metres), image order -> uint8."""
    du = (np.roll(height_m, -1, axis=1) - np.roll(height_m, 1, axis=1)) / (2.0 * texel_m)
    dv = -(np.roll(height_m, -1, axis=0) - np.roll(height_m, 1, axis=0)) / (2.0 * texel_m)  # +V is up
    n = np.stack([-du, -dv, np.ones_like(du)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return _u8(n * 0.5 + 0.5)


def _u8(x: np.ndarray) -> np.ndarray:
    return np.clip(np.round(x * 255.0), 0, 255).astype(np.uint8)


def _srgb(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def _col(c) -> np.ndarray:
    return np.asarray(c, dtype=np.float64)[:3]


def _lerp(a, b, t: np.ndarray) -> np.ndarray:
    t = np.asarray(t)[..., None]
    return _col(a) * (1.0 - t) + _col(b) * t


def _per_cell(rng: np.random.Generator, cells: _Cells, lo: float, hi: float) -> np.ndarray:
    return rng.uniform(lo, hi, cells.n)[cells.ident]


# ----------------------------------------------------------------------------------------------
# patterns: each returns (linear colour (S,S,3), roughness (S,S), height in metres (S,S))
# ----------------------------------------------------------------------------------------------
def _tiles(p: dict, rng: np.random.Generator, size: int, scale: float):
    nx, ny = p["cells"]
    ny = _bond_rows(ny, p["offset"])
    cells = _cells(size, scale, nx, ny, _bond_shifts(ny, p["offset"]))
    texel = scale / size
    half = 0.5 * p["grout_m"]
    tile = _smoothstep(half - 0.5 * texel, half + 0.5 * texel, cells.edge_m)  # 1 on the tile, 0 in the grout
    bevel = _smoothstep(half, half + max(p["bevel_m"], 1.5 * texel), cells.edge_m)
    shade = _per_cell(rng, cells, 0.0, 1.0)
    glaze = _noise(rng, size, size / 24.0)
    tint = 1.0 + p["variation"] * (_per_cell(rng, cells, -1.0, 1.0) + 0.15 * glaze)
    face = _lerp(p["base_color"], p["color2"], shade) * tint[..., None]
    grout = _col(p["grout_color"]) * (1.0 + 0.12 * _noise(rng, size, 0.8))[..., None]
    color = face * tile[..., None] + grout * (1.0 - tile[..., None])
    rough_face = np.clip(p["roughness"] + _per_cell(rng, cells, -0.04, 0.04) + 0.02 * glaze, 0.02, 1.0)
    rough = rough_face * tile + 0.9 * (1.0 - tile)
    tilt = (_per_cell(rng, cells, -1, 1) * (cells.fu - 0.5) + _per_cell(rng, cells, -1, 1) * (cells.fv - 0.5)) * 2e-4
    height = 0.002 * bevel + tile * (tilt + 3e-5 * glaze) + 1e-4 * (1 - tile) * _noise(rng, size, 0.7)
    return color, rough, height


def _brick(p: dict, rng: np.random.Generator, size: int, scale: float):
    nx, ny = p["cells"]
    ny = _bond_rows(ny, 0.5)
    cells = _cells(size, scale, nx, ny, _bond_shifts(ny, 0.5))
    texel = scale / size
    half = 0.5 * p["mortar_m"]
    chip = _noise(rng, size, 1.5) * 0.0015 + _noise(rng, size, 6.0) * 0.001  # chipped, uneven arrises
    edge = cells.edge_m + chip
    brick = _smoothstep(half - 0.5 * texel, half + 0.5 * texel, edge)
    bevel = _smoothstep(half, half + 0.004, edge)
    surface = _fbm(rng, size, 3.0, 3)
    burn = _smoothstep(0.6, 1.6, _shifted(_noise(rng, size, size / 20.0), cells, rng))
    shade = _per_cell(rng, cells, 0.0, 1.0)
    bright = _per_cell(rng, cells, 1.0 - p["variation"], 1.0 + 0.6 * p["variation"])
    face = _lerp(p["base_color"], p["color2"], shade) * (bright * (1.0 + 0.08 * surface) * (1.0 - 0.45 * burn))[..., None]
    mortar = _col(p["mortar_color"]) * (1.0 + 0.15 * _noise(rng, size, 0.7))[..., None]
    color = face * brick[..., None] + mortar * (1.0 - brick[..., None])
    rough = np.clip(p["roughness"] + 0.05 * surface - 0.1 * burn, 0.3, 1.0) * brick + 0.97 * (1.0 - brick)
    pits = np.minimum(_noise(rng, size, 0.8) + 2.2, 0.0) * 4e-4
    height = 0.006 * bevel + brick * (3e-4 * surface + pits)
    return color, rough, height


def _planks(p: dict, rng: np.random.Generator, size: int, scale: float):
    nx, ny = p["cells"]
    shifts = rng.uniform(0.0, 1.0, ny) if p.get("stagger", "random") == "random" else _bond_shifts(ny, 0.5)
    cells = _cells(size, scale, nx, ny, shifts)
    texel = scale / size
    half = 0.5 * p["gap_m"]
    board = _smoothstep(half - 0.5 * texel, half + 0.5 * texel, cells.edge_m)
    bevel = _smoothstep(half, half + p["bevel_m"], cells.edge_m)
    # grain: long along U, narrow across V; each plank shows its own piece of the log
    plank_px = size / ny
    fine = _shifted(_noise(rng, size, size / 6.0, max(plank_px / 40.0, 0.6)), cells, rng)
    figure = _shifted(_noise(rng, size, size / 3.0, max(plank_px / 6.0, 1.0)), cells, rng)
    rings = 0.5 + 0.5 * np.sin(2.0 * np.pi * (p["grain_density"] * figure + 0.35 * fine))
    grain = np.clip(rings ** 3 * p["grain_contrast"] + 0.12 * fine, -0.2, 1.0)
    tint = _per_cell(rng, cells, 1.0 - p["variation"], 1.0 + 0.5 * p["variation"])
    wood = _lerp(p["base_color"], p["grain_color"], grain) * tint[..., None]
    gap = _col(p["base_color"]) * 0.15
    color = wood * board[..., None] + gap * (1.0 - board[..., None])
    rough = np.clip(p["roughness"] + _per_cell(rng, cells, -0.05, 0.05) + 0.08 * grain, 0.05, 1.0) * board \
        + 0.9 * (1.0 - board)
    height = p["groove_depth_m"] * bevel + 5e-5 * (1.0 - grain) * board
    return color, rough, height


def _wallpaper_motif(kind: str, fu: np.ndarray, fv: np.ndarray, rng: np.random.Generator, size: int) -> np.ndarray:
    """Motif coverage 0..1 inside each repeat cell (local coordinates fu, fv in 0..1)."""
    x, y = 2.0 * fu - 1.0, 2.0 * fv - 1.0
    if kind == "stripes":
        return _smoothstep(0.35, 0.45, np.abs(x)) * (1.0 - _smoothstep(0.8, 0.9, np.abs(x)))
    if kind == "checker":
        return ((x > 0) ^ (y > 0)).astype(np.float64)
    if kind == "dots":
        return 1.0 - _smoothstep(0.32, 0.38, np.hypot(x, y))
    if kind == "damask":
        r, th = np.hypot(x, 0.8 * y), np.arctan2(y, x)
        petals = 0.5 + 0.5 * np.cos(4.0 * th)
        bloom = 1.0 - _smoothstep(0.0, 0.04, r - (0.25 + 0.35 * petals))
        ring = 1.0 - _smoothstep(0.0, 0.03, np.abs(r - 0.8))
        return np.clip(bloom - (1.0 - _smoothstep(0.0, 0.03, r - 0.12)) + ring * 0.6, 0.0, 1.0)
    return 0.5 + 0.25 * _noise(rng, size, size / 16.0)


def _wallpaper(p: dict, rng: np.random.Generator, size: int, scale: float):
    n = int(p["repeats"])
    ny = n if p["motif"] != "stripes" else 1
    cells = _cells(size, scale, n, ny, _bond_shifts(ny, 0.5 if p["motif"] in ("dots", "damask") else 0.0))
    motif = _wallpaper_motif(p["motif"], cells.fu, cells.fv, rng, size)
    fibre = _noise(rng, size, 0.6, 2.0)
    blot = _noise(rng, size, size / 10.0)
    second = _lerp(p["base_color"], p["color2"], np.full((size, size), p["contrast"]))
    color = (_col(p["base_color"]) * (1.0 - motif[..., None]) + second * motif[..., None]) \
        * (1.0 + 0.025 * fibre + 0.015 * blot)[..., None]
    seam = np.zeros(size)
    seam[0] = 1.0  # the roll's butt joint at U = 0 (one repeat is one roll width)
    color = color * (1.0 - 0.06 * seam[None, :, None])
    rough = np.clip(p["roughness"] - 0.08 * motif + 0.03 * fibre, 0.05, 1.0)
    height = 3e-5 * fibre + 6e-5 * motif - 1e-4 * seam[None, :]
    return color, rough, height


def _concrete(p: dict, rng: np.random.Generator, size: int, scale: float):
    texel = scale / size
    mottle = _fbm(rng, size, size / 10.0, 4)
    fine = _noise(rng, size, 0.8)
    pores = _smoothstep(2.2, 2.9, -_noise(rng, size, 0.9))
    color = _lerp(p["color2"], p["base_color"], _smoothstep(-1.8, 1.8, mottle)) \
        * (1.0 + 0.05 * fine - 0.35 * pores)[..., None]
    height = 2e-4 * mottle / 4.0 + 5e-5 * fine - 8e-4 * pores
    if p.get("formwork"):
        nx, ny = p["cells"]
        cells = _cells(size, scale, nx, ny, np.zeros(ny))
        joint = 1.0 - _smoothstep(0.0005, 0.0005 + texel, cells.edge_m)
        cw, ch = scale / nx, scale / ny
        tie = np.zeros((size, size))
        for cx in (0.2, 0.8):  # two tie holes per panel, 2.5 cm across
            for cy in (0.25, 0.75):
                d = np.hypot((cells.fu - cx) * cw, (cells.fv - cy) * ch)
                tie = np.maximum(tie, 1.0 - _smoothstep(0.011, 0.013, d))
        color = color * (1.0 - 0.12 * joint - 0.4 * tie)[..., None]
        height = height - 4e-4 * joint - 0.004 * tie
    rough = np.clip(p["roughness"] + 0.05 * fine + 0.04 * mottle - 0.1 * pores, 0.3, 1.0)
    return color, rough, height


def _carpet(p: dict, rng: np.random.Generator, size: int, scale: float):
    pile = _noise(rng, size, 0.6)
    tufts = _noise(rng, size, 1.6)
    tone = _fbm(rng, size, size / 12.0, 3)
    mix = _smoothstep(-1.5, 1.5, 0.6 * pile + 0.6 * tufts)
    shade = 1.0 + 0.05 * tone
    if p.get("tiles"):  # carpet tiles laid quarter-turned: the pile reflects differently per tile
        n = int(p["cells"][0])
        cells = _cells(size, scale, n, n, np.zeros(n))
        r, c = np.divmod(cells.ident, n)
        shade = shade * (1.0 + 0.06 * np.where((r + c) % 2 == 0, 1.0, -1.0))
        seam = 1.0 - _smoothstep(0.0, scale / size, cells.edge_m)
        shade = shade * (1.0 - 0.15 * seam)
    color = _lerp(p["color2"], p["base_color"], mix) * shade[..., None]
    rough = np.clip(p["roughness"] + 0.03 * pile, 0.6, 1.0)
    height = 6e-4 * (0.5 * pile + 0.5 * tufts) / 1.5
    return color, rough, height


def _vinyl(p: dict, rng: np.random.Generator, size: int, scale: float):
    n = int(p["cells"][0])
    cells = _cells(size, scale, n, n, np.zeros(n))
    texel = scale / size
    seam = 1.0 - _smoothstep(0.0, texel, cells.edge_m)
    mottle = _fbm(rng, size, size / 14.0, 3)
    flecks = _smoothstep(1.6, 2.1, _noise(rng, size, 0.9)) * p["fleck"] * 3.0
    tile = _per_cell(rng, cells, -1.0, 1.0)
    base = _col(p["base_color"]) * (1.0 + 0.04 * mottle + 0.02 * tile)[..., None]
    color = base * (1.0 - np.clip(flecks, 0, 1)[..., None]) + _col(p["color2"]) * np.clip(flecks, 0, 1)[..., None]
    color = color * (1.0 - 0.2 * seam[..., None])
    rough = np.clip(p["roughness"] + 0.03 * mottle + 0.02 * tile, 0.1, 1.0)
    height = 2e-5 * mottle - 4e-4 * seam
    return color, rough, height


def _ceiling_panels(p: dict, rng: np.random.Generator, size: int, scale: float):
    nx, ny = p["cells"]
    cells = _cells(size, scale, nx, ny, np.zeros(ny))
    texel = scale / size
    half = 0.5 * p["grid_m"]
    panel = _smoothstep(half - 0.5 * texel, half + 0.5 * texel, cells.edge_m)
    tegular = _smoothstep(half, half + 0.008, cells.edge_m)
    fissures = _smoothstep(0.7, 1.4, np.abs(_noise(rng, size, 1.2, 0.8)) - 0.3 * _noise(rng, size, 4.0))
    speck = _noise(rng, size, 0.6)
    tint = 1.0 + _per_cell(rng, cells, -0.02, 0.02)
    face = _col(p["base_color"]) * ((1.0 - 0.25 * fissures + 0.03 * speck) * tint)[..., None]
    grid = _col(p["grid_color"]) * np.ones((size, size, 1))
    color = face * panel[..., None] + grid * (1.0 - panel[..., None])
    rough = np.clip(p["roughness"] + 0.03 * speck, 0.5, 1.0) * panel + 0.35 * (1.0 - panel)
    height = -0.008 * tegular * panel - 3e-4 * fissures * panel + 5e-5 * speck
    return color, rough, height


def _stone(p: dict, rng: np.random.Generator, size: int, scale: float):
    """Polished stone slabs: noise-warped veins (each slab its own piece of the block), thin joints."""
    nx, ny = p["cells"]
    cells = _cells(size, scale, nx, ny, _bond_shifts(ny, p["offset"]))
    texel = scale / size
    half = 0.5 * p["joint_m"]
    slab = _smoothstep(half - 0.5 * texel, half + 0.5 * texel, cells.edge_m)
    bevel = _smoothstep(half, half + max(0.0015, 1.5 * texel), cells.edge_m)  # at least a texel wide: seen
    warp = _shifted(_fbm(rng, size, size / 8.0, 4), cells, rng)
    angle = _per_cell(rng, cells, 0.0, np.pi)  # veins in slab coordinates: each slab is its own cut
    along = np.cos(angle) * cells.fu + np.sin(angle) * cells.fv
    veins = np.abs(np.sin(np.pi * (p["vein_density"] * along + 0.45 * warp)))
    vein = np.power(1.0 - veins, 3.0 + 9.0 * p["vein_sharpness"])
    cloud = _fbm(rng, size, size / 20.0, 3)
    color = _lerp(p["base_color"], p["vein_color"], np.clip(vein + 0.06 * cloud, 0.0, 1.0))
    joint = _col(p["base_color"]) * 0.55
    color = color * slab[..., None] + joint * (1.0 - slab[..., None])
    rough = np.clip(p["roughness"] + 0.05 * vein + 0.01 * cloud, 0.02, 1.0) * slab + 0.8 * (1.0 - slab)
    height = 0.001 * bevel + 2e-5 * cloud * slab
    return color, rough, height


_RENDER = {"tiles": _tiles, "brick": _brick, "planks": _planks, "wallpaper": _wallpaper, "concrete": _concrete,
           "carpet": _carpet, "vinyl": _vinyl, "ceiling_panels": _ceiling_panels, "stone": _stone}


def check_pattern(pattern: str) -> str:
    """Return ``pattern`` if known, else raise ValueError naming it."""
    if pattern not in _RENDER:
        raise ValueError(f"procedural texture pattern: unknown {pattern!r}, expected one of {', '.join(PATTERNS)}")
    return pattern


def render_texture(pattern: str, params: dict, seed: int, size: int = DEFAULT_SIZE, *,
                   scale_m: float = 1.0) -> TextureMaps:
    """The maps of one tileable repeat of ``pattern`` (``scale_m`` metres square), drawn from ``seed``.

    ``params`` holds the pattern's colours (linear Rec.709) and lengths (metres); same arguments,
    same bytes.
    """
    check_pattern(pattern)
    if size not in SIZES:
        raise ValueError(f"size: expected one of {SIZES}, got {size!r}")
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), PATTERNS.index(pattern)])))
    color, rough, height = _RENDER[pattern](params, rng, size, float(scale_m))
    return TextureMaps(color=_u8(_srgb(color)), roughness=_u8(np.clip(rough, 0.0, 1.0)),
                       normal=_normal_map(height, float(scale_m) / size))


@functools.lru_cache(maxsize=48)
def _cached(key: str) -> TextureMaps:
    rec = json.loads(key)
    maps = render_texture(rec["pattern"], rec["params"], rec["seed"], rec["size_px"], scale_m=rec["scale_m"])
    for a in (maps.color, maps.roughness, maps.normal):
        a.setflags(write=False)
    return maps


def texture_key(record: dict) -> str:
    """Canonical text of what a procedural record's images depend on (cache key, image names)."""
    return json.dumps({k: record[k] for k in ("pattern", "params", "seed", "size_px", "scale_m")},
                      sort_keys=True, separators=(",", ":"))


def maps_of(record: dict) -> TextureMaps:
    """The (cached, read-only) maps of a spec's procedural texture record."""
    return _cached(texture_key(record))


# ----------------------------------------------------------------------------------------------
# records: a material's finish drawn from its family's parameters
# ----------------------------------------------------------------------------------------------
def _r(x: float, nd: int = 5) -> float:
    return round(float(x), nd)


def _count(scale: float, pitch: float) -> int:
    return max(1, int(round(scale / max(pitch, 1e-3))))


def _bonded(scale: float, row: float, offset: float) -> float:
    """``scale`` (a whole number of rows of height ``row``) doubled, tripled, ... until a running bond
    of ``offset`` closes across the repeat's seam (the row count is a multiple of 1 / offset)."""
    if offset <= 0:
        return scale
    k = int(round(1.0 / offset))
    rows = _count(scale, row)
    return scale * (k // int(np.gcd(rows, k)))


def _finish_params(family: str, m: dict, rng: np.random.Generator) -> tuple[str, dict, float]:
    """(pattern, params, scale_m) of a finish of ``family`` from the material's params ``m``."""
    pattern = FAMILY_PATTERN[family]
    base = m["base_color"]
    if pattern == "tiles":
        w, h = m["tile_size"] * m["aspect"], m["tile_size"]
        scale = _bonded(max(w, h) * max(1, int(round(1.0 / max(w, h)))), h, m["offset"])
        return pattern, {"base_color": base, "color2": m["color2"], "grout_color": m["grout_color"],
                         "cells": [_count(scale, w), _count(scale, h)], "offset": m["offset"],
                         "grout_m": max(m["grout_width"], 0.0015), "bevel_m": _r(rng.uniform(0.001, 0.003)),
                         "variation": _r(rng.uniform(0.02, 0.08)), "roughness": m["roughness"]}, _r(scale)
    if pattern == "brick":
        w, h = m["brick_length"] + m["mortar_width"], m["brick_height"] + m["mortar_width"]
        scale = 4.0 * w
        return pattern, {"base_color": base, "color2": m["color2"], "mortar_color": m["mortar_color"],
                         "cells": [4, _count(scale, h)], "mortar_m": m["mortar_width"],
                         "variation": m["variation"], "roughness": m["roughness"]}, _r(scale)
    if pattern == "planks":
        panel = family == "wood_panel"
        width = m["board_width"] if panel else m.get("plank_width", rng.uniform(0.12, 0.22))
        length = rng.uniform(2.0, 3.0) if panel else m.get("plank_length", rng.uniform(0.8, 1.8))
        scale = length * max(1, int(round(1.6 / length)))
        return pattern, {"base_color": base, "grain_color": m["grain_color"],
                         "cells": [_count(scale, length), _count(scale, width)],
                         "stagger": "random", "gap_m": m["groove_width"] if panel else _r(rng.uniform(0.0005, 0.0015)),
                         "bevel_m": _r(rng.uniform(0.001, 0.004) if panel else rng.uniform(0.0003, 0.0012)),
                         "groove_depth_m": 0.004 if panel else 0.001, "grain_density": _r(rng.uniform(2.0, 5.0)),
                         "grain_contrast": _r(rng.uniform(0.5, 0.9)), "variation": _r(m.get("variation", 0.15)),
                         "roughness": m["roughness"]}, _r(scale)
    if pattern == "wallpaper":
        scale = 0.53  # one roll width
        return pattern, {"base_color": base, "color2": m["color2"], "motif": m["pattern"],
                         "repeats": max(1, int(round(m["pattern_scale"] * scale / 2.0))), "contrast": m["contrast"],
                         "roughness": m["roughness"]}, scale
    if pattern == "concrete":
        formwork = bool(rng.uniform() < 0.5)
        return pattern, {"base_color": base, "color2": m["color2"], "formwork": formwork, "cells": [1, 2],
                         "roughness": m["roughness"]}, 2.4 if formwork else 1.5
    if pattern == "carpet":
        tiles = bool(rng.uniform() < 0.5)
        return pattern, {"base_color": base, "color2": m["color2"], "tiles": tiles, "cells": [2, 2],
                         "roughness": m["roughness"]}, 1.0 if tiles else 0.5
    if pattern == "vinyl":
        n = _count(1.2, m["tile_size"])
        return pattern, {"base_color": base, "color2": m["color2"], "fleck": m["fleck"], "cells": [n, n],
                         "roughness": m["roughness"]}, _r(n * m["tile_size"])
    if pattern == "stone":
        size = float(rng.choice([0.4, 0.6, 0.8]))
        offset = float(rng.choice([0.0, 0.5]))
        scale = _bonded(size * max(1, int(round(1.6 / size))), size, offset)
        n = _count(scale, size)
        return pattern, {"base_color": base, "vein_color": m["vein_color"], "cells": [n, n],
                         "offset": offset, "joint_m": _r(rng.uniform(0.001, 0.003)),
                         "vein_density": _r(m["vein_scale"]), "vein_sharpness": m["vein_sharpness"],
                         "roughness": m["roughness"]}, _r(scale)
    # ceiling_panels
    a = int(m["aspect"])
    return pattern, {"base_color": base, "grid_color": m["grid_color"], "cells": [2, 2 // a],
                     "grid_m": m["grid_width"], "roughness": m["roughness"]}, _r(2 * m["panel_size"])


def has_finish(family: str) -> bool:
    """Whether ``family`` has a procedural finish (FAMILY_PATTERN)."""
    return family in FAMILY_PATTERN


def texture_record(family: str, material_params: dict, rng: np.random.Generator, *, along_u: bool = True,
                   size: int = DEFAULT_SIZE) -> dict:
    """The spec's ``texture`` record of a procedural finish for a material of ``family``.

    ``along_u``: planks, bricks and stripes run along the face's U axis (world X on floors and on
    walls facing +-Y; horizontal on every wall); False turns them 90 degrees (along V: world Y on
    floors, vertical on walls, as wood panelling boards stand).
    """
    pattern, params, scale = _finish_params(family, material_params, rng)
    rotation = 0.0 if along_u else 90.0
    return {"kind": "procedural", "pattern": pattern, "seed": int(rng.integers(0, 2**31 - 1)),
            "scale_m": float(scale), "rotation_deg": rotation, "size_px": int(size), "params": params}
