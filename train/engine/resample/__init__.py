"""Panorama -> any camera model: resample an equirectangular render through a target camera.

For a target camera and the rotation ``R`` from its camera frame to the panorama's camera frame,
the pixel (u, v) of the target sees the ray ``r = R @ unproject(u, v)``; its panorama coordinates
follow docs/conventions.md (``lon = atan2(x, z)``, ``lat = asin(-y)``,
``u_e = W (lon / 2pi + 0.5) - 0.5``, ``v_e = H (0.5 - lat / pi) - 0.5``).

Speed: the map (u, v) -> (u_e, v_e) is smooth except at the seam (lon = +-pi), around the poles
and where the camera's valid area ends. It is computed exactly on a coarse lattice (every ``step``
pixels, plus the cell centres and edge midpoints) and bilinearly interpolated in between; one
lattice serves the 1x and the 2x grid (:func:`supersampled_maps`). Seam cells are interpolated in a
longitude whose cut is half a turn away and wrapped back per pixel; 2x cells that miss the
tolerance but are smooth are refined from exact 1x samples; cells that mix valid and invalid
samples, hold a pole, or miss by more are evaluated exactly at every pixel, in one batch
(docs/tuples.md gives the error bounds). The panorama is padded once (one wrapped column each
side, one row above and below taken from the same row half a turn away in longitude), so bilinear
lookups wrap in longitude and cross the poles correctly.

RGB is bilinear; depth and mask take the nearest panorama pixel (no blending across depth edges;
radial depth is invariant under rotations about the optical centre, so it stays exact). With
``supersample=2`` RGB is rendered at twice the resolution and reduced by the 2x2 box mean. Depth,
mask and rays are the ground truth of each pixel's *centre* ray by default (looked up on the 1x
grid, so ``depth * rays`` is the exact surface point and the check costs a quarter); with
``depth_mode="supersample"`` depth and mask are rendered at 2x too and reduced valid-aware (a
pixel is valid when at least two of its four samples are; its depth is their mean when they agree
within 5 %, else their lower median, one of the samples), never blending across an edge.

There are two paths with the same result: the CPU's (:func:`resample`: the compiled view pass where
numba is installed, else numpy, each with OpenCV's lookups) and torch ``grid_sample`` on any
device, CUDA included (:func:`resample_torch`).

Parts: :mod:`.panorama` (the padded panorama and the direction -> panorama-pixel mapping),
:mod:`.lattice` (the exact per-pixel map and the lattice accelerator, numpy), the compiled
passes (numba): :mod:`.exact_map` (every model's exact map), :mod:`.lattice_pass` (the lattice and
its cell modes), :mod:`.view_pass` (a whole view's maps, validity, rays and depth in one pass) and
:mod:`.panorama_lookups` (its OpenCV-exact lookups), :mod:`.cpu` (the lookups: the compiled pass + OpenCV's remap, or numpy
+ OpenCV), :mod:`.gpu` (the torch lookups, any device) and :mod:`.labels` (normals, ids and albedo
through the same maps: nearest at the depth's pixel, albedo bilinear at the pixel centres).
"""

from lenscope.train.engine.resample.cpu import downsample_depth2, resample
from lenscope.train.engine.resample.gpu import labels_to_torch, panorama_to_torch, resample_torch
from lenscope.train.engine.resample.lattice import supersampled_maps, view_maps
from lenscope.train.engine.resample.panorama import Panorama, prepare_panorama, rays_to_equirect, rotate_rows

__all__ = ["Panorama", "downsample_depth2", "labels_to_torch", "panorama_to_torch",
           "prepare_panorama", "rays_to_equirect", "resample", "resample_torch", "rotate_rows",
           "supersampled_maps", "view_maps"]
