"""Blender node graphs for the material families of ``lenscope.generator.materials``.

``make_material(record, texture_root=None, *, files=None)`` turns one spec material record
``{"id", "family", "params", "texture"}`` into a ``bpy.types.Material``: a Principled BSDF fed by
procedural textures (noise, voronoi, wave, brick, checker), or by the image maps of a CC0 texture set
when the record names one, or by the packed maps of a procedural finish (``"kind": "procedural"``,
:mod:`lenscope.generator.procedural_textures`), or, for the catalog family ``asset``, by the model's
own image. Coordinates:
3D noise-like patterns use object coordinates (objects sit at the identity, so these are world metres,
seamless); 2D layouts (planks, tiles, wallpaper) and texture sets use the ``UVMap`` layer (procedural
faces: metres); catalog images use ``UVMap`` as it is (the model's 0..1 texture coordinates). Image
files are resolved and sha256-checked by :class:`lenscope.generator.blender.images.ImageFiles`.
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from lenscope.generator.blender.images import ASSETS, ImageFiles
from lenscope.generator.materials import ASSET_FAMILY, check_family
from lenscope.generator.procedural_textures import texture_record

#: Families drawn only as procedural image finishes (no node-only graph of their own).
IMAGE_ONLY = frozenset({"brick", "vinyl", "ceiling_panels", "wood_panel"})


class _G:
    """A small helper around one material's node tree (create, set, link)."""

    def __init__(self, mat: bpy.types.Material):
        self.nt = mat.node_tree
        self.nt.nodes.clear()
        self.out = self.nt.nodes.new("ShaderNodeOutputMaterial")
        self.bsdf = self.nt.nodes.new("ShaderNodeBsdfPrincipled")
        self.link(self.bsdf.outputs[0], self.out.inputs["Surface"])
        self._coords = None

    def node(self, kind: str, **inputs):
        n = self.nt.nodes.new(kind)
        for k, v in inputs.items():
            self.set(n.inputs[k], v)
        return n

    def link(self, a, b):
        self.nt.links.new(a, b)

    def set(self, socket, value):
        if hasattr(value, "is_output") or isinstance(value, bpy.types.NodeSocket):
            self.link(value, socket)
        elif isinstance(value, (list, tuple)) and len(value) == 3 and socket.type == "RGBA":
            socket.default_value = (*value, 1.0)
        else:
            socket.default_value = value

    def coords(self, space: str = "Object"):
        if self._coords is None:
            self._coords = self.node("ShaderNodeTexCoord")
        return self._coords.outputs[space]

    def uv(self):
        uvn = self.node("ShaderNodeUVMap")
        uvn.uv_map = "UVMap"
        return uvn.outputs[0]

    def mapping(self, vector, scale=(1.0, 1.0, 1.0), rotation=(0.0, 0.0, 0.0)):
        m = self.node("ShaderNodeMapping")
        self.link(vector, m.inputs["Vector"])
        m.inputs["Scale"].default_value = scale
        m.inputs["Rotation"].default_value = rotation
        return m.outputs[0]

    def noise(self, vector, scale, detail=4.0, distortion=0.0, roughness=0.5):
        n = self.node("ShaderNodeTexNoise", Scale=scale, Detail=detail, Distortion=distortion, Roughness=roughness)
        self.link(vector, n.inputs["Vector"])
        return n.outputs[0]

    def ramp(self, fac, c0, c1, p0=0.0, p1=1.0, constant=False):
        r = self.nt.nodes.new("ShaderNodeValToRGB")
        if constant:
            r.color_ramp.interpolation = "CONSTANT"
        e = r.color_ramp.elements
        e[0].position, e[0].color = p0, (*c0, 1.0)
        e[1].position, e[1].color = p1, (*c1, 1.0)
        self.link(fac, r.inputs[0])
        return r.outputs[0]

    def maprange(self, value, from_min, from_max, to_min, to_max):
        m = self.node("ShaderNodeMapRange")
        self.link(value, m.inputs[0])
        for i, v in zip(range(1, 5), (from_min, from_max, to_min, to_max)):
            m.inputs[i].default_value = v
        return m.outputs[0]

    def bump(self, height, strength, distance=0.01):
        b = self.node("ShaderNodeBump", Strength=float(strength), Distance=distance)
        self.link(height, b.inputs["Height"])
        self.link(b.outputs[0], self.bsdf.inputs["Normal"])

    def principled(self, **inputs):
        for k, v in inputs.items():
            self.set(self.bsdf.inputs[k], v)


def _dark(c, f):
    return [min(1.0, max(0.0, x * f)) for x in c]


# ----------------------------------------------------------------------------------------------
# per-family graphs: each takes (g, params) and wires the Principled BSDF
# ----------------------------------------------------------------------------------------------
def _plaster(g, p):
    n = g.noise(g.coords(), p["noise_scale"], detail=6.0)
    g.principled(**{"Base Color": g.ramp(n, _dark(p["base_color"], 0.94), p["base_color"], 0.3, 0.7),
                    "Roughness": p["roughness"]})
    g.bump(n, p["bump"] * 0.3, 0.002)


def _wood_grain(g, p, vector=None):
    vec = g.mapping(vector if vector is not None else g.coords(),
                    scale=(p["grain_scale"] / p["grain_stretch"], p["grain_scale"], p["grain_scale"]))
    # rings a few centimetres apart, warped by the wave's own noise
    w = g.node("ShaderNodeTexWave", Scale=10.0, Distortion=2.0 * p["distortion"], Detail=4.0,
               **{"Detail Scale": 1.5})
    w.wave_type, w.bands_direction = "RINGS", "X"
    g.link(vec, w.inputs["Vector"])
    return g.ramp(w.outputs[1], p["grain_color"], p["base_color"], 0.15, 0.85), w.outputs[1]


def _wood(g, p):
    col, fac = _wood_grain(g, p)
    g.principled(**{"Base Color": col, "Roughness": p["roughness"], "Coat Weight": p["coat"]})
    g.bump(fac, p["bump"] * 0.2, 0.001)


def _wood_painted(g, p):
    w = g.node("ShaderNodeTexWave", Scale=p["grain_scale"], Distortion=4.0, Detail=2.0)
    g.link(g.coords(), w.inputs["Vector"])
    g.principled(**{"Base Color": p["base_color"], "Roughness": p["roughness"]})
    g.bump(w.outputs[1], p["bump"], 0.001)


def _parquet(g, p):
    brick = g.node("ShaderNodeTexBrick", Color1=(1.0, 1.0, 1.0), Color2=(1.0 - p["variation"],) * 3,
                   Mortar=(0.0, 0.0, 0.0), Scale=1.0, **{"Mortar Size": p["gap_width"], "Brick Width": p["plank_length"],
                                                       "Row Height": p["plank_width"], "Bias": 0.0})
    brick.offset, brick.offset_frequency = p["offset"], 1
    g.link(g.uv(), brick.inputs["Vector"])
    # each plank gets its own piece of the grain: offset the coordinates by the plank's random shade
    shift = g.node("ShaderNodeVectorMath")
    shift.operation = "MULTIPLY_ADD"
    g.link(brick.outputs[0], shift.inputs[0])
    shift.inputs[1].default_value = (7.31, 3.17, 5.23)
    g.link(g.coords(), shift.inputs[2])
    col, _ = _wood_grain(g, p, shift.outputs[0])
    mul = g.node("ShaderNodeMix", **{"Factor": 1.0})
    mul.data_type, mul.blend_type = "RGBA", "MULTIPLY"
    g.link(col, mul.inputs[6])
    g.link(brick.outputs[0], mul.inputs[7])
    g.principled(**{"Base Color": mul.outputs[2], "Roughness": p["roughness"], "Coat Weight": p["coat"]})
    g.bump(brick.outputs[1], -0.5, 0.001)


def _tiles(g, p):
    s = p["tile_size"]
    brick = g.node("ShaderNodeTexBrick", Color1=p["base_color"], Color2=p["color2"], Mortar=p["grout_color"],
                   Scale=1.0, **{"Mortar Size": p["grout_width"], "Brick Width": s * p["aspect"],
                                 "Row Height": s, "Bias": 0.0, "Mortar Smooth": 0.1})
    brick.offset, brick.offset_frequency = p["offset"], 1
    g.link(g.uv(), brick.inputs["Vector"])
    g.principled(**{"Base Color": brick.outputs[0],
                    "Roughness": g.maprange(brick.outputs[1], 0.0, 1.0, p["roughness"], 0.9)})
    g.bump(brick.outputs[1], -0.6, 0.002)


def _marble(g, p):
    n = g.noise(g.coords(), p["vein_scale"], detail=8.0, distortion=1.5)
    w = g.node("ShaderNodeTexWave", Scale=p["vein_scale"] * 0.5, Distortion=12.0, Detail=6.0)
    w.wave_profile = "SIN"
    g.link(n.node.outputs[1], w.inputs["Vector"])
    sharp = p["vein_sharpness"]
    g.principled(**{"Base Color": g.ramp(w.outputs[1], p["vein_color"], p["base_color"], 0.0, 1.0 - 0.9 * sharp),
                    "Roughness": p["roughness"]})


def _concrete(g, p):
    n = g.noise(g.coords(), p["noise_scale"], detail=8.0, roughness=0.6)
    v = g.node("ShaderNodeTexVoronoi", Scale=p["noise_scale"] * 20.0)
    g.link(g.coords(), v.inputs["Vector"])
    g.principled(**{"Base Color": g.ramp(n, p["color2"], p["base_color"], 0.3, 0.7), "Roughness": p["roughness"]})
    g.bump(v.outputs[0], p["bump"] * 0.3, 0.002)


def _weave(g, p, scale):
    vec = g.coords()
    a = g.node("ShaderNodeTexWave", Scale=scale, Distortion=0.5)
    a.bands_direction = "X"
    b = g.node("ShaderNodeTexWave", Scale=scale, Distortion=0.5)
    b.bands_direction = "Y"
    g.link(vec, a.inputs["Vector"])
    g.link(vec, b.inputs["Vector"])
    m = g.node("ShaderNodeMath")
    m.operation = "MAXIMUM"
    g.link(a.outputs[1], m.inputs[0])
    g.link(b.outputs[1], m.inputs[1])
    return m.outputs[0]


def _fabric(g, p):
    w = _weave(g, p, p["weave_scale"])
    g.principled(**{"Base Color": g.ramp(w, _dark(p["base_color"], 0.8), p["base_color"]), "Roughness": p["roughness"],
                    "Sheen Weight": p["sheen"]})
    g.bump(w, p["bump"], 0.0005)


def _velvet(g, p):
    g.principled(**{"Base Color": p["base_color"], "Roughness": p["roughness"], "Sheen Weight": p["sheen"],
                    "Sheen Roughness": p["sheen_roughness"], "Sheen Tint": (1.0, 1.0, 1.0)})


def _leather(g, p):
    v = g.node("ShaderNodeTexVoronoi", Scale=p["grain_scale"])
    g.link(g.coords(), v.inputs["Vector"])
    g.principled(**{"Base Color": p["base_color"], "Roughness": p["roughness"], "Coat Weight": p["coat"]})
    g.bump(v.outputs[0], p["bump"], 0.0005)


def _carpet(g, p):
    n = g.noise(g.coords(), p["noise_scale"], detail=3.0)
    g.principled(**{"Base Color": g.ramp(n, p["color2"], p["base_color"], 0.3, 0.7), "Roughness": p["roughness"],
                    "Sheen Weight": p["sheen"]})
    g.bump(n, p["bump"], 0.001)


def _metal_brushed(g, p):
    vec = g.mapping(g.coords(), scale=(1.0, p["brush_scale"], p["brush_scale"]))
    n = g.noise(vec, 1.0, detail=2.0)
    g.principled(**{"Base Color": p["base_color"], "Metallic": 1.0, "Anisotropic": p["anisotropic"],
                    "Roughness": g.maprange(n, 0.0, 1.0, p["roughness"] * 0.8, p["roughness"] * 1.2)})


def _plain(g, p):
    inputs = {"Base Color": p["base_color"], "Roughness": p["roughness"], "Metallic": float(p.get("metallic", 0.0))}
    if "coat" in p:
        inputs["Coat Weight"] = p["coat"]
    if "subsurface" in p:
        inputs["Subsurface Weight"] = p["subsurface"]
    g.principled(**inputs)
    if p.get("bump", 0.0) > 0.0:
        g.bump(g.noise(g.coords(), 60.0, detail=2.0), p["bump"], 0.0005)


def _paper(g, p):
    n = g.noise(g.coords(), p["noise_scale"], detail=2.0)
    g.principled(**{"Base Color": g.ramp(n, _dark(p["base_color"], 0.95), p["base_color"]), "Roughness": p["roughness"]})


def _plant_leaf(g, p):
    n = g.noise(g.coords(), p["vein_scale"], detail=3.0)
    g.principled(**{"Base Color": g.ramp(n, p["color2"], p["base_color"], 0.3, 0.7), "Roughness": p["roughness"],
                    "Subsurface Weight": p["subsurface"]})


def _glass(g, p):
    """Window glass: refractive for camera and glossy rays; shadow and diffuse rays pass straight
    through (tinted), so sun and sky light reach the room without caustics."""
    g.principled(**{"Base Color": p["base_color"], "Roughness": p["roughness"], "IOR": p["ior"],
                    "Transmission Weight": p["transmission"]})
    lp = g.node("ShaderNodeLightPath")
    fac = g.node("ShaderNodeMath")
    fac.operation = "MAXIMUM"
    g.link(lp.outputs["Is Shadow Ray"], fac.inputs[0])
    g.link(lp.outputs["Is Diffuse Ray"], fac.inputs[1])
    clear = g.node("ShaderNodeBsdfTransparent", Color=p["base_color"])
    mix = g.node("ShaderNodeMixShader")
    g.link(fac.outputs[0], mix.inputs[0])
    g.link(g.bsdf.outputs[0], mix.inputs[1])
    g.link(clear.outputs[0], mix.inputs[2])
    g.link(mix.outputs[0], g.out.inputs["Surface"])


def _wallpaper(g, p):
    uv = g.uv()
    kind, s = p["pattern"], p["pattern_scale"]
    if kind == "stripes":
        w = g.node("ShaderNodeTexWave", Scale=s, Distortion=0.0)
        w.bands_direction = "X"
        g.link(uv, w.inputs["Vector"])
        fac = w.outputs[1]
    elif kind == "checker":
        c = g.node("ShaderNodeTexChecker", Scale=s)
        g.link(uv, c.inputs["Vector"])
        fac = c.outputs[1]
    elif kind == "dots":
        v = g.node("ShaderNodeTexVoronoi", Scale=s, Randomness=0.0)
        g.link(uv, v.inputs["Vector"])
        fac = g.maprange(v.outputs[0], 0.2, 0.25, 1.0, 0.0)
    elif kind == "damask":
        n = g.noise(uv, s * 0.5, detail=2.0, distortion=2.0)
        v = g.node("ShaderNodeTexVoronoi", Scale=s)
        v.feature = "DISTANCE_TO_EDGE"
        g.link(n.node.outputs[1], v.inputs["Vector"])
        fac = g.maprange(v.outputs[0], 0.0, 0.08, 1.0, 0.0)
    else:
        fac = g.noise(uv, s, detail=3.0)
    c = p["contrast"]
    g.principled(**{"Base Color": g.ramp(fac, p["base_color"], [a + (b - a) * c for a, b in zip(p["base_color"], p["color2"])]),
                    "Roughness": p["roughness"]})


def _screen(g, p):
    g.principled(**{"Base Color": p["base_color"], "Roughness": p["roughness"], "Emission Color": p["emission_color"],
                    "Emission Strength": p["emission_strength"]})


def _emission(g, p):
    g.nt.nodes.remove(g.bsdf)
    e = g.node("ShaderNodeEmission", Color=p["color"], Strength=p["strength"])
    g.link(e.outputs[0], g.out.inputs["Surface"])


GRAPHS = {
    "painted_plaster": _plaster, "wood_oak": _wood, "wood_walnut": _wood, "wood_painted": _wood_painted,
    "parquet": _parquet, "tiles": _tiles, "marble": _marble, "concrete": _concrete, "fabric": _fabric,
    "velvet": _velvet, "leather": _leather, "carpet": _carpet, "metal_brushed": _metal_brushed,
    "metal_chrome": _plain, "metal_painted": _plain, "plastic": _plain, "glass": _glass, "ceramic": _plain,
    "wallpaper": _wallpaper, "rubber": _plain, "paper": _paper, "plant_leaf": _plant_leaf, "screen": _screen,
    "emission": _emission,
}


def _image(g, files: ImageFiles, rel: str, colour: bool, vector, root: str | None = None, sha256: str | None = None):
    n = g.node("ShaderNodeTexImage")
    n.image = files.load(rel, root, sha256, colour_space="sRGB" if colour else "Non-Color")
    g.link(vector, n.inputs["Vector"])
    return n


def _textured(g, p, tex: dict, files: ImageFiles):
    """Image-texture graph of a CC0 set: UV in metres scaled to one repeat per ``scale_m``."""
    s = 1.0 / float(tex.get("scale_m", 1.0))
    vec = g.mapping(g.uv(), scale=(s, s, 1.0), rotation=(0.0, 0.0, math.radians(tex.get("rotation_deg", 0.0))))
    maps, root = tex["maps"], tex.get("root")
    col = _image(g, files, maps["color"], True, vec, root)
    inputs = {"Base Color": col.outputs[0], "Roughness": p.get("roughness", 0.5),
              "Metallic": float(p.get("metallic", 0.0))}
    if "roughness" in maps:
        inputs["Roughness"] = _image(g, files, maps["roughness"], False, vec, root).outputs[0]
    if "metalness" in maps:
        inputs["Metallic"] = _image(g, files, maps["metalness"], False, vec, root).outputs[0]
    g.principled(**inputs)
    if "normal" in maps:
        nm = g.node("ShaderNodeNormalMap", Strength=1.0)
        nm.uv_map = "UVMap"
        g.link(_image(g, files, maps["normal"], False, vec, root).outputs[0], nm.inputs["Color"])
        g.link(nm.outputs[0], g.bsdf.inputs["Normal"])


def _procedural_textured(g, p, tex: dict, files: ImageFiles):
    """A procedural finish's packed maps (colour, roughness, OpenGL normal) on ``UVMap`` in metres,
    one repeat per ``scale_m``, turned by ``rotation_deg`` about the face normal."""
    images = files.procedural(tex)
    s = 1.0 / float(tex["scale_m"])
    vec = g.mapping(g.uv(), scale=(s, s, 1.0), rotation=(0.0, 0.0, math.radians(tex.get("rotation_deg", 0.0))))
    nodes = {}
    for name in ("color", "roughness", "normal"):
        n = g.node("ShaderNodeTexImage")
        n.image = images[name]
        n.interpolation = "Linear"
        g.link(vec, n.inputs["Vector"])
        nodes[name] = n
    g.principled(**{"Base Color": nodes["color"].outputs[0], "Roughness": nodes["roughness"].outputs[0],
                    "Metallic": 0.0})
    nm = g.node("ShaderNodeNormalMap", Strength=1.0)
    nm.uv_map = "UVMap"
    g.link(nodes["normal"].outputs[0], nm.inputs["Color"])
    g.link(nm.outputs[0], g.bsdf.inputs["Normal"])
    if "sheen" in p:  # carpet pile
        g.principled(**{"Sheen Weight": p["sheen"]})
    if "coat" in p:  # lacquered wood
        g.principled(**{"Coat Weight": p["coat"]})


def _asset(g, p, colour=None):
    """A catalog model's material: its image (``colour``, a socket) or its base colour; see-through
    when ``opacity`` < 1.

    The image replaces the MTL colour (Sweet Home 3D shows ``map_Kd`` unmodulated) and its alpha is
    not used: cut-outs would let renders see through faces that the ray-cast depth counts as solid.
    """
    base = colour if colour is not None else p["base_color"]
    opacity = float(p.get("opacity", 1.0))
    if opacity >= 1.0:
        g.principled(**{"Base Color": base, "Roughness": p["roughness"]})
        return
    # glass-like: a clear refracting surface shown with weight ``opacity``, the rest passes straight
    # through (alpha); shadow and diffuse rays pass tinted, like window glass, so no caustic noise
    g.principled(**{"Base Color": base, "Roughness": min(float(p["roughness"]), 0.05), "IOR": 1.45,
                    "Transmission Weight": 1.0})
    clear = g.node("ShaderNodeBsdfTransparent", Color=(1.0, 1.0, 1.0))
    alpha = g.node("ShaderNodeMixShader", Fac=1.0 - opacity)
    g.link(g.bsdf.outputs[0], alpha.inputs[1])
    g.link(clear.outputs[0], alpha.inputs[2])
    tint = [1.0 - opacity + opacity * c for c in p["base_color"]]
    shadow = g.node("ShaderNodeBsdfTransparent", Color=tint)
    lp = g.node("ShaderNodeLightPath")
    fac = g.node("ShaderNodeMath")
    fac.operation = "MAXIMUM"
    g.link(lp.outputs["Is Shadow Ray"], fac.inputs[0])
    g.link(lp.outputs["Is Diffuse Ray"], fac.inputs[1])
    mix = g.node("ShaderNodeMixShader")
    g.link(fac.outputs[0], mix.inputs[0])
    g.link(alpha.outputs[0], mix.inputs[1])
    g.link(shadow.outputs[0], mix.inputs[2])
    g.link(mix.outputs[0], g.out.inputs["Surface"])


def _asset_image(g, p, tex: dict, files: ImageFiles):
    """A catalog image (sRGB) on the model's texture coordinates (``UVMap``, unitless 0..1, repeating)."""
    n = _image(g, files, tex["path"], True, g.uv(), ASSETS, tex.get("sha256"))
    _asset(g, p, n.outputs["Color"])


GRAPHS[ASSET_FAMILY] = _asset


def make_material(record: dict, texture_root: str | None = None, *, files: ImageFiles | None = None) -> bpy.types.Material:
    """Create the Blender material of one spec material record; named ``mat<id>_<family>``.

    ``files`` resolves and checks image files (default: ``texture_root`` for texture sets, the
    default asset library for catalog images); without a texture root, texture sets of a CC0
    texture library fall back to the procedural graph.
    """
    family = check_family(record["family"])
    files = files if files is not None else ImageFiles(texture_root)
    mat = bpy.data.materials.new(f"mat{int(record['id'])}_{family}")
    mat.use_nodes = True
    g = _G(mat)
    tex = record.get("texture")
    if tex is None and family in IMAGE_ONLY:  # a finish family outside a floor/wall/ceiling slot
        tex = texture_record(family, record["params"], np.random.default_rng(int(record["id"])), size=256)
    if family == ASSET_FAMILY and tex:
        _asset_image(g, record["params"], tex, files)
    elif tex and tex.get("kind") == "procedural":
        _procedural_textured(g, record["params"], tex, files)
    elif tex and (files.texture_root is not None or tex.get("root") == ASSETS):
        _textured(g, record["params"], tex, files)
    else:
        GRAPHS[family](g, record["params"])
    mat.use_fake_user = True  # saved even when no face uses it: the .blend holds every spec material
    mat["lenscope_family"] = family
    mat["lenscope_id"] = int(record["id"])
    bc = record["params"].get("base_color", record["params"].get("color", [0.8, 0.8, 0.8]))
    mat.diffuse_color = (*bc[:3], 1.0)  # viewport colour
    return mat
