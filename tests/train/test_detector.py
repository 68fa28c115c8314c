"""The panorama detector (Appendix C) on ray-cast box rooms: equirectangular panoramas (native 2:1
and squeezed), pinhole views and circular fisheyes with black corners."""

import numpy as np

from lenscope.train.box_rooms import BoxRoom, box_room_view, random_pose
from lenscope.train.detector import detect_panorama, edge_guard, pole_ratio, seam_ratio


def _views(seed, n):
    rng = np.random.default_rng(seed)
    out = {"pano": [], "pano_squeezed": [], "pinhole": [], "fisheye": []}
    for _ in range(n):
        room = BoxRoom.random(rng)
        level = random_pose(rng, room, pitch_deg=0.0, roll_deg=0.0)
        tilted = random_pose(rng, room)
        as8 = lambda v: (v["rgb"] * 255 + 0.5).astype(np.uint8)  # noqa: E731
        out["pano"].append(as8(box_room_view(room, level, "equirect", 128, 256, 360.0)))
        out["pano_squeezed"].append(as8(box_room_view(room, level, "equirect", 112, 112, 360.0)))
        out["pinhole"].append(as8(box_room_view(room, tilted, "pinhole", 120, 160, rng.uniform(50, 100))))
        out["fisheye"].append(as8(box_room_view(room, tilted, "fisheye", 128, 128, rng.uniform(150, 200))))
    return out


def test_flags_panoramas_and_not_pinholes_or_fisheyes():
    """200 views of 50 random rooms with the paper's thresholds (not tuned to these rooms). A strongly
    textured ceiling close above the camera can lift rho_pole over 0.55, so up to 2 misses in 100 are
    allowed (the counts are in the message); false alarms are not."""
    views = _views(0, 50)
    flags = {k: [detect_panorama(im).is_pano for im in v] for k, v in views.items()}
    misses = flags["pano"].count(False) + flags["pano_squeezed"].count(False)
    alarms = flags["pinhole"].count(True) + flags["fisheye"].count(True)
    report = f"misses {misses}/100 panoramas, false alarms {alarms}/100 pinhole+fisheye views"
    assert misses <= 2, report
    assert alarms == 0, report


def test_cues_by_hand():
    h, w = 128, 64
    # columns with a linear ramp in x: adjacent MAE = 1/64, seam |63/64 - 0| = 63/64 -> rho_seam = 63
    ramp = np.tile((np.arange(w) / w)[None, :, None], (h, 1, 3)).astype(np.float32)
    assert np.isclose(seam_ratio(ramp), 63.0, rtol=1e-4)
    # constant top/bottom bands, textured middle -> rho_pole = 0
    img = np.tile(((np.arange(w) % 2) * 0.5)[None, :, None], (h, 1, 3)).astype(np.float32)
    img[:8] = 0.3
    img[-8:] = 0.6
    assert pole_ratio(img) < 1e-5
    # the same texture everywhere -> rho_pole = 1
    assert np.isclose(pole_ratio(np.tile(((np.arange(w) % 2) * 0.5)[None, :, None], (h, 1, 3))), 1.0)
    # black left strip in every row of the central half -> eta = 0; all lit -> 1
    lit = np.full((h, w, 3), 0.5, np.float32)
    assert edge_guard(lit) == 1.0
    lit[:, :1] = 0.0
    assert edge_guard(lit) == 0.0
    # half of the central rows dark on the right: eta = 0.5
    lit = np.full((h, w, 3), 0.5, np.float32)
    lit[32:64, -1] = 0.0
    assert edge_guard(lit) == 0.5


def test_guard_rejects_a_black_cornered_image_whose_ratios_pass():
    fish = _views(3, 1)["fisheye"][0]
    d = detect_panorama(fish)
    assert d.eta < 0.5 and not d.is_pano
