"""The `lenscope` entry point: help lists every subcommand; errors are one line with exit code 2."""

from __future__ import annotations

import subprocess
import sys

from lenscope.cli import COMMANDS


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lenscope", *args], capture_output=True, text=True)


def test_help_lists_every_command() -> None:
    out = _run("--help")
    assert out.returncode == 0
    for name in COMMANDS:
        assert name in out.stdout


def test_unknown_command_is_an_error() -> None:
    out = _run("frobnicate")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr


def test_every_command_has_help() -> None:
    for name in COMMANDS:
        out = _run(name, "--help")
        assert out.returncode == 0, f"lenscope {name} --help failed:\n{out.stderr}"
        assert "usage: lenscope" in out.stdout
