"""The background channel: a registered background of the places seen, and its vote in the channel sum."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.focus.background import BackgroundMosaic, chroma_planes
from hybridfocus.focus.change import sum_channels
from hybridfocus.focus.interpreter import Interpretation
from hybridfocus.types import FocusPoint

F = 4  # the reduced images' factor


def _world(seed: int = 0, size: int = 900) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = cv2.GaussianBlur(rng.random((size, size)).astype(np.float32) * 255, (0, 0), 2.5)
    return cv2.normalize(w, None, 0, 255, cv2.NORM_MINMAX)


def _view(world: np.ndarray, centre_xy, zoom=1.0, angle_deg=0.0, wh=(160, 120)) -> np.ndarray:
    """The reduced grey view of ``world`` centred at ``centre_xy`` (world pixels), turned and zoomed."""
    w, h = wh
    m = cv2.getRotationMatrix2D((float(centre_xy[0]), float(centre_xy[1])), angle_deg, zoom)
    m[:, 2] += np.array([w / 2 - centre_xy[0], h / 2 - centre_xy[1]])
    return cv2.warpAffine(world, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def _drift(n=24, speed=2.0, zoom_amp=0.03, angle_amp=1.5):
    """Views of a drifting camera that sways in heading and altitude (as the survey's), with the
    origins (full-resolution pixels) a shift-only registration gives."""
    world = _world()
    out = []
    for i in range(n):
        cx, cy = 300 + speed * i, 300 + 0.5 * speed * i
        z = 1.0 + zoom_amp * math.sin(i / 4.0)
        a = angle_amp * math.sin(i / 5.0)
        out.append((_view(world, (cx, cy), z, a), np.array([cx - 300, cy - 300]) * F))
    return world, out


def test_the_first_frame_has_no_background_and_a_still_view_scores_low():
    mo = BackgroundMosaic()
    g = _view(_world(), (300, 300))
    first = mo.update(g, None)
    assert first.shape == (15, 20) and np.isnan(first).all()
    again = mo.update(g + np.random.default_rng(1).normal(0, 1, g.shape).astype(np.float32), None)
    assert np.isfinite(again).all() and float(np.nanmax(again)) < 1.5


def test_the_registration_absorbs_the_sway_a_shift_does_not_model():
    """Heading and altitude sway (±1.5°, ±3 %): with the ECC residual the background matches the
    frames; with the shift alone (``ecc_iterations=0``) the textured view looks changed everywhere."""
    _, views = _drift()

    def last_scores(**kw):
        mo = BackgroundMosaic(**kw)
        out = [mo.update(g, o) for g, o in views]
        return np.nanmedian(np.stack(out[-8:]))

    with_ecc, shift_only = last_scores(), last_scores(ecc_iterations=0)
    assert with_ecc < 1.0 and shift_only > 2.0 * with_ecc, (with_ecc, shift_only)


def _patch_cells(shape, world_xywh, centre_xy):
    """The cells (8 reduced px each) a world rectangle covers in the 160x120 view centred at
    ``centre_xy``, and the cells more than one cell away from them."""
    x, y, w, h = world_xywh
    x0, y0 = x - (centre_xy[0] - 80), y - (centre_xy[1] - 60)
    r0, r1, c0, c1 = int(y0 // 8), int(-(-(y0 + h) // 8)), int(x0 // 8), int(-(-(x0 + w) // 8))
    on = np.zeros(shape, bool)
    on[r0:r1, c0:c1] = True
    far = np.ones(shape, bool)
    far[max(0, r0 - 1):r1 + 1, max(0, c0 - 1):c1 + 1] = False
    return on, far


def _patch_ratios(mo: BackgroundMosaic, before: np.ndarray, after: np.ndarray, n: int, score) -> np.ndarray:
    """A drifting camera's ``n`` views of ``before``, whose 50x40 world patch at (320, 330) is
    ``after``'s from frame 10; from frame 11, the patch cells' median score over the largest
    score more than a cell away. ``score(mo, view, origin_px)`` scores a view."""
    ratios = []
    for i in range(n):
        wd = before.copy()
        if i >= 10:
            wd[330:370, 320:370] = after[330:370, 320:370]
        cx, cy = 300 + 1.5 * i, 300 + 0.5 * i
        s = score(mo, _view(wd, (cx, cy)), np.array([cx - 300, cy - 300]) * F)
        if i >= 11:
            on, far = _patch_cells(s.shape, (320, 330, 50, 40), (cx, cy))
            ratios.append(float(np.nanmedian(s[on])) / float(np.nanmax(s[far])))
    return np.array(ratios)


def test_what_appeared_and_stays_still_stays_new_for_tens_of_frames():
    """A patch of other texture (same statistics: camouflaged) appears at a fixed world place at
    frame 10. The background scores its cells well above the rest for the next 21 frames; a plain
    running mean and deviation (outliers learnt at the full rate, unclipped) has lost it ten
    frames after."""
    world = _world()
    other = _world(seed=5)

    def run(**kw):
        return _patch_ratios(BackgroundMosaic(**kw), world, other, 32, lambda mo, g, o: mo.update(g, o))

    slow, plain = run(), run(outlier_rate=0.05, clip_deviation=False)
    assert (slow > 1.5).all() and slow.mean() > 2.5, slow  # 21 frames
    assert plain[10:].mean() < 1.5 and (plain[10:] < slow[10:]).all(), plain


def test_what_appeared_and_stays_still_does_not_pull_the_registration():
    """A bright object (60 x 90 world px, about a fifth of the view) appears at frame 10 of a
    pure drift and stays. It stops moving after one frame but is not the mosaic's background:
    left out of the ECC fit (``fit_outlier_k``) the residual warp stays the identity and the
    cells away from it score as before; fitted (None), it pulls a zoom of about 2 % into the
    warp and the whole view looks changed."""
    world = _world()
    placed = world.copy()
    yy, xx = np.mgrid[:900, :900]
    placed[((xx - 345) / 30.0) ** 2 + ((yy - 330) / 45.0) ** 2 < 1] = 240.0

    def run(k):
        mo = BackgroundMosaic(fit_outlier_k=k)
        linear, far = [], []
        for i in range(40):
            cx, cy = 300 + 2.0 * i, 300 + 0.7 * i
            s = mo.update(_view(placed if i >= 10 else world, (cx, cy)), np.array([cx - 300, cy - 300]) * F)
            if i >= 11:
                linear.append(float(np.abs(mo._residual[:, :2] - np.eye(2)).max()))
                far.append(float(np.nanmedian(s[_patch_cells(s.shape, (315, 285, 60, 90), (cx, cy))[1]])))
        return max(linear), float(np.median(far))

    (lin, far), (lin_fitted, far_fitted) = run(8.0), run(None)
    assert lin < 0.005 and far < 0.5, (lin, far)
    assert lin_fitted > 0.01 and far_fitted > 1.0, (lin_fitted, far_fitted)


def _coloured(world: np.ndarray, bgr) -> np.ndarray:
    """``world``'s texture (40..200 grey levels) in a colour of BGR weights, as float32 BGR."""
    t = 40.0 + world * (160.0 / 255.0)
    return np.dstack([t * bgr[0], t * bgr[1], t * bgr[2]]).astype(np.float32)


def test_what_differs_in_hue_alone_is_new_to_the_colour_background():
    """A patch of the bluish seabed turns green at frame 10 with each pixel's grey level kept
    (Y = 0.299 R + 0.587 G + 0.114 B): the grey background cannot see it, the chroma planes do,
    for the next 20 frames of a drifting camera; a grey scene has no chroma and scores as grey."""
    world = _world()
    blue, green = (1.0, 0.8, 0.6), (0.4, 1.0, 0.5)
    y = lambda c: 0.114 * c[0] + 0.587 * c[1] + 0.299 * c[2]  # noqa: E731
    k = y(blue) / y(green)
    seabed, changed = _coloured(world, blue), _coloured(world, tuple(k * c for c in green))

    def score(mo, view, origin):
        bgr = np.clip(np.rint(view), 0, 255).astype(np.uint8)
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32)
        return mo.update(grey, origin, chroma=chroma_planes(bgr, 1))

    def run(chroma: bool):
        return _patch_ratios(BackgroundMosaic(chroma=chroma), seabed, changed, 31, score)

    colour, grey_only = run(True), run(False)
    assert (colour > 5.0).all(), colour
    assert grey_only.max() < 1.5, grey_only
    grey_img = np.zeros((120, 160), np.uint8)
    assert chroma_planes(grey_img, 1) is None
    planes = chroma_planes(cv2.cvtColor(grey_img + 90, cv2.COLOR_GRAY2BGR), 4)
    assert planes.shape == (2, 30, 40) and np.abs(planes).max() == 0.0
    with pytest.raises(ValueError, match="chroma must have shape"):
        BackgroundMosaic().update(np.zeros((120, 160), np.float32), None, chroma=np.zeros((60, 80, 2), np.float32))


def test_a_change_of_image_size_starts_over_and_bad_input_is_refused():
    mo = BackgroundMosaic()
    mo.update(np.zeros((120, 160), np.float32), None)
    assert np.isnan(mo.update(np.zeros((60, 80), np.float32), None)).all()
    with pytest.raises(ValueError, match="2-D"):
        mo.update(np.zeros((60, 80, 3), np.float32), None)
    for kw, msg in (({"rate": 0.0}, "rate"), ({"outlier_rate": 1.5}, "outlier_rate"), ({"outlier_k": -1}, "outlier_k"),
                    ({"floor_grey": math.nan}, "floor_grey"), ({"canvas_px": 8}, "canvas_px")):
        with pytest.raises(ValueError, match=msg):
            BackgroundMosaic(**kw)


@settings(max_examples=10, deadline=None)
@given(dx=st.integers(-3000, 3000), dy=st.integers(-3000, 3000))
def test_places_far_away_share_the_torus_without_error(dx, dy):
    """Any origin works (the canvas wraps), the colour planes' too; the same view at the same
    origin twice matches."""
    g = _view(_world(), (300, 300))
    mo = BackgroundMosaic(ecc_iterations=0)
    mo.update(g, np.array([dx, dy], float))
    s = mo.update(g, np.array([dx, dy], float))
    assert np.isfinite(s).all() and float(s.max()) < 1e-3
    bgr = np.clip(np.rint(_view(_coloured(_world(), (1.0, 0.8, 0.6)), (300, 300))), 0, 255).astype(np.uint8)
    grey, chroma = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(np.float32), chroma_planes(bgr, 1)
    mc = BackgroundMosaic(ecc_iterations=0)
    mc.update(grey, np.array([dx, dy], float), chroma=chroma)
    sc = mc.update(grey, np.array([dx, dy], float), chroma=chroma)
    assert np.isfinite(sc).all() and float(sc.max()) < 1e-3


def _interp(novelty: float, has_focus: bool, stamp: int = 7) -> Interpretation:
    z = np.zeros((3, 4))
    z[1, 2] = novelty
    focus = (FocusPoint(np.array([80.0, 48.0]), novelty, "bottom_up", stamp, region_cells=np.array([[1, 2]]))
             if has_focus else FocusPoint.none(stamp))
    return Interpretation(focus, [], z > 2.0, z, (2.0, 4.0), warming_up=False, cell_size_px=32, novelty=novelty)


def test_the_background_votes_with_its_excess_over_its_offset():
    place, change = _interp(3.0, False), _interp(1.0, False)

    def focus_of(z, acc, nov, cell, stamp):
        return [], FocusPoint(np.array([1.0, 2.0]), nov, "bottom_up", stamp)

    bg = _interp(8.0, True)
    out, name = sum_channels(place, change, 6.5, focus_of, [(bg, "background", 4.0)])
    assert name == "background" and out.novelty == pytest.approx(3.0 + 1.0 + 4.0)
    assert out.focus.score == pytest.approx(8.0) and out.focus.has_focus
    # below its offset the background adds nothing: the other two alone stay under the gate
    out, name = sum_channels(place, change, 6.5, focus_of, [(_interp(3.9, False), "background", 4.0)])
    assert name is None and not out.focus.has_focus and out.novelty == pytest.approx(4.0)
    # without the background (None: none this frame) the sum is the two channels'
    out, name = sum_channels(_interp(5.0, True), change, 6.5, focus_of, [(None, "background", 4.0)])
    assert name is None and out.novelty == pytest.approx(6.0)


def test_the_place_channel_votes_with_its_excess_over_its_own_offset():
    from hybridfocus.focus.change import ChangeChannel
    from hybridfocus.focus.novelty import NoveltyInterpreter

    def focus_of(z, acc, nov, cell, stamp):
        return [], FocusPoint(np.array([1.0, 2.0]), nov, "bottom_up", stamp)

    place, change = _interp(5.0, True), _interp(1.5, False)
    out, name = sum_channels(place, change, 6.0, focus_of)
    assert name == "place" and out.novelty == pytest.approx(6.5)
    # the same frame with the place's offset 2.5: the place's 5 votes 2.5, the gate stays shut
    out, name = sum_channels(place, change, 6.0, focus_of, place_offset_z=2.5)
    assert name is None and not out.focus.has_focus and out.novelty == pytest.approx(4.0)
    # below its offset the place votes nothing; the background's excess over its own offset leads
    out, name = sum_channels(_interp(2.0, False), change, 6.0, focus_of, [(_interp(7.0, True), "background", 0.5)],
                             place_offset_z=2.5)
    assert name == "background" and out.novelty == pytest.approx(0.0 + 1.5 + 6.5)
    # the channel passes its offset on to the sum; a non-finite one is refused
    ch = ChangeChannel(NoveltyInterpreter(), 32, combine="sum", place_offset_z=2.5)
    assert ch.place_offset_z == 2.5
    with pytest.raises(ValueError, match="place_offset_z"):
        ChangeChannel(NoveltyInterpreter(), 32, combine="sum", place_offset_z=float("nan"))


def _lamp(wh=(160, 120)) -> np.ndarray:
    """A camera-fixed light: bright off-centre, dark corners (about 2.5x from spot to corner), float32 (h, w)."""
    w, h = wh
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    spot = np.exp(-0.5 * ((xx - 0.6 * w) ** 2 + (yy - 0.45 * h) ** 2) / (0.45 * w) ** 2)
    vig = 1 - 0.3 * (np.hypot(xx - w / 2, yy - h / 2) / (0.5 * math.hypot(w, h))) ** 4
    return (vig * (0.45 + 0.7 * spot)).astype(np.float32)


def _lit_drift(n: int, lamp: np.ndarray, seed: int = 0):
    world = _world(seed)
    out = []
    for i in range(n):  # a lawnmower-like path: right, then down, so both axes are seen moving
        cx, cy = (300 + 3.0 * i, 300.0) if i < n // 2 else (300 + 3.0 * (n // 2), 300 + 3.0 * (i - n // 2))
        out.append((_view(world, (cx, cy)) * lamp, np.array([cx - 300, cy - 300]) * F))
    return out


def test_the_lamp_carried_by_the_camera_is_estimated_and_divided_out():
    """A lamp lights the view unevenly and moves with the camera: a place brightens as it drifts to
    the lit spot. The self-calibrated field matches the lamp's shape within a few per cent, and the
    last frames' background is quiet; without it (``lighting=False``) every place looks changed."""
    lamp = _lamp()
    views = _lit_drift(60, lamp)

    def run(**kw):
        mo = BackgroundMosaic(**kw)
        out = [mo.update(g, o) for g, o in views]
        return mo, np.stack(out[-10:])

    lit, s_lit = run()
    dark, s_dark = run(lighting=False)
    est = lit.lighting_field()
    rel = (est / est.mean()) / (lamp / lamp.mean())
    err = np.abs(rel - 1)
    assert float(np.percentile(err, 90)) < 0.06 and float(err.max()) < 0.12, (np.percentile(err, 90), err.max())
    assert float(np.nanpercentile(s_lit, 99)) < 2.0 and float(np.nanpercentile(s_dark, 99)) > 2.0 * float(
        np.nanpercentile(s_lit, 99)), (np.nanpercentile(s_lit, 99), np.nanpercentile(s_dark, 99))
    assert dark.lighting_field() is None


def test_a_fixed_camera_leaves_the_light_alone():
    """Without motion the light cannot be told from the scene: the estimate stays flat."""
    g = _view(_world(), (300, 300)) * _lamp()
    mo = BackgroundMosaic()
    rng = np.random.default_rng(3)
    for _ in range(30):
        mo.update(g + rng.normal(0, 1, g.shape).astype(np.float32), None)
    assert np.allclose(mo.lighting_coef_, 0.0, atol=1e-6)
    assert np.allclose(mo.lighting_field(), 1.0, atol=1e-5)


def _thin_line_run(n: int = 40, **kw) -> np.ndarray:
    """A dark line one reduced pixel wide appears at a world place at frame 5 under a sub-pixel
    drift; per frame from 6 on, its cells' score over the largest score elsewhere."""
    world = _world()
    mo = BackgroundMosaic(**kw)
    out = []
    for i in range(n):
        wd = world.copy()
        if i >= 5:
            wd[318:320, 300:360] = 60.0  # two pixels wide, dark (the views are reduced images already)
        cx, cy = 300 + 0.37 * i, 300 + 0.29 * i
        g = _view(wd, (cx, cy))
        s = mo.update(g, np.array([cx - 300, cy - 300]) * F)
        if i >= 6:
            on, far = _patch_cells(s.shape, (300, 318, 60, 2), (cx, cy))
            out.append(float(np.nanmax(s[on])) / float(np.nanmax(s[far])))
    return np.array(out)


def test_a_thin_thing_that_lies_still_stays_new_under_a_sub_pixel_drift():
    """Its edges change under the drift's resampling by more than the flip threshold: compared
    with the last view's range within half a pixel they do not flip and the thin line stays new
    for 34 frames; compared pixel by pixel (``flip_tolerance_px=0``) the flicker rule mutes about
    half of it, and without the clipped deviation it fades."""
    kept = _thin_line_run()
    flipped = _thin_line_run(flip_tolerance_px=0.0)
    unclipped = _thin_line_run(clip_deviation=False)
    assert (kept > 2.0).all(), kept
    assert flipped[4:].mean() < 0.6 * kept[4:].mean(), (flipped, kept)
    assert unclipped[-10:].mean() < 0.65 * kept[-10:].mean(), (unclipped, kept)


def test_new_options_are_validated():
    for kw, msg in (({"flip_tolerance_px": 1.5}, "flip_tolerance_px"), ({"lighting_ridge": 0.0}, "lighting_ridge"),
                    ({"lighting_step": 0.0}, "lighting_step"), ({"floor_chroma": 0.0}, "floor_chroma"),
                    ({"fit_outlier_k": 0.0}, "fit_outlier_k")):
        with pytest.raises(ValueError, match=msg):
            BackgroundMosaic(**kw)


def test_the_places_just_come_into_view_are_judged_with_their_few_views():
    """A drift over noisy texture: the cells along the entering border have a background of one
    or two views; ``young_views`` widens their scale by ``1 + 1/n``, so they score like the rest
    (without it their median is the frame's highest), and the long-seen interior is unchanged."""
    _, views = _drift(n=30, zoom_amp=0.0, angle_amp=0.0)
    rng = np.random.default_rng(0)
    noisy = [(g + rng.normal(0, 3, g.shape).astype(np.float32), o) for g, o in views]

    def medians(young):
        mo = BackgroundMosaic(young_views=young)
        s = np.stack([mo.update(g, o) for g, o in noisy][-10:])
        edge = np.concatenate([s[:, :, -1].ravel(), s[:, -1, :].ravel()])  # the camera moves to +x, +y
        return float(np.nanmedian(edge)), float(np.nanmedian(s[:, 3:-3, 3:-3]))

    (edge_0, inner_0), (edge_1, inner_1) = medians(0.0), medians(1.0)
    assert edge_0 > inner_0 and edge_1 < 0.85 * edge_0, (edge_0, edge_1)
    assert abs(inner_1 / inner_0 - 1) < 0.1, (inner_0, inner_1)
    with pytest.raises(ValueError, match="young_views"):
        BackgroundMosaic(young_views=-1)


def test_the_affine_fit_that_runs_off_a_plain_view_is_set_aside():
    """A plain dish (a smooth glow and sensor noise, nothing for ECC to hold on to) under a noisy
    shift: without the guard (``max_warp=None``) the residual warp runs away and most frames
    lose their background (all NaN); with it the frames are placed by the shift alone."""
    yy, xx = np.mgrid[0:20, 0:52]
    dish = (120 + 20 * np.exp(-((xx - 26) ** 2 + (yy - 10) ** 2) / 400.0)).astype(np.float32)

    def run(max_warp):
        rng = np.random.default_rng(0)
        mo = BackgroundMosaic(max_warp=max_warp)
        lost = 0
        for i in range(120):
            s = mo.update(dish + rng.normal(0, 2, dish.shape).astype(np.float32), rng.normal(0, 1.0, 2))
            lost += int(i > 1 and np.isnan(s).all())
        return mo, lost

    guarded, lost = run(0.02)
    assert lost == 0 and guarded.n_runaway_ > 0 and np.allclose(guarded._residual, np.eye(2, 3))
    free, lost_free = run(None)
    assert lost_free > 50 and np.abs(free._residual[:, :2] - np.eye(2)).max() > 1.0
    with pytest.raises(ValueError, match="max_warp"):
        BackgroundMosaic(max_warp=0.0)
    with pytest.raises(ValueError, match="max_jump_px"):
        BackgroundMosaic(max_jump_px=-1.0)


def test_a_camera_closing_in_fast_latches_the_default_guard_and_wider_limits_follow_it():
    """A view that stays still, then zooms in by 2.5 % a frame (a camera closing in on a desk, as
    on the visp clip): the default guard refuses the first fits, starts the residual again from
    the shift, and then refuses every later fit (each has the whole accumulated zoom to catch
    up), so the whole view looks changed; ``max_warp=0.05, max_jump_px=2`` follow it."""
    world = _world()

    def run(**kw):
        mo = BackgroundMosaic(**kw)
        out = []
        for i in range(30):
            cx, cy = 300 + 2.0 * i, 300 + 1.0 * i
            out.append(mo.update(_view(world, (cx, cy), 1.025 ** max(0, i - 10)), np.array([cx - 300, cy - 300]) * F))
        return mo, float(np.nanmedian(np.stack(out[-8:])))

    latched, latched_excess = run()
    followed, excess = run(max_warp=0.05, max_jump_px=2.0)
    assert latched.n_runaway_ > 15 and latched_excess > 5.0, (latched.n_runaway_, latched_excess)
    assert followed.n_runaway_ == 0 and excess < 1.0, (followed.n_runaway_, excess)
