"""A seabed to survey: terrain classes, novel objects, a crab migration and a downward camera (L1).

The world for closed-loop curiosity (``hybridfocus sim survey``, :mod:`hybridfocus.navigate.survey`):

- **Terrain.** A rectangle of ``area_m`` (x east, y north, metres) split into patches of
  :data:`TERRAIN_CLASSES` (sand, rock, weed, gravel) by the arg-max of smooth random fields;
  the ground-truth class map has ``class_res_m`` cells. Each class has its own procedural
  texture (colour, grain, structure), composited into one world image of ``world_res_m``
  per pixel with soft seams.
- **Novel objects.** Static ones (sea stars, shells, a lost crate: bright shapes the size of
  ``object_size_m``) and a *migration*: a group of crabs walking together across the area on a
  straight line from one side to the other at ``crab_speed_m_s`` (the motivating case of the
  seed thesis: a pre-planned survey films sand while the migration goes by). Positions are
  known at every time (:meth:`SeabedWorld.object_positions`).
- **Camera.** :class:`DownwardView`: a pinhole camera looking straight down from ``altitude_m``,
  the image's up direction along the vehicle's heading; :meth:`DownwardView.render` warps the
  world image into the view, draws the objects, adds water (attenuation, haze, noise).
- **Vehicle.** :class:`Unicycle`: planar pose, speed and turn-rate limits, steering toward a
  waypoint or hovering.

OpenCV is imported lazily, inside the functions that draw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._rng import check_random_state
from .._validation import check_int, check_nonneg, check_positive
from ..geometry import PinholeCamera
from ..navigate.survey import seabed_point
from ..types import Pose2D

__all__ = ["TERRAIN_CLASSES", "SeabedConfig", "SeabedWorld", "DownwardView", "Unicycle", "NovelObject"]

TERRAIN_CLASSES = ("sand", "rock", "weed", "gravel")
_MAX_WORLD_PX = 60_000_000  # the world image is float32 BGR plus per-class weights: about 1 GB at this size
# BGR base colours before the water, and texture (grain scale m, contrast, streaks)
_TERRAIN_LOOK = {
    "sand": ((150, 190, 210), 0.03, 0.10, 0.0),
    "rock": ((95, 100, 110), 0.25, 0.35, 0.0),
    "weed": ((70, 135, 80), 0.08, 0.30, 1.0),
    "gravel": ((120, 140, 150), 0.05, 0.40, 0.0),
}


@dataclass(frozen=True)
class SeabedConfig:
    """Parameters of the seabed world.

    Attributes
    ----------
    area_m : (float, float)
        Extent (x, y) of the survey area, metres; the world starts at (0, 0).
    class_res_m, world_res_m : float
        Cell size of the terrain class map and pixel size of the world image.
    patch_m : float
        Typical size of a terrain patch.
    n_static : int
        Static novel objects.
    n_crabs : int
        Crabs in the migration (0: none).
    crab_speed_m_s : float
        Their walking speed.
    crab_start_s : float
        When the migration enters the area.
    object_size_m : float
        Size of a static object (crabs are 0.8 of it).
    """

    area_m: tuple[float, float] = (24.0, 16.0)
    class_res_m: float = 0.1
    world_res_m: float = 0.01
    patch_m: float = 5.0
    n_static: int = 4
    n_crabs: int = 6
    crab_speed_m_s: float = 0.08
    crab_start_s: float = 0.0
    object_size_m: float = 0.45

    def __post_init__(self) -> None:
        for name in ("class_res_m", "world_res_m", "patch_m", "object_size_m"):
            check_positive(name, getattr(self, name))
        check_nonneg("crab_speed_m_s", self.crab_speed_m_s)
        check_nonneg("crab_start_s", self.crab_start_s)
        if len(self.area_m) != 2 or not all(math.isfinite(float(v)) and float(v) > 0 for v in self.area_m):
            raise ValueError(f"area_m must be two positive numbers, got {self.area_m!r}")
        check_int("n_static", self.n_static, minimum=0)
        check_int("n_crabs", self.n_crabs, minimum=0)
        W, H = (float(v) for v in self.area_m)
        rows, cols = round(H / self.world_res_m), round(W / self.world_res_m)
        if min(rows, cols) < 2 or self.class_res_m > min(W, H):
            raise ValueError(f"world_res_m={self.world_res_m} / class_res_m={self.class_res_m} are too coarse for "
                             f"area_m={self.area_m!r} ({cols}x{rows} world pixels): use finer resolutions "
                             "(defaults 0.01 and 0.1 m)")
        if rows * cols > _MAX_WORLD_PX:
            raise ValueError(f"area_m={self.area_m!r} at world_res_m={self.world_res_m} is a {cols}x{rows} px world image, "
                             f"more than {_MAX_WORLD_PX} px: use a smaller area or a coarser world_res_m")


@dataclass(frozen=True)
class NovelObject:
    """A novel object: where it is at ``t_s`` = ``start_xy_m + velocity_m_s * (t_s - start_s)`` (clipped
    to its path), what it looks like."""

    name: str
    kind: str  # "star", "shell", "crate", "crab"
    start_xy_m: tuple[float, float]
    velocity_m_s: tuple[float, float] = (0.0, 0.0)
    start_s: float = 0.0
    end_s: float = math.inf
    size_m: float = 0.45
    colour_bgr: tuple[int, int, int] = (40, 80, 230)
    yaw_rad: float = 0.0

    def position(self, t_s: float) -> np.ndarray | None:
        """(x, y) at ``t_s``, or None before it arrives and after it has left."""
        if t_s < self.start_s or t_s > self.end_s:
            return None
        dt = t_s - self.start_s
        return np.array([self.start_xy_m[0] + self.velocity_m_s[0] * dt, self.start_xy_m[1] + self.velocity_m_s[1] * dt])


def _smooth_field(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    import cv2

    h, w = shape
    small = rng.normal(0.0, 1.0, (max(2, int(h / scale_px) + 2), max(2, int(w / scale_px) + 2))).astype(np.float32)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)


class SeabedWorld:
    """The terrain, its image and the novel objects (see the module docstring).

    Parameters
    ----------
    config : SeabedConfig, optional
    random_state : int or Generator, optional
    """

    def __init__(self, config: SeabedConfig | None = None, random_state: int | np.random.Generator | None = 0) -> None:
        self.config = cfg = config or SeabedConfig()
        rng = check_random_state(random_state)
        W, H = cfg.area_m
        rows, cols = int(math.ceil(H / cfg.class_res_m)), int(math.ceil(W / cfg.class_res_m))
        fields = np.stack([_smooth_field(rng, (rows, cols), cfg.patch_m / cfg.class_res_m) for _ in TERRAIN_CLASSES])
        #: ground-truth class per cell, int8 (rows, cols); row 0 is y = 0 (south)
        self.terrain = np.argmax(fields, axis=0).astype(np.int8)
        self._fields = fields
        self.image = self._render_world(rng)
        self.objects = self._place_objects(rng)

    # ---- terrain
    def terrain_at(self, xy_m: np.ndarray) -> np.ndarray:
        """Class index at map points (..., 2); -1 outside the area."""
        p = np.asarray(xy_m, dtype=np.float64)
        r = np.floor(p[..., 1] / self.config.class_res_m).astype(np.int64)
        c = np.floor(p[..., 0] / self.config.class_res_m).astype(np.int64)
        ok = (r >= 0) & (r < self.terrain.shape[0]) & (c >= 0) & (c < self.terrain.shape[1])
        out = np.full(p.shape[:-1], -1, np.int64)
        out[ok] = self.terrain[r[ok], c[ok]]
        return out

    def _render_world(self, rng: np.random.Generator) -> np.ndarray:
        """World image, uint8 BGR (rows, cols, 3), row 0 at the north edge (y = area height)."""
        import cv2

        cfg = self.config
        W, H = cfg.area_m
        rows, cols = int(round(H / cfg.world_res_m)), int(round(W / cfg.world_res_m))
        # soft class weights at world resolution from the class fields (a sharp softmax)
        weights = np.stack([cv2.resize(f, (cols, rows), interpolation=cv2.INTER_LINEAR) for f in self._fields])
        weights = np.exp(12.0 * (weights - weights.max(axis=0, keepdims=True)))
        weights /= weights.sum(axis=0, keepdims=True)
        img = np.zeros((rows, cols, 3), np.float32)
        yy = np.arange(rows, dtype=np.float32)[:, None]
        for k, name in enumerate(TERRAIN_CLASSES):
            bgr, grain_m, contrast, streaks = _TERRAIN_LOOK[name]
            g = _smooth_field(rng, (rows, cols), grain_m / cfg.world_res_m)
            g += 0.5 * _smooth_field(rng, (rows, cols), 0.25 * grain_m / cfg.world_res_m + 1.0)
            if streaks:  # weed: strands along a prevailing current
                g += 1.2 * np.sin(yy * (2 * math.pi * cfg.world_res_m / 0.12) + 3.0 * _smooth_field(rng, (rows, cols), 60.0))
            tex = (1.0 + contrast * g / (np.abs(g).max() + 1e-6) * 2.0)[..., None] * np.asarray(bgr, np.float32)
            img += weights[k][..., None] * tex
        img = img[::-1]  # row 0 north
        return np.clip(img, 0, 255).astype(np.uint8)

    # ---- objects
    def _place_objects(self, rng: np.random.Generator) -> list[NovelObject]:
        cfg = self.config
        W, H = cfg.area_m
        out: list[NovelObject] = []
        kinds = [("star", (40, 90, 235)), ("shell", (200, 225, 245)), ("crate", (30, 170, 230)), ("star", (170, 60, 200))]
        for i in range(cfg.n_static):
            kind, colour = kinds[i % len(kinds)]
            xy = (float(rng.uniform(0.1 * W, 0.9 * W)), float(rng.uniform(0.1 * H, 0.9 * H)))
            out.append(NovelObject(f"{kind}_{i}", kind, xy, size_m=cfg.object_size_m, colour_bgr=colour,
                                   yaw_rad=float(rng.uniform(-math.pi, math.pi))))
        if cfg.n_crabs:
            # the migration: enters at the west edge, walks east across, on a random line
            y0 = float(rng.uniform(0.25 * H, 0.75 * H))
            heading = float(rng.uniform(-0.3, 0.3))
            v = (cfg.crab_speed_m_s * math.cos(heading), cfg.crab_speed_m_s * math.sin(heading))
            length = W / max(1e-6, abs(math.cos(heading)))
            for j in range(cfg.n_crabs):
                dx, dy = float(rng.uniform(-1.2, 0.0)), float(rng.uniform(-0.8, 0.8))
                start = cfg.crab_start_s
                end = start + (length + 1.5) / max(cfg.crab_speed_m_s, 1e-6)
                out.append(NovelObject(f"crab_{j}", "crab", (dx, y0 + dy), v, start, end, 0.8 * cfg.object_size_m,
                                       (30, 40, 200), heading))
        return out

    def object_positions(self, t_s: float) -> list[tuple[NovelObject, np.ndarray]]:
        """The objects present at ``t_s`` with their positions."""
        out = []
        for o in self.objects:
            p = o.position(t_s)
            if p is not None:
                out.append((o, p))
        return out


class DownwardView:
    """A pinhole camera looking down from ``altitude_m``; image up is the vehicle's heading.

    Parameters
    ----------
    image_wh : (int, int)
    hfov_deg : float
    altitude_m : float
    """

    def __init__(self, image_wh: tuple[int, int] = (256, 192), hfov_deg: float = 60.0, altitude_m: float = 2.0) -> None:
        self.image_wh = (int(image_wh[0]), int(image_wh[1]))
        self.altitude_m = check_positive("altitude_m", altitude_m)
        self.camera = PinholeCamera.from_hfov(hfov_deg, *self.image_wh)
        self.focal_px = self.camera.focal_px

    @property
    def metres_per_px(self) -> float:
        return self.altitude_m / self.focal_px

    @property
    def footprint_m(self) -> tuple[float, float]:
        """(across, along) the heading, metres."""
        g = self.metres_per_px
        return self.image_wh[0] * g, self.image_wh[1] * g

    def pixel_to_seabed(self, xy_px: np.ndarray, pose: Pose2D) -> np.ndarray:
        """Seabed points (..., 2) of image points (x, y) (..., 2) seen from ``pose``
        (:func:`~hybridfocus.navigate.survey.seabed_point`)."""
        return seabed_point(xy_px, pose, self.focal_px, self.altitude_m, self.image_wh)

    def seabed_to_pixel(self, xy_m: np.ndarray, pose: Pose2D) -> np.ndarray:
        """Image points (x, y) (..., 2) of seabed points (..., 2) seen from ``pose``."""
        p = np.asarray(xy_m, dtype=np.float64)
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        dx, dy = p[..., 0] - pose.x_m, p[..., 1] - pose.y_m
        fwd, left = c * dx + s * dy, -s * dx + c * dy
        w, h = self.image_wh
        g = self.metres_per_px
        return np.stack([w / 2.0 - left / g, h / 2.0 - fwd / g], axis=-1)

    def in_view(self, xy_m: np.ndarray, pose: Pose2D, margin_px: float = 0.0) -> np.ndarray:
        """True where seabed points lie in the image (at least ``margin_px`` inside)."""
        q = self.seabed_to_pixel(xy_m, pose)
        w, h = self.image_wh
        return (q[..., 0] >= margin_px) & (q[..., 0] < w - margin_px) & (q[..., 1] >= margin_px) & (q[..., 1] < h - margin_px)

    def render(self, world: SeabedWorld, pose: Pose2D, t_s: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """The camera image at ``pose`` and time ``t_s``: uint8 BGR (H, W, 3)."""
        import cv2

        w, h = self.image_wh
        res = world.config.world_res_m
        H_m = world.config.area_m[1]
        # image pixel -> world image pixel: an affine map (pinhole looking straight down)
        corners = np.array([[0.0, 0.0], [w, 0.0], [0.0, h]])
        sea = self.pixel_to_seabed(corners, pose)
        src = np.stack([sea[:, 0] / res, (H_m - sea[:, 1]) / res], axis=1).astype(np.float32)
        M = cv2.getAffineTransform(corners.astype(np.float32), src)
        img = cv2.warpAffine(world.image, M, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_REFLECT)
        for obj, xy in world.object_positions(t_s):
            if self.in_view(xy, pose, margin_px=-obj.size_m / self.metres_per_px):
                _draw_object(img, obj, self.seabed_to_pixel(xy, pose), obj.size_m / self.metres_per_px,
                             obj.yaw_rad - pose.yaw_rad, t_s)
        return _water(img, rng)


def _draw_object(img: np.ndarray, obj: NovelObject, centre_px: np.ndarray, size_px: float, yaw_img: float, t_s: float) -> None:
    import cv2

    cx, cy = float(centre_px[0]), float(centre_px[1])
    r = size_px / 2.0
    col = tuple(int(v) for v in obj.colour_bgr)
    dark = tuple(int(v * 0.55) for v in obj.colour_bgr)
    shift = 4
    sc = float(1 << shift)

    def pts(xy: np.ndarray) -> np.ndarray:
        return np.round(xy * sc).astype(np.int32).reshape(-1, 1, 2)

    # image axes: heading is up (-y); an object's yaw turns it the same way
    a = -yaw_img - math.pi / 2
    if obj.kind == "star":
        ang = a + np.arange(10) * math.pi / 5
        rad = np.where(np.arange(10) % 2 == 0, r, 0.4 * r)
        poly = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=1)
        cv2.fillPoly(img, [pts(poly)], col, cv2.LINE_AA, shift)
        cv2.circle(img, (int(cx * sc), int(cy * sc)), int(0.25 * r * sc), dark, -1, cv2.LINE_AA, shift)
    elif obj.kind == "shell":
        cv2.ellipse(img, (int(cx * sc), int(cy * sc)), (int(r * sc), int(0.7 * r * sc)), math.degrees(a), 0, 360, col, -1, cv2.LINE_AA, shift)
        for k in range(-2, 3):
            e = np.array([cx + 0.9 * r * math.cos(a + 0.3 * k), cy + 0.9 * r * math.sin(a + 0.3 * k)])
            cv2.line(img, (int(cx * sc), int(cy * sc)), tuple(int(v * sc) for v in e), dark, 1, cv2.LINE_AA, shift)
    elif obj.kind == "crate":
        c, s = math.cos(a), math.sin(a)
        sq = np.array([[-r, -r], [r, -r], [r, r], [-r, r]]) * 0.85
        poly = np.stack([cx + c * sq[:, 0] - s * sq[:, 1], cy + s * sq[:, 0] + c * sq[:, 1]], axis=1)
        cv2.fillPoly(img, [pts(poly)], col, cv2.LINE_AA, shift)
        cv2.polylines(img, [pts(poly)], True, dark, 2, cv2.LINE_AA, shift)
        cv2.line(img, tuple(pts(poly[0])[0, 0]), tuple(pts(poly[2])[0, 0]), dark, 2, cv2.LINE_AA, shift)
    else:  # crab: legs that move as it walks, then the body over them
        phase = math.sin(6.0 * t_s)
        for side in (-1, 1):
            for k in range(3):
                base = a + side * math.pi / 2 + (k - 1) * 0.5 + 0.15 * phase * (1 if k % 2 else -1)
                b0 = np.array([cx + 0.35 * r * math.cos(base), cy + 0.35 * r * math.sin(base)])
                e = np.array([cx + r * math.cos(base), cy + r * math.sin(base)])
                cv2.line(img, tuple(int(v * sc) for v in b0), tuple(int(v * sc) for v in e), dark, 2, cv2.LINE_AA, shift)
        cv2.ellipse(img, (int(cx * sc), int(cy * sc)), (int(0.6 * r * sc), int(0.45 * r * sc)), math.degrees(a + math.pi / 2),
                    0, 360, col, -1, cv2.LINE_AA, shift)


def _water(img: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """Attenuation (red first), a blue-green veil and sensor noise."""
    out = img.astype(np.float32)
    out *= np.array([0.97, 0.95, 0.85], np.float32)
    out += np.array([8.0, 6.0, 0.0], np.float32)
    if rng is not None:
        out += rng.normal(0.0, 3.0, out.shape).astype(np.float32)
    return np.clip(out, 0, 255).astype(np.uint8)


@dataclass
class Unicycle:
    """A planar vehicle: speed in [0, ``max_speed_m_s``], turn rate within +-``max_turn_rad_s``.

    :meth:`step` steers toward a waypoint (turning first when it points away) or hovers
    (``None``); the pose stays inside ``bounds_m`` (x0, y0, x1, y1).
    """

    pose: Pose2D
    max_speed_m_s: float = 0.4
    max_turn_rad_s: float = 0.6
    bounds_m: tuple[float, float, float, float] = (0.0, 0.0, math.inf, math.inf)
    path_length_m: float = field(default=0.0)

    def step(self, waypoint_xy_m: np.ndarray | None, dt_s: float) -> Pose2D:
        """Advance ``dt_s`` seconds toward ``waypoint_xy_m`` (None: hover where it is)."""
        p = self.pose
        if waypoint_xy_m is None:
            return p
        dx, dy = float(waypoint_xy_m[0]) - p.x_m, float(waypoint_xy_m[1]) - p.y_m
        dist = math.hypot(dx, dy)
        if dist < 1e-6:
            return p
        err = math.remainder(math.atan2(dy, dx) - p.yaw_rad, 2 * math.pi)
        turn = max(-self.max_turn_rad_s, min(self.max_turn_rad_s, 2.0 * err))
        yaw = math.remainder(p.yaw_rad + turn * dt_s, 2 * math.pi)
        speed = min(self.max_speed_m_s, dist / dt_s) * max(0.0, math.cos(err))
        x0, y0, x1, y1 = self.bounds_m
        nx = min(x1, max(x0, p.x_m + speed * dt_s * math.cos(yaw)))
        ny = min(y1, max(y0, p.y_m + speed * dt_s * math.sin(yaw)))
        self.path_length_m += math.hypot(nx - p.x_m, ny - p.y_m)
        self.pose = Pose2D(nx, ny, yaw)
        return self.pose
