"""Synthetic underwater survey: a downward camera drifting over a photo-textured seabed (L1).

The seabed is a photo texture shipped with scikit-image (gravel, grass, brick), tinted and
tiled into a world image; the camera drifts across it with a slow wobble in heading and
altitude. Water is simulated in the camera frame: per-channel attenuation (red is lost
first), a blue-green haze that thickens towards the image border, optional caustics and
sensor noise. An object new to the scene (a photo cut-out from scikit-image's images, or a
procedural crate) is fixed in the world and either *appears* at the onset frame (``entry=
"appear"``) or is there from the start and *drifts* into the view (``entry="drift"``).
Ground-truth object masks are given per frame. ``camouflage=True`` recolours the object to
the seabed under it: in CIE Lab its chroma (a, b) takes the seabed's mean and spread and its
lightness the seabed's mean, keeping only its own lightness pattern (shape and texture).

OpenCV and scikit-image are imported lazily, inside the functions that use them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterator, NamedTuple

import numpy as np

from .._validation import check_in, check_int, check_nonneg, check_positive

__all__ = [
    "SurveyConfig",
    "SurveyFrame",
    "UnderwaterSurvey",
    "SEABED_TEXTURES",
    "SURVEY_OBJECTS",
    "make_survey",
]

#: texture name -> seabed tint (BGR, before the water)
SEABED_TEXTURES = {
    "gravel": (150, 185, 205),
    "grass": (95, 160, 120),
    "brick": (135, 150, 175),
}
SURVEY_OBJECTS = ("cup", "helmet", "coin", "cat", "crate")
ENTRIES = ("appear", "drift")


@dataclass(frozen=True)
class SurveyConfig:
    """Parameters of a synthetic survey.

    Attributes
    ----------
    image_wh : (int, int)
        Camera image size (width, height), pixels.
    n_frames : int
        Number of frames.
    onset : int
        First frame in which the object is in view (with ``entry="drift"``: roughly).
    fps : float
        Frame rate; frame i has stamp ``round(i * 1e9 / fps)`` ns.
    texture : str
        Seabed texture, one of :data:`SEABED_TEXTURES`.
    obj : str
        Object, one of :data:`SURVEY_OBJECTS`.
    with_object : bool
        False for control sequences (no object ever).
    camouflage : bool
        Match the object's colours (chroma and mean lightness) to the seabed.
    entry : {"appear", "drift"}
        How the object enters the view.
    object_size_px : int
        Object diameter in the image, pixels.
    drift_px : (float, float)
        Camera drift per frame (x, y) in image pixels.
    wobble_px, wobble_deg, wobble_zoom : float
        Amplitudes of the slow sway in position, heading and altitude (relative scale).
    attenuation : (float, float, float)
        Per-channel (B, G, R) transmission of the water column.
    haze : float
        Haze opacity at the image centre (0..1); it grows towards the border.
    water_bgr : (int, int, int)
        Colour of the haze.
    caustics : float
        Amplitude of moving caustic light (0 disables).
    noise_sd : float
        Sensor noise, grey levels.
    distractors : float
        Familiar clutter strewn over the whole seabed from the first frame (rocks, starfish,
        weed tufts): expected number per 640 x 480 view. Salient, but not new.
    seed : int
        Random seed (object placement, noise, wobble phases).
    """

    image_wh: tuple[int, int] = (640, 480)
    n_frames: int = 80
    onset: int = 40
    fps: float = 10.0
    texture: str = "gravel"
    obj: str = "cup"
    with_object: bool = True
    camouflage: bool = False
    entry: str = "appear"
    object_size_px: int = 128
    drift_px: tuple[float, float] = (3.0, 1.0)
    wobble_px: float = 6.0
    wobble_deg: float = 2.0
    wobble_zoom: float = 0.03
    attenuation: tuple[float, float, float] = (0.85, 0.75, 0.45)
    haze: float = 0.25
    water_bgr: tuple[int, int, int] = (120, 105, 25)
    caustics: float = 0.0
    noise_sd: float = 2.0
    distractors: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if len(self.image_wh) != 2:
            raise ValueError(f"image_wh must be (width, height), got {self.image_wh!r}")
        check_int("image_wh[0]", self.image_wh[0], minimum=64)
        check_int("image_wh[1]", self.image_wh[1], minimum=64)
        check_int("n_frames", self.n_frames, minimum=1)
        check_int("onset", self.onset, minimum=0)
        if self.with_object and self.onset >= self.n_frames:
            raise ValueError(f"onset must be < n_frames={self.n_frames} (the object would never be in the sequence), "
                             f"got {self.onset}; use with_object=False for a control")
        for name, n in (("drift_px", 2), ("attenuation", 3), ("water_bgr", 3)):
            v = getattr(self, name)
            try:
                vals = [float(x) for x in v]
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be {n} numbers, got {v!r}") from None
            if len(vals) != n or not all(math.isfinite(x) for x in vals):
                raise ValueError(f"{name} must be {n} finite numbers, got {v!r}")
        if self.with_object and self.entry == "drift" and not any(float(x) for x in self.drift_px):
            raise ValueError("entry='drift' needs a camera drift to bring the object into view; drift_px is (0, 0): "
                             "give a non-zero drift_px or use entry='appear'")
        check_positive("fps", self.fps)
        check_in("texture", self.texture, tuple(SEABED_TEXTURES))
        check_in("obj", self.obj, SURVEY_OBJECTS)
        check_in("entry", self.entry, ENTRIES)
        check_int("object_size_px", self.object_size_px, minimum=8, maximum=min(self.image_wh) - 8)
        for name in ("wobble_px", "wobble_deg", "wobble_zoom", "caustics", "noise_sd", "distractors"):
            check_nonneg(name, getattr(self, name))
        if not 0.0 <= float(self.haze) < 1.0:
            raise ValueError(f"haze must be in [0, 1), got {self.haze}")
        if self.wobble_zoom >= 0.5:
            raise ValueError(f"wobble_zoom must be < 0.5, got {self.wobble_zoom}")
        check_int("seed", self.seed, minimum=0)


class SurveyFrame(NamedTuple):
    """One frame: ``index``, ``stamp_ns``, ``image`` (H, W, 3) uint8 BGR, ``mask`` (H, W) bool."""

    index: int
    stamp_ns: int
    image: np.ndarray
    mask: np.ndarray


# --------------------------------------------------------------------------- assets


def _texture(name: str) -> np.ndarray:
    from skimage import data

    return np.asarray(getattr(data, name)(), dtype=np.uint8)


def _seabed(cfg: SurveyConfig, world_wh: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """World seabed image, shape (H, W, 3), float32 BGR in 0..255 (before the water)."""
    import cv2

    tex = _texture(cfg.texture).astype(np.float32)
    w, h = world_wh
    reps_y = -(-h // tex.shape[0]) + 1
    reps_x = -(-w // tex.shape[1]) + 1
    tile = np.block([[tex, tex[:, ::-1]], [tex[::-1], tex[::-1, ::-1]]])  # mirrored 2x2: seamless
    big = np.tile(tile, (-(-reps_y // 2), -(-reps_x // 2)))
    oy = int(rng.integers(0, tex.shape[0]))
    ox = int(rng.integers(0, tex.shape[1]))
    big = np.roll(big, (oy, ox), axis=(0, 1))[:h, :w]
    # low-frequency shading: gentle dunes / patches of light
    low = cv2.resize(rng.normal(0.0, 1.0, (max(2, h // 160), max(2, w // 160))).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    shade = 1.0 + 0.12 * low
    grey = big / 255.0
    tint = np.asarray(SEABED_TEXTURES[cfg.texture], np.float32)
    img = (0.35 + 0.85 * grey)[..., None] * tint[None, None, :] * shade[..., None]
    return np.clip(img, 0, 255).astype(np.float32)


def _blob_polygon(rng: np.random.Generator, cx: float, cy: float, r: float, kind: str) -> np.ndarray:
    """Outline (n, 2) int32 of a rock (lumpy polygon) or a starfish (five arms)."""
    if kind == "starfish":
        n = 10
        ang = np.arange(n) * (2 * math.pi / n) + rng.uniform(0, 2 * math.pi)
        rad = np.where(np.arange(n) % 2 == 0, r, r * rng.uniform(0.3, 0.45))
    else:
        n = 11
        ang = np.sort(rng.uniform(0, 2 * math.pi, n))
        rad = r * rng.uniform(0.65, 1.0, n)
    pts = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=1)
    return np.round(pts).astype(np.int32)


def _strew_distractors(world: np.ndarray, cfg: SurveyConfig, rng: np.random.Generator) -> None:
    """Paint familiar clutter (rocks, starfish, weed tufts) into the seabed, in place."""
    import cv2

    h, w = world.shape[:2]
    vw, vh = cfg.image_wh
    n = int(rng.poisson(cfg.distractors * (w * h) / (vw * vh)))
    grass = _texture("grass").astype(np.float32) / 255.0
    gravel = _texture("gravel").astype(np.float32) / 255.0
    kinds = rng.choice(["rock", "rock", "rock", "starfish", "weed"], size=n)
    for kind in kinds:
        r = float(rng.uniform(20, 70)) if kind != "starfish" else float(rng.uniform(18, 45))
        cx, cy = float(rng.uniform(0, w)), float(rng.uniform(0, h))
        x0, y0 = int(max(0, cx - r - 10)), int(max(0, cy - r - 10))
        x1, y1 = int(min(w, cx + r + 11)), int(min(h, cy + r + 11))
        if x1 - x0 < 4 or y1 - y0 < 4:
            continue
        alpha = np.zeros((y1 - y0, x1 - x0), np.float32)
        if kind == "weed":
            cv2.ellipse(alpha, (int(cx) - x0, int(cy) - y0), (int(r), int(r * 0.6)), float(rng.uniform(0, 180)), 0, 360, 1.0, -1)
            tex = grass
            tint = np.array([60, 150, 110], np.float32) * rng.uniform(0.7, 1.3)
        else:
            poly = _blob_polygon(rng, cx - x0, cy - y0, r, kind)
            cv2.fillPoly(alpha, [poly], 1.0)
            tex = gravel
            if kind == "starfish":
                tint = np.array([[70, 110, 230], [150, 80, 200], [60, 170, 230]][int(rng.integers(3))], np.float32)
            else:
                tint = np.array([120, 135, 145], np.float32) * rng.uniform(0.3, 1.3)
        alpha = cv2.GaussianBlur(alpha, (5, 5), 1.2)
        ty, tx = int(rng.integers(0, tex.shape[0] - alpha.shape[0])), int(rng.integers(0, tex.shape[1] - alpha.shape[1]))
        patch = tex[ty : ty + alpha.shape[0], tx : tx + alpha.shape[1]]
        img = (0.45 + 0.7 * patch)[..., None] * tint[None, None, :]
        if kind == "rock":  # light from the top left: a rounded, three-dimensional look
            yy, xx = np.mgrid[0 : alpha.shape[0], 0 : alpha.shape[1]].astype(np.float32)
            shade = 1.0 + 0.35 * (-(xx - (cx - x0)) - (yy - (cy - y0))) / (1.414 * r)
            img *= np.clip(shade, 0.5, 1.5)[..., None]
        region = world[y0:y1, x0:x1]
        # soft shadow below-right, then the distractor
        off = max(3, int(r * 0.15))
        shadow = cv2.GaussianBlur(np.roll(alpha, (off, off), axis=(0, 1)), (9, 9), 3.0)[..., None] * 0.45
        region *= 1.0 - shadow
        a = alpha[..., None]
        region[:] = a * img + (1 - a) * region
    np.clip(world, 0, 255, out=world)


def _disc_alpha(size: int, feather: float = 2.0) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    c = (size - 1) / 2.0
    r = np.hypot(xx - c, yy - c)
    return np.clip((size / 2.0 - r) / feather + 0.5, 0.0, 1.0)


def _object_sprite(cfg: SurveyConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Object image (S, S, 3) float32 BGR and alpha (S, S) float32 in 0..1, S = object_size_px."""
    import cv2
    from skimage import data

    s = cfg.object_size_px

    def crop(rgb: np.ndarray, cx: int, cy: int, r: int) -> np.ndarray:
        patch = rgb[cy - r : cy + r, cx - r : cx + r, ::-1]  # RGB -> BGR
        return cv2.resize(np.ascontiguousarray(patch), (s, s), interpolation=cv2.INTER_AREA).astype(np.float32)

    if cfg.obj == "cup":  # cup on its saucer, seen from above-ish
        img, alpha = crop(data.coffee(), 255, 215, 185), _disc_alpha(s)
    elif cfg.obj == "helmet":  # the astronaut's helmet
        img, alpha = crop(data.astronaut(), 418, 422, 92), _disc_alpha(s)
    elif cfg.obj == "cat":  # a cat's face (a soft toy on the seabed)
        img, alpha = crop(data.chelsea(), 250, 140, 130), _disc_alpha(s)
    elif cfg.obj == "coin":  # the largest coin, gold-tinted
        g = data.coins()[10:86, 290:366].astype(np.float32)
        g = cv2.resize(g, (s, s), interpolation=cv2.INTER_AREA) / 255.0
        gold = np.array([40, 170, 230], np.float32)
        img = np.clip((0.25 + 1.1 * g)[..., None] * gold, 0, 255).astype(np.float32)
        alpha = _disc_alpha(s)
    else:  # crate: procedural painted box with planks and a dark border
        brick = _texture("brick").astype(np.float32)
        planks = cv2.resize(brick[:200, :200], (s, s), interpolation=cv2.INTER_AREA) / 255.0
        paint = np.array([30, 90, 200], np.float32)
        img = (0.4 + 0.8 * planks)[..., None] * paint
        b = max(2, s // 12)
        img[:b], img[-b:], img[:, :b], img[:, -b:] = 20.0, 20.0, 20.0, 20.0
        img = np.clip(img, 0, 255).astype(np.float32)
        alpha = np.ones((s, s), np.float32)
    return img, alpha


def _camouflage(obj: np.ndarray, alpha: np.ndarray, under: np.ndarray) -> np.ndarray:
    """Recolour ``obj`` to the colours of the seabed ``under`` it.

    In CIE Lab, the chroma channels (a, b) get the seabed's mean and spread and the lightness
    gets the seabed's mean; the object's own lightness pattern (its texture and contrast)
    is kept, so that only its shape and texture give it away.
    """
    import cv2

    inside = alpha > 0.5
    lab_o = cv2.cvtColor((np.clip(obj, 0, 255) / 255.0).astype(np.float32), cv2.COLOR_BGR2Lab)
    lab_u = cv2.cvtColor((np.clip(under, 0, 255) / 255.0).astype(np.float32), cv2.COLOR_BGR2Lab)
    out = lab_o.copy()
    for ch in range(3):
        mo, so = lab_o[..., ch][inside].mean(), lab_o[..., ch][inside].std() + 1e-6
        mu, su = lab_u[..., ch][inside].mean(), lab_u[..., ch][inside].std()
        gain = 1.0 if ch == 0 else su / so
        out[..., ch] = (lab_o[..., ch] - mo) * gain + mu
    bgr = cv2.cvtColor(out, cv2.COLOR_Lab2BGR) * 255.0
    return np.clip(bgr, 0, 255).astype(np.float32)


# --------------------------------------------------------------------------- survey


class UnderwaterSurvey:
    """A synthetic underwater survey, rendered frame by frame on demand.

    Parameters
    ----------
    config : SurveyConfig, optional
        All parameters; keyword arguments override its fields.

    Attributes
    ----------
    config : SurveyConfig
    object_world_xy : ndarray, shape (2,), float64, or None
        Object centre in world pixels.

    Examples
    --------
    >>> survey = UnderwaterSurvey(n_frames=5, image_wh=(160, 120), object_size_px=32, onset=2)
    >>> [f.mask.any() for f in survey]
    [False, False, True, True, True]
    """

    def __init__(self, config: SurveyConfig | None = None, **overrides) -> None:
        cfg = config if config is not None else SurveyConfig()
        if overrides:
            cfg = replace(cfg, **overrides)
        self.config = cfg
        rng = np.random.default_rng(cfg.seed)
        w, h = cfg.image_wh
        n = cfg.n_frames
        self._phase = rng.uniform(0, 2 * math.pi, 4)
        self._periods = rng.uniform(40, 70, 4)
        # camera centre, heading and zoom per frame (world pixels; world = image scale)
        t = np.arange(n, dtype=np.float64)
        dx, dy = cfg.drift_px
        half_diag = 0.5 * math.hypot(w, h) / (1.0 - cfg.wobble_zoom)
        margin = half_diag + cfg.wobble_px + 8
        span_x = abs(dx) * max(n - 1, 0)
        span_y = abs(dy) * max(n - 1, 0)
        self.world_wh = (int(math.ceil(span_x + 2 * margin)), int(math.ceil(span_y + 2 * margin)))
        x0 = margin if dx >= 0 else margin + span_x
        y0 = margin if dy >= 0 else margin + span_y
        self._cx = x0 + dx * t + cfg.wobble_px * np.sin(2 * math.pi * t / self._periods[0] + self._phase[0])
        self._cy = y0 + dy * t + cfg.wobble_px * np.sin(2 * math.pi * t / self._periods[1] + self._phase[1])
        self._yaw = np.deg2rad(cfg.wobble_deg) * np.sin(2 * math.pi * t / self._periods[2] + self._phase[2])
        self._zoom = 1.0 + cfg.wobble_zoom * np.sin(2 * math.pi * t / self._periods[3] + self._phase[3])
        self._seabed = _seabed(cfg, self.world_wh, rng)
        if cfg.distractors > 0:
            _strew_distractors(self._seabed, cfg, np.random.default_rng([cfg.seed, 104729]))
        self._with = None
        self._alpha_world = None
        self.object_world_xy = None
        if cfg.with_object:
            self._place_object(rng)
        self._water_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._noise_bank: np.ndarray | None = None

    # -- geometry -----------------------------------------------------------------------

    def camera_to_world(self, i: int) -> np.ndarray:
        """Affine map (2, 3), float64, from image pixel (x, y) of frame ``i`` to world pixels."""
        w, h = self.config.image_wh
        c, s = math.cos(self._yaw[i]), math.sin(self._yaw[i])
        z = 1.0 / self._zoom[i]
        a = np.array([[c * z, -s * z], [s * z, c * z]])
        centre = np.array([w / 2.0, h / 2.0])
        b = np.array([self._cx[i], self._cy[i]]) - a @ centre
        return np.hstack([a, b[:, None]])

    def world_to_camera_xy(self, i: int, xy_world: np.ndarray) -> np.ndarray:
        """World pixel positions, shape (..., 2), to image pixels of frame ``i``."""
        m = self.camera_to_world(i)
        a_inv = np.linalg.inv(m[:, :2])
        p = np.asarray(xy_world, dtype=np.float64) - m[:, 2]
        return p @ a_inv.T

    def _place_object(self, rng: np.random.Generator) -> None:
        cfg = self.config
        w, h = cfg.image_wh
        s = cfg.object_size_px
        onset = min(cfg.onset, cfg.n_frames - 1)
        if cfg.entry == "appear":
            # somewhere in view at the onset, staying in view for the rest of the sequence
            last = cfg.n_frames - 1
            for _ in range(200):
                # an object larger than half the view: its centre between w - s and s, about the middle
                u = rng.uniform([min(s, w - s), min(s, h - s)], [max(s, w - s), max(s, h - s)])
                world = self.camera_to_world(onset)[:, :2] @ u + self.camera_to_world(onset)[:, 2]
                uv_last = self.world_to_camera_xy(last, world)
                if s * 0.6 <= uv_last[0] <= w - s * 0.6 and s * 0.6 <= uv_last[1] <= h - s * 0.6:
                    break
        else:
            # just outside the view at frame 0, along the drift, so it enters around the onset
            dx, dy = cfg.drift_px
            speed = math.hypot(dx, dy) or 1.0
            ux, uy = dx / speed, dy / speed
            centre_onset = np.array([self._cx[onset], self._cy[onset]])
            # distance from the view centre to its edge along the drift direction
            reach = min(w / 2 / abs(ux) if ux else math.inf, h / 2 / abs(uy) if uy else math.inf)
            lateral = rng.uniform(-0.2, 0.2) * np.array([-uy * w, ux * h])
            world = centre_onset + np.array([ux, uy]) * (reach + s * 0.45) + lateral
        self.object_world_xy = np.asarray(world, dtype=np.float64)
        img, alpha = _object_sprite(cfg, rng)
        # random orientation of the object on the seabed
        import cv2

        rot = cv2.getRotationMatrix2D(((s - 1) / 2, (s - 1) / 2), float(rng.uniform(0, 360)), 1.0)
        img = cv2.warpAffine(img, rot, (s, s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        alpha = cv2.warpAffine(alpha, rot, (s, s), flags=cv2.INTER_LINEAR, borderValue=0.0)
        x0 = int(round(world[0] - s / 2))
        y0 = int(round(world[1] - s / 2))
        W, H = self.world_wh
        if not (0 <= x0 and 0 <= y0 and x0 + s <= W and y0 + s <= H):
            raise ValueError("the object does not fit in the world; lower object_size_px or drift_px")
        under = self._seabed[y0 : y0 + s, x0 : x0 + s]
        if cfg.camouflage:
            img = _camouflage(img, alpha, under)
        a = alpha[..., None]
        self._with = self._seabed.copy()
        self._with[y0 : y0 + s, x0 : x0 + s] = a * img + (1 - a) * under
        self._alpha_world = np.zeros(self._seabed.shape[:2], np.float32)
        self._alpha_world[y0 : y0 + s, x0 : x0 + s] = alpha

    # -- rendering ----------------------------------------------------------------------

    def _water(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel gain and offset (H, W, 3) float32: ``water(img) = img * gain + offset``."""
        if self._water_cache is None:
            cfg = self.config
            w, h = cfg.image_wh
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
            haze = np.clip(cfg.haze + 0.35 * (1 - cfg.haze) * r2 / 2.0, 0.0, 0.95)[..., None]
            trans = np.asarray(cfg.attenuation, np.float32)[None, None, :]
            water = np.asarray(cfg.water_bgr, np.float32)[None, None, :]
            gain = (trans * (1 - haze)).astype(np.float32)
            offset = (water * haze + 0.5).astype(np.float32)  # + 0.5: round on the uint8 cast
            self._water_cache = (gain, offset)
        return self._water_cache

    def _noise(self, i: int) -> np.ndarray:
        """Sensor noise of frame ``i``, (H, W, 3) float32: a random crop of a fixed noise bank."""
        cfg = self.config
        w, h = cfg.image_wh
        pad = 61
        if self._noise_bank is None:
            rng = np.random.default_rng([cfg.seed, 7919])
            self._noise_bank = rng.standard_normal((2, h + pad, w + pad, 3), dtype=np.float32) * np.float32(cfg.noise_sd)
        r = np.random.default_rng([cfg.seed, i])
        k, oy, ox = int(r.integers(2)), int(r.integers(pad)), int(r.integers(pad))
        return self._noise_bank[k, oy : oy + h, ox : ox + w]

    def object_visible(self, i: int) -> bool:
        """True when the object exists in the world at frame ``i``."""
        cfg = self.config
        return bool(cfg.with_object and (cfg.entry == "drift" or i >= cfg.onset))

    def stamp_ns(self, i: int) -> int:
        return int(round(i * 1e9 / self.config.fps))

    def frame(self, i: int) -> SurveyFrame:
        """Render frame ``i`` (0 <= i < n_frames)."""
        import cv2

        cfg = self.config
        i = check_int("frame index", i, minimum=0, maximum=cfg.n_frames - 1)
        w, h = cfg.image_wh
        m = self.camera_to_world(i)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        visible = self.object_visible(i)
        world = self._with if visible else self._seabed
        img = cv2.warpAffine(world, m, (w, h), flags=flags, borderMode=cv2.BORDER_REFLECT)
        if visible:
            alpha = cv2.warpAffine(self._alpha_world, m, (w, h), flags=flags, borderValue=0.0)
            mask = alpha > 0.5
        else:
            mask = np.zeros((h, w), bool)
        gain, offset = self._water()
        if cfg.caustics > 0:
            img *= (1.0 + cfg.caustics * self._caustics(i))[..., None]
        img *= gain
        img += offset
        if cfg.noise_sd > 0:
            img += self._noise(i)
        out = np.clip(img, 0, 255, out=img).astype(np.uint8)
        return SurveyFrame(i, self.stamp_ns(i), out, mask)

    def _caustics(self, i: int) -> np.ndarray:
        w, h = self.config.image_wh
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        t = i / self.config.fps
        a = np.sin(xx / 23.0 + 1.3 * t) + np.sin(yy / 29.0 - 0.9 * t) + np.sin((xx + yy) / 37.0 + 0.7 * t)
        return (np.abs(a) / 3.0 - 0.3).astype(np.float32)

    def __len__(self) -> int:
        return self.config.n_frames

    def __iter__(self) -> Iterator[SurveyFrame]:
        for i in range(self.config.n_frames):
            yield self.frame(i)

    def first_visible_frame(self) -> int | None:
        """Index of the first frame whose mask is non-empty, or None (control sequences)."""
        if not self.config.with_object:
            return None
        for i in range(self.config.n_frames):
            if self.object_visible(i) and self.frame_mask(i).any():
                return i
        return None

    def frame_mask(self, i: int) -> np.ndarray:
        """Ground-truth object mask of frame ``i``, shape (H, W), bool (cheaper than :meth:`frame`)."""
        import cv2

        i = check_int("frame index", i, minimum=0, maximum=self.config.n_frames - 1)
        w, h = self.config.image_wh
        if not self.object_visible(i):
            return np.zeros((h, w), bool)
        m = self.camera_to_world(i)
        alpha = cv2.warpAffine(self._alpha_world, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderValue=0.0)
        return alpha > 0.5


def make_survey(**kwargs) -> UnderwaterSurvey:
    """Shorthand for ``UnderwaterSurvey(SurveyConfig(**kwargs))``."""
    return UnderwaterSurvey(SurveyConfig(**kwargs))
