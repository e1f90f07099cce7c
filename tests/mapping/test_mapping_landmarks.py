"""Landmark fusion: gate, running mean and covariance, classes, curious objects, order."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.mapping import CameraIntrinsics, LandmarkMap, SemanticMapper, Sighting, locate_detections
from hybridfocus.types import Detections, FocusPoint, LaserScan2D, Pose2D


def test_running_mean_covariance_count_and_times():
    rng = np.random.default_rng(0)
    pts = rng.normal([1.0, 2.0], 0.05, size=(50, 2))
    lm_map = LandmarkMap(gate_m=0.5)
    for i, p in enumerate(pts):
        lm_map.add("bottle", p, stamp_ns=100 + i)
    assert len(lm_map) == 1
    lm = lm_map.landmarks_[0]
    assert lm.n == 50 and lm.first_seen_ns == 100 and lm.last_seen_ns == 149
    np.testing.assert_allclose(lm.mean_xy_m, pts.mean(0), atol=1e-12)
    np.testing.assert_allclose(lm.spread_cov_m2, np.cov(pts.T, ddof=0), atol=1e-12)
    np.testing.assert_allclose(lm.cov_xy_m2, np.eye(2) * 0.05**2 / 50, rtol=1e-9)  # default sigma / n


def test_information_weighting():
    m = LandmarkMap(gate_m=1.0)
    m.add("cup", (0.0, 0.0), 0, cov_m2=np.eye(2) * 0.01)
    lm = m.add("cup", (0.3, 0.0), 1, cov_m2=np.eye(2) * 0.04)
    assert lm.mean_xy_m[0] == pytest.approx(0.3 * 0.25 / 1.25)  # weights 100 and 25
    np.testing.assert_allclose(lm.cov_xy_m2, np.eye(2) / 125)


def test_gate_and_classes():
    m = LandmarkMap(gate_m=0.3)
    a = m.add("chair", (0, 0), 0)
    b = m.add("chair", (0.5, 0), 1)  # outside the gate: a new chair
    c = m.add("person", (0, 0), 2)  # same place, other class: never merged
    d = m.add("chair", (0.45, 0.05), 3)  # nearest chair within the gate
    assert len({a.landmark_id, b.landmark_id, c.landmark_id}) == 3
    assert d is b and b.n == 2 and a.n == 1 and c.n == 1


def test_curious_objects_are_their_own_kind():
    m = LandmarkMap(gate_m=0.5, curious_gate_m=0.2)
    obj = m.add("curious", (0, 0), 0)  # a *class* named "curious" is still an object
    cur = m.add_curious((0, 0), 1)
    assert cur is not obj and cur.kind == "curious" and obj.kind == "object"
    assert m.add_curious((0.15, 0), 2) is cur
    assert m.add_curious((0.3, 0), 3) is not cur  # curious gate is 0.2 m
    assert [lm.landmark_id for lm in m.confirmed(2)] == [cur.landmark_id]
    assert len(m.confirmed(1, kind="curious")) == 2


def test_out_of_order_sightings_raise():
    m = LandmarkMap()
    m.add("cup", (0, 0), 10)
    m.add("cup", (0, 0), 10)  # equal stamps are fine (one frame, several boxes)
    with pytest.raises(ValueError, match="time order"):
        m.add("cup", (0, 0), 9)


def test_mahalanobis_gate():
    m = LandmarkMap(gate_m=1.0, mahalanobis_gate=3.0)
    for i in range(5):
        m.add("cup", (0.001 * i, 0.0), i, cov_m2=np.eye(2) * 1e-4)
    far = m.add("cup", (0.5, 0.0), 10, cov_m2=np.eye(2) * 1e-4)  # within 1 m, but 50 sigma away
    assert far.n == 1 and len(m) == 2


def test_bad_sightings_rejected():
    with pytest.raises(ValueError, match="finite"):
        Sighting("cup", np.array([np.nan, 0.0]), 0)
    with pytest.raises(ValueError, match="positive definite"):
        Sighting("cup", np.zeros(2), 0, cov_m2=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="label"):
        Sighting("", np.zeros(2), 0)
    with pytest.raises(ValueError, match="kind"):
        Sighting("cup", np.zeros(2), 0, kind="other")


def _wall_scan(d=2.0):
    return LaserScan2D(np.full(360, d, np.float32), 0.0, np.pi / 180, 0.12, 3.5, stamp_ns=5)


def test_locate_detections_reasons():
    cam = CameraIntrinsics.from_hfov(62.2, 640, 480)
    boxes = np.array(
        [
            [300, 100, 340, 300],  # fine
            [-20, 100, 40, 300],  # partly outside the image
            [0, 100, 40, 300],  # touching the border: truncated
            [700, 100, 760, 300],  # entirely outside
            [300, 100, 340, 300],  # low confidence
        ],
        np.float32,
    )
    dets = Detections(boxes, np.array([0.9, 0.9, 0.9, 0.9, 0.1], np.float32), np.zeros(5, np.int32), ("cup",))
    out = locate_detections(dets, _wall_scan(), Pose2D(0, 0, 0), cam, min_confidence=0.3, depth="surface")
    assert [o.reason for o in out] == ["", "outside_image", "truncated", "outside_image", "low_confidence"]
    assert out[0].sighting.xy_m == pytest.approx([2.0, 0.0], abs=1e-6)
    none = locate_detections(dets[:1], LaserScan2D(np.zeros(360, np.float32), 0.0, np.pi / 180, 0.12, 3.5), Pose2D(0, 0, 0), cam)
    assert none[0].reason == "no_range" and none[0].sighting is None


def test_semantic_mapper_stage():
    cam = CameraIntrinsics.from_hfov(62.2, 640, 480)
    mapper = SemanticMapper(cam, min_sightings=2, locate_kwargs={"depth": "surface"})
    dets = Detections(np.array([[300, 100, 340, 300]], np.float32), np.ones(1, np.float32), np.zeros(1, np.int32), ("cup",))
    focus = FocusPoint(np.array([100.0, 200.0]), 1.0, "hybrid", 5, box_xyxy_px=np.array([90.0, 150, 110, 250]))
    for t in range(3):
        scan = LaserScan2D(np.full(360, 2.0, np.float32), 0.0, np.pi / 180, 0.12, 3.5, stamp_ns=t)
        mapper.update(scan, Pose2D(0, 0, 0), dets, FocusPoint(focus.xy_px, 1.0, "hybrid", t, box_xyxy_px=focus.box_xyxy_px))
    smap = mapper.semantic_map
    kinds = sorted((lm.label, lm.kind, lm.n) for lm in smap.landmarks)
    assert kinds == [("cup", "object", 3), ("curious", "curious", 3)]
    assert smap.grid.shape[0] > 0
    with pytest.raises(ValueError, match="time order"):
        mapper.update(LaserScan2D(np.full(360, 2.0, np.float32), 0.0, np.pi / 180, 0.12, 3.5, stamp_ns=1), Pose2D(0, 0, 0), dets)
    mapper.reset()
    assert len(mapper.landmarks_) == 0
