"""One shared run of the add-on for all tests in this folder (bpy is a singleton: it runs in a child).

Three child processes run side by side: the headless add-on session (addon_session.py: every operator,
a JSON report), ``lenscope scene`` for the same seed and settings (the `make scene` route), and the
extension zip builder.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from lenscope.atomic import write_json

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SEED = 3


@dataclass
class AddonRun:
    report: dict
    out: Path  #: the add-on's output folder ($LENSCOPE_OUT)
    cli_out: Path  #: the output folder of `lenscope scene` for the same seed
    zip_path: Path  #: the extension zip
    seed: int = SEED  #: the scene seed of both runs

    @property
    def scene_dir(self) -> Path:
        return self.out / "scenes" / str(self.seed)


def _run(cmd: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=REPO, stdout=open(log, "w"), stderr=subprocess.STDOUT)


@pytest.fixture(scope="session")
def addon_run(tmp_path_factory) -> AddonRun:
    tmp = tmp_path_factory.mktemp("addon")
    out, cli_out, dist = tmp / "out", tmp / "cli_out", tmp / "dist"
    config = tmp / "one_room.json"
    write_json(config, {"rooms": [1, 1]})
    session = _run([sys.executable, str(HERE / "addon_session.py"), str(out), str(tmp / "report.json"), str(SEED)],
                   tmp / "session.log")
    cli = _run([sys.executable, "-m", "lenscope", "scene", "--seed", str(SEED), "--density", "sparse",
                "--preset", "test", "--out", str(cli_out), "--config", str(config), "--steps", "spec,mesh,poses",
                "--quiet"], tmp / "cli.log")
    build = _run([sys.executable, "-m", "lenscope.blender_addon.build", "--no-deps", "--out", str(dist)],
                 tmp / "build.log")
    for proc, name in ((cli, "cli"), (build, "build"), (session, "session")):
        rc = proc.wait(timeout=600)
        assert rc == 0, f"{name} failed (exit {rc}):\n" + (tmp / f"{name}.log").read_text()[-3000:]
    report = json.loads((tmp / "report.json").read_text())
    assert "crash" not in report, report["crash"] + "\n" + (tmp / "session.log").read_text()[-3000:]
    (zip_path,) = dist.glob("lenscope-*.zip")
    return AddonRun(report=report, out=out, cli_out=cli_out, zip_path=zip_path)
