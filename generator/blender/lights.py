"""Lights and the world (sky + sun) of a SceneSpec, as Blender objects.

Spec lights (world frame, metres, watts): ``area`` (rectangle ``size`` [sx, sy], emits along
``direction``), ``point`` (radius ``size[0] / 2``), ``spot`` (cone along ``direction``, optional
``spot_angle_deg``), ``sun`` (strength ``power_w`` in W/m^2, shining along ``direction``). Colours are the
spec's blackbody RGB (luminance 1). The world is Blender's Nishita sky (single scattering) from
``spec["environment"]``, without its own sun disc: the sun is a Sun lamp so that it is counted once.
When the environment has an ``hdri`` record, that CC0 HDRI replaces the sky as the world (what the
windows show and the ambient light), turned by ``rotation_deg`` about +Z, its photographed sun
clamped at ``clamp`` (the Sun lamp still gives the direct beam, along the sky's sun direction).
"""

from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Vector

from lenscope.generator.blender.images import ASSETS, ImageFiles
from lenscope.generator.materials import blackbody_rgb


def _aim(obj: bpy.types.Object, direction) -> None:
    """Rotate ``obj`` so that its local -Z (Blender's light axis) points along ``direction``."""
    d = Vector([float(x) for x in direction])
    if d.length < 1e-9:
        d = Vector((0.0, 0.0, -1.0))
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = (-d.normalized()).to_track_quat("Z", "Y")


def make_light(rec: dict, collection: bpy.types.Collection) -> bpy.types.Object:
    """One spec light record -> a Blender light object named ``light<id>_<kind>``."""
    kind = rec["kind"]
    btype = {"area": "AREA", "point": "POINT", "spot": "SPOT", "sun": "SUN"}.get(kind)
    if btype is None:
        raise ValueError(f"light {rec.get('id')}: unknown kind {kind!r}")
    name = f"light{int(rec['id'])}_{kind}"
    data = bpy.data.lights.new(name, btype)
    color = rec.get("color") or blackbody_rgb(float(rec.get("temperature_k", 3000.0)))
    # Blender light colours are multiplied with energy; keep luminance 1 (>1 components are fine).
    data.color = [float(c) for c in color]
    data.energy = float(rec["power_w"])
    size = rec.get("size") or [0.1, 0.1]
    if btype == "AREA":
        data.shape = "RECTANGLE"
        data.size, data.size_y = float(size[0]), float(size[1] if len(size) > 1 else size[0])
    elif btype in ("POINT", "SPOT"):
        data.shadow_soft_size = float(size[0]) / 2.0
        if btype == "SPOT":
            data.spot_size = math.radians(float(rec.get("spot_angle_deg", 90.0)))
            data.spot_blend = 0.3
    else:
        data.angle = math.radians(0.53)
    obj = bpy.data.objects.new(name, data)
    obj.location = [float(x) for x in rec.get("position", [0.0, 0.0, 0.0])]
    _aim(obj, rec.get("direction", [0.0, 0.0, -1.0]))
    obj["lenscope_light_id"] = int(rec["id"])
    collection.objects.link(obj)
    return obj


def sun_direction(env: dict) -> np.ndarray:
    """Unit vector from the scene towards the sun (world frame): azimuth from +X towards +Y, elevation up."""
    el = math.radians(float(env.get("sun_elevation_deg", 45.0)))
    az = math.radians(float(env.get("sun_azimuth_deg", 0.0)))
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _sky(nt, env: dict):
    """Nishita sky node of ``env``, its sun at the spec's elevation and azimuth."""
    sky = nt.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "SINGLE_SCATTERING"
    sky.sun_disc = False
    sky.sun_elevation = math.radians(float(env.get("sun_elevation_deg", 45.0)))
    # Blender's sky puts its sun at azimuth 90 deg - sun_rotation (from +X towards +Y), measured in
    # world-only renders; tests/generator/test_blender_assets.py checks it against the Sun lamp
    sky.sun_rotation = math.radians(90.0 - float(env.get("sun_azimuth_deg", 0.0)))
    sky.air_density = float(env.get("air", 1.0))
    sky.aerosol_density = float(env.get("dust", 1.0))
    return sky.outputs[0]


def _hdri(nt, rec: dict, files: ImageFiles):
    """Environment-texture chain of an HDRI record: rotated about +Z, clamped per channel."""
    coords = nt.nodes.new("ShaderNodeTexCoord")
    turn = nt.nodes.new("ShaderNodeMapping")
    # the mapping rotates the lookup direction, so the image turns the other way
    turn.inputs["Rotation"].default_value = (0.0, 0.0, -math.radians(float(rec.get("rotation_deg", 0.0))))
    nt.links.new(coords.outputs["Generated"], turn.inputs["Vector"])
    tex = nt.nodes.new("ShaderNodeTexEnvironment")
    tex.image = files.load(rec["path"], ASSETS, rec.get("sha256"), colour_space="Linear Rec.709")
    tex.projection = "EQUIRECTANGULAR"
    nt.links.new(turn.outputs[0], tex.inputs["Vector"])
    cap = nt.nodes.new("ShaderNodeVectorMath")
    cap.operation = "MINIMUM"
    c = float(rec.get("clamp", 1e6))
    cap.inputs[1].default_value = (c, c, c)
    nt.links.new(tex.outputs["Color"], cap.inputs[0])
    return cap.outputs[0]


def make_world(scene: bpy.types.Scene, env: dict | None, collection: bpy.types.Collection, *,
               files: ImageFiles | None = None) -> None:
    """The world of ``spec["environment"]`` (the sky, or its HDRI) plus a Sun lamp.

    ``files`` resolves the HDRI's file (default: the default asset library).
    """
    env = env or {}
    world = bpy.data.worlds.new("LenscopeWorld")
    world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    hdri = env.get("hdri")
    if hdri:
        nt.links.new(_hdri(nt, hdri, files if files is not None else ImageFiles()), bg.inputs["Color"])
        bg.inputs["Strength"].default_value = float(hdri["strength"])
        world["lenscope_hdri"] = str(hdri["asset"])
    elif env.get("kind", "sky") == "sky":
        nt.links.new(_sky(nt, env), bg.inputs["Color"])
        bg.inputs["Strength"].default_value = float(env.get("sky_strength", 1.0))
    else:
        bg.inputs["Color"].default_value = (*[float(c) for c in env.get("color", [0.5, 0.6, 0.8])], 1.0)
        bg.inputs["Strength"].default_value = float(env.get("sky_strength", 1.0))
    nt.links.new(bg.outputs[0], out.inputs["Surface"])
    scene.world = world
    strength = float(env.get("sun_strength", 0.0))
    if strength > 0.0:
        d = sun_direction(env)
        make_light({"id": -1, "kind": "sun", "power_w": strength, "direction": (-d).tolist(),
                    "color": blackbody_rgb(5500.0), "position": (d * 50.0).tolist()}, collection).name = "sun"
