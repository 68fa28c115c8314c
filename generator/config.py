"""Scene generator configuration: what kinds of buildings, rooms and furnishing a seed may produce.

Lengths in metres, areas in square metres, angles in degrees. Load from TOML or YAML with
:meth:`SceneConfig.from_file`; every bad field raises :class:`lenscope.errors.UserError` naming it.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lenscope.errors import UserError

#: Room types the floor planner knows.
ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor",
                               "meeting_room", "open_office", "lobby", "wc")
#: Room types of homes (the default ``room_types``).
HOME_ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor",
                                    "meeting_room")
#: Room types of office floors.
OFFICE_ROOM_TYPES: tuple[str, ...] = ("office", "open_office", "meeting_room", "corridor", "lobby", "wc",
                                      "kitchen")
DENSITIES: tuple[str, ...] = ("sparse", "dense")
#: building kinds of the ``building`` field
BUILDINGS: tuple[str, ...] = ("home", "office", "mix")

#: Realistic room sizes per type: (min side, max side, min area, max area), metres / m^2.
DEFAULT_ROOM_SIZES: dict[str, tuple[float, float, float, float]] = {
    "living_room": (3.2, 7.5, 15.0, 36.0),
    "kitchen": (2.2, 5.5, 7.0, 18.0),
    "bedroom": (2.8, 5.5, 9.0, 22.0),
    "bathroom": (1.8, 3.8, 3.5, 10.0),
    "office": (2.6, 5.5, 8.0, 20.0),
    "corridor": (1.2, 8.0, 3.0, 14.0),
    "meeting_room": (3.0, 7.5, 12.0, 32.0),
    "open_office": (4.5, 12.0, 30.0, 110.0),
    "lobby": (3.0, 9.0, 12.0, 45.0),
    "wc": (1.3, 2.6, 2.0, 6.0),
}

#: Relative frequency of each room type when a building's rooms are drawn.
DEFAULT_ROOM_WEIGHTS: dict[str, float] = {
    "living_room": 1.2, "kitchen": 1.0, "bedroom": 1.2, "bathroom": 0.9, "office": 0.9,
    "corridor": 0.5, "meeting_room": 0.6, "open_office": 0.8, "lobby": 0.4, "wc": 0.6,
}


@dataclass(frozen=True)
class FurnishingDensity:
    """How much furniture a density preset puts into a room."""

    floor_fill: tuple[float, float]  #: target fraction of the floor covered by footprints (min, max)
    max_pieces_per_m2: float  #: cap on floor/wall pieces per square metre of room
    small_objects: tuple[int, int]  #: small objects per room placed on surfaces (min, max)
    wall_hung: tuple[int, int]  #: wall-hung pieces per room (pictures, TV, ...) (min, max)
    groups: bool  #: place companion pieces (chairs at tables, nightstands at beds)
    clutter: tuple[int, int] = (0, 0)  #: lived-in clutter objects per room (books, cups, cushions, boxes...) (min, max)
    window_dressing: float = 0.0  #: chance that a window gets curtains or blinds (and, somewhat less, a radiator)
    fill_attempts: int = 12  #: failed floor-piece draws before the floor fill of a room gives up


DEFAULT_DENSITIES: dict[str, FurnishingDensity] = {
    "sparse": FurnishingDensity(floor_fill=(0.06, 0.12), max_pieces_per_m2=0.25, small_objects=(0, 1),
                                wall_hung=(0, 1), groups=False, clutter=(0, 2), window_dressing=0.2, fill_attempts=12),
    "dense": FurnishingDensity(floor_fill=(0.35, 0.50), max_pieces_per_m2=1.2, small_objects=(4, 10),
                               wall_hung=(14, 20), groups=True, clutter=(14, 30), window_dressing=0.9, fill_attempts=60),
}


@dataclass(frozen=True)
class SceneConfig:
    """Configuration of the procedural indoor scene generator (defaults give the dataset's scenes)."""

    density: str = "dense"  #: furnishing preset: "sparse" (first generation) or "dense" (second)
    building: str = "mix"  #: "home", "office" (a corridor floor) or "mix" (an office with ``office_share``)
    office_share: float = 0.25  #: chance that a "mix" building is an office floor
    office_length: tuple[float, float] = (12.0, 24.0)  #: length range of office floors (wall centre lines), metres
    rooms: tuple[int, int] = (1, 6)  #: number of rooms per home (min, max), 1-6 (office floors: by office_length)
    room_types: tuple[str, ...] = HOME_ROOM_TYPES  #: room types a building may contain
    room_weights: dict = field(default_factory=lambda: dict(DEFAULT_ROOM_WEIGHTS))  #: relative frequency per type
    room_sizes: dict = field(default_factory=lambda: dict(DEFAULT_ROOM_SIZES))  #: type -> (min side, max side, min area, max area)
    ceiling_height: tuple[float, float] = (2.4, 3.5)  #: ceiling height range, metres
    ceiling_vary_probability: float = 0.3  #: chance that a room's ceiling height differs from its building's
    angled_wall_probability: float = 0.12  #: chance that a room has one angled wall (a 45-degree corner cut)
    sloped_ceiling_probability: float = 0.1  #: chance that a rectangular room's ceiling slopes up towards one wall
    structure_probability: float = 0.25  #: chance that a room gets columns or a beam (semantic "otherstructure")
    wall_thickness: tuple[float, float] = (0.1, 0.2)  #: wall thickness range, metres
    door_width: tuple[float, float] = (0.8, 1.0)  #: clear width of doors, metres
    door_height: tuple[float, float] = (2.0, 2.2)  #: height of doors and portals, metres
    portal_width: tuple[float, float] = (0.9, 1.8)  #: width of doorless portals, metres
    portal_probability: float = 0.2  #: chance that a connection is a doorless portal
    extra_door_probability: float = 0.35  #: chance of a door on an adjacency beyond the spanning tree
    leaf_probability: float = 0.85  #: chance that a door has a leaf (otherwise an empty frame)
    leaf_open_deg: tuple[float, float] = (15.0, 105.0)  #: opening angle range of door leaves, degrees
    closed_leaf_probability: float = 0.05  #: chance that a door leaf is closed (0 degrees)
    window_probability: float = 0.8  #: chance of windows on an exterior wall of a room
    window_width: tuple[float, float] = (0.6, 2.2)  #: window width range, metres
    window_sill: tuple[float, float] = (0.5, 1.0)  #: window sill height range, metres
    window_top: tuple[float, float] = (1.9, 2.3)  #: window top height range, metres (below the ceiling)
    door_clearance: float = 0.9  #: free depth kept in front of every door on both sides, metres
    path_width: float = 0.8  #: width of the walkable paths kept free between doors, metres
    wall_gap: float = 0.01  #: gap between furniture backs and the wall (beyond the skirting), metres
    skirting_height: tuple[float, float] = (0.06, 0.12)  #: skirting board height range, metres
    skirting_depth: float = 0.015  #: skirting board depth, metres
    ceiling_light_area: float = 9.0  #: one ceiling light per this many square metres (at least one)
    light_power_density: tuple[float, float] = (10.0, 25.0)  #: ceiling-light power per floor area, Blender W/m^2
    light_temperature: tuple[float, float] = (2700.0, 6500.0)  #: colour temperature range of lights, kelvin
    lamp_on_probability: float = 0.7  #: chance that a lamp from the furniture library is switched on
    sun_elevation_deg: tuple[float, float] = (8.0, 65.0)  #: sun elevation range, degrees
    sun_strength: tuple[float, float] = (0.3, 1.0)  #: Nishita sun strength range
    sky_strength: tuple[float, float] = (0.05, 0.3)  #: sky strength range (multiplier of the sky texture)
    texture_probability: float = 0.6  #: chance that a texturable material uses a set of the CC0 library (if one is given)
    assets: str = "auto"  #: CC0 asset library: "auto" (the installed one, if any), "none" (procedural only) or a library folder
    asset_share: float = 0.8  #: chance that a piece comes from the asset library wherever its category has catalog models
    shape_probability: float = 0.75  #: chance that two neighbouring rooms are notched into each other (L, T, U, step, notch)
    open_plan_probability: float = 0.7  #: chance that a home's living room and kitchen share one open space
    max_attempts: int = 200  #: floor-plan draws tried before giving up on a config
    densities: dict = field(default_factory=lambda: dict(DEFAULT_DENSITIES))  #: preset name -> FurnishingDensity

    def __post_init__(self) -> None:
        self.validate()

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "config") -> "SceneConfig":
        """Build from a plain dict (as loaded from TOML/YAML/JSON); unknown keys raise UserError."""
        if not isinstance(data, dict):
            raise UserError(f"{source}: expected a table of settings, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in names:
                raise UserError(f"{source}: unknown field {key!r} (known: {', '.join(sorted(names))})")
            kwargs[key] = _coerce(key, value, source)
        try:
            return cls(**kwargs)
        except TypeError as exc:
            raise UserError(f"{source}: {exc}") from None

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> "SceneConfig":
        """Load a config from a ``.toml``, ``.yaml``/``.yml`` or ``.json`` file."""
        path = Path(path)
        if not path.is_file():
            raise UserError(f"{path}: config file not found")
        text = path.read_text()
        suffix = path.suffix.lower()
        try:
            if suffix == ".toml":
                data = tomllib.loads(text)
            elif suffix in (".yaml", ".yml"):
                import yaml

                data = yaml.safe_load(text) or {}
            elif suffix == ".json":
                import json

                data = json.loads(text)
            else:
                raise UserError(f"{path}: unknown config format {suffix!r} (expected .toml, .yaml or .json)")
        except UserError:
            raise
        except Exception as exc:  # parse errors of any of the three formats
            raise UserError(f"{path}: cannot parse: {str(exc).splitlines()[0]}") from None
        if "scene" in data and isinstance(data["scene"], dict) and len(data) == 1:
            data = data["scene"]
        return cls.from_dict(data, source=str(path))

    def replace(self, **changes: Any) -> "SceneConfig":
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (tuples become lists, densities become dicts); ``from_dict`` inverts it."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "densities":
                v = {k: _jsonable(dataclasses.asdict(d)) for k, d in sorted(v.items())}
            out[f.name] = _jsonable(v)
        return out

    @property
    def furnishing(self) -> FurnishingDensity:
        """The furnishing preset named by ``density``."""
        return self.densities[self.density]

    # -- validation ---------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise UserError naming the first bad field (types, ranges, unsatisfiable combinations)."""
        if self.density not in self.densities:
            raise UserError(f"density: unknown {self.density!r}, expected one of {', '.join(sorted(self.densities))}")
        for name, d in self.densities.items():
            if not isinstance(d, FurnishingDensity):
                raise UserError(f"densities.{name}: expected a FurnishingDensity")
            _check_range(f"densities.{name}.floor_fill", d.floor_fill, 0.0, 0.7)
            _check_range(f"densities.{name}.small_objects", d.small_objects, 0, 50)
            _check_range(f"densities.{name}.wall_hung", d.wall_hung, 0, 20)
            _check_range(f"densities.{name}.clutter", d.clutter, 0, 200, integer=True)
            if not isinstance(d.window_dressing, (int, float)) or not 0.0 <= d.window_dressing <= 1.0:
                raise UserError(f"densities.{name}.window_dressing: expected a probability in [0, 1], got {d.window_dressing!r}")
            if isinstance(d.fill_attempts, bool) or not isinstance(d.fill_attempts, int) or not 1 <= d.fill_attempts <= 200:
                raise UserError(f"densities.{name}.fill_attempts: expected an integer in 1-200, got {d.fill_attempts!r}")
            if not d.max_pieces_per_m2 > 0:
                raise UserError(f"densities.{name}.max_pieces_per_m2: must be positive, got {d.max_pieces_per_m2}")
        _check_range("rooms", self.rooms, 1, 6, integer=True)
        if self.building not in BUILDINGS:
            raise UserError(f"building: unknown {self.building!r}, expected one of {', '.join(BUILDINGS)}")
        _check_range("office_length", self.office_length, 8.0, 60.0)
        if not self.room_types:
            raise UserError("room_types: must name at least one room type")
        for t in self.room_types:
            if t not in ROOM_TYPES:
                raise UserError(f"room_types: unknown room type {t!r}, expected one of {', '.join(ROOM_TYPES)}")
        if len(set(self.room_types)) != len(self.room_types):
            raise UserError(f"room_types: duplicate entries in {list(self.room_types)}")
        if set(self.room_types) == {"corridor"}:
            raise UserError("room_types: a building of corridors only cannot be furnished; add another type")
        for t in self.room_types:
            if t not in self.room_sizes:
                raise UserError(f"room_sizes: missing an entry for room type {t!r}")
            if float(self.room_weights.get(t, 0.0)) <= 0.0:
                raise UserError(f"room_weights.{t}: must be positive for an allowed room type")
        for t, size in self.room_sizes.items():
            if t not in ROOM_TYPES:
                raise UserError(f"room_sizes: unknown room type {t!r}")
            if len(size) != 4:
                raise UserError(f"room_sizes.{t}: expected [min side, max side, min area, max area], got {list(size)}")
            lo, hi, amin, amax = map(float, size)
            _check_range(f"room_sizes.{t} sides", (lo, hi), 1.0, 20.0)
            _check_range(f"room_sizes.{t} areas", (amin, amax), 1.0, 400.0)
            if amin > hi * hi or amax < lo * lo:
                raise UserError(f"room_sizes.{t}: areas {amin}-{amax} m^2 cannot be reached with sides {lo}-{hi} m")
        _check_range("ceiling_height", self.ceiling_height, 2.2, 6.0)
        _check_range("wall_thickness", self.wall_thickness, 0.05, 0.5)
        _check_range("door_width", self.door_width, 0.6, 2.0)
        _check_range("door_height", self.door_height, 1.8, 3.0)
        _check_range("portal_width", self.portal_width, 0.6, 4.0)
        _check_range("leaf_open_deg", self.leaf_open_deg, 0.0, 120.0)
        _check_range("window_width", self.window_width, 0.3, 5.0)
        _check_range("window_sill", self.window_sill, 0.0, 2.0)
        _check_range("window_top", self.window_top, 0.5, 5.0)
        _check_range("skirting_height", self.skirting_height, 0.0, 0.3)
        _check_range("light_power_density", self.light_power_density, 0.0, 1000.0)
        _check_range("light_temperature", self.light_temperature, 1000.0, 40000.0)
        _check_range("sun_elevation_deg", self.sun_elevation_deg, -10.0, 90.0)
        _check_range("sun_strength", self.sun_strength, 0.0, 100.0)
        _check_range("sky_strength", self.sky_strength, 0.0, 100.0)
        for name in ("portal_probability", "extra_door_probability", "leaf_probability",
                     "closed_leaf_probability", "window_probability", "lamp_on_probability",
                     "texture_probability", "asset_share", "shape_probability", "open_plan_probability",
                     "office_share", "ceiling_vary_probability", "structure_probability",
                     "angled_wall_probability", "sloped_ceiling_probability"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise UserError(f"{name}: expected a probability in [0, 1], got {v!r}")
        if not isinstance(self.ceiling_light_area, (int, float)) or not 1.0 <= self.ceiling_light_area <= 100.0:
            raise UserError(f"ceiling_light_area: expected 1-100 m^2, got {self.ceiling_light_area!r}")
        for name in ("door_clearance", "path_width", "skirting_depth"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0.0 < v < 5.0:
                raise UserError(f"{name}: expected a positive length below 5, got {v!r}")
        if not isinstance(self.wall_gap, (int, float)) or not 0.0 <= self.wall_gap < 0.5:
            raise UserError(f"wall_gap: expected 0-0.5 m, got {self.wall_gap!r}")
        if not isinstance(self.max_attempts, int) or self.max_attempts < 1:
            raise UserError(f"max_attempts: expected a positive integer, got {self.max_attempts!r}")
        _check_assets(self.assets)
        # combinations that cannot be satisfied
        if self.door_height[1] > self.ceiling_height[0] - 0.15:
            raise UserError(f"door_height: doors up to {self.door_height[1]} m do not fit under ceilings from "
                            f"{self.ceiling_height[0]} m (need 0.15 m of lintel)")
        if self.window_top[1] > self.ceiling_height[0] - 0.1:
            raise UserError(f"window_top: windows up to {self.window_top[1]} m do not fit under ceilings from "
                            f"{self.ceiling_height[0]} m")
        if self.window_sill[1] > self.window_top[0] - 0.3:
            raise UserError(f"window_sill: sills up to {self.window_sill[1]} m leave no window below tops from "
                            f"{self.window_top[0]} m")
        for t in self.room_types:
            lo_side = float(self.room_sizes[t][0])
            if lo_side < self.door_width[0] + 0.3:
                raise UserError(f"room_sizes.{t}: min side {lo_side} m is too narrow for a door of "
                                f"{self.door_width[0]} m")
        if self.rooms[1] > 1 and all(t == "corridor" for t in self.room_types):
            raise UserError("room_types: a building needs a room type other than corridor")


def _check_assets(value: Any) -> None:
    """``assets`` is "auto", "none" or a folder holding an asset library (its ``ledger.json``)."""
    if not isinstance(value, str) or not value:
        raise UserError(f"assets: expected \"auto\", \"none\" or an asset library folder, got {value!r}")
    if value in ("auto", "none"):
        return
    folder = Path(value).expanduser()
    if not (folder / "ledger.json").is_file():
        raise UserError(f"assets: {folder}: no asset library there (run `lenscope assets fetch --dir {folder}`)")


def _check_range(name: str, value: Any, lo: float, hi: float, *, integer: bool = False) -> None:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise UserError(f"{name}: expected a [min, max] pair, got {value!r}") from None
    kinds = (int,) if integer else (int, float)
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, kinds) or not isinstance(b, kinds):
        raise UserError(f"{name}: expected {'integers' if integer else 'numbers'}, got {value!r}")
    if not lo <= a <= b <= hi:
        raise UserError(f"{name}: expected {lo} <= min <= max <= {hi}, got [{a}, {b}]")


def _coerce(key: str, value: Any, source: str) -> Any:
    """Turn lists from a file into the tuples/dataclasses the fields hold."""
    if key == "densities":
        if not isinstance(value, dict):
            raise UserError(f"{source}: densities: expected a table of presets")
        out = dict(DEFAULT_DENSITIES)
        fnames = {f.name for f in dataclasses.fields(FurnishingDensity)}
        for name, d in value.items():
            if isinstance(d, FurnishingDensity):
                out[name] = d
                continue
            if not isinstance(d, dict):
                raise UserError(f"{source}: densities.{name}: expected a table")
            base = dataclasses.asdict(DEFAULT_DENSITIES.get(name, DEFAULT_DENSITIES["dense"]))
            for k, v in d.items():
                if k not in fnames:
                    raise UserError(f"{source}: densities.{name}: unknown field {k!r}")
                base[k] = tuple(v) if isinstance(v, list) else v
            out[name] = FurnishingDensity(**base)
        return out
    if key == "room_sizes":
        if not isinstance(value, dict):
            raise UserError(f"{source}: room_sizes: expected a table of room types")
        out = dict(DEFAULT_ROOM_SIZES)
        out.update({k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in value.items()})
        return out
    if key == "room_weights":
        if not isinstance(value, dict):
            raise UserError(f"{source}: room_weights: expected a table of room types")
        out = dict(DEFAULT_ROOM_WEIGHTS)
        out.update(value)
        return out
    if isinstance(value, list):
        return tuple(value)
    return value


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in sorted(v.items())}
    return v
