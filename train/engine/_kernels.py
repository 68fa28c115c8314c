"""The tuple engine's numba base: whether numba is there, the compile options, OpenCV's bilinear weights.

The compiled passes live next to the code they must match: :mod:`.optics_kernels` (the optics
tail), :mod:`.ca_kernels` (lateral CA + vignetting), :mod:`.weights_kernels` (solid-angle weights
and the normalisations), :mod:`.covis_kernels` (Eq. 1), :mod:`.bucket_kernels` (the bucket resize),
:mod:`.resample.exact_map` (the camera maps; every model's own kernels are in
:mod:`lenscope.camera_models.compiled`), :mod:`.resample.lattice_pass`, :mod:`.resample.view_pass`
and :mod:`.resample.panorama_lookups` (the lattice, the view pass and its lookups).
``AVAILABLE`` is False when numba does not import; callers then take the numpy path (each pass
keeps a numpy twin, the reference it is tested against bit for bit).
"""

from __future__ import annotations

import numpy as np

try:  # numba is in the ``train`` extra; without it the numpy reference path runs
    import numba as _nb

    AVAILABLE = True
except Exception:  # pragma: no cover - exercised only without numba
    _nb = None
    AVAILABLE = False

if AVAILABLE:
    #: every pass's compile options: cached on disk, the GIL released, numpy's float semantics
    jit = _nb.njit(cache=True, nogil=True, error_model="numpy")
    #: the same for helpers inlined into their callers (no compiled code of their own)
    jit_inline = _nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")

    @jit_inline
    def table_weights(ax, ay):
        """OpenCV's INTER_LINEAR table weights ``(1 - a_y)(1 - a_x), (1 - a_y) a_x, a_y (1 - a_x),
        a_y a_x`` for float32 fractions in 1/32 steps (exact in float32): the bilinear weights of
        every lookup here that reproduces cv2.remap / cv2.warpAffine."""
        one = np.float32(1.0)
        return (one - ay) * (one - ax), (one - ay) * ax, ay * (one - ax), ay * ax
