"""Lights and environment of a scene spec: ceiling area lights, lamps from the furniture, a sky with sun.

World frame, metres; power in Blender watts (``power_w``: the emitted power Cycles' light takes);
colours are linear Rec.709 with Rec.709 luminance 1 (``materials.blackbody_rgb``), temperatures in
kelvin. Ceiling lights: one area light per ``ceiling_light_area`` m^2 of floor (at least one), on a grid,
1 cm under the ceiling, pointing down, their total power ``light_power_density`` W/m^2 times the floor
area. Daylight comes from the environment: a Nishita-style sky whose sun shines through the windows;
with an asset library, a CC0 HDRI of the same mood, turned so that its brightest region lies at the
sun's azimuth, replaces the sky as what the windows show and as the ambient light.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import SceneConfig
from .records import Light, Room, SceneObject
from .vocabulary import LightKind

#: Colour temperature ranges per room type (kelvin), clipped to the config's range.
ROOM_TEMPERATURE: dict[str, tuple[float, float]] = {
    "living_room": (2700.0, 3500.0), "bedroom": (2700.0, 3200.0), "kitchen": (3000.0, 4500.0),
    "bathroom": (3000.0, 5000.0), "office": (3500.0, 6500.0), "corridor": (2700.0, 4500.0),
    "meeting_room": (3500.0, 6500.0),
}


def _temperature(rng: np.random.Generator, room_type: str, config: SceneConfig) -> float:
    lo, hi = ROOM_TEMPERATURE.get(room_type, config.light_temperature)
    lo = min(max(lo, config.light_temperature[0]), config.light_temperature[1])
    hi = min(max(hi, config.light_temperature[0]), config.light_temperature[1])
    return round(float(rng.uniform(lo, hi)) if hi > lo else lo, 1)


def ceiling_lights(rng: np.random.Generator, room: Room, config: SceneConfig, blackbody,
                   avoid: list[tuple[float, float, float]] = ()) -> list[Light]:
    """Area lights (world metres, pointing down) under the ceiling of ``room`` (ids unset), moved clear of ``avoid`` discs
    (x, y, radius: pendant lamps hanging from the ceiling)."""
    x0, y0, x1, y1 = room.rect
    w, h = x1 - x0, y1 - y0
    area = room.area
    count = max(1, int(round(area / config.ceiling_light_area)))
    nx = max(1, int(round(math.sqrt(count * w / h))))
    ny = max(1, int(math.ceil(count / nx)))
    total = float(rng.uniform(*config.light_power_density)) * area
    temp = _temperature(rng, room.type, config)
    color = blackbody(temp)
    square = rng.uniform() < 0.6
    s = float(rng.uniform(0.25, 0.6))
    size = [s, s] if square else [min(1.2, s * 2.5), s * 0.5]
    z = room.floor_z + room.height - 0.01
    out = []
    margin = max(size) / 2 + 0.05
    for i in range(nx):
        for j in range(ny):
            px, py = x0 + w * (i + 0.5) / nx, y0 + h * (j + 0.5) / ny
            for ax_, ay, rad in avoid:
                d = math.hypot(px - ax_, py - ay)
                need = rad + margin
                if d < need:  # push the light out of the pendant's way, staying inside the room
                    ux, uy = ((px - ax_) / d, (py - ay) / d) if d > 1e-6 else (1.0, 0.0)
                    px = min(max(ax_ + ux * need, x0 + margin), x1 - margin)
                    py = min(max(ay + uy * need, y0 + margin), y1 - margin)
            if not room.is_rectangle:
                px, py = _inside(room, px, py, margin)
            pz = room.ceiling_z(px, py) - 0.01 if room.slope else z
            for st in room.structures:  # off beams and columns: beside them, the nearer side
                sx0, sy0, _z0, sx1, sy1, _z1 = st["box"]
                if sx0 - margin < px < sx1 + margin and sy0 - margin < py < sy1 + margin:
                    if sx1 - sx0 < sy1 - sy0:
                        px = sx0 - margin if px - sx0 < sx1 - px and sx0 - margin > x0 + margin else sx1 + margin
                    else:
                        py = sy0 - margin if py - sy0 < sy1 - py and sy0 - margin > y0 + margin else sy1 + margin
            for st in room.structures:  # still under one (a coffered grid): hang it below the beam
                sx0, sy0, sz0, sx1, sy1, _z1 = st["box"]
                if sx0 - margin < px < sx1 + margin and sy0 - margin < py < sy1 + margin:
                    pz = min(pz, sz0 - 0.01)
            out.append(Light(kind=LightKind.AREA, room=room.id, position=(px, py, pz), direction=(0.0, 0.0, -1.0),
                             size=tuple(size), power_w=total / (nx * ny), temperature_k=temp, color=tuple(color)))
    return out


def _inside(room: Room, x: float, y: float, margin: float) -> tuple[float, float]:
    """(x, y) if it lies ``margin`` inside the room's polygon, else the nearest point that does
    (world metres); a grid point of the bounding box may fall outside an L- or U-shaped room."""
    from shapely.geometry import Point, Polygon
    from shapely.ops import nearest_points

    region = Polygon(room.polygon).buffer(-margin, join_style="mitre")
    if region.is_empty:
        region = Polygon(room.polygon)
    p = Point(x, y)
    if region.contains(p):
        return x, y
    q = nearest_points(region, p)[0]
    return float(q.x), float(q.y)


def lamp_lights(rng: np.random.Generator, objects: list[SceneObject], registry: dict, config: SceneConfig,
                blackbody) -> list[Light]:
    """Lights of lamp furniture whose ``light(params)`` gives a record; some lamps are switched off."""
    out = []
    for obj in objects:
        rec = registry[obj.category].light(obj.params)
        if rec is None or rng.uniform() >= config.lamp_on_probability:
            continue
        lx, ly, lz = rec["position"]
        th = math.radians(obj.yaw_deg)
        c, s = math.cos(th), math.sin(th)
        px, py, pz = obj.position
        temp = round(float(rng.uniform(2700.0, 3300.0)), 1)
        direction = rec.get("direction", [0.0, 0.0, -1.0])
        dx, dy, dz = direction
        size = rec.get("size", 0.05)
        out.append(Light(kind=rec.get("kind", LightKind.POINT), room=obj.room,
                         position=(px + c * lx - s * ly, py + s * lx + c * ly, pz + lz),
                         direction=(c * dx - s * dy, s * dx + c * dy, dz),
                         size=tuple(size) if isinstance(size, (list, tuple)) else (float(size), float(size)),
                         power_w=float(rec.get("power_w", 40.0)), temperature_k=temp, color=tuple(blackbody(temp)),
                         object=obj.id))
    return out


# ------------------------------------------------------------------------------------------------
# environment: sky, sun and the HDRI seen through the windows
# ------------------------------------------------------------------------------------------------
#: Mood of the asset library's outdoor HDRIs, by asset id: Blender's studio-light set (``hdri_<name>``)
#: and @pmndrs/assets (``hdri_pmndrs_<name>``); a day one where the sun (or the sky's brightest
#: region) stands above LOW_SUN_DEG, a low one below. Photographs of rooms and halls are never a
#: view out of a window and are not used: Blender's ``interior`` and ``studio``, pmndrs's
#: ``apartment``, ``bridge`` (a glazed skyway, seen from inside), ``esplanade`` (a shopping mall),
#: ``hall``, ``lab``, ``lobby``, ``studio``, ``warehouse`` and ``workshop``.
HDRI_MOODS: dict[str, str] = {
    "hdri_city": "day", "hdri_courtyard": "day", "hdri_forest": "day", "hdri_sunrise": "low", "hdri_sunset": "low",
    "hdri_night": "night",
    "hdri_pmndrs_city": "day", "hdri_pmndrs_forest": "day", "hdri_pmndrs_sky": "day",
    "hdri_pmndrs_dawn": "low", "hdri_pmndrs_park": "low", "hdri_pmndrs_sunrise": "low", "hdri_pmndrs_sunset": "low",
    "hdri_pmndrs_venice": "low", "hdri_pmndrs_night": "night",
}
#: Sun elevations (degrees): below LOW_SUN_DEG the sunrise/sunset HDRIs, below 0 the night one.
LOW_SUN_DEG = 20.0
#: Horizontal irradiance of Blender 5.0's single-scattering sky at strength 1 (no sun disc, air and
#: dust density 1, altitude 100 m) against the sun elevation in degrees, from world-only 128x64
#: panoramas; an HDRI gets the strength that gives the room the ambient light of the sky it replaces.
SKY_IRRADIANCE = ((-10.0, 0.0), (-6.0, 0.005), (-3.0, 0.157), (0.0, 1.109), (2.0, 2.26), (4.0, 3.336),
                  (6.0, 4.222), (8.0, 4.933), (10.0, 5.51), (13.0, 6.194), (16.0, 6.723), (20.0, 7.263),
                  (25.0, 7.762), (30.0, 8.133), (40.0, 8.645), (50.0, 8.973), (65.0, 9.263), (80.0, 9.374),
                  (90.0, 9.387))
#: The same sky's irradiance relative to air = dust = 1, on a grid of air (rows) and dust (columns)
#: densities, measured at 30 degrees elevation.
SKY_AIR = (0.5, 1.0, 2.0)
SKY_DUST = (0.0, 1.0, 3.0)
SKY_AIR_DUST = ((0.438, 0.726, 1.195), (0.765, 1.0, 1.383), (1.193, 1.353, 1.611))
#: Least ambient irradiance of a night world (the sky model is black 10 degrees below the horizon).
NIGHT_IRRADIANCE = 0.01
#: HDRI radiance above this multiple of its upper hemisphere's mean is clamped: that is the
#: photographed sun, whose light the Sun lamp already gives (counted once, with sharp shadows).
HDRI_CLAMP = 16.0
#: Side (degrees) of the square blocks whose energy finds the brightest region (16 pixels of a 1k HDRI).
HDRI_BLOCK_DEG = 5.625


@dataclass(frozen=True)
class HdriStats:
    """What one equirectangular HDRI holds. Image azimuths run from +X towards +Y as Blender maps
    an environment image (the centre column looks along +X, the left edge along -X); degrees."""

    peak_azimuth_deg: float  #: azimuth of the brightest region (the sun where there is one)
    peak_elevation_deg: float  #: its elevation above the horizon
    clamp: float  #: radiance cap, HDRI_CLAMP times the upper hemisphere's mean luminance
    irradiance: float  #: horizontal irradiance (Rec.709 luminance) of the clamped upper hemisphere


def hdri_stats(path: str | Path, sha256: str) -> HdriStats:
    """Analyse the HDRI at ``path`` whose bytes must hash to ``sha256`` (IntegrityError naming the
    file otherwise); cached per file and hash, so each HDRI is read once per process."""
    return _hdri_stats(str(path), str(sha256))


@functools.lru_cache(maxsize=32)
def _hdri_stats(path: str, sha256: str) -> HdriStats:
    from lenscope.atomic import sha256_file
    from lenscope.colour import luminance
    from lenscope.errors import IntegrityError
    from lenscope.shards.exr import read_exr

    if sha256_file(path) != sha256:
        raise IntegrityError(f"{path}: sha256 does not match the asset ledger")
    ch = read_exr(path)
    rgb = np.stack([ch[c] for c in "RGB"], axis=-1).astype(np.float64)
    h, w = rgb.shape[:2]
    el = np.pi / 2 - np.pi * (np.arange(h) + 0.5) / h
    az = np.pi * (1.0 - 2.0 * (np.arange(w) + 0.5) / w)
    dirs = np.stack(np.broadcast_arrays(np.cos(el)[:, None] * np.cos(az), np.cos(el)[:, None] * np.sin(az),
                                        np.sin(el)[:, None]), axis=-1)
    omega = np.broadcast_to((np.cos(el) * (np.pi / h) * (2 * np.pi / w))[:, None], (h, w))
    lum = luminance(rgb)
    up = el > 0
    mean_up = float((lum[up] * omega[up]).sum() / omega[up].sum())
    clamp = HDRI_CLAMP * mean_up
    irradiance = float((luminance(np.minimum(rgb, clamp))[up] * omega[up] * np.sin(el[up])[:, None]).sum())
    # brightest block of the upper hemisphere, then the luminance-weighted mean direction inside it
    b = max(1, int(round(w * HDRI_BLOCK_DEG / 360.0)))
    rows = int(up.sum()) // b * b
    energy = (lum * omega)[:rows, :w // b * b]
    blocks = energy.reshape(rows // b, b, w // b, b).sum(axis=(1, 3))
    i, j = np.unravel_index(int(np.argmax(blocks)), blocks.shape)
    sel = (slice(i * b, (i + 1) * b), slice(j * b, (j + 1) * b))
    v = (dirs[sel] * energy[sel][..., None]).sum(axis=(0, 1))
    return HdriStats(peak_azimuth_deg=math.degrees(math.atan2(v[1], v[0])),
                     peak_elevation_deg=math.degrees(math.asin(v[2] / np.linalg.norm(v))),
                     clamp=clamp, irradiance=irradiance)


def sky_irradiance(elevation_deg: float, air: float, dust: float) -> float:
    """Horizontal irradiance of the procedural sky at strength 1 (SKY_IRRADIANCE x SKY_AIR_DUST)."""
    els, vals = zip(*SKY_IRRADIANCE)
    base = float(np.interp(elevation_deg, els, vals))
    by_air = [float(np.interp(dust, SKY_DUST, row)) for row in SKY_AIR_DUST]
    return base * float(np.interp(air, SKY_AIR, by_air))


def hdri_mood(sun_elevation_deg: float) -> str:
    """``night`` (sun below the horizon), ``low`` (below LOW_SUN_DEG) or ``day``."""
    if sun_elevation_deg < 0.0:
        return "night"
    return "low" if sun_elevation_deg < LOW_SUN_DEG else "day"


def pick_hdri(rng: np.random.Generator, library, env: dict) -> dict | None:
    """The environment's HDRI record for the sky and sun in ``env``, or None (no draw) when
    ``library`` (a :class:`lenscope.generator.assets.AssetLibrary`) has no CC0 HDRI of their mood.

    ``rotation_deg`` turns the image about +Z (counter-clockwise seen from above) so that its
    brightest region lies at the sun's azimuth; ``strength`` (a Blender Background strength, before
    the exposure rule) gives the clamped image the horizontal irradiance of the procedural sky.
    """
    from .textures import licence_ok

    mood = hdri_mood(env["sun_elevation_deg"])
    cands = [e for e in library.hdris() if HDRI_MOODS.get(e.id) == mood and licence_ok(e.licence)
             and any(f.path.endswith(".exr") for f in e.files)]
    if not cands:
        return None
    entry = cands[int(rng.integers(len(cands)))]
    exr = next(f for f in entry.files if f.path.endswith(".exr"))
    stats = hdri_stats(library.path(exr), exr.sha256)
    target = env["sky_strength"] * max(sky_irradiance(env["sun_elevation_deg"], env["air"], env["dust"]),
                                       NIGHT_IRRADIANCE)
    return {"asset": entry.id, "path": exr.path, "sha256": exr.sha256, "licence": entry.licence,
            "source": entry.source, "rotation_deg": round(env["sun_azimuth_deg"] - stats.peak_azimuth_deg, 6) % 360.0,
            "strength": target / max(stats.irradiance, 1e-9), "clamp": stats.clamp,
            "peak_azimuth_deg": stats.peak_azimuth_deg, "peak_elevation_deg": stats.peak_elevation_deg}


def _sub_stream(rng: np.random.Generator, key: int) -> np.random.Generator:
    """The sub-stream ``key`` of the stream ``rng`` was seeded with (``stage_rng(seed, stage, key)``
    for ``rng = stage_rng(seed, stage)``); ``rng`` itself is not advanced."""
    ss = rng.bit_generator.seed_seq
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=ss.entropy,
                                                                      spawn_key=(*ss.spawn_key, key))))


def environment(rng: np.random.Generator, config: SceneConfig, library=None) -> dict:
    """A procedural sky with a sun (elevation, azimuth in degrees; strengths are Blender multipliers)
    and, with an asset ``library``, an ``hdri`` record (:func:`pick_hdri`) drawn from the sub-stream
    ``stage_rng(seed, "environment", 1)``, so the sky and sun of a seed are the same with or without one."""
    env = {"kind": "sky", "sun_elevation_deg": float(rng.uniform(*config.sun_elevation_deg)),
           "sun_azimuth_deg": float(rng.uniform(0.0, 360.0)), "sun_strength": float(rng.uniform(*config.sun_strength)),
           "sky_strength": float(rng.uniform(*config.sky_strength)), "air": float(rng.uniform(0.5, 2.0)),
           "dust": float(rng.uniform(0.0, 3.0))}
    if library is not None:
        hdri = pick_hdri(_sub_stream(rng, 1), library, env)
        if hdri is not None:
            env["hdri"] = hdri
    return env


def make_lights(rng: np.random.Generator, rooms: list[Room], objects: list[SceneObject], registry: dict,
                config: SceneConfig) -> list[Light]:
    """Every light of the scene (world frame, metres) with ids in order: ceiling lights per room, then lamps."""
    from .furnishing_rules import placement_of
    from .materials import blackbody_rgb
    from .meshes import furniture_size

    lights: list[Light] = []
    for room in rooms:
        avoid = []
        for ob in objects:
            if ob.room == room.id and placement_of(registry[ob.category], ob.params) == "ceiling":
                sx, sy, _sz = furniture_size(registry, ob.category, ob.params)
                avoid.append((ob.position[0], ob.position[1], math.hypot(sx, sy) / 2))
        lights += ceiling_lights(rng, room, config, blackbody_rgb, avoid)
    lights += lamp_lights(rng, objects, registry, config, blackbody_rgb)
    for i, light in enumerate(lights):
        light.id = i
    return lights
