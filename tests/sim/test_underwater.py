"""Synthetic underwater survey generator."""

from __future__ import annotations

import numpy as np
import pytest

import cv2  # noqa: F401  (a hard dependency: fail, never skip)
import skimage  # noqa: F401  (a hard dependency: fail, never skip)

from hybridfocus.sim.underwater import SEABED_TEXTURES, SURVEY_OBJECTS, SurveyConfig, UnderwaterSurvey, make_survey  # noqa: E402

SMALL = dict(image_wh=(160, 128), n_frames=12, onset=6, object_size_px=40, drift_px=(2.0, 1.0), wobble_px=2.0)


def test_frames_masks_and_stamps():
    s = make_survey(**SMALL, seed=3)
    frames = list(s)
    assert len(frames) == len(s) == 12
    f = frames[0]
    assert f.image.shape == (128, 160, 3) and f.image.dtype == np.uint8
    assert f.mask.shape == (128, 160) and f.mask.dtype == bool
    assert [fr.stamp_ns for fr in frames[:3]] == [0, 100_000_000, 200_000_000]
    assert not any(fr.mask.any() for fr in frames[:6])
    assert all(fr.mask.sum() > 0.6 * np.pi * 20**2 for fr in frames[6:])  # fully in view after the onset
    assert s.first_visible_frame() == 6
    np.testing.assert_array_equal(s.frame_mask(8), frames[8].mask)


def test_deterministic_and_seed_dependent():
    a = make_survey(**SMALL, seed=1).frame(7)
    b = make_survey(**SMALL, seed=1).frame(7)
    c = make_survey(**SMALL, seed=2).frame(7)
    np.testing.assert_array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)


def test_object_changes_only_masked_pixels_and_control_has_none():
    kw = dict(SMALL, seed=5, noise_sd=0.0)
    with_obj = make_survey(**kw).frame(9)
    control = make_survey(**kw, with_object=False)
    ctrl = control.frame(9)
    assert not ctrl.mask.any() and control.first_visible_frame() is None
    diff = np.abs(with_obj.image.astype(int) - ctrl.image.astype(int)).sum(axis=2) > 3
    assert diff[with_obj.mask].mean() > 0.5
    near = np.zeros_like(with_obj.mask)
    ys, xs = np.nonzero(with_obj.mask)
    near[max(ys.min() - 3, 0) : ys.max() + 4, max(xs.min() - 3, 0) : xs.max() + 4] = True
    assert not diff[~near].any()


def test_camouflage_matches_background_colour():
    kw = dict(SMALL, seed=4, noise_sd=0.0, obj="cup")
    plain = make_survey(**kw).frame(8)
    camo = make_survey(**kw, camouflage=True).frame(8)
    ring = ~camo.mask
    bg = camo.image[ring].mean(axis=0)
    d_camo = np.abs(camo.image[camo.mask].mean(axis=0) - bg).sum()
    d_plain = np.abs(plain.image[plain.mask].mean(axis=0) - bg).sum()
    assert d_camo < 0.5 * d_plain
    assert d_camo < 15


def test_drift_entry_enters_from_outside():
    s = make_survey(**dict(SMALL, n_frames=40, onset=20), entry="drift", seed=0)
    first = s.first_visible_frame()
    assert first is not None and 8 < first <= 30
    assert not s.frame_mask(0).any()


@pytest.mark.parametrize("texture", sorted(SEABED_TEXTURES))
@pytest.mark.parametrize("obj", SURVEY_OBJECTS)
def test_all_assets_render(texture, obj):
    s = make_survey(**dict(SMALL, n_frames=7), texture=texture, obj=obj, seed=0)
    f = s.frame(6)
    assert f.mask.any() and 20 < f.image.mean() < 200


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"texture": "lava"}, "texture"),
        ({"obj": "whale"}, "obj"),
        ({"entry": "teleport"}, "entry"),
        ({"haze": 1.0}, "haze"),
        ({"object_size_px": 1000}, "object_size_px"),
        ({"fps": 0.0}, "fps"),
        ({"onset": 80, "n_frames": 80}, "onset must be < n_frames"),
        ({"attenuation": (0.8, 0.7)}, "attenuation must be 3 finite numbers"),
        ({"water_bgr": (120, 105)}, "water_bgr must be 3"),
        ({"drift_px": (3.0,)}, "drift_px must be 2"),
        ({"drift_px": (float("nan"), 1.0)}, "drift_px must be 2 finite"),
        ({"entry": "drift", "drift_px": (0.0, 0.0)}, "entry='drift' needs a camera drift"),
    ],
)
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SurveyConfig(**kwargs)


def test_frame_index_checked():
    s = UnderwaterSurvey(SurveyConfig(**SMALL))
    with pytest.raises(ValueError, match="frame index"):
        s.frame(12)
    with pytest.raises(ValueError, match="frame index"):
        s.frame_mask(12)


def test_a_control_may_have_any_onset_and_an_object_larger_than_half_the_view_appears():
    assert SurveyConfig(onset=80, n_frames=80, with_object=False).onset == 80
    # the placement drew its centre from an empty range once the object was over half the view
    for size in (72, 100, 120):
        s = make_survey(**dict(SMALL, object_size_px=size), seed=1)
        m = s.frame_mask(11)
        assert m.any() and not s.frame_mask(5).any()
        ys, xs = np.nonzero(m)
        assert abs(xs.mean() - 80) < 80 - 0.3 * size and abs(ys.mean() - 64) < 64 - 0.3 * size
