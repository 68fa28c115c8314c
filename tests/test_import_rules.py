"""The architecture's import rules (docs/architecture.md), checked on the source with ast."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {
    "lenscope": "lenscope",
    "camera_models": "lenscope.camera_models",
    "generator": "lenscope.generator",
    "shards": "lenscope.shards",
    "train": "lenscope.train",
    "blender_addon": "lenscope.blender_addon",
}
#: folder -> project packages it may import (besides itself)
ALLOWED = {
    "lenscope": set(),
    "camera_models": set(),
    "shards": {"lenscope", "lenscope.camera_models"},
    "generator": {"lenscope", "lenscope.camera_models", "lenscope.shards"},
    "train": {"lenscope", "lenscope.camera_models", "lenscope.shards"},
    "blender_addon": {"lenscope", "lenscope.camera_models", "lenscope.shards", "lenscope.generator"},
}
BPY_MODULES = {"bpy", "bmesh", "mathutils", "gpu", "gpu_extras", "bpy_extras"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def _project_package(name: str) -> str | None:
    """The top-level project package an import refers to (``lenscope.shards.reader`` -> ``lenscope.shards``)."""
    if name != "lenscope" and not name.startswith("lenscope."):
        return None
    parts = name.split(".")
    if len(parts) >= 2 and parts[1] in FOLDERS and parts[1] != "lenscope":
        return f"lenscope.{parts[1]}"
    return "lenscope"


def _sources(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


@pytest.mark.parametrize("folder", sorted(FOLDERS))
def test_project_imports_follow_the_layers(folder: str) -> None:
    own = FOLDERS[folder]
    bad = []
    for path in _sources(folder):
        for name in _imports(path):
            pkg = _project_package(name)
            if pkg is None or pkg == own:
                continue
            # `from lenscope import errors` names lenscope.errors: the root package, always allowed below.
            if pkg == "lenscope" and folder != "camera_models":
                continue
            if pkg not in ALLOWED[folder]:
                bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_only_the_blender_part_imports_bpy() -> None:
    bad = []
    for folder in FOLDERS:
        for path in _sources(folder):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(("generator/blender/", "blender_addon/")):
                continue
            hits = {n.split(".")[0] for n in _imports(path)} & BPY_MODULES
            if hits:
                bad.append(f"{rel} imports {sorted(hits)}")
    assert not bad, "\n".join(bad)


def test_trainer_imports_without_blender() -> None:
    """Importing every train module must not pull in bpy (a trainer installs without Blender)."""
    modules = sorted(_module_name(p) for p in (ROOT / "train").rglob("*.py"))
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('bpy', 'lenscope.generator'))\n"
        "bad += sorted(m for m in sys.modules if m.startswith('lenscope.generator'))\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def _module_name(path: Path) -> str:
    """``train/engine/stream.py`` -> ``lenscope.train.engine.stream`` (a package's ``__init__`` -> the package)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(["lenscope", *parts])


def test_the_tuple_engine_imports_without_torch() -> None:
    """``lenscope.train.engine`` (plans, resampling, optics, covisibility, repair, buckets, the stream)
    imports with torch made unimportable, and never imports the trainer's modules."""
    modules = sorted(_module_name(p) for p in (ROOT / "train" / "engine").rglob("*.py"))
    assert "lenscope.train.engine.stream" in modules and "lenscope.train.engine.resample.gpu" in modules
    code = (
        "import importlib, sys\n"
        "sys.modules['torch'] = None  # any import of torch now raises ImportError\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "trainer = ('model', 'losses', 'trainer', 'batch', 'checkpoint', 'infer', 'metrics', 'schedule')\n"
        "bad = sorted(m for m in sys.modules if m.startswith('lenscope.train.') and m.split('.')[2] in trainer)\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_rule_checker_sees_a_violation(tmp_path: Path) -> None:
    """The checker itself works: a file importing bpy and lenscope.train is flagged."""
    f = tmp_path / "x.py"
    f.write_text("import bpy\nfrom lenscope.train.losses import total\n")
    names = _imports(f)
    assert "bpy" in names
    assert _project_package("lenscope.train.losses") == "lenscope.train"
