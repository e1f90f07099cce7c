"""Log-odds occupancy grid built from planar scans and poses (L1, numpy + numba).

Cell (row, col) of an :class:`OccupancyGrid` covers x in ``[ox + col*res, ox + (col+1)*res)``
and y in ``[oy + row*res, oy + (row+1)*res)``, with ``(ox, oy) = origin_xy_m`` the map-frame
position of the lower-left corner of cell (0, 0). Row 0 is the lowest y, as in ROS
``nav_msgs/OccupancyGrid`` (image exporters flip it so that north is up).

:class:`OccupancyMapper` integrates scans: every beam's end cell gets ``log_odds_hit``
added (for valid returns), every cell the beam passes through before it
``log_odds_miss``; each cell is updated at most once per scan, hits taking precedence.
Invalid returns (NaN, inf, zero, out of range) are skipped unless ``clear_max_range``
is set, in which case ``inf`` and over-range returns clear free space up to
``range_max_m`` (useful for LiDARs that report "no echo" in open space). The grid grows
in blocks whenever a scan reaches beyond it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._validation import as_array, check_int, check_nonneg, check_positive, check_probability
from ..types import LaserScan2D, Pose2D

__all__ = ["OccupancyGrid", "OccupancyMapper", "CELL_UNKNOWN", "CELL_FREE", "CELL_OCCUPIED"]

log = logging.getLogger(__name__)

CELL_UNKNOWN = -1
CELL_FREE = 0
CELL_OCCUPIED = 100
#: the dense map's limit: 1 x 1 km at 5 cm (float32 log-odds + int32 stamps: 3.2 GB)
MAX_GRID_CELLS = 400_000_000


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2D occupancy grid in log-odds.

    Attributes
    ----------
    log_odds : ndarray, shape (rows, cols), float32
        log(p / (1 - p)) per cell; 0 is unknown (p = 0.5).
    resolution_m : float
        Cell edge length.
    origin_xy_m : tuple of float
        Map-frame (x, y) of the lower-left corner of cell (0, 0).
    occupied_threshold, free_threshold : float
        Probabilities above / below which a cell counts as occupied / free (0.65 and
        0.35: with the mapper's default updates one hit makes a cell occupied and one
        miss makes it free).
    """

    log_odds: np.ndarray
    resolution_m: float
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
    occupied_threshold: float = 0.65
    free_threshold: float = 0.35

    def __post_init__(self) -> None:
        lo = as_array("log_odds", self.log_odds, dtype=np.float32, ndim=2)
        if lo.size and not np.all(np.isfinite(lo)):
            raise ValueError("log_odds must be finite")
        object.__setattr__(self, "log_odds", lo)
        object.__setattr__(self, "resolution_m", check_positive("resolution_m", self.resolution_m))
        if len(self.origin_xy_m) != 2:
            raise ValueError(f"origin_xy_m must be (x, y), got {self.origin_xy_m!r}")
        ox, oy = (float(v) for v in self.origin_xy_m)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"origin_xy_m must be finite, got {self.origin_xy_m!r}")
        object.__setattr__(self, "origin_xy_m", (ox, oy))
        occ = check_probability("occupied_threshold", self.occupied_threshold)
        free = check_probability("free_threshold", self.free_threshold)
        if not free < 0.5 < occ:
            raise ValueError(f"need free_threshold < 0.5 < occupied_threshold, got {free}, {occ}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape  # type: ignore[return-value]

    @property
    def extent_xy_m(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) covered by the grid."""
        ox, oy = self.origin_xy_m
        r, c = self.shape
        return ox, ox + c * self.resolution_m, oy, oy + r * self.resolution_m

    def probability(self) -> np.ndarray:
        """Occupancy probability per cell, shape (rows, cols), float32."""
        return (1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))).astype(np.float32)

    def states(self) -> np.ndarray:
        """Per-cell state as in ROS: -1 unknown, 0 free, 100 occupied; shape (rows, cols), int8."""
        p = self.probability()
        out = np.full(p.shape, CELL_UNKNOWN, dtype=np.int8)
        out[p > self.occupied_threshold] = CELL_OCCUPIED
        out[p < self.free_threshold] = CELL_FREE
        return out

    def world_to_cell(self, xy_m: np.ndarray) -> np.ndarray:
        """(row, col) of the cells holding map points ``xy_m``, shape (..., 2) -> (..., 2) int64.

        Points outside the grid give indices outside ``[0, rows) x [0, cols)``; see :meth:`contains`.
        """
        p = np.asarray(xy_m, dtype=np.float64)
        ox, oy = self.origin_xy_m
        col = np.floor((p[..., 0] - ox) / self.resolution_m).astype(np.int64)
        row = np.floor((p[..., 1] - oy) / self.resolution_m).astype(np.int64)
        return np.stack([row, col], axis=-1)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        """True where (row, col) indices lie inside the grid."""
        rc = np.asarray(rc)
        return (rc[..., 0] >= 0) & (rc[..., 0] < self.shape[0]) & (rc[..., 1] >= 0) & (rc[..., 1] < self.shape[1])

    def cell_centre_xy_m(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray:
        """Map-frame centre(s) of cell(s) (row, col), shape (..., 2), float64."""
        ox, oy = self.origin_xy_m
        r = np.asarray(row, dtype=np.float64)
        c = np.asarray(col, dtype=np.float64)
        return np.stack([ox + (c + 0.5) * self.resolution_m, oy + (r + 0.5) * self.resolution_m], axis=-1)

    def cropped(self, margin_m: float = 0.5) -> "OccupancyGrid":
        """The smallest sub-grid holding every known (non-zero log-odds) cell, plus ``margin_m``."""
        known = np.argwhere(self.log_odds != 0)
        if known.size == 0:
            return self
        m = int(math.ceil(max(0.0, float(margin_m)) / self.resolution_m))
        r0, c0 = np.maximum(known.min(0) - m, 0)
        r1, c1 = np.minimum(known.max(0) + m + 1, self.shape)
        ox, oy = self.origin_xy_m
        return OccupancyGrid(
            self.log_odds[r0:r1, c0:c1].copy(), self.resolution_m,
            (ox + c0 * self.resolution_m, oy + r0 * self.resolution_m), self.occupied_threshold, self.free_threshold,
        )

    def state_at(self, xy_m: np.ndarray) -> np.ndarray:
        """Cell state (-1/0/100) at map points ``xy_m`` (..., 2); points outside the grid are unknown."""
        rc = self.world_to_cell(xy_m)
        inside = self.contains(rc)
        out = np.full(rc.shape[:-1], CELL_UNKNOWN, dtype=np.int8)
        st = self.states()
        out[inside] = st[rc[inside][:, 0], rc[inside][:, 1]]
        return out


@njit(cache=True)
def _integrate_scan(
    log_odds, stamp, scan_id, ox, oy, res, sx, sy, ex, ey, fx, fy, hit, l_hit, l_miss, l_min, l_max
):  # pragma: no cover - compiled
    """Ray-cast one scan into ``log_odds`` (rows, cols) float32, in place.

    sx, sy: sensor position; ex, ey (n,) float64 beam ends; fx, fy (n,) float64 ends of the
    free part of each beam; hit (n,) bool: the end is an obstacle. ``stamp`` (rows, cols)
    int32 marks cells already updated in this scan (hits first, so they win). Traversal is
    Amanatides & Woo's exact grid walk over every cell the free segment crosses.
    """
    rows, cols = log_odds.shape
    n = ex.shape[0]
    # pass 1: hits
    for i in range(n):
        if not hit[i]:
            continue
        c = int(math.floor((ex[i] - ox) / res))
        r = int(math.floor((ey[i] - oy) / res))
        if 0 <= r < rows and 0 <= c < cols and stamp[r, c] != scan_id:
            stamp[r, c] = scan_id
            v = log_odds[r, c] + l_hit
            log_odds[r, c] = min(max(v, l_min), l_max)
    # pass 2: free cells along the rays (the end cell excluded)
    x0 = (sx - ox) / res
    y0 = (sy - oy) / res
    for i in range(n):
        x1 = (fx[i] - ox) / res
        y1 = (fy[i] - oy) / res
        c = int(math.floor(x0))
        r = int(math.floor(y0))
        c_end = int(math.floor(x1))
        r_end = int(math.floor(y1))
        dx = x1 - x0
        dy = y1 - y0
        step_c = 1 if dx > 0 else -1
        step_r = 1 if dy > 0 else -1
        if dx != 0:
            t_delta_c = abs(1.0 / dx)
            t_max_c = ((c + 1) - x0) / dx if dx > 0 else (x0 - c) / -dx
        else:
            t_delta_c = np.inf
            t_max_c = np.inf
        if dy != 0:
            t_delta_r = abs(1.0 / dy)
            t_max_r = ((r + 1) - y0) / dy if dy > 0 else (y0 - r) / -dy
        else:
            t_delta_r = np.inf
            t_max_r = np.inf
        n_steps = abs(c_end - c) + abs(r_end - r)
        for _ in range(n_steps + 1):
            if c == c_end and r == r_end:
                if 0 <= r < rows and 0 <= c < cols and stamp[r, c] != scan_id:
                    stamp[r, c] = scan_id
                    v = log_odds[r, c] + l_miss
                    log_odds[r, c] = min(max(v, l_min), l_max)
                break
            if 0 <= r < rows and 0 <= c < cols and stamp[r, c] != scan_id:
                stamp[r, c] = scan_id
                v = log_odds[r, c] + l_miss
                log_odds[r, c] = min(max(v, l_min), l_max)
            if t_max_c < t_max_r:
                t_max_c += t_delta_c
                c += step_c
            else:
                t_max_r += t_delta_r
                r += step_r


class OccupancyMapper:
    """Builds an :class:`OccupancyGrid` from scans and poses (stateful: :meth:`update`, :meth:`reset`).

    Parameters
    ----------
    resolution_m : float
        Cell size.
    log_odds_hit, log_odds_miss : float
        Log-odds added to a beam's end cell and to the cells before it (hit > 0 > miss).
        The defaults (p = 0.80 for one hit, 0.33 for one miss) make one observation decide
        a cell's state, and two misses undo a hit.
    log_odds_min, log_odds_max : float
        Clamping bounds, which keep the map able to change.
    max_range_m : float, optional
        Ignore returns beyond this range (default: the scan's ``range_max_m``).
    clear_max_range : bool
        Treat ``inf`` / over-range returns as free space up to the maximum range.
    grow_block_m : float
        The grid grows by at least this much on a side when a scan leaves it.
    initial_half_size_m : float
        Half the side of the first grid, centred on the first sensor position.
    hit_depth_m : float, optional
        Free-space updates stop this far before a hit (default: one cell), so that beams
        ending on the same surface a little further on do not erode it: obstacles get a
        thickness, and grazing beams along a wall no longer clear the wall's cells.
    """

    def __init__(
        self,
        resolution_m: float = 0.05,
        *,
        log_odds_hit: float = 1.4,
        log_odds_miss: float = -0.7,
        log_odds_min: float = -4.0,
        log_odds_max: float = 4.0,
        max_range_m: float | None = None,
        clear_max_range: bool = False,
        grow_block_m: float = 4.0,
        initial_half_size_m: float = 4.0,
        hit_depth_m: float | None = None,
    ) -> None:
        self.resolution_m = resolution_m
        self.log_odds_hit = log_odds_hit
        self.log_odds_miss = log_odds_miss
        self.log_odds_min = log_odds_min
        self.log_odds_max = log_odds_max
        self.max_range_m = max_range_m
        self.clear_max_range = clear_max_range
        self.grow_block_m = grow_block_m
        self.initial_half_size_m = initial_half_size_m
        self.hit_depth_m = hit_depth_m
        self._validate()
        self.reset()

    def _validate(self) -> None:
        check_positive("resolution_m", self.resolution_m)
        if not self.log_odds_hit > 0:
            raise ValueError(f"log_odds_hit must be > 0, got {self.log_odds_hit}")
        if not self.log_odds_miss < 0:
            raise ValueError(f"log_odds_miss must be < 0, got {self.log_odds_miss}")
        if not self.log_odds_min < 0 < self.log_odds_max:
            raise ValueError("need log_odds_min < 0 < log_odds_max")
        if self.max_range_m is not None:
            check_positive("max_range_m", self.max_range_m)
        check_positive("grow_block_m", self.grow_block_m)
        check_positive("initial_half_size_m", self.initial_half_size_m)
        if self.hit_depth_m is not None:
            check_nonneg("hit_depth_m", self.hit_depth_m)

    def reset(self) -> "OccupancyMapper":
        """Forget the map."""
        self._log_odds = np.zeros((0, 0), np.float32)
        self._stamp = np.zeros((0, 0), np.int32)
        self._origin = (0.0, 0.0)
        self.n_scans_ = 0
        self.last_stamp_ns_: int | None = None
        return self

    @property
    def has_map(self) -> bool:
        """True once a scan with a usable return (or a cleared max-range ray) reached the map."""
        return self._log_odds.size > 0

    @property
    def grid(self) -> OccupancyGrid:
        """The current map (a copy); a ValueError before :attr:`has_map`."""
        if self._log_odds.size == 0:
            raise ValueError(f"the occupancy map is empty: {self.n_scans_} scan(s) integrated, none with a usable "
                             "return yet (check has_map first)" if self.n_scans_ else
                             "the occupancy map is empty: call update() with a scan first")
        return OccupancyGrid(self._log_odds.copy(), self.resolution_m, self._origin)

    def _check_size(self, rows: int, cols: int) -> None:
        if rows * cols > MAX_GRID_CELLS:
            res = self.resolution_m
            raise ValueError(
                f"the occupancy map would grow to {cols * res:.0f} x {rows * res:.0f} m at {res} m/cell "
                f"({rows * cols / 1e6:.0f} M cells, more than {MAX_GRID_CELLS / 1e6:.0f} M): poses or returns that far "
                "apart are either wrong (odometry on another clock or frame, a NaN-free but absurd range) or need a "
                "coarser resolution_m or a shorter max_range_m"
            )

    def _ensure(self, xmin: float, xmax: float, ymin: float, ymax: float) -> None:
        res = self.resolution_m
        if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)):
            raise ValueError(f"a scan's extent ({xmin}, {ymin}) .. ({xmax}, {ymax}) m is not finite: check the pose")
        if self._log_odds.size == 0:
            h = self.initial_half_size_m
            cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
            xmin, xmax = min(xmin, cx - h), max(xmax, cx + h)
            ymin, ymax = min(ymin, cy - h), max(ymax, cy + h)
            ox = math.floor(xmin / res) * res
            oy = math.floor(ymin / res) * res
            cols = int(math.ceil((xmax - ox) / res)) + 1
            rows = int(math.ceil((ymax - oy) / res)) + 1
            self._check_size(rows, cols)
            self._log_odds = np.zeros((rows, cols), np.float32)
            self._stamp = np.zeros((rows, cols), np.int32)
            self._origin = (ox, oy)
            return
        ox, oy = self._origin
        rows, cols = self._log_odds.shape
        gx0, gy0 = ox, oy
        gx1, gy1 = ox + cols * res, oy + rows * res
        if xmin >= gx0 and ymin >= gy0 and xmax < gx1 and ymax < gy1:
            return
        b = self.grow_block_m
        add_l = int(math.ceil((gx0 - xmin + b) / res)) if xmin < gx0 else 0
        add_b = int(math.ceil((gy0 - ymin + b) / res)) if ymin < gy0 else 0
        add_r = int(math.ceil((xmax - gx1 + b) / res)) if xmax >= gx1 else 0
        add_t = int(math.ceil((ymax - gy1 + b) / res)) if ymax >= gy1 else 0
        self._check_size(rows + add_b + add_t, cols + add_l + add_r)
        lo = np.zeros((rows + add_b + add_t, cols + add_l + add_r), np.float32)
        st = np.zeros(lo.shape, np.int32)
        lo[add_b : add_b + rows, add_l : add_l + cols] = self._log_odds
        st[add_b : add_b + rows, add_l : add_l + cols] = self._stamp
        self._log_odds, self._stamp = lo, st
        self._origin = (ox - add_l * res, oy - add_b * res)
        log.debug("occupancy grid grew to %s cells", lo.shape)

    def update(self, scan: LaserScan2D, pose: Pose2D, lidar_pose: Pose2D | None = None) -> "OccupancyMapper":
        """Integrate one scan taken at robot pose ``pose`` (LiDAR at ``lidar_pose`` on the robot).

        Raises
        ------
        ValueError
            If ``scan.stamp_ns`` is older than the previous scan's (poses out of order).
        """
        if not isinstance(scan, LaserScan2D):
            raise TypeError(f"scan must be a LaserScan2D, got {type(scan).__name__}")
        if not isinstance(pose, Pose2D):
            raise TypeError(f"pose must be a Pose2D, got {type(pose).__name__}")
        if self.last_stamp_ns_ is not None and scan.stamp_ns < self.last_stamp_ns_:
            raise ValueError(
                f"scans must arrive in time order: stamp_ns {scan.stamp_ns} is older than the previous "
                f"scan's {self.last_stamp_ns_}"
            )
        lid = lidar_pose or Pose2D(0.0, 0.0, 0.0)
        sensor = Pose2D(*pose.transform_xy(np.array([lid.x_m, lid.y_m])), pose.yaw_rad + lid.yaw_rad)
        r = scan.ranges_m.astype(np.float64)
        rmax = min(scan.range_max_m, self.max_range_m) if self.max_range_m is not None else scan.range_max_m
        with np.errstate(invalid="ignore"):
            hit = scan.valid_mask() & (r <= rmax)
            if self.clear_max_range:
                over = (np.isposinf(r) | (r > rmax)) & ~np.isnan(r)
            else:
                over = np.zeros_like(hit)
        use = hit | over
        self.last_stamp_ns_ = scan.stamp_ns
        self.n_scans_ += 1
        if not use.any():
            log.debug("scan at %d ns has no valid return; map unchanged", scan.stamp_ns)
            return self
        rr = np.where(hit, r, rmax)[use]
        ang = scan.angles_rad[use] + sensor.yaw_rad
        ex = sensor.x_m + rr * np.cos(ang)
        ey = sensor.y_m + rr * np.sin(ang)
        depth = self.resolution_m if self.hit_depth_m is None else self.hit_depth_m
        rf = np.where(hit[use], np.maximum(rr - depth, 0.0), rr)
        fx = sensor.x_m + rf * np.cos(ang)
        fy = sensor.y_m + rf * np.sin(ang)
        self._ensure(
            min(ex.min(), sensor.x_m), max(ex.max(), sensor.x_m), min(ey.min(), sensor.y_m), max(ey.max(), sensor.y_m)
        )
        scan_id = np.int32(self.n_scans_ % (2**31 - 1) or 1)
        ox, oy = self._origin
        _integrate_scan(
            self._log_odds, self._stamp, scan_id, ox, oy, float(self.resolution_m),
            sensor.x_m, sensor.y_m, ex, ey, fx, fy, hit[use], np.float32(self.log_odds_hit),
            np.float32(self.log_odds_miss), np.float32(self.log_odds_min), np.float32(self.log_odds_max),
        )
        return self

    def build(self, scans: list[LaserScan2D], poses: list[Pose2D], lidar_pose: Pose2D | None = None) -> OccupancyGrid:
        """Integrate paired scans and poses in order and return the grid."""
        if len(scans) != len(poses):
            raise ValueError(f"need one pose per scan, got {len(scans)} scans and {len(poses)} poses")
        check_int("number of scans", len(scans), minimum=1)
        for s, p in zip(scans, poses):
            self.update(s, p, lidar_pose)
        return self.grid
