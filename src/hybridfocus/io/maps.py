"""Exporters for semantic maps (L3, I/O): ROS map_server PGM + YAML, PNG with markers, JSON, GeoJSON.

All files are written atomically (temporary file in the same folder, then ``os.replace``).

- :func:`write_map_pgm_yaml` / :func:`read_map_pgm_yaml`: the ROS ``map_server`` /
  ``map_saver`` format. The PGM (binary P5) is "trinary": 254 free, 0 occupied, 205
  unknown, north (+y) up; the YAML gives ``image``, ``mode``, ``resolution``, ``origin``
  (map-frame pose of the lower-left pixel: ``[x, y, yaw]``), ``negate``,
  ``occupied_thresh: 0.65`` and ``free_thresh: 0.196`` (ROS defaults; they tell map_server
  how to read the grey levels, so unknown 205 = p 0.196 stays unknown).
- :func:`write_map_png`: the grid as a greyscale picture with a coloured marker and the
  class name per landmark (and an optional robot path). OpenCV is imported lazily.
- :func:`write_landmarks_json`: ``[{class, x_m, y_m, n, ...}]``.
- :func:`write_landmarks_geojson`: a GeoJSON ``FeatureCollection`` of points. Coordinates
  are map-frame metres (a local Cartesian frame, not WGS84 longitude/latitude); the
  collection says so in its ``properties``.
"""

from __future__ import annotations

import colorsys
import math
import os
import zlib
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..mapping.landmarks import Landmark
from ..mapping.occupancy import CELL_FREE, CELL_OCCUPIED, OccupancyGrid
from ..viz.overlay import pixel_coords
from .writers import atomic_path, write_json_atomic
from .._fileerrors import reading

__all__ = [
    "PGM_FREE",
    "PGM_OCCUPIED",
    "PGM_UNKNOWN",
    "grid_to_pgm_array",
    "write_map_pgm_yaml",
    "read_map_pgm_yaml",
    "write_map_png",
    "landmark_records",
    "write_landmarks_json",
    "write_landmarks_geojson",
    "class_colour_bgr",
]

PGM_FREE = 254
PGM_OCCUPIED = 0
PGM_UNKNOWN = 205


def grid_to_pgm_array(grid: OccupancyGrid) -> np.ndarray:
    """Trinary map image, shape (rows, cols), uint8, row 0 = the grid's top (largest y)."""
    st = grid.states()
    img = np.full(st.shape, PGM_UNKNOWN, np.uint8)
    img[st == CELL_FREE] = PGM_FREE
    img[st == CELL_OCCUPIED] = PGM_OCCUPIED
    return np.ascontiguousarray(img[::-1])


def write_map_pgm_yaml(grid: OccupancyGrid, yaml_path: str | os.PathLike, *, pgm_name: str | None = None) -> tuple[Path, Path]:
    """Write ``grid`` as a ROS map_server map: ``<stem>.pgm`` next to ``yaml_path``.

    Parameters
    ----------
    grid : OccupancyGrid
    yaml_path : path-like
        The ``.yaml`` file; the image goes next to it.
    pgm_name : str, optional
        Image file name (default: the YAML's stem + ``.pgm``), or a path relative to the YAML's
        folder (which the YAML then names, as map_server reads it).

    Returns
    -------
    (yaml_path, pgm_path)
    """
    if not isinstance(grid, OccupancyGrid):
        raise TypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
    yaml_path = Path(yaml_path)
    rel = Path(pgm_name or yaml_path.stem + ".pgm")
    if rel.is_absolute() or ".." in rel.parts:
        raise ValueError(f"pgm_name must be a path inside the YAML's folder, got {pgm_name!r}")
    pgm_path = yaml_path.parent / rel
    img = grid_to_pgm_array(grid)
    h, w = img.shape
    with atomic_path(pgm_path) as tmp:
        tmp.write_bytes(f"P5\n# hybridfocus occupancy grid, {grid.resolution_m} m/cell\n{w} {h}\n255\n".encode() + img.tobytes())
    ox, oy = grid.origin_xy_m
    text = (
        f"image: {rel.as_posix()}\n"
        "mode: trinary\n"
        f"resolution: {grid.resolution_m:.6g}\n"
        f"origin: [{ox:.6f}, {oy:.6f}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )
    with atomic_path(yaml_path) as tmp:
        tmp.write_text(text)
    return yaml_path, pgm_path


def _read_pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
    if tokens[0] != b"P5":
        raise ValueError(f"{path} is not a binary PGM (P5) file")
    w, h, maxval = int(tokens[1]), int(tokens[2]), int(tokens[3])
    if maxval > 255:
        raise ValueError(f"{path}: 16-bit PGM is not supported")
    pixels = np.frombuffer(data, np.uint8, count=w * h, offset=pos + 1)
    return pixels.reshape(h, w).copy()


def read_map_pgm_yaml(yaml_path: str | os.PathLike) -> OccupancyGrid:
    """Read a map_server map (trinary or scale mode) into an :class:`OccupancyGrid`.

    Occupied cells get log-odds +4, free cells -4, unknown 0; other grey levels are
    converted through their probability (``p = (255 - v) / 255``, or ``v / 255`` when negated).
    """
    yaml_path = Path(yaml_path)
    if not yaml_path.exists():
        raise FileNotFoundError(f"map YAML not found: {yaml_path}")
    with reading(yaml_path, "map_server map", "write it again (e.g. rosrun map_server map_saver, or write_map_pgm_yaml)"):
        return _read_map(yaml_path)


def _read_map(yaml_path: Path) -> OccupancyGrid:
    meta: dict[str, str] = {}
    for line in yaml_path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if ":" in line:
            k, v = line.split(":", 1)
            meta[k.strip()] = v.strip()
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise ValueError(f"{yaml_path}: missing '{key}'")
    origin = [float(v) for v in meta["origin"].strip("[]").split(",")]
    image = meta["image"].strip("'\"")
    pgm_path = yaml_path.parent / image  # as map_server: relative to the YAML's folder, or absolute
    if not pgm_path.is_file():
        raise FileNotFoundError(f"{yaml_path} names the image {image!r}, which is not at {str(pgm_path)!r}")
    with reading(pgm_path, "PGM map image", "write the map again"):
        img = _read_pgm(pgm_path)[::-1]
    negate = int(meta.get("negate", "0"))
    occ_t = float(meta.get("occupied_thresh", "0.65"))
    free_t = float(meta.get("free_thresh", "0.196"))
    p = (img.astype(np.float64) / 255.0) if negate else (255.0 - img.astype(np.float64)) / 255.0
    lo = np.zeros(img.shape, np.float32)
    lo[p > occ_t] = 4.0
    lo[p < free_t] = -4.0
    return OccupancyGrid(lo, float(meta["resolution"]), (origin[0], origin[1]), occ_t, free_t)


def class_colour_bgr(label: str) -> tuple[int, int, int]:
    """A stable, saturated BGR colour for a class name."""
    h = (zlib.crc32(label.encode()) % 360) / 360.0
    r, g, b = colorsys.hsv_to_rgb(h, 0.85, 0.95)
    return int(b * 255), int(g * 255), int(r * 255)


def landmark_records(landmarks: Iterable[Landmark | dict]) -> list[dict]:
    """Landmarks as plain dicts (``Landmark.to_dict()`` for :class:`Landmark`; dicts pass through)."""
    out = []
    for lm in landmarks:
        d = lm.to_dict() if isinstance(lm, Landmark) else dict(lm)
        for key in ("class", "x_m", "y_m"):
            if key not in d:
                raise ValueError(f"a landmark record needs '{key}', got keys {sorted(d)}")
        out.append(d)
    return out


def write_map_png(
    grid: OccupancyGrid,
    path: str | os.PathLike,
    landmarks: Iterable[Landmark | dict] = (),
    *,
    scale: int = 2,
    path_xy_m: np.ndarray | None = None,
    truth: Sequence[dict] = (),
) -> Path:
    """Draw the grid (white free, black occupied, grey unknown) with landmark markers, north up.

    Parameters
    ----------
    grid : OccupancyGrid
    path : path-like
        ``.png`` file.
    landmarks : iterable of Landmark or dict
        Drawn as filled discs in the class colour with the class name and count.
    scale : int
        Pixels per cell.
    path_xy_m : ndarray, shape (n, 2), optional
        Robot path, drawn as a thin blue line.
    truth : sequence of dict, optional
        True object positions (``{class, x_m, y_m}``), drawn as hollow circles.
    """
    import cv2  # lazy: optional adapter dependency

    s = int(scale)
    if s < 1:
        raise ValueError(f"scale must be >= 1, got {scale}")
    if min(grid.shape) == 0:
        raise ValueError(f"the grid is empty (shape {grid.shape}): nothing to draw")
    grey = grid_to_pgm_array(grid)
    img = cv2.cvtColor(cv2.resize(grey, None, fx=s, fy=s, interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)
    rows = grid.shape[0]
    ox, oy = grid.origin_xy_m
    res = grid.resolution_m

    def px(x: float, y: float, what: str = "point") -> tuple[int, int]:
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"{what} ({x}, {y}) m is not finite: nothing can be drawn there")
        u, v = pixel_coords(((x - ox) / res * s, (rows - (y - oy) / res) * s), img, what)  # far off: clipped
        return u, v

    if path_xy_m is not None:
        pts = np.array([px(float(x), float(y), "a path point") for x, y in np.asarray(path_xy_m).reshape(-1, 2)], np.int32)
        if len(pts) > 1:
            cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (200, 120, 0), 1, cv2.LINE_AA)
    for t in truth:
        cv2.circle(img, px(float(t["x_m"]), float(t["y_m"]), f"true object {t.get('class', '?')!r}"), max(4, 3 * s),
                   (0, 160, 0), 1, cv2.LINE_AA)
    for d in landmark_records(landmarks):
        c = class_colour_bgr(str(d["class"]))
        p = px(float(d["x_m"]), float(d["y_m"]), f"landmark {d['class']!r}")
        cv2.circle(img, p, max(3, 2 * s), c, -1, cv2.LINE_AA)
        cv2.circle(img, p, max(3, 2 * s), (0, 0, 0), 1, cv2.LINE_AA)
        text = f"{d['class']} ({d['n']})" if "n" in d else str(d["class"])
        cv2.putText(img, text, (p[0] + 6, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(img, text, (p[0] + 6, p[1] - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, c, 1, cv2.LINE_AA)
    path = Path(path)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV failure
        raise OSError(f"could not encode {path}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())
    return path


def write_landmarks_json(landmarks: Iterable[Landmark | dict], path: str | os.PathLike) -> Path:
    """Write ``[{class, x_m, y_m, n, ...}]`` (indented JSON)."""
    return write_json_atomic(path, landmark_records(landmarks))


def write_landmarks_geojson(
    landmarks: Iterable[Landmark | dict], path: str | os.PathLike, *, frame_id: str = "map"
) -> Path:
    """Write the landmarks as a GeoJSON FeatureCollection of points in map-frame metres."""
    feats = []
    for d in landmark_records(landmarks):
        props = {k: v for k, v in d.items() if k not in ("x_m", "y_m")}
        x, y = float(d["x_m"]), float(d["y_m"])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"landmark position must be finite, got ({x}, {y})")
        feats.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]}, "properties": props})
    doc: dict[str, Any] = {
        "type": "FeatureCollection",
        "properties": {"frame_id": frame_id, "units": "m", "coordinates": "map frame (x east/forward, y north/left)"},
        "features": feats,
    }
    return write_json_atomic(path, doc)  # numpy scalars in the records too
