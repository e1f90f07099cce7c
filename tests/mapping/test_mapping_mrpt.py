"""Occupancy grid from real laser data (MRPT's SENA loop fixture) and the rawlog reader."""

from __future__ import annotations

import gzip
import io
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from hybridfocus.io.rawlog import (
    RawlogFormatError,
    RawlogOdometry,
    RawlogScan,
    integrate_odometry,
    read_rawlog,
)
from hybridfocus.mapping import CELL_FREE, CELL_OCCUPIED, OccupancyGrid, OccupancyMapper
from hybridfocus.types import LaserScan2D, Pose2D

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "mrpt_sena_loop.npz"
RAWLOG = Path("/usr/share/mrpt/datasets/2006-01ENE-21-SENA_Telecom Faculty_one_loop_only.rawlog")
MAX_RANGE_M = 15.0


@pytest.fixture(scope="module")
def sena():
    z = np.load(FIXTURE)
    scans = [
        LaserScan2D(r, float(z["angle_min_rad"]), float(z["angle_increment_rad"]), 0.0, float(z["range_max_m"]), int(t))
        for r, t in zip(z["ranges_m"], z["stamps_ns"])
    ]
    return {
        "scans": scans,
        "icp": [Pose2D(*p) for p in z["icp_poses"]],
        "odom": [Pose2D(*p) for p in z["odom_poses"]],
        "lidar": Pose2D(*z["lidar_pose"]),
    }


def _beam_points(scan: LaserScan2D, pose: Pose2D, lidar: Pose2D, fraction: float = 1.0, back_m: float = 0.0):
    sx, sy = pose.transform_xy(np.array([lidar.x_m, lidar.y_m]))
    ok = scan.valid_mask() & (scan.ranges_m <= MAX_RANGE_M)
    r = scan.ranges_m[ok].astype(np.float64) * fraction - back_m
    a = scan.angles_rad[ok] + pose.yaw_rad + lidar.yaw_rad
    return np.stack([sx + r * np.cos(a), sy + r * np.sin(a)], axis=1)


def _occupied_within_one_cell(grid: OccupancyGrid, xy: np.ndarray) -> np.ndarray:
    st = grid.states()
    rc = grid.world_to_cell(xy)
    hit = np.zeros(len(xy), bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r = np.clip(rc[:, 0] + dr, 0, st.shape[0] - 1)
            c = np.clip(rc[:, 1] + dc, 0, st.shape[1] - 1)
            hit |= st[r, c] == CELL_OCCUPIED
    return hit


def test_fixture_is_small_and_complete(sena):
    assert FIXTURE.stat().st_size < 1_000_000
    assert len(sena["scans"]) == 225 and sena["scans"][0].ranges_m.shape == (361,)
    assert sena["scans"][0].angle_increment_rad == pytest.approx(math.radians(0.5))
    stamps = [s.stamp_ns for s in sena["scans"]]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert (FIXTURE.parent / "README.md").read_text().count("BSD") >= 1


def test_one_real_scan_exact(sena):
    s, p, lid = sena["scans"][0], sena["icp"][0], sena["lidar"]
    g = OccupancyMapper(0.05, max_range_m=MAX_RANGE_M).update(s, p, lid).grid
    assert np.all(g.state_at(_beam_points(s, p, lid)) == CELL_OCCUPIED)
    for f in (0.2, 0.5, 0.8):
        pts = _beam_points(s, p, lid, f)
        assert np.mean(g.state_at(pts) == CELL_FREE) > 0.99  # beams that cross a hit of another beam may not be


def test_real_loop_segment_endpoints_occupied_rays_free(sena):
    n = 60  # about 13 m of travel
    lid = sena["lidar"]
    g = OccupancyMapper(0.1, max_range_m=MAX_RANGE_M).build(sena["scans"][:n], sena["icp"][:n], lid)
    occ, near, free50, free90 = [], [], [], []
    for s, p in zip(sena["scans"][:n], sena["icp"][:n]):
        ends = _beam_points(s, p, lid)
        occ.append(np.mean(g.state_at(ends) == CELL_OCCUPIED))
        near.append(np.mean(_occupied_within_one_cell(g, ends)))
        free50.append(np.mean(g.state_at(_beam_points(s, p, lid, 0.5)) == CELL_FREE))
        free90.append(np.mean(g.state_at(_beam_points(s, p, lid, 0.9)) == CELL_FREE))
    assert np.mean(occ) > 0.7
    assert np.mean(near) > 0.9
    assert np.mean(free50) > 0.98
    assert np.mean(free90) > 0.97


def test_raw_odometry_is_consistent_while_the_robot_stands(sena):
    n, lid = 12, sena["lidar"]
    g = OccupancyMapper(0.05, max_range_m=MAX_RANGE_M).build(sena["scans"][:n], sena["odom"][:n], lid)
    ends = [_beam_points(s, p, lid) for s, p in zip(sena["scans"][:n], sena["odom"][:n])]
    assert np.mean([np.mean(g.state_at(e) == CELL_OCCUPIED) for e in ends]) > 0.9
    assert np.mean([np.mean(_occupied_within_one_cell(g, e)) for e in ends]) > 0.97


# --- rawlog reader on a synthetic stream -----------------------------------------------------


def _obj(name: str, version: int, body: bytes) -> bytes:
    return bytes([0x80 | len(name)]) + name.encode() + bytes([version]) + body + b"\x88"


def _pose3d(x: float, y: float, z: float, yaw: float) -> bytes:
    hm = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    hm[:2, :2] = [[c, -s], [s, c]]
    hm[:3, 3] = (x, y, z)
    mat = _obj("CMatrixD", 0, struct.pack("<II", 4, 4) + hm.astype("<f8").tobytes())
    return _obj("CPose3D", 1, mat)


def _scan(ranges: np.ndarray, valid: np.ndarray, stamp: int) -> bytes:
    n = len(ranges)
    body = struct.pack("<f?f", math.pi, True, 80.0) + _pose3d(0.2, 0.0, 0.3, 0.0) + struct.pack("<I", n)
    body += ranges.astype("<f4").tobytes() + valid.astype(np.uint8).tobytes()
    body += struct.pack("<fQf", 0.01, stamp, 0.004) + struct.pack("<I", 5) + b"LASER" + struct.pack("<f", 0.0)
    body += struct.pack("<I", 0)  # MRPT 1.x version-6 intensity vector (empty)
    return _obj("CSensoryFrame", 2, struct.pack("<I", 1) + _obj("CObservation2DRangeScan", 6, body))


def _odometry(dx: float, dy: float, dphi: float, stamp: int) -> bytes:
    body = struct.pack("<i", 0) + _obj("CPose2D", 1, struct.pack("<3d", dx, dy, dphi))
    body += struct.pack("<I6fI6f", 0, *([0.0] * 6), 300, *([0.0] * 6))
    body += struct.pack("<?ff?ii", False, 0.0, 0.0, False, 0, 0) + struct.pack("<Q", stamp)
    return _obj("CActionCollection", 0, struct.pack("<I", 1) + _obj("CActionRobotMovement2D", 6, body))


FILETIME_2006 = 116444736000000000 + 1137834225 * 10_000_000


def test_reader_parses_scans_and_odometry_gzipped():
    r = np.linspace(1.0, 4.0, 5)
    v = np.array([1, 1, 0, 1, 1], bool)
    data = _scan(r, v, FILETIME_2006) + _odometry(0.5, 0.1, 0.2, FILETIME_2006 + 1000) + _scan(r, v, FILETIME_2006 + 2000)
    recs = list(read_rawlog(io.BytesIO(gzip.compress(data))))
    assert [type(x) for x in recs] == [RawlogScan, RawlogOdometry, RawlogScan]
    s = recs[0]
    assert s.label == "LASER" and s.sensor_pose.x_m == pytest.approx(0.2) and s.sensor_height_m == pytest.approx(0.3)
    assert s.scan.stamp_ns == 1137834225 * 10**9
    assert s.scan.angle_min_rad == pytest.approx(-math.pi / 2)
    assert s.scan.angle_increment_rad == pytest.approx(math.pi / 4)
    np.testing.assert_allclose(s.scan.ranges_m, [1.0, 1.75, np.nan, 3.25, 4.0])
    assert recs[1].delta == Pose2D(0.5, 0.1, 0.2) and recs[1].stamp_ns == 1137834225 * 10**9 + 100_000
    p = integrate_odometry(Pose2D(1.0, 0.0, math.pi / 2), recs[1].delta)
    assert (p.x_m, p.y_m, p.yaw_rad) == pytest.approx((0.9, 0.5, math.pi / 2 + 0.2))


def test_reader_rejects_unknown_and_corrupt_streams(tmp_path):
    with pytest.raises(RawlogFormatError, match="CObservationImage"):
        list(read_rawlog(io.BytesIO(_obj("CObservationImage", 3, b"\x00" * 8))))
    good = _scan(np.ones(3), np.ones(3, bool), FILETIME_2006)
    with pytest.raises(RawlogFormatError, match="end of file"):
        list(read_rawlog(io.BytesIO(good[:-20])))
    with pytest.raises(RawlogFormatError, match="end flag"):
        list(read_rawlog(io.BytesIO(good[:-1] + b"\x00")))
    with pytest.raises(FileNotFoundError):
        list(read_rawlog(tmp_path / "missing.rawlog"))


@pytest.mark.skipif(not RAWLOG.exists(), reason="needs Debian's mrpt-common (not installed in CI)")
def test_fixture_matches_the_rawlog(sena):
    scans = [r for r in read_rawlog(RAWLOG) if isinstance(r, RawlogScan)]
    assert len(scans) == len(sena["scans"])
    np.testing.assert_array_equal(scans[10].scan.ranges_m, sena["scans"][10].ranges_m)
