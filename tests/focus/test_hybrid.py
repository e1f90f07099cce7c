"""Hybrid focus on scripted scenarios: suppression, objects of interest, motion-corrected tracking, decisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridfocus.focus.hybrid import DECISIONS, HybridFocus, group_coverage, known_coverage
from hybridfocus.focus.interpreter import FocusGroup, PerplexityInterpreter
from hybridfocus.egomotion import ImageMotion
from hybridfocus.types import Detections, FocusPoint, PerplexityMap

S = 32
W, H = 640, 480
NAMES = ("person", "bottle", "cup")


def group(cells, score=100.0) -> FocusGroup:
    """A FocusGroup over (row, col) cells of the 32 px grid, centroid at the cells' mean centre."""
    c = np.asarray(cells, dtype=np.int32).reshape(-1, 2)
    centres = np.stack([(c[:, 1] + 0.5) * S, (c[:, 0] + 0.5) * S], axis=1)
    r0, c0 = c.min(axis=0)
    r1, c1 = c.max(axis=0) + 1
    box = np.array([c0 * S, r0 * S, c1 * S, r1 * S], dtype=np.float64)
    return FocusGroup(c, float(score), float(len(c) * S * S), float(score), float(score), centres.mean(axis=0), box)


def block(r0, c0, n_rows=2, n_cols=2):
    return [(r, c) for r in range(r0, r0 + n_rows) for c in range(c0, c0 + n_cols)]


def dets(boxes, labels, conf=0.8) -> Detections:
    ids = [NAMES.index(lab) for lab in labels]
    return Detections(np.asarray(boxes, np.float32).reshape(-1, 4), np.full(len(ids), conf, np.float32), np.asarray(ids, np.int32), NAMES)


def hf(**kw) -> HybridFocus:
    kw.setdefault("image_wh", (W, H))
    return HybridFocus(**kw)


# --------------------------------------------------------------------------- coverage


def test_known_coverage_is_the_covered_fraction_of_each_cell():
    cov = known_coverage([[16, 0, 64, 32]], (2, 3), S)
    np.testing.assert_allclose(cov, [[0.5, 1.0, 0.0], [0.0, 0.0, 0.0]])
    # margin grows the box; the union of two boxes is not double counted
    cov = known_coverage([[16, 0, 64, 32], [0, 0, 32, 32]], (2, 3), S, margin_px=0)
    assert cov[0, 0] == 1.0
    grown = known_coverage([[44, 44, 52, 52]], (2, 3), S, margin_px=4)
    assert grown[1, 1] == pytest.approx((16 * 16) / (32 * 32))
    # border cells clipped to the image: a 40 px wide image has a last column 8 px wide
    clipped = known_coverage([[32, 0, 40, 32]], (1, 2), S, image_wh=(40, 32))
    assert clipped[0, 1] == 1.0


def test_group_coverage_weights_cells_by_volume():
    cov = np.array([[1.0, 0.0]])
    assert group_coverage([[0, 0], [0, 1]], cov) == 0.5
    assert group_coverage([[0, 0], [0, 1]], cov, weights=np.array([[3.0, 1.0]])) == 0.75
    assert group_coverage(np.zeros((0, 2)), cov) == 0.0


def test_core_cells_are_those_near_the_peak():
    from hybridfocus.focus.interpreter import core_cells

    cells = np.array(block(2, 2, 3, 5))  # rows 2..4, cols 2..6
    w = np.zeros((8, 10))
    w[3, 6] = 9.0  # the peak at the right end
    core = core_cells(cells, w, 1)
    assert {tuple(c) for c in core} == {(r, c) for r in (2, 3, 4) for c in (5, 6)}
    assert len(core_cells(cells, w, 0)) == 1 and tuple(core_cells(cells, w, 0)[0]) == (3, 6)
    assert len(core_cells(cells, w, None)) == len(cells) == len(core_cells(cells, None, 1))
    assert len(core_cells(cells, np.full((8, 10), np.nan), 1)) == len(cells)  # no peak: all of it


def test_a_known_object_whose_novelty_spills_around_its_box_is_still_known():
    from hybridfocus.focus.interpreter import Interpretation

    # the person's box covers cells (2..4, 2..4); its group also holds a ring of ground cells
    # to the right and below, of lower z
    cells = [(r, c) for r in range(2, 7) for c in range(2, 7)]
    z = np.zeros((15, 20))
    for r, c in cells:
        z[r, c] = 5.0
    z[2:5, 2:5] = 8.0
    z[3, 3] = 12.0
    g = group(cells, score=500.0)
    interp = Interpretation(g.to_focus(1), [g], z > 2.0, z, (2.0, 4.0), cell_size_px=S, novelty=12.0)
    d = dets([[64, 64, 160, 160]], ["person"])
    assert hf(core_cells=None, box_margin_px=0).decide(interp, d, stamp_ns=1).decision == "tracking"  # 0.49 covered
    out = hf(box_margin_px=0).decide(interp, d, stamp_ns=1)  # the default: the cells within 1 of its peak
    assert out.decision == "known_object" and out.suppressed[0]
    with pytest.raises(ValueError, match="core_cells"):
        hf(core_cells=-1)


# --------------------------------------------------------------------------- suppression


def test_a_region_covered_by_a_known_detection_is_suppressed_and_the_next_one_taken():
    person = group(block(2, 2, 3, 3), score=900.0)  # x 64..160, y 64..160
    crate = group(block(8, 12), score=300.0)  # x 384..448, y 256..320
    d = dets([[60, 60, 165, 170]], ["person"])
    out = hf().decide([person, crate], d, stamp_ns=1)
    assert out.suppressed.tolist() == [True, False]
    assert out.suppressed_by[0] == "person"
    assert out.coverage[0] == pytest.approx(1.0) and out.coverage[1] == 0.0
    assert out.focus.source == "hybrid" and out.decision == "tracking"
    np.testing.assert_allclose(out.focus.xy_px, crate.centroid_xy_px)


def test_only_known_regions_give_a_known_object_decision_without_focus():
    person = group(block(2, 2, 3, 3))
    out = hf().decide([person], dets([[60, 60, 165, 170]], ["person"]), stamp_ns=5)
    assert out.decision == "known_object" and out.focus.decision == "known_object"
    assert not out.focus.has_focus and out.focus.source == "none"
    assert out.focus.label == "person"
    np.testing.assert_allclose(out.focus.box_xyxy_px, [60, 60, 165, 170])
    # the same region without a detection is the focus
    free = hf().decide([person], Detections.empty(NAMES), stamp_ns=5)
    assert free.focus.has_focus and free.decision == "tracking"


def test_overlap_threshold_is_configurable():
    g = group(block(0, 0, 1, 4))  # x 0..128
    d = dets([[0, 0, 48, 32]], ["cup"])  # covers 1.5 of 4 cells
    assert not hf(overlap=0.5, box_margin_px=0).decide([g], d, stamp_ns=0).suppressed[0]
    assert hf(overlap=0.3, box_margin_px=0).decide([g], d, stamp_ns=0).suppressed[0]
    # the margin counts too: 16 px more on the right make it 2 of 4 cells
    assert hf(overlap=0.5, box_margin_px=16).decide([g], d, stamp_ns=0).suppressed[0]


def test_known_classes_restrict_what_suppresses():
    g = group(block(2, 2))
    d = dets([[64, 64, 128, 128]], ["cup"])
    assert hf().decide([g], d, stamp_ns=0).suppressed[0]
    out = hf(known_classes="person").decide([g], d, stamp_ns=0)
    assert not out.suppressed[0] and out.focus.has_focus


def test_low_confidence_detections_are_ignored():
    g = group(block(2, 2))
    d = dets([[64, 64, 128, 128]], ["person"], conf=0.3)
    assert hf(min_confidence=0.5).decide([g], d, stamp_ns=0).focus.has_focus
    assert not hf(min_confidence=0.2).decide([g], d, stamp_ns=0).focus.has_focus


# --------------------------------------------------------------------------- top-down task


def test_a_detected_object_of_interest_becomes_a_top_down_focus():
    crate = group(block(8, 12), score=300.0)
    d = dets([[100, 100, 140, 200], [300, 40, 360, 100]], ["person", "bottle"])
    out = hf(classes="bottle").decide([crate], d, stamp_ns=7)
    assert out.decision == "object_of_interest"
    f = out.focus
    assert f.source == "top_down" and f.label == "bottle" and f.decision == "object_of_interest"
    np.testing.assert_allclose(f.xy_px, [330, 70])
    np.testing.assert_allclose(f.box_xyxy_px, [300, 40, 360, 100])
    assert f.stamp_ns == 7 and len(f.region_cells) > 0
    # without the bottle, the unknown region is the focus
    out = hf(classes="bottle").decide([crate], d[[0]], stamp_ns=7)
    assert out.decision == "tracking"


def test_unknown_class_of_interest_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown class 'botle'.*bottle"):
        hf(classes="botle").decide([], dets([[0, 0, 10, 10]], ["bottle"]), stamp_ns=0)


# --------------------------------------------------------------------------- motion


def moving_group(t: int, shift=(-10.0, 4.0), start=(6, 8)):
    """A 2x2 object at cells `start` in frame 0, moved with the scene by `shift` px per frame."""
    r0, c0 = start
    dx, dy = shift
    x0, y0 = c0 * S + dx * t, r0 * S + dy * t
    cells = [(int(y // S), int(x // S)) for y in (y0 + 1, y0 + S + 1) for x in (x0 + 1, x0 + S + 1)]
    return group(sorted(set(cells)))


def test_target_is_propagated_by_the_ego_motion():
    h = hf(smoothing=0.0)
    h.decide([group(block(6, 8))], None, None, stamp_ns=0)
    box0 = h.target_["box_xyxy_px"].copy()
    shifts = [(-7.5, 2.0), (-8.0, 3.5), (12.0, -1.0)]
    total = np.zeros(2)
    for k, (dx, dy) in enumerate(shifts, start=1):
        total += (dx, dy)
        out = h.decide([], None, ImageMotion.translation(dx, dy), stamp_ns=k)
        np.testing.assert_allclose(out.predicted_box_xyxy_px, box0 + np.r_[total, total])
        if out.decision == "none":
            break  # an unconfirmed target is not held without support


def test_the_focus_box_of_a_target_moved_past_the_border_is_clipped_to_the_image():
    h = hf(smoothing=0.0, confirm_frames=1)
    h.decide([group(block(0, 0))], None, None, stamp_ns=0)  # box (0, 0, 64, 64), confirmed at once
    out = h.decide([], None, ImageMotion.translation(-20.0, -24.0), stamp_ns=1)  # held at its prediction
    assert out.decision == "novel_target"
    np.testing.assert_allclose(out.predicted_box_xyxy_px, [-20, -24, 44, 40])  # the track itself is not clipped
    np.testing.assert_allclose(out.focus.box_xyxy_px, [0, 0, 44, 40])  # what is published is inside the image
    np.testing.assert_allclose(out.focus.xy_px, [12, 8])


def test_tracking_then_novel_target_while_the_camera_moves():
    shift = (-10.0, 4.0)
    h = hf(confirm_frames=5, match_px=8.0)
    decisions, ids = [], []
    for t in range(8):
        motion = ImageMotion.translation(*shift) if t else None
        out = h.decide([moving_group(t, shift)], None, motion, stamp_ns=t)
        decisions.append(out.decision)
        ids.append(out.target_id)
        assert out.focus.decision == out.decision
        assert out.new_goal == (t == 4)
    assert decisions == ["tracking"] * 4 + ["novel_target"] * 4
    assert len(set(ids)) == 1
    assert len(h.goals_) == 1 and h.goals_[0].decision == "novel_target"
    assert out.focus.source == "bottom_up"  # no detector output was ever given


def test_without_motion_correction_a_fast_moving_target_is_lost():
    shift = (-96.0, 0.0)
    h = hf(confirm_frames=3, match_px=4.0)
    ids = [h.decide([moving_group(t, shift, start=(6, 14))], None, None, stamp_ns=t).target_id for t in range(5)]
    assert len(set(ids)) == 5  # a new target every frame
    h = hf(confirm_frames=3, match_px=4.0)
    ids = [
        h.decide([moving_group(t, shift, start=(6, 14))], None, ImageMotion.translation(*shift) if t else None, stamp_ns=t).target_id
        for t in range(5)
    ]
    assert len(set(ids)) == 1


def test_confirmed_target_is_held_at_its_prediction_then_released():
    shift = (-6.0, 0.0)
    h = hf(confirm_frames=2, max_coast_frames=3, smoothing=0.0)
    for t in range(3):
        out = h.decide([moving_group(t, shift)], None, ImageMotion.translation(*shift) if t else None, stamp_ns=t)
    assert out.decision == "novel_target"
    xy = out.focus.xy_px.copy()
    for k in range(1, 4):
        out = h.decide([], None, ImageMotion.translation(*shift), stamp_ns=10 + k)
        assert out.decision == "novel_target"
        np.testing.assert_allclose(out.focus.xy_px, xy + np.array(shift) * k)
    out = h.decide([], None, ImageMotion.translation(*shift), stamp_ns=20)
    assert out.decision == "none" and not out.focus.has_focus


def test_a_known_object_detected_on_the_prediction_inhibits_the_target():
    h = hf(confirm_frames=2)
    g = group(block(6, 8))
    h.decide([g], Detections.empty(NAMES), stamp_ns=0)
    assert h.decide([g], Detections.empty(NAMES), stamp_ns=1).decision == "novel_target"
    out = h.decide([], dets([[250, 180, 330, 260]], ["cup"]), stamp_ns=2)
    assert out.decision == "known_object" and out.focus.label == "cup"
    assert h.target_ is None


def test_a_much_stronger_region_replaces_an_unconfirmed_target():
    h = hf(switch_ratio=1.5)
    a, b = group(block(2, 2), score=100.0), group(block(10, 14), score=140.0)
    first = h.decide([a], None, stamp_ns=0).target_id
    assert h.decide([b, a], None, stamp_ns=1).target_id == first  # 140 <= 1.5 * 100: keep
    out = h.decide([group(block(10, 14), score=400.0), a], None, stamp_ns=2)
    assert out.target_id != first
    np.testing.assert_allclose(out.focus.xy_px, b.centroid_xy_px)


def test_stored_detections_move_with_the_scene_and_expire():
    d = dets([[64, 64, 160, 160]], ["person"])
    h = hf(max_detection_age=2)
    shift = ImageMotion.translation(32.0, 0.0)
    out = h.decide([group(block(2, 2, 3, 3))], d, stamp_ns=0)
    assert out.suppressed[0] and out.detections_age == 0
    # the person moved one cell right with the scene; the detector did not run
    out = h.decide([group(block(2, 3, 3, 3))], None, shift, stamp_ns=1)
    assert out.suppressed[0] and out.detections_age == 1
    np.testing.assert_allclose(out.detections.xyxy, [[96, 64, 192, 160]])
    out = h.decide([group(block(2, 4, 3, 3))], None, shift, stamp_ns=2)
    assert out.suppressed[0] and out.focus.source == "none"
    out = h.decide([group(block(2, 5, 3, 3))], None, shift, stamp_ns=3)  # expired
    assert not out.suppressed.any() and out.detections_age == -1 and out.focus.source == "bottom_up"


def test_smoothing_blends_measurement_and_prediction():
    h = hf(smoothing=0.5, match_px=64.0)
    h.decide([group(block(6, 8))], None, stamp_ns=0)
    xy0 = h.target_["xy_px"].copy()
    g = group(block(6, 9))  # measured 32 px to the right, no ego-motion
    out = h.decide([g], None, None, stamp_ns=1)
    np.testing.assert_allclose(out.focus.xy_px, 0.5 * g.centroid_xy_px + 0.5 * xy0)


def test_split_regions_that_touch_count_as_one():
    a = group([(5, 5)], score=60.0)
    b = group([(6, 6)], score=50.0)  # diagonal neighbour: a separate 4-connected group
    far = group([(12, 1)], score=90.0)
    out = hf().decide([far, a, b], None, stamp_ns=0)
    np.testing.assert_allclose(out.focus.xy_px, (60 * a.centroid_xy_px + 50 * b.centroid_xy_px) / 110)
    assert out.focus.score == pytest.approx(110.0)
    alone = hf(merge_px=None).decide([far, a, b], None, stamp_ns=0)
    np.testing.assert_allclose(alone.focus.xy_px, far.centroid_xy_px)


def test_no_candidates_and_no_detections_is_none():
    out = hf().decide([], None, stamp_ns=3)
    assert out.decision == "none" and out.focus.source == "none" and out.focus.decision == "none"
    assert out.focus.stamp_ns == 3


def test_reset_forgets_target_detections_and_goals():
    h = hf(confirm_frames=1)
    h.decide([group(block(2, 2))], dets([[400, 300, 500, 400]], ["cup"]), stamp_ns=0)
    assert h.target_ is not None and len(h.goals_) == 1
    h.reset()
    assert h.target_ is None and h.goals_ == [] and h.n_frames_ == 0
    assert h.decide([], None, stamp_ns=1).detections_age == -1


# --------------------------------------------------------------------------- inputs


def test_accepts_an_interpretation_and_a_perplexity_map():
    v = np.ones((15, 20), np.float32)
    v[8:10, 12:14] = 50.0
    pmap = PerplexityMap(v, S, 123)
    interp = PerplexityInterpreter(warmup_s=0.0, k_lo=1.0, k_hi=math.inf, image_wh=(W, H))
    interp.interpret(PerplexityMap(np.ones((15, 20), np.float32) + np.linspace(0, 0.1, 300, dtype=np.float32).reshape(15, 20), S, 0))
    it = interp.interpret(pmap)
    out = hf().decide(it, dets([[0, 0, 10, 10]], ["cup"]))
    assert out.focus.stamp_ns == 123 and out.focus.has_focus
    np.testing.assert_allclose(out.focus.xy_px, [13 * S, 9 * S])
    h = hf(interpreter=PerplexityInterpreter(warmup_s=0.0, k_hi=math.inf, image_wh=(W, H)))
    h.update(PerplexityMap(np.ones((15, 20), np.float32) + np.linspace(0, 0.1, 300, dtype=np.float32).reshape(15, 20), S, 0))
    f = h.update(pmap, Detections.empty(NAMES), (0.0, 0.0))
    assert isinstance(f, FocusPoint) and f.has_focus and f.source == "hybrid"


def test_ego_motion_forms():
    h = hf(smoothing=0.0, confirm_frames=1)
    h.decide([group(block(6, 8))], None, stamp_ns=0)
    box = h.target_["box_xyxy_px"].copy()
    out = h.decide([], None, (5.0, -3.0), stamp_ns=1)
    np.testing.assert_allclose(out.predicted_box_xyxy_px, box + [5, -3, 5, -3])
    out = h.decide([], None, np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]]), stamp_ns=2)
    np.testing.assert_allclose(out.predicted_box_xyxy_px, box + [6, -3, 6, -3])


def test_bad_inputs_give_clear_errors():
    h = hf()
    with pytest.raises(TypeError, match="candidates must be an Interpretation"):
        h.decide("groups", None, stamp_ns=0)
    with pytest.raises(ValueError, match="stamp_ns is needed"):
        h.decide([group(block(1, 1))], None)
    with pytest.raises(TypeError, match="detections must be"):
        h.decide([], [[0, 0, 1, 1]], stamp_ns=0)
    with pytest.raises(ValueError, match="ego_motion must be a shift"):
        h.decide([], None, np.zeros(3), stamp_ns=0)
    with pytest.raises(TypeError, match="ego_motion must be"):
        h.decide([], None, "left", stamp_ns=0)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"overlap": 0.0}, "overlap must be > 0"),
        ({"overlap": 1.5}, r"overlap must be in \[0, 1\]"),
        ({"smoothing": 1.0}, r"smoothing must be in \[0, 1\)"),
        ({"switch_ratio": 0.5}, "switch_ratio must be >= 1"),
        ({"confirm_frames": 0}, "confirm_frames must be >= 1"),
        ({"match_px": -1.0}, "match_px must be >= 0"),
        ({"image_wh": (640,)}, "image_wh must be"),
        ({"classes": []}, "classes is empty"),
        ({"interpreter": object()}, "interpreter must be a PerplexityInterpreter"),
    ],
)
def test_bad_parameters_give_clear_errors(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        HybridFocus(**kw)


def test_every_decision_is_documented():
    assert set(DECISIONS) == {"novel_target", "tracking", "known_object", "object_of_interest", "none"}


def test_wants_detection_before_an_unchecked_new_target():
    h = hf(confirm_frames=1)
    g, other = group(block(6, 8)), group(block(1, 1))
    assert h.wants_detection([g])  # nothing checked yet
    h.decide([g], dets([[32, 32, 96, 96]], ["person"]), stamp_ns=0)  # target on g, a person at `other`
    state = (h.target_["id"], h.n_frames_)
    assert h.target_["confirmed"]
    assert not h.wants_detection([g])  # agrees with the target
    assert h.wants_detection([group(block(6, 8), score=400.0)])  # agrees, but a sudden surge of curiosity
    assert not h.wants_detection([other])  # covered by the stored detection
    assert not h.wants_detection([group(block(10, 14))])  # elsewhere, but the target would be held
    assert h.wants_detection([group(block(10, 14), score=400.0)])  # elsewhere and strong: a new target
    # a shift that moves the stored person box off `other` leaves it unchecked (and strong enough)
    assert h.wants_detection([group(block(1, 1), score=400.0)], (200.0, 0.0))
    assert (h.target_["id"], h.n_frames_) == state  # changes nothing
    assert h.wants_detection(PerplexityMap(np.ones((15, 20), np.float32), S, 0))
    assert not h.wants_detection([])
    fresh = hf()
    fresh.decide([], Detections.empty(NAMES), stamp_ns=0)
    assert fresh.wants_detection([g])  # no target: any unchecked region would become one
