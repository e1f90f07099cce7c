#!/usr/bin/env python
"""Convert MRPT's SENA Telecom Faculty laser loop into the committed test fixture (run once).

Reads ``2006-01ENE-21-SENA_Telecom Faculty_one_loop_only.rawlog`` from Debian's
``mrpt-common`` package (``apt-get install mrpt-common``) with
:mod:`hybridfocus.io.rawlog`, integrates the odometry, refines the poses by scan-to-map
ICP (the raw odometry drifts by tens of centimetres within a few metres) and writes
``tests/fixtures/mrpt_sena_loop.npz``:

- ``ranges_m`` (n, beams) float32, NaN for invalid returns; beams counter-clockwise
  from ``angle_min_rad`` by ``angle_increment_rad``; ``range_max_m``;
- ``stamps_ns`` (n,) int64;
- ``odom_poses`` (n, 3) float64: (x_m, y_m, yaw_rad) of the robot from odometry alone;
- ``icp_poses`` (n, 3) float64: the same after ICP refinement;
- ``lidar_pose`` (3,) float64: laser pose on the robot; ``lidar_height_m``.

Usage::

    python tools/make_mrpt_fixture.py [--rawlog PATH] [--out tests/fixtures/mrpt_sena_loop.npz] [--max-scans N]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from hybridfocus.io.rawlog import RawlogOdometry, RawlogScan, integrate_odometry, read_rawlog
from hybridfocus.types import Pose2D

DEFAULT_RAWLOG = "/usr/share/mrpt/datasets/2006-01ENE-21-SENA_Telecom Faculty_one_loop_only.rawlog"


def scan_points(ranges: np.ndarray, angles: np.ndarray, lidar: Pose2D, max_range_m: float) -> np.ndarray:
    """Valid returns as points in the robot frame, shape (k, 2)."""
    ok = np.isfinite(ranges) & (ranges > 0) & (ranges <= max_range_m)
    a = angles[ok] + lidar.yaw_rad
    r = ranges[ok].astype(np.float64)
    return np.stack([lidar.x_m + r * np.cos(a), lidar.y_m + r * np.sin(a)], axis=1)


def to_world(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]], axis=1)


def icp(pose0: np.ndarray, pts: np.ndarray, tree: cKDTree, ref: np.ndarray, iters: int = 40) -> np.ndarray:
    """Point-to-point ICP of robot-frame ``pts`` against world points ``ref``, from ``pose0``."""
    pose = pose0.copy()
    gate = 0.5
    for _ in range(iters):
        w = to_world(pose, pts)
        d, idx = tree.query(w, distance_upper_bound=gate)
        ok = np.isfinite(d)
        if ok.sum() < 20:
            break
        # trim the worst 20 % of the pairs
        keep = ok & (d <= np.quantile(d[ok], 0.8))
        p, q = w[keep], ref[idx[keep]]
        mp, mq = p.mean(0), q.mean(0)
        h = (p - mp).T @ (q - mq)
        ang = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c, s = math.cos(ang), math.sin(ang)
        rot = np.array([[c, -s], [s, c]])
        t = mq - rot @ mp
        new = np.array([rot[0, 0] * pose[0] + rot[0, 1] * pose[1] + t[0],
                        rot[1, 0] * pose[0] + rot[1, 1] * pose[1] + t[1], pose[2] + ang])
        step = math.hypot(new[0] - pose[0], new[1] - pose[1]) + abs(ang)
        pose = new
        gate = max(0.1, gate * 0.8)
        if step < 1e-5:
            break
    pose[2] = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
    return pose


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rawlog", default=DEFAULT_RAWLOG)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "tests/fixtures/mrpt_sena_loop.npz"))
    ap.add_argument("--max-scans", type=int, default=0, help="keep only the first N scans (0: all)")
    ap.add_argument("--icp-range-m", type=float, default=15.0, help="returns used for ICP")
    ap.add_argument("--window", type=int, default=15, help="previous scans in the ICP reference")
    args = ap.parse_args()

    pose = Pose2D(0.0, 0.0, 0.0)
    scans, odom, lidar, height = [], [], None, 0.0
    for rec in read_rawlog(args.rawlog):
        if isinstance(rec, RawlogOdometry):
            pose = integrate_odometry(pose, rec.delta)
        elif isinstance(rec, RawlogScan):
            scans.append(rec.scan)
            odom.append((pose.x_m, pose.y_m, pose.yaw_rad))
            lidar, height = rec.sensor_pose, rec.sensor_height_m
    if args.max_scans:
        scans, odom = scans[: args.max_scans], odom[: args.max_scans]
    assert lidar is not None and scans
    odom_a = np.array(odom)
    angles = scans[0].angles_rad
    pts = [scan_points(s.ranges_m, angles, lidar, args.icp_range_m) for s in scans]

    refined = [odom_a[0].copy()]
    for k in range(1, len(scans)):
        # odometry increment from k-1 to k, applied to the refined pose k-1
        a, b = odom_a[k - 1], odom_a[k]
        c, s = math.cos(a[2]), math.sin(a[2])
        dx, dy = b[0] - a[0], b[1] - a[1]
        local = np.array([c * dx + s * dy, -s * dx + c * dy, b[2] - a[2]])
        p = refined[-1]
        cp, sp = math.cos(p[2]), math.sin(p[2])
        guess = np.array([p[0] + cp * local[0] - sp * local[1], p[1] + sp * local[0] + cp * local[1], p[2] + local[2]])
        lo = max(0, k - args.window)
        ref = np.concatenate([to_world(refined[j], pts[j]) for j in range(lo, k)])
        refined.append(icp(guess, pts[k], cKDTree(ref), ref))
    icp_a = np.array(refined)

    ranges = np.stack([s.ranges_m for s in scans]).astype(np.float32)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out,
        ranges_m=ranges,
        angle_min_rad=np.float64(scans[0].angle_min_rad),
        angle_increment_rad=np.float64(scans[0].angle_increment_rad),
        range_max_m=np.float64(scans[0].range_max_m),
        stamps_ns=np.array([s.stamp_ns for s in scans], np.int64),
        odom_poses=odom_a,
        icp_poses=icp_a,
        lidar_pose=np.array([lidar.x_m, lidar.y_m, lidar.yaw_rad]),
        lidar_height_m=np.float64(height),
    )
    drift = np.hypot(*(icp_a[:, :2] - odom_a[:, :2]).T)
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KiB): {len(scans)} scans of {ranges.shape[1]} beams; "
          f"ICP moved poses by up to {drift.max():.2f} m from odometry")


if __name__ == "__main__":
    main()
