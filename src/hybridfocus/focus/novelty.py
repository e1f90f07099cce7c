"""Novelty interpreter: per-cell novelty scores -> a gated bottom-up focus (L1, numpy).

The seed thesis's interpreter (:class:`~hybridfocus.focus.PerplexityInterpreter`) thresholds
each frame against statistics that follow the frame itself (μ_t = (μ_{t-1} + x_t)/2), so every
frame has cells above its band and a focus: it cannot say "nothing here is new". This one
calibrates against the *past*:

1. a cell's score is ``log`` of its perplexity (``predictive`` and the other perplexity kinds)
   or the value itself (``surprise``, already in nats, and ``predictive_z``, already a z-score);
2. running location ``m`` and variance ``v`` of the cell scores of earlier frames: per frame
   the median and the scaled median absolute deviation (robust to the few cells that are
   new), plus the frame median's offset from ``m``; exponential forgetting with
   ``memory_frames``; the cells the frame accepts are left out, so something new does not
   raise the bar against itself; started over a warm-up;
3. ``z = (score - m) / sqrt(v)`` per cell; cells with ``z > cell_z`` are accepted and grouped
   4-connected (:func:`~hybridfocus.focus.interpreter.group_cells`, as the thesis interpreter's);
4. the frame's **novelty** is the largest ``z`` of the frame; the best group (by its ``z`` mass,
   the sum of its cells' z) becomes the focus only when the novelty reaches ``gate_z``.
   Otherwise the focus is ``none`` and no group is offered to the hybrid focus.
5. optionally (``isolation_z``, off by default) the novelty also asks the peak to stand alone:
   its **isolation** is the peak z minus the largest z outside the peak's own group (the
   4-connected accepted cells around the peak cell, widened by one cell all round), so a large
   object (one group of many cells) keeps its isolation while a broad rise or several
   separate peaks lose theirs. The novelty is then ``min(peak, isolation + gate_z - isolation_z)``:
   it reaches ``gate_z`` only when the peak reaches ``gate_z`` and the isolation ``isolation_z``.

The groups are :class:`~hybridfocus.focus.FocusGroup` objects whose volumes are z-scores, so
the hybrid focus consumes them as it consumes the thesis interpreter's.
"""

from __future__ import annotations

import math

import numpy as np

from .._stats import median
from .._validation import check_int, check_nonneg, check_positive
from ..geometry import cell_centres_xy_px
from ..types import FocusPoint, PerplexityMap
from .interpreter import Interpretation, core_box_xyxy_px, core_cells, group_cells, label_4connected

__all__ = ["NoveltyInterpreter", "score_of_map", "peak_isolation"]


def score_of_map(pmap: PerplexityMap) -> np.ndarray:
    """Cell scores, float64 (rows, cols): log perplexity, or the surprise / predictive_z value itself; NaN without words."""
    v = pmap.values.astype(np.float64)
    if pmap.kind in ("surprise", "predictive_z"):
        return v
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.log(v)
    out[~np.isfinite(out)] = np.nan
    return out


def peak_isolation(z: np.ndarray, accepted: np.ndarray) -> float:
    """Peak z minus the largest z outside the peak's group (its 4-connected accepted cells, widened by one cell).

    Parameters
    ----------
    z : ndarray, shape (rows, cols), float
        Cell z-scores (NaN cells take no part).
    accepted : ndarray, shape (rows, cols), bool
        Accepted cells (``z > cell_z``).

    Returns
    -------
    float
        ``+inf`` when no finite cell lies outside the group, ``-inf`` without finite cells.
    """
    ok = np.isfinite(z)
    if not ok.any():
        return -math.inf
    zz = np.where(ok, z, -np.inf)
    r, c = np.unravel_index(int(np.argmax(zz)), z.shape)
    peak = float(zz[r, c])
    region = np.zeros(z.shape, bool)
    acc = np.asarray(accepted, bool) & ok
    if acc[r, c]:
        labels, _ = label_4connected(acc)
        region = labels == labels[r, c]
    else:
        region[r, c] = True
    rest = max_outside(z, region)
    return peak - rest if math.isfinite(rest) else math.inf


def max_outside(z: np.ndarray, region: np.ndarray) -> float:
    """The largest finite z outside ``region`` widened by one cell (8-neighbourhood).

    Parameters
    ----------
    z : ndarray, shape (rows, cols), float
    region : ndarray, shape (rows, cols), bool

    Returns
    -------
    float
        ``-inf`` when no finite cell lies outside.
    """
    region = np.asarray(region, bool)
    grown = region.copy()
    grown[1:, :] |= region[:-1, :]
    grown[:-1, :] |= region[1:, :]
    g2 = grown.copy()
    g2[:, 1:] |= grown[:, :-1]
    g2[:, :-1] |= grown[:, 1:]
    rest = z[~g2 & np.isfinite(z)]
    return float(rest.max()) if rest.size else -math.inf


def _peak_centroid(cells: np.ndarray, z: np.ndarray, radius: int, cell_size_px: int,
                   image_wh: tuple[int, int] | None) -> np.ndarray:
    """The z-weighted centroid (x, y px) of the group ``cells`` (n, 2) within ``radius`` cells of its peak."""
    near = core_cells(cells, z, radius)
    rr, cc = near[:, 0], near[:, 1]
    w = z[rr, cc]
    w = w if np.all(np.isfinite(w)) and w.sum() > 0 else np.ones(rr.size)
    centres = cell_centres_xy_px(rr, cc, cell_size_px, image_wh)
    return (centres * w[:, None]).sum(axis=0) / w.sum()


def _robust_location_scale(vals: np.ndarray) -> tuple[float, float]:
    """Median and 1.4826 x median absolute deviation (the standard deviation for normal data)."""
    med = median(vals)
    return med, 1.4826 * median(np.abs(vals - med))


class NoveltyInterpreter:
    """Turn a stream of per-cell novelty maps into a gated focus.

    Parameters
    ----------
    gate_z : float
        A frame has a focus only when its largest cell z-score reaches this (default 5, as the ``novelty`` preset).
    cell_z : float
        Cells above this z-score are accepted and grouped (default 2).
    memory_frames : float
        Time constant, in frames, of the running statistics (default 50).
    warmup_s : float
        Stream time that only gathers statistics (default 1 s).
    warmup_frames : int
        At least this many maps in the warm-up (default 3).
    warmup_max_frames : int, optional
        The warm-up ends after this many maps even before ``warmup_s`` has passed: what the
        statistics need is a number of maps, and at 50 frames/s a second is twice what 25 give
        (the novelty preset: 25; None: the time alone).
    min_sigma : float
        Floor of the running standard deviation, nats (default 0.05).
    image_wh : (width, height), optional
        Image size, to clip border cells.
    isolation_z : float, optional
        When given, a frame has a focus only when, besides its peak reaching ``gate_z``, the
        peak's isolation (:func:`peak_isolation`) reaches this; the novelty becomes
        ``min(peak, isolation + gate_z - isolation_z)``. Default None: the peak alone (step 4).
    focus_radius_cells : int, optional
        The focus point is the z-weighted centroid of the chosen group's cells within this many
        cells (Chebyshev) of the group's peak cell, not of the whole group: a group that spreads
        over a large part of the view (a channel raised over a misregistered region, an object
        with its wake) is focused where it stands out most (None: the whole group's centroid).
        The region and box stay the whole group's.
    defer_focus : bool
        Leave the groups and the focus to the caller even when the gate is open (the result's
        focus is ``none``; :meth:`focus_of` gives them): a channel whose frame decision is taken
        elsewhere (:func:`~hybridfocus.focus.change.sum_channels`) spares the grouping.

    Attributes
    ----------
    mean_, sigma_ : float
        Running statistics of the cell scores (NaN before the warm-up ends).
    n_maps_ : int
        Maps seen.
    last_ : Interpretation or None
        The result for the latest map.
    """

    def __init__(
        self,
        gate_z: float = 5.0,
        cell_z: float = 2.0,
        memory_frames: float = 50.0,
        warmup_s: float = 1.0,
        warmup_frames: int = 3,
        min_sigma: float = 0.05,
        warmup_max_frames: int | None = None,
        image_wh: tuple[int, int] | None = None,
        isolation_z: float | None = None,
        focus_group: str = "mass",
        defer_focus: bool = False,
        focus_radius_cells: int | None = None,
    ) -> None:
        self.gate_z = gate_z
        self.cell_z = cell_z
        self.memory_frames = memory_frames
        self.warmup_s = warmup_s
        self.warmup_frames = warmup_frames
        self.warmup_max_frames = warmup_max_frames
        self.min_sigma = min_sigma
        self.image_wh = image_wh
        self.isolation_z = isolation_z
        self.focus_group = focus_group
        self.defer_focus = bool(defer_focus)
        self.focus_radius_cells = focus_radius_cells
        self._validate()
        self.reset()

    def _validate(self) -> None:
        for name in ("gate_z", "cell_z"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)}")
        if float(self.gate_z) < float(self.cell_z):
            raise ValueError(f"gate_z={self.gate_z} must be >= cell_z={self.cell_z}: the gate keeps the accepted cells' best")
        check_positive("memory_frames", self.memory_frames)
        if float(self.memory_frames) < 1.0:
            raise ValueError(f"memory_frames must be >= 1, got {self.memory_frames}")
        check_nonneg("warmup_s", self.warmup_s)
        check_int("warmup_frames", self.warmup_frames, minimum=1)
        if self.warmup_max_frames is not None:
            check_int("warmup_max_frames", self.warmup_max_frames, minimum=1)
        check_positive("min_sigma", self.min_sigma)
        if self.focus_group not in ("mass", "peak"):
            raise ValueError(f"focus_group must be 'mass' or 'peak', got {self.focus_group!r}")
        if self.focus_radius_cells is not None:
            check_int("focus_radius_cells", self.focus_radius_cells, minimum=0)
        if self.isolation_z is not None and not math.isfinite(float(self.isolation_z)):
            raise ValueError(f"isolation_z must be finite or None, got {self.isolation_z}")

    def reset(self) -> "NoveltyInterpreter":
        """Forget the statistics (start a new warm-up)."""
        self.mean_ = math.nan
        self.sigma_ = math.nan
        self.n_maps_ = 0
        self.last_: Interpretation | None = None
        self._t0_ns: int | None = None
        self._warm_vals: list[np.ndarray] = []
        self._warm = False
        self._var = math.nan
        return self

    @property
    def warmed_up_(self) -> bool:
        return self._warm

    def _learn(self, vals: np.ndarray) -> None:
        if vals.size == 0:
            return
        r = 1.0 / float(self.memory_frames)
        m, sd = _robust_location_scale(vals)
        # spread within the frame plus the frame's offset from the running mean
        v = sd * sd + (m - self.mean_) ** 2
        self.mean_ += r * (m - self.mean_)
        self._var += r * (v - self._var)
        self.sigma_ = max(math.sqrt(max(self._var, 0.0)), float(self.min_sigma))

    def interpret(self, pmap: PerplexityMap) -> Interpretation:
        """Update the statistics with one map and return its groups, focus and novelty.

        Parameters
        ----------
        pmap : PerplexityMap
            Per-cell scores of one frame (NaN cells hold no words).

        Returns
        -------
        Interpretation
            ``volume`` holds the cells' z-scores, ``band`` is ``(cell_z, gate_z)`` in z units
            and ``novelty`` the frame's largest z (with ``isolation_z``: that capped by the
            isolation, see the class; NaN during the warm-up).
        """
        if not isinstance(pmap, PerplexityMap):
            raise TypeError(f"pmap must be a PerplexityMap, got {type(pmap).__name__}")
        return self.interpret_scores(score_of_map(pmap), pmap.cell_size_px, pmap.stamp_ns)

    def interpret_scores(self, score: np.ndarray, cell_size_px: int, stamp_ns: int) -> Interpretation:
        """:meth:`interpret` for cell scores already on the interpreter's scale (a log or a z).

        Parameters
        ----------
        score : ndarray, shape (rows, cols), float
            Per-cell scores, NaN for cells without one (e.g. the log of the change map of
            :class:`~hybridfocus.focus.change.AlignedChange`).
        cell_size_px : int
            Cell edge, pixels.
        stamp_ns : int
            Timestamp of the frame the scores describe.

        Returns
        -------
        Interpretation
        """
        score = np.asarray(score, dtype=np.float64)
        if score.ndim != 2:
            raise ValueError(f"score must be a 2-D cell map, got shape {score.shape}")
        ok = np.isfinite(score)
        vals = score[ok]
        self.n_maps_ += 1
        if self._t0_ns is None:
            self._t0_ns = stamp_ns
        s = int(cell_size_px)
        if not self._warm:
            elapsed_s = (stamp_ns - self._t0_ns) * 1e-9
            no_values_yet = not any(v.size for v in self._warm_vals)
            short = elapsed_s < float(self.warmup_s)
            if short and self.warmup_max_frames is not None and self.n_maps_ > self.warmup_max_frames:
                short = False  # enough maps, whatever the time
            if short or self.n_maps_ <= self.warmup_frames or no_values_yet:
                self._warm_vals.append(vals)
                res = Interpretation(FocusPoint.none(stamp_ns), [], np.zeros(score.shape, bool),
                                     np.full(score.shape, np.nan), warming_up=True, cell_size_px=s)
                self.last_ = res
                return res
            pooled = np.concatenate(self._warm_vals) if self._warm_vals else vals
            self.mean_, sd = _robust_location_scale(pooled)
            self._var = sd * sd
            self._warm_vals = []
            self.sigma_ = max(math.sqrt(self._var), float(self.min_sigma))
            self._warm = True
        z = np.full(score.shape, np.nan)
        z[ok] = (vals - self.mean_) / self.sigma_
        novelty = float(np.nanmax(z)) if ok.any() else -math.inf
        with np.errstate(invalid="ignore"):
            accepted = ok & (z > float(self.cell_z))
        self._learn(score[ok & ~accepted])
        if self.isolation_z is not None and math.isfinite(novelty):
            iso = peak_isolation(z, accepted)
            novelty = min(novelty, iso + float(self.gate_z) - float(self.isolation_z))
        if novelty >= float(self.gate_z) and not self.defer_focus:
            groups, focus = self.focus_of(z, accepted, novelty, s, stamp_ns)
        else:
            groups, focus = [], FocusPoint.none(stamp_ns)
        res = Interpretation(focus, groups, accepted, z, (float(self.cell_z), float(self.gate_z)), warming_up=False,
                             cell_size_px=s, novelty=novelty if math.isfinite(novelty) else math.nan)
        self.last_ = res
        return res

    def focus_of(self, z: np.ndarray, accepted: np.ndarray, novelty: float, cell_size_px: int,
                 stamp_ns: int) -> tuple[list, FocusPoint]:
        """The groups of ``accepted`` cells and the focus they give, whether or not the gate is open.

        Parameters
        ----------
        z : ndarray, shape (rows, cols), float64
            Cell z-scores (NaN: no score).
        accepted : ndarray, shape (rows, cols), bool
        novelty : float
            The focus's score.
        cell_size_px, stamp_ns : int

        Returns
        -------
        (list of FocusGroup, FocusPoint)
            Groups best first; the focus is the first group's (``focus_group="mass"``) or the
            one holding the peak cell (``"peak"``); no focus without groups.
        """
        groups = group_cells(accepted, z, cell_size_px, self.image_wh)
        if not groups:
            return [], FocusPoint.none(stamp_ns)
        best = groups[0]
        if self.focus_group == "peak":
            # the group that holds the peak cell, the cell the gate was decided on
            r, c = np.unravel_index(int(np.argmax(np.where(np.isfinite(z), z, -np.inf))), z.shape)
            best = next((g for g in groups if bool(np.any((g.cells[:, 0] == r) & (g.cells[:, 1] == c)))), best)
        xy = best.centroid_xy_px
        if self.focus_radius_cells is not None:
            xy = _peak_centroid(best.cells, z, int(self.focus_radius_cells), cell_size_px, self.image_wh)
        # the region stays the group (what is kept out of the memories, what the hybrid focus weighs);
        # the box drawn, written and ranged by the LiDAR is its core
        return groups, FocusPoint(xy_px=xy, score=novelty, source="bottom_up", stamp_ns=stamp_ns,
                                  region_cells=best.cells, box_xyxy_px=core_box_xyxy_px(best.cells, z, cell_size_px, self.image_wh))

    def update(self, pmap: PerplexityMap) -> FocusPoint:
        """Stateful-stage form of :meth:`interpret`: return only the focus."""
        return self.interpret(pmap).focus

    def __repr__(self) -> str:
        iso = "" if self.isolation_z is None else f", isolation_z={self.isolation_z}"
        return (f"NoveltyInterpreter(gate_z={self.gate_z}, cell_z={self.cell_z}, memory_frames={self.memory_frames}, "
                f"warmup_s={self.warmup_s}{iso})")
