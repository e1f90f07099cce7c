"""Top-down focus: objects of interest by class name -> FocusPoints."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.focus.top_down import (
    TopDownFocus,
    box_cells,
    match_class_ids,
    objects_of_interest,
    parse_class_list,
    top_down_focus,
    top_down_focus_points,
)
from hybridfocus.types import Detections

NAMES = ("person", "bottle", "cup", "dining table")


def dets() -> Detections:
    return Detections(
        xyxy=np.array([[0, 0, 100, 200], [300, 100, 340, 180], [400, 300, 470, 380], [10, 10, 30, 30]], np.float32),
        confidence=np.array([0.9, 0.5, 0.7, 0.6], np.float32),
        class_id=np.array([0, 1, 2, 1], np.int32),
        class_names=NAMES,
    )


def test_bottle_is_the_object_of_interest():
    pts = top_down_focus_points(dets(), stamp_ns=42, classes="bottle")
    assert [p.label for p in pts] == ["bottle", "bottle"]
    best = pts[0]
    assert best.source == "top_down" and best.stamp_ns == 42 and best.has_focus
    assert best.score == pytest.approx(0.6)
    np.testing.assert_allclose(best.box_xyxy_px, [10, 10, 30, 30])
    np.testing.assert_allclose(best.xy_px, [20, 20])
    assert best.xy_px.dtype == np.float64 and best.region_cells.dtype == np.int32
    assert best.region_cells.tolist() == [[0, 0]]


def test_rankings():
    d = dets()
    assert [p.label for p in top_down_focus_points(d, 0)] == ["person", "cup", "bottle", "bottle"]
    by_area = top_down_focus_points(d, 0, rank="area")
    assert [p.label for p in by_area][:2] == ["person", "cup"]
    prio = top_down_focus_points(d, 0, classes="cup,bottle", rank="priority")
    assert [(p.label, round(p.score, 2)) for p in prio] == [("cup", 0.7), ("bottle", 0.6), ("bottle", 0.5)]
    assert len(top_down_focus_points(d, 0, max_points=2)) == 2
    assert [p.label for p in top_down_focus_points(d, 0, min_confidence=0.65)] == ["person", "cup"]


def test_no_object_of_interest_gives_no_focus():
    d = dets()
    assert top_down_focus_points(d, 7, classes="dining_table") == []
    none = top_down_focus(d, 7, classes="Dining Table")
    assert none.source == "none" and not none.has_focus and none.stamp_ns == 7
    assert top_down_focus(Detections.empty(NAMES), 3).source == "none"
    assert top_down_focus(d, 1, classes=["cup"]).label == "cup"


def test_stage():
    stage = TopDownFocus(classes="bottle, cup", rank="priority", cell_size_px=32)
    f = stage.update(dets(), 5, image_wh=(640, 480))
    assert f.label == "bottle" and f.score == pytest.approx(0.6)
    assert len(stage.points(dets(), 5)) == 3
    stage.reset()
    assert stage.classes == ("bottle", "cup")
    with pytest.raises(ValueError, match="rank"):
        TopDownFocus(rank="random")
    with pytest.raises(ValueError, match="min_confidence"):
        TopDownFocus(min_confidence=2)


def test_class_matching():
    assert match_class_ids(NAMES, None) is None
    assert match_class_ids(NAMES, "Cup, BOTTLE,cup").tolist() == [2, 1]
    assert match_class_ids(NAMES, ["dining_table", 0]).tolist() == [3, 0]
    assert match_class_ids(NAMES, "2").tolist() == [2]
    assert match_class_ids(NAMES, "mug", aliases={"mug": "cup"}).tolist() == [2]
    with pytest.raises(ValueError, match="did you mean 'bottle'"):
        match_class_ids(NAMES, "botle")
    with pytest.raises(ValueError, match="out of range"):
        match_class_ids(NAMES, 9)
    with pytest.raises(ValueError, match="empty"):
        parse_class_list(" , ")
    with pytest.raises(TypeError):
        parse_class_list([1.5])
    with pytest.raises(ValueError, match="no class names"):
        match_class_ids((), "cup")
    assert match_class_ids((), [3]).tolist() == [3]


def test_objects_of_interest_sorted_and_typed():
    out = objects_of_interest(dets(), "bottle")
    assert out.labels == ["bottle", "bottle"] and out.confidence.tolist() == pytest.approx([0.6, 0.5])
    with pytest.raises(TypeError, match="Detections"):
        objects_of_interest([1, 2], "cup")


def test_box_cells():
    assert box_cells([0, 0, 32, 32], 32).tolist() == [[0, 0]]
    assert box_cells([31, 0, 33, 10], 32).tolist() == [[0, 0], [0, 1]]
    assert box_cells([10, 10, 10, 10], 32).tolist() == [[0, 0]]  # a point still has its cell
    np.testing.assert_array_equal(box_cells([600, 440, 640, 480], 32, image_wh=(640, 480)), [[13, 18], [13, 19], [14, 18], [14, 19]])
    assert box_cells([630, 470, 700, 700], 32, image_wh=(640, 480)).tolist() == [[14, 19]]
    with pytest.raises(ValueError, match="finite"):
        box_cells([0, 0, np.nan, 1], 32)
