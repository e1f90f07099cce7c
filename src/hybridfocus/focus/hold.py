"""Hysteresis for the novelty gate (L1, numpy): keep a focus at its place while the place still stands out.

The gate (:class:`~hybridfocus.focus.novelty.NoveltyInterpreter`) opens when a frame's peak
stands out by ``gate_z``; a frame later the same object may stand out less -- an object that
popped into view changes the pixels once (the change channel sees it) and then differs from its
place's past by less than the gate in its words, a swimmer turns, the place memory starts to
learn it. :class:`FocusHold` keeps the focus the gate gave, at its place in the registered
common frame (it moves with the camera), for as long as that place's score is still at least
``hold_z`` -- the two thresholds of a hysteresis (as in Canny's edge linking): open at
``gate_z``, stay open down to ``hold_z``. A new open gate always replaces the held focus.

The held frames' cells are *not* left out of the place memories (the pipeline's
``memory_exclude`` acts on open gates only), so what is held is learned and its score fades:
the hold ends by itself when the thing is no longer new at its place.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..geometry import cell_centres_xy_px, cells_box_xyxy_px
from ..types import FocusPoint
from .interpreter import Interpretation
from .novelty import max_outside

__all__ = ["FocusHold"]


class FocusHold:
    """Keep the last open gate's focus region, registered, while its cells still score ``hold_z``.

    Parameters
    ----------
    hold_z : float
        A held region stays while its best cell's score (the interpretation's z map, the place
        channel's when no gate is open) is at least this; the region becomes its cells scoring
        at least ``min(hold_z, cell z)``.
    lead_z : float or None
        The held place must also lead the rest of the frame: its best score at least this above
        the best score outside it (the region widened by one cell), so that a hold ends when
        something else stands out as much (None: no such condition).
    max_hold_s : float or None
        Stop holding this long after the gate last opened (None: no limit).

    Notes
    -----
    Regions are kept as the centres of their cells in the common frame (pixel + the frame's
    origin, the pipeline's accumulated ego-motion); a frame with origin ``o`` sees a held centre
    ``p`` in its cell ``floor((p - o) / cell)``. Without an origin (a fixed camera) the frame is
    the common frame.
    """

    def __init__(self, hold_z: float = 2.5, lead_z: float | None = 0.0, max_hold_s: float | None = None) -> None:
        self.hold_z = float(hold_z)
        if not math.isfinite(self.hold_z):
            raise ValueError(f"hold_z must be finite, got {hold_z}")
        if lead_z is not None and not math.isfinite(float(lead_z)):
            raise ValueError(f"lead_z must be finite or None, got {lead_z}")
        self.lead_z = None if lead_z is None else float(lead_z)
        if max_hold_s is not None and not float(max_hold_s) > 0:
            raise ValueError(f"max_hold_s must be > 0 or None, got {max_hold_s}")
        self.max_hold_s = None if max_hold_s is None else float(max_hold_s)
        self.reset()

    def reset(self) -> "FocusHold":
        """Forget the held region."""
        self._centres: np.ndarray | None = None  # (m, 2) common-frame pixels
        self._opened_ns: int | None = None
        return self

    @property
    def holding(self) -> bool:
        """Whether a region is held."""
        return self._centres is not None

    def update(self, interp: Interpretation, origin_px: np.ndarray | None,
               image_wh: tuple[int, int] | None = None) -> tuple[Interpretation, bool]:
        """The frame's interpretation, with the held focus where the gate is closed.

        Parameters
        ----------
        interp : Interpretation
            The frame's interpretation (``volume`` is its cell z map).
        origin_px : array-like, shape (2,), or None
            The described frame's origin in the common frame, pixels.
        image_wh : (int, int), optional
            Image size, to clip border cells.

        Returns
        -------
        (Interpretation, bool)
            The interpretation (its focus replaced by the held one where held) and whether the
            focus is held.
        """
        if interp.warming_up:
            self.reset()
            return interp, False
        s = int(interp.cell_size_px)
        o = np.zeros(2) if origin_px is None else np.asarray(origin_px, dtype=np.float64).reshape(2)
        stamp = int(interp.focus.stamp_ns)
        if interp.focus.has_focus:
            cells = np.asarray(interp.focus.region_cells).reshape(-1, 2)
            if s > 0 and len(cells):
                self._centres = cell_centres_xy_px(cells[:, 0], cells[:, 1], s) + o
                self._opened_ns = stamp
            return interp, False
        if self._centres is None or s <= 0:
            return interp, False
        if self.max_hold_s is not None and self._opened_ns is not None and (stamp - self._opened_ns) * 1e-9 > self.max_hold_s:
            self.reset()
            return interp, False
        z = np.asarray(interp.volume, dtype=np.float64)
        rc = np.floor((self._centres - o)[:, ::-1] / s).astype(np.int64)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < z.shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < z.shape[1])
        rc = np.unique(rc[inside], axis=0)
        zs = z[rc[:, 0], rc[:, 1]] if len(rc) else np.zeros(0)
        zs = np.where(np.isfinite(zs), zs, -np.inf)
        best = float(zs.max()) if zs.size else -math.inf
        if best < self.hold_z or (self.lead_z is not None and best < max_outside(z, _mask(z.shape, rc)) + self.lead_z):
            self.reset()
            return interp, False
        cell_z = interp.band[0] if math.isfinite(interp.band[0]) else self.hold_z
        keep = zs >= min(self.hold_z, float(cell_z))
        cells, w = rc[keep].astype(np.int32), np.maximum(zs[keep], 1e-9)
        centres = cell_centres_xy_px(cells[:, 0], cells[:, 1], s, image_wh)
        xy = (centres * w[:, None]).sum(axis=0) / w.sum()
        self._centres = cell_centres_xy_px(cells[:, 0], cells[:, 1], s) + o
        focus = FocusPoint(xy_px=xy, score=best, source="bottom_up", stamp_ns=stamp, region_cells=cells,
                           box_xyxy_px=cells_box_xyxy_px(cells, s, image_wh))
        return replace(interp, focus=focus), True


def _mask(shape: tuple[int, int], rc: np.ndarray) -> np.ndarray:
    """Boolean map of ``shape`` true at cells ``rc`` (m, 2)."""
    m = np.zeros(shape, bool)
    m[rc[:, 0], rc[:, 1]] = True
    return m
