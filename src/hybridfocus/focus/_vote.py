"""How the novelty channels decide a frame together (the place, change and background channels).

:func:`combine_channels` takes the channel that stands out most; :func:`sum_channels` adds the
channels' votes (optionally for one place); :func:`mask_interpretation` leaves cells out of a
channel's interpretation for a second vote. Used by :class:`~hybridfocus.focus.change.ChangeChannel`.
"""

from __future__ import annotations

import numpy as np

from .interpreter import Interpretation
from .novelty import peak_isolation

__all__ = ["combine_channels", "mask_interpretation", "sum_channels"]


def _novelty(i: Interpretation | None) -> float:
    """A channel's novelty for the combiners: -inf without one (no channel, warm-up, not finite)."""
    if i is None or i.warming_up or not np.isfinite(i.novelty):
        return -np.inf
    return float(i.novelty)


def combine_channels(place: Interpretation, change: Interpretation | None, gate_z: float,
                     change_gate_z: float | None = None) -> tuple[Interpretation, str | None]:
    """The frame's interpretation from the place channel and the change channel.

    A channel is *open* when its novelty (peak z, capped by the isolation) reaches ``gate_z``
    (``change_gate_z`` for the change channel, default ``gate_z``; its interpreter then gave a
    focus). The open channel with the larger novelty is the frame's
    interpretation; with none open, the place channel's, carrying the larger of the two
    novelties (both below the gate) as the frame's novelty.

    Returns
    -------
    (Interpretation, str or None)
        The interpretation and which channel gave the focus (``"place"``, ``"change"``, or
        None without a focus).
    """
    from dataclasses import replace

    p, c = _novelty(place), _novelty(change)
    open_p = place.focus.has_focus and p >= gate_z
    open_c = change is not None and change.focus.has_focus and c >= (gate_z if change_gate_z is None else change_gate_z)
    if open_c and (not open_p or c > p):
        return change, "change"  # type: ignore[return-value]
    if open_p:
        return place, "place"
    if place.warming_up or not np.isfinite(c) or c <= p:
        return place, None
    return replace(place, novelty=c), None


def _local_peak(z: np.ndarray, rc: tuple[int, int], r: int) -> float:
    """The largest finite z within ``r`` cells (Chebyshev) of cell ``rc``; -inf without one."""
    win = z[max(0, rc[0] - r):rc[0] + r + 1, max(0, rc[1] - r):rc[1] + r + 1]
    ok = np.isfinite(win)
    return float(win[ok].max()) if ok.any() else -np.inf


def mask_interpretation(interp: Interpretation | None, mask: np.ndarray,
                        isolation_z: float | None = None) -> Interpretation | None:
    """``interp`` with the cells of ``mask`` left out: their z NaN and not accepted, no focus or
    groups of its own (:func:`sum_channels` groups the accepted cells of the channel that leads).
    None and a warming-up interpretation stay as they are.

    The novelty is at most the largest z left. With ``isolation_z`` (the interpreter's, see
    :class:`~hybridfocus.focus.novelty.NoveltyInterpreter`) it is that z capped by its isolation
    among the cells left, ``min(peak, isolation + gate_z - isolation_z)`` with the
    interpretation's gate (``band[1]``), as the interpreter computes it: what the mask leaves out
    no longer competes, so two new things of which one is masked (a known object) leave the
    other standing alone. Without it, the novelty is also at most the interpretation's own."""
    from dataclasses import replace

    from ..types import FocusPoint

    if interp is None or interp.warming_up:
        return interp
    z = np.array(interp.volume, dtype=np.float64)
    if z.shape != mask.shape:
        return interp
    z[mask] = np.nan
    left = float(np.nanmax(z)) if np.isfinite(z).any() else -np.inf
    acc = interp.accepted & ~mask
    if isolation_z is not None and np.isfinite(left) and np.isfinite(interp.novelty):
        nov = min(left, peak_isolation(z, acc) + float(interp.band[1]) - float(isolation_z))
    else:
        nov = min(float(interp.novelty), left) if np.isfinite(interp.novelty) else interp.novelty
    return replace(interp, volume=z, accepted=acc, novelty=nov, groups=[],
                   focus=FocusPoint.none(int(interp.focus.stamp_ns)))


def sum_channels(place: Interpretation, change: Interpretation | None, gate_z: float,
                 focus_of, extra=(), agree_cells: int = -1,
                 place_offset_z: float = 0.0) -> tuple[Interpretation, str | None]:
    """The frame's interpretation when the channels vote: their novelties add.

    The frame's novelty is the sum of the channels' votes: a channel's novelty (capped by its
    isolation) less its offset, clipped at 0 (the place channel's offset is ``place_offset_z``,
    the change channel's 0); the gate ``gate_z`` is on that sum. When it is open, the channel with the largest vote gives the
    focus -- its interpreter's focus, or, where that channel alone stayed under its own gate,
    the focus ``focus_of(z, accepted, novelty, cell_px, stamp_ns)`` gives its accepted cells
    (:meth:`~hybridfocus.focus.novelty.NoveltyInterpreter.focus_of`). Something two channels see
    a little stands out as much as what one sees a lot.

    With ``agree_cells`` r >= 0 the channels vote for a *place*: the channel with the largest
    vote leads, and each other channel votes with the largest z of its own map within r cells
    of the leader's peak cell (at most its novelty), less its offset: two channels that each
    rise a little at different places (a shell at the border for one, sand ripples for the other)
    do not add up to something new.

    Parameters
    ----------
    place, change : Interpretation
        The place channel's and the change channel's (None: none this frame).
    gate_z : float
    focus_of : callable
    extra : sequence of (Interpretation or None, str, float)
        Further channels: interpretation, name, offset (e.g. the background channel, which
        votes with its novelty's excess over ``offset``).
    agree_cells : int
        -1 (default): the channels' novelties add wherever they are; r >= 0: only what the other
        channels see within r cells of the leading channel's peak adds.
    place_offset_z : float
        The place channel's offset (default 0).

    Returns
    -------
    (Interpretation, str or None)
        As :func:`combine_channels`; the interpretation's ``novelty`` (and its focus's score) is
        the sum.
    """
    from dataclasses import replace

    from ..types import FocusPoint

    if place.warming_up:
        return place, None
    parts = [(place, "place", float(place_offset_z)), (change, "change", 0.0), *extra]
    votes = []
    for interp, name, offset in parts:
        if interp is None or interp.warming_up:
            continue
        v = _novelty(interp)
        if np.isfinite(v):
            votes.append((max(v - float(offset), 0.0), interp, name))
    if agree_cells >= 0 and len(votes) > 1:
        lead_v, lead, lead_name = max(votes, key=lambda t: t[0])
        zl = np.asarray(lead.volume, dtype=np.float64)
        if np.isfinite(zl).any():
            rc = np.unravel_index(int(np.argmax(np.where(np.isfinite(zl), zl, -np.inf))), zl.shape)
            offsets = {name: float(offset) for _, name, offset in parts}
            agreed = [(lead_v, lead, lead_name)]
            for v, interp, name in votes:
                if interp is lead:
                    continue
                z = np.asarray(interp.volume, dtype=np.float64)
                there = _local_peak(z, rc, int(agree_cells)) if z.shape == zl.shape else -np.inf
                agreed.append((max(min(there, _novelty(interp)) - offsets[name], 0.0), interp, name))
            votes = agreed
    total = float(sum(v for v, _, _ in votes))
    stamp = int(place.focus.stamp_ns)
    if votes and total >= gate_z:
        _, best, name = max(votes, key=lambda t: t[0])
        if best.focus.has_focus:
            groups, focus = best.groups, best.focus
        else:
            groups, focus = focus_of(best.volume, best.accepted, total, best.cell_size_px, stamp)
        if focus.has_focus:
            return replace(best, groups=groups, focus=replace(focus, score=total), novelty=total), name
    return replace(place, focus=FocusPoint.none(stamp), groups=[], novelty=total), None
