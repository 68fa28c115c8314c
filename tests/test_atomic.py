"""Atomic writes: temporary names, the rename, and the sweep of writes killed mid-way."""

import os

import pytest

from lenscope.atomic import TMP_MARK, atomic_path, is_temporary, sweep_temporaries, write_text


def test_a_failed_write_leaves_neither_the_file_nor_its_temporary(tmp_path):
    target = tmp_path / "a" / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            assert is_temporary(tmp) and tmp.parent == target.parent
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert not target.exists() and list(target.parent.iterdir()) == []
    write_text(target, "whole")
    assert target.read_text() == "whole" and list(target.parent.iterdir()) == [target]


def test_is_temporary_names():
    assert is_temporary(f".rgb.exr{TMP_MARK}{os.getpid()}")
    assert is_temporary(f".scene{TMP_MARK}12.blend")
    assert not is_temporary("rgb.exr") and not is_temporary(".work") and not is_temporary(f"rgb{TMP_MARK}3")


def test_sweep_removes_only_the_temporaries(tmp_path):
    keep = [tmp_path / "renders" / "0000" / "rgb.exr", tmp_path / ".work" / "receipts" / "render-0000.json",
            tmp_path / f"notes{TMP_MARK}1.txt"]
    stale = [tmp_path / "renders" / "0001" / f".rgb.exr{TMP_MARK}4242", tmp_path / f".scene{TMP_MARK}7.blend"]
    for p in keep + stale:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"x")
    assert sweep_temporaries(tmp_path) == sorted(stale)
    assert all(p.exists() for p in keep) and not any(p.exists() for p in stale)
    assert sweep_temporaries(tmp_path) == []
