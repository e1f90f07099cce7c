"""Ray-cast rendering and LiDAR ray casting for the simulated TurtleBot3 world (L1, numpy + numba).

The world is 2.5D: vertical cylinders (the pillars and the COCO-class objects, whose
footprints are circles) and vertical wall segments standing on a flat floor. A pinhole
camera with zero pitch renders it column by column: every column's ray is intersected
with every circle and wall; each pixel shows the nearest surface whose height at that
distance covers the pixel's elevation, else the checkered floor or the sky. Cylinders
are flat-shaded (Lambert + ambient); textured objects show their photo facing the
camera (billboard mapping across the silhouette), so a real detector can recognise them.

Texture photos come from ``skimage.data`` (imported lazily, only when rendering).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cast_rays", "render_view", "load_textures", "TEXTURE_SOURCES", "TEXTURE_SIZE_PX"]

# name -> (skimage.data function, crop (r0, r1, c0, c1) as fractions or None)
TEXTURE_SOURCES = {
    "astronaut": ("astronaut", None),
    "chelsea": ("chelsea", None),
    "coffee": ("coffee", None),
    "motorcycle": ("stereo_motorcycle", None),
    # a stained tissue slide: a pattern and colours no COCO class has (the "new object" of sim room)
    "stained": ("immunohistochemistry", None),
}
TEXTURE_SIZE_PX = 256



@njit(cache=True)
def _ray_circle(ox, oy, dx, dy, cx, cy, r):  # pragma: no cover - compiled
    """Distance along a unit ray to a circle's entry point (inf when missed or behind)."""
    fx = ox - cx
    fy = oy - cy
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    if disc < 0:
        return np.inf
    sq = math.sqrt(disc)
    t = -b - sq
    if t > 1e-9:
        return t
    t = -b + sq  # origin inside the circle
    if t > 1e-9 and c < 0:
        return 1e-9
    return np.inf


@njit(cache=True)
def _ray_segment(ox, oy, dx, dy, x0, y0, x1, y1):  # pragma: no cover - compiled
    """Distance along a unit ray to a segment and the position along it in [0, 1] (inf, 0 if missed)."""
    ex = x1 - x0
    ey = y1 - y0
    den = dx * ey - dy * ex
    if abs(den) < 1e-12:
        return np.inf, 0.0
    wx = x0 - ox
    wy = y0 - oy
    t = (wx * ey - wy * ex) / den
    s = (wx * dy - wy * dx) / den
    if t > 1e-9 and -1e-9 <= s <= 1.0 + 1e-9:
        return t, s
    return np.inf, 0.0


@njit(cache=True)
def cast_rays(ox, oy, angles, circles, walls):  # pragma: no cover - compiled
    """Nearest hit distance and id along rays from (ox, oy).

    Parameters
    ----------
    ox, oy : float
        Ray origin, map frame.
    angles : ndarray, shape (n,), float64
        Ray directions, map frame.
    circles : ndarray, shape (k, 3), float64
        (x, y, radius) of the cylinders.
    walls : ndarray, shape (m, 4), float64
        Segments (x0, y0, x1, y1).

    Returns
    -------
    dist : ndarray, shape (n,), float64
        inf when nothing is hit.
    hit_id : ndarray, shape (n,), int32
        Index of the circle hit, ``k + j`` for wall j, -1 for none.
    """
    n = angles.shape[0]
    dist = np.full(n, np.inf)
    hit_id = np.full(n, -1, np.int32)
    for i in range(n):
        dx = math.cos(angles[i])
        dy = math.sin(angles[i])
        for k in range(circles.shape[0]):
            t = _ray_circle(ox, oy, dx, dy, circles[k, 0], circles[k, 1], circles[k, 2])
            if t < dist[i]:
                dist[i] = t
                hit_id[i] = k
        for j in range(walls.shape[0]):
            t, _ = _ray_segment(ox, oy, dx, dy, walls[j, 0], walls[j, 1], walls[j, 2], walls[j, 3])
            if t < dist[i]:
                dist[i] = t
                hit_id[i] = circles.shape[0] + j
    return dist, hit_id


@njit(cache=True)
def _render(
    cam_x, cam_y, cam_z, cam_yaw, fx, fy, cx, cy, width, height,
    circles, heights, colours, tex_ids, textures, walls, wall_height, wall_colour, wall_tex, tile_m,
):  # pragma: no cover - compiled
    n_obj = circles.shape[0]
    n_wall = walls.shape[0]
    img = np.empty((height, width, 3), np.uint8)
    ids = np.full((height, width), -1, np.int16)
    solo = np.zeros(n_obj, np.int64)
    col_t = np.empty(n_obj + n_wall)
    col_u = np.empty(n_obj + n_wall)
    col_shade = np.empty(n_obj + n_wall)
    th = textures.shape[1]
    tw = textures.shape[2]
    wth = wall_tex.shape[0]
    wtw = wall_tex.shape[1]
    lx, ly = 0.6, 0.8
    for u in range(width):
        a = math.atan2(cx - (u + 0.5), fx)
        cos_a = math.cos(a)
        ang = cam_yaw + a
        dx = math.cos(ang)
        dy = math.sin(ang)
        for k in range(n_obj):
            t = _ray_circle(cam_x, cam_y, dx, dy, circles[k, 0], circles[k, 1], circles[k, 2])
            col_t[k] = t
            if t < np.inf:
                r = circles[k, 2]
                # signed perpendicular offset of the centre from the ray -> billboard coordinate
                crs = dx * (circles[k, 1] - cam_y) - dy * (circles[k, 0] - cam_x)
                col_u[k] = min(max(0.5 + crs / (2.0 * r), 0.0), 0.999999)
                hx = cam_x + t * dx - circles[k, 0]
                hy = cam_y + t * dy - circles[k, 1]
                col_shade[k] = max(0.0, (hx * lx + hy * ly) / r)
        for j in range(n_wall):
            t, s = _ray_segment(cam_x, cam_y, dx, dy, walls[j, 0], walls[j, 1], walls[j, 2], walls[j, 3])
            col_t[n_obj + j] = t
            seg_len = math.hypot(walls[j, 2] - walls[j, 0], walls[j, 3] - walls[j, 1])
            col_u[n_obj + j] = s * seg_len
            nx = -(walls[j, 3] - walls[j, 1]) / seg_len
            ny = (walls[j, 2] - walls[j, 0]) / seg_len
            col_shade[n_obj + j] = abs(nx * lx + ny * ly)
        for v in range(height):
            e = (cy - (v + 0.5)) / fy  # elevation slope: z = cam_z + e * depth
            best = -1
            best_t = np.inf
            best_z = 0.0
            for k in range(n_obj + n_wall):
                t = col_t[k]
                if t == np.inf:
                    continue
                z = cam_z + e * t * cos_a
                h = heights[k] if k < n_obj else wall_height
                if 0.0 <= z <= h:
                    if k < n_obj:
                        solo[k] += 1
                    if t < best_t:
                        best_t = t
                        best = k
                        best_z = z
            if best >= 0 and best < n_obj:
                ids[v, u] = best
                shade = 0.45 + 0.55 * col_shade[best]
                if tex_ids[best] >= 0:
                    ti = int(col_u[best] * tw)
                    tv = int((1.0 - best_z / heights[best]) * (th - 1) + 0.5)
                    shade = 0.85 + 0.15 * col_shade[best]
                    for ch in range(3):
                        img[v, u, ch] = min(255.0, textures[tex_ids[best], tv, ti, ch] * shade)
                else:
                    for ch in range(3):
                        img[v, u, ch] = min(255.0, colours[best, ch] * shade)
            elif best >= 0:
                wu = int((col_u[best] / (wall_height * 2.0)) * wtw) % wtw
                wv = int((1.0 - best_z / wall_height) * (wth - 1))
                g = 0.55 + 0.45 * wall_tex[wv, wu] / 255.0
                shade = (0.6 + 0.4 * col_shade[best]) * g
                for ch in range(3):
                    img[v, u, ch] = min(255.0, wall_colour[ch] * shade)
            elif e < 0:
                tf = cam_z / (-e * cos_a)
                px = cam_x + tf * dx
                py = cam_y + tf * dy
                checker = (int(math.floor(px / tile_m)) + int(math.floor(py / tile_m))) % 2
                base = 150.0 if checker == 0 else 110.0
                fade = 1.0 / (1.0 + 0.08 * tf)
                val = base * (0.6 + 0.4 * fade)
                img[v, u, 0] = val * 0.9
                img[v, u, 1] = val * 1.0
                img[v, u, 2] = val * 1.05
            else:
                g = 200.0 + 40.0 * min(1.0, e)
                img[v, u, 0] = min(255.0, g + 15)
                img[v, u, 1] = min(255.0, g)
                img[v, u, 2] = min(255.0, g - 10)
    return img, ids, solo


def load_textures(names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Texture photos for the given names and a grey wall texture.

    Parameters
    ----------
    names : list of str
        Keys of :data:`TEXTURE_SOURCES`.

    Returns
    -------
    textures : ndarray, shape (len(names) or 1, 256, 256, 3), uint8, BGR
    wall : ndarray, shape (256, 256), uint8
    """
    import cv2  # lazy: rendering only
    import skimage.data as skd

    out = []
    for name in names:
        if name not in TEXTURE_SOURCES:
            raise ValueError(f"unknown texture {name!r}; known: {sorted(TEXTURE_SOURCES)}")
        fn, _ = TEXTURE_SOURCES[name]
        rgb = getattr(skd, fn)()
        if isinstance(rgb, tuple):
            rgb = rgb[0]
        rgb = np.asarray(rgb)
        if rgb.ndim == 2:
            rgb = np.repeat(rgb[..., None], 3, axis=2)
        bgr = np.ascontiguousarray(rgb[..., :3][..., ::-1])
        out.append(cv2.resize(bgr, (TEXTURE_SIZE_PX, TEXTURE_SIZE_PX), interpolation=cv2.INTER_AREA))
    if not out:
        out.append(np.zeros((TEXTURE_SIZE_PX, TEXTURE_SIZE_PX, 3), np.uint8))
    wall = cv2.resize(np.asarray(skd.brick(), np.uint8), (TEXTURE_SIZE_PX, TEXTURE_SIZE_PX), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(np.stack(out)), np.ascontiguousarray(wall)


def render_view(
    cam_xyz_yaw: tuple[float, float, float, float],
    fx_px: float,
    fy_px: float,
    cx_px: float,
    cy_px: float,
    width_px: int,
    height_px: int,
    circles: np.ndarray,
    heights_m: np.ndarray,
    colours_bgr: np.ndarray,
    tex_ids: np.ndarray,
    textures: np.ndarray,
    walls: np.ndarray,
    wall_height_m: float,
    wall_colour_bgr: np.ndarray,
    wall_texture: np.ndarray,
    tile_m: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render one view.

    Returns
    -------
    image : ndarray, shape (H, W, 3), uint8, BGR
    ids : ndarray, shape (H, W), int16
        Index of the object (circle) seen at each pixel, -1 for walls, floor and sky.
    solo_px : ndarray, shape (k,), int64
        Pixels each object would cover without occlusion (inside the image).
    """
    x, y, z, yaw = (float(v) for v in cam_xyz_yaw)
    return _render(
        x, y, z, yaw, float(fx_px), float(fy_px), float(cx_px), float(cy_px), int(width_px), int(height_px),
        np.ascontiguousarray(circles, np.float64), np.ascontiguousarray(heights_m, np.float64),
        np.ascontiguousarray(colours_bgr, np.float64), np.ascontiguousarray(tex_ids, np.int64),
        textures, np.ascontiguousarray(walls, np.float64), float(wall_height_m),
        np.ascontiguousarray(wall_colour_bgr, np.float64), wall_texture, float(tile_m),
    )
