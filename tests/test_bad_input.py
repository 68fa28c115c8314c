"""Bad input to every ``lenscope`` command: one line on stderr naming the input, exit code 2, no
traceback, and nothing written.

Each case runs ``python -m lenscope ARGV`` in a fresh folder that holds the bad inputs built by
:func:`make_inputs`; ``{shard}`` and ``{scene}`` in an argument stand for a good shard and a good
scene directory built once per session elsewhere. No case reaches Blender or a render.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

URL = "http://127.0.0.1:9/x.tar"  # port 9 on loopback refuses at once
POSES = '{"format": "lenscope-poses/1", "tuples": [{"id": "t0", "views": [%s]}]}\n'
EYE = "[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"

#: (id, argv, a substring the one error line must hold: the input's name or what is wrong with it)
CASES: list[tuple[str, list[str], str]] = [
    # lenscope scene
    ("scene-seed-negative", ["scene", "--seed", "-1"], "seed"),
    ("scene-seed-not-int", ["scene", "--seed", "seven"], "--seed"),
    ("scene-seed-too-big", ["scene", "--seed", str(2**64)], "seed"),
    ("scene-density", ["scene", "--seed", "7", "--density", "medium"], "density"),
    ("scene-preset", ["scene", "--seed", "7", "--preset", "huge"], "preset"),
    ("scene-device", ["scene", "--seed", "7", "--device", "TPU"], "device"),
    ("scene-generation", ["scene", "--seed", "7", "--generation", "3"], "generation"),
    ("scene-generation-text", ["scene", "--seed", "7", "--generation", "one"], "--generation"),
    ("scene-steps-unknown", ["scene", "--seed", "7", "--steps", "spec,frobnicate"], "frobnicate"),
    ("scene-steps-empty", ["scene", "--seed", "7", "--steps", ","], "--steps"),
    ("scene-config-missing", ["scene", "--seed", "7", "--config", "missing.toml"], "missing.toml"),
    ("scene-config-folder", ["scene", "--seed", "7", "--config", "empty"], "empty"),
    ("scene-config-toml", ["scene", "--seed", "7", "--config", "broken.toml"], "broken.toml"),
    ("scene-config-yaml", ["scene", "--seed", "7", "--config", "broken.yaml"], "broken.yaml"),
    ("scene-config-json", ["scene", "--seed", "7", "--config", "broken.json"], "broken.json"),
    ("scene-config-json-list", ["scene", "--seed", "7", "--config", "list.json"], "list.json"),
    ("scene-config-unknown-field", ["scene", "--seed", "7", "--config", "unknown.toml"], "frobnicate"),
    ("scene-config-wrong-type", ["scene", "--seed", "7", "--config", "badtype.toml"], "badtype.toml: rooms"),
    ("scene-config-json-number", ["scene", "--seed", "7", "--config", "number.json"], "number.json"),
    ("scene-config-not-utf8", ["scene", "--seed", "7", "--config", "binary.toml"], "binary.toml"),
    ("scene-out-is-a-file", ["scene", "--seed", "7", "--out", "notes.txt"], "notes.txt"),
    ("scene-step-without-inputs", ["scene", "--seed", "1", "--steps", "render", "--out", "NEW"],
     "NEW/scenes/1/poses.json: missing"),
    # lenscope verify
    ("verify-seed-negative", ["verify", "--seed", "-2", "--out", "vbroken"], "seed"),
    ("verify-out-missing", ["verify", "--seed", "7", "--out", "nowhere"], "nowhere"),
    ("verify-out-is-a-file", ["verify", "--seed", "7", "--out", "notes.txt"], "notes.txt"),
    ("verify-out-empty", ["verify", "--seed", "7", "--out", "empty"], "empty/scenes/7"),
    ("verify-no-manifest", ["verify", "--seed", "7", "--out", "vnomanifest"], "manifest"),
    ("verify-manifest-json", ["verify", "--seed", "7", "--out", "vbroken"], "vbroken/scenes/7/manifest.json"),
    ("verify-manifest-list", ["verify", "--seed", "7", "--out", "vlist"], "vlist/scenes/7/manifest.json"),
    ("verify-manifest-fields", ["verify", "--seed", "7", "--out", "vfields"], "outputs"),
    ("verify-manifest-settings", ["verify", "--seed", "7", "--out", "vsettings"], "settings"),
    ("verify-workdir-is-a-file", ["verify", "--seed", "7", "--out", "vfields", "--workdir", "notes.txt"],
     "notes.txt"),
    # lenscope farm
    ("farm-seeds-text", ["farm", "--seeds", "a-b"], "seeds"),
    ("farm-seeds-reversed", ["farm", "--seeds", "9-3"], "seeds"),
    ("farm-seeds-negative", ["farm", "--seeds", "-3"], "seeds"),
    ("farm-preset", ["farm", "--seeds", "1", "--preset", "huge"], "--preset"),
    ("farm-density", ["farm", "--seeds", "1", "--density", "medium"], "--density"),
    ("farm-device", ["farm", "--seeds", "1", "--device", "TPU"], "--device"),
    ("farm-generation", ["farm", "--seeds", "1", "--generation", "0"], "--generation"),
    ("farm-workers-zero", ["farm", "--seeds", "1", "--workers", "0"], "--workers"),
    ("farm-workers-not-int", ["farm", "--seeds", "1", "--workers", "many"], "--workers"),
    ("farm-block-zero", ["farm", "--seeds", "1", "--block", "0"], "--block"),
    ("farm-retries-negative", ["farm", "--seeds", "1", "--max-retries", "-1"], "--max-retries"),
    ("farm-config-toml", ["farm", "--seeds", "1", "--config", "broken.toml"], "broken.toml"),
    ("farm-config-missing", ["farm", "--seeds", "1", "--config", "missing.yaml"], "missing.yaml"),
    ("farm-out-is-a-file", ["farm", "--seeds", "1", "--out", "notes.txt"], "notes.txt"),
    # lenscope shard
    ("shard-no-subcommand", ["shard"], "SUBCOMMAND"),
    ("write-scene-missing", ["shard", "write", "nowhere", "--out", "o"], "nowhere"),
    ("write-scene-is-a-file", ["shard", "write", "notes.txt", "--out", "o"], "notes.txt"),
    ("write-scene-empty", ["shard", "write", "empty", "--out", "o"], "empty"),
    ("write-poses-json", ["shard", "write", "badposes", "--out", "o"], "badposes/poses.json"),
    ("write-poses-list", ["shard", "write", "listposes", "--out", "o"], "listposes/poses.json"),
    ("write-scene-incomplete", ["shard", "write", "incomplete", "--out", "o/deep"], "incomplete"),
    ("write-out-is-a-file", ["shard", "write", "{scene}", "--out", "notes.txt"], "notes.txt"),
    ("write-scenes-per-shard", ["shard", "write", "{scene}", "--out", "o", "--scenes-per-shard", "0"],
     "--scenes-per-shard"),
    ("write-prefix", ["shard", "write", "{scene}", "--out", "o", "--prefix", "a/b"], "--prefix"),
    ("write-scene-twice", ["shard", "write", "{scene}", "{scene}", "--out", "o"], "given twice"),
    ("ls-missing", ["shard", "ls", "nowhere.tar"], "nowhere.tar"),
    ("ls-url", ["shard", "ls", URL], URL),
    ("ls-empty-folder", ["shard", "ls", "empty"], "empty"),
    ("ls-not-a-shard", ["shard", "ls", "text.tar"], "text.tar"),
    ("ls-manifest-json", ["shard", "ls", "broken.json"], "broken.json"),
    ("ls-manifest-list", ["shard", "ls", "list.json"], "list.json"),
    ("ls-manifest-missing", ["shard", "ls", "missing.json"], "missing.json"),
    ("ls-not-a-manifest", ["shard", "ls", "object.json"], "object.json"),
    ("verify-shard-missing", ["shard", "verify", "nowhere.tar"], "nowhere.tar"),
    ("verify-shard-url", ["shard", "verify", URL], URL),
    ("verify-shard-empty-folder", ["shard", "verify", "empty"], "empty"),
    ("verify-shard-manifest-json", ["shard", "verify", "broken.json"], "broken.json"),
    ("inspect-missing", ["shard", "inspect", "nowhere.tar", "--png", "o.png"], "nowhere.tar"),
    ("inspect-url", ["shard", "inspect", URL, "--png", "o.png"], URL),
    ("inspect-folder", ["shard", "inspect", "empty", "--png", "o.png"], "empty"),
    ("inspect-not-a-shard", ["shard", "inspect", "text.tar", "--png", "o.png"], "text.tar"),
    ("inspect-png-is-a-folder", ["shard", "inspect", "{shard}", "--png", "empty"], "empty"),
    ("inspect-png-under-a-file", ["shard", "inspect", "{shard}", "--png", "notes.txt/o.png"], "notes.txt"),
    ("inspect-unknown-scene", ["shard", "inspect", "{shard}", "--png", "o.png", "--scene", "nope"], "--scene"),
    # lenscope stats
    ("stats-missing", ["stats", "missing.jsonl", "--png", "o.png"], "missing.jsonl"),
    ("stats-folder", ["stats", "empty", "--png", "o.png"], "empty"),
    ("stats-json", ["stats", "log_broken.jsonl", "--png", "o.png"], "log_broken.jsonl"),
    ("stats-lines-are-lists", ["stats", "log_list.jsonl", "--png", "o.png"], "log_list.jsonl"),
    ("stats-empty-log", ["stats", "log_empty.jsonl", "--png", "o.png"], "log_empty.jsonl"),
    ("stats-missing-field", ["stats", "log_fields.jsonl", "--png", "o.png"], "'K'"),
    ("stats-view-field", ["stats", "log_view.jsonl", "--png", "o.png"], "pp_offset"),
    ("stats-not-utf8", ["stats", "binary.jsonl", "--png", "o.png"], "binary.jsonl"),
    ("stats-png-is-a-folder", ["stats", "log_list.jsonl", "--png", "empty"], "empty"),
    ("stats-dpi", ["stats", "log_list.jsonl", "--png", "o.png", "--dpi", "0"], "--dpi"),
    # lenscope preview
    ("preview-missing", ["preview", "nowhere.tar", "--png", "o.png"], "nowhere.tar"),
    ("preview-url", ["preview", URL, "--png", "o.png"], URL),
    ("preview-folder", ["preview", "empty", "--png", "o.png"], "empty"),
    ("preview-not-a-shard", ["preview", "text.tar", "--png", "o.png"], "text.tar"),
    ("preview-k-high", ["preview", "{shard}", "--png", "o.png", "--k", "11"], "--k"),
    ("preview-k-low", ["preview", "{shard}", "--png", "o.png", "--k", "1"], "--k"),
    ("preview-k-not-int", ["preview", "{shard}", "--png", "o.png", "--k", "two"], "--k"),
    ("preview-tuples-zero", ["preview", "{shard}", "--png", "o.png", "--tuples", "0"], "--tuples"),
    ("preview-seed-negative", ["preview", "{shard}", "--png", "o.png", "--seed", "-1"], "--seed"),
    ("preview-long-side", ["preview", "{shard}", "--png", "o.png", "--long-side", "0"], "--long-side"),
    ("preview-png-is-a-folder", ["preview", "{shard}", "--png", "empty"], "empty"),
    ("preview-unknown-scene", ["preview", "{shard}", "--png", "o.png", "--scene", "nope"], "--scene"),
    # lenscope interpolate
    ("interpolate-one-checkpoint", ["interpolate", "model.pt", "--weights", "1", "--out", "c.pt"], "checkpoints"),
    ("interpolate-weight-count", ["interpolate", "a.pt", "b.pt", "--weights", "1", "--out", "c.pt"], "--weights"),
    ("interpolate-weight-sum", ["interpolate", "a.pt", "b.pt", "--weights", "0.5", "0.6", "--out", "c.pt"],
     "--weights"),
    ("interpolate-weight-nan", ["interpolate", "a.pt", "b.pt", "--weights", "nan", "0.5", "--out", "c.pt"],
     "--weights"),
    ("interpolate-weight-not-float", ["interpolate", "a.pt", "b.pt", "--weights", "half", "half", "--out", "c.pt"],
     "--weights"),
    ("interpolate-missing", ["interpolate", "missing.pt", "model.pt", "--weights", "0.5", "0.5", "--out", "c.pt"],
     "missing.pt"),
    ("interpolate-folder", ["interpolate", "empty", "model.pt", "--weights", "0.5", "0.5", "--out", "c.pt"],
     "empty"),
    ("interpolate-not-a-checkpoint", ["interpolate", "model.pt", "model.pt", "--weights", "0.5", "0.5",
                                      "--out", "c.pt"], "model.pt"),
    ("interpolate-zip-not-torch", ["interpolate", "fake.pt", "fake.pt", "--weights", "0.5", "0.5",
                                   "--out", "c.pt"], "fake.pt"),
    ("interpolate-out-is-a-folder", ["interpolate", "model.pt", "model.pt", "--weights", "0.5", "0.5",
                                     "--out", "empty"], "empty"),
    # lenscope infer
    ("infer-image-missing", ["infer", "missing.png", "--checkpoint", "fake.pt", "--out", "o"], "missing.png"),
    ("infer-image-folder", ["infer", "empty", "--checkpoint", "fake.pt", "--out", "o"], "empty"),
    ("infer-not-an-image", ["infer", "good.png", "img.png", "--checkpoint", "fake.pt", "--out", "o"], "img.png"),
    ("infer-truncated-png", ["infer", "cut.png", "--checkpoint", "fake.pt", "--out", "o"], "cut.png"),
    ("infer-checkpoint-missing", ["infer", "good.png", "--checkpoint", "missing.pt", "--out", "o"], "missing.pt"),
    ("infer-checkpoint-folder", ["infer", "good.png", "--checkpoint", "empty", "--out", "o"], "empty"),
    ("infer-not-a-checkpoint", ["infer", "good.png", "--checkpoint", "model.pt", "--out", "o"], "model.pt"),
    ("infer-zip-not-torch", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "o"], "fake.pt"),
    ("infer-not-safetensors", ["infer", "good.png", "--checkpoint", "fake.safetensors", "--preset", "tiny",
                               "--out", "o"], "fake.safetensors"),
    ("infer-out-is-a-file", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "notes.txt"], "notes.txt"),
    ("infer-device", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "o", "--device", "tpu"],
     "--device"),
    ("infer-device-absent", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "o", "--device", "cuda:99"],
     "--device"),
    ("infer-bucket-scale", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "o", "--bucket-scale", "0"],
     "--bucket-scale"),
    ("infer-preset", ["infer", "good.png", "--checkpoint", "fake.pt", "--out", "o", "--preset", "huge"],
     "--preset"),
    # lenscope eval
    ("eval-pred-missing", ["eval", "missing.json", "poses_ok.json"], "missing.json"),
    ("eval-pred-folder", ["eval", "empty", "poses_ok.json"], "empty"),
    ("eval-gt-missing", ["eval", "poses_ok.json", "missing.json"], "missing.json"),
    ("eval-json", ["eval", "broken.json", "poses_ok.json"], "broken.json"),
    ("eval-json-list", ["eval", "list.json", "poses_ok.json"], "list.json"),
    ("eval-format", ["eval", "poses_format.json", "poses_ok.json"], "format"),
    ("eval-c2w-shape", ["eval", "poses_c2w.json", "poses_ok.json"], "c2w"),
    ("eval-views-not-objects", ["eval", "poses_views.json", "poses_ok.json"], "views"),
    ("eval-gt-no-tuples", ["eval", "poses_ok.json", "poses_empty.json"], "poses_empty.json"),
    ("eval-tuple-not-predicted", ["eval", "poses_empty.json", "poses_ok.json"], "poses_empty.json"),
    ("eval-out-is-a-folder", ["eval", "poses_ok.json", "poses_ok.json", "--out", "empty"], "empty"),
    # lenscope train (lenscope.train.config.load_config and the trainer)
    ("train-config-missing", ["train", "missing.toml"], "missing.toml"),
    ("train-config-folder", ["train", "empty"], "empty"),
    ("train-config-toml", ["train", "broken.toml"], "broken.toml"),
    ("train-unknown-section", ["train", "train_section.toml"], "frobnicate"),
    ("train-unknown-key", ["train", "train_key.toml"], "frobnicate"),
    ("train-wrong-type", ["train", "train_type.toml"], "lr"),
    ("train-shards-missing", ["train", "train_shards.toml"], "does/not/exist"),
    ("train-shards-url", ["train", "train_url.toml"], "127.0.0.1:9"),
    # lenscope eval: pointmaps named by the tuples
    ("eval-pointmaps-missing", ["eval", "poses_pm_missing.json", "poses_pm_missing.json"], "nowhere.npz"),
    ("eval-pointmaps-broken", ["eval", "poses_pm_broken.json", "poses_pm_broken.json"], "notes.txt"),
    ("eval-pointmaps-field", ["eval", "poses_pm_field.json", "poses_pm_field.json"], "pointmaps"),
    # lenscope eval-scene
    ("eval-scene-missing", ["eval-scene", "nowhere", "--checkpoint", "fake.pt", "--out", "o"], "nowhere"),
    ("eval-scene-not-a-scene", ["eval-scene", "empty", "--checkpoint", "fake.pt", "--out", "o"], "empty"),
    ("eval-scene-no-renders", ["eval-scene", "badposes", "--checkpoint", "fake.pt", "--out", "o"], "no renders"),
    ("eval-scene-not-a-shard", ["eval-scene", "text.tar", "--checkpoint", "fake.pt", "--out", "o"], "text.tar"),
    ("eval-scene-cameras", ["eval-scene", "empty", "--checkpoint", "fake.pt", "--out", "o", "--cameras", "sonar"],
     "--cameras"),
    ("eval-scene-views", ["eval-scene", "empty", "--checkpoint", "fake.pt", "--out", "o", "--views", "9"], "--views"),
    ("eval-scene-checkpoint", ["eval-scene", "empty", "--checkpoint", "missing.pt", "--out", "o"], "missing.pt"),
    # lenscope eval-real
    ("eval-real-root-missing", ["eval-real", "nowhere", "--checkpoint", "fake.pt", "--out", "o"], "nowhere"),
    ("eval-real-root-is-a-file", ["eval-real", "notes.txt", "--checkpoint", "fake.pt", "--out", "o"], "notes.txt"),
    ("eval-real-no-panoramas", ["eval-real", "empty", "--checkpoint", "fake.pt", "--out", "o"], "no 2D3DS"),
    ("eval-real-tuples-missing", ["eval-real", "empty", "--checkpoint", "fake.pt", "--out", "o", "--tuples",
                                  "missing.json"], "missing.json"),
    ("eval-real-not-a-checkpoint", ["eval-real", "empty", "--checkpoint", "model.pt", "--out", "o"], "model.pt"),
    ("eval-real-out-is-a-file", ["eval-real", "empty", "--checkpoint", "fake.pt", "--out", "notes.txt"],
     "notes.txt"),
    ("eval-real-bucket-scale", ["eval-real", "empty", "--checkpoint", "fake.pt", "--out", "o", "--bucket-scale",
                                "0"], "--bucket-scale"),
]


def make_inputs(root: Path, scene: Path) -> None:
    """The bad inputs of the cases (and the few good ones they pair with), in ``root``."""
    from PIL import Image

    files: dict[str, str | bytes] = {
        "notes.txt": "just some text\n",
        "text.tar": "this is not a tar archive\n",
        "broken.toml": "rooms = [1, \n",
        "broken.yaml": "rooms: [1, 2\ndensity: }\n",
        "broken.json": '{"rooms": [1, 2],\n "density": }\n',
        "list.json": "[1, 2, 3]\n",
        "unknown.toml": "frobnicate = 1\n",
        "badtype.toml": 'rooms = "many"\n',
        "number.json": "3\n",
        "object.json": '{"format": "something-else"}\n',
        "binary.toml": b"\xff\xfe\x00\x81 = 1\n",
        "binary.jsonl": b"\xff\xfe\x00\x81\n",
        "model.pt": b"0123456789",
        "img.png": "not an image\n",
        "fake.safetensors": "not safetensors either\n",
        "log_broken.jsonl": 'not json\n{"K": 2}\n',
        "log_list.jsonl": "[1, 2]\n[3]\n",
        "log_empty.jsonl": "",
        "log_fields.jsonl": '{"views": [], "fallback": false, "mode": "aimed"}\n',
        "log_view.jsonl": ('{"K": 2, "fallback": false, "mode": "aimed", "views": [{"model": "pinhole", '
                           '"fov_deg": 60, "aspect": 1.5, "roll_deg": 0, "tilt_deg": 0, "pp_offset": [0]}]}\n'),
        "badposes/poses.json": '{"camera": {},\n "poses": [\n',
        "listposes/poses.json": "[]\n",
        "vbroken/scenes/7/manifest.json": '{"schema": \n',
        "vlist/scenes/7/manifest.json": "[]\n",
        "vfields/scenes/7/manifest.json": '{"schema": "lenscope.manifest/1"}\n',
        "vsettings/scenes/7/manifest.json": (
            '{"schema": "lenscope.manifest/1", "outputs": {}, "density": "dense", "preset": "test", '
            '"settings": {"width": 3}, "poses_config": {}, "scene_config": {}, "device": "CPU", '
            '"blender_version": "5.0.1"}\n'),
        "poses_ok.json": POSES % f'{{"c2w": {EYE}}}, {{"c2w": {EYE}}}',
        "poses_empty.json": '{"format": "lenscope-poses/1", "tuples": []}\n',
        "poses_format.json": '{"format": "something-else/2", "tuples": []}\n',
        "poses_c2w.json": POSES % '{"c2w": [[1, 0], [0, 1]]}',
        "poses_views.json": POSES % "[1, 2, 3]",
        "train_section.toml": "[frobnicate]\nx = 1\n",
        "train_key.toml": "[data]\nfrobnicate = 1\n",
        "train_type.toml": '[optim]\nlr = "fast"\n',
        "train_shards.toml": '[data]\nsource = "shards"\nshards = ["does/not/exist"]\n',
        "train_url.toml": f'[data]\nsource = "shards"\nshards = ["{URL}"]\n',
        "poses_pm_missing.json": ('{"format": "lenscope-poses/1", "tuples": [{"id": "t0", "pointmaps": "nowhere.npz", '
                                  f'"views": [{{"c2w": {EYE}}}, {{"c2w": {EYE}}}]}}]}}\n'),
        "poses_pm_broken.json": ('{"format": "lenscope-poses/1", "tuples": [{"id": "t0", "pointmaps": "notes.txt", '
                                 f'"views": [{{"c2w": {EYE}}}, {{"c2w": {EYE}}}]}}]}}\n'),
        "poses_pm_field.json": ('{"format": "lenscope-poses/1", "tuples": [{"id": "t0", "pointmaps": 3, '
                                f'"views": [{{"c2w": {EYE}}}, {{"c2w": {EYE}}}]}}]}}\n'),
    }
    for rel, data in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data)
    (root / "empty").mkdir()
    (root / "vnomanifest" / "scenes" / "7").mkdir(parents=True)
    (root / "incomplete").mkdir()
    shutil.copyfile(scene / "poses.json", root / "incomplete" / "poses.json")
    with zipfile.ZipFile(root / "fake.pt", "w") as z:
        z.writestr("hello.txt", "a zip, but not a torch file")
    buf = io.BytesIO()
    Image.new("RGB", (16, 8), (200, 100, 50)).save(buf, format="PNG")
    (root / "good.png").write_bytes(buf.getvalue())
    (root / "cut.png").write_bytes(buf.getvalue()[:40])


@pytest.fixture(scope="session")
def good_shard(tmp_path_factory) -> tuple[Path, Path]:
    """A good synthetic scene directory and a shard of it (outside the cases' folders)."""
    from lenscope.shards.writer import write_shard

    from synthetic_scenes import make_scene_dir

    root = tmp_path_factory.mktemp("good")
    scene = make_scene_dir(root, "scene-a", width=64, height=32, n_poses=3, seed=1)
    shard = root / "good.tar"
    write_shard([scene], shard)
    return scene, shard


def _snapshot(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


#: the first case of each command runs in `make test-fast`; the others (a Python process each) are slow
FAST_CASES = {next(i for i, _a, _e in CASES if i.split("-")[0] == c) for c in {i.split("-")[0] for i, _a, _e in CASES}}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("argv, expected", [pytest.param(a, e, id=i, marks=() if i in FAST_CASES else pytest.mark.slow)
                                            for i, a, e in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(argv: list[str], expected: str, tmp_path: Path,
                                                         good_shard: tuple[Path, Path]) -> None:
    scene, shard = good_shard
    make_inputs(tmp_path, scene)
    argv = [a.replace("{shard}", str(shard)).replace("{scene}", str(scene)) for a in argv]
    before = _snapshot(tmp_path)
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    out = subprocess.run([sys.executable, "-m", "lenscope", *argv], cwd=tmp_path, capture_output=True, text=True,
                         timeout=110, env=env)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 2, f"exit {out.returncode}\nstdout:\n{out.stdout}\nstderr:\n{out.stderr}"
    assert "Traceback" not in out.stderr, out.stderr
    assert len(lines) == 1, f"expected one line on stderr, got:\n{out.stderr}"
    assert "error:" in lines[0], lines[0]
    assert expected in lines[0], f"{expected!r} not in {lines[0]!r}"
    assert _snapshot(tmp_path) == before, f"written: {sorted(_snapshot(tmp_path) - before)}"


def test_case_ids_are_unique() -> None:
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))
