"""Build the installable Blender extension zip: ``python -m lenscope.blender_addon.build --out dist``.

The zip holds this folder's add-on modules and ``blender_manifest.toml`` at its root and, under
``wheels/``, the lenscope wheel plus the wheels of its dependencies that Blender does not ship
(Blender bundles numpy). The manifest's ``wheels`` list is filled in accordingly. When a ``blender``
executable is on the PATH the zip is made (and validated) by ``blender --command extension build``;
otherwise this script writes a zip of the same layout itself.
"""

from __future__ import annotations

import argparse
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

from lenscope import __version__
from lenscope.atomic import atomic_path

ADDON_DIR = Path(__file__).resolve().parent
REPO = ADDON_DIR.parent
#: add-on files copied into the extension root (the UI; the engine comes from the lenscope wheel)
ADDON_FILES = ("__init__.py", "operators.py", "panel.py", "preferences.py", "properties.py", "overlay.py",
               "runner.py", "blender_manifest.toml")
#: runtime dependencies of the add-on that Blender does not bundle (numpy it does)
DEPENDENCIES = ("trimesh", "embreex", "openexr", "xatlas", "colour-science==0.4.6", "scipy", "tomli-w",
                "pyyaml", "fsspec", "rich", "tqdm", "matplotlib", "pillow", "shapely")
#: Blender's own Python for 4.2-5.0
BLENDER_PYTHON = "3.11"
PLATFORM_TAGS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "linux-arm64": ["manylinux_2_28_aarch64", "manylinux_2_17_aarch64", "manylinux2014_aarch64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_14_0_arm64"],
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_15_x86_64", "macosx_11_0_x86_64"],
}


def this_platform() -> str:
    """The Blender platform name of this machine (linux-x64, windows-x64, macos-arm64, ...)."""
    system = {"Linux": "linux", "Windows": "windows", "Darwin": "macos"}.get(platform.system(), "linux")
    arch = "arm64" if platform.machine().lower() in ("arm64", "aarch64") else "x64"
    return f"{system}-{arch}"


def copy_sources(dest: Path) -> Path:
    """Copy what the lenscope wheel is built from (pyproject, README, the package folders) to ``dest``.

    The wheel is built from this copy so that setuptools' ``build/`` and ``*.egg-info`` never land in
    the working tree.
    """
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    folders = sorted({d.split("/")[0] for d in meta["tool"]["setuptools"]["package-dir"].values()})
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("pyproject.toml", "README.md"):
        if (REPO / name).is_file():
            shutil.copy2(REPO / name, dest / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.zip")
    for folder in folders:
        shutil.copytree(REPO / folder, dest / folder, ignore=ignore)
    return dest


def build_lenscope_wheel(dest: Path) -> Path:
    """Build the lenscope wheel (no dependencies) into ``dest``."""
    with tempfile.TemporaryDirectory(prefix="lenscope-src-") as tmp:
        src = copy_sources(Path(tmp) / "src")
        subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(dest), str(src)], check=True)
    (wheel,) = dest.glob("lenscope-*.whl")
    return wheel


def download_dependencies(dest: Path, platforms: list[str]) -> None:
    """Download the dependency wheels for Blender's Python on each platform into ``dest``."""
    for plat in platforms:
        tags = sum((["--platform", t] for t in PLATFORM_TAGS[plat]), [])
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:", "-d", str(dest),
                        "--python-version", BLENDER_PYTHON, "--implementation", "cp", *tags,
                        "numpy<2", *DEPENDENCIES], check=True)
    for numpy_wheel in dest.glob("numpy-*.whl"):  # Blender ships its own numpy
        numpy_wheel.unlink()


def write_manifest(src: Path, dst: Path, wheels: list[str], platforms: list[str]) -> None:
    """Copy the manifest with its version, ``wheels`` list and ``platforms`` filled in."""
    text = src.read_text()
    text = re.sub(r'^version = ".*"$', f'version = "{__version__}"', text, flags=re.M)
    listed = ",\n".join(f'  "./wheels/{w}"' for w in wheels)
    text = re.sub(r"^wheels = \[\]$", f"wheels = [\n{listed},\n]" if wheels else "wheels = []", text, flags=re.M)
    if platforms:
        text = text.replace("[permissions]", "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n\n[permissions]")
    dst.write_text(text)


def build(out: Path, *, with_dependencies: bool = True, platforms: list[str] | None = None) -> Path:
    """Build ``lenscope-<version>.zip`` into ``out`` and return its path."""
    platforms = platforms or [this_platform()]
    for p in platforms:
        if p not in PLATFORM_TAGS:
            raise SystemExit(f"build: unknown platform {p!r}, expected one of {', '.join(PLATFORM_TAGS)}")
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "lenscope"
        wheels = root / "wheels"
        wheels.mkdir(parents=True)
        for name in ADDON_FILES[:-1]:
            shutil.copy2(ADDON_DIR / name, root / name)
        build_lenscope_wheel(wheels)
        if with_dependencies:
            download_dependencies(wheels, platforms)
        names = sorted(w.name for w in wheels.glob("*.whl"))
        write_manifest(ADDON_DIR / "blender_manifest.toml", root / "blender_manifest.toml", names,
                       platforms if with_dependencies else [])
        target = out / f"lenscope-{__version__}.zip"
        blender = shutil.which("blender")
        with atomic_path(target) as tmp_zip:
            if blender:
                subprocess.run([blender, "--command", "extension", "build", "--source-dir", str(root),
                                "--output-filepath", str(tmp_zip)], check=True)
            else:
                with zipfile.ZipFile(tmp_zip, "w", zipfile.ZIP_DEFLATED) as zf:
                    for path in sorted(root.rglob("*")):
                        if path.is_file():
                            info = zipfile.ZipInfo(path.relative_to(root).as_posix(), date_time=(2024, 1, 1, 0, 0, 0))
                            info.compress_type = zipfile.ZIP_DEFLATED
                            info.external_attr = 0o644 << 16
                            zf.writestr(info, path.read_bytes())
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lenscope.blender_addon.build", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("dist"), help="output folder (default: dist)")
    parser.add_argument("--platform", action="append", dest="platforms", choices=sorted(PLATFORM_TAGS),
                        help="bundle binary wheels for this platform (repeatable; default: this machine's)")
    parser.add_argument("--no-deps", action="store_true", help="bundle only the lenscope wheel")
    args = parser.parse_args(argv)
    path = build(args.out, with_dependencies=not args.no_deps, platforms=args.platforms)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
