"""The hybrid focus with the shipped NanoDet on real photos: the person is suppressed, the crate kept."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.focus.hybrid import HybridFocus
from hybridfocus.focus.interpreter import FocusGroup

import onnxruntime  # noqa: F401  (a hard dependency: fail, never skip)
import skimage  # noqa: F401  (a hard dependency: fail, never skip)

S = 32


def mask_group(mask: np.ndarray, score: float) -> FocusGroup:
    """A group made of the 32 px cells mostly inside a ground-truth mask."""
    h, w = mask.shape
    frac = mask[: h // S * S, : w // S * S].reshape(h // S, S, w // S, S).mean(axis=(1, 3))
    cells = np.argwhere(frac > 0.5).astype(np.int32)
    assert len(cells) >= 4
    centres = np.stack([(cells[:, 1] + 0.5) * S, (cells[:, 0] + 0.5) * S], axis=1)
    r0, c0 = cells.min(axis=0)
    r1, c1 = cells.max(axis=0) + 1
    box = np.array([c0 * S, r0 * S, c1 * S, r1 * S], float)
    return FocusGroup(cells, score, len(cells) * S * S, score, score, centres.mean(axis=0), box)


@pytest.fixture(scope="module")
def nanodet():
    from hybridfocus.detect import NanoDetDetector

    return NanoDetDetector()


@pytest.mark.parametrize("known, texture, seed", [("person", "gravel", 0), ("cat", "grass", 1)])
def test_real_detection_suppresses_the_known_object_not_the_unknown_one(nanodet, known, texture, seed):
    from hybridfocus.sim.mixed import MixedScene

    scene = MixedScene(known=known, texture=texture, seed=seed, n_frames=50, onset=40)
    frame = scene.frame(45)
    dets = nanodet.detect(frame.image)
    assert scene.known_class in dets.labels
    # the known object is the most curious region, the unknown one second
    k_group = mask_group(frame.known_mask, 900.0)
    u_group = mask_group(frame.unknown_mask, 300.0)
    hybrid = HybridFocus(image_wh=scene.config.image_wh)
    out = hybrid.decide([k_group, u_group], dets, stamp_ns=frame.stamp_ns)
    assert out.suppressed.tolist() == [True, False]
    assert out.suppressed_by[0] == scene.known_class
    assert out.focus.source == "hybrid"
    x, y = out.focus.xy_px.astype(int)
    assert frame.unknown_mask[y, x]
    # only the known object curious: no focus, the decision says why
    alone = HybridFocus(image_wh=scene.config.image_wh).decide([k_group], dets, stamp_ns=frame.stamp_ns)
    assert alone.decision == "known_object" and alone.focus.label == scene.known_class and not alone.focus.has_focus
    # as a top-down task, the same detection is the focus
    task = HybridFocus(classes=scene.known_class, image_wh=scene.config.image_wh).decide([k_group, u_group], dets, stamp_ns=frame.stamp_ns)
    assert task.decision == "object_of_interest" and task.focus.label == scene.known_class
    x, y = task.focus.xy_px.astype(int)
    assert frame.known_mask[y, x]


def test_the_unknown_crate_is_not_a_coco_object(nanodet):
    from hybridfocus.sim.mixed import MixedScene

    scene = MixedScene(with_known=False, texture="brick", seed=2, n_frames=42, onset=40)
    frame = scene.frame(41)
    u_group = mask_group(frame.unknown_mask, 300.0)
    out = HybridFocus(image_wh=scene.config.image_wh).decide([u_group], nanodet.detect(frame.image), stamp_ns=0)
    assert not out.suppressed[0] and out.focus.has_focus
