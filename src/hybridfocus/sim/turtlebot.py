"""A simulated TurtleBot3 in a room with nine cylinders and a few COCO-class objects (L1).

Modelled on the seed thesis's Gazebo test (``turtlebot3_world``: nine pillars on a 1.1 m
grid) with, around them, textured objects a COCO detector knows (person, cat, cup,
motorcycle). The robot is a TurtleBot3 Waffle Pi:

- LDS-01 LiDAR (:class:`Lds01Model`): 360 beams at 1 degree, 0.12-3.5 m. Noise follows the
  LDS-01 datasheet's *precision*: +-10 mm for 0.12-0.499 m and +-3.5 % for 0.5-3.5 m,
  used as one standard deviation of Gaussian noise (the datasheet's *accuracy*, +-15 mm /
  +-5 %, includes calibration bias and is not modelled). Missing echoes and returns
  outside the range read 0, as the ``hls_lfcd_lds_driver`` publishes them.
- Raspberry Pi camera v2, 62.2 degree horizontal field of view, 640 x 480 BGR, pinhole.
- Mounting from the Waffle Pi URDF: LiDAR 0.064 m behind the base centre at 0.132 m
  height, camera 0.076 m ahead of it at 0.103 m.

The world is 2.5D (vertical cylinders and walls on a flat floor); every object reaches the
LiDAR plane. :class:`TurtleBotSim` turns poses into frames (scan, rendered image,
ground-truth boxes); :func:`scripted_drive` makes pose sequences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterator, Sequence

import numpy as np

from .._rng import check_random_state
from .._validation import check_int, check_nonneg, check_positive, check_probability
from ..geometry import PinholeCamera
from ..mapping.geometry import SensorMount, wrap_angle_rad
from ..types import Detections, LaserScan2D, Pose2D
from .turtlebot_render import cast_rays, load_textures, render_view

__all__ = [
    "SimObject",
    "TurtleBotWorld",
    "default_world",
    "Lds01Model",
    "simulate_scan",
    "WAFFLE_PI_MOUNT",
    "WAFFLE_PI_CAMERA_HEIGHT_M",
    "RPI_CAMERA",
    "scripted_drive",
    "default_drive",
    "SimFrame",
    "TurtleBotSim",
]

WAFFLE_PI_MOUNT = SensorMount(camera=Pose2D(0.076, 0.0, 0.0), lidar=Pose2D(-0.064, 0.0, 0.0))
WAFFLE_PI_CAMERA_HEIGHT_M = 0.103
RPI_CAMERA = PinholeCamera.from_hfov(62.2, 640, 480)


@dataclass(frozen=True)
class SimObject:
    """A vertical cylinder in the world.

    Attributes
    ----------
    name : str
        Unique name, e.g. ``cylinder_4``.
    label : str
        Class name (COCO name for detectable objects, ``cylinder`` for the pillars).
    x_m, y_m : float
        Centre in the map frame.
    radius_m, height_m : float
        Footprint radius and height.
    colour_bgr : tuple of int
        Flat colour (used when there is no texture).
    texture : str or None
        Key of :data:`~hybridfocus.sim.turtlebot_render.TEXTURE_SOURCES`.
    """

    name: str
    label: str
    x_m: float
    y_m: float
    radius_m: float
    height_m: float
    colour_bgr: tuple[int, int, int] = (60, 60, 200)
    texture: str | None = None

    def __post_init__(self) -> None:
        check_positive("radius_m", self.radius_m)
        check_positive("height_m", self.height_m)
        for n in ("x_m", "y_m"):
            v = float(getattr(self, n))
            if not math.isfinite(v):
                raise ValueError(f"{n} must be finite, got {v}")


@dataclass(frozen=True, eq=False)
class TurtleBotWorld:
    """Objects and walls.

    Attributes
    ----------
    objects : tuple of SimObject
    walls_m : ndarray, shape (m, 4), float64
        Wall segments (x0, y0, x1, y1).
    wall_height_m : float
    wall_colour_bgr : tuple of int
    """

    objects: tuple[SimObject, ...]
    walls_m: np.ndarray
    wall_height_m: float = 0.6
    wall_colour_bgr: tuple[int, int, int] = (170, 190, 205)

    def __post_init__(self) -> None:
        walls = np.asarray(self.walls_m, dtype=np.float64).reshape(-1, 4)
        object.__setattr__(self, "walls_m", walls)
        object.__setattr__(self, "objects", tuple(self.objects))
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError("object names must be unique")

    @property
    def circles(self) -> np.ndarray:
        """(x, y, radius) per object, shape (k, 3), float64."""
        return np.array([[o.x_m, o.y_m, o.radius_m] for o in self.objects], dtype=np.float64).reshape(-1, 3)

    @property
    def labels(self) -> tuple[str, ...]:
        """Sorted unique class names."""
        return tuple(sorted({o.label for o in self.objects}))

    def truth(self) -> list[dict]:
        """Ground truth as ``[{name, class, x_m, y_m, radius_m}]``."""
        return [
            {"name": o.name, "class": o.label, "x_m": o.x_m, "y_m": o.y_m, "radius_m": o.radius_m}
            for o in self.objects
        ]


def default_world() -> TurtleBotWorld:
    """A 7 m x 6 m room: nine cylinders (r = 0.15 m) on a 1.1 m grid, four textured COCO objects."""
    objs = []
    k = 0
    palette = [(40, 40, 190), (40, 160, 40), (190, 90, 30), (30, 160, 200), (160, 40, 160),
               (120, 120, 30), (30, 110, 230), (200, 160, 60), (90, 60, 140)]
    for j in (-1, 0, 1):
        for i in (-1, 0, 1):
            objs.append(SimObject(f"cylinder_{k}", "cylinder", 1.1 * i, 1.1 * j, 0.15, 0.5, palette[k]))
            k += 1
    objs += [
        SimObject("person_0", "person", 2.9, 0.3, 0.30, 0.60, texture="astronaut"),
        SimObject("cat_0", "cat", -2.9, -0.6, 0.30, 0.40, texture="chelsea"),
        SimObject("cup_0", "cup", 0.5, 2.6, 0.25, 0.33, texture="coffee"),
        SimObject("motorcycle_0", "motorcycle", -0.8, -2.5, 0.40, 0.54, texture="motorcycle"),
    ]
    x0, x1, y0, y1 = -3.5, 3.5, -3.0, 3.0
    walls = [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]
    return TurtleBotWorld(tuple(objs), np.array(walls))


@dataclass(frozen=True)
class Lds01Model:
    """Range model of the LDS-01 (HLS-LFCD2) LiDAR.

    Attributes
    ----------
    n_beams : int
        Beams per revolution, evenly spaced from 0 rad counter-clockwise.
    range_min_m, range_max_m : float
    sigma_near_m : float
        Noise standard deviation below ``near_limit_m``.
    sigma_fraction : float
        Noise standard deviation as a fraction of the range from ``near_limit_m`` on.
    noise_scale : float
        Multiplies both (0 gives exact ranges).
    dropout_prob : float
        Probability that a beam returns nothing.
    """

    n_beams: int = 360
    range_min_m: float = 0.12
    range_max_m: float = 3.5
    sigma_near_m: float = 0.010
    near_limit_m: float = 0.5
    sigma_fraction: float = 0.035
    noise_scale: float = 1.0
    dropout_prob: float = 0.0

    def __post_init__(self) -> None:
        check_int("n_beams", self.n_beams, minimum=1)
        check_nonneg("noise_scale", self.noise_scale)
        check_probability("dropout_prob", self.dropout_prob)

    def sigma_m(self, range_m: np.ndarray) -> np.ndarray:
        """Noise standard deviation at the given true ranges, same shape, float64."""
        r = np.asarray(range_m, dtype=np.float64)
        return self.noise_scale * np.where(r < self.near_limit_m, self.sigma_near_m, self.sigma_fraction * r)


def simulate_scan(
    world: TurtleBotWorld,
    pose: Pose2D,
    *,
    mount: SensorMount = WAFFLE_PI_MOUNT,
    model: Lds01Model | None = None,
    rng: np.random.Generator | None = None,
    stamp_ns: int = 0,
) -> LaserScan2D:
    """One LDS-01 scan from robot pose ``pose`` (beams in the LiDAR frame, 0 = no echo)."""
    model = model or Lds01Model()
    rng = rng if rng is not None else np.random.default_rng(0)
    lid = mount.lidar
    o = pose.transform_xy(np.array([lid.x_m, lid.y_m]))
    inc = 2.0 * math.pi / model.n_beams
    beams = np.arange(model.n_beams) * inc
    dist, _ = cast_rays(float(o[0]), float(o[1]), beams + pose.yaw_rad + lid.yaw_rad, world.circles, world.walls_m)
    r = dist.copy()
    finite = np.isfinite(r)
    if model.noise_scale > 0:
        r[finite] += rng.normal(0.0, 1.0, int(finite.sum())) * model.sigma_m(r[finite])
    bad = ~finite | (r < model.range_min_m) | (r > model.range_max_m)
    if model.dropout_prob > 0:
        bad |= rng.random(r.shape[0]) < model.dropout_prob
    r[bad] = 0.0
    return LaserScan2D(r.astype(np.float32), 0.0, inc, model.range_min_m, model.range_max_m, stamp_ns)


def scripted_drive(
    waypoints_xy_m: Sequence[tuple[float, float]],
    *,
    start_yaw_rad: float = 0.0,
    speed_mps: float = 0.2,
    yaw_rate_rps: float = 0.6,
    dt_s: float = 0.2,
    spin_at: Sequence[int] = (),
    start_ns: int = 0,
) -> tuple[list[Pose2D], np.ndarray]:
    """Poses of a turn-then-drive tour through waypoints, sampled every ``dt_s``.

    Parameters
    ----------
    waypoints_xy_m : sequence of (x, y)
        The first is the start position.
    start_yaw_rad : float
    speed_mps, yaw_rate_rps : float
        Forward speed and turning rate.
    dt_s : float
        Sample period (one frame per sample).
    spin_at : sequence of int
        Waypoint indices where the robot turns a full circle in place to look around.
    start_ns : int
        Time of the first pose.

    Returns
    -------
    poses : list of Pose2D
    stamps_ns : ndarray, shape (n,), int64
        Strictly increasing.
    """
    v = check_positive("speed_mps", speed_mps)
    w = check_positive("yaw_rate_rps", yaw_rate_rps)
    dt = check_positive("dt_s", dt_s)
    pts = [tuple(map(float, p)) for p in waypoints_xy_m]
    if len(pts) < 1:
        raise ValueError("scripted_drive needs at least one waypoint")
    x, y = pts[0]
    yaw = float(start_yaw_rad)
    poses = [Pose2D(x, y, yaw)]

    def turn(delta: float) -> None:
        nonlocal yaw
        steps = int(math.ceil(abs(delta) / (w * dt)))
        y0 = yaw
        for s in range(1, steps + 1):
            yaw = float(wrap_angle_rad(y0 + delta * s / steps))
            poses.append(Pose2D(x, y, yaw))

    spins = set(int(i) for i in spin_at)
    if 0 in spins:
        turn(2 * math.pi)
    for i, (tx, ty) in enumerate(pts[1:], start=1):
        heading = math.atan2(ty - y, tx - x)
        turn(float(wrap_angle_rad(heading - yaw)))
        dist = math.hypot(tx - x, ty - y)
        steps = int(math.ceil(dist / (v * dt)))
        x0, y0 = x, y
        for s in range(1, steps + 1):
            x = x0 + (tx - x0) * s / steps
            y = y0 + (ty - y0) * s / steps
            poses.append(Pose2D(x, y, yaw))
        if i in spins:
            turn(2 * math.pi)
    stamps = start_ns + np.round(np.arange(len(poses)) * dt * 1e9).astype(np.int64)
    return poses, stamps


def default_drive(dt_s: float = 0.2) -> tuple[list[Pose2D], np.ndarray]:
    """A loop around the cylinder grid at 1.75 m, looking around at the four corners."""
    wp = [(0.55, -1.75), (1.75, -1.75), (1.75, 1.75), (-1.75, 1.75), (-1.75, -1.75), (0.55, -1.75)]
    return scripted_drive(wp, start_yaw_rad=0.0, dt_s=dt_s, spin_at=(0, 1, 2, 3, 4))


@dataclass(frozen=True, eq=False)
class SimFrame:
    """One simulated time step.

    Attributes
    ----------
    index : int
    stamp_ns : int
    pose : Pose2D
        True robot pose.
    scan : LaserScan2D
    image : ndarray, shape (H, W, 3), uint8, BGR, or None
        ``None`` when rendering is off.
    truth : Detections
        Ground-truth boxes (visible part of each object in view), confidence 1.
    object_index : ndarray, shape (n,), int64
        World object index of each box.
    visible_fraction : ndarray, shape (n,), float64
        Visible pixels / pixels the object would cover unoccluded.
    truncated : ndarray, shape (n,), bool
        The object's silhouette reaches past the left or right image border.
    in_lidar_range : ndarray, shape (n,), bool
        The object's near surface lies within the LiDAR's maximum range.
    """

    index: int
    stamp_ns: int
    pose: Pose2D
    scan: LaserScan2D
    image: np.ndarray | None
    truth: Detections
    object_index: np.ndarray
    visible_fraction: np.ndarray
    truncated: np.ndarray
    in_lidar_range: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


class TurtleBotSim:
    """Simulator: poses -> :class:`SimFrame` (scan, rendered image, ground-truth boxes).

    Parameters
    ----------
    world : TurtleBotWorld, optional
        Default :func:`default_world`.
    camera : PinholeCamera
    mount : SensorMount
    camera_height_m : float
    lidar : Lds01Model, optional
    render : bool
        Render images (ground-truth boxes need the id buffer, which is rendered either way;
        ``False`` just drops the image).
    random_state : None, int or Generator
        Seeds the LiDAR noise and :meth:`noisy_detections`.
    """

    def __init__(
        self,
        world: TurtleBotWorld | None = None,
        *,
        camera: PinholeCamera = RPI_CAMERA,
        mount: SensorMount = WAFFLE_PI_MOUNT,
        camera_height_m: float = WAFFLE_PI_CAMERA_HEIGHT_M,
        lidar: Lds01Model | None = None,
        render: bool = True,
        random_state: int | np.random.Generator | None = None,
    ) -> None:
        self.world = world or default_world()
        self.camera = camera
        self.mount = mount
        self.camera_height_m = check_positive("camera_height_m", camera_height_m)
        self.lidar = lidar or Lds01Model()
        self.render = render
        self.rng_ = check_random_state(random_state)
        self._textures: tuple[np.ndarray, np.ndarray] | None = None
        names = sorted({o.texture for o in self.world.objects if o.texture})
        self._tex_names = names
        self._tex_ids = np.array([names.index(o.texture) if o.texture else -1 for o in self.world.objects], np.int64)
        self.class_names = self.world.labels
        self._class_of = np.array([self.class_names.index(o.label) for o in self.world.objects], np.int32)

    def _tex(self) -> tuple[np.ndarray, np.ndarray]:
        if self._textures is None:
            self._textures = load_textures(self._tex_names)
        return self._textures

    def camera_pose(self, pose: Pose2D) -> Pose2D:
        """Camera pose in the map frame."""
        c = self.mount.camera
        xy = pose.transform_xy(np.array([c.x_m, c.y_m]))
        return Pose2D(float(xy[0]), float(xy[1]), pose.yaw_rad + c.yaw_rad)

    def frame(self, pose: Pose2D, stamp_ns: int = 0, index: int = 0) -> SimFrame:
        """Simulate the scan, image and ground truth at one pose."""
        scan = simulate_scan(self.world, pose, mount=self.mount, model=self.lidar, rng=self.rng_, stamp_ns=stamp_ns)
        cam = self.camera_pose(pose)
        k = self.camera
        textures, wall_tex = self._tex()
        objs = self.world.objects
        img, ids, solo = render_view(
            (cam.x_m, cam.y_m, self.camera_height_m, cam.yaw_rad), k.fx_px, k.fy_px, k.cx_px, k.cy_px,
            k.width_px, k.height_px, self.world.circles, np.array([o.height_m for o in objs]),
            np.array([o.colour_bgr for o in objs], np.float64).reshape(-1, 3), self._tex_ids, textures,
            self.world.walls_m, self.world.wall_height_m, np.array(self.world.wall_colour_bgr, np.float64),
            wall_tex,
        )
        boxes, oidx, vis, trunc, inr = self._truth_boxes(ids, solo, cam, pose)
        truth = Detections(boxes, np.ones(len(oidx), np.float32), self._class_of[oidx], self.class_names)
        return SimFrame(index, stamp_ns, pose, scan, img if self.render else None, truth, oidx, vis, trunc, inr)

    def _truth_boxes(self, ids: np.ndarray, solo: np.ndarray, cam: Pose2D, pose: Pose2D):
        k = self.camera
        present = np.unique(ids[ids >= 0])
        boxes, oidx, vis, trunc, inr = [], [], [], [], []
        half_l = math.atan2(k.cx_px, k.fx_px)
        half_r = math.atan2(k.width_px - k.cx_px, k.fx_px)
        lid = self.mount.lidar
        lxy = pose.transform_xy(np.array([lid.x_m, lid.y_m]))
        for obj_i in present:
            m = ids == obj_i
            # the box from the rows and columns the object shows in (np.nonzero of the whole
            # mask cost three times as much)
            in_rows, in_cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
            o = self.world.objects[int(obj_i)]
            boxes.append([in_cols[0], in_rows[0], in_cols[-1] + 1, in_rows[-1] + 1])
            oidx.append(int(obj_i))
            vis.append(int(np.count_nonzero(m)) / max(int(solo[obj_i]), 1))
            dx, dy = o.x_m - cam.x_m, o.y_m - cam.y_m
            d = math.hypot(dx, dy)
            b = float(wrap_angle_rad(math.atan2(dy, dx) - cam.yaw_rad))
            hw = math.asin(min(1.0, o.radius_m / d)) if d > 0 else math.pi
            trunc.append(b + hw > half_l or b - hw < -half_r)
            inr.append(math.hypot(o.x_m - lxy[0], o.y_m - lxy[1]) - o.radius_m <= self.lidar.range_max_m)
        return (
            np.array(boxes, np.float32).reshape(-1, 4),
            np.array(oidx, np.int64),
            np.array(vis, np.float64),
            np.array(trunc, bool),
            np.array(inr, bool),
        )

    def run(self, poses: Sequence[Pose2D], stamps_ns: Sequence[int] | np.ndarray) -> Iterator[SimFrame]:
        """Yield one frame per pose."""
        if len(poses) != len(stamps_ns):
            raise ValueError(f"need one stamp per pose, got {len(poses)} poses and {len(stamps_ns)} stamps")
        st = np.asarray(stamps_ns, dtype=np.int64)
        if st.size > 1 and np.any(np.diff(st) < 0):
            raise ValueError("stamps_ns must be non-decreasing (poses out of order)")
        for i, (p, s) in enumerate(zip(poses, st)):
            yield self.frame(p, int(s), i)

    def noisy_detections(
        self,
        frame: SimFrame,
        *,
        box_noise_px: float = 2.0,
        min_visible_fraction: float = 0.6,
        min_width_px: float = 6.0,
        miss_prob: float = 0.0,
        confidence: float = 0.9,
    ) -> Detections:
        """A "ground-truth detector": the frame's true boxes with Gaussian edge noise.

        Boxes of objects less than ``min_visible_fraction`` visible, narrower than
        ``min_width_px``, or dropped with probability ``miss_prob`` are left out; edges get
        independent N(0, ``box_noise_px``) noise and are clipped to the image.
        """
        sd = check_nonneg("box_noise_px", box_noise_px)
        check_probability("min_visible_fraction", min_visible_fraction)
        check_probability("miss_prob", miss_prob)
        t = frame.truth
        keep = (frame.visible_fraction >= min_visible_fraction) & ((t.xyxy[:, 2] - t.xyxy[:, 0]) >= min_width_px)
        if miss_prob > 0:
            keep &= self.rng_.random(len(t)) >= miss_prob
        sel = t[np.flatnonzero(keep)]
        w, h = self.camera.width_px, self.camera.height_px
        true = sel.xyxy.astype(np.float64)
        xyxy = true + self.rng_.normal(0.0, sd, true.shape) if sd > 0 else true.copy()
        # a box cut by the image border stays on the border (the detector sees the cut)
        at_border = np.zeros(true.shape, bool)
        at_border[:, [0, 1]] = true[:, [0, 1]] <= 0
        at_border[:, 2] = true[:, 2] >= w
        at_border[:, 3] = true[:, 3] >= h
        xyxy[at_border] = true[at_border]
        xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0, w)
        xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0, h)
        xyxy[:, 2] = np.maximum(xyxy[:, 2], xyxy[:, 0])
        xyxy[:, 3] = np.maximum(xyxy[:, 3], xyxy[:, 1])
        return Detections(xyxy.astype(np.float32), np.full(len(sel), confidence, np.float32), sel.class_id, sel.class_names)
