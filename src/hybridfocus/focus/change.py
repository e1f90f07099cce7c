"""Change between registered frames, per cell (L1, numpy + OpenCV): the second novelty channel.

The place-novelty score (``predictive_z``) compares a cell's *words* with what the place showed
before. What the words do not resolve -- an object coloured like the seabed, one smaller than a
cell, a thing moving through -- can still change the *pixels* of its place from one frame to the
next. :class:`AlignedChange` measures that: the previous grey image, shifted by the image motion
between the frames (the shift the pipeline's registration estimates), is subtracted from the
current one, and each cell gets the mean absolute difference over the pixels both frames cover.

A camera that moves, lighting that flickers and things that always move (fish in a tank, a plant
in the current, a fan) change pixels all the time, and what always changes is not new. So the
change is judged *at its place* first (:class:`PlaceHabituation`: the log change minus what this
place of the registered common frame usually shows, an exponential average; a place seen for
the first time is judged against the scene's usual level), and then calibrated like the place
score, by its own :class:`~hybridfocus.focus.novelty.NoveltyInterpreter` (z-scored against the
running robust statistics of earlier frames, the same gate and isolation).
:func:`combine_channels` picks, per frame, the channel that stands out most.
"""

from __future__ import annotations

import numpy as np

from .._stats import median
from .._validation import check_int, check_real
from ._vote import combine_channels, mask_interpretation, sum_channels
from .interpreter import Interpretation

__all__ = ["AlignedChange", "ChangeChannel", "PlaceHabituation", "cell_means", "combine_channels", "sum_channels"]


def cell_means(values: np.ndarray, valid: np.ndarray, cell_px: int, shape: tuple[int, int],
               min_fraction: float = 0.0) -> np.ndarray:
    """Mean of ``values`` over the ``valid`` pixels of each ``cell_px`` square cell.

    Parameters
    ----------
    values : ndarray, shape (H, W), float
    valid : ndarray, shape (H, W), bool
    cell_px : int
        Cell edge in pixels of ``values``.
    shape : (int, int)
        (rows, cols) of the cell grid; cells past the image are NaN.
    min_fraction : float
        A cell needs more than this fraction of its ``cell_px**2`` pixels valid (0: any).

    Returns
    -------
    ndarray, shape (rows, cols), float64
        NaN where a cell has no valid pixel (or too few).
    """
    rows, cols = shape
    h, w = values.shape
    s = int(cell_px)
    if h == rows * s and w == cols * s:  # whole cells: an area resize is the block mean, fast
        import cv2

        ok = valid.astype(np.float32)
        total = cv2.resize(np.where(valid, values, 0.0).astype(np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
        frac = cv2.resize(ok, (cols, rows), interpolation=cv2.INTER_AREA)
        out = np.full((rows, cols), np.nan)
        np.divide(total, frac, out=out, where=frac > min_fraction)
        return out
    ph, pw = rows * s, cols * s
    v = np.zeros((ph, pw))
    m = np.zeros((ph, pw))
    hh, ww = min(h, ph), min(w, pw)
    ok = valid[:hh, :ww]
    v[:hh, :ww] = np.where(ok, values[:hh, :ww], 0.0)
    m[:hh, :ww] = ok
    total = v.reshape(rows, s, cols, s).sum(axis=(1, 3))
    count = m.reshape(rows, s, cols, s).sum(axis=(1, 3))
    out = np.full((rows, cols), np.nan)
    np.divide(total, count, out=out, where=count > min_fraction * s * s)
    return out


class AlignedChange:
    """Per-cell change between a frame and the previous one, aligned by the image motion.

    Parameters
    ----------
    cell_size_px : int
        Cell edge in full-resolution pixels (the topic model's cells).
    downscale : int
        The images are reduced by this factor first (area average): speed, and less of the
        aliasing a sub-pixel misregistration leaves on fine texture.
    blur_px : float
        Gaussian blur (sigma, pixels of the reduced image) of both images before the difference.
    envelope_px : int
        A pixel changes by how far it lies outside the range (min..max) of the aligned previous
        image within this many reduced pixels around it; 0: the plain absolute difference.
    gain : bool
        Scale the aligned previous image to the current one's mean brightness first (exposure
        flicker, auto-gain). Off by default: on the development split of ``bench/novelty.py``
        it lost half of the visp arm's frames and nearly doubled the idtracker control's foci
        (a fixed camera's mean moves with what moves in it).
    min_size_px : int
        Leave out changes smaller than this (full-resolution pixels across): a grey opening of the
        difference image by a square of ``round(min_size_px / downscale)`` reduced pixels, so
        that a drifting speck (marine snow, sensor noise) and the one-pixel lines a residual
        misregistration leaves along high-contrast edges are no change; 0: off. Off by default:
        12 px on the development split's reef strata gave normal 0.46 -> 0.43, camouflaged 0.07 ->
        0.10, the control unchanged at 0.09.
    speck_px : int
        A grey opening of the full-resolution frame by a square of this many pixels, before it is
        reduced (every channel of a colour frame): bright specks smaller than the square (marine
        snow lit by the lamp, backscatter, hot pixels) are gone before anything compares the frame
        with earlier ones, while what is larger keeps its shape but for its thinnest bright
        details; 0 or 1: off. Off here; the novelty preset's pipeline uses 3 (development split
        of ``bench/novelty.py``, reef strata, whose water carries drifting snow: normal 0.79 ->
        0.90, camouflaged 0.35 -> 0.41; 5: 0.91 / 0.47, but with it the hybrid focus of
        ``bench/hybrid.py`` lay on a known object in 0.056 of its mixed frames, 0.025 with 3).

    Notes
    -----
    ``update(image_bgr, shift_px)`` takes ``shift_px`` as the pipeline's ego-motion gives it: a
    scene point at x in the previous image is at x + shift in this one.
    """

    def __init__(self, cell_size_px: int = 32, downscale: int = 4, blur_px: float = 0.0, envelope_px: int = 0,
                 gain: bool = False, min_size_px: int = 0, speck_px: int = 0) -> None:
        self.cell_size_px = check_int("cell_size_px", cell_size_px, minimum=1)
        self.speck_px = check_int("speck_px", speck_px, minimum=0)
        self.min_size_px = check_int("min_size_px", min_size_px, minimum=0)
        self.downscale = check_int("downscale", downscale, minimum=1)
        self.blur_px = float(blur_px)
        #: also reduce the frame's chromaticities (:attr:`chroma_`), for the background channel
        self.with_chroma = False
        self.envelope_px = check_int("envelope_px", envelope_px, minimum=0)
        self.gain = bool(gain)
        if not self.blur_px >= 0:
            raise ValueError(f"blur_px must be >= 0, got {blur_px}")
        self.reset()

    def reset(self) -> "AlignedChange":
        """Forget the previous frame."""
        self._prev: np.ndarray | None = None
        #: the latest frame's chromaticities (2, h, w) when ``with_chroma`` and it is in colour
        self.chroma_: np.ndarray | None = None
        return self

    @property
    def grey_(self) -> np.ndarray | None:
        """The latest frame's reduced grey image (float32, the one :meth:`update` compared), or None."""
        return self._prev

    def _grey(self, image_bgr: np.ndarray) -> np.ndarray:
        import cv2

        self.chroma_ = None
        if self.speck_px > 1:
            image_bgr = cv2.morphologyEx(image_bgr, cv2.MORPH_OPEN, np.ones((self.speck_px, self.speck_px), np.uint8))
        if self.with_chroma and image_bgr.ndim == 3 and image_bgr.shape[2] == 3 and image_bgr.dtype == np.uint8:
            from ._chroma import grey_and_chroma

            # one pass over the frame for both (the background's colour planes)
            g, self.chroma_ = grey_and_chroma(image_bgr, self.downscale)
        else:
            g = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)
            f = self.downscale
            if f > 1:
                g = cv2.resize(g, (max(1, g.shape[1] // f), max(1, g.shape[0] // f)), interpolation=cv2.INTER_AREA)
            g = g.astype(np.float32)
        # smoother than the blur a sub-pixel shift's interpolation adds, so that a shift of a
        # fraction of a pixel does not make all texture "change"
        return cv2.GaussianBlur(g, (0, 0), self.blur_px) if self.blur_px > 0 else g

    def update(self, image_bgr: np.ndarray, shift_px: np.ndarray | tuple[float, float]) -> np.ndarray | None:
        """The change map of this frame against the previous one.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
        shift_px : array-like, shape (2,)
            (dx, dy) image shift from the previous frame to this one, full-resolution pixels.

        Returns
        -------
        ndarray, shape (ceil(H / cell), ceil(W / cell)), float64, or None
            Mean absolute grey difference (0-255) per cell over the pixels both frames cover
            (NaN where none); None for the first frame or after a change of image size.
        """
        import cv2

        h, w = image_bgr.shape[:2]
        cur = self._grey(image_bgr)
        prev, self._prev = self._prev, cur
        if prev is None or prev.shape != cur.shape:
            return None
        f = self.downscale
        dx, dy = (float(v) / f for v in np.asarray(shift_px, dtype=np.float64).reshape(2))
        gh, gw = cur.shape
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        aligned = cv2.warpAffine(prev, m, (gw, gh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        covered = cv2.warpAffine(np.ones_like(prev), m, (gw, gh), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT) > 0.999
        if self.gain and covered.any():
            # exposure flicker and auto-gain scale every pixel: match the previous image's mean
            # over the pixels both cover, so that a global change of brightness is no change
            ma = float(aligned[covered].mean())
            if ma > 1e-6:
                aligned = aligned * (float(cur[covered].mean()) / ma)
        if self.envelope_px > 0:
            # the difference to the range the previous image spans around the pixel: a
            # misregistration of up to envelope_px (a sub-pixel jitter of the shift estimate, on
            # texture) is no change, a new thing outside that range is
            k = np.ones((2 * self.envelope_px + 1,) * 2, np.uint8)
            diff = np.maximum(np.maximum(cur - cv2.dilate(aligned, k), cv2.erode(aligned, k) - cur), 0.0)
            covered = cv2.erode(covered.astype(np.uint8), k) > 0
        else:
            diff = np.abs(cur - aligned)
        k = int(round(self.min_size_px / f))
        if k > 1:
            # the uncovered border is no change, so that the opening does not carry it inwards
            diff = cv2.morphologyEx(np.where(covered, diff, 0.0).astype(np.float32), cv2.MORPH_OPEN,
                                    np.ones((k, k), np.uint8), borderType=cv2.BORDER_REPLICATE)
        s = self.cell_size_px
        shape = (-(-h // s), -(-w // s))
        return cell_means(diff, covered, max(1, s // f), shape)


class PlaceHabituation:
    """What a place usually changes by, in the registered common frame, and the excess over it.

    Parameters
    ----------
    rate : float
        Weight of a new observation in a place's exponential averages (0 < rate <= 1); about
        ``1 / rate`` frames to get used to something that keeps changing.
    flagged_rate : float
        The rate's factor for the cells :meth:`learn` is told were flagged (0..1): what is
        flagged as new stays new longer (as the place memory leaves a focus out), and something
        that keeps changing at one place is still got used to, ``1 / flagged_rate`` times slower.
    grid_cells : int
        The places live on a torus of this many cells a side: a place this far from another
        shares its averages (a camera that has moved that far has long forgotten it).

    Notes
    -----
    Cell (r, c) of a frame with origin ``origin_px`` (the pipeline's accumulated ego-motion: a
    pixel x of the frame is at x + origin in the common frame) is the place
    ``round(origin / cell) + (c, r)``. Each place keeps an exponential mean m of its score and an
    exponential mean a of its absolute deviation; the excess of a new score x is
    ``(x - m) / (1.2533 max(a, mad))`` (1.2533 a is the standard deviation for normal scores;
    ``mad`` the frame's median absolute deviation of the scores, so that no place is judged more
    strictly than the frame's own spread), and a place where something swings or flickers
    (large a) is not flagged for it while a quiet place is. The absolute deviation, not the
    squared one: one large change raises a by ``rate`` times the change, a squared average would
    raise the scale by ``sqrt(rate)`` times it and stop seeing the object after its first frame
    at the place. A place seen for the first time starts at the frame's median and MAD: what
    moves into view is judged against the scene, not against itself.
    """

    def __init__(self, rate: float = 0.01, flagged_rate: float = 0.1, grid_cells: int = 256) -> None:
        rate, flagged_rate = float(rate), float(flagged_rate)
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"rate must be in (0, 1], got {rate}")
        if not 0.0 <= flagged_rate <= 1.0:
            raise ValueError(f"flagged_rate must be in [0, 1], got {flagged_rate}")
        self.rate = rate
        self.flagged_rate = flagged_rate
        self.grid_cells = check_int("grid_cells", grid_cells, minimum=8)
        self.reset()

    def reset(self) -> "PlaceHabituation":
        """Forget every place."""
        n = self.grid_cells
        # places wrap around a grid_cells x grid_cells torus: a place that far away is forgotten
        self._mean = np.zeros((n, n))
        self._dev = np.zeros((n, n))
        self._seen = np.zeros((n, n), bool)
        return self

    def _places(self, x: np.ndarray, origin_px: np.ndarray | None, cell_px: int):
        if x.ndim != 2 or max(x.shape) > self.grid_cells:
            raise ValueError(f"score must be a cell map of at most {self.grid_cells} cells a side, got shape {x.shape}")
        ok = np.isfinite(x)
        vals = x[ok]
        if not vals.size:
            return None
        med = median(vals)
        mad = max(median(np.abs(vals - med)), 1e-3)
        ox, oy = (0, 0) if origin_px is None else (int(round(float(v) / cell_px)) for v in np.asarray(origin_px).reshape(2))
        rr, cc = np.nonzero(ok)
        n = self.grid_cells
        key = ((rr + oy) % n, (cc + ox) % n)
        seen = self._seen[key]
        m = np.where(seen, self._mean[key], med)
        dev = np.where(seen, self._dev[key], mad)
        return rr, cc, key, vals, m, dev, mad

    def score(self, score: np.ndarray, origin_px: np.ndarray | None, cell_px: int) -> np.ndarray:
        """The excess of ``score`` over each place's usual values (nothing is learned).

        Parameters
        ----------
        score : ndarray, shape (rows, cols), float
            Per-cell scores (e.g. the log change), NaN where none; rows, cols <= ``grid_cells``.
        origin_px : array-like, shape (2,), or None
            The frame's origin in the common frame, pixels (None: a fixed camera, origin 0).
        cell_px : int
            Cell edge, pixels.

        Returns
        -------
        ndarray, shape (rows, cols), float64
            ``(score - m) / (1.2533 max(a, mad))`` (NaN where ``score`` is NaN).
        """
        x = np.asarray(score, dtype=np.float64)
        out = np.full(x.shape, np.nan)
        got = self._places(x, origin_px, cell_px)
        if got is not None:
            rr, cc, _, vals, m, dev, mad = got
            out[rr, cc] = (vals - m) / (1.2533 * np.maximum(dev, mad))
        return out

    def learn(self, score: np.ndarray, origin_px: np.ndarray | None, cell_px: int, flagged: np.ndarray | None = None) -> None:
        """Update the places a frame showed with its scores.

        Parameters
        ----------
        score, origin_px, cell_px
            As for :meth:`score`.
        flagged : ndarray, shape (rows, cols), bool, optional
            Cells flagged as new: they are learned at ``rate * flagged_rate``.
        """
        x = np.asarray(score, dtype=np.float64)
        got = self._places(x, origin_px, cell_px)
        if got is None:
            return
        rr, cc, key, vals, m, dev, _ = got
        a = np.full(vals.shape, self.rate)
        if flagged is not None:
            a[np.asarray(flagged, bool)[rr, cc]] *= self.flagged_rate
        d = vals - m
        self._mean[key] = m + a * d
        self._dev[key] = dev + a * (np.abs(d) - dev)
        self._seen[key] = True

    def update(self, score: np.ndarray, origin_px: np.ndarray | None, cell_px: int) -> np.ndarray:
        """:meth:`score`, then :meth:`learn` the frame with nothing flagged."""
        out = self.score(score, origin_px, cell_px)
        self.learn(score, origin_px, cell_px)
        return out


class ChangeChannel:
    """The change channel as the pipeline runs it: per frame :meth:`observe`, then :meth:`combine`.

    Parameters
    ----------
    interpreter : NoveltyInterpreter
        A fresh interpreter for the change (the pipeline passes a copy of its own: the same
        gate, isolation and cell z).
    cell_size_px : int
        The topic model's cell edge.
    habituation : float
        :class:`PlaceHabituation` rate (0: the log change is interpreted as it is).
    flagged_rate, envelope_px, blur_px, gain, min_size_px
        :class:`PlaceHabituation` and :class:`AlignedChange` parameters.
    gate_z : float, optional
        The change channel's own gate (default: the interpreter's, the place channel's).
    combine : {"max", "sum"}
        How the channels make the frame's decision: the one that stands out most
        (:func:`combine_channels`) or the sum of both (:func:`sum_channels`, gated at
        ``sum_gate_z``; the channel's interpreters are then set to ``defer_focus``, since the
        sum groups the cells of the channel that gives the focus only).
    sum_gate_z : float
        The gate on the sum (``combine="sum"``).
    background : bool
        Also run the background channel (:class:`~hybridfocus.focus.background.BackgroundMosaic`,
        with its own copy of ``interpreter``): the frame against what its places looked like
        before, so that what appeared and stays still is new for tens of frames, not one. Needs
        ``combine="sum"``; it votes with its novelty's excess over ``background_offset_z``.
    background_offset_z : float
        The background channel's vote is ``max(novelty - background_offset_z, 0)`` (its
        deviations are in units of a pixel's own noise). The novelty preset's 1 with the place
        channel's 1.5 (``place_offset_z``) were chosen on the development split of
        ``bench/novelty.py`` and ``bench/hybrid.py``: most frames with nothing new that opened the
        gate were the place channel's, most frames it missed an object in stood out in the
        background channel alone (docs/running.md, twelfth round).
    agree_cells : int
        :func:`sum_channels`' ``agree_cells`` (-1: the channels' novelties add wherever they are).
    place_offset_z : float
        The place channel's vote in the sum is ``max(novelty - place_offset_z, 0)`` (default 0).
    image_habituation : bool
        Also habituate per image cell (a second :class:`PlaceHabituation` with no origin, at
        the full rate) and take the smaller of the two excesses. Off by default: on the
        development split of ``bench/novelty.py`` it cost reef normal 0.46 -> 0.38 and the visp
        arm 0.41 -> 0.28 for the reef control 0.09 -> 0.06.
    """

    def __init__(self, interpreter, cell_size_px: int, *, habituation: float = 0.01, flagged_rate: float = 0.1,
                 envelope_px: int = 0, blur_px: float = 0.0, gain: bool = False, min_size_px: int = 0,
                 image_habituation: bool = False, gate_z: float | None = None, combine: str = "max",
                 sum_gate_z: float = 6.0, background: bool = False, background_offset_z: float = 4.0,
                 agree_cells: int = -1, speck_px: int = 0, place_offset_z: float = 0.0) -> None:
        from copy import deepcopy

        if not callable(getattr(interpreter, "interpret_scores", None)):
            raise ValueError(f"the change channel needs the novelty interpreter (calibrated gate), got {type(interpreter).__name__}")
        self.interpreter = interpreter
        # the background channel judges with the place channel's gate (a copy made before gate_z applies)
        self.background_interpreter = deepcopy(interpreter) if background else None
        self.background_offset_z = check_real("background_offset_z", background_offset_z)
        self.place_offset_z = check_real("place_offset_z", place_offset_z)
        if isinstance(agree_cells, bool) or not isinstance(agree_cells, (int, np.integer)) or agree_cells < -1:
            raise ValueError(f"agree_cells must be an int >= -1 (-1: off), got {agree_cells!r}")
        self.agree_cells = int(agree_cells)
        if background and combine != "sum":
            raise ValueError("the background channel votes in the sum of the channels: use combine='sum'")
        if combine == "sum":  # sum_channels groups the cells of the channel that gives the focus only
            for it in (self.interpreter, self.background_interpreter):
                if it is not None:
                    it.defer_focus = True
        self.place_gate_z = float(interpreter.gate_z)
        if combine not in ("max", "sum"):
            raise ValueError(f"combine must be 'max' or 'sum', got {combine!r}")
        self.combine_mode = combine
        self.sum_gate_z = float(sum_gate_z)
        if not np.isfinite(self.sum_gate_z):
            raise ValueError(f"sum_gate_z must be finite, got {sum_gate_z}")
        if gate_z is not None:
            interpreter.gate_z = float(gate_z)
            interpreter._validate()
        self.change = AlignedChange(cell_size_px=cell_size_px, envelope_px=envelope_px, blur_px=blur_px, gain=gain,
                                    min_size_px=min_size_px, speck_px=speck_px)
        self.habituation = PlaceHabituation(rate=habituation, flagged_rate=flagged_rate) if habituation else None
        # what usually changes at an *image* position (the vehicle's own parts in view, a lamp's
        # edge, the border of a lens): a change is new only when it is unusual there too. Learnt
        # at the full rate also where flagged: an artefact fixed in the image is flagged in every
        # frame and would never be got used to at a tenth of it
        self.image_habituation = (PlaceHabituation(rate=habituation, flagged_rate=1.0)
                                  if habituation and image_habituation else None)
        if background:
            from .background import BackgroundMosaic

            self.background = BackgroundMosaic(cell_size_px=cell_size_px, downscale=self.change.downscale)
            self.change.with_chroma = self.background.chroma
        else:
            self.background = None
        self._maps: dict[int, dict] = {}
        self._last_vote: tuple | None = None
        self._n_unregistered = 0

    def reset(self) -> "ChangeChannel":
        """Forget the frames, the places and the interpreter's statistics."""
        self._last_vote: tuple | None = None
        self._maps = {}
        self._n_unregistered = 0
        for stage in (self.interpreter, self.change, self.habituation, self.image_habituation, self.background,
                      self.background_interpreter):
            if stage is not None:
                stage.reset()
        return self

    def observe(self, index: int, image_bgr: np.ndarray, shift_px: np.ndarray, origin_px: np.ndarray | None,
                registered: bool = True) -> None:
        """Measure frame ``index``'s change (kept until the frame is described, one step later).
        A frame not ``registered`` (its ego-motion not trusted: a turn) has no change and no
        background score, and the background does not learn it; the places' background starts
        again from the next registered frame: the chain of shifts that placed them broke."""
        self._maps = {k: v for k, v in self._maps.items() if k >= index - 1}
        cmap = self.change.update(image_bgr, shift_px)  # also when unregistered: the next frame is compared with it
        self._n_unregistered = 0 if registered else self._n_unregistered + 1
        if not registered:
            if self.background is not None and self._n_unregistered == 1:
                self.background.reset()
            self._maps[index] = {"change": None, "origin": origin_px, "background": None}
            return
        bmap = None
        if self.background is not None:
            h, w = image_bgr.shape[:2]
            s = self.change.cell_size_px
            bmap = self.background.update(self.change.grey_, origin_px, shape=(-(-h // s), -(-w // s)),
                                          chroma=self.change.chroma_)
        with np.errstate(invalid="ignore"):
            self._maps[index] = {"change": None if cmap is None else np.log1p(cmap), "origin": origin_px,
                                 "background": None if bmap is None else np.log1p(bmap)}

    def revote(self, mask: np.ndarray) -> tuple[Interpretation, str | None] | None:
        """The last :meth:`combine`'s vote again with the cells of ``mask`` (bool (rows, cols))
        left out of every channel (:func:`mask_interpretation`): what else in the frame is new
        when the focus fell on something already known (the hybrid focus's known objects); each
        channel's novelty is its largest z left, capped by its isolation among the cells left.
        Nothing is learnt. None without a vote to repeat (``combine="max"``, or none yet)."""
        last = self._last_vote
        if last is None:
            return None
        place, change, extra = last
        m = np.asarray(mask, dtype=bool)
        if m.shape != place.accepted.shape:
            raise ValueError(f"mask must have the grid's shape {place.accepted.shape}, got {m.shape}")
        iso = self.interpreter.isolation_z  # the channels' interpreters are copies of one
        return sum_channels(mask_interpretation(place, m, iso), mask_interpretation(change, m, iso), self.sum_gate_z,
                            self.interpreter.focus_of, [(mask_interpretation(i, m, iso), n, o) for i, n, o in extra],
                            self.agree_cells, self.place_offset_z)

    def combine(self, place: Interpretation, frame: int | None, cell_px: int, stamp_ns: int) -> tuple[Interpretation, str | None]:
        """:func:`combine_channels` of the place channel's interpretation of ``frame`` and the
        change of that frame; then learn the frame's places (its focus region at the flagged rate)."""
        got = self._maps.get(frame) if frame is not None else None
        gate, cgate = self.place_gate_z, float(self.interpreter.gate_z)
        extra = []
        if self.background_interpreter is not None:
            bmap = None if got is None else got["background"]
            bint = None
            if bmap is not None and bmap.shape == place.accepted.shape:
                bint = self.background_interpreter.interpret_scores(bmap, cell_px, stamp_ns)
            extra.append((bint, "background", self.background_offset_z))

        def decide(change: Interpretation | None) -> tuple[Interpretation, str | None]:
            if self.combine_mode == "sum":
                self._last_vote = (place, change, extra)
                return sum_channels(place, change, self.sum_gate_z, self.interpreter.focus_of, extra, self.agree_cells,
                                    self.place_offset_z)
            return combine_channels(place, change, gate, cgate)

        if got is None or got["change"] is None or got["change"].shape != place.accepted.shape:
            return decide(None)
        cmap, origin = got["change"], got["origin"]
        hab, cell = self.habituation, self.change.cell_size_px
        img = self.image_habituation
        scores = cmap if hab is None else hab.score(cmap, origin, cell)
        if img is not None:
            scores = np.fmin(scores, img.score(cmap, None, cell))
        out = decide(self.interpreter.interpret_scores(scores, cell_px, stamp_ns))
        if hab is not None:  # learnt now that the focus is known: what is flagged stays new longer
            flagged = np.zeros(cmap.shape, bool)
            cells = out[0].focus.region_cells
            if cells is not None and len(cells):
                flagged[cells[:, 0], cells[:, 1]] = True
            hab.learn(cmap, origin, cell, flagged)
            if img is not None:
                img.learn(cmap, None, cell, flagged)
        return out
