"""Fixtures of the camera-model tests: ``camera`` runs a test once per model."""

import pytest

from cm_helpers import CASES


@pytest.fixture(params=sorted(CASES), ids=sorted(CASES))
def camera(request):
    return CASES[request.param]
