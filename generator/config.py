"""Scene generator configuration: what kinds of buildings, rooms and furnishing a seed may produce.

Lengths in metres, areas in square metres, angles in degrees. Load from TOML or YAML with
:meth:`SceneConfig.from_file`; every bad field raises :class:`lenscope.errors.UserError` naming it.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lenscope.checks import check_choice, check_integer, check_number, check_pair, check_probability
from lenscope.config_io import load_dataclass, read_table
from lenscope.errors import UserError

from .vocabulary import BUILDING_CHOICES, ROOM_TYPES, Density, RoomType

#: Room types of homes (the default ``room_types``).
HOME_ROOM_TYPES: tuple[str, ...] = ("living_room", "kitchen", "bedroom", "bathroom", "office", "corridor",
                                    "meeting_room")
#: Room types of office floors.
OFFICE_ROOM_TYPES: tuple[str, ...] = ("office", "open_office", "meeting_room", "corridor", "lobby", "wc",
                                      "kitchen")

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
        """Build from a plain dict (as loaded from TOML/YAML/JSON); UserError naming ``source`` and
        the field for an unknown key or a value of the wrong kind. ``room_sizes``, ``room_weights``
        and ``densities`` tables are merged into the defaults."""
        return load_dataclass(cls, data, origin=source, convert={"densities": _densities, "room_sizes": _room_sizes,
                                                                 "room_weights": _room_weights})

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> "SceneConfig":
        """Load a config from a ``.toml``, ``.yaml``/``.yml`` or ``.json`` file (its settings at the
        top level or in one ``[scene]`` table)."""
        data = read_table(path)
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
        check_choice("density", self.density, sorted(self.densities))
        for name, d in self.densities.items():
            if not isinstance(d, FurnishingDensity):
                raise UserError(f"densities.{name}: expected a FurnishingDensity")
            check_pair(f"densities.{name}.floor_fill", d.floor_fill, 0.0, 0.7)
            check_pair(f"densities.{name}.small_objects", d.small_objects, 0, 50)
            check_pair(f"densities.{name}.wall_hung", d.wall_hung, 0, 20)
            check_pair(f"densities.{name}.clutter", d.clutter, 0, 200, integer=True)
            check_probability(f"densities.{name}.window_dressing", d.window_dressing)
            check_integer(f"densities.{name}.fill_attempts", d.fill_attempts, 1, 200)
            if not d.max_pieces_per_m2 > 0:
                raise UserError(f"densities.{name}.max_pieces_per_m2: must be positive, got {d.max_pieces_per_m2}")
        check_pair("rooms", self.rooms, 1, 6, integer=True)
        check_choice("building", self.building, BUILDING_CHOICES)
        check_pair("office_length", self.office_length, 8.0, 60.0)
        if not self.room_types:
            raise UserError("room_types: must name at least one room type")
        for t in self.room_types:
            if t not in ROOM_TYPES:
                raise UserError(f"room_types: unknown room type {t!r}, expected one of {', '.join(ROOM_TYPES)}")
        if len(set(self.room_types)) != len(self.room_types):
            raise UserError(f"room_types: duplicate entries in {list(self.room_types)}")
        if set(self.room_types) == {RoomType.CORRIDOR}:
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
            check_pair(f"room_sizes.{t} sides", (lo, hi), 1.0, 20.0)
            check_pair(f"room_sizes.{t} areas", (amin, amax), 1.0, 400.0)
            if amin > hi * hi or amax < lo * lo:
                raise UserError(f"room_sizes.{t}: areas {amin}-{amax} m^2 cannot be reached with sides {lo}-{hi} m")
        for name, lo, hi in (("ceiling_height", 2.2, 6.0), ("wall_thickness", 0.05, 0.5), ("door_width", 0.6, 2.0),
                             ("door_height", 1.8, 3.0), ("portal_width", 0.6, 4.0), ("leaf_open_deg", 0.0, 120.0),
                             ("window_width", 0.3, 5.0), ("window_sill", 0.0, 2.0), ("window_top", 0.5, 5.0),
                             ("skirting_height", 0.0, 0.3), ("light_power_density", 0.0, 1000.0),
                             ("light_temperature", 1000.0, 40000.0), ("sun_elevation_deg", -10.0, 90.0),
                             ("sun_strength", 0.0, 100.0), ("sky_strength", 0.0, 100.0)):
            check_pair(name, getattr(self, name), lo, hi)
        for name in ("portal_probability", "extra_door_probability", "leaf_probability",
                     "closed_leaf_probability", "window_probability", "lamp_on_probability",
                     "texture_probability", "asset_share", "shape_probability", "open_plan_probability",
                     "office_share", "ceiling_vary_probability", "structure_probability",
                     "angled_wall_probability", "sloped_ceiling_probability"):
            check_probability(name, getattr(self, name))
        check_number("ceiling_light_area", self.ceiling_light_area, 1.0, 100.0, what="1-100 m^2")
        for name in ("door_clearance", "path_width", "skirting_depth"):
            check_number(name, getattr(self, name), 0.0, 5.0, what="a positive length below 5", lo_open=True,
                         hi_open=True)
        check_number("wall_gap", self.wall_gap, 0.0, 0.5, what="0-0.5 m", hi_open=True)
        check_integer("max_attempts", self.max_attempts, 1, what="a positive integer")
        self._check_assets()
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
        if self.rooms[1] > 1 and all(t == RoomType.CORRIDOR for t in self.room_types):
            raise UserError("room_types: a building needs a room type other than corridor")

    def _check_assets(self) -> None:
        """``assets`` is "auto", "none" or a folder holding an asset library (its ``ledger.json``)."""
        value = self.assets
        if not isinstance(value, str) or not value:
            raise UserError(f"assets: expected \"auto\", \"none\" or an asset library folder, got {value!r}")
        if value in ("auto", "none"):
            return
        folder = Path(value).expanduser()
        if not (folder / "ledger.json").is_file():
            raise UserError(f"assets: {folder}: no asset library there (run `lenscope assets fetch --dir {folder}`)")


def _densities(value: Any, origin: str, path: str) -> dict[str, FurnishingDensity]:
    """The ``densities`` field from a table of presets: each table's fields replace those of the
    preset of its name (the dense one for a new name)."""
    if not isinstance(value, dict):
        raise UserError(f"{origin}: {path}: expected a table of presets")
    out = dict(DEFAULT_DENSITIES)
    for name, d in value.items():
        if isinstance(d, FurnishingDensity):
            out[name] = d
            continue
        base = DEFAULT_DENSITIES.get(name, DEFAULT_DENSITIES[Density.DENSE])
        if not isinstance(d, dict):
            raise UserError(f"{origin}: {path}.{name}: expected a table")
        out[name] = load_dataclass(FurnishingDensity, {**dataclasses.asdict(base), **d}, origin=origin,
                                   prefix=f"{path}.{name}.")
    return out


def _room_sizes(value: Any, origin: str, path: str) -> dict:
    """The ``room_sizes`` field: the table's room types replace the defaults' (lists as tuples)."""
    if not isinstance(value, dict):
        raise UserError(f"{origin}: {path}: expected a table of room types")
    return {**DEFAULT_ROOM_SIZES, **{k: tuple(v) if isinstance(v, (list, tuple)) else v for k, v in value.items()}}


def _room_weights(value: Any, origin: str, path: str) -> dict:
    """The ``room_weights`` field: the table's room types replace the defaults'."""
    if not isinstance(value, dict):
        raise UserError(f"{origin}: {path}: expected a table of room types")
    return {**DEFAULT_ROOM_WEIGHTS, **value}


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in sorted(v.items())}
    return v
