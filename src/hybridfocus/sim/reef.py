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
a novelty detector is not tuned on one generator only.  The seabeds, clutter and sprites are drawn
in :mod:`hybridfocus.sim._reef_art`.  numpy only at import; OpenCV and
scikit-image are imported inside the functions that use them.
"""

from __future__ import annotations

import logging
import math
import numbers
from dataclasses import dataclass, replace
from typing import Iterator, NamedTuple

import numpy as np

from ._reef_art import build_world, lazy_cv2 as _cv2, make_sprite, mask_points

__all__ = ["REEF_ENTRIES", "REEF_OBJECTS", "REEF_PATHS", "REEF_SEABEDS", "ReefConfig", "ReefFrame", "ReefSurvey",
           "make_reef_survey"]

logger = logging.getLogger(__name__)

REEF_SEABEDS = ("sand", "rubble", "seagrass", "coral", "mud")
REEF_OBJECTS = ("fish", "starfish", "knife", "bottle", "litter")
REEF_ENTRIES = ("enter", "appear", "static")
REEF_PATHS = ("straight", "curved", "lawnmower", "varying")
_S_PATH, _S_WORLD, _S_CLUTTER, _S_OBJECT, _S_WATER, _S_NOISE, _S_SNOW = range(1, 8)  # RNG streams
_MAX_WORLD_PX = 40_000_000
_ALPHA_MIN = 0.25  # warped object coverage below this is dropped; the mask is coverage >= this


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
        self._world = build_world(cfg.seabed, cfg.clutter, cfg.image_wh, (wh, ww), _rng(cfg.seed, _S_WORLD),
                                  _rng(cfg.seed, _S_CLUTTER))
        c, s = np.cos(self._yaw), np.sin(self._yaw)
        rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # R(-yaw), (n, 2, 2)
        self._M = np.concatenate([rot, (self._ctr - np.einsum("nij,nj->ni", rot, self._centre))[..., None]], 2)
        self._setup_water()
        self._rgba = None
        self._camo_key, self._camo_rgba = None, None
        self._visible = None
        if cfg.with_object:
            rng = _rng(cfg.seed, _S_OBJECT)
            colour, alpha = make_sprite(cfg.obj, float(cfg.object_size_px), rng)
            self._rgba = np.dstack([colour * alpha[..., None], alpha]).astype(np.float32)
            self._colour, self._alpha = colour, alpha
            self._sc = np.array([(alpha.shape[1] - 1) / 2, (alpha.shape[0] - 1) / 2])
            self._pts = mask_points(alpha)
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

    def _index(self, i) -> int:
        if not _is_int(i) or not 0 <= i < len(self):
            raise IndexError(f"frame index must be an int in 0..{len(self) - 1}, got {i!r}")
        return int(i)

    def frame(self, i: int) -> ReefFrame:
        """Render frame ``i`` (0 <= i < len(self)) as a `ReefFrame`."""
        i = self._index(i)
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
        M = self._M[self._index(i)]
        return np.asarray(xy_px, float) @ M[:, :2].T + M[:, 2]

    def image_shift(self, i: int) -> np.ndarray:
        """Ground-truth motion (dx, dy) px of the seabed at the image centre from frame i - 1 to i ((0, 0) at 0)."""
        i = self._index(i)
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
