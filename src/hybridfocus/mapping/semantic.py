"""Semantic mapping: detections + focus + LiDAR + pose -> labelled landmarks over an occupancy grid (L1).

:func:`locate_detections` turns one frame's :class:`~hybridfocus.types.Detections` into
map-frame :class:`~hybridfocus.mapping.landmarks.Sighting` objects, and says for each box
it skips why ("no position"). :class:`SemanticMapper` wires that, the landmark fusion and
the occupancy grid into one stateful stage.

Boxes get no position when

- they lie (partly) outside the image or touch its left/right border within
  ``border_margin_px`` (a truncated box's centre is not the object's): ``"outside_image"``
  / ``"truncated"``,
- their confidence is below ``min_confidence``: ``"low_confidence"``,
- no valid LiDAR beam falls in their angular window (all-invalid scan, object beyond the
  LiDAR's range): ``"no_range"``,
- a LiDAR beam just outside the box hits something clearly in front of the object, so
  the box shows only part of it: ``"occluded"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_int, check_nonneg, check_probability
from ..geometry import PinholeCamera
from ..types import Detections, FocusPoint, LaserScan2D, Pose2D
from .geometry import (
    SensorMount,
    _locate,
    bearing_from_hfov,
    bearing_from_pinhole,
    locate_object,
)
from .landmarks import CURIOUS_LABEL, Landmark, LandmarkMap, Sighting
from .occupancy import OccupancyGrid, OccupancyMapper

__all__ = ["LocatedBox", "locate_detections", "locate_focus", "SemanticMap", "SemanticMapper", "NO_POSITION_REASONS"]

NO_POSITION_REASONS = ("outside_image", "truncated", "low_confidence", "no_range", "occluded")


@dataclass(frozen=True, eq=False)
class LocatedBox:
    """The outcome for one detection: a sighting, or the reason there is none.

    Attributes
    ----------
    index : int
        Index of the box in the frame's detections.
    label : str
    sighting : Sighting or None
    reason : str
        Empty when located, else one of :data:`NO_POSITION_REASONS`.
    range_m : float
        Range used (NaN when not located).
    """

    index: int
    label: str
    sighting: Sighting | None
    reason: str = ""
    range_m: float = float("nan")


def _box_bearings(x0: float, x1: float, camera: PinholeCamera, model: str) -> tuple[float, float]:
    if model == "pinhole":
        a0, a1 = bearing_from_pinhole(x0, camera), bearing_from_pinhole(x1, camera)
    else:
        fov = camera.hfov_deg
        a0 = bearing_from_hfov(x0, camera.width_px, fov)
        a1 = bearing_from_hfov(x1, camera.width_px, fov)
    return 0.5 * (a0 + a1), 0.5 * abs(a0 - a1)


def locate_detections(
    detections: Detections,
    scan: LaserScan2D,
    pose: Pose2D,
    camera: PinholeCamera,
    *,
    stamp_ns: int | None = None,
    mount: SensorMount | None = None,
    bearing_model: str = "pinhole",
    depth: str = "centre",
    window_fraction: float = 0.8,
    border_margin_px: float = 2.0,
    min_confidence: float = 0.0,
    min_beams: int = 1,
    range_sigma_fraction: float = 0.035,
    range_sigma_floor_m: float = 0.01,
    reject_occluded: bool = True,
    occlusion_probe_rad: float = math.radians(2.0),
) -> list[LocatedBox]:
    """Place each detected box on the map.

    Parameters
    ----------
    detections : Detections
        Boxes of one frame, in pixels of an image of ``camera``'s size.
    scan : LaserScan2D
        The scan taken with the frame.
    pose : Pose2D
        Robot pose at the frame.
    camera : PinholeCamera
    stamp_ns : int, optional
        Sighting time (default: ``scan.stamp_ns``).
    mount : SensorMount, optional
    bearing_model : {"pinhole", "hfov"}
        Exact pinhole bearings, or the thesis's linear field-of-view mapping.
    depth, window_fraction, min_beams, range_sigma_fraction, range_sigma_floor_m
        See :func:`~hybridfocus.mapping.geometry.locate_object`.
    reject_occluded, occlusion_probe_rad
        Skip boxes partly hidden behind something the LiDAR sees (reason ``"occluded"``);
        see :func:`~hybridfocus.mapping.geometry.locate_object`.
    border_margin_px : float
        Boxes within this distance of the left or right image border count as truncated.
    min_confidence : float
        Boxes below this confidence are skipped.

    Returns
    -------
    list of LocatedBox
        One entry per box, in order.
    """
    if not isinstance(detections, Detections):
        raise TypeError(f"detections must be Detections, got {type(detections).__name__}")
    if bearing_model not in ("pinhole", "hfov"):
        raise ValueError(f"bearing_model must be 'pinhole' or 'hfov', got {bearing_model!r}")
    margin = check_nonneg("border_margin_px", border_margin_px)
    min_conf = check_probability("min_confidence", min_confidence)
    stamp = scan.stamp_ns if stamp_ns is None else check_int("stamp_ns", stamp_ns)
    w, h = camera.width_px, camera.height_px
    labels = detections.labels
    out: list[LocatedBox] = []
    for i in range(len(detections)):
        x0, y0, x1, y1 = (float(v) for v in detections.xyxy[i])
        label = labels[i]
        conf = float(detections.confidence[i])
        if x1 <= 0 or x0 >= w or y1 <= 0 or y0 >= h or x0 < 0 or x1 > w:
            out.append(LocatedBox(i, label, None, "outside_image"))
            continue
        if x0 < margin or x1 > w - margin:
            out.append(LocatedBox(i, label, None, "truncated"))
            continue
        if conf < min_conf:
            out.append(LocatedBox(i, label, None, "low_confidence"))
            continue
        b, hw = _box_bearings(x0, x1, camera, bearing_model)
        fix, why = _locate(
            b, scan, pose, hw, mount, depth, window_fraction, min_beams, range_sigma_fraction,
            range_sigma_floor_m, max(math.atan2(1.0, camera.fx_px), 1e-4), reject_occluded, occlusion_probe_rad,
        )
        if fix is None:
            out.append(LocatedBox(i, label, None, why))
            continue
        s = Sighting(label, fix.xy_m, stamp, fix.cov_m2, "object", conf)
        out.append(LocatedBox(i, label, s, "", fix.range_m))
    return out


def locate_focus(
    focus: FocusPoint,
    scan: LaserScan2D,
    pose: Pose2D,
    camera: PinholeCamera,
    *,
    mount: SensorMount | None = None,
    bearing_model: str = "pinhole",
    depth: str = "surface",
    window_fraction: float = 0.8,
    min_beams: int = 1,
    ranging: str = "nearest_cluster",
) -> LocatedBox:
    """Place a curious focus (e.g. the hybrid focus's unlabelled region) on the map.

    Uses the focus's box when it has one, else its point with the single nearest beam.
    A focus without a point, or one on a known object (``label`` set), gets no position.

    A curious region is not a detector's box: it can span several things at different
    depths (a band of pillars with something new among them). ``ranging="nearest_cluster"``
    (default) ranges it by the nearest coherent cluster of LiDAR returns within its bearing
    span, so the point lies on a surface the LiDAR saw; ``"median"`` takes the median of all
    the span's beams, which for such a region lies between the objects, in free space. See
    :func:`~hybridfocus.mapping.geometry.locate_object`.
    """
    if not focus.has_focus:
        return LocatedBox(-1, CURIOUS_LABEL, None, "outside_image")
    w = camera.width_px
    if focus.box_xyxy_px is not None:
        x0, x1 = float(focus.box_xyxy_px[0]), float(focus.box_xyxy_px[2])
    else:
        x0 = x1 = float(focus.xy_px[0])  # type: ignore[index]
    x0, x1 = max(0.0, x0), min(float(w), x1)
    if x1 < x0 or x0 > w or x1 < 0:
        return LocatedBox(-1, CURIOUS_LABEL, None, "outside_image")
    b, hw = _box_bearings(x0, x1, camera, bearing_model)
    fix = locate_object(
        b, scan, pose, half_width_cam_rad=hw, mount=mount, depth=depth,
        window_fraction=window_fraction, min_beams=min_beams, ranging=ranging,
    )
    if fix is None:
        return LocatedBox(-1, CURIOUS_LABEL, None, "no_range")
    s = Sighting(CURIOUS_LABEL, fix.xy_m, focus.stamp_ns, fix.cov_m2, "curious", 1.0)
    return LocatedBox(-1, CURIOUS_LABEL, s, "", fix.range_m)


@dataclass(frozen=True, eq=False)
class SemanticMap:
    """An occupancy grid with labelled landmarks on it.

    Attributes
    ----------
    grid : OccupancyGrid
    landmarks : list of Landmark
    """

    grid: OccupancyGrid
    landmarks: list[Landmark] = field(default_factory=list)


class SemanticMapper:
    """Builds a :class:`SemanticMap` frame by frame (stateful stage: :meth:`update`, :meth:`reset`).

    Parameters
    ----------
    camera : PinholeCamera or None
        None: the grid only, until :attr:`camera` is set (boxes need it).
    mount : SensorMount, optional
    resolution_m : float
        Occupancy grid cell size.
    gate_m : float
        Landmark association gate.
    min_sightings : int
        Landmarks seen fewer times are left out of :attr:`semantic_map` (tentative).
    locate_kwargs : dict, optional
        Extra arguments for :func:`locate_detections` (``bearing_model``, ``depth``, ...).
    """

    def __init__(
        self,
        camera: PinholeCamera,
        *,
        mount: SensorMount | None = None,
        resolution_m: float = 0.05,
        gate_m: float = 0.4,
        min_sightings: int = 1,
        locate_kwargs: dict | None = None,
    ) -> None:
        if camera is not None and not isinstance(camera, PinholeCamera):
            raise TypeError(f"camera must be PinholeCamera, got {type(camera).__name__}")
        self.camera = camera
        self.mount = mount or SensorMount()
        self.resolution_m = resolution_m
        self.gate_m = gate_m
        self.min_sightings = check_int("min_sightings", min_sightings, minimum=1)
        self.locate_kwargs = dict(locate_kwargs or {})
        self.reset()

    def reset(self) -> "SemanticMapper":
        self.occupancy_ = OccupancyMapper(self.resolution_m)
        self.landmarks_ = LandmarkMap(self.gate_m)
        self.last_located_: list[LocatedBox] = []
        return self

    def update(
        self,
        scan: LaserScan2D,
        pose: Pose2D,
        detections: Detections | None = None,
        focus: FocusPoint | None = None,
    ) -> list[LocatedBox]:
        """Integrate one frame: the scan into the grid, the boxes (and a curious focus) into landmarks.

        Returns
        -------
        list of LocatedBox
            The per-box outcome (the focus, if given, last with ``index == -1``).
        """
        self.integrate_scan(scan, pose)
        return self.observe(scan, pose, detections, focus)

    def integrate_scan(self, scan: LaserScan2D, pose: Pose2D) -> "SemanticMapper":
        """The scan into the occupancy grid, taken at ``pose`` (the robot's at the scan's time)."""
        self.occupancy_.update(scan, pose, self.mount.lidar)
        return self

    def observe(
        self,
        scan: LaserScan2D,
        pose: Pose2D,
        detections: Detections | None = None,
        focus: FocusPoint | None = None,
        *,
        camera_mount: Pose2D | None = None,
        stamp_ns: int | None = None,
    ) -> list[LocatedBox]:
        """Place one image's boxes (and a curious focus) with ``scan`` taken at ``pose``; the grid is left alone.

        ``camera_mount`` overrides the camera's pose in the base frame *at the scan's time*:
        when the image was taken while the robot was elsewhere (another stamp than the scan's),
        :class:`~hybridfocus.robot.RobotLoop` passes where the camera was then, seen from the
        robot at the scan's time. ``stamp_ns``: the sightings' time (default: the scan's).
        """
        if self.camera is None:
            raise ValueError("SemanticMapper.observe needs a camera: set SemanticMapper.camera (PinholeCamera) first")
        mount = self.mount if camera_mount is None else SensorMount(camera=camera_mount, lidar=self.mount.lidar)
        located: list[LocatedBox] = []
        if detections is not None and len(detections):
            located = locate_detections(detections, scan, pose, self.camera, mount=mount, stamp_ns=stamp_ns,
                                        **self.locate_kwargs)
        if focus is not None and focus.has_focus and not focus.label:
            kw = {k: v for k, v in self.locate_kwargs.items() if k in ("bearing_model", "window_fraction", "min_beams")}
            located.append(locate_focus(focus, scan, pose, self.camera, mount=mount, **kw))
        self.landmarks_.update([lb.sighting for lb in located if lb.sighting is not None])
        self.last_located_ = located
        return located

    @property
    def semantic_map(self) -> SemanticMap:
        """The grid and the confirmed landmarks (seen at least ``min_sightings`` times)."""
        return SemanticMap(self.occupancy_.grid, self.landmarks_.confirmed(self.min_sightings))

    def landmark_xy_m(self) -> np.ndarray:
        """Positions of the confirmed landmarks, shape (n, 2), float64."""
        lms = self.landmarks_.confirmed(self.min_sightings)
        return np.array([lm.mean_xy_m for lm in lms], dtype=np.float64).reshape(-1, 2)
