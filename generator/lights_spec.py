"""Lights and environment of a scene spec: ceiling area lights, lamps from the furniture, a sky with sun.

World frame, metres; power in Blender watts (``power_w``: the emitted power Cycles' light takes);
colours are linear Rec.709 with Rec.709 luminance 1 (``materials.blackbody_rgb``), temperatures in
kelvin. Ceiling lights: one area light per ``ceiling_light_area`` m^2 of floor (at least one), on a grid,
1 cm under the ceiling, pointing down, their total power ``light_power_density`` W/m^2 times the floor
area. Daylight comes from the environment: a Nishita-style sky whose sun shines through the windows.
"""

from __future__ import annotations

import math

import numpy as np

from .config import SceneConfig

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


def ceiling_lights(rng: np.random.Generator, room: dict, config: SceneConfig, blackbody,
                   avoid: list[tuple[float, float, float]] = ()) -> list[dict]:
    """Area lights under the ceiling of ``room`` (ids unset), moved clear of ``avoid`` discs
    (x, y, radius: pendant lamps hanging from the ceiling)."""
    x0, y0, x1, y1 = room["rect"]
    w, h = x1 - x0, y1 - y0
    area = w * h
    count = max(1, int(round(area / config.ceiling_light_area)))
    nx = max(1, int(round(math.sqrt(count * w / h))))
    ny = max(1, int(math.ceil(count / nx)))
    total = float(rng.uniform(*config.light_power_density)) * area
    temp = _temperature(rng, room["type"], config)
    color = blackbody(temp)
    square = rng.uniform() < 0.6
    s = float(rng.uniform(0.25, 0.6))
    size = [s, s] if square else [min(1.2, s * 2.5), s * 0.5]
    z = room["floor_z"] + room["height"] - 0.01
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
            out.append({"kind": "area", "room": room["id"],
                        "position": [px, py, z],
                        "direction": [0.0, 0.0, -1.0], "size": list(size), "power_w": total / (nx * ny),
                        "temperature_k": temp, "color": list(color), "object": None})
    return out


def lamp_lights(rng: np.random.Generator, objects: list[dict], registry: dict, config: SceneConfig,
                blackbody) -> list[dict]:
    """Lights of lamp furniture whose ``light(params)`` gives a record; some lamps are switched off."""
    out = []
    for obj in objects:
        rec = registry[obj["category"]].light(obj["params"])
        if rec is None or rng.uniform() >= config.lamp_on_probability:
            continue
        lx, ly, lz = rec["position"]
        th = math.radians(obj["yaw_deg"])
        c, s = math.cos(th), math.sin(th)
        px, py, pz = obj["position"]
        temp = round(float(rng.uniform(2700.0, 3300.0)), 1)
        direction = rec.get("direction", [0.0, 0.0, -1.0])
        dx, dy, dz = direction
        size = rec.get("size", 0.05)
        out.append({"kind": rec.get("kind", "point"), "room": obj["room"],
                    "position": [px + c * lx - s * ly, py + s * lx + c * ly, pz + lz],
                    "direction": [c * dx - s * dy, s * dx + c * dy, dz],
                    "size": list(size) if isinstance(size, (list, tuple)) else [float(size), float(size)],
                    "power_w": float(rec.get("power_w", 40.0)), "temperature_k": temp,
                    "color": list(blackbody(temp)), "object": obj["id"]})
    return out


def environment(rng: np.random.Generator, config: SceneConfig) -> dict:
    """A procedural sky with a sun (elevation, azimuth in degrees; strengths are Blender multipliers)."""
    return {"kind": "sky", "sun_elevation_deg": float(rng.uniform(*config.sun_elevation_deg)),
            "sun_azimuth_deg": float(rng.uniform(0.0, 360.0)), "sun_strength": float(rng.uniform(*config.sun_strength)),
            "sky_strength": float(rng.uniform(*config.sky_strength)), "air": float(rng.uniform(0.5, 2.0)),
            "dust": float(rng.uniform(0.0, 3.0))}


def make_lights(rng: np.random.Generator, rooms: list[dict], objects: list[dict], registry: dict,
                config: SceneConfig) -> list[dict]:
    """Every light of the scene with ids in order: ceiling lights per room, then lamps."""
    from .materials import blackbody_rgb

    from .meshes import furniture_size
    from .placement import placement_of

    lights: list[dict] = []
    for room in rooms:
        avoid = []
        for ob in objects:
            if ob["room"] == room["id"] and placement_of(registry[ob["category"]], ob["params"]) == "ceiling":
                sx, sy, _sz = furniture_size(registry, ob["category"], ob["params"])
                avoid.append((ob["position"][0], ob["position"][1], math.hypot(sx, sy) / 2))
        lights += ceiling_lights(rng, room, config, blackbody_rgb, avoid)
    lights += lamp_lights(rng, objects, registry, config, blackbody_rgb)
    for i, light in enumerate(lights):
        light["id"] = i
    return lights
