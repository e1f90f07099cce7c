"""Core data types: dataclasses of numpy arrays, validated on construction (L0).

Conventions (see ``docs/conventions.md``): images are H x W x 3 uint8 BGR; arrays are
indexed (row, col); points are (x, y) in pixels with the origin at the top-left pixel
corner; units are in names (``_m``, ``_rad``, ``_px``, ``_ns``); timestamps are integer
nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ._validation import as_array, check_finite, check_in, check_int, check_positive

__all__ = [
    "WordObservations",
    "PerplexityMap",
    "PERPLEXITY_KINDS",
    "Detections",
    "FocusPoint",
    "FOCUS_SOURCES",
    "Pose2D",
    "LaserScan2D",
]

PERPLEXITY_KINDS = ("topic", "local", "cell", "word", "predictive", "surprise", "predictive_z")
FOCUS_SOURCES = ("bottom_up", "top_down", "hybrid", "none")


@dataclass(frozen=True, eq=False)
class WordObservations:
    """Visual words observed in one frame.

    Attributes
    ----------
    word_ids : ndarray, shape (n,), int32
        Word ids in ``[0, vocabulary_size)``.
    xy_px : ndarray, shape (n, 2), float32
        Word positions (x, y) in full-resolution image pixels.
    stamp_ns : int
        Frame timestamp, integer nanoseconds.
    vocabulary_size : int
        Size V of the global word-id space.
    image_wh : tuple of int
        (width, height) of the image the words came from, pixels.
    """

    word_ids: np.ndarray
    xy_px: np.ndarray
    stamp_ns: int
    vocabulary_size: int
    image_wh: tuple[int, int]

    def __post_init__(self) -> None:
        ids = as_array("word_ids", self.word_ids, dtype=np.int32, ndim=1)
        xy = as_array("xy_px", self.xy_px, dtype=np.float32, shape=(None, 2))
        if xy.shape[0] != ids.shape[0]:
            raise ValueError(
                f"xy_px must have one row per word: word_ids has {ids.shape[0]}, xy_px has {xy.shape[0]}"
            )
        v = check_int("vocabulary_size", self.vocabulary_size, minimum=1)
        if ids.size and (ids.min() < 0 or ids.max() >= v):
            raise ValueError(
                f"word_ids must lie in [0, vocabulary_size={v}), got range [{ids.min()}, {ids.max()}]"
            )
        check_finite("xy_px", xy)
        if len(self.image_wh) != 2:
            raise ValueError(f"image_wh must be (width, height), got {self.image_wh!r}")
        w = check_int("image_wh[0] (width)", self.image_wh[0], minimum=1)
        h = check_int("image_wh[1] (height)", self.image_wh[1], minimum=1)
        if xy.size and (xy[:, 0].min() < 0 or xy[:, 1].min() < 0 or xy[:, 0].max() >= w or xy[:, 1].max() >= h):
            raise ValueError(f"xy_px must lie inside the image [0, {w}) x [0, {h}), got positions outside it")
        object.__setattr__(self, "word_ids", ids)
        object.__setattr__(self, "xy_px", xy)
        object.__setattr__(self, "stamp_ns", check_int("stamp_ns", self.stamp_ns))
        object.__setattr__(self, "vocabulary_size", v)
        object.__setattr__(self, "image_wh", (w, h))

    def __len__(self) -> int:
        return int(self.word_ids.shape[0])

    @classmethod
    def concatenate(cls, parts: Sequence["WordObservations"]) -> "WordObservations":
        """Join observations of the same frame that already share one word-id space."""
        if not parts:
            raise ValueError("concatenate needs at least one WordObservations")
        first = parts[0]
        for p in parts[1:]:
            if p.vocabulary_size != first.vocabulary_size or p.image_wh != first.image_wh:
                raise ValueError("all parts must share vocabulary_size and image_wh")
        return cls(
            word_ids=np.concatenate([p.word_ids for p in parts]),
            xy_px=np.concatenate([p.xy_px for p in parts]).reshape(-1, 2),
            stamp_ns=first.stamp_ns,
            vocabulary_size=first.vocabulary_size,
            image_wh=first.image_wh,
        )


@dataclass(frozen=True, eq=False)
class PerplexityMap:
    """Per-cell perplexity of one frame.

    Attributes
    ----------
    values : ndarray, shape (rows, cols), float32
        Perplexity per cell; NaN where a cell holds no words.
    cell_size_px : int
        Cell edge length in pixels; cell (r, c) covers x in [c*s, (c+1)*s), y in [r*s, (r+1)*s).
    stamp_ns : int
        Timestamp of the frame.
    kind : str
        One of :data:`PERPLEXITY_KINDS` (``surprise`` values are KL divergences in nats).
    """

    values: np.ndarray
    cell_size_px: int
    stamp_ns: int
    kind: str = "topic"

    def __post_init__(self) -> None:
        vals = as_array("values", self.values, dtype=np.float32, ndim=2)
        if np.any(np.isinf(vals)):
            raise ValueError("values must not contain inf (use NaN for empty cells)")
        object.__setattr__(self, "values", vals)
        object.__setattr__(self, "cell_size_px", check_int("cell_size_px", self.cell_size_px, minimum=1))
        object.__setattr__(self, "stamp_ns", check_int("stamp_ns", self.stamp_ns))
        check_in("kind", self.kind, PERPLEXITY_KINDS)

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape  # type: ignore[return-value]

    def cell_centre_xy_px(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray:
        """Pixel centre(s) (x, y) of cell(s) (row, col), shape (..., 2), float64."""
        from .geometry import cell_centres_xy_px

        return cell_centres_xy_px(row, col, self.cell_size_px)

    def normalized(self) -> np.ndarray:
        """Sunshine's display normalisation (x - mean) / (2 std) + 0.5, clipped to [0, 1]; NaN -> 0."""
        v = self.values.astype(np.float64)
        ok = np.isfinite(v)
        out = np.zeros_like(v)
        if ok.any():
            mu = v[ok].mean()
            sd = v[ok].std()
            out[ok] = (v[ok] - mu) / (2.0 * sd) + 0.5 if sd > 0 else 0.5
        return np.clip(out, 0.0, 1.0).astype(np.float32)


@dataclass(frozen=True, eq=False)
class Detections:
    """Object detections in one image (parallel arrays, maskable like supervision's).

    Attributes
    ----------
    xyxy : ndarray, shape (n, 4), float32
        Boxes (x0, y0, x1, y1) in image pixels, x0 <= x1, y0 <= y1.
    confidence : ndarray, shape (n,), float32
        Scores in [0, 1].
    class_id : ndarray, shape (n,), int32
        Indices into ``class_names``.
    class_names : tuple of str
        Names of all classes the detector knows.
    """

    xyxy: np.ndarray
    confidence: np.ndarray
    class_id: np.ndarray
    class_names: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        xyxy = as_array("xyxy", self.xyxy, dtype=np.float32, shape=(None, 4))
        n = xyxy.shape[0]
        conf = as_array("confidence", self.confidence, dtype=np.float32, shape=(n,))
        cid = as_array("class_id", self.class_id, dtype=np.int32, shape=(n,))
        check_finite("xyxy", xyxy)
        check_finite("confidence", conf)
        if n and (np.any(xyxy[:, 2] < xyxy[:, 0]) or np.any(xyxy[:, 3] < xyxy[:, 1])):
            raise ValueError("xyxy boxes must satisfy x0 <= x1 and y0 <= y1")
        if n and (conf.min() < 0 or conf.max() > 1):
            raise ValueError(f"confidence must lie in [0, 1], got [{conf.min()}, {conf.max()}]")
        names = tuple(str(s) for s in self.class_names)
        if n and names and (cid.min() < 0 or cid.max() >= len(names)):
            raise ValueError(f"class_id must index class_names (len {len(names)}), got max {cid.max()}")
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "confidence", conf)
        object.__setattr__(self, "class_id", cid)
        object.__setattr__(self, "class_names", names)

    @classmethod
    def empty(cls, class_names: Sequence[str] = ()) -> "Detections":
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int32), tuple(class_names))

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: np.ndarray | slice | int) -> "Detections":
        if isinstance(index, (int, np.integer)):
            index = np.array([index])
        return Detections(self.xyxy[index], self.confidence[index], self.class_id[index], self.class_names)

    @property
    def labels(self) -> list[str]:
        """Class name per detection."""
        return [self.class_names[i] if self.class_names else str(i) for i in self.class_id]

    @property
    def centre_xy_px(self) -> np.ndarray:
        """Box centres, shape (n, 2), float32."""
        return np.stack([(self.xyxy[:, 0] + self.xyxy[:, 2]) / 2, (self.xyxy[:, 1] + self.xyxy[:, 3]) / 2], axis=1)


@dataclass(frozen=True, eq=False)
class FocusPoint:
    """Where the robot looks in one frame.

    Attributes
    ----------
    xy_px : ndarray, shape (2,), float64, or None
        Focus position (x, y) in image pixels; ``None`` when there is no focus.
    score : float
        Strength of the focus (e.g. perplexity mass of the winning group); 0 without focus.
    source : str
        ``bottom_up``, ``top_down``, ``hybrid`` or ``none``.
    region_cells : ndarray, shape (m, 2), int32
        (row, col) of the cells of the focus region.
    box_xyxy_px : ndarray, shape (4,), float64, or None
        Bounding box of the focus region in pixels.
    stamp_ns : int
        Frame timestamp.
    label : str
        Class label (top-down) or empty.
    decision : str
        Hybrid-focus decision or empty.
    """

    xy_px: np.ndarray | None
    score: float
    source: str
    stamp_ns: int
    region_cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int32))
    box_xyxy_px: np.ndarray | None = None
    label: str = ""
    decision: str = ""

    def __post_init__(self) -> None:
        check_in("source", self.source, FOCUS_SOURCES)
        if self.xy_px is not None:
            xy = as_array("xy_px", self.xy_px, dtype=np.float64, shape=(2,))
            check_finite("xy_px", xy)
            object.__setattr__(self, "xy_px", xy)
        elif self.source != "none":
            raise ValueError(f"a focus with source {self.source!r} needs xy_px")
        if self.box_xyxy_px is not None:
            box = as_array("box_xyxy_px", self.box_xyxy_px, dtype=np.float64, shape=(4,))
            check_finite("box_xyxy_px", box)
            object.__setattr__(self, "box_xyxy_px", box)
        cells = as_array("region_cells", self.region_cells, dtype=np.int32, shape=(None, 2))
        object.__setattr__(self, "region_cells", cells)
        score = float(self.score)
        if not math.isfinite(score):
            raise ValueError(f"score must be finite, got {score}")
        object.__setattr__(self, "score", score)
        object.__setattr__(self, "stamp_ns", check_int("stamp_ns", self.stamp_ns))

    @classmethod
    def none(cls, stamp_ns: int) -> "FocusPoint":
        return cls(xy_px=None, score=0.0, source="none", stamp_ns=stamp_ns)

    @property
    def has_focus(self) -> bool:
        return self.xy_px is not None


@dataclass(frozen=True)
class Pose2D:
    """Planar robot pose in the map frame: position in metres, heading in radians (CCW from +x)."""

    x_m: float
    y_m: float
    yaw_rad: float

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"Pose2D.{name} must be finite, got {v}")
            object.__setattr__(self, name, v)

    def transform_xy(self, xy_robot_m: np.ndarray) -> np.ndarray:
        """Map robot-frame points, shape (..., 2), into the map frame."""
        p = np.asarray(xy_robot_m, dtype=np.float64)
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        x = self.x_m + c * p[..., 0] - s * p[..., 1]
        y = self.y_m + s * p[..., 0] + c * p[..., 1]
        return np.stack([x, y], axis=-1)


@dataclass(frozen=True, eq=False)
class LaserScan2D:
    """A planar LiDAR scan (ROS ``sensor_msgs/LaserScan`` semantics).

    Beam i points at ``angle_min_rad + i * angle_increment_rad`` in the sensor frame
    (CCW from the sensor's +x axis). Invalid returns (NaN, inf, outside
    [range_min_m, range_max_m]) are kept as given; use :meth:`valid_mask`.

    Attributes
    ----------
    ranges_m : ndarray, shape (n,), float32
    angle_min_rad, angle_increment_rad : float
    range_min_m, range_max_m : float
    stamp_ns : int
    """

    ranges_m: np.ndarray
    angle_min_rad: float
    angle_increment_rad: float
    range_min_m: float
    range_max_m: float
    stamp_ns: int = 0

    def __post_init__(self) -> None:
        r = as_array("ranges_m", self.ranges_m, dtype=np.float32, ndim=1)
        if r.size == 0:
            raise ValueError("ranges_m must hold at least one beam")
        object.__setattr__(self, "ranges_m", r)
        for name in ("angle_min_rad", "angle_increment_rad"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if self.angle_increment_rad == 0:
            raise ValueError("angle_increment_rad must be non-zero")
        rmin = float(self.range_min_m)
        rmax = check_positive("range_max_m", self.range_max_m)
        if not (math.isfinite(rmin) and 0 <= rmin < rmax):
            raise ValueError(f"range_min_m must satisfy 0 <= range_min_m < range_max_m={rmax}, got {rmin}")
        object.__setattr__(self, "range_min_m", rmin)
        object.__setattr__(self, "range_max_m", rmax)
        object.__setattr__(self, "stamp_ns", check_int("stamp_ns", self.stamp_ns))

    @property
    def angles_rad(self) -> np.ndarray:
        """Beam angles, shape (n,), float64."""
        return self.angle_min_rad + self.angle_increment_rad * np.arange(self.ranges_m.shape[0])

    def valid_mask(self) -> np.ndarray:
        """True where the return is finite and within [range_min_m, range_max_m]."""
        r = self.ranges_m
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m) & (r > 0)
