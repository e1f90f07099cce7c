"""ORB, colour and combined extractors: ranges, positions, determinism, input handling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hybridfocus.types import WordObservations
from hybridfocus.words import (
    HUE_BINS,
    INTENSITY_BINS,
    ColorWordExtractor,
    CombinedWordExtractor,
    OrbDetector,
    OrbWordExtractor,
    Preprocessor,
    Vocabulary,
    WordExtractor,
    as_bgr,
    default_extractor,
)

import cv2


@pytest.fixture(scope="module")
def combined() -> CombinedWordExtractor:
    return default_extractor()


def _check_obs(obs: WordObservations, w: int, h: int, v: int) -> None:
    assert obs.image_wh == (w, h)
    assert obs.vocabulary_size == v
    assert obs.word_ids.dtype == np.int32 and obs.xy_px.dtype == np.float32
    if len(obs):
        assert obs.word_ids.min() >= 0 and obs.word_ids.max() < v
        assert (obs.xy_px >= 0).all() and (obs.xy_px[:, 0] < w).all() and (obs.xy_px[:, 1] < h).all()


# -- ORB ---------------------------------------------------------------------------------------


def test_orb_words_in_range_and_deterministic(frame_640):
    ex = OrbWordExtractor()
    assert isinstance(ex, WordExtractor)
    a = ex.extract(frame_640, 123)
    _check_obs(a, 640, 480, 5000)
    assert 900 <= len(a) <= 1000 and a.stamp_ns == 123
    b = ex.extract(frame_640, 123)
    c = OrbWordExtractor().extract(frame_640.copy(), 123)
    for other in (b, c):
        np.testing.assert_array_equal(a.word_ids, other.word_ids)
        np.testing.assert_array_equal(a.xy_px, other.xy_px)
    assert np.unique(a.word_ids).size > 300  # a textured frame uses many words


def test_orb_words_equal_quantised_descriptors(frame_640):
    ex = OrbWordExtractor(n_keypoints=300)
    xy, desc = ex.detector.detect_and_describe(frame_640)
    obs = ex.extract(frame_640, 0)
    np.testing.assert_array_equal(obs.xy_px, xy)
    np.testing.assert_array_equal(obs.word_ids, ex.vocabulary.quantize(desc))
    assert len(obs) <= 300


def test_orb_gray_and_bgra_inputs_match_bgr(frame_640):
    ex = OrbWordExtractor(n_keypoints=500)
    ref = ex.extract(frame_640, 0)
    gray = cv2.cvtColor(frame_640, cv2.COLOR_BGR2GRAY)
    bgra = cv2.cvtColor(frame_640, cv2.COLOR_BGR2BGRA)
    for img in (gray, gray[:, :, None], bgra, np.asfortranarray(frame_640), frame_640[:, ::-1][:, ::-1]):
        obs = ex.extract(img, 0)
        np.testing.assert_array_equal(obs.word_ids, ref.word_ids)


@pytest.mark.parametrize("shape", [(1, 1), (1, 1, 3), (2, 3, 3), (40, 40, 3), (62, 640, 3), (480, 5, 3)])
def test_orb_tiny_frames_give_no_words(shape):
    rng = np.random.default_rng(0)
    obs = OrbWordExtractor().extract(rng.integers(0, 256, shape, dtype=np.uint8), 0)
    assert len(obs) == 0 and obs.image_wh == (shape[1], shape[0])


def test_orb_blank_frame_gives_no_words():
    for value in (0, 128, 255):
        assert len(OrbWordExtractor().extract(np.full((480, 640, 3), value, np.uint8), 0)) == 0


def test_orb_small_textured_frame(frame_640):
    obs = OrbWordExtractor().extract(frame_640[:100, :120], 0)
    _check_obs(obs, 120, 100, 5000)


def test_orb_custom_vocabulary_and_levels(frame_640):
    rng = np.random.default_rng(0)
    vocab = Vocabulary(rng.integers(0, 256, (17, 32), dtype=np.uint8))
    ex = OrbWordExtractor(vocab, n_keypoints=200, n_levels=3, score="fast")
    obs = ex.extract(frame_640, 0)
    _check_obs(obs, 640, 480, 17)
    assert ex.vocabulary_size == 17 and ex.word_types == (("orb", 17),)
    assert len(obs) > 50


def test_orb_rejects_non_orb_vocabulary():
    with pytest.raises(ValueError, match="ORB vocabulary"):
        OrbWordExtractor(Vocabulary(np.zeros((4, 8), np.uint8), "brief64"))


def test_orb_parameter_errors():
    with pytest.raises(ValueError, match="n_keypoints"):
        OrbDetector(0)
    with pytest.raises(ValueError, match="scale_factor must be > 1"):
        OrbDetector(scale_factor=1.0)
    with pytest.raises(ValueError, match="score"):
        OrbDetector(score="sift")


def test_extractors_pickle(frame_640):
    ex = default_extractor(n_keypoints=200, clahe=True)
    ref = ex.extract(frame_640, 0)
    ex2 = pickle.loads(pickle.dumps(ex))
    np.testing.assert_array_equal(ex2.extract(frame_640, 0).word_ids, ref.word_ids)


# -- input validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "image, exc, match",
    [
        (np.zeros((48, 64, 3), np.float32), TypeError, r"image_bgr must have dtype uint8, got float32.*astype"),
        (np.zeros((48, 64, 3), np.uint16), TypeError, r"dtype uint8, got uint16"),
        (np.zeros((48, 64, 3), bool), TypeError, r"dtype uint8, got bool"),
        (np.zeros((48, 64, 2), np.uint8), ValueError, r"image_bgr must be H x W.*got shape \(48, 64, 2\)"),
        (np.zeros((2, 48, 64, 3), np.uint8), ValueError, r"got shape \(2, 48, 64, 3\)"),
        (np.zeros(64, np.uint8), ValueError, r"got shape \(64,\)"),
        (np.zeros((0, 64, 3), np.uint8), ValueError, r"image_bgr is empty"),
        ([[1, 2], [3, 4]], TypeError, r"image_bgr must be a numpy array, got list"),
    ],
)
@pytest.mark.parametrize("which", ["orb", "color", "combined"])
def test_bad_images_give_clear_errors(image, exc, match, which, combined):
    ex = {"orb": lambda: combined.extractors[0], "color": ColorWordExtractor, "combined": lambda: combined}[which]()
    with pytest.raises(exc, match=match):
        ex.extract(image, 0)


def test_as_bgr_conversions():
    gray = np.arange(12, dtype=np.uint8).reshape(3, 4)
    out = as_bgr(gray)
    assert out.shape == (3, 4, 3) and (out == gray[:, :, None]).all()
    bgra = np.dstack([out, np.full((3, 4), 7, np.uint8)])
    np.testing.assert_array_equal(as_bgr(bgra), out)
    assert as_bgr(out) is out


# -- colour words --------------------------------------------------------------------------------


def test_color_words_grid_and_positions(frame_640):
    ex = ColorWordExtractor()
    assert ex.vocabulary_size == HUE_BINS + INTENSITY_BINS == 436
    obs = ex.extract(frame_640, 5)
    _check_obs(obs, 640, 480, 436)
    n = 32 * 24
    assert len(obs) == 2 * n
    hue, inten = obs.word_ids[:n], obs.word_ids[n:]
    assert hue.max() < 180 and inten.min() >= 180
    # thumbnail pixel (c, r) -> ((c + 0.5) * 20, (r + 0.5) * 20) at 640 x 480
    xy = obs.xy_px[:n].reshape(24, 32, 2)
    np.testing.assert_allclose(xy[0, 0], [10, 10])
    np.testing.assert_allclose(xy[23, 31], [630, 470])
    np.testing.assert_array_equal(obs.xy_px[:n], obs.xy_px[n:])
    again = ex.extract(frame_640, 5)
    np.testing.assert_array_equal(obs.word_ids, again.word_ids)


@pytest.mark.parametrize(
    "bgr, hue, value",
    [((0, 0, 255), 0, 255), ((0, 255, 0), 60, 255), ((255, 0, 0), 120, 255), ((0, 0, 100), 0, 100), ((50, 50, 50), 0, 50)],
)
def test_color_words_of_flat_colours(bgr, hue, value):
    img = np.empty((30, 40, 3), np.uint8)
    img[:] = bgr
    obs = ColorWordExtractor().extract(img, 0)
    cols, rows = 32, 24
    n = cols * rows
    assert len(obs) == 2 * n
    assert (obs.word_ids[:n] == hue).all()
    assert (obs.word_ids[n:] == HUE_BINS + value).all()


def test_color_thumbnail_shapes():
    ex = ColorWordExtractor()
    assert ex.thumbnail_hsv(np.zeros((480, 640, 3), np.uint8)).shape == (24, 32, 3)
    assert ex.thumbnail_hsv(np.zeros((720, 1280, 3), np.uint8)).shape == (18, 32, 3)
    assert ex.thumbnail_hsv(np.zeros((5, 700, 3), np.uint8)).shape == (1, 32, 3)
    assert ex.thumbnail_hsv(np.zeros((10, 8, 3), np.uint8)).shape == (10, 8, 3)  # never enlarged
    obs = ex.extract(np.zeros((1, 1, 3), np.uint8), 0)
    assert len(obs) == 2 and (obs.xy_px == 0.5).all()


def test_color_single_type_and_errors():
    only_hue = ColorWordExtractor(16, intensity=False)
    assert only_hue.vocabulary_size == 180 and only_hue.word_types == (("hue", 180),)
    only_int = ColorWordExtractor(intensity=True, hue=False)
    obs = only_int.extract(np.full((48, 64), 77, np.uint8), 0)
    assert (obs.word_ids == 77).all() and obs.vocabulary_size == 256
    with pytest.raises(ValueError, match="hue=True or intensity=True"):
        ColorWordExtractor(hue=False, intensity=False)
    with pytest.raises(ValueError, match="thumbnail_width"):
        ColorWordExtractor(0)


# -- combined ------------------------------------------------------------------------------------


def test_combined_offsets_and_ranges(frame_640, combined):
    assert combined.vocabulary_size == 5000 + 180 + 256
    assert combined.offsets == (0, 5000)
    assert combined.word_type_ranges == {"orb": (0, 5000), "hue": (5000, 5180), "intensity": (5180, 5436)}
    obs = combined.extract(frame_640, 42)
    _check_obs(obs, 640, 480, 5436)
    types = combined.word_type_of(obs.word_ids)
    counts = np.bincount(types, minlength=3)
    assert counts[1] == counts[2] == 32 * 24 and counts[0] > 900
    orb = combined.extractors[0].extract(frame_640, 42)
    np.testing.assert_array_equal(obs.word_ids[: len(orb)], orb.word_ids)
    np.testing.assert_array_equal(obs.word_ids[len(orb) :], ColorWordExtractor().extract(frame_640, 0).word_ids + 5000)


def test_combined_blank_and_tiny_frames(combined):
    for img in (np.zeros((480, 640, 3), np.uint8), np.zeros((1, 1), np.uint8), np.zeros((3, 2, 4), np.uint8)):
        obs = combined.extract(img, 0)
        _check_obs(obs, img.shape[1], img.shape[0], 5436)
        assert (combined.word_type_of(obs.word_ids) > 0).all()  # colour words only


def test_combined_with_preprocessing_reports_input_coordinates(coffee_bgr):
    ex = default_extractor(n_keypoints=400, clahe=True, max_width_px=300)
    h, w = coffee_bgr.shape[:2]
    obs = ex.extract(coffee_bgr, 0)
    _check_obs(obs, w, h, 5436)
    xy_hue = obs.xy_px[combined_type_mask(ex, obs, "hue")]
    assert xy_hue.shape[0] == 32 * 21  # thumbnail of the 300 x 200 image
    np.testing.assert_allclose(xy_hue[0], [w / 64, h / 42], rtol=1e-5)
    assert obs.xy_px[:, 0].max() > w * 0.8  # positions scaled back to the input frame


def combined_type_mask(ex: CombinedWordExtractor, obs: WordObservations, name: str) -> np.ndarray:
    lo, hi = ex.word_type_ranges[name]
    return (obs.word_ids >= lo) & (obs.word_ids < hi)


def test_preprocessor(coffee_bgr):
    pre = Preprocessor(300, clahe=True)
    img, scale = pre.apply(coffee_bgr)
    assert img.shape == (200, 300, 3) and scale == (2.0, 2.0)
    assert img.std() > 0
    ident = Preprocessor()
    out, s = ident.apply(coffee_bgr)
    assert out is coffee_bgr and s == (1.0, 1.0)
    with pytest.raises(ValueError, match="max_width_px"):
        Preprocessor(0)


def test_combined_validation():
    with pytest.raises(ValueError, match="at least one"):
        CombinedWordExtractor([])
    with pytest.raises(TypeError, match=r"extractors\[0\]"):
        CombinedWordExtractor([object()])
    with pytest.raises(ValueError, match="more than one extractor"):
        CombinedWordExtractor([ColorWordExtractor(), ColorWordExtractor()])
    with pytest.raises(TypeError, match="Preprocessor"):
        CombinedWordExtractor([ColorWordExtractor()], preprocessor="clahe")
