"""The exact per-pixel map of a camera into a panorama and the lattice that interpolates it
(seam, pole and rim cells evaluated exactly; the package docstring gives the rules)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from lenscope.train.engine import _kernels, weights_kernels
from lenscope.train.engine.resample import exact_map
from lenscope.train.engine.resample.panorama import rays_to_equirect, rotate_rows

#: refine a 2x cell from exact 1x samples when its predicted error is below this share of the tolerance
REFINE_SAFETY = 0.5


def _exact_map(camera: Any, R: np.ndarray, pix: np.ndarray, W: int, H: int):
    """Exact (u_e, v_e, valid, camera-frame rays) at pixel coordinates ``pix`` (..., 2).

    The compiled map (``exact_map.exact_map``: one pass per point, every model's unproject) when
    numba is there and knows the model, else this numpy chain (its reference)."""
    out = exact_map.exact_map(camera, R, pix, W, H)
    if out is not None:
        return out
    return _exact_map_numpy(camera, R, pix, W, H)


def _exact_map_numpy(camera: Any, R: np.ndarray, pix: np.ndarray, W: int, H: int):
    """The numpy reference of :func:`_exact_map`."""
    cam_rays, valid = camera.unproject(pix)
    cam_rays = np.asarray(cam_rays, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool) & np.isfinite(cam_rays).all(-1)
    cam_rays = np.where(valid[..., None], cam_rays, np.array([0.0, 0.0, 1.0]))
    rays = rotate_rows(cam_rays, R)
    rays = rays / np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), 1e-12)
    ue, ve = rays_to_equirect(rays, W, H)
    return ue, ve, valid, cam_rays


def _wrap_du(a: np.ndarray, W: int) -> np.ndarray:
    """|a| modulo a full turn of ``W`` panorama px (the shortest way round)."""
    return np.abs(np.mod(a + 0.5 * W, W) - 0.5 * W)


def _alt_u(u: np.ndarray, W: int) -> np.ndarray:
    """Longitude coordinate with the cut moved half a turn (to lon = 0): continuous across lon = +-pi."""
    return np.where(u < 0.5 * W - 0.5, u + W, u)


@dataclass
class _Lattice:
    """Exact samples on a coarse lattice (every ``step`` px of the base grid, one beyond each edge)
    and, per coarse cell, the interpolation error bounds (module docstring)."""

    step: int
    w: int
    h: int
    coarse: np.ndarray  #: (my, mx, C) float32 channels u, v, u_alt[, rx, ry, rz]
    seam: np.ndarray  #: (my-1, mx-1) cells interpolated through u_alt
    struct_bad: np.ndarray  #: cells that mix valid and invalid samples (always exact)
    geo_bad: np.ndarray  #: cells reaching beyond the pole latitude or crossing both cuts (exact for maps)
    both_cut: np.ndarray  #: cells crossing both longitude cuts (they hold a pole)
    all_valid: np.ndarray
    err: np.ndarray  #: panorama px
    rerr: np.ndarray | None  #: radians
    tol_ray: float
    nodes_u: np.ndarray  #: (my, mx) float64 exact u_e at the lattice nodes (no map_offset)
    nodes_v: np.ndarray  #: (my, mx) float64 exact v_e
    node_rays: np.ndarray  #: (my, mx, 3) float64 camera-frame rays ((0, 0, 1) where invalid)


def _lattice(camera: Any, R: np.ndarray, W: int, H: int, step: int, pole_deg: float,
             want_rays: bool, tol_ray: float | None, map_offset: float = 0.0) -> _Lattice:
    w, h = int(camera.width), int(camera.height)
    nx, ny = -(-w // step), -(-h // step)
    off = (step - 1) / 2.0
    xs = (np.arange(-1, nx + 1) * step + off).astype(np.float64)
    ys = (np.arange(-1, ny + 1) * step + off).astype(np.float64)
    mx, my = len(xs), len(ys)
    xc, yc = 0.5 * (xs[:-1] + xs[1:]), 0.5 * (ys[:-1] + ys[1:])
    lattices = [np.meshgrid(xs, ys), np.meshgrid(xc, yc), np.meshgrid(xc, ys), np.meshgrid(xs, yc)]
    pts = np.concatenate([np.stack(g, -1).reshape(-1, 2) for g in lattices])
    ue_a, ve_a, va_a, ra_a = _exact_map(camera, R, pts, W, H)
    sizes = [(my, mx), (my - 1, mx - 1), (my, mx - 1), (my - 1, mx)]
    parts, o = [], 0
    for s in sizes:
        n = s[0] * s[1]
        parts.append((ue_a[o:o + n].reshape(s), ve_a[o:o + n].reshape(s), va_a[o:o + n].reshape(s),
                      ra_a[o:o + n].reshape(*s, 3)))
        o += n
    (ue, ve, va, ra), (cu, cv, cva, cra), (hu, hv, hva, hra), (vu, vv, vva, vra) = parts
    corner_a = np.stack([va[:-1, :-1], va[:-1, 1:], va[1:, :-1], va[1:, 1:]])
    checks_a = np.stack([cva, hva[:-1], hva[1:], vva[:, :-1], vva[:, 1:]])
    all_valid = corner_a.all(0) & checks_a.all(0)
    none_valid = ~corner_a.any(0) & ~checks_a.any(0)
    struct_bad = ~(all_valid | none_valid)

    def span(u):
        c = np.stack([u[:-1, :-1], u[:-1, 1:], u[1:, :-1], u[1:, 1:]])
        return c.max(0) - c.min(0)

    ua = _alt_u(ue, W)
    seam = span(ue) > W / 4.0
    both_cut = seam & (span(ua) > W / 4.0)  # a pole inside the cell (or a cell wider than a quarter turn)
    geo_bad = both_cut.copy()
    corner_v = np.stack([ve[:-1, :-1], ve[:-1, 1:], ve[1:, :-1], ve[1:, 1:]])
    pole_v = H * (0.5 - np.radians(pole_deg) / np.pi) - 0.5
    geo_bad |= (corner_v.min(0) < pole_v) | (corner_v.max(0) > H - 1 - pole_v)

    def cell_err(u):
        def lerp(a, b, eu, ev):
            return np.hypot(_wrap_du(0.5 * (a[0] + b[0]) - eu, W), 0.5 * (a[1] + b[1]) - ev)
        e = np.hypot(_wrap_du(0.25 * (u[:-1, :-1] + u[:-1, 1:] + u[1:, :-1] + u[1:, 1:]) - cu, W),
                     0.25 * (ve[:-1, :-1] + ve[:-1, 1:] + ve[1:, :-1] + ve[1:, 1:]) - cv)
        e = np.maximum(e, lerp((u[:-1, :-1], ve[:-1, :-1]), (u[:-1, 1:], ve[:-1, 1:]), hu[:-1], hv[:-1]))
        e = np.maximum(e, lerp((u[1:, :-1], ve[1:, :-1]), (u[1:, 1:], ve[1:, 1:]), hu[1:], hv[1:]))
        e = np.maximum(e, lerp((u[:-1, :-1], ve[:-1, :-1]), (u[1:, :-1], ve[1:, :-1]), vu[:, :-1], vv[:, :-1]))
        return np.maximum(e, lerp((u[:-1, 1:], ve[:-1, 1:]), (u[1:, 1:], ve[1:, 1:]), vu[:, 1:], vv[:, 1:]))

    err = cell_err(ue)
    if seam.any():
        err = np.where(seam, cell_err(ua), err)
    err = np.where(np.isfinite(err), err, np.inf)
    rerr = None
    if want_rays:
        if tol_ray is None:
            both = va[:, :-1] & va[:, 1:]
            step_ang = np.linalg.norm(ra[:, 1:] - ra[:, :-1], axis=-1)[both]
            tol_ray = 0.05 * float(np.median(step_ang)) / step if step_ang.size else 1e-4

        def ang(a, b):
            n = np.linalg.norm(a, axis=-1)
            return np.sqrt(np.maximum(0.0, 1.0 - (np.einsum("...i,...i", a, b) / np.maximum(n, 1e-12)) ** 2))
        rerr = ang(ra[:-1, :-1] + ra[:-1, 1:] + ra[1:, :-1] + ra[1:, 1:], cra)
        rerr = np.maximum(rerr, ang(ra[:-1, :-1] + ra[:-1, 1:], hra[:-1]))
        rerr = np.maximum(rerr, ang(ra[1:, :-1] + ra[1:, 1:], hra[1:]))
        rerr = np.maximum(rerr, ang(ra[:-1, :-1] + ra[1:, :-1], vra[:, :-1]))
        rerr = np.maximum(rerr, ang(ra[:-1, 1:] + ra[1:, 1:], vra[:, 1:]))
    ch = [ue + map_offset, ve + map_offset, ua] + ([ra[..., 0], ra[..., 1], ra[..., 2]] if want_rays else [])
    coarse = np.ascontiguousarray(np.stack(ch, -1).astype(np.float32))
    return _Lattice(step, w, h, coarse, seam, struct_bad, geo_bad, both_cut, all_valid, err, rerr, float(tol_ray or 0.0),
                    ue, ve, np.ascontiguousarray(ra))


def _cell_index(n: int, factor: int, step: int) -> np.ndarray:
    """Coarse cell (padded lattice index) of each of ``n * factor`` fine pixels."""
    x = (np.arange(n * factor) + 0.5) / factor - 0.5
    return (np.floor((x - (step - 1) / 2.0) / step)).astype(np.int64) + 1


def _expand(cells: np.ndarray, iv: np.ndarray, iu: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(cells[iv][:, iu])


def _cell_pixels(cells: np.ndarray, iv: np.ndarray, iu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of every fine pixel inside the marked coarse ``cells``, generated from the cell
    list (``iv``, ``iu``: the monotone cell index of each fine row / column); cell by cell, each
    cell row-major."""
    cy, cx = np.nonzero(cells)
    r0 = np.searchsorted(iv, cy, "left")
    r1 = np.searchsorted(iv, cy, "right")
    c0 = np.searchsorted(iu, cx, "left")
    c1 = np.searchsorted(iu, cx, "right")
    hs, ws = r1 - r0, c1 - c0
    n = hs * ws
    keep = n > 0
    r0, c0, ws, n = r0[keep], c0[keep], ws[keep], n[keep]
    k = np.repeat(np.arange(len(n)), n)
    local = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    return r0[k] + local // ws[k], c0[k] + local % ws[k]


def _upsample(lat: _Lattice, W: int, factor: int, channels: slice):
    """Bilinear upsampling of lattice channels to the grid ``factor`` times the base grid (cropped)."""
    s = lat.step * factor
    my, mx = lat.coarse.shape[:2]
    c = np.ascontiguousarray(lat.coarse[..., channels])
    fine = cv2.resize(c, (mx * s, my * s), interpolation=cv2.INTER_LINEAR)
    if fine.ndim == 2:
        fine = fine[..., None]
    return fine[s:s + lat.h * factor, s:s + lat.w * factor]


def _bad_cells(lat: _Lattice, tol_px: float, want_maps: bool, want_rays: bool) -> np.ndarray:
    bad = lat.struct_bad.copy()
    if want_maps:
        bad |= lat.geo_bad | (lat.all_valid & ~(lat.err <= tol_px))
    if want_rays:
        bad |= lat.all_valid & ~(lat.rerr <= lat.tol_ray)
    return bad


def _refine_cells(lat: _Lattice, bad2: np.ndarray, tol2_px: float) -> np.ndarray:
    """The 2x cells that miss the tolerance but are smooth (valid, no pole, and so is the 1 px ring
    around them: every neighbour cell is valid and holds no pole) and whose error scaled by
    (1 / step)^2 stays within ``REFINE_SAFETY`` of it: bilinear from exact 1x pixel centres."""
    smooth = lat.all_valid & ~lat.both_cut
    inner = cv2.erode(smooth.astype(np.uint8), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return bad2 & inner & (lat.err <= REFINE_SAFETY * tol2_px * lat.step * lat.step)


def cell_modes(lat: _Lattice, tol1_px: float, tol2_px: float, want_rays: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per lattice cell, how the compiled view pass (``view_pass.fused_view``) fills it: ``(m1, m2)`` int8
    (my - 1, mx - 1). ``m1`` (1x centre maps, validity, rays at ``tol1_px`` / the ray tolerance):
    0 interpolated (every sample valid), 1 invalid (no sample valid), 2 exact. ``m2`` (the 2x
    samples at ``tol2_px``): the same, and 3 refined from exact 1x centres (:func:`_refine_cells`)."""
    bad1 = _bad_cells(lat, tol1_px, True, want_rays)
    bad2 = _bad_cells(lat, tol2_px, True, False)
    base = np.where(lat.all_valid, 0, 1).astype(np.int8)
    m1 = np.where(bad1, np.int8(2), base)
    m2 = np.where(bad2, np.int8(2), base)
    m2[_refine_cells(lat, bad2, tol2_px)] = 3
    return np.ascontiguousarray(m1), np.ascontiguousarray(m2)


def _grid_maps(lat: _Lattice, camera: Any, R: np.ndarray, W: int, H: int, factor: int, tol_px: float,
               want_maps: bool, want_rays: bool, map_offset: float, bad: np.ndarray | None = None):
    """Maps (and rays) on the grid ``factor`` x the lattice's base grid; returns
    ``(muv, valid, rays, fix_pixels, fix_target)`` with the exact-fix pixels not yet filled."""
    h, w = lat.h * factor, lat.w * factor
    if bad is None:
        bad = _bad_cells(lat, tol_px, want_maps, want_rays)
    iu = _cell_index(lat.w, factor, lat.step)
    iv = _cell_index(lat.h, factor, lat.step)
    muv = rays = None
    if want_maps:
        muv = _upsample(lat, W, factor, slice(0, 2))  # the lattice carries map_offset already
        seam = lat.seam & ~bad
        if seam.any():
            # seam cells: the longitude with the cut half a turn away, wrapped back per pixel
            rs_, cs_ = _cell_pixels(seam, iv, iu)
            ua = _upsample(lat, W, factor, slice(2, 3))[rs_, cs_, 0]
            muv[rs_, cs_, 0] = np.mod(ua + np.float32(0.5), np.float32(W)) + np.float32(map_offset - 0.5)
    if want_rays:
        rays = _upsample(lat, W, factor, slice(3, 6))
        if _kernels.AVAILABLE:
            rays = weights_kernels.normalise_rows(np.ascontiguousarray(rays))
        else:
            x, y, z = rays[..., 0], rays[..., 1], rays[..., 2]
            inv = np.float32(1.0) / np.maximum(np.sqrt(x * x + y * y + z * z), np.float32(1e-12))
            rays = rays * inv[..., None]
    valid = np.ones((h, w), dtype=bool) if lat.all_valid.all() else _expand(lat.all_valid, iv, iu)
    rows = cols = None
    if bad.any():
        rows, cols = _cell_pixels(bad, iv, iu)
    return muv, valid, rays, rows, cols


def _fill_exact(camera: Any, R: np.ndarray, W: int, H: int, jobs: list) -> int:
    """Evaluate every pending exact pixel of ``jobs`` (muv, valid, rays, rows, cols, factor, offset)
    in one batch through the base camera (pixel centres of a ``factor`` grid map to base pixel
    ``(x + 0.5) / factor - 0.5``)."""
    pix, n = [], 0
    for muv, valid, rays, rows, cols, factor, off in jobs:
        if rows is None:
            continue
        p = np.stack([cols, rows], -1).astype(np.float64)
        if factor != 1:
            p = (p + 0.5) / factor - 0.5
        pix.append(p)
    if not pix:
        return 0
    allp = np.concatenate(pix)
    eu, ev, eva, er = _exact_map(camera, R, allp, W, H)
    o = 0
    for muv, valid, rays, rows, cols, factor, off in jobs:
        if rows is None:
            continue
        k = len(rows)
        sl = slice(o, o + k)
        if muv is not None:
            muv[rows, cols, 0] = eu[sl] + off
            muv[rows, cols, 1] = ev[sl] + off
        valid[rows, cols] = eva[sl]
        if rays is not None:
            rays[rows, cols] = er[sl]
        o += k
        n += k
    return n


def view_maps(camera: Any, R: np.ndarray, pano_width: int, pano_height: int, step: int = 8,
              tol_px: float = 0.1, tol_ray: float | None = None, pole_deg: float = 80.0, exact: bool = False,
              want_rays: bool = False, want_maps: bool = True, map_offset: float = 0.0):
    """Lookup maps of a target camera into an equirect panorama, and optionally its ray grid.

    ``R`` (3, 3) rotates target-camera rays into the panorama frame. Returns ``(map_uv, valid,
    rays)``: float32 (h, w, 2) panorama pixel coordinates plus ``map_offset`` (1 for the padded
    panorama; a ``cv2.remap`` map as it is), the camera's valid area (h, w) bool, and (when
    ``want_rays``) the unit rays (h, w, 3) float32 in the camera frame (else None). Coarse path:
    exact values on a lattice every ``step`` px (one extra sample beyond each edge), bilinear in
    between (``cv2.resize``, float weights), exact in every cell whose centre or edge midpoints
    miss by more than ``tol_px`` panorama px / ``tol_ray`` rad (default: 0.05 of the camera's
    median angular pixel pitch), that reaches beyond ``pole_deg`` latitude, or mixes valid and
    invalid samples. Cells crossing the seam (lon = +-pi) are interpolated in a longitude with the
    cut half a turn away and wrapped back per pixel. ``exact=True`` evaluates every pixel (the
    reference the coarse path is tested against).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"R must be (3, 3), got {R.shape}")
    w, h = int(camera.width), int(camera.height)
    W, H = int(pano_width), int(pano_height)
    nx, ny = -(-w // step), -(-h // step)
    if exact or (nx + 2) * (ny + 2) * 4 >= w * h:
        return _exact_grid(camera, R, W, H, want_rays, want_maps, map_offset)
    lat = _lattice(camera, R, W, H, step, pole_deg, want_rays, tol_ray, map_offset)
    muv, valid, rays, rows, cols = _grid_maps(lat, camera, R, W, H, 1, tol_px, want_maps, want_rays, map_offset)
    _fill_exact(camera, R, W, H, [(muv, valid, rays, rows, cols, 1, map_offset)])
    if want_rays and not valid.all():
        rays[~valid] = 0.0
    return muv, valid, rays


def _exact_grid(camera: Any, R: np.ndarray, W: int, H: int, want_rays: bool, want_maps: bool, map_offset: float):
    w, h = int(camera.width), int(camera.height)
    gu, gv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    ue, ve, valid, rays = _exact_map(camera, R, np.stack([gu, gv], -1), W, H)
    muv = np.stack([ue + map_offset, ve + map_offset], -1).astype(np.float32) if want_maps else None
    if want_rays:
        rays = np.where(valid[..., None], rays, 0.0).astype(np.float32)
    return muv, valid, (rays if want_rays else None)


def supersampled_maps(camera: Any, R: np.ndarray, pano_width: int, pano_height: int, step: int = 4,
                      tol1_px: float = 0.25, tol2_px: float = 0.1, want_rays: bool = False,
                      map_offset: float = 0.0, exact: bool = False, pole_deg: float = 80.0):
    """Maps at the camera's grid and at twice its resolution from ONE coarse lattice.

    The lattice is every ``step`` px of the camera's own grid (``2 step`` px of the 2x grid); the
    2x grid's pixel (U, V) is the base position ((U + 0.5)/2 - 0.5, (V + 0.5)/2 - 0.5), the
    same ray as ``camera.resized(2w, 2h)`` there. Returns ``(muv1, valid1, rays1, muv2, valid2)``
    with the tolerances of :func:`view_maps` (``tol1_px`` at 1x, ``tol2_px`` at 2x); the exact
    cells of both grids are evaluated in one batch. ``exact=True``: every pixel exact.
    """
    R = np.asarray(R, dtype=np.float64)
    W, H = int(pano_width), int(pano_height)
    w, h = int(camera.width), int(camera.height)
    nx, ny = -(-w // step), -(-h // step)
    if exact or (nx + 2) * (ny + 2) * 4 >= w * h:
        m1, v1, r1 = _exact_grid(camera, R, W, H, want_rays, True, map_offset)
        m2, v2, _ = _exact_grid(camera.resized(2 * w, 2 * h), R, W, H, False, True, map_offset)
        return m1, v1, r1, m2, v2
    lat = _lattice(camera, R, W, H, step, pole_deg, want_rays, None, map_offset)
    m1, v1, r1, rows1, cols1 = _grid_maps(lat, camera, R, W, H, 1, tol1_px, True, want_rays, map_offset)
    # 2x cells that miss the tolerance but are smooth (no pole, no validity edge) are refined
    # instead of evaluated at every 2x pixel: bilinear from the exact 1x pixel centres around
    # them, whose interpolation error is the cell's error scaled by (1 / step)^2.
    bad2 = _bad_cells(lat, tol2_px, True, False)
    refine = _refine_cells(lat, bad2, tol2_px)
    m2, v2, _, rows2, cols2 = _grid_maps(lat, camera, R, W, H, 2, tol2_px, True, False, map_offset, bad=bad2 & ~refine)
    # exact 1x pixels (padded 1x grid): the 1x output's exact cells, the refine cells, and the 1 px
    # ring around them where it is neither good at the 2x tolerance nor inside the image
    need = np.zeros((h + 2, w + 2), dtype=bool)
    if rows1 is not None:
        need[rows1 + 1, cols1 + 1] = True
    iu1, iv1 = _cell_index(w, 1, step), _cell_index(h, 1, step)
    has_refine = bool(refine.any())
    if has_refine:
        rpx = np.zeros((h + 2, w + 2), dtype=np.uint8)
        rpx[1:-1, 1:-1] = _expand(refine, iv1, iu1)
        good = np.zeros((h + 2, w + 2), dtype=bool)
        good[1:-1, 1:-1] = _expand(lat.all_valid & ~bad2, iv1, iu1)
        need |= cv2.dilate(rpx, np.ones((3, 3), np.uint8)).astype(bool) & ~good
    rr, cc = np.nonzero(need)
    pix = [np.stack([cc - 1, rr - 1], -1).astype(np.float64)]
    if rows2 is not None:
        pix.append((np.stack([cols2, rows2], -1).astype(np.float64) + 0.5) / 2.0 - 0.5)
    n = sum(len(p) for p in pix)
    if n:
        eu, ev, eva, er = _exact_map(camera, R, np.concatenate(pix), W, H)
        k1 = len(rr)
        inside = (rr >= 1) & (rr <= h) & (cc >= 1) & (cc <= w)
        ri, ci = rr[inside] - 1, cc[inside] - 1
        m1[ri, ci, 0] = eu[:k1][inside] + map_offset
        m1[ri, ci, 1] = ev[:k1][inside] + map_offset
        v1[ri, ci] = eva[:k1][inside]
        if want_rays:
            r1[ri, ci] = er[:k1][inside]
        if rows2 is not None:
            m2[rows2, cols2, 0] = eu[k1:] + map_offset
            m2[rows2, cols2, 1] = ev[k1:] + map_offset
            v2[rows2, cols2] = eva[k1:]
        if has_refine:
            # 2x refine pixels: bilinear from the 1x map (exact in and, where needed, around the
            # refined cells; within the 2x tolerance in good cells), weights 1/4 and 3/4
            g = np.zeros((h + 2, w + 2, 3), dtype=np.float32)
            g[1:-1, 1:-1, :2] = m1 - np.float32(map_offset)
            out = ~inside
            g[rr[out], cc[out], 0] = eu[:k1][out]
            g[rr[out], cc[out], 1] = ev[:k1][out]
            g[..., 2] = _alt_u(g[..., 0], W)
            f = cv2.resize(g, (2 * (w + 2), 2 * (h + 2)), interpolation=cv2.INTER_LINEAR)[2:2 + 2 * h, 2:2 + 2 * w]
            fr, fc = _cell_pixels(refine, _cell_index(h, 2, step), _cell_index(w, 2, step))
            fu, fv, fa = f[fr, fc, 0], f[fr, fc, 1], f[fr, fc, 2]
            # near the seam the alternative longitude (cut half a turn away) is the continuous one:
            # keep whichever candidate is nearer (mod W) to the nearest 1x neighbour
            fa = np.mod(fa + np.float32(0.5), np.float32(W)) - np.float32(0.5)
            ref = g[np.floor((fr + 0.5) / 2.0 - 0.5).astype(np.int64) + 1,
                    np.floor((fc + 0.5) / 2.0 - 0.5).astype(np.int64) + 1, 0]
            fu = np.where(_wrap_du(fa - ref, W) < _wrap_du(fu - ref, W), fa, fu)
            m2[fr, fc, 0] = fu + np.float32(map_offset)
            m2[fr, fc, 1] = fv + np.float32(map_offset)
    if want_rays and not v1.all():
        weights_kernels.zero_outside(r1, v1)
    return m1, v1, r1, m2, v2
