"""NMS against a brute-force oracle (hypothesis) and hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.detect import batched_nms, box_iou, nms


def iou_scalar(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = max(0.0, a[2] - a[0]) * max(0.0, a[3] - a[1]) + max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def oracle(boxes, scores, classes, thr):
    """Brute force greedy NMS: repeatedly take the best remaining box, drop what it overlaps."""
    remaining = list(range(len(boxes)))
    keep = []
    while remaining:
        best = min(remaining, key=lambda i: (-scores[i], i))
        keep.append(best)
        remaining = [
            j for j in remaining
            if j != best and not (classes[j] == classes[best] and iou_scalar(boxes[best], boxes[j]) > thr)
        ]
    return keep


coord = st.integers(0, 40).map(float)


@st.composite
def box_sets(draw):
    n = draw(st.integers(0, 25))
    boxes = []
    for _ in range(n):
        x0, y0 = draw(coord), draw(coord)
        boxes.append([x0, y0, x0 + draw(st.integers(0, 30)), y0 + draw(st.integers(0, 30))])
    scores = [draw(st.sampled_from([0.1, 0.3, 0.5, 0.7, 0.9])) for _ in range(n)]  # ties on purpose
    classes = [draw(st.integers(0, 2)) for _ in range(n)]
    thr = draw(st.sampled_from([0.0, 0.3, 0.5, 0.7, 1.0]))
    return np.array(boxes, float).reshape(-1, 4), np.array(scores), np.array(classes), thr


@settings(max_examples=300, deadline=None)
@given(box_sets())
def test_batched_nms_matches_oracle(data):
    boxes, scores, classes, thr = data
    got = batched_nms(boxes, scores, classes, thr).tolist()
    want = oracle(boxes.tolist(), scores.tolist(), classes.tolist(), thr)
    assert got == want


@settings(max_examples=200, deadline=None)
@given(box_sets())
def test_agnostic_nms_matches_oracle_and_properties(data):
    boxes, scores, _, thr = data
    got = nms(boxes, scores, thr)
    assert got.tolist() == oracle(boxes.tolist(), scores.tolist(), [0] * len(boxes), thr)
    kept = set(got.tolist())
    iou = box_iou(boxes, boxes)
    # no two kept boxes overlap beyond the threshold
    for a in kept:
        for b in kept:
            assert a == b or iou[a, b] <= thr
    # every dropped box overlaps a kept box that ranks before it
    rank = {i: r for r, i in enumerate(np.lexsort((np.arange(len(scores)), -scores)))}
    for j in set(range(len(boxes))) - kept:
        assert any(iou[k, j] > thr and rank[k] < rank[j] for k in kept)


@settings(max_examples=100, deadline=None)
@given(box_sets(), box_sets())
def test_box_iou_matches_scalar(a, b):
    got = box_iou(a[0], b[0])
    want = np.array([[iou_scalar(x, y) for y in b[0]] for x in a[0]]).reshape(len(a[0]), len(b[0]))
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_nms_hand_made():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30], [0, 0, 10, 10]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    assert nms(boxes, scores, 0.5).tolist() == [3, 2]
    assert batched_nms(boxes, scores, np.array([0, 0, 0, 1]), 0.5).tolist() == [3, 0, 2]
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).tolist() == []
    assert batched_nms(np.zeros((0, 4)), np.zeros(0), np.zeros(0, int), 0.5).tolist() == []


def test_nms_bad_shapes():
    with pytest.raises(ValueError, match=r"shape \(n, 4\)"):
        nms(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="scores must have shape"):
        nms(np.zeros((3, 4)), np.zeros(2))
    with pytest.raises(ValueError, match="class_ids"):
        batched_nms(np.zeros((3, 4)), np.zeros(3), np.zeros(2))
