"""The extension zip (`python -m lenscope.blender_addon.build --no-deps`) has Blender's extension layout."""

from __future__ import annotations

import ast
import tomllib
import zipfile
from io import BytesIO

import pytest

from lenscope import __version__
from lenscope.blender_addon.build import ADDON_FILES

pytestmark = [pytest.mark.blender, pytest.mark.cycles]


def test_zip_has_the_extension_layout(addon_run):
    with zipfile.ZipFile(addon_run.zip_path) as zf:
        names = zf.namelist()
        manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
        init = ast.parse(zf.read("__init__.py"))
        wheels = sorted(n for n in names if n.startswith("wheels/"))
        (lenscope_wheel,) = [n for n in wheels if n.startswith("wheels/lenscope-")]
        wheel_names = zipfile.ZipFile(BytesIO(zf.read(lenscope_wheel))).namelist()
    assert addon_run.zip_path.name == f"lenscope-{__version__}.zip"
    assert set(ADDON_FILES) <= set(names)
    assert not [n for n in names if n == "build.py" or "__pycache__" in n or n.endswith(".pyc")]
    assert manifest["id"] == "lenscope" and manifest["type"] == "add-on"
    assert manifest["version"] == __version__ and manifest["schema_version"] == "1.0.0"
    assert tuple(int(x) for x in manifest["blender_version_min"].split(".")) >= (4, 2, 0)
    assert sorted(w.removeprefix("./") for w in manifest["wheels"]) == wheels
    functions = {n.name for n in init.body if isinstance(n, ast.FunctionDef)}
    assert {"register", "unregister"} <= functions
    assert not any(isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "bl_info" for t in n.targets)
                   for n in init.body)  # an extension has a manifest, not bl_info
    for module in ("lenscope/generator/pipeline.py", "lenscope/shards/writer.py",
                   "lenscope/blender_addon/operators.py", "lenscope/camera_models/__init__.py"):
        assert module in wheel_names, module
