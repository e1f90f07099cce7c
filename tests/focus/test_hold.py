"""FocusHold: the gate's hysteresis, registered with the camera's motion."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.focus.hold import FocusHold
from hybridfocus.focus.interpreter import Interpretation
from hybridfocus.types import FocusPoint

CELL = 32


def _interp(z: np.ndarray, stamp_ns: int, region: list[tuple[int, int]] | None = None) -> Interpretation:
    """An interpretation of z map ``z``: a gate-open focus on ``region``, or none."""
    if region:
        cells = np.array(region, np.int32)
        fp = FocusPoint(xy_px=np.array([cells[:, 1].mean() * CELL + 16, cells[:, 0].mean() * CELL + 16]), score=5.0,
                        source="bottom_up", stamp_ns=stamp_ns, region_cells=cells)
    else:
        fp = FocusPoint.none(stamp_ns)
    return Interpretation(fp, [], z > 2.0, z, (2.0, 4.0), warming_up=False, cell_size_px=CELL,
                          novelty=float(np.nanmax(z)))


def test_the_focus_is_held_while_its_place_stands_out_and_ends_when_it_fades():
    hold = FocusHold(hold_z=2.5, lead_z=None)
    z = np.zeros((6, 8))
    z[2, 3] = 6.0
    out, held = hold.update(_interp(z, 0, [(2, 3)]), None)
    assert not held and out.focus.has_focus  # the open gate's own focus, untouched
    for k, level in enumerate((3.5, 2.6)):
        z = np.zeros((6, 8))
        z[2, 3] = level
        z[5, 7] = 3.9  # higher elsewhere, but below the gate: the held place wins
        out, held = hold.update(_interp(z, k + 1), None)
        assert held and out.focus.has_focus
        assert np.array_equal(out.focus.region_cells, [[2, 3]])
        assert out.focus.xy_px == pytest.approx([3 * CELL + 16, 2 * CELL + 16])
        assert out.novelty == pytest.approx(3.9)  # the frame's novelty is not changed by the hold
    z = np.zeros((6, 8))
    z[2, 3] = 2.4  # below hold_z: the hold ends, and stays ended
    out, held = hold.update(_interp(z, 3), None)
    assert not held and not out.focus.has_focus and not hold.holding
    z[2, 3] = 3.0
    assert not hold.update(_interp(z, 4), None)[1]


def test_the_held_place_moves_with_the_camera():
    hold = FocusHold(hold_z=2.5, lead_z=None)
    z = np.zeros((6, 8))
    z[2, 3] = 6.0
    hold.update(_interp(z, 0, [(2, 3)]), np.zeros(2))
    # the camera moved right by two cells: the place is now two cells further left in the image
    z = np.zeros((6, 8))
    z[2, 1] = 3.0
    z[2, 3] = 3.0  # the old image position is another place now
    out, held = hold.update(_interp(z, 1), np.array([2.0 * CELL, 0.0]))
    assert held and np.array_equal(out.focus.region_cells, [[2, 1]])
    # out of view: nothing to hold
    out, held = hold.update(_interp(z, 2), np.array([10.0 * CELL, 0.0]))
    assert not held and not hold.holding


def test_a_new_open_gate_replaces_the_held_region_and_warm_up_resets():
    hold = FocusHold(hold_z=2.5, lead_z=None)
    z = np.full((6, 8), 3.0)
    hold.update(_interp(z, 0, [(0, 0)]), None)
    out, _ = hold.update(_interp(z, 1, [(4, 4), (4, 5)]), None)
    assert np.array_equal(out.focus.region_cells, [[4, 4], [4, 5]])
    out, held = hold.update(_interp(z, 2), None)
    assert held and sorted(map(tuple, out.focus.region_cells)) == [(4, 4), (4, 5)]
    warm = _interp(z, 3)
    warm = Interpretation(warm.focus, [], warm.accepted, warm.volume, warm.band, warming_up=True, cell_size_px=CELL)
    assert not hold.update(warm, None)[1] and not hold.holding


def test_max_hold_and_parameters():
    hold = FocusHold(hold_z=2.5, lead_z=None, max_hold_s=1.0)
    z = np.full((6, 8), 3.0)
    hold.update(_interp(z, 0, [(1, 1)]), None)
    assert hold.update(_interp(z, 900_000_000), None)[1]
    assert not hold.update(_interp(z, 1_100_000_000), None)[1]
    with pytest.raises(ValueError, match="hold_z"):
        FocusHold(hold_z=float("nan"))
    with pytest.raises(ValueError, match="max_hold_s"):
        FocusHold(max_hold_s=0.0)


def test_the_hold_ends_when_something_else_stands_out_as_much():
    z0 = np.zeros((6, 8))
    z0[2, 3] = 6.0
    for lead, expect in ((None, [True, True]), (0.0, [True, False]), (1.0, [False, False])):
        hold = FocusHold(hold_z=2.5, lead_z=lead)
        hold.update(_interp(z0, 0, [(2, 3)]), None)
        got = []
        for k, other in enumerate((2.5, 3.4)):  # the held place at 3.0, another place at `other`
            z = np.zeros((6, 8))
            z[2, 3] = 3.0
            z[2, 4] = 9.0  # a neighbour of the held cell is not "the rest"
            z[5, 0] = other
            got.append(hold.update(_interp(z, k + 1), None)[1])
            if not got[-1]:
                break
        got += [False] * (2 - len(got))
        assert got == expect, lead
    with pytest.raises(ValueError, match="lead_z"):
        FocusHold(lead_z=float("inf"))
