"""Camera + LiDAR + pose geometry for placing detected objects on the map (L1, numpy only).

The seed thesis (chapter 2, equations 2.1/2.2) turns a bounding-box centre ``x_cen`` into
a heading for a forward camera whose optical axis is the LiDAR's 0 degree beam::

    h = a_FOV/2 - x_cen * a_FOV / p_x            (left of the image centre)
    h = 360 - (x_cen * a_FOV / p_x - a_FOV/2)    (right of it)

which is one formula, ``h = (a_FOV/2 - x_cen * a_FOV/p_x) mod 360``, or a signed bearing
``(0.5 - x_cen/p_x) * a_FOV`` counter-clockwise from the optical axis. That mapping is
linear in pixels; a real (pinhole) camera is not, and off-centre objects get bearings that
are wrong by up to ~1.2 degrees at 62.2 degrees of field of view. :func:`bearing_from_pinhole`
is exact for a pinhole camera with known intrinsics.

Frames follow REP 103: x forward, y left, angles counter-clockwise. A :class:`SensorMount`
gives the camera and LiDAR poses in the robot base frame; the robot pose maps the base
frame into the map frame. With a mounting offset between camera and LiDAR the camera ray
and the LiDAR beam to the same object differ (parallax); :func:`locate_object` resolves
that by a short fixed-point iteration on the object's distance.

A window's beams give one range by their median (a box tight on one object) or, for a window
that may span several things at different depths (a wide curious region), by the nearest
coherent cluster of returns (:func:`range_clusters`, ``ranging="nearest_cluster"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_int, check_nonneg, check_positive, check_probability
from ..geometry import PinholeCamera, focal_px_from_hfov
from ..types import LaserScan2D, Pose2D

__all__ = [
    "CameraIntrinsics",
    "SensorMount",
    "ObjectFix",
    "DEPTH_MODES",
    "RANGINGS",
    "wrap_angle_rad",
    "thesis_heading_deg",
    "bearing_from_hfov",
    "bearing_from_pinhole",
    "robust_range",
    "beams_in_window",
    "range_clusters",
    "locate_object",
    "object_position",
    "object_position_pinhole",
]

DEPTH_MODES = ("surface", "centre")
#: how a window's beams give one range: their median, or the nearest coherent cluster's
RANGINGS = ("median", "nearest_cluster")


def wrap_angle_rad(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap angles to [-pi, pi).

    Parameters
    ----------
    angle_rad : float or ndarray
        Angles in radians, any shape.

    Returns
    -------
    float or ndarray
        Same shape, float64, in [-pi, pi).
    """
    a = np.mod(np.asarray(angle_rad, dtype=np.float64) + math.pi, 2.0 * math.pi) - math.pi
    return float(a) if np.ndim(a) == 0 else a


#: the pinhole camera of :mod:`hybridfocus.geometry` (the name this module has always used)
CameraIntrinsics = PinholeCamera


@dataclass(frozen=True)
class SensorMount:
    """Camera and LiDAR poses in the robot base frame (metres, radians).

    The default puts both at the base origin, looking forward: the thesis's setup, where
    the camera's centre line is the LiDAR's 0 degree beam.
    """

    camera: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    lidar: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))


@dataclass(frozen=True, eq=False)
class ObjectFix:
    """One object position measured from a bearing, a scan and a pose.

    Attributes
    ----------
    xy_m : ndarray, shape (2,), float64
        Position in the map frame.
    cov_m2 : ndarray, shape (2, 2), float64
        Measurement covariance in the map frame (range and bearing noise propagated).
    range_m : float
        Distance from the LiDAR used for the position (surface or centre, see ``depth``).
    bearing_rad : float
        Bearing of the object in the LiDAR frame.
    n_beams : int
        Number of valid beams that voted for the range.
    depth : str
        ``surface`` (range to the hit surface, the thesis) or ``centre`` (object centre).
    """

    xy_m: np.ndarray
    cov_m2: np.ndarray
    range_m: float
    bearing_rad: float
    n_beams: int
    depth: str


def thesis_heading_deg(x_cen_px: float, image_width_px: int, hfov_deg: float) -> float:
    """The thesis's heading (equations 2.1/2.2) in degrees, in [0, 360).

    0 is straight ahead, angles grow to the left (counter-clockwise), so objects right of
    the image centre get headings just below 360.
    """
    x, w, fov = _check_pixel(x_cen_px, image_width_px), image_width_px, check_positive("hfov_deg", hfov_deg)
    return float((fov / 2.0 - x * fov / w) % 360.0)


def _check_pixel(x_px: float, width_px: int) -> float:
    w = check_int("image_width_px", width_px, minimum=1)
    x = float(x_px)
    if not math.isfinite(x):
        raise ValueError(f"x_cen_px must be finite, got {x}")
    if x < 0 or x > w:
        raise ValueError(f"x_cen_px must lie inside the image [0, {w}], got {x}")
    return x


def bearing_from_hfov(x_px: float, image_width_px: int, hfov_deg: float) -> float:
    """Signed camera bearing (rad, CCW from the optical axis) of image column ``x_px``, linear in pixels.

    This is the thesis's equations 2.1/2.2 as a signed angle: ``(0.5 - x/W) * hfov``.

    Raises
    ------
    ValueError
        If ``x_px`` lies outside ``[0, image_width_px]``.
    """
    x = _check_pixel(x_px, image_width_px)
    fov = math.radians(check_positive("hfov_deg", hfov_deg))
    return float(wrap_angle_rad((0.5 - x / image_width_px) * fov))


def bearing_from_pinhole(x_px: float, camera: CameraIntrinsics) -> float:
    """Signed camera bearing (rad, CCW from the optical axis) of column ``x_px`` for a pinhole camera.

    Raises
    ------
    ValueError
        If ``x_px`` lies outside ``[0, camera.width_px]``.
    """
    x = _check_pixel(x_px, camera.width_px)
    return math.atan2(camera.cx_px - x, camera.fx_px)


def beams_in_window(scan: LaserScan2D, bearing_rad: float, half_width_rad: float) -> np.ndarray:
    """Indices of the beams whose angle lies within ``half_width_rad`` of ``bearing_rad``.

    The window is never narrower than half a beam spacing, so that a point bearing
    selects the nearest beam. Angle differences are wrapped, so a window across the
    scan's seam (e.g. around 0 on a 0..2pi scan) works.

    Returns
    -------
    ndarray, shape (k,), int64
    """
    hw = max(float(half_width_rad), abs(scan.angle_increment_rad) / 2.0 + 1e-12)
    d = np.abs(wrap_angle_rad(scan.angles_rad - float(bearing_rad)))
    return np.flatnonzero(d <= hw)


def robust_range(
    scan: LaserScan2D, bearing_rad: float, half_width_rad: float = 0.0, *, min_beams: int = 1
) -> float | None:
    """Median range of the valid beams within ``half_width_rad`` of ``bearing_rad``.

    NaN, inf, zero and returns outside ``[range_min_m, range_max_m]`` are ignored.

    Parameters
    ----------
    scan : LaserScan2D
    bearing_rad : float
        Bearing in the LiDAR frame.
    half_width_rad : float
        Half the angular width of the window (e.g. of a bounding box); 0 selects the nearest beam.
    min_beams : int
        Fewest valid beams needed.

    Returns
    -------
    float or None
        The median range in metres, or ``None`` when fewer than ``min_beams`` valid beams fall in the window.
    """
    check_nonneg("half_width_rad", half_width_rad)
    check_int("min_beams", min_beams, minimum=1)
    idx = beams_in_window(scan, bearing_rad, half_width_rad)
    ok = idx[scan.valid_mask()[idx]]
    if ok.size < min_beams:
        return None
    return float(np.median(scan.ranges_m[ok].astype(np.float64)))


def range_clusters(
    ranges_m: np.ndarray, *, jump_fraction: float = 0.15, jump_floor_m: float = 0.1, max_gap: int = 2
) -> list[np.ndarray]:
    """Split beams, in angular order, into coherent clusters: runs of returns from one surface.

    A beam joins the current cluster when its range lies within ``max(jump_floor_m,
    jump_fraction * m)`` of the cluster's running median ``m`` and at most ``max_gap`` invalid
    beams (NaN, inf or <= 0) lie between it and the cluster's last beam; otherwise it starts a
    new cluster; then neighbouring clusters (at most ``max_gap`` invalid beams apart) whose
    medians lie within that step of each other are merged (a noisy beam that started a cluster
    of its own). The default ``jump_fraction`` is three times the noise of the difference of
    two LDS-01 ranges (3.5 % each).

    Parameters
    ----------
    ranges_m : ndarray, shape (k,)
        Ranges of neighbouring beams in angular order; invalid beams as NaN, inf or <= 0.
    jump_fraction, jump_floor_m : float
        Largest range step within a cluster, relative and absolute.
    max_gap : int
        Most invalid beams a cluster may span.

    Returns
    -------
    list of ndarray of int64
        Positions into ``ranges_m`` of each cluster's beams, in angular order.
    """
    r = np.asarray(ranges_m, dtype=np.float64).reshape(-1)
    frac = check_nonneg("jump_fraction", jump_fraction)
    floor = check_nonneg("jump_floor_m", jump_floor_m)
    gap = check_int("max_gap", max_gap, minimum=0)
    clusters: list[list[int]] = []
    cur: list[int] = []
    for i in range(r.size):
        ri = r[i]
        if not (math.isfinite(ri) and ri > 0):
            continue
        if cur:
            m = float(np.median(r[cur]))
            if i - cur[-1] - 1 > gap or abs(ri - m) > max(floor, frac * m):
                clusters.append(cur)
                cur = []
        cur.append(i)
    if cur:
        clusters.append(cur)
    merged: list[list[int]] = []
    for c in clusters:
        if merged:
            a, b = float(np.median(r[merged[-1]])), float(np.median(r[c]))
            if c[0] - merged[-1][-1] - 1 <= gap and abs(a - b) <= max(floor, frac * min(a, b)):
                merged[-1] = merged[-1] + c
                continue
        merged.append(c)
    return [np.asarray(c, dtype=np.int64) for c in merged]


def _centre_distances(offsets_rad: np.ndarray, ranges_m: np.ndarray, half_width_rad: float) -> np.ndarray:
    """Distance to the centre of a cylinder of angular half-width ``half_width_rad`` from each beam.

    A beam at offset phi from the centre direction hits a cylinder (centre distance D,
    radius D sin(theta)) at r = D (cos phi - sqrt(sin^2 theta - sin^2 phi)).
    """
    s2 = math.sin(half_width_rad) ** 2
    denom = np.cos(offsets_rad) - np.sqrt(np.maximum(s2 - np.sin(offsets_rad) ** 2, 0.0))
    return ranges_m / np.maximum(denom, 1e-6)


def locate_object(
    bearing_cam_rad: float,
    scan: LaserScan2D,
    pose: Pose2D,
    *,
    half_width_cam_rad: float = 0.0,
    mount: SensorMount | None = None,
    depth: str = "centre",
    window_fraction: float = 1.0,
    min_beams: int = 1,
    range_sigma_fraction: float = 0.035,
    range_sigma_floor_m: float = 0.01,
    bearing_sigma_rad: float = math.radians(0.25),
    reject_occluded: bool = False,
    occlusion_probe_rad: float = math.radians(2.0),
    ranging: str = "median",
) -> ObjectFix | None:
    """Map-frame position of an object seen at a camera bearing, ranged by the LiDAR.

    Parameters
    ----------
    bearing_cam_rad : float
        Bearing of the object's centre in the camera frame (CCW from the optical axis).
    scan : LaserScan2D
        Scan taken at the same time as the image.
    pose : Pose2D
        Robot base pose in the map frame.
    half_width_cam_rad : float
        Half the angular width of the object's box as seen by the camera; 0 for a point.
    mount : SensorMount, optional
        Camera and LiDAR poses on the robot (default: both at the base origin, forward).
    depth : {"centre", "surface"}
        ``surface``: the median range of the beams in the window (the thesis; the point
        lies on the object's front surface). ``centre``: each beam's range is turned into
        the distance of the centre of a cylinder with the box's angular width, and the
        median of those is used, which removes the ``radius`` bias for round or compact objects.
    window_fraction : float
        Fraction of the box's angular width whose beams vote (1 = the whole box; smaller
        values keep grazing and background beams at the box edges out).
    min_beams : int
        Fewest valid beams needed.
    range_sigma_fraction, range_sigma_floor_m : float
        Per-beam range noise model ``max(floor, fraction * r)`` (LDS-01: 3.5 %, 10 mm).
    bearing_sigma_rad : float
        Bearing noise of the box centre, used for the covariance.
    reject_occluded : bool
        Give no position when a box edge is an occlusion boundary: a valid beam within
        ``occlusion_probe_rad`` outside the box returns a range clearly (3 sigma, at least
        5 cm) shorter than the object's front surface, i.e. something in front hides part
        of the object, so the box's centre and width are not the object's.
    occlusion_probe_rad : float
        How far beyond the box edges to look for occluders.
    ranging : {"median", "nearest_cluster"}
        ``median``: all the window's beams vote (a box tight on one object). ``nearest_cluster``:
        the window's beams are split into coherent clusters (:func:`range_clusters`) and the
        nearest cluster of at least ``max(2, min_beams)`` beams (any, when none has that many)
        gives the range and, from its own angular span, the bearing and half-width. For a
        window spanning several objects at different depths (a wide curious region) the median
        mixes their ranges and can put the point in the free space between them; the nearest
        cluster is a surface the LiDAR saw in the window, the one in front.

    Returns
    -------
    ObjectFix or None
        ``None`` ("no position") when no valid beam falls in the window, e.g. an all-invalid
        scan or an object beyond the LiDAR's range (or, with ``reject_occluded``, when the
        object is partly hidden).
    """
    fix, _ = _locate(
        bearing_cam_rad, scan, pose, half_width_cam_rad, mount, depth, window_fraction, min_beams,
        range_sigma_fraction, range_sigma_floor_m, bearing_sigma_rad, reject_occluded, occlusion_probe_rad,
        ranging,
    )
    return fix


def _locate(
    bearing_cam_rad: float,
    scan: LaserScan2D,
    pose: Pose2D,
    half_width_cam_rad: float,
    mount: SensorMount | None,
    depth: str,
    window_fraction: float,
    min_beams: int,
    range_sigma_fraction: float,
    range_sigma_floor_m: float,
    bearing_sigma_rad: float,
    reject_occluded: bool,
    occlusion_probe_rad: float,
    ranging: str = "median",
) -> tuple[ObjectFix | None, str]:
    """:func:`locate_object` returning ``(fix, reason)``; reason is ``""``, ``"no_range"`` or ``"occluded"``."""
    if depth not in DEPTH_MODES:
        raise ValueError(f"depth must be one of {list(DEPTH_MODES)}, got {depth!r}")
    if ranging not in RANGINGS:
        raise ValueError(f"ranging must be one of {list(RANGINGS)}, got {ranging!r}")
    b_cam = float(bearing_cam_rad)
    if not math.isfinite(b_cam):
        raise ValueError(f"bearing_cam_rad must be finite, got {b_cam}")
    hw_cam = check_nonneg("half_width_cam_rad", half_width_cam_rad)
    if hw_cam >= math.pi / 2:
        raise ValueError(f"half_width_cam_rad must be < pi/2, got {hw_cam}")
    frac = check_probability("window_fraction", window_fraction)
    check_int("min_beams", min_beams, minimum=1)
    mount = mount or SensorMount()
    cam, lid = mount.camera, mount.lidar
    c_xy = np.array([cam.x_m, cam.y_m])
    l_xy = np.array([lid.x_m, lid.y_m])
    ray_dir = cam.yaw_rad + b_cam  # camera ray direction in the base frame
    u = np.array([math.cos(ray_dir), math.sin(ray_dir)])
    baseline = float(np.hypot(*(c_xy - l_xy)))

    valid = scan.valid_mask()
    angles = scan.angles_rad
    beta = float(wrap_angle_rad(ray_dir - lid.yaw_rad))  # no parallax to start with
    hw_l = hw_cam
    result = None
    for _ in range(4 if baseline > 0 else 1):
        idx = beams_in_window(scan, beta, frac * hw_l)
        ok = idx[valid[idx]]
        if ok.size < min_beams:
            return None, "no_range"
        r = scan.ranges_m[ok].astype(np.float64)
        offsets = wrap_angle_rad(angles[ok] - beta)
        if depth == "centre" and hw_l > 0:
            rng = float(np.median(_centre_distances(np.asarray(offsets), r, hw_l)))
        else:
            rng = float(np.median(r))
        result = (rng, beta, int(ok.size), hw_l)
        if baseline == 0:
            break
        # the LiDAR point, its distance from the camera, and the camera ray's point at that distance
        p = l_xy + rng * np.array([math.cos(lid.yaw_rad + beta), math.sin(lid.yaw_rad + beta)])
        t = float(np.hypot(*(p - c_xy)))
        q = c_xy + t * u
        d = q - l_xy
        beta_new = float(wrap_angle_rad(math.atan2(d[1], d[0]) - lid.yaw_rad))
        dist_l = float(np.hypot(*d))
        hw_l = math.asin(min(0.999, math.sin(hw_cam) * t / dist_l)) if dist_l > 0 else hw_cam
        if abs(beta_new - beta) < 1e-7:
            beta = beta_new
            break
        beta = beta_new
    assert result is not None
    rng, beta, n, hw_l = result
    if ranging == "nearest_cluster":
        rng, beta, n, hw_l = _nearest_cluster(scan, beta, frac * hw_l, depth, min_beams)
    sigma_floor = check_nonneg("range_sigma_floor_m", range_sigma_floor_m)
    if reject_occluded:
        front = rng - rng * math.sin(hw_l) if depth == "centre" else rng
        margin = max(0.05, 3.0 * max(sigma_floor, range_sigma_fraction * front))
        probe = check_nonneg("occlusion_probe_rad", occlusion_probe_rad)
        off = np.abs(np.asarray(wrap_angle_rad(angles - beta)))
        ring = np.flatnonzero(valid & (off > hw_l) & (off <= hw_l + probe))
        if ring.size and float(scan.ranges_m[ring].min()) < front - margin:
            return None, "occluded"
    theta = lid.yaw_rad + beta
    p_base = l_xy + rng * np.array([math.cos(theta), math.sin(theta)])
    xy = pose.transform_xy(p_base)
    # covariance: range along the beam, bearing across it, rotated into the map frame
    sr = max(sigma_floor, range_sigma_fraction * rng)
    sr = 1.2533 * sr / math.sqrt(n)  # median of n samples
    sb = check_nonneg("bearing_sigma_rad", bearing_sigma_rad) * rng
    phi = pose.yaw_rad + theta
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    cov = rot @ np.diag([sr * sr, max(sb * sb, 1e-12)]) @ rot.T
    return ObjectFix(np.asarray(xy, dtype=np.float64), cov, rng, beta, n, depth), ""


def _nearest_cluster(scan: LaserScan2D, beta: float, half_width_rad: float, depth: str,
                     min_beams: int) -> tuple[float, float, int, float]:
    """``(range, bearing, n_beams, half_width)`` of the nearest coherent cluster of the window's beams."""
    idx = beams_in_window(scan, beta, half_width_rad)
    offsets = np.asarray(wrap_angle_rad(scan.angles_rad[idx] - beta)).reshape(-1)
    order = np.argsort(offsets, kind="stable")
    idx, offsets = idx[order], offsets[order]
    r = np.where(scan.valid_mask()[idx], scan.ranges_m[idx].astype(np.float64), np.nan)
    clusters = range_clusters(r)
    big = [c for c in clusters if c.size >= max(2, min_beams)] or clusters
    best = min(big, key=lambda c: (float(np.median(r[c])), -c.size))
    lo, hi = float(offsets[best[0]]), float(offsets[best[-1]])
    b = float(wrap_angle_rad(beta + 0.5 * (lo + hi)))
    hw = 0.5 * (hi - lo) + 0.5 * abs(scan.angle_increment_rad)
    rc = r[best]
    if depth == "centre":
        rng = float(np.median(_centre_distances(offsets[best] - 0.5 * (lo + hi), rc, min(hw, math.pi / 2 - 1e-6))))
    else:
        rng = float(np.median(rc))
    return rng, b, int(best.size), hw


def object_position(
    x_cen_px: float,
    image_width_px: int,
    hfov_deg: float,
    scan: LaserScan2D,
    pose: Pose2D,
    *,
    box_width_px: float = 0.0,
    mount: SensorMount | None = None,
    depth: str = "surface",
    window_fraction: float = 1.0,
    min_beams: int = 1,
) -> tuple[float, float] | None:
    """Map-frame (x_m, y_m) of an object whose box centre is at column ``x_cen_px`` (thesis geometry).

    The bearing is the thesis's linear field-of-view mapping (:func:`bearing_from_hfov`);
    the range is the median of the valid beams within the box's angular width
    (``box_width_px``; 0 uses the single nearest beam). Defaults to the thesis's
    ``surface`` depth; see :func:`locate_object` for the parameters.

    Returns
    -------
    tuple of float or None
        ``None`` when no valid beam covers the object.

    Raises
    ------
    ValueError
        If the box centre lies outside the image.
    """
    b = bearing_from_hfov(x_cen_px, image_width_px, hfov_deg)
    hw = 0.5 * check_nonneg("box_width_px", box_width_px) * math.radians(hfov_deg) / image_width_px
    fix = locate_object(
        b, scan, pose, half_width_cam_rad=hw, mount=mount, depth=depth,
        window_fraction=window_fraction, min_beams=min_beams,
    )
    return None if fix is None else (float(fix.xy_m[0]), float(fix.xy_m[1]))


def object_position_pinhole(
    x_cen_px: float,
    camera: CameraIntrinsics,
    scan: LaserScan2D,
    pose: Pose2D,
    *,
    box_x0_px: float | None = None,
    box_x1_px: float | None = None,
    mount: SensorMount | None = None,
    depth: str = "centre",
    window_fraction: float = 1.0,
    min_beams: int = 1,
) -> tuple[float, float] | None:
    """Map-frame (x_m, y_m) of an object at column ``x_cen_px`` of a pinhole camera.

    With ``box_x0_px``/``box_x1_px`` given, the window is the box's angular extent and its
    bearing the midpoint of the edge bearings (for a pinhole camera the centre column of a
    box is not the bearing of the object's centre). See :func:`locate_object`.

    Returns
    -------
    tuple of float or None
        ``None`` when no valid beam covers the object.
    """
    if box_x0_px is not None and box_x1_px is not None:
        if box_x1_px < box_x0_px:
            raise ValueError(f"box_x1_px must be >= box_x0_px, got {box_x0_px}, {box_x1_px}")
        a0 = bearing_from_pinhole(box_x0_px, camera)
        a1 = bearing_from_pinhole(box_x1_px, camera)
        b, hw = 0.5 * (a0 + a1), 0.5 * (a0 - a1)
    else:
        b, hw = bearing_from_pinhole(x_cen_px, camera), 0.0
    fix = locate_object(
        b, scan, pose, half_width_cam_rad=hw, mount=mount, depth=depth,
        window_fraction=window_fraction, min_beams=min_beams,
    )
    return None if fix is None else (float(fix.xy_m[0]), float(fix.xy_m[1]))
