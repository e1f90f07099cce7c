"""A path on the occupancy grid from the robot to a goal (L1, numpy + scikit-image).

:func:`plan_path` finds the cheapest 8-connected path with scikit-image's minimum-cost-path
search (``skimage.graph.MCP_Geometric``): occupied cells, grown by the robot's radius, cannot be
crossed; every other cell costs its length, plus a penalty that falls off with the distance to
the nearest occupied cell (``clearance_m``), so paths keep away from walls and pillars when
they can. Unknown cells are crossed like free ones (an unexplored room is not a wall). The cell
path is then shortened to the corners a robot needs (a waypoint is dropped when the straight
segment past it keeps the same clearance).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_nonneg, check_positive
from ..mapping.occupancy import CELL_OCCUPIED, OccupancyGrid

__all__ = ["plan_path", "blocked_cells"]


def blocked_cells(grid: OccupancyGrid, robot_radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells the robot's centre cannot be on, and each cell's distance to the nearest occupied cell.

    Returns
    -------
    blocked : ndarray, shape (rows, cols), bool
    distance_m : ndarray, shape (rows, cols), float32
        Metres to the nearest occupied cell (large where there is none).
    """
    import cv2

    occ = grid.states() == CELL_OCCUPIED
    if not occ.any():
        return np.zeros(occ.shape, bool), np.full(occ.shape, 1e6, np.float32)
    d_px = cv2.distanceTransform((~occ).astype(np.uint8), cv2.DIST_L2, 5)
    d_m = d_px.astype(np.float32) * float(grid.resolution_m)
    return d_m <= float(robot_radius_m), d_m


def _segment_clear(d_m: np.ndarray, a: np.ndarray, b: np.ndarray, need_m: float) -> bool:
    """Every cell on the straight segment a -> b (row, col) is at least ``need_m`` from an obstacle."""
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]))) + 1
    rr = np.rint(np.linspace(a[0], b[0], n)).astype(int)
    cc = np.rint(np.linspace(a[1], b[1], n)).astype(int)
    return bool((d_m[rr, cc] >= need_m).all())


def plan_path(grid: OccupancyGrid, start_xy_m: np.ndarray, goal_xy_m: np.ndarray, *, robot_radius_m: float = 0.18,
              clearance_m: float = 0.35) -> np.ndarray | None:
    """Waypoints from ``start_xy_m`` to ``goal_xy_m`` around the grid's obstacles.

    Parameters
    ----------
    grid : OccupancyGrid
    start_xy_m, goal_xy_m : ndarray, shape (2,)
        Map frame, metres.
    robot_radius_m : float
        Cells within this distance of an occupied cell are impassable.
    clearance_m : float
        Distance from obstacles below which a cell costs more (up to 4x at contact), so paths
        keep this much room where the map allows.

    Returns
    -------
    ndarray, shape (n, 2), float64, or None
        Waypoints in metres, the goal last (the start not included); None when the goal is
        outside the grid, blocked, or cut off. A start inside the grown obstacles (the robot
        brushing a wall) is allowed: the path leads out of it.
    """
    from skimage.graph import MCP_Geometric

    check_positive("robot_radius_m", robot_radius_m)
    check_nonneg("clearance_m", clearance_m)
    start = grid.world_to_cell(np.asarray(start_xy_m, dtype=np.float64).reshape(2))
    goal = grid.world_to_cell(np.asarray(goal_xy_m, dtype=np.float64).reshape(2))
    if not (grid.contains(start) and grid.contains(goal)):
        return None
    blocked, d_m = blocked_cells(grid, robot_radius_m)
    if blocked[goal[0], goal[1]]:
        return None
    cost = 1.0 + 3.0 * np.clip(1.0 - d_m / max(clearance_m, 1e-9), 0.0, 1.0)
    cost = np.where(blocked, np.inf, cost)
    cost[start[0], start[1]] = 1.0
    mcp = MCP_Geometric(cost, fully_connected=True)
    cum, _ = mcp.find_costs([tuple(int(v) for v in start)], [tuple(int(v) for v in goal)])
    if not math.isfinite(float(cum[goal[0], goal[1]])):
        return None
    cells = np.asarray(mcp.traceback(tuple(int(v) for v in goal)), dtype=np.int64)
    # shortcut: from each kept cell, jump to the farthest later cell the straight line reaches
    # with the clearance the cell path had there
    keep = [0]
    i = 0
    while i < len(cells) - 1:
        need = min(float(d_m[cells[i][0], cells[i][1]]), clearance_m)
        j = len(cells) - 1
        while j > i + 1 and not _segment_clear(d_m, cells[i], cells[j],
                                                max(robot_radius_m, min(need, float(d_m[cells[j][0], cells[j][1]])))):
            j -= 1
        keep.append(j)
        i = j
    pts = grid.cell_centre_xy_m(cells[keep[1:], 0], cells[keep[1:], 1]).reshape(-1, 2)
    if len(pts) == 0:  # start and goal in one cell
        return np.asarray(goal_xy_m, dtype=np.float64).reshape(1, 2)
    pts[-1] = np.asarray(goal_xy_m, dtype=np.float64).reshape(2)
    return pts
