"""Checkpoint files: atomic write + checksum sidecar, discovery, pruning, interpolation."""

import pytest
import torch

from lenscope.errors import IntegrityError, UserError
from lenscope.train.checkpoint import (
    check_fingerprint,
    checkpoint_path,
    interpolate_state_dicts,
    latest_checkpoint,
    list_checkpoints,
    load_checkpoint,
    prune_checkpoints,
    save_checkpoint,
)


def test_save_load_verify_and_detect_corruption(tmp_path):
    p = save_checkpoint(checkpoint_path(tmp_path, 7), {"model": {"w": torch.arange(4.0)}, "step": 7})
    assert p.name == "step_000000007.pt" and p.with_name(p.name + ".sha256").exists()
    assert torch.equal(load_checkpoint(p)["model"]["w"], torch.arange(4.0))
    assert not list(p.parent.glob(".*tmp*"))
    data = bytearray(p.read_bytes())
    data[-10] ^= 0xFF
    p.write_bytes(bytes(data))
    with pytest.raises(IntegrityError):
        load_checkpoint(p)


def test_latest_and_prune(tmp_path):
    for s in (3, 10, 7):
        save_checkpoint(checkpoint_path(tmp_path, s), {"model": {}, "step": s})
    # a file without its sidecar is an unfinished write: ignored
    (tmp_path / "checkpoints" / "step_000000099.pt").write_bytes(b"partial")
    assert latest_checkpoint(tmp_path).name == "step_000000010.pt"
    prune_checkpoints(tmp_path, keep=2)
    assert [s for s, _ in list_checkpoints(tmp_path)] == [7, 10]


def test_fingerprint_check():
    check_fingerprint({"fingerprint": "abc"}, "abc", "x")
    with pytest.raises(UserError):
        check_fingerprint({"fingerprint": "abc"}, "abd", "x")


def test_interpolation_by_hand():
    a = {"w": torch.tensor([0.0, 4.0]), "n": torch.tensor([3])}
    b = {"w": torch.tensor([8.0, 0.0]), "n": torch.tensor([3])}
    out = interpolate_state_dicts([a, b], [0.25, 0.75])
    assert torch.equal(out["w"], torch.tensor([6.0, 1.0])) and torch.equal(out["n"], torch.tensor([3]))
    with pytest.raises(ValueError):
        interpolate_state_dicts([a, b], [0.5, 0.6])
    with pytest.raises(ValueError):
        interpolate_state_dicts([a, {"w": b["w"]}], [0.5, 0.5])
