"""Mixed scenes for the hybrid focus: a known (COCO) object and an unknown one over a moving background (L1).

A camera drifts over a photo-textured floor (scikit-image's gravel, grass or brick, tinted);
at the onset frame two objects appear, fixed in the world:

* a **known** object, one the shipped NanoDet COCO detector recognises at this scale: a crop of
  scikit-image's ``astronaut`` (``person``) or ``chelsea`` (``cat``); at 176 px on 640 x 480
  both were detected in every frame tried (3 floors x 2 seeds x 10 frames). The ``coffee``
  cup is *not* offered: pasted at 176-280 px NanoDet found it in 0-60 % of the frames
  (often as a ``toilet``);
* an **unknown** object no COCO class describes: a painted ``crate`` (no detection over it in
  59 of 60 frames; once a ``book``) or a purple ``starfish`` (taken for a ``bird`` or ``teddy
  bear`` in about a third of the frames, so it is a harder case). A gold coin was tried and
  dropped: NanoDet calls it a ``frisbee``.

The camera motion is a pure translation (drift plus a slow sway), so the ground-truth image shift
between frames is exact (:meth:`MixedScene.image_shift`); both objects stay fully in view from the
onset to the last frame, apart from each other. Ground-truth masks of both objects are given per
frame. OpenCV and scikit-image are imported lazily.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterator, NamedTuple

import numpy as np

from .._validation import check_in, check_int, check_nonneg, check_positive

__all__ = ["MixedSceneConfig", "MixedFrame", "MixedScene", "KNOWN_OBJECTS", "UNKNOWN_OBJECTS", "FLOOR_TEXTURES"]

#: known object -> the COCO class NanoDet gives it
KNOWN_OBJECTS = {"person": "person", "cat": "cat"}
UNKNOWN_OBJECTS = ("crate", "starfish")
#: floor texture -> tint (BGR)
FLOOR_TEXTURES = {"gravel": (150, 185, 205), "grass": (95, 160, 120), "brick": (135, 150, 175)}
#: the least gap between the two objects (along x or y), pixels
_MIN_GAP_PX = 48


@dataclass(frozen=True)
class MixedSceneConfig:
    """Parameters of a mixed scene.

    Attributes
    ----------
    image_wh : (int, int)
        Image size (width, height), pixels.
    n_frames : int
        Number of frames.
    onset : int
        First frame in which the objects are there.
    fps : float
        Frame rate; frame i has stamp ``round(i * 1e9 / fps)`` ns.
    texture : str
        Floor texture, one of :data:`FLOOR_TEXTURES`.
    known : str
        Known object, one of :data:`KNOWN_OBJECTS`.
    unknown : str
        Unknown object, one of :data:`UNKNOWN_OBJECTS`.
    with_known, with_unknown : bool
        Which objects appear (both False: a control sequence).
    known_size_px, unknown_size_px : int
        Longer side of each object in the image, pixels (the known object must be large enough
        for the detector: 160-200 px at 640 x 480).
    drift_px : (float, float)
        Camera drift per frame, pixels (the scene moves the other way).
    wobble_px : float
        Amplitude of a slow sway of the camera, pixels.
    noise_sd : float
        Sensor noise, grey levels.
    seed : int
        Random seed (placement, texture offset, noise, sway phases).
    """

    image_wh: tuple[int, int] = (640, 480)
    n_frames: int = 80
    onset: int = 40
    fps: float = 10.0
    texture: str = "gravel"
    known: str = "person"
    unknown: str = "crate"
    with_known: bool = True
    with_unknown: bool = True
    known_size_px: int = 176
    unknown_size_px: int = 112
    drift_px: tuple[float, float] = (3.0, 1.0)
    wobble_px: float = 4.0
    noise_sd: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        if len(self.image_wh) != 2:
            raise ValueError(f"image_wh must be (width, height), got {self.image_wh!r}")
        w = check_int("image_wh[0]", self.image_wh[0], minimum=64)
        h = check_int("image_wh[1]", self.image_wh[1], minimum=64)
        n = check_int("n_frames", self.n_frames, minimum=1)
        check_int("onset", self.onset, minimum=0, maximum=n - 1)
        check_positive("fps", self.fps)
        check_in("texture", self.texture, tuple(FLOOR_TEXTURES))
        check_in("known", self.known, tuple(KNOWN_OBJECTS))
        check_in("unknown", self.unknown, UNKNOWN_OBJECTS)
        check_int("known_size_px", self.known_size_px, minimum=8, maximum=min(w, h) - 8)
        check_int("unknown_size_px", self.unknown_size_px, minimum=8, maximum=min(w, h) - 8)
        if len(self.drift_px) != 2 or not all(math.isfinite(float(v)) for v in self.drift_px):
            raise ValueError(f"drift_px must be two finite numbers (x, y), got {self.drift_px!r}")
        check_nonneg("wobble_px", self.wobble_px)
        check_nonneg("noise_sd", self.noise_sd)
        check_int("seed", self.seed, minimum=0)


class MixedFrame(NamedTuple):
    """One frame: ``index``, ``stamp_ns``, ``image`` (H, W, 3) uint8 BGR, ``known_mask`` and ``unknown_mask`` (H, W) bool."""

    index: int
    stamp_ns: int
    image: np.ndarray
    known_mask: np.ndarray
    unknown_mask: np.ndarray


def _floor(texture: str, world_wh: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    import cv2
    from skimage import data

    tex = np.asarray(getattr(data, texture)(), dtype=np.float32)
    if tex.ndim == 3:
        tex = tex.mean(axis=2)
    tile = np.block([[tex, tex[:, ::-1]], [tex[::-1], tex[::-1, ::-1]]])
    w, h = world_wh
    big = np.tile(tile, (-(-h // tile.shape[0]) + 1, -(-w // tile.shape[1]) + 1))
    oy, ox = int(rng.integers(0, tex.shape[0])), int(rng.integers(0, tex.shape[1]))
    grey = big[oy : oy + h, ox : ox + w] / 255.0
    low = cv2.resize(rng.normal(0.0, 1.0, (max(2, h // 160), max(2, w // 160))).astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    tint = np.asarray(FLOOR_TEXTURES[texture], np.float32)
    img = (0.35 + 0.85 * grey)[..., None] * tint * (1.0 + 0.12 * low)[..., None]
    return np.clip(img, 0, 255).astype(np.float32)


def _feather(h: int, w: int, px: float = 2.0) -> np.ndarray:
    yy = np.minimum(np.arange(h), np.arange(h)[::-1]) + 0.5
    xx = np.minimum(np.arange(w), np.arange(w)[::-1]) + 0.5
    return np.clip(np.minimum(yy[:, None], xx[None, :]) / px, 0.0, 1.0).astype(np.float32)


def _known_sprite(name: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Photo crop (h, w, 3) float32 BGR with longer side ``size`` and a feathered rectangular alpha."""
    import cv2
    from skimage import data

    if name == "person":
        rgb = data.astronaut()[20:400, 50:380]
    else:
        rgb = data.chelsea()
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    h, w = bgr.shape[:2]
    k = size / max(h, w)
    ws, hs = max(1, int(round(w * k))), max(1, int(round(h * k)))
    img = cv2.resize(bgr, (ws, hs), interpolation=cv2.INTER_AREA).astype(np.float32)
    return img, _feather(hs, ws)


def _unknown_sprite(name: str, size: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Procedural object (size, size, 3) float32 BGR and alpha (size, size) in 0..1."""
    import cv2
    from skimage import data

    s = size
    yy, xx = np.mgrid[0:s, 0:s].astype(np.float32)
    c = (s - 1) / 2.0
    r = np.hypot(xx - c, yy - c)
    if name == "crate":
        planks = cv2.resize(np.asarray(data.brick(), np.float32)[:200, :200], (s, s), interpolation=cv2.INTER_AREA) / 255.0
        img = (0.4 + 0.8 * planks)[..., None] * np.array([30, 90, 200], np.float32)
        b = max(2, s // 12)
        img[:b], img[-b:], img[:, :b], img[:, -b:] = 20.0, 20.0, 20.0, 20.0
        alpha = _feather(s, s)
    else:  # starfish: five soft arms, purple with a speckled texture
        ang = np.arctan2(yy - c, xx - c) + float(rng.uniform(0, 2 * np.pi))
        radius = (0.22 + 0.26 * (0.5 + 0.5 * np.cos(5 * ang)) ** 2) * s
        alpha = np.clip((radius - r) / 2.0 + 0.5, 0.0, 1.0)
        speck = cv2.GaussianBlur(rng.random((s, s)).astype(np.float32), (0, 0), 1.2)
        img = (0.55 + 0.9 * (speck - 0.5))[..., None] * np.array([170, 60, 200], np.float32)
    return np.clip(img, 0, 255).astype(np.float32), alpha.astype(np.float32)


class MixedScene:
    """A mixed scene rendered frame by frame on demand.

    Parameters
    ----------
    config : MixedSceneConfig, optional
        All parameters; keyword arguments override its fields.

    Attributes
    ----------
    config : MixedSceneConfig
    known_class : str
        COCO class name of the known object (``"person"`` or ``"cat"``).
    known_world_xy, unknown_world_xy : ndarray, shape (2,), float64, or None
        Object centres in world pixels (None when the object is left out).

    Examples
    --------
    >>> scene = MixedScene(n_frames=4, onset=2, image_wh=(320, 240), known_size_px=96, unknown_size_px=48)
    >>> [(bool(f.known_mask.any()), bool(f.unknown_mask.any())) for f in scene]
    [(False, False), (False, False), (True, True), (True, True)]
    """

    def __init__(self, config: MixedSceneConfig | None = None, **overrides) -> None:
        cfg = config if config is not None else MixedSceneConfig()
        if overrides:
            cfg = replace(cfg, **overrides)
        self.config = cfg
        self.known_class = KNOWN_OBJECTS[cfg.known]
        rng = np.random.default_rng(cfg.seed)
        w, h = cfg.image_wh
        n = cfg.n_frames
        t = np.arange(n, dtype=np.float64)
        phase = rng.uniform(0, 2 * math.pi, 2)
        period = rng.uniform(30, 50, 2)
        dx, dy = (float(v) for v in cfg.drift_px)
        margin = cfg.wobble_px + 4
        span_x, span_y = abs(dx) * max(n - 1, 0), abs(dy) * max(n - 1, 0)
        self.world_wh = (int(math.ceil(w + span_x + 2 * margin)), int(math.ceil(h + span_y + 2 * margin)))
        # top-left corner of the view in the world, per frame
        x0 = margin if dx >= 0 else margin + span_x
        y0 = margin if dy >= 0 else margin + span_y
        self._ox = x0 + dx * t + cfg.wobble_px * np.sin(2 * math.pi * t / period[0] + phase[0])
        self._oy = y0 + dy * t + cfg.wobble_px * np.sin(2 * math.pi * t / period[1] + phase[1])
        floor = _floor(cfg.texture, self.world_wh, rng)
        k_img, k_alpha = _known_sprite(cfg.known, cfg.known_size_px)
        u_img, u_alpha = _unknown_sprite(cfg.unknown, cfg.unknown_size_px, rng)
        self.known_world_xy, self.unknown_world_xy = self._place(k_alpha.shape, u_alpha.shape, rng)
        world_h, world_w = floor.shape[:2]
        self._alpha_k = np.zeros((world_h, world_w), np.float32)
        self._alpha_u = np.zeros((world_h, world_w), np.float32)
        layers = {}
        for key, xy, img, alpha, out in (
            ("k", self.known_world_xy, k_img, k_alpha, self._alpha_k),
            ("u", self.unknown_world_xy, u_img, u_alpha, self._alpha_u),
        ):
            if xy is None:
                continue
            sh, sw = alpha.shape
            px, py = int(round(xy[0] - sw / 2)), int(round(xy[1] - sh / 2))
            out[py : py + sh, px : px + sw] = alpha
            layers[key] = (px, py, img, alpha)
        self._worlds = {}
        for key in ("", "k", "u", "ku"):
            world = floor.copy()
            for part in key:
                if part in layers:
                    px, py, img, alpha = layers[part]
                    sh, sw = alpha.shape
                    a = alpha[..., None]
                    world[py : py + sh, px : px + sw] = a * img + (1 - a) * world[py : py + sh, px : px + sw]
            self._worlds[key] = world

    def _place(self, k_hw: tuple[int, int], u_hw: tuple[int, int], rng: np.random.Generator) -> tuple[np.ndarray | None, np.ndarray | None]:
        """World centres of both objects: in view from the onset to the last frame, apart."""
        cfg = self.config
        w, h = cfg.image_wh
        on, last = cfg.onset, cfg.n_frames - 1
        lo_x = max(self._ox[on], self._ox[last])
        hi_x = min(self._ox[on], self._ox[last]) + w
        lo_y = max(self._oy[on], self._oy[last])
        hi_y = min(self._oy[on], self._oy[last]) + h
        ext_k, ext_u = np.array(k_hw[::-1], float), np.array(u_hw[::-1], float)  # (w, h)
        # the view's sway between onset and last frame: keep a margin
        sway = 2 * cfg.wobble_px + 4

        def draw(ext: np.ndarray) -> np.ndarray:
            lo = np.array([lo_x, lo_y]) + ext / 2 + sway
            hi = np.array([hi_x, hi_y]) - ext / 2 - sway
            if np.any(hi <= lo):
                raise ValueError(
                    "the objects do not stay in view from the onset to the last frame: lower known_size_px, "
                    "unknown_size_px, drift_px or the number of frames after the onset"
                )
            return rng.uniform(lo, hi)

        kxy = uxy = None
        for _ in range(500):
            kxy = draw(ext_k) if cfg.with_known else None
            uxy = draw(ext_u) if cfg.with_unknown else None
            if kxy is None or uxy is None:
                break
            gap = np.abs(kxy - uxy) - (ext_k + ext_u) / 2
            if gap.max() >= _MIN_GAP_PX:
                break
        else:
            raise ValueError(f"cannot place both objects {_MIN_GAP_PX} px apart in the {w}x{h} view for the whole "
                             "sequence: use a larger image_wh, smaller known_size_px / unknown_size_px, a lower "
                             "drift_px or fewer frames after the onset, or show one object (with_known / with_unknown)")
        return kxy, uxy

    # -- geometry -----------------------------------------------------------------------

    def view_origin_xy(self, i: int) -> np.ndarray:
        """World position of the image's top-left corner in frame ``i``, shape (2,), float64."""
        return np.array([self._ox[i], self._oy[i]])

    def world_to_image_xy(self, i: int, xy_world: np.ndarray) -> np.ndarray:
        """World pixel positions, shape (..., 2), to image pixels of frame ``i``."""
        return np.asarray(xy_world, dtype=np.float64) - self.view_origin_xy(i)

    def image_shift(self, i: int) -> np.ndarray:
        """Ground-truth image shift of the scene from frame ``i - 1`` to frame ``i``, shape (2,); zero for frame 0."""
        i = check_int("frame index", i, minimum=0, maximum=self.config.n_frames - 1)
        if i == 0:
            return np.zeros(2)
        return self.view_origin_xy(i - 1) - self.view_origin_xy(i)

    def stamp_ns(self, i: int) -> int:
        return int(round(i * 1e9 / self.config.fps))

    def shift_trajectory(self):
        """The ground-truth image shifts as a :class:`~hybridfocus.egomotion.ShiftTrajectory`."""
        from ..egomotion import ShiftTrajectory

        n = self.config.n_frames
        if n < 2:
            raise ValueError(f"a shift trajectory needs at least two frames; this scene has n_frames={n}")
        shifts = np.array([self.image_shift(i) for i in range(n)]).reshape(n, 2)
        t = np.array([self.stamp_ns(i) * 1e-9 for i in range(n)])
        return ShiftTrajectory(t, shifts[:, 0], shifts[:, 1], name="mixed scene ground truth")

    # -- rendering ----------------------------------------------------------------------

    def objects_visible(self, i: int) -> bool:
        return i >= self.config.onset

    def frame(self, i: int) -> MixedFrame:
        """Render frame ``i`` (0 <= i < n_frames)."""
        import cv2

        cfg = self.config
        i = check_int("frame index", i, minimum=0, maximum=cfg.n_frames - 1)
        w, h = cfg.image_wh
        m = np.float32([[1, 0, -self._ox[i]], [0, 1, -self._oy[i]]])
        vis = self.objects_visible(i)
        key = ("k" if vis and cfg.with_known else "") + ("u" if vis and cfg.with_unknown else "")
        img = cv2.warpAffine(self._worlds[key], m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if cfg.noise_sd > 0:
            img += np.random.default_rng([cfg.seed, i]).standard_normal(img.shape, dtype=np.float32) * np.float32(cfg.noise_sd)
        out = np.clip(img, 0, 255).astype(np.uint8)
        km, um = self.masks(i)
        return MixedFrame(i, self.stamp_ns(i), out, km, um)

    def masks(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth masks (known, unknown) of frame ``i``, each (H, W) bool."""
        import cv2

        cfg = self.config
        w, h = cfg.image_wh
        empty = np.zeros((h, w), bool)
        if not self.objects_visible(i):
            return empty, empty.copy()
        m = np.float32([[1, 0, -self._ox[i]], [0, 1, -self._oy[i]]])
        out = []
        for alpha, present in ((self._alpha_k, cfg.with_known), (self._alpha_u, cfg.with_unknown)):
            out.append(cv2.warpAffine(alpha, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=0.0) > 0.5 if present else empty.copy())
        return out[0], out[1]

    def __len__(self) -> int:
        return self.config.n_frames

    def __iter__(self) -> Iterator[MixedFrame]:
        for i in range(self.config.n_frames):
            yield self.frame(i)
