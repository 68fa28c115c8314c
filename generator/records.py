"""Typed records of a scene description: the building, its rooms, walls, openings and objects.

World frame: Z up, metres, the floor at z = 0; a room is a rectilinear polygon (``polygon``,
counter-clockwise seen from above; ``rect`` is its bounding box); yaws in degrees about +Z (an
object's local +Y is its front). Each record's ``to_dict()`` is exactly its JSON record in the
SceneSpec (schema ``lenscope.scene/1``, docs/generator.md), with the keys in the order the builders
have always written them, and ``from_dict()`` reads one back (the values unchanged, lists as tuples
where the record is frozen). Builders create the records (``layout.plan_floor``,
``placement.furnish``); the spec stores their dict form so that the in-memory spec equals its JSON.

Records that the builders fill in while a scene is made (``materials`` of rooms, openings and
objects, an opening's ``id``) are plain dataclasses; the others are frozen. Nothing here imports bpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from . import polygons as pg
from .vocabulary import BUILDING_KINDS, OPENING_KINDS

AXES = ("x", "y")


def _check(ok: bool, what: str) -> None:
    if not ok:
        raise ValueError(what)


@dataclass(frozen=True)
class Building:
    """The building shell shared by every room."""

    footprint: tuple[float, float, float, float]  #: (x0, y0, x1, y1) of the wall centre lines, world metres
    wall_thickness: float  #: metres
    skirting_height: float  #: skirting board height above the floor, metres (0: none)
    skirting_depth: float  #: skirting board depth from the wall face, metres
    kind: str = "home"  #: vocabulary.BuildingKind: "home" or "office"

    def __post_init__(self) -> None:
        _check(self.kind in BUILDING_KINDS, f"building.kind: expected one of {BUILDING_KINDS}, got {self.kind!r}")
        _check(len(self.footprint) == 4, f"building.footprint: expected [x0, y0, x1, y1], got {self.footprint!r}")
        _check(self.wall_thickness > 0, f"building.wall_thickness: must be positive, got {self.wall_thickness!r}")

    def to_dict(self) -> dict:
        """The spec's ``building`` record."""
        return {"footprint": list(self.footprint), "wall_thickness": self.wall_thickness,
                "skirting_height": self.skirting_height, "skirting_depth": self.skirting_depth, "kind": self.kind}

    @classmethod
    def from_dict(cls, d: dict) -> "Building":
        """Read a ``building`` record."""
        return cls(footprint=tuple(d["footprint"]), wall_thickness=d["wall_thickness"],
                   skirting_height=d["skirting_height"], skirting_depth=d["skirting_depth"],
                   kind=d.get("kind", "home"))


@dataclass(frozen=True)
class Wall:
    """One interior wall face of a room (one edge of its polygon): the face lies in the line ``axis = coord``."""

    axis: str  #: "x": the face is the line x = coord; "y": the line y = coord
    coord: float  #: the face's coordinate (world metres; the room's polygon edge, not the centre line)
    lo: float  #: start of the face along the wall (world metres)
    hi: float  #: end of the face along the wall (world metres)
    inward: int  #: +1 / -1: the sign of the room side along the wall's normal axis
    convex_lo: bool = True  #: the room corner at ``lo`` is convex (False: a reflex corner)
    convex_hi: bool = True  #: the room corner at ``hi`` is convex (False: a reflex corner)

    def __post_init__(self) -> None:
        _check(self.axis in AXES, f"wall.axis: expected 'x' or 'y', got {self.axis!r}")
        _check(self.inward in (1, -1), f"wall.inward: expected 1 or -1, got {self.inward!r}")

    def to_tuple(self) -> tuple[str, float, float, float, int]:
        """(axis, coord, lo, hi, inward), the form walls had before they were records."""
        return (self.axis, self.coord, self.lo, self.hi, self.inward)


@dataclass
class Room:
    """A room: its clear interior polygon, floor and ceiling (``materials`` filled by the materials stage).

    ``polygon`` is the clear interior (wall faces), world metres, counter-clockwise seen from above, in
    the canonical order of :func:`polygons.canonical`; ``rect`` is its bounding box. A record without
    a polygon (older specs) is the rectangle ``rect``.
    """

    id: int  #: index in the spec's rooms
    type: str  #: room type (vocabulary.RoomType)
    rect: tuple[float, float, float, float]  #: (x0, y0, x1, y1) bounding box of the clear interior, world metres
    floor_z: float  #: floor height, world metres
    height: float  #: ceiling height above the floor, metres
    materials: dict[str, int] | None = None  #: slot ("floor", "wall", "ceiling", "skirting") -> material id
    polygon: tuple[tuple[float, float], ...] | None = None  #: clear interior, CCW (x, y) vertices, world metres
    #: columns and beams: ({"kind": "column"|"beam", "box": [x0, y0, z0, x1, y1, z1]} world metres, ...)
    structures: tuple[dict, ...] = ()
    #: a sloped ceiling: {"axis": "x"|"y", "dir": 1|-1, "rise": metres}: the ceiling climbs linearly from
    #: ``height`` at one end of ``rect`` along ``axis`` to ``height + rise`` at the other (``dir`` +1:
    #: highest at the increasing end); None: flat at ``height``
    slope: dict | None = None

    def __post_init__(self) -> None:
        self.rect = tuple(self.rect)
        _check(len(self.rect) == 4, f"rooms[{self.id}].rect: expected [x0, y0, x1, y1]")
        _check(self.height > 0, f"rooms[{self.id}].height: must be positive, got {self.height!r}")
        if self.polygon is None:
            self.polygon = tuple(pg.rect_polygon(self.rect))
        self.polygon = tuple((float(p[0]), float(p[1])) for p in self.polygon)
        _check(len(self.polygon) >= 3, f"rooms[{self.id}].polygon: expected at least 3 [x, y] vertices")
        self.structures = tuple(self.structures)
        for s in self.structures:
            _check(isinstance(s, dict) and s.get("kind") in ("column", "beam") and len(s.get("box", ())) == 6,
                   f"rooms[{self.id}].structures: expected {{'kind': 'column'|'beam', 'box': [x0, y0, z0, x1, y1, z1]}}")

    @property
    def area(self) -> float:
        """Floor area of the clear interior polygon, square metres."""
        return abs(pg.signed_area(self.polygon))

    @property
    def is_rectangle(self) -> bool:
        """True when the polygon is its bounding rectangle."""
        x0, y0, x1, y1 = self.rect
        return len(self.polygon) == 4 and abs(self.area - (x1 - x0) * (y1 - y0)) < 1e-6

    def ceiling_z(self, x: float, y: float) -> float:
        """World height of the ceiling above (x, y), metres (a sloped ceiling's plane extends past
        the room, under its walls)."""
        top = self.floor_z + self.height
        if not self.slope:
            return top
        k = 0 if self.slope["axis"] == "x" else 1
        lo, hi = self.rect[k], self.rect[k + 2]
        c = (x, y)[k]
        f = (c - lo) / (hi - lo) if self.slope["dir"] > 0 else (hi - c) / (hi - lo)
        return top + float(self.slope["rise"]) * f

    @property
    def top(self) -> float:
        """The highest point of the ceiling over the clear interior, world metres."""
        return self.floor_z + self.height + (float(self.slope["rise"]) if self.slope else 0.0)

    def contains(self, x: float, y: float) -> bool:
        """True when the world point (x, y) lies inside the clear interior polygon."""
        return pg.contains(self.polygon, x, y)

    def walls(self) -> list[Wall]:
        """One interior wall face per polygon edge, in polygon order (for a rectangle: south (y = y0),
        east (x = x1), north (y = y1), west (x = x0)); each knows whether its end corners are convex."""
        poly = self.polygon
        convex = pg.convex_corners(poly)
        n = len(poly)
        out = []
        for i in range(n):
            (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
            ca, cb = convex[i], convex[(i + 1) % n]
            if abs(ay - by) < 1e-9:  # along x: the face is the line y = ay; interior on the left of a -> b
                inward = 1 if bx > ax else -1
                lo, hi, clo, chi = (ax, bx, ca, cb) if bx > ax else (bx, ax, cb, ca)
                out.append(Wall("y", ay, lo, hi, inward, clo, chi))
            elif abs(ax - bx) < 1e-9:
                inward = -1 if by > ay else 1
                lo, hi, clo, chi = (ay, by, ca, cb) if by > ay else (by, ay, cb, ca)
                out.append(Wall("x", ax, lo, hi, inward, clo, chi))
            # an angled edge has no axis-aligned wall record
        return out

    def to_dict(self) -> dict:
        """The spec's room record (``materials`` only once assigned)."""
        d: dict[str, Any] = {"id": self.id, "type": self.type, "rect": list(self.rect),
                             "polygon": [list(p) for p in self.polygon], "floor_z": self.floor_z,
                             "height": self.height}
        if self.structures:
            d["structures"] = [dict(s) for s in self.structures]
        if self.slope is not None:
            d["slope"] = dict(self.slope)
        if self.materials is not None:
            d["materials"] = self.materials
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Room":
        """Read a room record."""
        poly = d.get("polygon")
        return cls(id=d["id"], type=d.get("type", ""), rect=tuple(d["rect"]), floor_z=d["floor_z"],
                   height=d["height"], materials=d.get("materials"),
                   polygon=None if poly is None else tuple(tuple(p) for p in poly),
                   structures=tuple(d.get("structures", ())), slope=d.get("slope"))


@dataclass(frozen=True)
class Leaf:
    """A door leaf hinged at one end of its opening."""

    open_deg: float  #: opening angle, degrees (0: closed)
    hinge: str  #: "start" (at ``from``) or "end" (at ``to``)
    swing: int  #: +1 / -1: the side of the wall line it opens into (+1 = increasing coordinate)

    def __post_init__(self) -> None:
        _check(self.hinge in ("start", "end"), f"leaf.hinge: expected 'start' or 'end', got {self.hinge!r}")
        _check(self.swing in (1, -1), f"leaf.swing: expected 1 or -1, got {self.swing!r}")

    def to_dict(self) -> dict:
        """The opening's ``leaf`` record."""
        return {"open_deg": self.open_deg, "hinge": self.hinge, "swing": self.swing}

    @classmethod
    def from_dict(cls, d: dict) -> "Leaf":
        """Read a ``leaf`` record."""
        return cls(open_deg=d["open_deg"], hinge=d["hinge"], swing=d["swing"])


@dataclass
class Opening:
    """A door, portal or window in the wall line ``axis = coord`` (``id`` and ``materials`` are set
    once every opening of the plan is known)."""

    kind: str  #: vocabulary.OpeningKind: "door", "portal" (doorless) or "window"
    rooms: tuple[int, int]  #: the rooms it joins; the second is -1 for a window (exterior)
    axis: str  #: "x": wall line x = coord; "y": wall line y = coord
    coord: float  #: the wall's centre line, world metres
    lo: float  #: start of the opening along the wall, world metres (JSON ``from``)
    hi: float  #: end of the opening along the wall, world metres (JSON ``to``)
    sill: float  #: bottom above the floor, metres
    top: float  #: top above the floor, metres
    leaf: Leaf | None = None  #: a door's leaf (None: no leaf; never for portals and windows)
    id: int = -1  #: index in the spec's openings (-1 until numbered)
    materials: dict[str, int] | None = None  #: slot ("frame", "leaf", "glass") -> material id

    def __post_init__(self) -> None:
        self.rooms = tuple(self.rooms)
        _check(self.kind in OPENING_KINDS, f"openings[{self.id}].kind: unknown {self.kind!r}")
        _check(self.axis in AXES, f"openings[{self.id}].axis: expected 'x' or 'y', got {self.axis!r}")
        _check(len(self.rooms) == 2, f"openings[{self.id}].rooms: expected [a, b]")

    @property
    def width(self) -> float:
        """Extent along the wall, metres."""
        return self.hi - self.lo

    def joins(self, room_id: int) -> bool:
        """True when the opening is in a wall of room ``room_id``."""
        return room_id in self.rooms

    def side_of(self, room: Room) -> int:
        """+1 if ``room`` lies on the increasing-coordinate side of the wall line, else -1 (probed
        just beyond the wall faces at the opening's middle, so it holds for non-convex rooms)."""
        mid = (self.lo + self.hi) / 2
        for off in (0.3, 0.6, 1.2):
            plus = (self.coord + off, mid) if self.axis == "x" else (mid, self.coord + off)
            minus = (self.coord - off, mid) if self.axis == "x" else (mid, self.coord - off)
            ip, im = room.contains(*plus), room.contains(*minus)
            if ip != im:
                return 1 if ip else -1
        x0, y0, x1, y1 = room.rect
        c = (x0 + x1) / 2 if self.axis == "x" else (y0 + y1) / 2
        return 1 if c > self.coord else -1

    def to_dict(self) -> dict:
        """The spec's opening record (``materials`` only once assigned)."""
        d: dict[str, Any] = {"kind": self.kind, "rooms": list(self.rooms), "axis": self.axis, "coord": self.coord,
                             "from": self.lo, "to": self.hi, "sill": self.sill, "top": self.top,
                             "leaf": None if self.leaf is None else self.leaf.to_dict(), "id": self.id}
        if self.materials is not None:
            d["materials"] = self.materials
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Opening":
        """Read an opening record."""
        leaf = d.get("leaf")
        return cls(kind=d["kind"], rooms=tuple(d["rooms"]), axis=d["axis"], coord=d["coord"], lo=d["from"],
                   hi=d["to"], sill=d["sill"], top=d["top"], leaf=None if not leaf else Leaf.from_dict(leaf),
                   id=d.get("id", -1), materials=d.get("materials"))


@dataclass
class SceneObject:
    """A piece of furniture or a small object (``materials`` filled by the materials stage)."""

    id: int  #: index in the spec's objects
    category: str  #: furniture category (the Lenscope category of a catalog model)
    room: int  #: id of the room it stands in
    position: tuple[float, float, float]  #: footprint centre on its support (floor, surface, wall mount), world metres
    yaw_deg: float  #: rotation about +Z, degrees in [0, 360); local +Y is the front
    params: dict[str, Any]  #: the category's parameters (a catalog piece: asset, scale, size, ...)
    materials: dict[str, int] = field(default_factory=dict)  #: slot -> material id
    parent: int | None = None  #: id of the object it stands on (None: floor, wall or ceiling)
    asset: str | None = None  #: catalog pieces: the asset ledger id of the model
    asset_sha256: str | None = None  #: catalog pieces: sha256 of the model's mesh.npz
    scale: tuple[float, float, float] | None = None  #: catalog pieces: (sx, sy, sz) scale of the model

    def __post_init__(self) -> None:
        self.position = tuple(self.position)
        _check(len(self.position) == 3, f"objects[{self.id}].position: expected [x, y, z]")
        if self.scale is not None:
            self.scale = tuple(self.scale)
            _check(len(self.scale) == 3, f"objects[{self.id}].scale: expected [sx, sy, sz]")

    @property
    def is_catalog(self) -> bool:
        """True for a catalog model (it names an asset)."""
        return self.asset is not None

    def to_dict(self) -> dict:
        """The spec's object record (catalog pieces add ``asset``, ``asset_sha256`` and ``scale``)."""
        d: dict[str, Any] = {"id": self.id, "category": self.category, "room": self.room,
                             "position": list(self.position), "yaw_deg": self.yaw_deg, "params": self.params,
                             "materials": self.materials, "parent": self.parent}
        if self.asset is not None:
            d["asset"] = self.asset
            d["asset_sha256"] = self.asset_sha256
            d["scale"] = None if self.scale is None else list(self.scale)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SceneObject":
        """Read an object record."""
        scale = d.get("scale")
        return cls(id=d["id"], category=d["category"], room=d["room"], position=tuple(d["position"]),
                   yaw_deg=d["yaw_deg"], params=d["params"], materials=d.get("materials", {}),
                   parent=d.get("parent"), asset=d.get("asset"), asset_sha256=d.get("asset_sha256"),
                   scale=None if scale is None else tuple(scale))


@dataclass
class FloorPlan:
    """What the floor planner draws: the building, its rooms and their openings."""

    building: Building  #: the shell
    rooms: list[Room]  #: rooms, ids 0..n-1 in order
    openings: list[Opening]  #: doors and portals first, then windows, ids in order

    def to_dict(self) -> dict:
        """``{"building", "rooms", "openings"}`` as spec records."""
        return {"building": self.building.to_dict(), "rooms": [r.to_dict() for r in self.rooms],
                "openings": [o.to_dict() for o in self.openings]}

    @classmethod
    def from_dict(cls, d: dict) -> "FloorPlan":
        """Read ``{"building", "rooms", "openings"}`` (e.g. of a SceneSpec's JSON)."""
        return cls(building=Building.from_dict(d["building"]), rooms=[Room.from_dict(r) for r in d["rooms"]],
                   openings=[Opening.from_dict(o) for o in d["openings"]])


@dataclass
class Material:
    """One entry of the spec's ``materials``: a procedural family with its drawn parameters, or a
    catalog model's material (family ``"asset"``); ``texture`` is null or an image record (photo,
    procedural or asset_image, docs/generator.md). Colours in ``params`` are linear Rec.709."""

    id: int  #: index in the spec's materials
    family: str  #: material family (vocabulary.MaterialFamily)
    params: dict[str, Any] = field(default_factory=dict)  #: the family's parameters (JSON values)
    texture: dict[str, Any] | None = None  #: image record, or None for the plain node graph

    def to_dict(self) -> dict:
        """The spec's material record."""
        return {"id": self.id, "family": self.family, "params": self.params, "texture": self.texture}

    @classmethod
    def from_dict(cls, d: dict) -> "Material":
        """Read a material record."""
        return cls(id=d["id"], family=d["family"], params=d.get("params", {}), texture=d.get("texture"))


@dataclass
class Light:
    """One light of the spec: a ceiling area light or a lamp's bulb (world frame, metres).

    ``power_w`` is the power Cycles' light emits (Blender watts); ``color`` linear Rec.709 with
    luminance 1 (None: white), ``temperature_k`` its colour temperature in kelvin.
    """

    kind: str  #: vocabulary.LightKind: "area", "point", "spot" or "sun"
    room: int  #: id of the room it lights
    position: tuple[float, float, float]  #: world metres
    direction: tuple[float, float, float]  #: unit vector it points along (world frame)
    size: tuple[float, float]  #: emitter size, metres (an area light's two sides)
    power_w: float  #: Blender watts
    temperature_k: float  #: colour temperature, kelvin
    color: tuple[float, float, float] | None  #: linear Rec.709 (luminance 1), None: white
    object: int | None = None  #: id of the lamp object it belongs to (None: a ceiling light)
    id: int = -1  #: index in the spec's lights (-1 until numbered)

    def __post_init__(self) -> None:
        self.position, self.direction, self.size = tuple(self.position), tuple(self.direction), tuple(self.size)
        if self.color is not None:
            self.color = tuple(self.color)
        _check(len(self.position) == 3, f"lights[{self.id}].position: expected [x, y, z]")

    def to_dict(self) -> dict:
        """The spec's light record."""
        return {"kind": self.kind, "room": self.room, "position": list(self.position),
                "direction": list(self.direction), "size": list(self.size), "power_w": self.power_w,
                "temperature_k": self.temperature_k, "color": None if self.color is None else list(self.color),
                "object": self.object, "id": self.id}

    @classmethod
    def from_dict(cls, d: dict) -> "Light":
        """Read a light record."""
        return cls(kind=d["kind"], room=d["room"], position=d["position"], direction=d["direction"],
                   size=d["size"], power_w=d["power_w"], temperature_k=d["temperature_k"], color=d.get("color"),
                   object=d.get("object"), id=d.get("id", -1))
