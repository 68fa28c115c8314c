"""Cycles equirectangular panoramas of a built scene (``scene.blend``), one per camera pose.

Poses are camera-to-world 4x4 matrices with **OpenCV camera axes** (x right, y down, z forward) in the
world frame (Z up, metres). Blender cameras look along their local -Z with +Y up, so the Blender camera
matrix is ``c2w @ diag(1, -1, -1, 1)``; Blender's equirectangular camera then renders exactly the
mapping of docs/conventions.md (centre column along OpenCV +z, right = +x, top row = up), which
``tests/generator/test_render_convention.py`` checks.

Outputs per pose ``out_dir/<name>/``: ``rgb.exr`` (scene-linear Rec.709, half float, channels R, G, B),
``albedo.exr`` (Cycles' diffuse-colour pass DiffCol of the same render: the diffuse BSDFs' colour at
the first visible surface, scene-linear, half R, G, B; 0 on emitters, glass and the sky; off with
``albedo=False``) and, when asked, ``cycles_depth.exr`` (Cycles' own radial depth pass, float32 channel Z, metres;
not blended at depth edges in Blender 5.0.1 (docs/rendering_cycles.md), 1e10 for the sky; tests only,
exact depth comes from ray casts).
Each file is written atomically.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix

from lenscope.atomic import write_bytes
from lenscope.colour import to_display_srgb8
from lenscope.errors import UserError
from lenscope.generator.presets import RenderSettings
from lenscope.shards.exr import read_exr_parts, write_exr

#: GPU backends in order of preference for device="auto".
GPU_ORDER = ("OPTIX", "CUDA", "HIP", "METAL", "ONEAPI")
#: OpenCV camera axes -> Blender camera axes (flip y and z).
CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])
CAMERA_NAME = "LenscopeCamera"
HALF_MAX = 65504.0


def open_blend(blend_path: str | os.PathLike) -> bpy.types.Scene:
    """Open a .blend file (replacing the current session's data) and return its scene."""
    path = Path(blend_path)
    if not path.is_file():
        raise UserError(f"{path}: no such .blend file")
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return bpy.context.scene


def select_device(scene: bpy.types.Scene, device: str) -> str:
    """Point Cycles at ``device`` (auto: the first available of OPTIX, CUDA, HIP, METAL, ONEAPI, else CPU).

    Returns the backend used ("CPU", "OPTIX", ...). A named GPU backend that is not available is a UserError.
    """
    wanted = GPU_ORDER if device == "auto" else (() if device == "CPU" else (device,))
    prefs = None
    addon = bpy.context.preferences.addons.get("cycles")
    if addon is not None:
        prefs = addon.preferences
    for backend in wanted:
        if prefs is None:
            break
        try:
            prefs.compute_device_type = backend
            devices = prefs.get_devices_for_type(backend)
        except (TypeError, ValueError, AttributeError):
            continue
        gpus = [d for d in devices if d.type == backend]
        if gpus:
            for d in devices:
                d.use = d.type == backend
            scene.cycles.device = "GPU"
            scene.cycles.denoising_use_gpu = True  # OpenImageDenoise on the GPU too (Cycles' default: the CPU)
            return backend
    if device not in ("auto", "CPU"):
        raise UserError(f"device: {device} is not available in this Blender (try --device auto or CPU)")
    scene.cycles.device = "CPU"
    scene.cycles.denoising_use_gpu = False
    return "CPU"


def apply_settings(scene: bpy.types.Scene, settings: RenderSettings) -> None:
    """Apply RenderSettings to Cycles (size, sampling, denoiser, light tree, seed, light paths, filter, output)."""
    r, c = scene.render, scene.cycles
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = settings.width, settings.height, 100
    r.use_persistent_data = bool(settings.persistent_data)
    r.film_transparent = False
    if settings.threads > 0:
        r.threads_mode, r.threads = "FIXED", int(settings.threads)
    else:
        r.threads_mode = "AUTO"
    c.samples = int(settings.samples)
    c.use_adaptive_sampling = bool(settings.adaptive)
    c.adaptive_threshold = float(settings.adaptive_threshold)
    c.adaptive_min_samples = int(settings.adaptive_min_samples)
    c.use_denoising = bool(settings.denoise)
    if settings.denoise:
        c.denoiser = "OPENIMAGEDENOISE"
    c.denoising_input_passes = str(settings.denoise_passes)
    c.denoising_prefilter = str(settings.denoise_prefilter)
    c.denoising_quality = str(settings.denoise_quality)
    c.use_light_tree = bool(settings.light_tree)
    c.max_bounces = int(settings.max_bounces)
    c.diffuse_bounces = int(settings.diffuse_bounces)
    c.glossy_bounces = int(settings.glossy_bounces)
    c.transmission_bounces = int(settings.transmission_bounces)
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = float(settings.clamp_indirect)
    c.seed = int(settings.seed)
    c.use_animated_seed = False
    c.filter_width = float(settings.pixel_filter_width)
    c.film_exposure = 1.0  # the exposure rule scales the emitters (build), never the film
    vs = scene.view_settings
    vs.view_transform, vs.look, vs.exposure, vs.gamma = "Standard", "None", 0.0, 1.0
    im = r.image_settings
    im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "NONE"


def ensure_camera(scene: bpy.types.Scene) -> bpy.types.Object:
    """The scene's equirectangular camera (full sphere), created on first use."""
    cam = bpy.data.objects.get(CAMERA_NAME)
    if cam is None:
        data = bpy.data.cameras.new(CAMERA_NAME)
        cam = bpy.data.objects.new(CAMERA_NAME, data)
        scene.collection.objects.link(cam)
    d = cam.data
    d.type = "PANO"
    d.panorama_type = "EQUIRECTANGULAR"
    d.latitude_min, d.latitude_max = -np.pi / 2, np.pi / 2
    d.longitude_min, d.longitude_max = -np.pi, np.pi
    d.clip_start, d.clip_end = 1e-3, 1e4
    d.shift_x = d.shift_y = 0.0
    scene.camera = cam
    return cam


def blender_camera_matrix(c2w: np.ndarray) -> np.ndarray:
    """OpenCV camera-to-world (4, 4) -> Blender camera object matrix_world (4, 4)."""
    c2w = np.asarray(c2w, dtype=np.float64)
    if c2w.shape != (4, 4):
        raise ValueError(f"c2w: expected (4, 4), got {c2w.shape}")
    return c2w @ CV_TO_BLENDER


def render_equirect(scene: bpy.types.Scene, c2w: np.ndarray, *, depth: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Render the current scene from ``c2w`` (OpenCV): float32 RGB (H, W, 3) top row first, and Z (H, W) or None."""
    ensure_camera(scene)
    return render_current(scene, c2w, depth=depth)


def configure_view_camera(scene: bpy.types.Scene, camera: dict) -> bpy.types.Object:
    """Point the scene's camera at a direct-view camera record and set the render size to it.

    ``camera`` is a ``lenscope.camera_models`` record: ``pinhole`` (square pixels, any principal point:
    a Cycles perspective camera whose horizontal sensor fit gives ``fx``, its shift ``cx``/``cy``) or
    ``fisheye624`` on a square image, centred, whose image circle of ``max_fov_deg`` touches the image
    sides, with every distortion coefficient zero (Cycles' equidistant fisheye) or the equisolid ones
    (``Fisheye624.equisolid``: Cycles' equisolid fisheye). Any other record is a ValueError: Cycles
    renders these three projections exactly (tests/generator/test_direct_views.py).
    """
    cam = ensure_camera(scene)
    d = cam.data
    w, h = int(camera["width"]), int(camera["height"])
    model = camera.get("model")
    if model == "pinhole":
        fx, fy = float(camera["fx"]), float(camera["fy"])
        if abs(fx - fy) > 1e-9 * fx:
            raise ValueError(f"camera: Cycles renders square pixels only, got fx={fx} fy={fy}")
        d.type = "PERSP"
        d.sensor_fit = "HORIZONTAL"
        d.sensor_width = 36.0
        d.lens = fx * d.sensor_width / w
        # shifts are fractions of the fitted (horizontal) sensor side, the image width; Blender's y
        # points up, the image's down
        d.shift_x = ((w - 1) / 2.0 - float(camera["cx"])) / w
        d.shift_y = (float(camera["cy"]) - (h - 1) / 2.0) / w
    elif model == "fisheye624" and is_cycles_equidistant(camera):
        d.type = "PANO"
        d.panorama_type = "FISHEYE_EQUIDISTANT"
        d.fisheye_fov = float(np.radians(camera["max_fov_deg"]))
        d.shift_x = d.shift_y = 0.0
    elif model == "fisheye624" and is_cycles_equisolid(camera):
        # Cycles: r_mm = 2 lens sin(theta / 2) on a sensor of sensor_width mm across the image width
        d.type = "PANO"
        d.panorama_type = "FISHEYE_EQUISOLID"
        d.sensor_fit = "HORIZONTAL"
        d.sensor_width = 36.0
        d.fisheye_lens = float(camera["fx"]) * d.sensor_width / w
        d.fisheye_fov = float(np.radians(camera["max_fov_deg"]))
        d.shift_x = d.shift_y = 0.0
    else:
        raise ValueError(f"camera: Cycles has no exact projection for this record ({model})")
    d.clip_start, d.clip_end = 1e-3, 1e4
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    return cam


def is_cycles_equidistant(camera: dict, tol: float = 1e-9) -> bool:
    """Whether a ``fisheye624`` record is Cycles' equidistant fisheye: no distortion, a square image,
    a centred principal point and ``fx = fy = W / max_fov`` (the image circle touches the sides)."""
    w, h = int(camera["width"]), int(camera["height"])
    coeffs = ("k0", "k1", "k2", "k3", "k4", "k5", "p0", "p1", "s0", "s1", "s2", "s3")
    if w != h or any(abs(float(camera.get(k, 0.0))) > 0 for k in coeffs):
        return False
    f = w / np.radians(float(camera["max_fov_deg"]))
    return (abs(float(camera["fx"]) - f) <= tol * f and abs(float(camera["fy"]) - f) <= tol * f
            and abs(float(camera["cx"]) - (w - 1) / 2.0) <= 1e-6 and abs(float(camera["cy"]) - (h - 1) / 2.0) <= 1e-6)


def is_cycles_equisolid(camera: dict, tol: float = 1e-9) -> bool:
    """Whether a ``fisheye624`` record is Cycles' equisolid fisheye: the equisolid radial coefficients
    (``Fisheye624.equisolid``), no tangential or prism terms, a square image, a centred principal point
    and ``fx = fy = (W / 2) / (2 sin(max_fov / 4))`` (the image circle touches the sides)."""
    from lenscope.camera_models.fisheye624 import EQUISOLID_K

    w, h = int(camera["width"]), int(camera["height"])
    ks = [float(camera.get(f"k{i}", 0.0)) for i in range(6)]
    if w != h or any(abs(float(camera.get(k, 0.0))) > 0 for k in ("p0", "p1", "s0", "s1", "s2", "s3")):
        return False
    if any(abs(k - e) > tol * abs(e) for k, e in zip(ks, EQUISOLID_K)):
        return False
    f = (w / 2.0) / (2.0 * np.sin(np.radians(float(camera["max_fov_deg"])) / 4.0))
    return (abs(float(camera["fx"]) - f) <= tol * f and abs(float(camera["fy"]) - f) <= tol * f
            and abs(float(camera["cx"]) - (w - 1) / 2.0) <= 1e-6 and abs(float(camera["cy"]) - (h - 1) / 2.0) <= 1e-6)


def render_current(scene: bpy.types.Scene, c2w: np.ndarray, *, depth: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Render the scene's current camera from ``c2w`` (OpenCV): float32 RGB (H, W, 3) top row first,
    and Cycles' Z pass (H, W) or None."""
    passes = render_passes(scene, c2w, depth=depth, albedo=False)
    return passes["rgb"], passes.get("depth")


def render_passes(scene: bpy.types.Scene, c2w: np.ndarray, *, depth: bool = False,
                  albedo: bool = True) -> dict[str, np.ndarray]:
    """Render the scene's current camera from ``c2w`` (OpenCV), top row first: ``rgb`` float32
    (H, W, 3) scene-linear, ``albedo`` (H, W, 3) Cycles' diffuse-colour pass when asked, ``depth``
    (H, W) Cycles' Z pass when asked. The extra passes do not change the combined pass (a data pass
    is written beside it; tests/generator/test_labels_cycles.py checks the bytes)."""
    cam = bpy.data.objects[CAMERA_NAME]
    cam.matrix_world = Matrix(blender_camera_matrix(c2w).tolist())
    layer = scene.view_layers[0]
    layer.use_pass_z = bool(depth)
    layer.use_pass_diffuse_color = bool(albedo)
    with tempfile.TemporaryDirectory(prefix="lenscope-render-") as tmp:
        scene.render.filepath = os.path.join(tmp, "frame")
        scene.render.use_file_extension = True
        bpy.ops.render.render(write_still=True)
        files = sorted(Path(tmp).glob("*.exr"))
        if not files:
            raise RuntimeError("Cycles wrote no image")
        ch = read_exr_parts(files[0])

    def find(suffix):
        names = [k for k in ch if k.endswith(suffix)]
        if not names:
            raise RuntimeError(f"render result lacks {suffix} (channels: {sorted(ch)})")
        return ch[sorted(names)[0]].astype(np.float32)

    out = {"rgb": np.stack([find("Combined.R"), find("Combined.G"), find("Combined.B")], axis=-1)}
    if albedo:
        # the multilayer EXR names the pass "Diffuse Color" (Blender 5); older versions "DiffCol"
        name = "Diffuse Color" if any(k.endswith("Diffuse Color.R") for k in ch) else "DiffCol"
        out["albedo"] = np.stack([find(f"{name}.R"), find(f"{name}.G"), find(f"{name}.B")], axis=-1)
    if depth:
        out["depth"] = find("Depth.Z")
    return out


def render_views(blend_path: str | os.PathLike, views: Sequence[dict], out_dir: str | os.PathLike,
                 settings: RenderSettings, *, progress: Callable[[int, int], None] | None = None,
                 cycles_depth: bool = False, albedo: bool = True, info: dict | None = None) -> list[Path]:
    """Render direct views into ``out_dir/<dir>/rgb.exr`` and ``albedo.exr`` (unless ``albedo`` is
    False; ``cycles_depth.exr`` when asked).

    ``views`` are ``{"dir": relative output folder, "camera": camera record, "c2w": 4x4 OpenCV
    camera-to-world}``; each view gets its camera's own size (``settings`` gives samples, device and
    light paths; its width and height are the panorama's and are not used). Returns the RGB paths.
    """
    scene = open_blend(blend_path)
    apply_settings(scene, settings)
    device = select_device(scene, settings.device)
    out_dir = Path(out_dir)
    paths, seconds = [], []
    for i, v in enumerate(views):
        t0 = time.perf_counter()
        configure_view_camera(scene, v["camera"])
        passes = render_passes(scene, np.asarray(v["c2w"], dtype=np.float64), depth=cycles_depth, albedo=albedo)
        paths.append(write_render(out_dir / v["dir"], passes["rgb"], passes.get("depth"), passes.get("albedo")))
        seconds.append(round(time.perf_counter() - t0, 4))
        if progress is not None:
            progress(i + 1, len(views))
    if info is not None:
        info.update({"device": device, "blender_version": bpy.app.version_string, "seconds_per_view": seconds})
    return paths


def write_rgb_exr(path: str | os.PathLike, rgb: np.ndarray) -> None:
    """Write scene-linear RGB (H, W, 3) as a half-float EXR (R, G, B), clipped to the half range."""
    h = np.clip(np.nan_to_num(rgb, nan=0.0, posinf=HALF_MAX), 0.0, HALF_MAX).astype(np.float16)
    write_exr(path, {"R": h[..., 0], "G": h[..., 1], "B": h[..., 2]})


def write_render(folder: Path, rgb: np.ndarray, z: np.ndarray | None, albedo: np.ndarray | None = None) -> Path:
    """``folder/rgb.exr`` (``folder/albedo.exr`` when ``albedo`` is given, ``folder/cycles_depth.exr``
    when ``z`` is), atomically; the RGB's path."""
    folder.mkdir(parents=True, exist_ok=True)
    write_rgb_exr(folder / "rgb.exr", rgb)
    if albedo is not None:
        write_rgb_exr(folder / "albedo.exr", albedo)
    if z is not None:
        write_exr(folder / "cycles_depth.exr", {"Z": np.ascontiguousarray(z, dtype=np.float32)})
    return folder / "rgb.exr"


def render_panoramas(blend_path: str | os.PathLike, poses: np.ndarray, out_dir: str | os.PathLike,
                     settings: RenderSettings, *, names: Sequence[str] | None = None,
                     progress: Callable[[int, int], None] | None = None, cycles_depth: bool = False,
                     albedo: bool = True, info: dict | None = None) -> list[Path]:
    """Render one equirectangular panorama per pose into ``out_dir/<name>/rgb.exr`` (and ``albedo.exr``
    unless ``albedo`` is False); returns the RGB paths.

    ``poses`` are (N, 4, 4) OpenCV camera-to-world matrices; ``names`` default to ``pose_0000``, ...
    ``info`` (if given) receives the device used, the Blender version and seconds per pose.
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses: expected (N, 4, 4), got {poses.shape}")
    n = poses.shape[0]
    names = [f"pose_{i:04d}" for i in range(n)] if names is None else [str(s) for s in names]
    if len(names) != n:
        raise ValueError(f"names: expected {n} names, got {len(names)}")
    scene = open_blend(blend_path)
    apply_settings(scene, settings)
    device = select_device(scene, settings.device)
    out_dir = Path(out_dir)
    paths, seconds = [], []
    for i, (c2w, name) in enumerate(zip(poses, names)):
        t0 = time.perf_counter()
        ensure_camera(scene)
        passes = render_passes(scene, c2w, depth=cycles_depth, albedo=albedo)
        paths.append(write_render(out_dir / name, passes["rgb"], passes.get("depth"), passes.get("albedo")))
        seconds.append(round(time.perf_counter() - t0, 4))
        if progress is not None:
            progress(i + 1, n)
    if info is not None:
        info.update({"device": device, "blender_version": bpy.app.version_string, "seconds_per_pose": seconds,
                     "exposure": float(scene.get("lenscope_exposure", 1.0))})
    return paths


def default_preview_pose(scene: bpy.types.Scene) -> np.ndarray:
    """The probe pose stored by build_blend (a free point in the largest room), else the identity."""
    stored = scene.get("lenscope_probe_c2w")
    if stored is None:
        return np.eye(4)
    return np.asarray(list(stored), dtype=np.float64).reshape(4, 4)


def render_preview(blend_path: str | os.PathLike, c2w: np.ndarray | None, out_png: str | os.PathLike,
                   width: int = 256, height: int = 128, samples: int = 16, *, device: str = "CPU",
                   threads: int = 0) -> np.ndarray:
    """Render a small equirectangular preview and write it as a display-sRGB PNG (no tone curve).

    ``c2w`` None uses the scene's probe pose. The exposure rule is already in the scene's emitters;
    the PNG is ``lenscope.colour.to_display_srgb8`` (clip + sRGB transfer). Returns the scene-linear RGB (H, W, 3).
    """
    import io

    from PIL import Image

    scene = open_blend(blend_path)
    settings = RenderSettings(width=width, height=height, samples=samples, denoise=samples >= 16,
                              device=device, threads=threads, persistent_data=False)
    apply_settings(scene, settings)
    select_device(scene, device)
    pose = default_preview_pose(scene) if c2w is None else np.asarray(c2w, dtype=np.float64)
    rgb, _ = render_equirect(scene, pose)
    buf = io.BytesIO()
    Image.fromarray(to_display_srgb8(rgb)).save(buf, format="PNG")
    write_bytes(out_png, buf.getvalue())
    return rgb
