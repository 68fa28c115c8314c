"""Lenscope inside Blender: a sidebar panel over the generator and the shard writer.

This package is both the Blender extension (its root in the zip that ``make addon`` builds) and
``lenscope.blender_addon`` in the Python package. Blender modules are imported inside ``register``
so that importing the package (for example to build the zip) does not need bpy.
"""

from __future__ import annotations

_registered: list = []


def _classes() -> list:
    from . import operators, overlay, panel, preferences

    return [*preferences.CLASSES, *operators.CLASSES, *panel.CLASSES, *overlay.CLASSES]


def register() -> None:
    """Register the properties, operators, panel and overlay (idempotent)."""
    import bpy

    from . import overlay, properties

    if _registered:
        return
    properties.register()
    try:
        for cls in _classes():
            bpy.utils.register_class(cls)
            _registered.append(cls)
        overlay.enable()
    except Exception:
        unregister()  # leave nothing half-registered
        raise


def unregister() -> None:
    """Unregister everything :func:`register` added (idempotent)."""
    import bpy

    from . import overlay, properties

    overlay.disable()
    while _registered:
        bpy.utils.unregister_class(_registered.pop())
    properties.unregister()
