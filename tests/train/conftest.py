"""Fixtures shared by the trainer's tests (tests/train)."""

from __future__ import annotations

import pytest


@pytest.fixture
def one_thread():
    """Two cores shared by many processes: one intra-op torch thread avoids oversubscription stalls.

    Opt-in (``pytestmark = pytest.mark.usefixtures("one_thread")``), so that tests which never touch
    torch do not import it.
    """
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
