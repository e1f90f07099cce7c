"""Mixed scenes: exact ground-truth shifts, masks, placement, controls and errors."""

from __future__ import annotations

import numpy as np
import pytest

import skimage  # noqa: F401  (a hard dependency: fail, never skip)

from hybridfocus.sim.mixed import MixedScene, MixedSceneConfig  # noqa: E402

SMALL = dict(image_wh=(320, 240), n_frames=12, onset=6, known_size_px=96, unknown_size_px=56, drift_px=(3.0, 1.0))


def test_frames_masks_and_onset():
    scene = MixedScene(**SMALL)
    frames = list(scene)
    assert len(frames) == 12 and frames[0].image.shape == (240, 320, 3) and frames[0].image.dtype == np.uint8
    for f in frames:
        assert f.known_mask.any() == f.unknown_mask.any() == (f.index >= 6)
        assert not (f.known_mask & f.unknown_mask).any()
    # both objects stay whole in view after the onset (their mask area does not shrink)
    areas = [(f.known_mask.sum(), f.unknown_mask.sum()) for f in frames[6:]]
    assert np.ptp([a for a, _ in areas]) < 0.05 * areas[0][0] and np.ptp([b for _, b in areas]) < 0.05 * areas[0][1]
    assert scene.stamp_ns(3) == 300_000_000
    assert scene.known_class == "person"


def test_image_shift_is_the_ground_truth_scene_motion():
    scene = MixedScene(**SMALL)
    np.testing.assert_array_equal(scene.image_shift(0), [0, 0])
    for i in range(7, 12):
        a, b = scene.frame(i - 1).unknown_mask, scene.frame(i).unknown_mask
        ca = np.argwhere(a).mean(axis=0)[::-1]
        cb = np.argwhere(b).mean(axis=0)[::-1]
        np.testing.assert_allclose(cb - ca, scene.image_shift(i), atol=1.0)  # thresholded masks: +-1 px
    traj = scene.shift_trajectory()
    np.testing.assert_allclose(traj.between(scene.stamp_ns(2) * 1e-9, scene.stamp_ns(9) * 1e-9).shift_px, sum(scene.image_shift(i) for i in range(3, 10)))
    xy = scene.world_to_image_xy(8, scene.unknown_world_xy)
    assert scene.frame(8).unknown_mask[int(xy[1]), int(xy[0])]


def test_controls_and_determinism():
    none = MixedScene(**SMALL, with_known=False, with_unknown=False)
    assert not any(f.known_mask.any() or f.unknown_mask.any() for f in none)
    assert none.known_world_xy is None and none.unknown_world_xy is None
    np.testing.assert_array_equal(MixedScene(**SMALL).frame(7).image, MixedScene(**SMALL).frame(7).image)
    cat = MixedScene(MixedSceneConfig(**SMALL), known="cat", unknown="starfish")
    assert cat.known_class == "cat" and cat.frame(8).unknown_mask.any()


def test_bad_configurations():
    with pytest.raises(ValueError, match="known must be one of"):
        MixedSceneConfig(known="cup")
    with pytest.raises(ValueError, match="onset must be <= 9"):
        MixedSceneConfig(n_frames=10, onset=10)
    with pytest.raises(ValueError, match="do not stay in view"):
        MixedScene(image_wh=(160, 120), known_size_px=100, unknown_size_px=100, n_frames=30, onset=5)
    with pytest.raises(ValueError, match="48 px apart in the 64x64 view.*larger image_wh"):
        MixedScene(image_wh=(64, 64), known_size_px=8, unknown_size_px=8, n_frames=5, onset=2)
    with pytest.raises(ValueError, match="at least two frames; this scene has n_frames=1"):
        MixedScene(n_frames=1, onset=0).shift_trajectory()
