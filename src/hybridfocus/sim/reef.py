"""A second synthetic underwater survey: a downward camera drifting over a procedural reef.

Renders H×W×3 uint8 BGR frames of a camera that translates over a seabed mosaic built once per
survey (paths ``straight``, ``curved``, ``lawnmower`` with a U-turn, ``varying`` speed; the image
yaws by at most a few degrees).  Seabeds: ``sand`` (sinusoidal ripples warped by noise),
``rubble`` (thousands of small stones), ``seagrass`` (stroke meadows), ``coral`` (coloured heads
on sand), ``mud`` (mottled, with burrows and tracks), all from multi-octave value noise written
here, with relief shading from a height map.  Familiar clutter (shells, stones, urchins, sea
cucumbers, weed tufts) is spread over the whole world, so it is in view from the first frame:
salient, but not new.  One novel object may be added: ``fish``, ``starfish``, a diver's ``knife``,
a ``bottle`` with a photo label, or ``litter`` (a cut-out of a scikit-image photo); it
``appear``\\ s at the onset, ``enter``\\ s the view from outside, or lies ``static`` ahead on the
path.  Every frame carries the exact mask of the novel object (the pixels it changes: it covers at
least a quarter of each).  Water: a camera-mounted lamp lighting an off-centre spot (red fades faster
away from it), a blue-green cast, a flat backscatter veil, drifting marine snow, exposure flicker
and sensor noise.

Written independently of :mod:`hybridfocus.sim.underwater` (nothing is shared or copied), so that
a novelty detector is not tuned on one generator only.  numpy only at import; OpenCV and
scikit-image are imported inside the functions that use them.
"""

from __future__ import annotations

import functools
import logging
import math
import numbers
from dataclasses import dataclass, replace
from typing import Iterator, NamedTuple

import numpy as np

__all__ = ["REEF_ENTRIES", "REEF_OBJECTS", "REEF_PATHS", "REEF_SEABEDS", "ReefConfig", "ReefFrame", "ReefSurvey",
           "make_reef_survey"]

logger = logging.getLogger(__name__)

REEF_SEABEDS = ("sand", "rubble", "seagrass", "coral", "mud")
REEF_OBJECTS = ("fish", "starfish", "knife", "bottle", "litter")
REEF_ENTRIES = ("enter", "appear", "static")
REEF_PATHS = ("straight", "curved", "lawnmower", "varying")
_PHOTOS = ("rocket", "hubble_deep_field", "retina", "immunohistochemistry")  # skimage.data, bundled
_S_PATH, _S_WORLD, _S_CLUTTER, _S_OBJECT, _S_WATER, _S_NOISE, _S_SNOW = range(1, 8)  # RNG streams
_MAX_WORLD_PX = 40_000_000
_ALPHA_MIN = 0.25  # warped object coverage below this is dropped; the mask is coverage >= this


def _cv2():
    import cv2

    return cv2


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, stream])


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(float(v))


@dataclass(frozen=True)
class ReefConfig:
    """Settings of one reef survey (validated on construction).

    Parameters
    ----------
    image_wh : (int, int)
        Frame width and height in pixels (64..4096 each).
    n_frames, onset : int
        Sequence length and the first frame at which the novel object is present (0 <= onset < n_frames).
    fps : float
        Frame rate; frame ``i`` is stamped ``round(i * 1e9 / fps)`` ns.
    seabed, obj, entry, path : str
        One of `REEF_SEABEDS`, `REEF_OBJECTS`, `REEF_ENTRIES`, `REEF_PATHS`.
    with_object : bool
        False renders the control: the same frames without the object (masks all False).
    camouflage : bool
        Recolour the object to the mean Lab colour of the seabed under and around it, keeping only its own
        lightness pattern (scaled to the seabed's lightness spread, at least half of it).
    object_size_px : float
        The object's longest side in pixels (8 .. 0.75 * min(image_wh); 20..200 at 640×480).
    speed_px : float
        Mean camera speed over the seabed, pixels per frame (0 .. min(image_wh) / 4).
    seed : int
        Seed of every random choice (non-negative).
    clutter : float
        Mean number of familiar clutter items per view-sized area of seabed (0..200).
    object_speed_px : float
        ``entry="enter"`` only: the object's speed across the view, image pixels per frame (> 0); in the
        world it moves with the camera's velocity plus this.
    max_rotation_deg : float
        Largest image yaw away from the first frame, degrees (0..3).
    noise_sigma : float
        Sensor noise standard deviation, grey levels (0..30).
    particles : int
        Number of marine-snow specks in view (0..500).
    """

    image_wh: tuple[int, int] = (640, 480)
    n_frames: int = 90
    onset: int = 30
    fps: float = 10.0
    seabed: str = "sand"
    obj: str = "fish"
    with_object: bool = True
    camouflage: bool = False
    entry: str = "enter"
    object_size_px: float = 100
    path: str = "straight"
    speed_px: float = 4.0
    seed: int = 0
    clutter: float = 10.0
    object_speed_px: float = 3.0
    max_rotation_deg: float = 2.0
    noise_sigma: float = 2.5
    particles: int = 25

    def __post_init__(self) -> None:
        wh = self.image_wh
        if not (isinstance(wh, (tuple, list)) and len(wh) == 2 and all(_is_int(v) for v in wh)):
            raise ValueError(f"image_wh must be a (width, height) pair of ints, got {wh!r}")
        if not all(64 <= v <= 4096 for v in wh):
            raise ValueError(f"image_wh entries must be in 64..4096 pixels, got {tuple(wh)}")
        object.__setattr__(self, "image_wh", (int(wh[0]), int(wh[1])))
        for name, lo, hi in (("n_frames", 1, 1_000_000), ("seed", 0, 2**63 - 1), ("particles", 0, 500)):
            v = getattr(self, name)
            if not _is_int(v) or not lo <= v <= hi:
                raise ValueError(f"{name} must be an int in {lo}..{hi}, got {v!r}")
        if not _is_int(self.onset) or not 0 <= self.onset < self.n_frames:
            raise ValueError(f"onset must be an int with 0 <= onset < n_frames={self.n_frames}, got {self.onset!r}")
        small = min(self.image_wh)
        for name, lo, hi in (("fps", 0.0, 1e4), ("object_size_px", 8.0, 0.75 * small), ("speed_px", 0.0, small / 4),
                             ("clutter", 0.0, 200.0), ("object_speed_px", 0.0, small / 4),
                             ("max_rotation_deg", 0.0, 3.0), ("noise_sigma", 0.0, 30.0)):
            v = getattr(self, name)
            if not _is_real(v) or not lo <= float(v) <= hi or (name in ("fps", "object_speed_px") and v <= 0):
                bounds = f"({lo}, {hi}]" if name in ("fps", "object_speed_px") else f"[{lo}, {hi}]"
                raise ValueError(f"{name} must be a finite number in {bounds}, got {v!r}")
        for name, names in (("seabed", REEF_SEABEDS), ("obj", REEF_OBJECTS), ("entry", REEF_ENTRIES),
                            ("path", REEF_PATHS)):
            if getattr(self, name) not in names:
                raise ValueError(f"{name} must be one of {names}, got {getattr(self, name)!r}")
        for name in ("with_object", "camouflage"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")


class ReefFrame(NamedTuple):
    """One rendered frame.

    Attributes
    ----------
    index : int
    stamp_ns : int
        ``round(index * 1e9 / fps)``.
    image : np.ndarray
        (H, W, 3) uint8 BGR.
    mask : np.ndarray
        (H, W) bool, the novel object's pixels (coverage >= 0.25: exactly the pixels it changes); all False
        when it is absent, out of view, or in a control sequence.
    """

    index: int
    stamp_ns: int
    image: np.ndarray
    mask: np.ndarray


# --------------------------------------------------------------------------------------------- geometry
def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _camera_track(cfg: ReefConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera centres (n, 2) px from the start, image yaw (n,) rad and travel heading (n,) rad."""
    rng = _rng(cfg.seed, _S_PATH)
    th0, sign, turn = rng.uniform(0, 2 * np.pi), rng.choice([-1.0, 1.0]), rng.uniform(np.pi / 3, 2 * np.pi / 3)
    p_speed, p_wander, p_sway, p_yaw = rng.uniform([30, 40, 25, 40], [50, 80, 45, 90])
    ph = rng.uniform(0, 2 * np.pi, 3)
    sway_px = rng.uniform(1.0, 3.0)
    n = cfg.n_frames
    t = np.arange(n, dtype=np.float64)
    v = np.full(n, float(cfg.speed_px))
    if cfg.path == "varying":
        v *= 1.0 + 0.7 * np.sin(2 * np.pi * t / p_speed + ph[0])
    s = np.concatenate([[0.0], np.cumsum(v)[:-1]])
    frac = s / max(s[-1], 1e-9)
    if cfg.path == "curved":
        heading = th0 + sign * turn * frac
    elif cfg.path == "lawnmower":  # leg, U-turn over the middle third, leg back
        heading = th0 + sign * np.pi * np.clip(3 * frac - 1, 0, 1)
    else:
        heading = th0 + 0.04 * np.sin(2 * np.pi * t / p_wander)
    u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    xy = np.concatenate([[[0.0, 0.0]], np.cumsum(v[:-1, None] * u[:-1], axis=0)])
    xy += (sway_px * np.sin(2 * np.pi * t / p_sway + ph[1]))[:, None] * np.stack([-u[:, 1], u[:, 0]], axis=1)
    amp = np.deg2rad(cfg.max_rotation_deg) / 2
    yaw = amp * (np.sin(2 * np.pi * t / p_yaw + ph[2]) - np.sin(ph[2]))
    return xy, yaw, heading


# --------------------------------------------------------------------------------------------- seabed
def _noise(rng: np.random.Generator, hw: tuple[int, int], scale_px: float, octaves: int = 4) -> np.ndarray:
    """Multi-octave value noise, (H, W) float32 with zero mean and unit standard deviation."""
    cv2 = _cv2()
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
    cv2 = _cv2()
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
    cv2 = _cv2()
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


def _build_world(cfg: ReefConfig, hw: tuple[int, int]) -> np.ndarray:
    """The seabed mosaic with clutter and relief shading, (H, W, 3) uint8 BGR."""
    cv2 = _cv2()
    albedo, height = _seabed(cfg.seabed, hw, _rng(cfg.seed, _S_WORLD))
    rng = _rng(cfg.seed, _S_CLUTTER)
    view = cfg.image_wh[0] * cfg.image_wh[1]
    _draw_clutter(albedo, height, rng, int(rng.poisson(cfg.clutter * hw[0] * hw[1] / view)))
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
    cv2 = _cv2()
    img = _photo(_PHOTOS[int(rng.integers(len(_PHOTOS)))])
    ph, pw = img.shape[:2]
    cw, ch = int(pw * rng.uniform(0.3, 0.6)), int(ph * rng.uniform(0.3, 0.6))
    x0, y0 = int(rng.integers(0, pw - cw)), int(rng.integers(0, ph - ch))
    return cv2.resize(img[y0:y0 + ch, x0:x0 + cw], wh, interpolation=cv2.INTER_AREA)


def _make_sprite(kind: str, size_px: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Object sprite, colour (h, w, 3) float32 BGR and alpha (h, w) float32 0..1, longest side ``size_px``.

    Drawn supersampled in unit coordinates (x along the object 0..1, y across), heading +x.
    """
    cv2 = _cv2()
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


def _mask_points(alpha: np.ndarray, k: int = 128) -> np.ndarray:
    """Up to k boundary points of alpha > 0.5, (k, 2) float (x, y) about the sprite centre."""
    cv2 = _cv2()
    contours, _ = cv2.findContours((alpha > 0.5).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    pts = np.concatenate([c.reshape(-1, 2) for c in contours]).astype(np.float64)
    pts = pts[np.unique(np.linspace(0, len(pts) - 1, min(k, len(pts))).astype(int))]
    return pts - [(alpha.shape[1] - 1) / 2, (alpha.shape[0] - 1) / 2]


# --------------------------------------------------------------------------------------------- survey
class ReefSurvey:
    """A rendered reef survey: frames, exact object masks and the camera's ground-truth motion.

    The seabed mosaic, object sprite, placement and lamp pattern are built once here (about 0.1-0.5 s at
    640×480); `frame` then crops the mosaic with one affine warp, composites the object, lights the view and
    adds fresh noise (about 5 ms at 640×480).

    Parameters
    ----------
    config : ReefConfig, optional
        Settings; default ``ReefConfig()``.
    **overrides
        Fields of `ReefConfig` replacing those of ``config``.

    Notes
    -----
    Timing of the object: ``appear`` and ``enter`` are absent before ``onset`` and (partly) in view from it on;
    ``appear`` is placed where it stays in view longest, ``enter`` starts just past an image border and crosses
    the view at ``object_speed_px``.  ``static`` lies on the seabed all along, placed (on rays from the camera's
    onset position, ahead first) so that its rendered mask is empty before ``onset`` and, where the path allows,
    non-empty from ``onset`` on; a warning is logged where it is not.  `first_visible` and `visible_frames` give
    the rendered truth.

    Random streams are split by purpose (path, seabed, clutter, object, water, noise, snow), so a control
    (``with_object=False``) and every object option share the very same seabed, path and noise.
    """

    def __init__(self, config: ReefConfig | None = None, **overrides) -> None:
        if config is None:
            config = ReefConfig(**overrides)
        elif not isinstance(config, ReefConfig):
            raise TypeError(f"config must be a ReefConfig or None, got {type(config).__name__}")
        elif overrides:
            config = replace(config, **overrides)
        self.config = cfg = config
        W, H = cfg.image_wh
        self._ctr = np.array([(W - 1) / 2, (H - 1) / 2])
        xy, self._yaw, self._heading = _camera_track(cfg)
        r = 0.5 * math.hypot(W, H) + 48
        lo, hi = xy.min(axis=0) - r, xy.max(axis=0) + r
        ww, wh = int(math.ceil(hi[0] - lo[0])), int(math.ceil(hi[1] - lo[1]))
        if ww * wh > _MAX_WORLD_PX:
            raise ValueError(f"the survey covers {ww}x{wh} px of seabed, more than {_MAX_WORLD_PX} px; "
                             "use fewer n_frames, a lower speed_px or a smaller image_wh")
        self._centre = xy - lo
        self._world = _build_world(cfg, (wh, ww))
        c, s = np.cos(self._yaw), np.sin(self._yaw)
        rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # R(-yaw), (n, 2, 2)
        self._M = np.concatenate([rot, (self._ctr - np.einsum("nij,nj->ni", rot, self._centre))[..., None]], 2)
        self._setup_water()
        self._rgba = None
        self._camo_key, self._camo_rgba = None, None
        self._visible = None
        if cfg.with_object:
            rng = _rng(cfg.seed, _S_OBJECT)
            colour, alpha = _make_sprite(cfg.obj, float(cfg.object_size_px), rng)
            self._rgba = np.dstack([colour * alpha[..., None], alpha]).astype(np.float32)
            self._colour, self._alpha = colour, alpha
            self._sc = np.array([(alpha.shape[1] - 1) / 2, (alpha.shape[0] - 1) / 2])
            self._pts = _mask_points(alpha)
            if cfg.camouflage:  # before the placement: a static object's search renders layers
                cv2 = _cv2()
                lab = cv2.cvtColor(np.clip(colour, 0, 255) / 255, cv2.COLOR_BGR2Lab)
                wgt = alpha / alpha.sum()
                self._dev_l = lab[..., 0] - float((lab[..., 0] * wgt).sum())
                self._sd_l = float(np.sqrt((self._dev_l ** 2 * wgt).sum())) + 1e-6
            self._pose, self._present = self._place(rng)
        logger.debug("reef survey %s: world %dx%d px", cfg, ww, wh)

    # ------------------------------------------------------------------ placement
    def _to_world(self, t, q):
        """Image points q (..., 2) of frames t (...) to mosaic coordinates."""
        c, s = np.cos(self._yaw[t]), np.sin(self._yaw[t])
        d = q - self._ctr
        return np.stack([c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], -1) + self._centre[t]

    def _place(self, rng):
        """Object pose per frame (n, 3) = (x_px, y_px, angle_rad) in the mosaic, and presence (n,) bool."""
        cfg = self.config
        W, H = cfg.image_wh
        n, on, t = cfg.n_frames, cfg.onset, np.arange(cfg.n_frames)
        ang_w = rng.uniform(0, 2 * np.pi)
        edge, tilt, frac, lat = int(rng.integers(4)), rng.uniform(-0.44, 0.44), rng.uniform(0.3, 0.7), rng.uniform(-.25, .25)
        pick = rng.random()
        pose, present = np.zeros((n, 3)), t >= on
        pose[:, 2] = ang_w
        if cfg.entry == "appear":  # in view at the onset, where it stays in view longest
            m = np.abs(self._pts @ _rot(ang_w - self._yaw[on]).T).max(axis=0) + 3
            gx, gy = (np.linspace(m[k], s - 1 - m[k], 9) if 2 * m[k] < s - 1 else [(s - 1) / 2]
                      for k, s in enumerate((W, H)))
            q = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
            cands = self._to_world(np.full(len(q), on), q)
            count = self._vis(cands, ang_w, range(on, min(n, on + 150)), 0.5).sum(axis=1)
            good = np.flatnonzero(count >= 0.9 * count.max())
            pose[:, :2] = cands[good[min(int(pick * len(good)), len(good) - 1)]]
        elif cfg.entry == "static":
            pose[:, :2], present[:] = self._search_static(ang_w, lat * H), True
        else:
            N = np.array([(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)][edge])
            e = np.array([(-0.5, frac * (H - 1)), (W - 0.5, frac * (H - 1)), (frac * (W - 1), -0.5),
                          (frac * (W - 1), H - 0.5)][edge])
            vel = cfg.object_speed_px * (_rot(tilt) @ N)
            q_on = e
            for _ in range(2):  # the fish's heading depends on its track, its start on its heading
                pose[:, :2] = self._to_world(t, q_on + (t - on)[:, None] * vel)
                if cfg.obj == "fish" and n > 1:
                    v = np.gradient(pose[:, :2], axis=0)
                    pose[:, 2] = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
                lead = (self._pts @ _rot(pose[on, 2] - self._yaw[on]).T @ N).max()
                q_on = e + N * (max(3.0, 0.5 * cfg.object_speed_px) - lead)
        return pose, present

    def _vis(self, cands, ang_w, frames, margin):
        """(C, len(frames)) bool: is some mask point of the object at cands (C, 2), angle ang_w, in view."""
        W, H = self.config.image_wh
        pts = self._pts[:: max(1, len(self._pts) // 32)] @ _rot(ang_w).T
        out = np.zeros((len(cands), len(frames)), bool)
        for j, k in enumerate(frames):
            R = _rot(-self._yaw[k])
            p = ((cands - self._centre[k]) @ R.T + self._ctr)[:, None, :] + (pts @ R.T)[None]
            out[:, j] = ((p[..., 0] >= margin) & (p[..., 0] <= W - 1 - margin) & (p[..., 1] >= margin)
                         & (p[..., 1] <= H - 1 - margin)).any(axis=1)
        return out

    def _search_static(self, ang_w, lat_px):
        """A seabed point out of view before the onset, in view from the onset on for as long as possible.

        Candidates lie on rays from beside the camera's onset position (ahead first), 2 px apart.
        """
        cfg = self.config
        W, H = cfg.image_wh
        n, on = cfg.n_frames, cfg.onset
        h = self._heading[on]
        D = np.arange(0.0, 0.7 * math.hypot(W, H) + cfg.object_size_px, 2.0)
        o = self._centre[on] + lat_px * np.array([-math.sin(h), math.cos(h)])
        dirs = h + np.deg2rad([0, 45, -45, 90, -90, 135, -135, 180])
        u = np.stack([np.cos(dirs), np.sin(dirs)], 1)
        cands = (o + D[None, :, None] * u[:, None, :]).reshape(-1, 2)
        before = self._vis(cands, ang_w, range(on), -2.0).any(axis=1)
        after = self._vis(cands, ang_w, range(on, min(n, on + 150)), 0.5)
        first = np.where(after.any(axis=1), after.argmax(axis=1), 10**6)
        best = np.lexsort((np.arange(len(cands)), -after.sum(axis=1), first > 2, before))[0]
        ray, step = divmod(int(best), len(D))
        self._present, self._pose = np.ones(n, bool), np.zeros((n, 3))
        self._pose[:, 2] = ang_w
        for _ in range(40):  # the rendered mask decides: push it out along its ray until unseen before onset
            self._pose[:, :2] = o + D[step] * u[ray]
            if not any(self._layer(i) is not None and (self._layer(i)[2][..., 3] >= _ALPHA_MIN).any() for i in range(on)):
                break
            D[step] += 2.0
        if before[best] or first[best] > 2:
            logger.warning("reef: no static placement first seen at onset %d (path %s, speed %.1f px/frame)",
                           on, cfg.path, cfg.speed_px)
        return self._pose[0, :2].copy()

    # ------------------------------------------------------------------ rendering
    def _sprite_to_world(self, i):
        x, y, a = self._pose[i]
        R = _rot(a)
        return np.concatenate([R, (np.array([x, y]) - R @ self._sc)[:, None]], 1)

    def _camouflaged(self, S):
        cv2 = _cv2()
        h, w = self._alpha.shape
        corners = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], float) @ S.T
        grow = 0.15 * self.config.object_size_px
        (x0, y0), (x1, y1) = np.floor(corners.min(0) - grow), np.ceil(corners.max(0) + grow)
        Hw, Ww = self._world.shape[:2]
        key = (int(max(0, x0)), int(max(0, y0)), int(min(Ww, max(x1, 1))), int(min(Hw, max(y1, 1))))
        if key != self._camo_key:
            region = self._world[key[1]:key[3], key[0]:key[2]]
            if region.size == 0:
                region = self._world
            lab = cv2.cvtColor(region.astype(np.float32) / 255, cv2.COLOR_BGR2Lab).reshape(-1, 3)
            mu, sd = lab.mean(axis=0), lab[:, 0].std()
            gain = float(np.clip(sd / self._sd_l, 0.5, 1.0))
            new = np.empty(self._alpha.shape + (3,), np.float32)
            new[..., 0] = np.clip(mu[0] + gain * self._dev_l, 0, 100)
            new[..., 1:] = mu[1:]
            bgr = np.clip(cv2.cvtColor(new, cv2.COLOR_Lab2BGR) * 255, 0, 255)
            self._camo_key = key
            self._camo_rgba = np.dstack([bgr * self._alpha[..., None], self._alpha]).astype(np.float32)
        return self._camo_rgba

    def _layer(self, i):
        """The object warped into frame i: (x0, y0, rgba (h, w, 4) premultiplied float32) or None."""
        if self._rgba is None or not self._present[i]:
            return None
        cv2 = _cv2()
        W, H = self.config.image_wh
        S = self._sprite_to_world(i)
        M = self._M[i]
        A = np.concatenate([M[:, :2] @ S[:, :2], (M[:, :2] @ S[:, 2] + M[:, 2])[:, None]], 1)
        h, w = self._alpha.shape
        corners = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], float) @ A.T
        x0, y0 = np.maximum(np.floor(corners.min(0)) - 1, 0).astype(int)
        x1, y1 = np.minimum(np.ceil(corners.max(0)) + 2, [W, H]).astype(int)
        if x1 <= x0 or y1 <= y0:
            return None
        A[:, 2] -= (x0, y0)
        rgba = self._camouflaged(S) if self.config.camouflage else self._rgba
        layer = cv2.warpAffine(rgba, A, (int(x1 - x0), int(y1 - y0)), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
        layer[layer[..., 3] < _ALPHA_MIN] = 0  # so that the mask holds every pixel the object changes
        return int(x0), int(y0), layer

    def _setup_water(self):
        cfg = self.config
        W, H = cfg.image_wh
        rng = _rng(cfg.seed, _S_WATER)
        cx, cy = rng.uniform([0.38 * W, 0.38 * H], [0.62 * W, 0.62 * H])
        sig = rng.uniform(0.35, 0.55) * math.hypot(W, H)
        cast = rng.uniform([0.9, 0.82, 0.6], [1.02, 0.96, 0.82])
        veil = rng.uniform([16, 13, 2], [30, 24, 8])
        f_amp, f_per, f_ph = rng.uniform([0.004, 15, 0], [0.02, 40, 2 * np.pi])
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        lamp = np.exp(-0.5 * ((xx - cx) ** 2 + (yy - cy) ** 2) / sig ** 2)
        vig = 1 - 0.3 * (np.hypot(xx - self._ctr[0], yy - self._ctr[1]) / (0.5 * math.hypot(W, H))) ** 4
        self._gain = np.stack([k * vig * (0.45 + 0.7 * lamp ** ex) for k, ex in zip(cast, (1.0, 1.2, 1.8))], -1)
        self._gain = self._gain.astype(np.float32)
        self._flicker = 1 + f_amp * np.sin(2 * np.pi * np.arange(cfg.n_frames) / f_per + f_ph)
        self._noise_amp = float(cfg.noise_sigma) * math.sqrt(12)  # uniform noise of that standard deviation
        self._veil = tuple(float(v) for v in veil + 0.5 - self._noise_amp / 2) + (0.0,)  # backscatter; 0.5 rounds
        rng = _rng(cfg.seed, _S_SNOW)
        k = cfg.particles
        m = 40.0
        self._snow = (rng.uniform([-m, -m], [W + m, H + m], (k, 2)), rng.normal(0, 0.4, (k, 2)), rng.uniform(1.2, 1.8, k),
                      rng.integers(1, 3, k), rng.uniform(0.5, 1.0, k), m)

    def _draw_snow(self, img, i):
        cv2 = _cv2()
        p0, drift, par, rad, bright, m = self._snow
        if len(p0) == 0:
            return
        W, H = self.config.image_wh
        d = (self._centre[i] - self._centre[0]) @ _rot(-self._yaw[0]).T
        p = np.mod(p0 + drift * i - par[:, None] * d + m, [W + 2 * m, H + 2 * m]) - m
        for (x, y), r, b in zip(p, rad, bright):
            cv2.circle(img, (int(x * 4), int(y * 4)), int(r * 4), (215 * b, 225 * b, 205 * b), -1, cv2.LINE_AA, 2)

    def frame(self, i: int) -> ReefFrame:
        """Render frame ``i`` (0 <= i < len(self)) as a `ReefFrame`."""
        if not _is_int(i) or not 0 <= i < len(self):
            raise IndexError(f"frame index must be an int in 0..{len(self) - 1}, got {i!r}")
        i = int(i)
        cv2 = _cv2()
        W, H = self.config.image_wh
        img = cv2.warpAffine(self._world, self._M[i], (W, H), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REFLECT101).astype(np.float32)
        mask = np.zeros((H, W), bool)
        layer = self._layer(i)
        if layer is not None:
            x0, y0, rgba = layer
            h, w = rgba.shape[:2]
            roi = img[y0:y0 + h, x0:x0 + w]
            roi *= 1 - rgba[..., 3:]
            roi += rgba[..., :3]
            mask[y0:y0 + h, x0:x0 + w] = rgba[..., 3] >= _ALPHA_MIN
        cv2.multiply(img, self._gain, dst=img, scale=float(self._flicker[i]))
        noise = np.random.default_rng([self.config.seed, _S_NOISE, i]).random((H, W, 3), dtype=np.float32)
        cv2.scaleAdd(noise, self._noise_amp, img, dst=img)  # fresh, independent noise in every frame
        cv2.add(img, self._veil, dst=img)
        np.clip(img, 0, 255, out=img)
        out = img.astype(np.uint8)
        self._draw_snow(out, i)
        return ReefFrame(i, int(round(i * 1e9 / self.config.fps)), out, mask)

    def __len__(self) -> int:
        return self.config.n_frames

    def __iter__(self) -> Iterator[ReefFrame]:
        for i in range(len(self)):
            yield self.frame(i)

    __getitem__ = frame

    # ------------------------------------------------------------------ ground truth
    @property
    def visible_frames(self) -> np.ndarray:
        """(n_frames,) bool: frames whose object mask is non-empty (all False for a control)."""
        if self._visible is None:
            vis = np.zeros(len(self), bool)
            for i in range(len(self)):
                layer = self._layer(i)
                vis[i] = layer is not None and bool((layer[2][..., 3] >= _ALPHA_MIN).any())
            self._visible = vis
        return self._visible.copy()

    @property
    def first_visible(self) -> int:
        """The first frame with a non-empty object mask, or -1 when there is none."""
        vis = self.visible_frames
        return int(np.argmax(vis)) if vis.any() else -1

    def world_to_image_xy(self, i: int, xy_px) -> np.ndarray:
        """Mosaic points (..., 2) (x, y) px to image points of frame ``i``, (..., 2) float64."""
        M = self._M[i]
        return np.asarray(xy_px, float) @ M[:, :2].T + M[:, 2]

    def image_shift(self, i: int) -> np.ndarray:
        """Ground-truth motion (dx, dy) px of the seabed at the image centre from frame i - 1 to i ((0, 0) at 0)."""
        if i == 0:
            return np.zeros(2)
        return self.world_to_image_xy(i, self._centre[i - 1]) - self._ctr

    @property
    def camera_track(self) -> np.ndarray:
        """(n_frames, 3) float64: camera centre x_px, y_px in the mosaic and image yaw_rad, per frame."""
        return np.column_stack([self._centre, self._yaw])


def make_reef_survey(**kwargs) -> ReefSurvey:
    """Build a `ReefSurvey` from `ReefConfig` fields, e.g. ``make_reef_survey(seabed="coral", seed=3)``."""
    return ReefSurvey(ReefConfig(**kwargs))
