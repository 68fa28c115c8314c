"""The add-on's child-process helpers (pure Python): command line, PYTHONPATH, progress parsing."""

from __future__ import annotations

import argparse
import io
import os
import sys

from tqdm import tqdm

from lenscope.blender_addon import runner
from lenscope.generator import cli_scene
from lenscope.generator.pipeline import check_steps


def test_scene_command_is_what_lenscope_scene_parses():
    cmd = runner.scene_command(7, density="sparse", preset="test", out="/tmp/o", device="CPU",
                               steps=("groundtruth", "render", "preview"), config="/tmp/c.json", generation=1)
    assert cmd[:4] == [sys.executable, "-m", "lenscope", "scene"]
    parser = argparse.ArgumentParser()
    cli_scene.add_arguments(parser)
    args = parser.parse_args(cmd[4:])
    assert (args.seed, args.density, args.preset, args.out, args.device, args.config, args.generation) == \
        (7, "sparse", "test", "/tmp/o", "CPU", "/tmp/c.json", 1)
    assert check_steps(args.steps.split(",")) == ("groundtruth", "render", "preview")


def test_child_pythonpath_drops_blender_script_folders(tmp_path):
    scripts = tmp_path / "5.0" / "scripts"
    paths = ["", str(scripts / "modules"), str(tmp_path / "site-packages"), str(scripts / "startup"),
             str(tmp_path / "site-packages"), str(tmp_path / "extensions" / "site-packages")]
    out = runner.child_pythonpath(paths, [str(scripts)]).split(os.pathsep)
    assert out == [str(tmp_path / "site-packages"), str(tmp_path / "extensions" / "site-packages")]


def test_progress_parser_follows_nested_tqdm_bars():
    """Bars as run_scene draws them (outer per step, inner per pose), fed in small chunks."""
    buf = io.StringIO()
    outer = tqdm(total=3, desc="scene 7", unit="step", file=buf, mininterval=0, miniters=1)
    seen = []
    parser = runner.ProgressParser()

    def pump():
        text = buf.getvalue()
        for i in range(pump.pos, len(text), 13):
            parser.feed(text[i:min(i + 13, len(text))])
        pump.pos = len(text)
        seen.append(parser.fraction)
    pump.pos = 0
    for step, poses in (("groundtruth", 4), ("render", 4), ("preview", 0)):
        outer.set_postfix_str(step)
        pump()
        if poses:
            inner = tqdm(total=poses, desc=f"  {step}", unit="pose", file=buf, leave=False, mininterval=0, miniters=1)
            for _ in range(poses):
                inner.update(1)
                pump()
            inner.close()
        outer.update(1)
        pump()
    outer.close()
    pump()
    parser.feed("\n")
    seen.append(parser.fraction)
    assert all(b >= a for a, b in zip(seen, seen[1:]))
    assert seen[-1] == 1.0
    # a quarter of the render step's poses: (1 step + 1/4) / 3
    assert any(abs(f - (1 + 0.25) / 3) < 1e-9 for f in seen)
    assert parser.label.startswith("preview") or "3/3" in parser.label
    assert runner.parse_progress(buf.getvalue()) == 1.0
