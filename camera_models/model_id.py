"""The camera-model ids of the compiled kernels (:mod:`.compiled`, :meth:`.CameraModel.kernel_params`)."""

from __future__ import annotations

import enum

import numpy as np


class ModelId(enum.IntEnum):
    """Which model a compiled kernel evaluates; its value is what the kernels branch on."""

    PINHOLE = 0
    OPENCV = 1
    MEI = 2
    EUCM = 3
    FISHEYE624 = 4
    #: the spherical models: SphericalCrop and Equirectangular (a lon/lat window)
    SPHERICAL = 5


#: what :meth:`~lenscope.camera_models.base.CameraModel.kernel_params` gives: the model id, its float64
#: parameters, a table and the table's step (the tables unused by a model are one zero each)
KernelParams = tuple[ModelId, np.ndarray, np.ndarray, np.ndarray]


def no_table() -> np.ndarray:
    """The placeholder of a table a model's kernels do not read."""
    return np.zeros(1)
