"""Overlay of a hybrid step (detections, suppressed regions, predicted ROI, decision) and focus.csv's label,decision."""

from __future__ import annotations

import numpy as np
import pytest

import cv2  # noqa: F401  (a hard dependency: fail, never skip)

from hybridfocus.focus.hybrid import HybridFocus  # noqa: E402
from hybridfocus.focus.interpreter import FocusGroup  # noqa: E402
from hybridfocus.hybrid_pipeline import HybridStepResult  # noqa: E402
from hybridfocus.io import FOCUS_CSV_HEADER_V1, FocusCsvWriter, read_focus_csv  # noqa: E402
from hybridfocus.types import Detections, FocusPoint, PerplexityMap  # noqa: E402
from hybridfocus.viz import draw_box, draw_detections, render_step  # noqa: E402
from hybridfocus.viz.overlay import DETECTION_COLOUR, PREDICTION_COLOUR, SUPPRESSED_COLOUR  # noqa: E402

S, W, H = 32, 256, 192


def group(r0, c0, score):
    cells = np.array([(r, c) for r in (r0, r0 + 1) for c in (c0, c0 + 1)], np.int32)
    box = np.array([c0 * S, r0 * S, (c0 + 2) * S, (r0 + 2) * S], float)
    return FocusGroup(cells, score, 4 * S * S, score, score, np.array([(c0 + 1) * S, (r0 + 1) * S], float), box)


def hybrid_step():
    h = HybridFocus(image_wh=(W, H), confirm_frames=1)
    person = Detections(np.array([[8, 8, 72, 72]], np.float32), np.array([0.8], np.float32), np.array([0], np.int32), ("person",))
    h.decide([group(3, 4, 50.0)], person, stamp_ns=0)
    dec = h.decide([group(0, 0, 90.0), group(3, 4, 50.0)], None, (4.0, 0.0), stamp_ns=1)
    pmap = PerplexityMap(np.ones((H // S, W // S), np.float32), S, 1)
    return HybridStepResult(1, 2, dec.focus, pmap, 1, None, 10, 0, {"total": 3.0}, hybrid=dec, motion=dec.motion)


def colour_present(img, colour):
    return bool(np.all(img == np.array(colour, np.uint8), axis=2).any())


def test_render_hybrid_step_draws_detections_prediction_and_decision():
    step = hybrid_step()
    assert step.decision == "novel_target" and step.hybrid.suppressed.tolist() == [True, False]
    plain = render_step(np.full((H, W, 3), 60, np.uint8), step, text=False)
    assert colour_present(plain, SUPPRESSED_COLOUR)  # carried-over detection and the suppressed region
    assert colour_present(plain, PREDICTION_COLOUR)  # the predicted ROI
    with_text = render_step(np.full((H, W, 3), 60, np.uint8), step)
    assert not np.array_equal(with_text[:30], plain[:30])  # status line with the decision


def test_draw_helpers():
    img = np.zeros((64, 64, 3), np.uint8)
    dets = Detections(np.array([[4, 4, 40, 40]], np.float32), np.array([0.5], np.float32), np.array([0], np.int32), ("cup",))
    out = draw_detections(img, dets)
    assert (img == 0).all() and colour_present(out, DETECTION_COLOUR)
    out = draw_box(img, [10, 10, 30, 30], (0, 0, 255), label="x")
    assert colour_present(out, (0, 0, 255))


def test_focus_csv_label_decision_and_old_files(tmp_path):
    path = tmp_path / "focus.csv"
    with FocusCsvWriter(path) as w:
        w.write(0, 0.0, FocusPoint(None, 0.0, "none", 0, label="person", decision="known_object"))
        w.write(1, 0.1, FocusPoint(np.array([5.0, 6.0]), 2.0, "top_down", 1, label="bottle", decision="object_of_interest"))
        w.write(2, 0.2, FocusPoint(np.array([5.0, 6.0]), 2.0, "bottom_up", 2))
    lines = path.read_text().splitlines()
    assert lines[1] == "0,0.000000,,,0,none,,,,,person,known_object,"
    assert lines[3].endswith(",bottom_up,,,,,,,")
    cols = read_focus_csv(path)
    assert cols["label"].tolist() == ["person", "bottle", ""] and cols["decision"].tolist() == ["known_object", "object_of_interest", ""]
    old = tmp_path / "old.csv"
    old.write_text(",".join(FOCUS_CSV_HEADER_V1) + "\n0,0.000000,,,0,none,,,,\n")
    cols = read_focus_csv(old)
    assert cols["decision"].tolist() == [""] and cols["source"].tolist() == ["none"]
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n")
    with pytest.raises(ValueError, match="not a focus.csv"):
        read_focus_csv(bad)
