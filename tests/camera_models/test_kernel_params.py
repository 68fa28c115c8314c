"""The camera models' compiled-kernel parameters (``kernel_params``) and the optional numba import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from lenscope.camera_models import compiled
from lenscope.camera_models.model_id import ModelId

from cm_helpers import CASES

IDS = {"pinhole": ModelId.PINHOLE, "opencv": ModelId.OPENCV, "fisheye624": ModelId.FISHEYE624,
       "eucm": ModelId.EUCM, "mei": ModelId.MEI, "spherical_crop": ModelId.SPHERICAL,
       "equirectangular": ModelId.SPHERICAL}


def test_importing_the_camera_models_does_not_import_numba() -> None:
    code = "import sys, lenscope.camera_models\nassert 'numba' not in sys.modules, 'numba imported'\n"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_model_names_its_kernel_and_parameters(name: str) -> None:
    cam = CASES[name]
    if name in ("spherical_crop", "equirectangular") and not compiled.AVAILABLE:
        assert cam.kernel_params() is None  # its tables come from the kernels' own sin / cos
        return
    model, p, table, step = cam.kernel_params()
    assert model is IDS[name] and isinstance(model, ModelId)
    assert all(a.dtype == np.float64 and a.ndim == 1 for a in (p, table, step))
    assert np.isfinite(p[:4]).all()
    if name == "fisheye624":  # theta at uniform r_d steps: increasing from 0 to the invertible limit
        assert table[0] == 0.0 and np.all(np.diff(table) > 0) and table[-1] == pytest.approx(cam.theta_limit)


def test_the_kernel_ids_are_the_enum_values() -> None:
    assert (compiled.PINHOLE, compiled.OPENCV, compiled.MEI, compiled.EUCM, compiled.FISHEYE624,
            compiled.SPHERICAL) == tuple(int(m) for m in ModelId) == tuple(range(6))
