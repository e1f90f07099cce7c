"""The shared image-plane geometry (hybridfocus.geometry): cell grid and focal length."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hybridfocus.geometry import (
    cell_areas_px,
    cell_centres_xy_px,
    cells_box_xyxy_px,
    cells_of_points,
    focal_px_from_hfov,
    grid_shape,
)
from hybridfocus.mapping import CameraIntrinsics


def test_grid_counts_cut_cells_and_areas_add_up():
    assert grid_shape((640, 480), 32) == (15, 20)
    assert grid_shape((100, 50), 32) == (2, 4)
    a = cell_areas_px((2, 4), 32, (100, 50))
    assert a.sum() == 100 * 50 and a[1, 3] == 4 * 18


def test_centres_of_cut_cells_lie_in_the_image():
    c = cell_centres_xy_px(np.array([1]), np.array([3]), 32, (100, 50))
    np.testing.assert_allclose(c, [[98.0, 41.0]])
    np.testing.assert_allclose(cell_centres_xy_px(1, 3, 32), [112.0, 48.0])
    np.testing.assert_allclose(cells_box_xyxy_px(np.array([[0, 2], [1, 3]]), 32, (100, 50)), [64, 0, 100, 50])


@given(st.lists(st.tuples(st.floats(0, 639.9), st.floats(0, 479.9)), min_size=1, max_size=30), st.integers(4, 64))
def test_points_fall_in_the_cells_that_hold_them(pts, s):
    p = np.array(pts)
    cells = cells_of_points(p, s, grid_shape((640, 480), s))
    boxes = [cells_box_xyxy_px(c[None], s) for c in cells]
    for x, y in p:
        assert any(b[0] <= x < b[2] and b[1] <= y < b[3] for b in boxes)
    assert len(np.unique(cells, axis=0)) == len(cells)


def test_focal_length_inverts_the_field_of_view():
    f = focal_px_from_hfov(62.2, 640)
    assert CameraIntrinsics(640, 480, f, f, 320, 240).hfov_deg == pytest.approx(62.2)
    assert focal_px_from_hfov(90, 200) == pytest.approx(100.0)
    for bad in (0, 180, math.nan):
        with pytest.raises(ValueError, match="hfov_deg"):
            focal_px_from_hfov(bad, 640)


def test_one_pinhole_camera_from_focal_or_field_of_view():
    import math

    from hybridfocus.egomotion import DownwardCamera, ForwardCamera
    from hybridfocus.geometry import PinholeCamera
    from hybridfocus.mapping.geometry import CameraIntrinsics

    assert CameraIntrinsics is PinholeCamera
    a = PinholeCamera.from_focal_or_hfov((640, 480), hfov_deg=90.0)
    assert a.focal_px == pytest.approx(320.0) and a.image_wh == (640, 480) and (a.cx_px, a.cy_px) == (320.0, 240.0)
    b = PinholeCamera.from_focal_or_hfov((640, 480), focal_px=320.0)
    assert b.fx_px == pytest.approx(a.fx_px) and b.fy_px == b.fx_px and b.hfov_deg == pytest.approx(90.0)
    with pytest.raises(ValueError, match="one of them"):
        PinholeCamera.from_focal_or_hfov((640, 480))
    with pytest.raises(ValueError, match="one of them"):
        PinholeCamera.from_focal_or_hfov((640, 480), 320.0, 90.0)
    d = DownwardCamera.from_pinhole(a, 2.0)
    assert d == DownwardCamera.from_fov(math.radians(90.0), 2.0, (640, 480)) and d.metres_per_px == pytest.approx(2.0 / 320.0)
    assert ForwardCamera.from_pinhole(a, depth_m=3.0) == ForwardCamera.from_fov(math.radians(90.0), (640, 480), depth_m=3.0)
