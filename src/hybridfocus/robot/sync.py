"""Match asynchronous sensors to a camera frame's time (L1).

A camera, a LiDAR and odometry run on their own clocks and rates (30 Hz, 5 Hz, 50 Hz). A
focus describes one image; to place it on the map it needs the robot pose *at that image's
stamp* and the scan *closest to it*, not the latest of each. :class:`PoseTrack` interpolates
poses, :class:`ScanTrack` finds the nearest scan within a tolerance. Both keep a bounded
window of recent messages (memory stays flat on runs of hours).

Poses compose as planar rigid transforms: :func:`compose` (``a ⊕ b``: ``b`` expressed in
``a``'s frame, moved into ``a``'s parent) and :func:`inverse`.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

from .._validation import check_int, check_nonneg
from ..types import LaserScan2D, Pose2D

__all__ = ["compose", "inverse", "interpolate", "PoseTrack", "ScanTrack"]


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """``a ⊕ b``: the pose ``b`` (given in frame ``a``) in ``a``'s parent frame."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    yaw = math.atan2(math.sin(a.yaw_rad + b.yaw_rad), math.cos(a.yaw_rad + b.yaw_rad))
    return Pose2D(a.x_m + c * b.x_m - s * b.y_m, a.y_m + s * b.x_m + c * b.y_m, yaw)


def inverse(a: Pose2D) -> Pose2D:
    """The pose ``a⁻¹`` with ``a ⊕ a⁻¹ = identity``."""
    c, s = math.cos(a.yaw_rad), math.sin(a.yaw_rad)
    return Pose2D(-(c * a.x_m + s * a.y_m), s * a.x_m - c * a.y_m, -a.yaw_rad)


def interpolate(p0: Pose2D, p1: Pose2D, w: float) -> Pose2D:
    """Pose at fraction ``w`` in [0, 1] from ``p0`` to ``p1`` (linear position, shortest-arc yaw)."""
    dyaw = math.atan2(math.sin(p1.yaw_rad - p0.yaw_rad), math.cos(p1.yaw_rad - p0.yaw_rad))
    yaw = p0.yaw_rad + w * dyaw
    return Pose2D(p0.x_m + w * (p1.x_m - p0.x_m), p0.y_m + w * (p1.y_m - p0.y_m),
                  math.atan2(math.sin(yaw), math.cos(yaw)))


class PoseTrack:
    """Recent robot poses with their stamps; :meth:`at` interpolates.

    Parameters
    ----------
    max_poses : int
        Poses kept (the oldest are dropped).
    hold_s : float
        A stamp up to this much after the newest pose (or before the oldest) gets that pose;
        farther out there is no pose.
    """

    def __init__(self, max_poses: int = 2048, hold_s: float = 0.2) -> None:
        self.max_poses = check_int("max_poses", max_poses, minimum=2)
        self.hold_ns = int(round(check_nonneg("hold_s", hold_s) * 1e9))
        self.reset()

    def reset(self) -> "PoseTrack":
        self._stamps: deque[int] = deque(maxlen=self.max_poses)
        self._poses: deque[Pose2D] = deque(maxlen=self.max_poses)
        self.n_out_of_order = 0
        return self

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def last_stamp_ns(self) -> int | None:
        return self._stamps[-1] if self._stamps else None

    def add(self, stamp_ns: int, pose: Pose2D) -> None:
        """Append a pose; one older than the newest is counted and ignored."""
        if self._stamps and int(stamp_ns) < self._stamps[-1]:
            self.n_out_of_order += 1
            return
        if self._stamps and int(stamp_ns) == self._stamps[-1]:
            self._poses[-1] = pose
            return
        self._stamps.append(int(stamp_ns))
        self._poses.append(pose)

    def at(self, stamp_ns: int) -> Pose2D | None:
        """The pose at ``stamp_ns``: interpolated between the poses around it, held within
        ``hold_s`` beyond the ends, else None."""
        if not self._stamps:
            return None
        t = int(stamp_ns)
        st = self._stamps
        if t <= st[0]:
            return self._poses[0] if st[0] - t <= self.hold_ns else None
        if t >= st[-1]:
            return self._poses[-1] if t - st[-1] <= self.hold_ns else None
        i = bisect.bisect_right(st, t)  # st[i-1] <= t < st[i]
        t0, t1 = st[i - 1], st[i]
        return interpolate(self._poses[i - 1], self._poses[i], (t - t0) / (t1 - t0))


class ScanTrack:
    """Recent scans; :meth:`nearest` gives the one closest in time.

    Parameters
    ----------
    max_scans : int
        Scans kept.
    tolerance_s : float
        Largest stamp difference for a scan to count as taken with a frame.
    """

    def __init__(self, max_scans: int = 64, tolerance_s: float = 0.15) -> None:
        self.max_scans = check_int("max_scans", max_scans, minimum=1)
        self.tolerance_ns = int(round(check_nonneg("tolerance_s", tolerance_s) * 1e9))
        self.reset()

    def reset(self) -> "ScanTrack":
        self._scans: deque[LaserScan2D] = deque(maxlen=self.max_scans)
        return self

    def __len__(self) -> int:
        return len(self._scans)

    def add(self, scan: LaserScan2D) -> None:
        self._scans.append(scan)

    @property
    def newest_stamp_ns(self) -> int | None:
        return max(s.stamp_ns for s in self._scans) if self._scans else None

    def nearest(self, stamp_ns: int) -> LaserScan2D | None:
        """The scan nearest ``stamp_ns`` within the tolerance (the later one on a tie), else None."""
        if not self._scans:
            return None
        d = np.array([abs(s.stamp_ns - int(stamp_ns)) for s in self._scans], dtype=np.int64)
        i = int(len(d) - 1 - np.argmin(d[::-1]))
        return self._scans[i] if d[i] <= self.tolerance_ns else None
