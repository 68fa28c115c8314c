"""Semantic classes of scene surfaces: the NYU-40 classes plus a few architectural and prop classes.

``face_semantic`` in ``mesh.npz`` stores the class id (int16). Furniture types name their class with
``FurnitureType.semantic`` (a name or an alias below); architecture uses ``wall``, ``floor``,
``ceiling``, ``door``, ``window``, ``skirting``, ``frame``.
"""

from __future__ import annotations

#: id -> class name (0 is unlabelled; 1-40 follow NYU-Depth-v2's 40-class mapping).
CLASSES: tuple[str, ...] = (
    "unlabelled", "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door", "window",
    "bookshelf", "picture", "counter", "blinds", "desk", "shelves", "curtain", "dresser", "pillow",
    "mirror", "floor_mat", "clothes", "ceiling", "books", "refrigerator", "television", "paper",
    "towel", "shower_curtain", "box", "whiteboard", "person", "night_stand", "toilet", "sink", "lamp",
    "bathtub", "bag", "otherstructure", "otherfurniture", "otherprop",
    # 41+: classes the generator adds
    "skirting", "frame", "plant", "monitor", "appliance", "glass", "shower",
)

#: Other spellings accepted by :func:`semantic_id`.
ALIASES: dict[str, str] = {
    "nightstand": "night_stand", "tv": "television", "fridge": "refrigerator", "rug": "floor_mat",
    "carpet": "floor_mat", "mat": "floor_mat", "bookcase": "bookshelf", "shelf": "shelves",
    "wardrobe": "cabinet", "cupboard": "cabinet", "sideboard": "cabinet", "armchair": "chair",
    "stool": "chair", "couch": "sofa", "painting": "picture", "picture_frame": "picture",
    "book": "books", "bath": "bathtub", "tub": "bathtub", "screen": "monitor", "light": "lamp",
    "door_frame": "frame", "window_frame": "frame", "curtains": "curtain", "vase": "otherprop",
    "oven": "appliance", "stove": "appliance", "microwave": "appliance", "washing_machine": "appliance",
    "counter_top": "counter", "decor": "otherprop", "decoration": "otherprop", "board": "whiteboard",
    "shower_cabin": "shower", "kitchen_counter": "counter", "other": "otherprop",
}

_IDS: dict[str, int] = {name: i for i, name in enumerate(CLASSES)}


def semantic_id(name: str) -> int:
    """Class id of ``name`` (a class of :data:`CLASSES` or an alias); ValueError if unknown."""
    key = ALIASES.get(name, name)
    if key not in _IDS:
        raise ValueError(f"semantic: unknown class {name!r} (one of {', '.join(CLASSES)})")
    return _IDS[key]
