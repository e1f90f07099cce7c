"""Texture words: grid and positions, what the words encode, the word-type options."""

from __future__ import annotations

import argparse
import pickle

import numpy as np
import pytest

from hybridfocus.words import (
    WORD_TYPES,
    ColorWordExtractor,
    TextureWordExtractor,
    default_extractor,
    parse_word_types,
)

import cv2  # noqa: F401  (a hard dependency: fail, never skip)


def _word_parts(ext: TextureWordExtractor, word: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(magnitude, coherence, orientation) levels of word ids."""
    n_o = max(ext.orientation_bins, 1)
    return word // (n_o * ext.coherence_bins), (word // n_o) % ext.coherence_bins, word % n_o


def test_texture_words_grid_positions_and_range(frame_640):
    ext = TextureWordExtractor()
    assert ext.vocabulary_size == 256 and ext.word_types == (("texture", 256),)
    obs = ext.extract(frame_640, 7)
    colour = ColorWordExtractor(hue=True, intensity=False).extract(frame_640, 7)
    assert len(obs) == 32 * 24 and obs.stamp_ns == 7 and obs.image_wh == (640, 480)
    np.testing.assert_array_equal(obs.xy_px, colour.xy_px)  # same places as the colour words
    assert obs.word_ids.dtype == np.int32 and 0 <= obs.word_ids.min() and obs.word_ids.max() < 256
    np.testing.assert_array_equal(ext.extract(frame_640, 7).word_ids, obs.word_ids)  # deterministic
    assert len(np.unique(obs.word_ids)) > 20  # a photo has many textures


def test_flat_frame_is_lowest_level():
    ext = TextureWordExtractor(8)
    obs = ext.extract(np.full((60, 80, 3), 128, np.uint8), 0)
    assert len(obs) == 8 * 6
    mag, coh, _ = _word_parts(ext, obs.word_ids)
    assert (mag == 0).all() and (coh == 0).all()


@pytest.mark.parametrize("vertical", [True, False])
def test_stripes_give_strong_coherent_oriented_words(vertical):
    ext = TextureWordExtractor(8, orientation_bins=4, coherence_bins=2)
    img = np.zeros((64, 64), np.uint8)
    if vertical:
        img[:, ::8] = 255
        img[:, 1::8] = 255
    else:
        img[::8] = 255
        img[1::8] = 255
    mag, coh, ori = _word_parts(ext, ext.extract(img, 0).word_ids)
    assert (mag >= ext.magnitude_bins // 2).all()
    assert (coh == 1).all()
    # gradient along x (vertical stripes): angle 0 -> bin 2 of 4 over (-90, 90]; along y: +-90 -> bin 0
    assert (ori == (2 if vertical else 0)).all()


def test_noise_is_incoherent_and_stronger_than_smooth_ramp():
    rng = np.random.default_rng(0)
    ext = TextureWordExtractor(4, blur_sigma_px=0)
    noise = rng.integers(0, 256, (64, 64), dtype=np.uint8)
    ramp = np.tile(np.arange(64, dtype=np.uint8), (64, 1))
    mag_n, coh_n, _ = _word_parts(ext, ext.extract(noise, 0).word_ids)
    mag_r, coh_r, _ = _word_parts(ext, ext.extract(ramp, 0).word_ids)
    assert (coh_n == 0).all() and (coh_r == 1).all()
    assert mag_n.min() > mag_r.max()


def test_texture_words_ignore_a_brightness_offset(frame_640):
    ext = TextureWordExtractor()
    mid = (60 + frame_640.astype(np.int16) // 2).astype(np.uint8)  # 60..187: no clipping below
    brighter = mid + np.uint8(40)
    same = ext.extract(mid, 0).word_ids == ext.extract(brighter, 0).word_ids
    assert same.mean() > 0.95  # only grey-level rounding differs


def test_texture_options_and_errors():
    assert TextureWordExtractor(orientation_bins=0, coherence_bins=4).vocabulary_size == 64
    with pytest.raises(ValueError, match="magnitude_bins"):
        TextureWordExtractor(magnitude_bins=0)
    with pytest.raises(ValueError, match="max_gradient"):
        TextureWordExtractor(max_gradient=0)
    with pytest.raises(ValueError, match="blur_sigma_px"):
        TextureWordExtractor(blur_sigma_px=-1)
    with pytest.raises(ValueError, match="image_bgr"):
        TextureWordExtractor().extract(np.zeros((0, 4, 3), np.uint8), 0)
    ext = pickle.loads(pickle.dumps(TextureWordExtractor(16)))
    assert ext.thumbnail_width == 16 and "TextureWordExtractor" in repr(ext)


def test_default_extractor_word_type_options(frame_640):
    assert default_extractor().word_types == (("orb", 5000), ("hue", 180), ("intensity", 256))
    ext = default_extractor(texture=True)
    assert ext.word_type_ranges["texture"] == (5436, 5692) and ext.vocabulary_size == 5692
    only = default_extractor(orb=False, hue=False, intensity=False, texture=True)
    assert only.word_types == (("texture", 256),)
    obs = only.extract(frame_640, 0)
    np.testing.assert_array_equal(obs.word_ids, TextureWordExtractor().extract(frame_640, 0).word_ids)
    with pytest.raises(ValueError, match="at least one"):
        default_extractor(orb=False, hue=False, intensity=False)


def test_parse_word_types():
    assert WORD_TYPES == ("orb", "hue", "intensity", "texture")
    assert parse_word_types("orb,hue,intensity") == {"orb": True, "hue": True, "intensity": True, "texture": False}
    assert parse_word_types(" Texture , hue") == {"orb": False, "hue": True, "intensity": False, "texture": True}
    assert parse_word_types(["texture"])["texture"]
    for bad in ("", "orb,sift", ","):
        with pytest.raises(ValueError, match="comma-separated"):
            parse_word_types(bad)


def test_run_cli_words_option(tmp_path, caplog):
    from hybridfocus.cli import main
    from hybridfocus.pipeline import build_bottom_up_pipeline

    ext = build_bottom_up_pipeline(words="texture").extractor
    assert ext.word_types == (("texture", 256),)
    assert build_bottom_up_pipeline(preset="thesis").extractor.word_types == build_bottom_up_pipeline(words="intensity,orb,hue").extractor.word_types
    assert main(["run", str(tmp_path / "none.mp4"), "--out", str(tmp_path / "o"), "--words", "sift"]) == 2
    assert "--words" in caplog.text
