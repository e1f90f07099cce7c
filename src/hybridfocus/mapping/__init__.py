"""Semantic mapping (L1): camera + LiDAR + pose -> labelled objects on an occupancy grid.

- :mod:`.geometry`: pixel -> bearing (thesis eqs. 2.1/2.2 and pinhole), bearing -> robust
  LiDAR range, robot pose + mounting offsets -> map-frame position.
- :mod:`.landmarks`: fusion of repeated sightings into landmarks.
- :mod:`.occupancy`: log-odds occupancy grid from scans and poses.
- :mod:`.semantic`: the stage that wires them together.

Exporters (PGM/YAML, PNG, JSON, GeoJSON) live in :mod:`hybridfocus.io.maps`.
"""

from .geometry import (
    DEPTH_MODES,
    CameraIntrinsics,
    ObjectFix,
    SensorMount,
    bearing_from_hfov,
    bearing_from_pinhole,
    beams_in_window,
    locate_object,
    object_position,
    object_position_pinhole,
    range_clusters,
    robust_range,
    thesis_heading_deg,
    wrap_angle_rad,
)
from .landmarks import CURIOUS_LABEL, LANDMARK_KINDS, Landmark, LandmarkMap, Sighting
from .occupancy import CELL_FREE, CELL_OCCUPIED, CELL_UNKNOWN, OccupancyGrid, OccupancyMapper
from .semantic import NO_POSITION_REASONS, LocatedBox, SemanticMap, SemanticMapper, locate_detections, locate_focus

__all__ = [
    "CELL_FREE",
    "CELL_OCCUPIED",
    "CELL_UNKNOWN",
    "CURIOUS_LABEL",
    "CameraIntrinsics",
    "DEPTH_MODES",
    "LANDMARK_KINDS",
    "Landmark",
    "LandmarkMap",
    "LocatedBox",
    "NO_POSITION_REASONS",
    "ObjectFix",
    "OccupancyGrid",
    "OccupancyMapper",
    "SemanticMap",
    "SemanticMapper",
    "SensorMount",
    "Sighting",
    "bearing_from_hfov",
    "bearing_from_pinhole",
    "beams_in_window",
    "locate_detections",
    "locate_focus",
    "locate_object",
    "object_position",
    "object_position_pinhole",
    "range_clusters",
    "robust_range",
    "thesis_heading_deg",
    "wrap_angle_rad",
]
