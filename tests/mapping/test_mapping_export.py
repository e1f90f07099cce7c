"""Exporters: ROS map_server PGM + YAML, PNG with markers, landmarks JSON / GeoJSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hybridfocus.io.maps import (
    PGM_FREE,
    PGM_OCCUPIED,
    PGM_UNKNOWN,
    read_map_pgm_yaml,
    write_landmarks_geojson,
    write_landmarks_json,
    write_map_pgm_yaml,
    write_map_png,
)
from hybridfocus.mapping import LandmarkMap, OccupancyGrid


def _grid():
    lo = np.zeros((5, 8), np.float32)
    lo[0, :] = -3.0  # bottom row (lowest y) free
    lo[4, 7] = 3.0  # top-right occupied
    return OccupancyGrid(lo, 0.05, (-1.0, 2.0))


def test_pgm_yaml_round_trip(tmp_path):
    g = _grid()
    y, p = write_map_pgm_yaml(g, tmp_path / "map.yaml")
    assert p.name == "map.pgm"
    text = y.read_text()
    for line in ("image: map.pgm", "mode: trinary", "resolution: 0.05", "origin: [-1.000000, 2.000000, 0.0]",
                 "negate: 0", "occupied_thresh: 0.65", "free_thresh: 0.196"):
        assert line in text
    raw = p.read_bytes()
    assert raw.startswith(b"P5\n")
    back = read_map_pgm_yaml(y)
    np.testing.assert_array_equal(back.states(), g.states())
    assert back.origin_xy_m == pytest.approx(g.origin_xy_m) and back.resolution_m == pytest.approx(0.05)
    img = np.frombuffer(raw[-40:], np.uint8).reshape(5, 8)  # north up: row 0 of the image = top of the map
    assert img[0, 7] == PGM_OCCUPIED and np.all(img[4] == PGM_FREE) and img[2, 2] == PGM_UNKNOWN
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_png_and_landmark_files(tmp_path):
    import cv2
    m = LandmarkMap()
    m.add("cup", (-0.9, 2.1), 0)
    m.add("cup", (-0.9, 2.1), 1)
    m.add_curious((-0.7, 2.2), 2)
    png = write_map_png(_grid(), tmp_path / "map.png", m.landmarks_, scale=3, path_xy_m=np.array([[-1, 2], [-0.8, 2.2]]),
                        truth=[{"class": "cup", "x_m": -0.9, "y_m": 2.1}])
    img = cv2.imread(str(png))
    assert img.shape == (15, 24, 3)
    js = json.loads(write_landmarks_json(m.landmarks_, tmp_path / "landmarks.json").read_text())
    assert [(d["class"], d["kind"], d["n"]) for d in js] == [("cup", "object", 2), ("curious", "curious", 1)]
    assert js[0]["x_m"] == pytest.approx(-0.9) and js[0]["y_m"] == pytest.approx(2.1)
    gj = json.loads(write_landmarks_geojson(m.landmarks_, tmp_path / "landmarks.geojson").read_text())
    assert gj["type"] == "FeatureCollection" and gj["properties"]["units"] == "m"
    f0 = gj["features"][0]
    assert f0["geometry"] == {"type": "Point", "coordinates": [pytest.approx(-0.9), pytest.approx(2.1)]}
    assert f0["properties"]["class"] == "cup" and f0["properties"]["n"] == 2
    with pytest.raises(ValueError, match="needs 'class'"):
        write_landmarks_json([{"x_m": 0, "y_m": 0}], tmp_path / "bad.json")


def test_a_map_image_in_a_subfolder_round_trips_as_map_server_reads_it(tmp_path):
    g = _grid()
    y, p = write_map_pgm_yaml(g, tmp_path / "map.yaml", pgm_name="images/map.pgm")
    assert p == tmp_path / "images" / "map.pgm" and "image: images/map.pgm" in y.read_text()
    np.testing.assert_array_equal(read_map_pgm_yaml(y).states(), g.states())  # "Invalid name 'images/map.pgm'" before
    (tmp_path / "abs.yaml").write_text(y.read_text().replace("images/map.pgm", str(p)))  # an absolute image path
    np.testing.assert_array_equal(read_map_pgm_yaml(tmp_path / "abs.yaml").states(), g.states())
    with pytest.raises(ValueError, match="inside the YAML's folder"):
        write_map_pgm_yaml(g, tmp_path / "m.yaml", pgm_name="../m.pgm")


def test_landmark_files_take_numpy_values_and_the_png_names_what_cannot_be_drawn(tmp_path):
    rec = [{"class": "cup", "x_m": np.float64(1.0), "y_m": np.float32(0.5), "n": np.int64(3)}]
    gj = json.loads(write_landmarks_geojson(rec, tmp_path / "l.geojson").read_text())  # int64: TypeError before
    assert gj["features"][0]["properties"]["n"] == 3
    with pytest.raises(ValueError, match="landmark 'cup' \\(nan, 0.0\\) m is not finite"):
        write_map_png(_grid(), tmp_path / "a.png", [{"class": "cup", "x_m": math.nan, "y_m": 0.0}])
    with pytest.raises(ValueError, match="a path point"):
        write_map_png(_grid(), tmp_path / "b.png", path_xy_m=np.array([[0.0, 0.0], [math.inf, 1.0]]))
    far = write_map_png(_grid(), tmp_path / "c.png", [{"class": "cup", "x_m": 1e15, "y_m": -1e15}],
                        path_xy_m=np.array([[0.0, 0.0], [1e12, 1e12]]))  # off the image: drawn nowhere, no overflow
    assert far.stat().st_size > 0
    with pytest.raises(ValueError, match="the grid is empty"):
        write_map_png(OccupancyGrid(np.zeros((0, 0), np.float32), 0.05, (0.0, 0.0)), tmp_path / "d.png")


def test_reader_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_map_pgm_yaml(tmp_path / "none.yaml")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\n")
    with pytest.raises(ValueError, match="origin"):
        read_map_pgm_yaml(tmp_path / "m.yaml")
