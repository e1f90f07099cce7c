"""Reef surveys (the second, independent scene generator): determinism, exact masks, controls, sizes,
camouflage, camera motion, object timing and validation."""

from __future__ import annotations

import numpy as np
import pytest

import cv2  # noqa: F401  (a hard test dependency: fail, never skip)

from hybridfocus.sim import REEF_ENTRIES, REEF_OBJECTS, REEF_PATHS, REEF_SEABEDS, ReefConfig, ReefFrame, ReefSurvey
from hybridfocus.sim import make_reef_survey

SMALL = dict(image_wh=(320, 240), n_frames=16, onset=6, object_size_px=60, speed_px=3.0)


def _lab(img):
    return cv2.cvtColor(img, cv2.COLOR_BGR2Lab).astype(np.float64)


def test_names_frames_and_stamps():
    assert set(REEF_SEABEDS) == {"sand", "rubble", "seagrass", "coral", "mud"}
    assert set(REEF_OBJECTS) == {"fish", "starfish", "knife", "bottle", "litter"}
    assert set(REEF_ENTRIES) == {"enter", "appear", "static"} and set(REEF_PATHS) == {"straight", "curved", "lawnmower", "varying"}
    s = ReefSurvey(**SMALL, fps=7.0)
    frames = list(s)
    assert len(s) == len(frames) == 16
    f = frames[5]
    assert isinstance(f, ReefFrame) and f.index == 5 and f.stamp_ns == round(5 * 1e9 / 7.0)
    assert f.image.shape == (240, 320, 3) and f.image.dtype == np.uint8
    assert f.mask.shape == (240, 320) and f.mask.dtype == bool
    assert not any(fr.mask.any() for fr in frames[:6]) and frames[6].mask.any()
    assert s.first_visible == 6 and s.visible_frames[6:].all()
    assert s[3].index == 3
    with pytest.raises(IndexError):
        s.frame(16)
    with pytest.raises(IndexError):
        s.frame(-1)
    for bad in (-1, 16):  # -1 gave the last frame's shift
        with pytest.raises(IndexError, match="frame index"):
            s.image_shift(bad)
        with pytest.raises(IndexError, match="frame index"):
            s.world_to_image_xy(bad, [0.0, 0.0])


@pytest.mark.parametrize("seabed", REEF_SEABEDS)
def test_same_seed_same_bytes_other_seed_other_frames(seabed):
    kw = dict(SMALL, seabed=seabed, camouflage=seabed == "coral", seed=5)
    a, b = ReefSurvey(**kw), ReefSurvey(ReefConfig(**kw))
    for i in (0, 7, 15):
        fa, fb = a.frame(i), b.frame(i)
        assert fa.image.tobytes() == fb.image.tobytes() and np.array_equal(fa.mask, fb.mask)
    assert a.frame(7).image.tobytes() == a.frame(7).image.tobytes()  # rendering keeps no state
    c = ReefSurvey(ReefConfig(**kw), seed=6)
    assert c.config.seed == 6 and c.frame(7).image.tobytes() != a.frame(7).image.tobytes()


@pytest.mark.parametrize("obj", REEF_OBJECTS)
@pytest.mark.parametrize("entry", REEF_ENTRIES)
def test_control_differs_exactly_on_the_mask(obj, entry):
    kw = dict(SMALL, obj=obj, entry=entry, seabed=REEF_SEABEDS[REEF_OBJECTS.index(obj)], seed=3)
    s, c = ReefSurvey(**kw), ReefSurvey(**kw, with_object=False)
    assert not c.visible_frames.any() and c.first_visible == -1
    seen = 0
    for i in range(16):
        f, g = s.frame(i), c.frame(i)
        assert not g.mask.any()
        diff = (f.image != g.image).any(axis=2)
        assert not (diff & ~f.mask).any(), f"frame {i}: pixels changed outside the mask"
        if i < 6:
            assert f.image.tobytes() == g.image.tobytes()
        seen += f.mask.any()
        if f.mask.sum() > 50:
            assert diff[f.mask].mean() > 0.5  # the object is really drawn where its mask says
    assert seen >= 9


@pytest.mark.parametrize("obj", REEF_OBJECTS)
def test_mask_size_follows_object_size(obj):
    for size in (24, 200):
        s = ReefSurvey(obj=obj, object_size_px=size, entry="appear", n_frames=36, onset=30, seed=1)
        m = s.frame(31).mask
        ys, xs = np.nonzero(m)
        side = max(np.ptp(ys), np.ptp(xs)) + 1
        assert 0.65 * size <= side <= 1.35 * size, (obj, size, side)


def test_camouflage_matches_the_seabed_around():
    for seabed, obj in (("sand", "fish"), ("rubble", "starfish"), ("seagrass", "bottle")):
        gaps = []
        for camo in (False, True):
            s = ReefSurvey(seabed=seabed, obj=obj, camouflage=camo, entry="appear", object_size_px=80,
                           n_frames=40, onset=30, seed=2)
            f = s.frame(34)
            m8 = f.mask.astype(np.uint8)
            ring = cv2.dilate(m8, np.ones((25, 25), np.uint8)).astype(bool) & ~cv2.dilate(m8, np.ones((5, 5), np.uint8)).astype(bool)
            lab = _lab(f.image)
            gaps.append(np.linalg.norm(lab[f.mask].mean(axis=0) - lab[ring].mean(axis=0)))
        assert gaps[1] < 8.0 and gaps[1] < 0.35 * gaps[0], (seabed, obj, gaps)
    # the camouflaged object keeps its own lightness pattern: it is not a flat patch
    s = ReefSurvey(**SMALL, obj="starfish", camouflage=True, entry="appear")
    f = s.frame(8)
    assert _lab(f.image)[f.mask][:, 0].std() > 2.0


@pytest.mark.parametrize("path", REEF_PATHS)
def test_camera_moves_by_a_shift(path):
    s = ReefSurvey(image_wh=(320, 240), n_frames=12, onset=6, path=path, speed_px=4.0, with_object=False, seed=4)
    gray = [np.float32(cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY)) for f in s]
    win = cv2.createHanningWindow((320, 240), cv2.CV_32F)
    for i in range(1, 12):
        (dx, dy), _ = cv2.phaseCorrelate(gray[i - 1], gray[i], win)
        truth = s.image_shift(i)
        assert np.hypot(dx, dy) > 0.5 or np.hypot(*truth) < 0.7
        np.testing.assert_allclose((dx, dy), truth, atol=1.0)
    yaw_deg = np.rad2deg(s.camera_track[:, 2])
    assert np.abs(yaw_deg).max() <= 2.0 + 1e-9 and yaw_deg[0] == 0.0
    travel = np.linalg.norm(np.diff(s.camera_track[:, :2], axis=0), axis=1).sum()
    assert travel > 2.0 * 11


@pytest.mark.parametrize("entry", ["enter", "appear"])
def test_object_in_view_most_frames_after_onset(entry):
    for seed, path in enumerate(REEF_PATHS):
        s = make_reef_survey(entry=entry, path=path, seed=seed, obj=REEF_OBJECTS[seed], seabed="mud", clutter=0.0)
        vis = s.visible_frames
        assert not vis[:30].any() and 30 <= s.first_visible <= 33, (path, s.first_visible)
        assert vis[30:].mean() >= 0.8, (path, vis[30:].mean())


def test_static_object_is_reached_by_the_camera():
    s = make_reef_survey(entry="static", obj="knife", seed=2, n_frames=60, onset=30, clutter=0.0)
    vis = s.visible_frames
    assert not vis[:30].any() and 30 <= s.first_visible <= 33 and vis[30:].mean() >= 0.8
    # fixed in the world: once wholly in view, the mask moves with the seabed
    whole = [i for i in range(30, 60) if (m := s.frame(i).mask).any() and not (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())]
    assert len(whole) >= 10
    for i in whole[1:4]:
        a, b = s.frame(i - 1).mask, s.frame(i).mask
        ca, cb = np.argwhere(a).mean(axis=0)[::-1], np.argwhere(b).mean(axis=0)[::-1]
        np.testing.assert_allclose(cb - ca, s.image_shift(i), atol=1.0)  # thresholded masks: +-1 px


def test_a_static_camouflaged_object_is_placed_and_matches_the_seabed():
    # the static placement renders the object while searching for its place: the camouflage's
    # statistics must exist by then (this combination raised AttributeError)
    s = make_reef_survey(entry="static", obj="knife", seed=2, n_frames=60, onset=30, clutter=0.0, camouflage=True)
    plain = make_reef_survey(entry="static", obj="knife", seed=2, n_frames=60, onset=30, clutter=0.0)
    assert 30 <= s.first_visible <= 33 and s.visible_frames[30:].mean() >= 0.8
    np.testing.assert_array_equal(s.visible_frames, plain.visible_frames)  # camouflage changes colour, not place
    i = next(i for i in range(30, 60) if s.frame(i).mask.sum() > 500)
    f, g = s.frame(i), plain.frame(i)
    np.testing.assert_array_equal(f.mask, g.mask)
    ring = cv2.dilate(f.mask.astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool) & ~f.mask
    gap = lambda img: np.abs(_lab(img)[f.mask].mean(axis=0) - _lab(img)[ring].mean(axis=0))[1:].max()
    assert gap(f.image) < gap(g.image)


def test_entering_object_comes_from_outside():
    s = make_reef_survey(entry="enter", obj="fish", object_speed_px=4.0, seed=1, n_frames=50, onset=30)
    areas = [s.frame(i).mask.sum() for i in range(30, 50)]
    assert 0 < areas[0] < 0.3 * max(areas)  # only a part is in view at first
    assert np.argmax(areas) > 3


@pytest.mark.parametrize("kw, match", [
    (dict(seabed="lava"), "seabed must be one of"),
    (dict(obj="whale"), "obj must be one of"),
    (dict(entry="teleport"), "entry must be one of"),
    (dict(path="spiral"), "path must be one of"),
    (dict(onset=90), "onset must be"),
    (dict(n_frames=0), "n_frames must be"),
    (dict(object_size_px=4), "object_size_px must be"),
    (dict(object_size_px=400), "object_size_px must be"),
    (dict(speed_px=-1.0), "speed_px must be"),
    (dict(fps=0.0), "fps must be"),
    (dict(max_rotation_deg=10.0), "max_rotation_deg must be"),
    (dict(image_wh=(640,)), "image_wh must be"),
    (dict(image_wh=(32, 480)), "image_wh entries"),
    (dict(with_object="yes"), "with_object must be a bool"),
    (dict(seed=-1), "seed must be"),
    (dict(clutter=float("nan")), "clutter must be"),
    (dict(object_speed_px=0.0), "object_speed_px must be"),
])
def test_invalid_settings_raise_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        ReefConfig(**kw)


def test_bad_config_type_and_oversized_world():
    with pytest.raises(TypeError, match="ReefConfig"):
        ReefSurvey({"seabed": "sand"})
    with pytest.raises(ValueError, match="px of seabed"):
        ReefSurvey(n_frames=200_000, onset=0, speed_px=100.0)
