"""The set-up's environment: packages that others declare import cleanly or are absent."""

import importlib

import pytest


@pytest.mark.parametrize("name", ["torchvision", "torchaudio"])
def test_torch_companions_load_or_are_absent(name):
    # uniception declares them; a build that does not match the installed torch raises at import
    # (RuntimeError, OSError) and breaks every library that tries it: make setup removes such a build
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError:
        return
    assert module.__version__


def test_the_network_builds_without_them():
    from lenscope.train.model import build_model

    assert sum(p.numel() for p in build_model("tiny", seed=0).parameters()) > 0
