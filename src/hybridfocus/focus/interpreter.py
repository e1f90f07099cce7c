"""Perplexity interpreter: from a per-cell perplexity map to a bottom-up focus (L1, numpy only).

The seed thesis (chapter 3) turns a topic-perplexity map into a focus of attention:

1. Each cell with words gets a *volume* ``v = a · ppx``: its area in square pixels (clipped
   at the image border when the image size is known) times its topic perplexity.
2. Cells whose volume falls in the band ``μ + k_lo·σ < v < μ + k_hi·σ`` are *accepted*.
3. Accepted cells are grouped 4-connected (no diagonals).
4. The group with the largest score (perplexity mass by default) is the focus; its
   mass-weighted centroid is published.

Statistics (decided here; the thesis gives only the update rule for μ)
---------------------------------------------------------------------
``x_t`` is the mean volume over the cells of frame t that hold words, and ``s_t`` is the
standard deviation of those volumes (the spatial spread within the frame).

* During the warm-up (``warmup_s`` of stream time, measured from the first map's stamp,
  and at least ``warmup_frames`` maps) the volumes of all cells are pooled:
  ``μ`` and ``σ`` are initialised as the pooled mean and standard deviation. No focus is
  produced during the warm-up.
* After the warm-up, every frame first updates the statistics with that frame,
  ``μ_t = (μ_{t-1} + x_t) / 2`` and ``σ_t² = (σ_{t-1}² + s_t²) / 2``, and then thresholds
  the frame against ``μ_t``, ``σ_t``. ``σ`` is thus a running spatial standard deviation
  that forgets as fast as the running mean does.

Only cells that hold words (finite perplexity) take part; NaN cells are never accepted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_in, check_int, check_nonneg
from ..geometry import cell_areas_px, cell_centres_xy_px, cells_box_xyxy_px
from ..types import FocusPoint, PerplexityMap

__all__ = [
    "FocusGroup",
    "Interpretation",
    "PerplexityInterpreter",
    "ArgmaxSelector",
    "argmax_focus",
    "label_4connected",
    "core_cells",
    "group_cells",
    "cell_areas_px",
    "GROUP_SCORINGS",
]

GROUP_SCORINGS = ("mass", "area", "peak")


# --------------------------------------------------------------------------- helpers


def label_4connected(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Label the 4-connected components of a boolean grid.

    Parameters
    ----------
    mask : ndarray, shape (rows, cols), bool
        Cells to group.

    Returns
    -------
    labels : ndarray, shape (rows, cols), int32
        0 outside ``mask``; components numbered 1..n in raster order of their first cell.
    n : int
        Number of components.
    """
    import cv2

    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D (rows, cols), got shape {m.shape}")
    if m.size == 0:
        return np.zeros(m.shape, dtype=np.int32), 0
    # OpenCV's scan labelling numbers components in raster order of their first cell
    n, labels = cv2.connectedComponents(np.ascontiguousarray(m, dtype=np.uint8), connectivity=4, ltype=cv2.CV_32S)
    return labels, int(n) - 1


def core_box_xyxy_px(cells: np.ndarray, z: np.ndarray, cell_size_px: int, image_wh: tuple[int, int] | None,
                     fraction: float = 1.0 / 3.0) -> np.ndarray:
    """Bounding box (x0, y0, x1, y1 px) of a group's core: its cells scoring at least ``fraction``
    of its peak's z, connected (8-neighbours) to the peak through such cells.

    A group is every connected cell above ``cell_z``; when a young background lifts a whole small
    frame above it, the group's box is the frame, while the core is the thing that stands out.
    ``cells`` (n, 2) int (row, col), ``z`` (rows, cols) float; the group's own box when its peak
    is not positive.
    """
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    w = z[c[:, 0], c[:, 1]].astype(np.float64)
    w[~np.isfinite(w)] = -np.inf
    k = int(np.argmax(w))
    if c.shape[0] < 2 or not np.isfinite(w[k]) or w[k] <= 0:
        return cells_box_xyxy_px(c, cell_size_px, image_wh)
    import cv2

    strong = np.zeros(z.shape, np.uint8)
    keep = w >= fraction * w[k]
    strong[c[keep, 0], c[keep, 1]] = 1
    _, labels = cv2.connectedComponents(strong, connectivity=8, ltype=cv2.CV_32S)
    core = np.argwhere(labels == labels[c[k, 0], c[k, 1]])  # the strong cells connected to the peak
    return cells_box_xyxy_px(core, cell_size_px, image_wh)


def core_cells(cells: np.ndarray, weights: np.ndarray | None, radius: int | None) -> np.ndarray:
    """The cells of a group within ``radius`` cells (Chebyshev) of its peak, the cell of the largest weight.

    Parameters
    ----------
    cells : ndarray, shape (m, 2), int
        (row, col) of the group.
    weights : ndarray, shape (rows, cols), optional
        Per-cell weights (the interpreter's volumes); None or no finite weight in the group: all cells.
    radius : int or None
        None: all cells.

    Returns
    -------
    ndarray, shape (k, 2), int64
        A subset of ``cells`` (all of them when the peak is not defined).
    """
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if radius is None or weights is None or c.shape[0] < 2:
        return c
    rows, cols = weights.shape
    inside = (c[:, 0] >= 0) & (c[:, 0] < rows) & (c[:, 1] >= 0) & (c[:, 1] < cols)
    w = np.full(c.shape[0], -np.inf)
    w[inside] = weights[c[inside, 0], c[inside, 1]]
    w[~np.isfinite(w)] = -np.inf
    if not np.isfinite(w).any():
        return c
    peak = c[int(np.argmax(w))]
    return c[np.abs(c - peak).max(axis=1) <= int(radius)]


# --------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class FocusGroup:
    """One 4-connected group of accepted cells.

    Attributes
    ----------
    cells : ndarray, shape (m, 2), int32
        (row, col) of the group's cells, in raster order.
    mass : float
        Sum of the cells' volumes (px² · perplexity).
    area_px : float
        Sum of the cells' areas, px².
    peak : float
        Largest cell volume.
    score : float
        The value the groups are ranked by (mass, area or peak).
    centroid_xy_px : ndarray, shape (2,), float64
        Volume-weighted centroid of the cell centres, pixels.
    box_xyxy_px : ndarray, shape (4,), float64
        Bounding box of the cells, pixels.
    """

    cells: np.ndarray
    mass: float
    area_px: float
    peak: float
    score: float
    centroid_xy_px: np.ndarray
    box_xyxy_px: np.ndarray

    def to_focus(self, stamp_ns: int, source: str = "bottom_up") -> FocusPoint:
        """This group as a :class:`~hybridfocus.types.FocusPoint`."""
        return FocusPoint(
            xy_px=self.centroid_xy_px,
            score=self.score,
            source=source,
            stamp_ns=stamp_ns,
            region_cells=self.cells,
            box_xyxy_px=self.box_xyxy_px,
        )


@dataclass(frozen=True, eq=False)
class Interpretation:
    """Everything the interpreter derived from one perplexity map.

    Attributes
    ----------
    focus : FocusPoint
        The winning group's focus, or ``FocusPoint.none`` during warm-up / without accepted cells.
    groups : list of FocusGroup
        All groups of accepted cells, best first.
    accepted : ndarray, shape (rows, cols), bool
        Cells inside the band.
    volume : ndarray, shape (rows, cols), float64
        Cell volumes (NaN where the map is NaN).
    band : tuple of float
        (low, high) volume thresholds; (nan, nan) during warm-up.
    warming_up : bool
        True while the statistics are still being initialised.
    cell_size_px : int
        Cell edge length of the map (0 when unknown).
    novelty : float
        The frame's novelty score (:class:`~hybridfocus.focus.novelty.NoveltyInterpreter`: its
        largest cell z-score); NaN for the thesis interpreter and during a warm-up.
    """

    focus: FocusPoint
    groups: list[FocusGroup] = field(default_factory=list)
    accepted: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    volume: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    band: tuple[float, float] = (math.nan, math.nan)
    warming_up: bool = False
    cell_size_px: int = 0
    novelty: float = math.nan


def group_cells(
    accepted: np.ndarray,
    volume: np.ndarray,
    cell_size_px: int,
    image_wh: tuple[int, int] | None = None,
    scoring: str = "mass",
    min_cells: int = 1,
) -> list[FocusGroup]:
    """Group accepted cells 4-connected and rank the groups, best first.

    Parameters
    ----------
    accepted : ndarray, shape (rows, cols), bool
        Cells to group (NaN volumes never take part).
    volume : ndarray, shape (rows, cols), float64
        Per-cell weights: their sum is a group's mass, their maximum its peak, and they weight
        its centroid (uniformly when the mass is not positive).
    cell_size_px : int
        Cell edge length.
    image_wh : (width, height), optional
        Image size, to clip border cells.
    scoring : {"mass", "area", "peak"}
        What the groups are ranked by (ties: larger mass, then raster order of the first cell).
    min_cells : int
        Groups with fewer cells are dropped.

    Returns
    -------
    list of FocusGroup
    """
    if scoring not in ("mass", "area", "peak"):
        raise ValueError(f"scoring must be 'mass', 'area' or 'peak', got {scoring!r}")
    vol = np.asarray(volume, dtype=np.float64)
    acc = np.asarray(accepted, dtype=bool) & np.isfinite(vol)
    labels, n = label_4connected(acc)
    if n == 0:
        return []
    area = cell_areas_px(acc.shape, cell_size_px, image_wh)
    s = cell_size_px
    # every labelled cell once, sorted by label and (stable) in raster order within it: each
    # group is a slice, its cells in the order np.nonzero(labels == lab) gives them
    flat = labels.ravel()
    idx = np.flatnonzero(flat)
    idx = idx[np.argsort(flat[idx], kind="stable")]
    ends = np.cumsum(np.bincount(flat[idx], minlength=n + 1)[1:])
    rr_all, cc_all = np.divmod(idx, acc.shape[1])
    v_all, a_all = vol.ravel()[idx], area.ravel()[idx]
    centres_all = cell_centres_xy_px(rr_all, cc_all, s, image_wh)
    cells_all = np.stack([rr_all, cc_all], axis=1).astype(np.int32)
    groups = []
    for start, end in zip([0, *ends[:-1].tolist()], ends.tolist()):
        if end - start < min_cells:
            continue
        sl = slice(start, end)
        v = v_all[sl]
        mass = float(v.sum())
        w = v if mass > 0 else np.ones_like(v)
        centroid = (centres_all[sl] * w[:, None]).sum(axis=0) / w.sum()
        cells = cells_all[sl].copy()
        g_area = float(a_all[sl].sum())
        peak = float(v.max())
        score = mass if scoring == "mass" else g_area if scoring == "area" else peak
        groups.append(FocusGroup(cells, mass, g_area, peak, score, centroid, cells_box_xyxy_px(cells, s, image_wh)))
    groups.sort(key=lambda g: (-g.score, -g.mass))
    return groups


# --------------------------------------------------------------------------- interpreter


class PerplexityInterpreter:
    """Threshold, group and rank a stream of perplexity maps into bottom-up focus points.

    Parameters
    ----------
    k_lo, k_hi : float
        Band ``μ + k_lo·σ < v < μ + k_hi·σ`` (defaults 1 and 2; 2.5 helps small objects).
        ``k_hi=inf`` removes the upper bound.
    warmup_s : float
        Stream time (from the first map's stamp) used to initialise μ and σ. Default 30 s.
    warmup_frames : int
        Minimum number of maps in the warm-up, whatever their stamps (default 1).
    scoring : {"mass", "area", "peak"}
        How groups are ranked: perplexity mass (sum of volumes), area, or peak volume.
    min_cells : int
        Groups with fewer cells are dropped.
    image_wh : (width, height), optional
        Image size, to clip the areas of border cells and the boxes.

    Attributes
    ----------
    mean_, sigma_ : float
        Current running statistics (NaN before the warm-up ends).
    n_maps_ : int
        Maps seen.
    last_ : Interpretation or None
        Result for the most recent map.
    """

    def __init__(
        self,
        k_lo: float = 1.0,
        k_hi: float = 2.0,
        warmup_s: float = 30.0,
        warmup_frames: int = 1,
        scoring: str = "mass",
        min_cells: int = 1,
        image_wh: tuple[int, int] | None = None,
    ) -> None:
        self.k_lo = k_lo
        self.k_hi = k_hi
        self.warmup_s = warmup_s
        self.warmup_frames = warmup_frames
        self.scoring = scoring
        self.min_cells = min_cells
        self.image_wh = image_wh
        self._validate()
        self.reset()

    def _validate(self) -> None:
        k_lo = float(self.k_lo)
        k_hi = float(self.k_hi)
        if not math.isfinite(k_lo):
            raise ValueError(f"k_lo must be finite, got {self.k_lo}")
        if math.isnan(k_hi) or k_hi <= k_lo:
            raise ValueError(f"k_hi must be greater than k_lo={k_lo}, got {self.k_hi}")
        check_nonneg("warmup_s", self.warmup_s)
        check_int("warmup_frames", self.warmup_frames, minimum=1)
        check_in("scoring", self.scoring, GROUP_SCORINGS)
        check_int("min_cells", self.min_cells, minimum=1)
        if self.image_wh is not None:
            if len(self.image_wh) != 2:
                raise ValueError(f"image_wh must be (width, height), got {self.image_wh!r}")
            check_int("image_wh[0]", self.image_wh[0], minimum=1)
            check_int("image_wh[1]", self.image_wh[1], minimum=1)

    def reset(self) -> "PerplexityInterpreter":
        """Forget all statistics (start a new warm-up)."""
        self.mean_ = math.nan
        self.sigma_ = math.nan
        self.n_maps_ = 0
        self.last_: Interpretation | None = None
        self._t0_ns: int | None = None
        self._acc = [0.0, 0.0, 0.0]  # count, sum, sum of squares over warm-up volumes
        self._warm = False
        return self

    @property
    def warmed_up_(self) -> bool:
        """True once μ and σ are initialised."""
        return self._warm

    # -- core -------------------------------------------------------------------------

    def volumes(self, pmap: PerplexityMap) -> np.ndarray:
        """Cell volumes ``area_px · perplexity``, shape (rows, cols), float64; NaN without words."""
        area = cell_areas_px(pmap.shape, pmap.cell_size_px, self.image_wh)
        return area * pmap.values.astype(np.float64)

    def interpret(self, pmap: PerplexityMap) -> Interpretation:
        """Update the statistics with one map and return its groups and focus.

        Parameters
        ----------
        pmap : PerplexityMap
            Topic perplexity of one frame (NaN cells hold no words).

        Returns
        -------
        Interpretation
        """
        if not isinstance(pmap, PerplexityMap):
            raise TypeError(f"pmap must be a PerplexityMap, got {type(pmap).__name__}")
        vol = self.volumes(pmap)
        ok = np.isfinite(vol)
        vals = vol[ok]
        self.n_maps_ += 1
        if self._t0_ns is None:
            self._t0_ns = pmap.stamp_ns
        if not self._warm:
            elapsed_s = (pmap.stamp_ns - self._t0_ns) * 1e-9
            in_warmup = elapsed_s < float(self.warmup_s) or self.n_maps_ <= self.warmup_frames
            if in_warmup or self._acc[0] == 0:
                self._acc[0] += vals.size
                self._acc[1] += float(vals.sum())
                self._acc[2] += float(np.square(vals).sum())
                result = Interpretation(
                    FocusPoint.none(pmap.stamp_ns), [], np.zeros(vol.shape, bool), vol, warming_up=True, cell_size_px=pmap.cell_size_px
                )
                self.last_ = result
                return result
            n, s1, s2 = self._acc
            self.mean_ = s1 / n
            self.sigma_ = math.sqrt(max(s2 / n - self.mean_**2, 0.0))
            self._warm = True
        if vals.size:
            self.mean_ = 0.5 * (self.mean_ + float(vals.mean()))
            self.sigma_ = math.sqrt(0.5 * (self.sigma_**2 + float(vals.var())))
        lo = self.mean_ + float(self.k_lo) * self.sigma_
        k_hi = float(self.k_hi)
        hi = math.inf if math.isinf(k_hi) else self.mean_ + k_hi * self.sigma_
        with np.errstate(invalid="ignore"):
            accepted = ok & (vol > lo) & (vol < hi)
        groups = self.rank_groups(pmap, accepted, vol)
        focus = groups[0].to_focus(pmap.stamp_ns) if groups else FocusPoint.none(pmap.stamp_ns)
        result = Interpretation(focus, groups, accepted, vol, (lo, hi), warming_up=False, cell_size_px=pmap.cell_size_px)
        self.last_ = result
        return result

    def update(self, pmap: PerplexityMap) -> FocusPoint:
        """Stateful-stage form of :meth:`interpret`: return only the focus."""
        return self.interpret(pmap).focus

    def rank_groups(self, pmap: PerplexityMap, accepted: np.ndarray, volume: np.ndarray | None = None) -> list[FocusGroup]:
        """Group accepted cells 4-connected and rank them, best first.

        Parameters
        ----------
        pmap : PerplexityMap
            The map the cells belong to (for cell size and stamp).
        accepted : ndarray, shape (rows, cols), bool
            Cells to group.
        volume : ndarray, shape (rows, cols), float64, optional
            Cell volumes; computed from ``pmap`` when omitted.

        Returns
        -------
        list of FocusGroup
            Ranked by ``scoring`` (ties: larger mass, then raster order of the first cell).
        """
        acc = np.asarray(accepted, dtype=bool)
        if acc.shape != pmap.shape:
            raise ValueError(f"accepted must have the map's shape {pmap.shape}, got {acc.shape}")
        vol = self.volumes(pmap) if volume is None else np.asarray(volume, dtype=np.float64)
        return group_cells(acc, vol, pmap.cell_size_px, self.image_wh, self.scoring, self.min_cells)

    def __repr__(self) -> str:
        return (
            f"PerplexityInterpreter(k_lo={self.k_lo}, k_hi={self.k_hi}, warmup_s={self.warmup_s}, "
            f"warmup_frames={self.warmup_frames}, scoring={self.scoring!r}, min_cells={self.min_cells})"
        )


# --------------------------------------------------------------------------- argmax


def argmax_focus(pmap: PerplexityMap, image_wh: tuple[int, int] | None = None) -> FocusPoint:
    """Sunshine's "white dot": the centre of the cell with the highest perplexity.

    Parameters
    ----------
    pmap : PerplexityMap
        Perplexity of one frame.
    image_wh : (width, height), optional
        Image size, to clip the box and centre of border cells.

    Returns
    -------
    FocusPoint
        ``source="bottom_up"``, score = the cell's perplexity; no focus when every cell is NaN.
    """
    v = pmap.values
    ok = np.isfinite(v)
    if not ok.any():
        return FocusPoint.none(pmap.stamp_ns)
    flat = np.where(ok, v, -np.inf).argmax()
    r, c = np.unravel_index(flat, v.shape)
    cells = np.array([[r, c]], dtype=np.int32)
    box = cells_box_xyxy_px(cells, pmap.cell_size_px, image_wh)
    xy = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
    return FocusPoint(xy_px=xy, score=float(v[r, c]), source="bottom_up", stamp_ns=pmap.stamp_ns, region_cells=cells, box_xyxy_px=box)


class ArgmaxSelector:
    """Stateful-stage wrapper of :func:`argmax_focus` (same ``update``/``reset`` shape as the interpreter)."""

    def __init__(self, image_wh: tuple[int, int] | None = None) -> None:
        self.image_wh = image_wh

    def reset(self) -> "ArgmaxSelector":
        return self

    def update(self, pmap: PerplexityMap) -> FocusPoint:
        return argmax_focus(pmap, self.image_wh)
