"""The scene folder's layout (docs/architecture.md, "Scene directory"): every name in one place.

``out/scenes/<seed>/`` holds the files below; the pipeline writes them, the shard writer, ``lenscope
verify``, ``lenscope shard write`` and the Blender add-on read them, all through these names. Paths
are relative to the scene folder, with ``/`` separators (they are also the keys of the manifest's
``outputs`` and of the receipts).
"""

from __future__ import annotations

SPEC = "scene.json"  #: the SceneSpec (canonical JSON)
MESH = "mesh.npz"  #: the SceneMesh
BLEND = "scene.blend"  #: the Blender build
PLAN = "plan.png"  #: the labelled floor plan
PREVIEW = "preview.png"  #: the small Cycles preview
CONTACT = "contact.png"  #: generation 1: pose 0's render pack
POSES = "poses.json"  #: the panorama camera and the poses
VIEWS = "views.json"  #: generation 1: the direct views of every pose
COVISIBILITY = "covisibility.npy"  #: the (K, K) offline covisibility
MANIFEST = "manifest.json"  #: versions, settings and the sha256 of every output
RENDERS = "renders"  #: one folder per pose: RGB and exact ground truth
RGB = "rgb.exr"  #: half RGB, scene-linear
DEPTH = "depth.exr"  #: float32 radial depth, metres
RAYS = "rays.exr"  #: float32 unit rays, camera frame
MASK = "mask.png"  #: validity mask
CAMERA = "camera.json"  #: a direct view's camera record and camera-to-world matrix
GROUND_TRUTH = (DEPTH, RAYS, MASK)  #: the exact ground truth of one render, in write order
NORMAL = "normal.exr"  #: float32 X, Y, Z: unit world-frame geometric normal of the hit face, facing the camera; 0 on a miss
SEMANTIC = "semantic.png"  #: 16-bit greyscale: NYU-40 class id of the hit face (generator/semantics.py); 0 on a miss
INSTANCE = "instance.png"  #: 16-bit greyscale: object id of the hit face (objects.json); 0 for architecture and misses
ALBEDO = "albedo.exr"  #: half R, G, B: Cycles' diffuse-colour pass, scene-linear
LABELS = (NORMAL, SEMANTIC, INSTANCE)  #: the exact per-pixel labels of one render, in write order
RENDERED = (RGB, ALBEDO)  #: what Cycles writes for one render, in write order
OBJECTS = "objects.json"  #: instance id -> class, category, catalog asset and world bounding box
RECEIPTS = ".receipts"  #: one receipt per finished step or unit
WORK = ".work"  #: worker jobs and results
LOGS = ".logs"  #: worker logs


def pose_name(k: int) -> str:
    """The four-digit name of pose ``k``: its folder under ``renders/`` and its receipts' suffix."""
    return f"{int(k):04d}"


def pose_dir(k: int) -> str:
    """The folder of pose ``k``: ``renders/<kkkk>``."""
    return f"{RENDERS}/{pose_name(k)}"


def view_dir(pose: int, name: str) -> str:
    """The folder of direct view ``name`` of pose ``pose``: ``renders/<pppp>/views/<name>``."""
    return f"{pose_dir(pose)}/views/{name}"
