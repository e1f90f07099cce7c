"""The art of :mod:`hybridfocus.sim.reef`: seabed textures, familiar clutter and object sprites.

Multi-octave value noise, the five seabeds (albedo and a height map for relief shading), the
clutter spread over the whole world, and the novel objects' sprites (drawn shapes and cut-outs
of scikit-image's bundled photos). numpy only at import; OpenCV and scikit-image are imported
inside the functions that use them. Every function draws from the generator it is given.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["build_world", "lazy_cv2", "make_sprite", "mask_points"]

_PHOTOS = ("rocket", "hubble_deep_field", "retina", "immunohistochemistry")  # skimage.data, bundled


def lazy_cv2():
    """OpenCV, imported on first use."""
    import cv2

    return cv2


# --------------------------------------------------------------------------------------------- seabed
def _noise(rng: np.random.Generator, hw: tuple[int, int], scale_px: float, octaves: int = 4) -> np.ndarray:
    """Multi-octave value noise, (H, W) float32 with zero mean and unit standard deviation."""
    cv2 = lazy_cv2()
    h, w = hw
    out = np.zeros((h, w), np.float32)
    amp, scale = 1.0, float(scale_px)
    for _ in range(octaves):
        s = max(scale, 2.0)
        gh, gw = int(h / s) + 3, int(w / s) + 3
        grid = rng.standard_normal((gh, gw)).astype(np.float32)
        up = cv2.resize(grid, (int(gw * s), int(gh * s)), interpolation=cv2.INTER_CUBIC)
        oy, ox = rng.integers(0, int(s) + 1, size=2)
        out += amp * up[oy:oy + h, ox:ox + w]
        amp, scale = amp * 0.5, scale / 2
    out -= out.mean()
    return out / (out.std() + 1e-6)


def _blobs(rng, hw, n, r_lo, r_hi, k=7):
    """n random roundish polygons (n, k, 2) int32 with centres uniform over ``hw`` and radii (n,)."""
    h, w = hw
    c = rng.uniform([0, 0], [w, h], size=(n, 2))
    r = rng.uniform(r_lo, r_hi, n)
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False) + rng.uniform(-0.25, 0.25, (n, k))
    rad = r[:, None] * rng.uniform(0.75, 1.05, (n, k))
    local = np.stack([rad * np.cos(ang), rad * np.sin(ang) * rng.uniform(0.55, 1.0, (n, 1))], -1)
    phi = rng.uniform(0, 2 * np.pi, n)
    cs, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
    pts = np.stack([cs * local[..., 0] - sn * local[..., 1], sn * local[..., 0] + cs * local[..., 1]], -1)
    return np.round(c[:, None, :] + pts).astype(np.int32), r


def _seabed(kind: str, hw: tuple[int, int], rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Albedo (H, W, 3) float32 BGR 0..255 and height (H, W) float32 px of one seabed class."""
    cv2 = lazy_cv2()
    h, w = hw
    big, mid, fine = _noise(rng, hw, 180, 3), _noise(rng, hw, 45, 3), _noise(rng, hw, 5, 2)
    tint = rng.uniform(0.92, 1.08, 3).astype(np.float32)
    height = np.zeros(hw, np.float32)
    if kind in ("sand", "coral"):
        base = np.array([150, 180, 198], np.float32)
        th, lam = rng.uniform(0, np.pi), rng.uniform(14, 28)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        ph = (xx * math.cos(th) + yy * math.sin(th)) * (2 * np.pi / lam) + 2.2 * mid + 0.6 * big
        ripple = np.sin(ph) + 0.35 * np.sin(2 * ph)
        height += (1.6 if kind == "sand" else 0.8) * ripple * (0.75 + 0.25 * big) + 1.5 * mid
        bright = 1 + 0.07 * big + 0.05 * fine + 0.03 * ripple
    elif kind == "rubble":
        base = np.array([95, 108, 118], np.float32)
        bright = 1 + 0.06 * big + 0.08 * fine
    elif kind == "seagrass":
        base = np.array([95, 128, 132], np.float32)
        bright = 1 + 0.08 * big + 0.06 * fine
        height += 1.0 * mid
    else:  # mud
        base = np.array([82, 98, 112], np.float32)
        bright = 1 + 0.12 * big + 0.07 * mid + 0.04 * fine
        height += 1.2 * mid + 0.8 * big
    albedo = (base * tint)[None, None, :] * bright[..., None]
    albedo += np.stack([-3.0 * big, 2.0 * mid, 3.0 * big], axis=-1)  # slow drift between grey-green and brown
    if kind in ("rubble", "coral"):
        n = int(h * w / (110 if kind == "rubble" else 900))
        pts, r = _blobs(rng, hw, n, 2.5, 10.0)
        grey = rng.uniform(0.55, 1.45, n)
        brown = rng.uniform(-12, 12, n)
        for p, g, b, rr in zip(pts, grey, brown, r):
            cv2.fillConvexPoly(albedo, p, (base[0] * g - b, base[1] * g, base[2] * g + b))
            cv2.fillConvexPoly(height, p, float(0.9 * rr))
    if kind == "seagrass":
        patch = big + 0.5 * mid > -0.4
        n = int(h * w / 70)
        c = rng.uniform([0, 0], [w, h], size=(n, 2))
        c = c[patch[c[:, 1].astype(int), c[:, 0].astype(int)]]
        th0 = rng.uniform(0, 2 * np.pi)
        ang = th0 + 0.5 * rng.standard_normal((len(c), 1)) + np.cumsum(rng.normal(0, 0.25, (len(c), 4)), axis=1)
        seg = rng.uniform(4, 12, (len(c), 1))
        steps = seg[..., None] * np.stack([np.cos(ang), np.sin(ang)], -1)
        lines = np.round(c[:, None, :] + np.concatenate([np.zeros((len(c), 1, 2)), np.cumsum(steps, 1)], 1))
        lines = lines.astype(np.int32)
        shade = rng.integers(0, 6, len(c))
        thick = rng.integers(1, 3, len(c))
        for k in range(6):
            for tk in (1, 2):
                sel = (shade == k) & (thick == tk)
                colour = (50 + 8 * k, 118 + 9 * k, 78 + 10 * k)
                cv2.polylines(albedo, list(lines[sel]), False, colour, tk)
                cv2.polylines(height, list(lines[sel]), False, 2.0 + 0.4 * k, tk)
        albedo[patch] *= 0.88
    if kind == "coral":
        field = _noise(rng, hw, 60, 3) + 0.25 * fine
        heads = (field > 1.05).astype(np.uint8)
        n_lab, lab = cv2.connectedComponents(heads)
        palette = np.array([[150, 120, 225], [80, 140, 230], [160, 95, 150], [95, 175, 205], [130, 170, 120],
                            [120, 110, 200]], np.float32)
        colours = palette[rng.integers(0, len(palette), n_lab)] * rng.uniform(0.8, 1.15, (n_lab, 1))
        polyps = 0.5 + 0.5 * np.sin(fine * 3.0 + mid)
        m = heads.astype(bool)
        albedo[m] = colours[lab[m]] * (0.72 + 0.4 * polyps[m])[:, None]
        dome = cv2.GaussianBlur(heads.astype(np.float32), (0, 0), 4.0)
        height += 10.0 * dome + 1.5 * polyps * heads
    if kind == "mud":
        n = int(h * w / 7000)
        for x, y, r in zip(rng.uniform(0, w, n), rng.uniform(0, h, n), rng.uniform(2, 5, n)):
            cv2.circle(height, (int(x), int(y)), int(2.2 * r), 2.5, -1)
            cv2.circle(albedo, (int(x), int(y)), int(2.2 * r), tuple(float(v) for v in base * 1.08), -1)
            cv2.circle(height, (int(x), int(y)), int(r), -3.0, -1)
            cv2.circle(albedo, (int(x), int(y)), int(r), tuple(float(v) for v in base * 0.45), -1)
        for _ in range(max(1, int(h * w / 250_000))):
            p = rng.uniform([0, 0], [w, h]) + np.cumsum(rng.normal(0, 1, (30, 2)) * 4 + rng.normal(0, 1, 2) * 14, 0)
            cv2.polylines(albedo, [np.round(p).astype(np.int32)], False, tuple(float(v) for v in base * 0.8),
                          int(rng.integers(3, 7)))
    return albedo, height


def _draw_clutter(albedo: np.ndarray, height: np.ndarray, rng: np.random.Generator, n: int) -> None:
    """Familiar clutter drawn in place: shells, stones, sea urchins, sea cucumbers, weed tufts."""
    cv2 = lazy_cv2()
    h, w = height.shape
    kinds = rng.choice(5, size=n, p=[0.3, 0.25, 0.15, 0.15, 0.15])
    for k in kinds:
        x, y, a = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(0, 360)
        c, j = (int(x), int(y)), rng.uniform(0.85, 1.15)
        if k == 0:  # shell: a ribbed fan
            r = rng.uniform(6, 14)
            col = (200 * j, 222 * j, 235 * j)
            cv2.ellipse(albedo, c, (int(r), int(0.85 * r)), a, 180, 360, col, -1)
            cv2.ellipse(height, c, (int(r), int(0.85 * r)), a, 180, 360, 4.0, -1)
            for b in np.linspace(190, 350, 6):
                e = np.deg2rad(a + b)
                tip = (int(x + 0.95 * r * math.cos(e)), int(y + 0.8 * r * math.sin(e)))
                cv2.line(albedo, c, tip, (150 * j, 170 * j, 185 * j), 1)
        elif k == 1:  # stone
            p, _ = _blobs(rng, (1, 1), 1, 9, 24, k=9)
            p = p[0] + np.array(c, np.int32)
            g = rng.uniform(100, 175)
            cv2.fillConvexPoly(albedo, p, (g, g * rng.uniform(0.95, 1.08), g * rng.uniform(0.95, 1.15)))
            cv2.fillConvexPoly(height, p, 9.0)
        elif k == 2:  # sea urchin: spines around a dark test
            r = rng.uniform(4, 9)
            for b in np.linspace(0, 2 * np.pi, 20, endpoint=False) + rng.uniform(0, 1):
                tip = (int(x + 2.1 * r * math.cos(b)), int(y + 2.1 * r * math.sin(b)))
                cv2.line(albedo, c, tip, (45 * j, 25 * j, 40 * j), 1)
                cv2.line(height, c, tip, 3.0, 1)
            cv2.circle(albedo, c, int(r), (70 * j, 35 * j, 65 * j), -1)
            cv2.circle(height, c, int(r), 6.0, -1)
        elif k == 3:  # sea cucumber: an elongated dark body with light warts
            ln = rng.uniform(12, 30)
            cv2.ellipse(albedo, c, (int(ln), int(0.3 * ln)), a, 0, 360, (40 * j, 60 * j, 92 * j), -1)
            cv2.ellipse(height, c, (int(ln), int(0.3 * ln)), a, 0, 360, 5.0, -1)
            e = np.deg2rad(a)
            for tt in rng.uniform(-0.8, 0.8, 6):
                q = (int(x + tt * ln * math.cos(e)), int(y + tt * ln * math.sin(e)))
                cv2.circle(albedo, q, 1, (120, 150, 170), -1)
        else:  # weed tuft
            col = (40 * j, 92 * j, 105 * j)
            for b in rng.uniform(0, 2 * np.pi, 9):
                ln = rng.uniform(8, 24)
                tip = (int(x + ln * math.cos(b)), int(y + ln * math.sin(b)))
                cv2.line(albedo, c, tip, col, int(rng.integers(1, 3)))
                cv2.line(height, c, tip, 2.0, 1)


def build_world(seabed: str, clutter: float, image_wh: tuple[int, int], hw: tuple[int, int],
                rng_seabed: np.random.Generator, rng_clutter: np.random.Generator) -> np.ndarray:
    """The seabed mosaic (``hw`` = (H, W) px) of kind ``seabed`` with ``clutter`` items per view of
    ``image_wh`` and relief shading, (H, W, 3) uint8 BGR; the seabed and the clutter (with the
    light's direction) each draw from their own generator."""
    cv2 = lazy_cv2()
    albedo, height = _seabed(seabed, hw, rng_seabed)
    rng = rng_clutter
    view = image_wh[0] * image_wh[1]
    _draw_clutter(albedo, height, rng, int(rng.poisson(clutter * hw[0] * hw[1] / view)))
    height = cv2.GaussianBlur(height, (0, 0), 1.5)
    gx = cv2.Sobel(height, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(height, cv2.CV_32F, 0, 1, ksize=3) / 8
    la = rng.uniform(0, 2 * np.pi)
    shade = np.clip(1.0 - 0.25 * (gx * math.cos(la) + gy * math.sin(la)), 0.5, 1.5)
    world = cv2.GaussianBlur(albedo * shade[..., None], (0, 0), 0.7)
    return np.clip(world + 0.5, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------- objects
@functools.lru_cache(maxsize=None)
def _photo(name: str) -> np.ndarray:
    import skimage.data

    img = np.asarray(getattr(skimage.data, name)())
    img = np.repeat(img[..., None], 3, axis=2) if img.ndim == 2 else img[..., :3]
    out = np.ascontiguousarray(img[..., ::-1]).astype(np.float32)
    out.flags.writeable = False
    return out


def _photo_patch(rng, wh) -> np.ndarray:
    cv2 = lazy_cv2()
    img = _photo(_PHOTOS[int(rng.integers(len(_PHOTOS)))])
    ph, pw = img.shape[:2]
    cw, ch = int(pw * rng.uniform(0.3, 0.6)), int(ph * rng.uniform(0.3, 0.6))
    x0, y0 = int(rng.integers(0, pw - cw)), int(rng.integers(0, ph - ch))
    return cv2.resize(img[y0:y0 + ch, x0:x0 + cw], wh, interpolation=cv2.INTER_AREA)


def make_sprite(kind: str, size_px: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Object sprite, colour (h, w, 3) float32 BGR and alpha (h, w) float32 0..1, longest side ``size_px``.

    Drawn supersampled in unit coordinates (x along the object 0..1, y across), heading +x.
    """
    cv2 = lazy_cv2()
    ss = int(max(4, math.ceil(160 / size_px)))
    L = size_px * ss
    pad = int(0.1 * L) + 4
    n = int(L + 2 * pad)
    col = np.zeros((n, n, 3), np.float32)
    alpha = np.zeros((n, n), np.float32)
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    U, V = (xx - pad) / L, (yy - n / 2) / L

    def P(pts):
        return np.round(np.asarray(pts, float) * L + [pad, n / 2]).astype(np.int32)

    def pt(x, y):
        return tuple(int(v) for v in P([(x, y)])[0])

    def fill(pts, c, a=1.0):
        cv2.fillPoly(col, [P(pts)], tuple(float(v) for v in c))
        cv2.fillPoly(alpha, [P(pts)], float(a))

    def ell(cx, cy, ax, ay, c, img=None, val=None):
        args = (pt(cx, cy), (max(1, int(ax * L)), max(1, int(ay * L))), 0, 0, 360)
        cv2.ellipse(col if img is None else img, *args, tuple(float(v) for v in c) if val is None else val, -1)

    if kind == "fish":
        body = np.array([[40, 120, 230], [40, 195, 225], [200, 170, 140], [95, 110, 130], [60, 60, 200],
                         [190, 125, 50]], np.float32)[rng.integers(6)] * rng.uniform(0.85, 1.1)
        fill([(0.27, 0), (0.0, -0.21), (0.07, 0), (0.0, 0.21)], body * 0.75)
        fill([(0.45, -0.2), (0.56, -0.27), (0.7, -0.21)], body * 0.7)
        bm = np.zeros((n, n), np.float32)
        ell(0.595, 0, 0.405, 0.235, body)
        ell(0.595, 0, 0.405, 0.235, None, img=alpha, val=1.0)
        ell(0.595, 0, 0.405, 0.235, None, img=bm, val=1.0)
        inside = bm > 0
        style = int(rng.integers(3))
        if style == 0:  # dark bands
            for xs in np.linspace(0.36, 0.8, int(rng.integers(3, 6))):
                col[inside & (np.abs(U - xs) < 0.035)] *= 0.4
        elif style == 1:  # spots
            for _ in range(int(rng.integers(8, 18))):
                ell(rng.uniform(0.3, 0.85), rng.uniform(-0.15, 0.15), 0.03, 0.03, body * rng.choice([0.35, 1.6]))
        col[inside & (np.abs(V - 0.03) < 0.008) & (U < 0.85)] *= 1.4  # lateral line
        col[inside] *= np.clip(1.0 + 1.1 * V[inside], 0.7, 1.3)[:, None]  # dark back, light belly
        ell(0.87, -0.05, 0.045, 0.045, (220, 225, 225))
        ell(0.87, -0.05, 0.028, 0.028, (20, 20, 20))
    elif kind == "starfish":
        c = np.array([[60, 110, 225], [60, 60, 190], [150, 80, 140], [170, 120, 60], [90, 160, 210]],
                     np.float32)[rng.integers(5)] * rng.uniform(0.85, 1.1)
        th = np.linspace(0, 2 * np.pi, 400, endpoint=False)
        r = 0.5 * (0.3 + 0.7 * ((1 + np.cos(5 * th)) / 2) ** 1.5)
        fill(np.stack([0.5 + r * np.cos(th), r * np.sin(th)], 1), c)
        rr = np.hypot(U - 0.5, V)
        col[alpha > 0] *= np.clip(1.1 - 0.6 * rr[alpha > 0], 0.7, 1.1)[:, None]
        for arm in range(5):
            a = 2 * np.pi * arm / 5
            for d in np.linspace(0.08, 0.4, 7):
                ell(0.5 + d * math.cos(a), d * math.sin(a), 0.022 * (1.1 - d), 0.022 * (1.1 - d), c * 1.45 + 30)
        ell(0.5, 0, 0.07, 0.07, c * 0.75)
    elif kind == "knife":
        grip = np.array([[30, 30, 30], [40, 190, 230], [30, 110, 230], [150, 80, 30]], np.float32)[rng.integers(4)]
        fill([(0.02, -0.055), (0.4, -0.055), (0.4, 0.055), (0.02, 0.055)], grip)
        ell(0.03, 0, 0.03, 0.055, grip)
        ell(0.03, 0, 0.03, 0.055, None, img=alpha, val=1.0)
        for xs in np.linspace(0.06, 0.36, 8):
            col[(np.abs(U - xs) < 0.008) & (alpha > 0)] *= 0.6 if grip.mean() > 60 else 2.5
        fill([(0.4, -0.08), (0.43, -0.08), (0.43, 0.08), (0.4, 0.08)], (110, 110, 105))
        fill([(0.43, -0.05), (0.86, -0.05), (1.0, 0.03), (0.43, 0.05)], (175, 175, 168))
        cv2.line(col, pt(0.45, -0.03), pt(0.85, -0.03), (235, 235, 235), max(1, int(L / 100)))
    elif kind == "bottle":
        glass = np.array([[50, 110, 40], [25, 60, 100], [170, 165, 150], [140, 80, 20]], np.float32)[rng.integers(4)]
        ga = 0.88
        fill([(0.05, -0.15), (0.64, -0.15), (0.76, -0.055), (0.96, -0.055), (0.96, -0.065), (1.0, -0.065),
              (1.0, 0.065), (0.96, 0.065), (0.96, 0.055), (0.76, 0.055), (0.64, 0.15), (0.05, 0.15)], glass, ga)
        ell(0.05, 0, 0.05, 0.15, glass)
        ell(0.05, 0, 0.05, 0.15, None, img=alpha, val=ga)
        inside = alpha > 0
        col[inside] *= np.clip(0.65 + 0.5 * np.cos(np.clip(V[inside] / 0.15, -1, 1) * np.pi / 2), 0.5, 1.2)[:, None]
        (x0, y0), (x1, y1) = P([(0.15, -0.15), (0.5, 0.15)])
        col[y0:y1, x0:x1] = _photo_patch(rng, (x1 - x0, y1 - y0)) * np.clip(
            0.7 + 0.4 * np.cos(V[y0:y1, x0:x1] / 0.15 * np.pi / 2), 0.6, 1.1)[..., None]
        alpha[y0:y1, x0:x1] = np.where(alpha[y0:y1, x0:x1] > 0, 1.0, 0.0)
        hl = inside & (np.abs(V + 0.085) < 0.014) & (U > 0.08) & (U < 0.93)
        col[hl] = 0.45 * col[hl] + 0.55 * 250
    else:  # litter: an irregular cut-out of a photo print, with folds
        th = np.sort(rng.uniform(0, 2 * np.pi, 11))
        r = 0.5 * rng.uniform(0.7, 1.0, 11)
        fill(np.stack([0.5 + r * np.cos(th), 0.65 * r * np.sin(th)], 1), (0, 0, 0))
        col[:] = _photo_patch(rng, (n, n))
        for _ in range(3):
            a, b = rng.uniform([0, -0.35], [1, 0.35], (2, 2))
            cv2.line(col, pt(*a), pt(*b), (40, 40, 40), max(1, int(L / 80)))
        col *= 0.85
    col *= (1 + 0.07 * _noise(rng, (n, n), L / 6, 3))[..., None]  # mottling: no object is a flat cartoon
    ys, xs = np.nonzero(alpha > 0)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    sc = size_px / max(y1 - y0, x1 - x0)
    out_wh = (max(1, round((x1 - x0) * sc)), max(1, round((y1 - y0) * sc)))
    rgba = np.dstack([np.clip(col, 0, 255) * alpha[..., None], alpha])[y0:y1, x0:x1]
    rgba = cv2.resize(rgba, out_wh, interpolation=cv2.INTER_AREA)
    rgba = np.pad(rgba, ((2, 2), (2, 2), (0, 0)))
    a = rgba[..., 3]
    colour = np.where(a[..., None] > 1e-4, rgba[..., :3] / np.maximum(a, 1e-4)[..., None], 0)
    return colour.astype(np.float32), a.astype(np.float32)


def mask_points(alpha: np.ndarray, k: int = 128) -> np.ndarray:
    """Up to k boundary points of alpha > 0.5, (k, 2) float (x, y) about the sprite centre."""
    cv2 = lazy_cv2()
    contours, _ = cv2.findContours((alpha > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.float64)
    pts = pts[np.unique(np.linspace(0, len(pts) - 1, min(k, len(pts))).astype(int))]
    return pts - [(alpha.shape[1] - 1) / 2, (alpha.shape[0] - 1) / 2]
