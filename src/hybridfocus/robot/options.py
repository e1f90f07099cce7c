"""The robot loop's options, in one place (L2): the CLI flags, the ROS parameters and summary.json
all derive from :class:`RobotOptions`.

Each field carries its command-line spelling, a metavar and a help text in its metadata;
:func:`hybridfocus.cli._options.add_options` turns them into argparse flags (dest = the field's
name, which is also the ROS parameter's name), :meth:`RobotOptions.from_namespace` builds the
options back and validates them once, here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ..mapping.geometry import SensorMount
from ..navigate import CuriosityGoals
from ..types import Pose2D

__all__ = ["RobotOptions", "parse_pose"]


def _opt(flag: str, metavar: str, help: str) -> dict[str, str]:
    return {"flag": flag, "metavar": metavar, "help": help}


def parse_pose(text: str | None, what: str) -> Pose2D:
    """``"x,y,yaw_deg"`` (metres, metres, degrees CCW) -> Pose2D; None -> the origin."""
    if text is None:
        return Pose2D(0.0, 0.0, 0.0)
    try:
        x, y, yaw = (float(v) for v in str(text).split(","))
        return Pose2D(x, y, math.radians(yaw))
    except ValueError:
        raise ValueError(f"{what} takes X,Y,YAW_DEG (metres, metres, degrees), e.g. 0.076,0,0; got {text!r}") from None


@dataclass(frozen=True)
class RobotOptions:
    """Options of :class:`~hybridfocus.robot.RobotLoop` and its goal policy (see the field helps)."""

    map_resolution: float = field(default=0.05, metadata=_opt("--map-resolution", "M", "occupancy grid cell size, metres"))
    scan_tolerance_s: float = field(default=0.15, metadata=_opt(
        "--scan-tolerance-s", "S", "a frame uses the scan nearest its stamp when it is within S seconds"))
    min_sightings: int = field(default=3, metadata=_opt("--min-sightings", "N", "landmarks seen fewer times are left out"))
    map_classes: str | None = field(default=None, metadata=_opt(
        "--map-classes", "LIST", "only these detector classes become landmarks, e.g. person,cup; 'curious' for the curious focus (default: all)"))
    standoff_m: float = field(default=0.5, metadata=_opt("--standoff-m", "M", "goal distance short of the target, metres"))
    camera_pose: str | None = field(default=None, metadata=_opt(
        "--camera-pose", "X,Y,YAW_DEG", "camera in the robot base frame (metres, degrees CCW) where TF has no transform for it (default 0,0,0)"))
    lidar_pose: str | None = field(default=None, metadata=_opt(
        "--lidar-pose", "X,Y,YAW_DEG", "LiDAR in the robot base frame where TF has no transform for it (default 0,0,0)"))

    def __post_init__(self) -> None:
        for name in ("map_resolution", "standoff_m"):
            v = float(getattr(self, name))
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{self._flag(name)} must be > 0, got {getattr(self, name)}")
        if not (float(self.scan_tolerance_s) >= 0 and math.isfinite(float(self.scan_tolerance_s))):
            raise ValueError(f"--scan-tolerance-s must be >= 0, got {self.scan_tolerance_s}")
        if int(self.min_sightings) != self.min_sightings or self.min_sightings < 1:
            raise ValueError(f"--min-sightings must be an integer >= 1, got {self.min_sightings}")
        self.mount()  # a bad pose fails here, naming its option

    @classmethod
    def _flag(cls, name: str) -> str:
        return next(f.metadata["flag"] for f in fields(cls) if f.name == name)

    @classmethod
    def from_namespace(cls, ns: Any) -> "RobotOptions":
        """The options from an object with attributes of the fields' names (an argparse Namespace)."""
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls) if hasattr(ns, f.name)})

    def mount(self) -> SensorMount:
        """Where the sensors sit when TF does not say."""
        return SensorMount(camera=parse_pose(self.camera_pose, "--camera-pose"), lidar=parse_pose(self.lidar_pose, "--lidar-pose"))

    def goals(self) -> CuriosityGoals:
        return CuriosityGoals(standoff_m=self.standoff_m, max_standoff_m=max(1.5, 3 * self.standoff_m))

    def loop_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~hybridfocus.robot.RobotLoop` (all but the pipeline and the camera)."""
        return {"mount": self.mount(), "resolution_m": float(self.map_resolution), "scan_tolerance_s": float(self.scan_tolerance_s),
                "min_sightings": int(self.min_sightings), "map_classes": self.map_classes, "goals": self.goals()}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
