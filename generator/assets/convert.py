"""Convert one catalog model (OBJ + MTL + textures) into the library's ``mesh.npz`` and texture files.

Sweet Home 3D's OBJs are Y up, front towards +Z, in arbitrary units; the catalog gives the size the
piece must have. The conversion applies the catalog's ``modelRotation``, turns the model into
Lenscope's furniture frame (origin at the footprint centre on the floor, +Y front, +Z up, metres:
``(x, y, z) -> (-x, z, y)``, a proper rotation) and scales each axis so that the bounding box is
exactly the catalog's width x depth x height, as Sweet Home 3D does when it places the piece.

``mesh.npz`` (a deflated zip with fixed timestamps, so the same model gives the same bytes) holds, per
material group ``i`` (groups sorted by material name): ``g{i:03d}_vertices (V,3) float32``,
``g{i:03d}_faces (F,3) int32`` (indices into that group's vertices), ``g{i:03d}_uvs (V,2) float32``
(only when the OBJ has texture coordinates for the group); and ``materials`` (canonical JSON: a
list, one dict per group, see :class:`Material`), ``footprint (K,2) float32`` (the convex hull of
the vertices in XY, counter-clockwise), ``bounds (2,3) float32`` (min and max corner).
"""

from __future__ import annotations

import io
import logging
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import PurePosixPath

import numpy as np

from lenscope.atomic import dumps_json
from lenscope.errors import IntegrityError

from .sh3f_catalog import CatalogModel

#: bump when the bytes of converted files change for the same source
CONVERTER_VERSION = 1
MESH_FILE = "mesh.npz"
_ZIP_TIME = (2024, 1, 1, 0, 0, 0)
#: Sweet Home 3D model frame (Y up, +Z front) -> furniture frame (Z up, +Y front)
_SH3D_TO_LOCAL = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
_TEXTURE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".gif", ".tga")


@dataclass(frozen=True)
class Material:
    """One OBJ material as the MTL file states it (colours in [0, 1])."""

    name: str  #: the MTL ``newmtl`` name ("default" for faces without one)
    diffuse: tuple[float, float, float]  #: ``Kd``
    texture: str | None  #: file name of the ``map_Kd`` image beside ``mesh.npz``; None if none or missing
    texture_mean: tuple[float, float, float] | None  #: mean RGB of that image (8-bit values / 255)
    opacity: float  #: ``d`` (or ``1 - Tr``); below 1 for glass and other transparent materials

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Conversion:
    """The converted files of one model and what the conversion measured."""

    files: dict[str, bytes]  #: file name (relative to the model's folder) -> bytes
    scale: tuple[float, float, float]  #: per-axis factor from rotated OBJ units to metres (x, y, z)
    anisotropy: float  #: max(scale) / min(scale) - 1: how far the catalog's size is from a uniform scale
    size_error_m: float  #: largest |bounds size - catalog size| after the float32 cast, metres
    triangles: int  #: triangle count over all groups
    warnings: tuple[str, ...]  #: missing textures and other non-fatal problems


def parse_mtl(text: str) -> dict[str, dict]:
    """The materials of an MTL file: name -> {"Kd": [r, g, b], "map_Kd": str | None, "d": float}."""
    out: dict[str, dict] = {}
    cur: dict | None = None
    for line in text.splitlines():
        parts = line.strip().split(None, 1)
        if not parts or parts[0].startswith("#"):
            continue
        key, rest = parts[0], (parts[1].strip() if len(parts) > 1 else "")
        if key == "newmtl":
            cur = out.setdefault(rest, {"Kd": [0.8, 0.8, 0.8], "map_Kd": None, "d": 1.0})
        elif cur is None:
            continue
        elif key == "Kd":
            cur["Kd"] = [float(v) for v in rest.split()[:3]]
        elif key == "map_Kd":
            cur["map_Kd"] = _map_file(rest)
        elif key == "d":
            cur["d"] = float(rest.split()[0])
        elif key == "Tr":
            cur["d"] = 1.0 - float(rest.split()[0])
    return out


def _map_file(rest: str) -> str:
    """The file name of a ``map_Kd`` statement (options such as ``-s 1 1 1`` dropped, any directory
    removed: the catalog's textures lie beside the OBJ even where the MTL names a Windows path)."""
    words = rest.split()
    i = 0
    while i < len(words) and words[i].startswith("-"):
        i += 1 + {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
                  "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1}.get(words[i], 0)
    name = " ".join(words[i:]) or rest
    return name.replace("\\", "/").rsplit("/", 1)[-1]


def convert_model(model: CatalogModel, read: Callable[[str], bytes], names: list[str]) -> Conversion:
    """Convert ``model``; ``read(zip_name) -> bytes`` reads the catalog, ``names`` lists its members.

    Raises IntegrityError when the OBJ is missing, unreadable or has no triangles.
    """
    folder = model.folder
    local = {n[len(folder):]: n for n in names if n.startswith(folder) and "/" not in n[len(folder):]}
    obj_name = PurePosixPath(model.model).name
    if obj_name not in local:
        raise IntegrityError(f"{model.model}: not in the catalog")
    mtl = _read_mtls(read(local[obj_name]), local, read)
    groups = _load_groups(read(local[obj_name]), local, read, mtl)
    if not groups:
        raise IntegrityError(f"{model.model}: no triangles")
    rotation = _SH3D_TO_LOCAL @ _model_rotation(model)
    for g in groups:
        g["vertices"] = g["vertices"] @ rotation.T
    lo = np.min([g["vertices"].min(axis=0) for g in groups], axis=0)
    hi = np.max([g["vertices"].max(axis=0) for g in groups], axis=0)
    size = np.asarray(model.size_m, dtype=np.float64)
    extent = np.where(hi - lo > 0, hi - lo, 1.0)
    scale = np.where(hi - lo > 0, size / extent, 1.0)
    offset = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    for g in groups:
        g["vertices"] = ((g["vertices"] - offset) * scale).astype(np.float32)
    all_v = np.concatenate([g["vertices"] for g in groups])
    bounds = np.stack([all_v.min(axis=0), all_v.max(axis=0)]).astype(np.float32)
    footprint = convex_hull_2d(all_v[:, :2].astype(np.float64)).astype(np.float32)

    files: dict[str, bytes] = {}
    warns: list[str] = []
    materials = []
    for g in groups:
        mat, texture_file, warn = _material(g["material"], mtl, local, read)
        materials.append(mat)
        warns += warn
        if texture_file is not None:
            files[texture_file] = read(local[texture_file])
    arrays: dict[str, np.ndarray] = {}
    for i, g in enumerate(groups):
        arrays[f"g{i:03d}_vertices"] = g["vertices"]
        arrays[f"g{i:03d}_faces"] = g["faces"]
        if g["uvs"] is not None:
            arrays[f"g{i:03d}_uvs"] = g["uvs"]
    arrays["materials"] = np.array(dumps_json([m.to_dict() for m in materials]))
    arrays["footprint"] = footprint
    arrays["bounds"] = bounds
    files[MESH_FILE] = npz_bytes(arrays)
    nonzero = scale[hi - lo > 0]
    return Conversion(
        files=files,
        scale=tuple(float(s) for s in scale),
        anisotropy=float(nonzero.max() / nonzero.min() - 1.0) if len(nonzero) else 0.0,
        size_error_m=float(np.abs((bounds[1].astype(np.float64) - bounds[0]) - size).max()),
        triangles=int(sum(len(g["faces"]) for g in groups)),
        warnings=tuple(warns),
    )


def _model_rotation(model: CatalogModel) -> np.ndarray:
    if model.model_rotation is None:
        return np.eye(3)
    if len(model.model_rotation) != 9:
        raise IntegrityError(f"{model.model}: modelRotation needs 9 numbers")
    return np.asarray(model.model_rotation, dtype=np.float64).reshape(3, 3)


def _read_mtls(obj: bytes, local: dict[str, str], read: Callable[[str], bytes]) -> dict[str, dict]:
    mtl: dict[str, dict] = {}
    for line in obj.decode("utf-8", errors="replace").splitlines():
        if line.startswith("mtllib"):
            for name in line.split(None, 1)[1:]:
                file = name.strip().replace("\\", "/").rsplit("/", 1)[-1]
                if file in local:
                    mtl.update(parse_mtl(read(local[file]).decode("utf-8", errors="replace")))
    return mtl


def _load_groups(obj: bytes, local: dict[str, str], read: Callable[[str], bytes],
                 mtl: dict[str, dict]) -> list[dict]:
    """Per material: compact float64 vertices, int32 faces, float32 uvs (or None); sorted by name."""
    import trimesh

    resolver = _mtl_resolver({f: read(n) for f, n in sorted(local.items()) if f.lower().endswith(".mtl")})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        level = logging.getLogger("trimesh").level
        logging.getLogger("trimesh").setLevel(logging.ERROR)
        try:
            scene = trimesh.load(io.BytesIO(obj), file_type="obj", force="scene", process=False,
                                 resolver=resolver)
        except Exception as exc:  # trimesh raises many types on malformed files
            raise IntegrityError(f"unreadable OBJ ({type(exc).__name__}: {exc})") from None
        finally:
            logging.getLogger("trimesh").setLevel(level)
    merged: dict[str, list[dict]] = {}
    for key in sorted(scene.geometry):
        geom = scene.geometry[key]
        if not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        material = getattr(getattr(geom.visual, "material", None), "name", None)
        if material is None:
            material = key if key in mtl else "default"
        uv = getattr(geom.visual, "uv", None)
        used, faces = np.unique(np.asarray(geom.faces, dtype=np.int64), return_inverse=True)
        has_uv = uv is not None and len(uv) == len(geom.vertices)
        merged.setdefault(material, []).append({
            "vertices": np.asarray(geom.vertices, dtype=np.float64)[used],
            "faces": faces.reshape(-1, 3),
            "uvs": np.asarray(uv, dtype=np.float32)[used] if has_uv else None,
        })
    groups = []
    for material in sorted(merged):
        parts = merged[material]
        starts = np.cumsum([0] + [len(p["vertices"]) for p in parts[:-1]])
        uvs = None
        if all(p["uvs"] is not None for p in parts):
            uvs = np.concatenate([p["uvs"] for p in parts])
        groups.append({
            "material": material,
            "vertices": np.concatenate([p["vertices"] for p in parts]),
            "faces": np.concatenate([p["faces"] + s for p, s in zip(parts, starts)]).astype(np.int32),
            "uvs": uvs,
        })
    return groups


def _mtl_resolver(files: dict[str, bytes]):
    """A trimesh resolver that gives the MTL files only: trimesh keeps the UVs and material names
    without decoding images."""
    from trimesh.resolvers import Resolver

    class MtlResolver(Resolver):
        def __init__(self) -> None:
            pass

        def get(self, name: str) -> bytes:
            file = str(name).replace("\\", "/").rsplit("/", 1)[-1]
            if file in files:
                return files[file]
            raise KeyError(name)

        def keys(self):
            return files.keys()

        def write(self, key, value) -> None:
            raise KeyError(key)

        def namespaced(self, namespace: str) -> "MtlResolver":
            return self

    return MtlResolver()


def _material(name: str, mtl: dict[str, dict], local: dict[str, str],
              read: Callable[[str], bytes]) -> tuple[Material, str | None, list[str]]:
    spec = mtl.get(name, {"Kd": [0.8, 0.8, 0.8], "map_Kd": None, "d": 1.0})
    warns: list[str] = []
    texture = spec["map_Kd"]
    if texture is not None:
        found = _find_texture(texture, local)
        if found is None:
            warns.append(f"material {name}: texture {texture} not in the catalog")
        texture = found
    mean = None if texture is None else texture_mean(read(local[texture]))
    kd = tuple(float(np.clip(c, 0.0, 1.0)) for c in (list(spec["Kd"]) + [0.0, 0.0, 0.0])[:3])
    return Material(name=name, diffuse=kd, texture=texture, texture_mean=mean,
                    opacity=float(np.clip(spec["d"], 0.0, 1.0))), texture, warns


def _find_texture(name: str, local: dict[str, str]) -> str | None:
    """The model folder's file called ``name`` (case-insensitive match when the case differs)."""
    if name in local and name.lower().endswith(_TEXTURE_EXTENSIONS):
        return name
    matches = sorted(f for f in local if f.lower() == name.lower() and f.lower().endswith(_TEXTURE_EXTENSIONS))
    return matches[0] if matches else None


def texture_mean(data: bytes) -> tuple[float, float, float] | None:
    """Mean RGB of an image's bytes (8-bit values / 255, alpha ignored); None when PIL cannot read it."""
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as im:
            im.draft("RGB", (256, 256))  # JPEG: decode at a reduced scale, deterministic
            rgb = np.asarray(im.convert("RGB"), dtype=np.float64)
    except Exception:  # PIL raises many types on broken images
        return None
    return tuple(round(float(c) / 255.0, 6) for c in rgb.reshape(-1, 3).mean(axis=0))


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (K, 2) of 2D points, counter-clockwise from the lowest-x (then lowest-y) point
    (Andrew's monotone chain; collinear points dropped)."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    candidates = _hull_candidates(pts)
    lower, upper = half(candidates), half(candidates[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _hull_candidates(pts: np.ndarray) -> np.ndarray:
    """Drop points strictly inside the extreme-point quadrilateral (they can't be on the hull); keeps
    the lexicographic order ``np.unique`` gave."""
    ext = pts[[pts[:, 0].argmin(), (pts[:, 0] + pts[:, 1]).argmin(), pts[:, 1].argmin(),
               (pts[:, 0] - pts[:, 1]).argmax(), pts[:, 0].argmax(), (pts[:, 0] + pts[:, 1]).argmax(),
               pts[:, 1].argmax(), (pts[:, 1] - pts[:, 0]).argmax()]]
    inside = np.ones(len(pts), dtype=bool)
    for a, b in zip(ext, np.roll(ext, -1, axis=0)):
        if np.array_equal(a, b):
            continue
        inside &= (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0]) > 0
    return pts[~inside]


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` archive of ``arrays`` (members in sorted order, deflated, fixed timestamps)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, member.getvalue(), compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)
    return buf.getvalue()

