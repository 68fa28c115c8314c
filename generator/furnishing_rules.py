"""What each room type holds: its essential pieces, their companion groups, the categories that may
repeat or stand in front of a window, and the check that a room type's largest room can hold its
first essential piece.
"""

from __future__ import annotations

import numpy as np

from lenscope.errors import UserError

from .config import SceneConfig
from .meshes import furniture_size

#: Essential pieces per room type (the first existing name of each alternative list), in order.
ESSENTIALS: dict[str, list[tuple[str, ...]]] = {
    "living_room": [("sofa",), ("coffee_table",), ("tv_stand", "tv_cabinet"), ("armchair",), ("bookshelf", "shelf")],
    "kitchen": [("kitchen_counter", "counter"), ("fridge", "refrigerator"), ("dining_table",), ("sideboard",)],
    "bedroom": [("bed",), ("wardrobe",), ("dresser",)],
    "bathroom": [("bathtub", "shower"), ("toilet",), ("sink", "washbasin", "vanity"), ("towel_rail",)],
    "office": [("office_desk", "desk"), ("bookshelf", "shelf"), ("office_cabinet", "filing_cabinet", "cabinet"),
               ("armchair",)],
    "corridor": [("shoe_cabinet", "sideboard", "cabinet"), ("coat_rack",), ("wardrobe",), ("bookshelf", "office_cabinet"),
                 ("plant",), ("whiteboard", "picture_frame")],
    "meeting_room": [("meeting_table",), ("whiteboard",), ("sideboard", "cabinet"), ("office_cabinet",)],
    "open_office": [("desk",), ("office_cabinet",), ("whiteboard",), ("bookshelf",), ("plant",)],
    "lobby": [("reception_desk",), ("sofa",), ("armchair",), ("coffee_table",), ("plant",), ("office_cabinet",),
              ("sideboard",)],
    "wc": [("toilet",), ("sink", "washbasin"), ("towel_rail",)],
}
#: categories of homes only: an office floor's rooms never draw them
HOME_ONLY = frozenset({"shoe_cabinet"})
#: the essentials of an office floor's rooms, where they differ from a home's
OFFICE_ESSENTIALS: dict[str, list[tuple[str, ...]]] = {
    "corridor": [("office_cabinet", "sideboard"), ("locker",), ("bookshelf",), ("plant",),
                 ("whiteboard", "picture_frame")],
}

#: Companion pieces placed with an anchor: anchor -> [(companion alternatives, arrangement)].
GROUPS: dict[str, list[tuple[tuple[str, ...], str]]] = {
    "bed": [(("nightstand",), "beside")],
    "dining_table": [(("dining_chair", "chair"), "around")],
    "meeting_table": [(("office_chair", "chair"), "around")],
    "desk": [(("office_chair", "chair"), "front")],
    "office_desk": [(("office_chair", "chair"), "front")],
    "reception_desk": [(("office_chair", "chair"), "front")],
    "sofa": [(("coffee_table",), "front"), (("tv",), "facing")],
}


#: Categories that may stand in front of a window (kitchen windows sit above the worktop).
UNDER_WINDOWS = frozenset({"kitchen_counter"})

#: On-surface categories that keep their host's orientation (a TV faces the room like its stand).
FRONT_FACING = frozenset({"tv"})
#: Pieces a screen may stand on.
SCREEN_HOSTS = frozenset({"tv_stand", "sideboard", "office_cabinet"})

#: Categories a room may hold more than one of (beyond groups); others appear at most once.
MULTIPLE = frozenset({"chair", "stool", "plant", "bookshelf", "office_cabinet", "floor_lamp", "armchair",
                      "sideboard", "wall_shelf", "picture_frame", "vase", "book_stack", "rug", "desk", "wardrobe", "locker"})


def placement_of(t, params: dict | None = None) -> str:
    """Placement of a furniture instance (``placement_for`` of the category when it has variants)."""
    if params is not None and hasattr(t, "placement_for"):
        return t.placement_for(params)
    return t.placement


def first_existing(alts: tuple[str, ...], registry: dict, room_type: str, *, any_room: bool = False) -> str | None:
    """The first of ``alts`` that the registry has (for ``room_type`` unless ``any_room``), else None."""
    for name in alts:
        t = registry.get(name)
        if t is not None and (any_room or room_type in t.rooms):
            return name
    return None


def check_satisfiable(config: SceneConfig, registry: dict) -> None:
    """Raise UserError when a room type's largest allowed room cannot hold its essential furniture."""
    rng = np.random.Generator(np.random.PCG64(0))  # fixed: this is a check, not a draw of the scene
    for rtype in config.room_types:
        lo, hi, amin, amax = map(float, config.room_sizes[rtype])
        usable = hi - 0.1
        short = min(hi, amax / hi if hi > 0 else hi) - 0.1
        for alts in ESSENTIALS.get(rtype, [])[:1]:
            cat = first_existing(alts, registry, rtype)
            if cat is None:
                continue
            t = registry[cat]
            best = None
            for _ in range(8):
                sx, sy, _sz = furniture_size(registry, cat, t.sample_params(rng, room_type=rtype))
                a, b = sorted((sx, sy))
                best = (a, b) if best is None or b < best[1] else best
            a, b = best
            if b > usable or a > short or a * b > amax * 0.6:
                raise UserError(f"room_sizes.{rtype}: rooms of at most {hi} m x {short + 0.1:.2f} m are too small "
                                f"for a {cat} of {b:.2f} m x {a:.2f} m")
