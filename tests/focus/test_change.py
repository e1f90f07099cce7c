"""The change channel: aligned frame difference per cell, habituation at a place, channel choice."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.focus.change import AlignedChange, PlaceHabituation, cell_means, combine_channels, mask_interpretation, sum_channels
from hybridfocus.focus.interpreter import Interpretation
from hybridfocus.types import FocusPoint


def _texture(seed: int, h: int = 240, w: int = 320) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur((rng.random((h, w, 3)) * 255).astype(np.uint8), (0, 0), 2)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)


@settings(max_examples=40, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), s=st.integers(1, 9), seed=st.integers(0, 10_000),
       min_fraction=st.sampled_from([0.0, 0.5]))
def test_cell_means_match_a_loop(h, w, s, seed, min_fraction):
    rng = np.random.default_rng(seed)
    values = rng.random((h, w))
    valid = rng.random((h, w)) > 0.3
    rows, cols = -(-h // s), -(-w // s)
    got = cell_means(values, valid, s, (rows, cols), min_fraction=min_fraction)
    for r in range(rows):
        for c in range(cols):
            blk, ok = values[r * s:(r + 1) * s, c * s:(c + 1) * s], valid[r * s:(r + 1) * s, c * s:(c + 1) * s]
            if ok.any() and ok.sum() > min_fraction * s * s:
                assert got[r, c] == pytest.approx(blk[ok].mean())
            else:
                assert math.isnan(got[r, c])


def test_alignment_removes_the_camera_motion_and_keeps_what_changed():
    world = _texture(1, 400, 520)
    a = world[40:280, 40:360].copy()
    b = world[40 + 8:280 + 8, 40 + 12:360 + 12].copy()  # the camera moved: scene points shift by (-12, -8)
    b[96:160, 128:192] = 255 - b[96:160, 128:192]  # and something changed at cells (3..4, 4..5)
    ch = AlignedChange(cell_size_px=32, downscale=2)
    assert ch.update(a, (0.0, 0.0)) is None  # first frame
    aligned = ch.update(b, (-12.0, -8.0))
    assert aligned.shape == (8, 10)
    changed = np.zeros(aligned.shape, bool)
    changed[3:5, 4:6] = True
    assert np.nanmin(aligned[changed]) > 5 * np.nanmax(aligned[~changed])
    ch.reset()
    ch.update(a, (0.0, 0.0))
    unaligned = ch.update(b, (0.0, 0.0))  # without the shift the whole texture "changes"
    assert np.nanmedian(unaligned[~changed]) > 5 * np.nanmedian(aligned[~changed])


def test_change_map_needs_frames_of_one_size():
    ch = AlignedChange(cell_size_px=16)
    ch.update(_texture(2), (0, 0))
    assert ch.update(_texture(3, 120, 160), (0, 0)) is None


def test_habituation_gets_used_to_what_always_changes_but_not_to_a_quiet_place():
    rng = np.random.default_rng(0)
    hab = PlaceHabituation(rate=0.05)
    for _ in range(200):
        x = rng.normal(0.0, 0.1, (6, 8))
        x[2, 3] = rng.choice([0.0, 3.0])  # something swinging through this place half of the time
        hab.update(x, None, 32)
    spike = rng.normal(0.0, 0.1, (6, 8))
    spike[2, 3] = 3.0
    spike[4, 6] = 3.0  # the same change at a place that has been quiet
    out = hab.update(spike, None, 32)
    assert out[4, 6] > 8.0
    assert out[2, 3] < 2.5


def test_habituation_follows_the_place_when_the_camera_moves():
    hab = PlaceHabituation(rate=0.2)
    for i in range(60):
        x = np.zeros((4, 6))
        col = 5 - (i % 2)  # the place (5, 1) of the common frame, seen from origins 0 and 32 px
        x[1, col] = 3.0 if i % 3 else 0.0
        hab.update(x, np.array([32.0 * (i % 2), 0.0]), 32)
    x = np.zeros((4, 6))
    x[1, 3] = 3.0  # seen from a new origin (64 px), the busy place is in column 3, quiet until now
    z = hab.update(x, np.array([64.0, 0.0]), 32)
    assert z[1, 3] < 3.0  # the busy place, found again by its registered position
    fresh = np.zeros((4, 6))
    fresh[2, 2] = 3.0
    assert hab.update(fresh, np.array([64.0, 0.0]), 32)[2, 2] > 10.0


def _interp(novelty: float, focus: bool, warming_up: bool = False) -> Interpretation:
    fp = FocusPoint(xy_px=np.array([10.0, 10.0]), score=novelty, source="bottom_up", stamp_ns=0) if focus else FocusPoint.none(0)
    return Interpretation(fp, [], np.zeros((2, 2), bool), np.zeros((2, 2)), warming_up=warming_up, novelty=novelty)


def test_combine_takes_the_open_channel_that_stands_out_most():
    place, change = _interp(6.0, True), _interp(9.0, True)
    assert combine_channels(place, change, 4.0) == (change, "change")
    assert combine_channels(_interp(9.0, True), _interp(6.0, True), 4.0)[1] == "place"
    assert combine_channels(_interp(2.0, False), change, 4.0) == (change, "change")
    assert combine_channels(place, _interp(3.0, False), 4.0) == (place, "place")
    assert combine_channels(place, None, 4.0) == (place, "place")
    closed, ch = combine_channels(_interp(1.0, False), _interp(3.5, False), 4.0)
    assert ch is None and not closed.focus.has_focus and closed.novelty == 3.5  # the frame's novelty: the larger
    warm = _interp(math.nan, False, warming_up=True)
    assert combine_channels(warm, _interp(3.0, False), 4.0) == (warm, None)


def test_rate_is_checked():
    with pytest.raises(ValueError, match="rate"):
        PlaceHabituation(rate=0.0)


def test_a_flagged_place_is_got_used_to_more_slowly():
    def excess_after(flagged_rate):
        hab = PlaceHabituation(rate=0.1, flagged_rate=flagged_rate)
        x = np.zeros((3, 3))
        x[1, 1] = 5.0  # a new thing that stays at one place, flagged every frame
        flagged = np.zeros((3, 3), bool)
        flagged[1, 1] = True
        for _ in range(30):
            hab.learn(x + np.random.default_rng(0).normal(0, 0.1, x.shape), None, 32, flagged)
        return hab.score(x, None, 32)[1, 1]

    slow, plain = excess_after(0.1), excess_after(1.0)
    assert slow > 5 * plain and slow > 2.0  # 30 frames at 0.01 / at 0.1 a frame
    assert excess_after(0.0) > 10 * slow  # never learned: as new as on the first frame


def test_score_does_not_learn_and_update_does():
    hab = PlaceHabituation(rate=0.5)
    x = np.zeros((2, 2))
    x[0, 0] = 4.0
    first = hab.score(x, None, 32)
    assert np.array_equal(first, hab.score(x, None, 32))
    hab.update(x, None, 32)
    assert hab.score(x, None, 32)[0, 0] < first[0, 0]


def test_gain_compensation_ignores_a_global_change_of_brightness():
    a = _texture(5).astype(np.float32)
    b = np.clip(a * 1.2, 0, 255).astype(np.uint8)
    a = np.clip(a, 0, 255).astype(np.uint8)
    plain, comp = AlignedChange(cell_size_px=32), AlignedChange(cell_size_px=32, gain=True)
    for ch in (plain, comp):
        ch.update(a, (0, 0))
    assert np.nanmedian(comp.update(b, (0, 0))) < 0.3 * np.nanmedian(plain.update(b, (0, 0)))


def test_change_channel_flags_a_planted_change_the_place_channel_missed():
    from hybridfocus.focus import NoveltyInterpreter
    from hybridfocus.focus.change import ChangeChannel

    rng = np.random.default_rng(3)
    base = _texture(4)
    chan = ChangeChannel(NoveltyInterpreter(warmup_s=0.0, warmup_frames=3), 32)
    closed = _interp(1.0, False)
    closed = Interpretation(closed.focus, [], np.zeros((8, 10), bool), np.zeros((8, 10)), novelty=1.0)
    got = []
    for i in range(20):
        img = np.clip(base.astype(np.int16) + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8)
        if i == 15:
            img[64:128, 96:160] = 255 - img[64:128, 96:160]  # cells (2..3, 3..4)
        chan.observe(i, img, np.zeros(2), None)
        got.append(chan.combine(closed, i, 32, i * 100_000_000))
    assert all(ch is None for _, ch in got[4:15])  # sensor noise alone: nothing
    interp, ch = got[15]
    assert ch == "change" and interp.focus.has_focus
    x, y = interp.focus.xy_px
    assert 96 <= x <= 160 and 64 <= y <= 128  # inside the changed block
    with pytest.raises(ValueError, match="novelty interpreter"):
        ChangeChannel(object(), 32)


def test_what_always_changes_at_one_image_position_is_not_new_while_the_camera_moves():
    """A flickering spot fixed in the image (a lamp's edge, the vehicle's own part in view) while
    the camera pans: new at every place of the ground it covers, usual at its image position."""
    from hybridfocus.focus import NoveltyInterpreter
    from hybridfocus.focus.change import ChangeChannel

    rng = np.random.default_rng(5)
    world = _texture(6, 240, 2400)
    closed = Interpretation(FocusPoint.none(0), [], np.zeros((8, 10), bool), np.zeros((8, 10)), novelty=1.0)

    def flagged(image_habituation):
        chan = ChangeChannel(NoveltyInterpreter(warmup_s=0.0, warmup_frames=3), 32, image_habituation=image_habituation)
        out = []
        for i in range(150):
            x0 = 8 * i
            img = np.clip(world[:, x0:x0 + 320].astype(np.int16) + rng.integers(-4, 5, (240, 320, 3)), 0, 255).astype(np.uint8)
            if i % 2:
                img[32:64, 256:288] = 255 - img[32:64, 256:288]  # flickers at cell (1, 8) of the image
            chan.observe(i, img, np.array([-8.0, 0.0]), np.array([8.0 * i, 0.0]))
            _, ch = chan.combine(closed, i, 32, i * 100_000_000)
            out.append(ch == "change")
        return float(np.mean(out[50:]))

    assert flagged(True) <= 0.1
    assert flagged(False) >= 0.5  # judged by ground places only, it is new at every one


def test_min_size_leaves_out_specks_and_keeps_a_thing():
    ground = _texture(3, 128, 128) // 4 + 60
    a, b = ground.copy(), ground.copy()
    a[40:42, 40:42] = 255  # a speck drifting through cell (1, 1)
    b[44:46, 43:45] = 255
    b[80:112, 80:112] = 255  # and a thing of 32 px appeared at cell (2..3, 2..3) of 32 px cells
    got = {}
    for size in (0, 8):
        ch = AlignedChange(cell_size_px=32, downscale=2, min_size_px=size)
        ch.update(a, (0.0, 0.0))
        got[size] = ch.update(b, (0.0, 0.0))
    assert got[0][1, 1] > 1.0 and got[8][1, 1] < 0.1 * got[0][1, 1]
    assert got[8][2, 2] > 0.7 * got[0][2, 2] and got[0][2, 2] > 30  # a thing keeps most of its change



def test_speck_opening_removes_drifting_snow_before_the_frames_are_compared():
    ground = (_texture(5, 256, 256) // 3 + 40).astype(np.uint8)  # BGR
    a, b = ground.copy(), ground.copy()
    for y, x in ((40, 40), (150, 90), (200, 220)):  # lamp-lit flakes of 3 px, somewhere else in the next frame
        a[y:y + 3, x:x + 3] = 250
        b[y + 6:y + 9, x + 5:x + 8] = 250
    b[160:208, 160:208] = (30, 200, 90)  # and a 48 px thing appeared over cells (5..6, 5..6)
    got = {}
    for size in (0, 5):
        ch = AlignedChange(cell_size_px=32, downscale=4, speck_px=size)
        ch.update(a, (0.0, 0.0))
        got[size] = ch.update(b, (0.0, 0.0))
    for cy, cx in ((1, 1), (4, 2)):  # the cells the flakes crossed
        assert got[0][cy, cx] > 1.5 and got[5][cy, cx] < 0.2 * got[0][cy, cx]
    assert got[5][5, 5] > 0.8 * got[0][5, 5] and got[0][5, 5] > 30  # the thing keeps its change
    # the grey image the background channel reads is the opened one too
    assert ch.grey_ is not None and ch.grey_.max() < 200
    with pytest.raises(ValueError, match="speck_px"):
        AlignedChange(speck_px=-1)


def test_the_change_channel_can_have_its_own_gate():
    place, change = _interp(3.0, False), _interp(4.5, True)
    assert combine_channels(place, change, 4.0) == (change, "change")
    assert combine_channels(place, change, 4.0, change_gate_z=5.0)[1] is None  # shut by its own gate
    assert combine_channels(_interp(4.2, True), _interp(4.5, True), 4.0, change_gate_z=5.0)[1] == "place"


def test_change_channel_gate_is_its_interpreters_and_is_checked():
    from hybridfocus.focus.change import ChangeChannel
    from hybridfocus.focus.novelty import NoveltyInterpreter

    ch = ChangeChannel(NoveltyInterpreter(gate_z=4.0, cell_z=2.0), 32, gate_z=5.0)
    assert ch.interpreter.gate_z == 5.0 and ch.place_gate_z == 4.0
    assert ChangeChannel(NoveltyInterpreter(gate_z=4.0), 32).interpreter.gate_z == 4.0
    with pytest.raises(ValueError, match="gate_z"):
        ChangeChannel(NoveltyInterpreter(gate_z=4.0, cell_z=2.0), 32, gate_z=1.0)


def test_sum_channels_adds_the_votes_and_gives_the_stronger_channels_focus():
    from hybridfocus.focus.change import sum_channels
    from hybridfocus.focus.novelty import NoveltyInterpreter

    it = NoveltyInterpreter(focus_group="peak")

    def weak(novelty: float, peak_rc: tuple[int, int]) -> Interpretation:
        """Under its own gate (no focus), with one accepted cell at ``peak_rc``."""
        z = np.zeros((4, 5))
        z[peak_rc] = novelty
        return Interpretation(FocusPoint.none(0), [], z > 2.0, z, (2.0, 4.0), warming_up=False, cell_size_px=32,
                              novelty=novelty)

    # both under a gate of 4 alone, together over a sum gate of 6: the stronger one's cells
    out, ch = sum_channels(weak(3.5, (1, 2)), weak(3.0, (3, 4)), 6.0, it.focus_of)
    assert ch == "place" and out.focus.has_focus and out.novelty == pytest.approx(6.5)
    assert [tuple(c) for c in out.focus.region_cells] == [(1, 2)] and out.focus.score == pytest.approx(6.5)
    out, ch = sum_channels(weak(2.5, (1, 2)), weak(3.8, (3, 4)), 6.0, it.focus_of)
    assert ch == "change" and [tuple(c) for c in out.focus.region_cells] == [(3, 4)]
    # a channel's own open gate is not enough when the sum stays under
    closed, ch = sum_channels(_interp(5.0, True), _interp(-3.0, False), 6.0, it.focus_of)
    assert ch is None and not closed.focus.has_focus and closed.novelty == pytest.approx(5.0)  # negatives add nothing
    assert sum_channels(_interp(7.0, True), None, 6.0, it.focus_of)[1] == "place"  # the place alone can open it
    warm = _interp(math.nan, False, warming_up=True)
    assert sum_channels(warm, _interp(9.0, True), 6.0, it.focus_of) == (warm, None)


def test_with_agreement_the_channels_vote_for_one_place():
    """``agree_cells``: what two channels see a little at two far-apart places does not add up
    to a focus; at the same place (or one cell apart) it does, as in the plain sum."""
    from hybridfocus.focus.change import ChangeChannel, sum_channels
    from hybridfocus.focus.novelty import NoveltyInterpreter

    it = NoveltyInterpreter(focus_group="peak")

    def weak(novelty: float, peak_rc: tuple[int, int], rest: float = 0.0) -> Interpretation:
        z = np.full((6, 8), rest)
        z[peak_rc] = novelty
        return Interpretation(FocusPoint.none(0), [], z > 2.0, z, (2.0, 4.0), warming_up=False, cell_size_px=32,
                              novelty=novelty)

    apart = (weak(3.5, (1, 1)), weak(3.0, (4, 6)))
    out, ch = sum_channels(*apart, 6.0, it.focus_of)
    assert ch == "place" and out.novelty == pytest.approx(6.5)  # the plain sum adds them
    out, ch = sum_channels(*apart, 6.0, it.focus_of, agree_cells=1)
    assert ch is None and not out.focus.has_focus and out.novelty == pytest.approx(3.5)
    for rc in ((1, 1), (2, 2), (0, 1)):  # the same cell, or within one
        out, ch = sum_channels(weak(3.5, (1, 1)), weak(3.0, rc), 6.0, it.focus_of, agree_cells=1)
        assert ch == "place" and out.novelty == pytest.approx(6.5), rc
    # what the other channel shows at the leader's place counts, at most its novelty, less its offset
    out, _ = sum_channels(weak(3.5, (1, 1)), weak(3.0, (4, 6), rest=1.5), 6.0, it.focus_of, agree_cells=1)
    assert out.novelty == pytest.approx(5.0)
    bg = weak(9.0, (1, 2))
    out, ch = sum_channels(weak(1.0, (4, 6)), weak(2.0, (1, 1)), 6.0, it.focus_of, [(bg, "background", 3.0)],
                           agree_cells=1)
    assert ch == "background" and out.novelty == pytest.approx(6.0 + 2.0 + 0.0)
    with pytest.raises(ValueError, match="agree_cells"):
        ChangeChannel(NoveltyInterpreter(), 32, combine="sum", agree_cells=-2)


def test_combine_mode_is_checked():
    from hybridfocus.focus.change import ChangeChannel
    from hybridfocus.focus.novelty import NoveltyInterpreter

    with pytest.raises(ValueError, match="combine"):
        ChangeChannel(NoveltyInterpreter(), 32, combine="mean")


def test_an_unregistered_frame_has_no_change_and_a_turn_starts_the_background_again():
    from hybridfocus.focus import NoveltyInterpreter
    from hybridfocus.focus.change import ChangeChannel

    rng = np.random.default_rng(5)
    base = _texture(6)
    chan = ChangeChannel(NoveltyInterpreter(warmup_s=0.0, warmup_frames=3), 32, combine="sum", background=True)
    unregistered = {4, 7, 8}  # a turn of one frame, then one of two
    registered_before = {}
    for i in range(11):
        img = np.clip(base.astype(np.int16) + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8)
        chan.observe(i, img, np.zeros(2), np.zeros(2), registered=i not in unregistered)
        maps = chan._maps[i]
        registered_before[i] = chan.background.n_registered_
        if i in (5, 9):  # the first frame after a turn starts the background again: nothing to compare with
            assert maps["change"] is not None and np.isnan(maps["background"]).all()
        if i in unregistered:  # not scored, not learnt
            assert maps["change"] is None and maps["background"] is None
        elif i >= 1 and i not in (5, 9):  # 5 and 9 start the background again
            assert maps["change"] is not None and np.isfinite(maps["background"]).mean() > 0.8
    assert registered_before[4] == 0 and registered_before[6] == 1  # every place forgotten
    assert registered_before[7] == registered_before[8] == 0
    assert np.isfinite(chan._maps[10]["background"]).mean() > 0.8 and chan.background.n_registered_ == 1


def test_a_masked_vote_finds_what_else_is_new():
    """Two channels see a known object (left) more than a new one (right); with the known object's
    cells masked out of both, the vote's focus is the new one, and with everything masked there
    is none."""
    from hybridfocus.focus.novelty import NoveltyInterpreter

    def channel(known_z, new_z):
        z = np.zeros((6, 8))
        z[2, 1], z[3, 6] = known_z, new_z
        acc = z > 2.0
        return Interpretation(focus=FocusPoint.none(7), accepted=acc, volume=z, novelty=float(z.max()), cell_size_px=32)

    place, background = channel(6.0, 4.0), channel(12.0, 9.0)
    focus_of = NoveltyInterpreter(focus_group="peak").focus_of
    interp, name = sum_channels(place, None, 6.0, focus_of, [(background, "background", 3.0)], 1)
    assert name == "background" and interp.focus.has_focus
    np.testing.assert_array_equal(interp.focus.region_cells, [[2, 1]])
    known = np.zeros((6, 8), bool)
    known[1:4, 0:3] = True
    masked = [mask_interpretation(i, known) for i in (place, background)]
    assert masked[1].novelty == 9.0 and not masked[1].accepted[known].any() and np.isnan(masked[1].volume[2, 1])
    interp2, name2 = sum_channels(masked[0], None, 6.0, focus_of, [(masked[1], "background", 3.0)], 1)
    assert name2 == "background"
    np.testing.assert_array_equal(interp2.focus.region_cells, [[3, 6]])
    assert interp2.novelty == pytest.approx((9.0 - 3.0) + 4.0)
    everything = [mask_interpretation(i, np.ones((6, 8), bool)) for i in (place, background)]
    interp3, name3 = sum_channels(everything[0], None, 6.0, focus_of, [(everything[1], "background", 3.0)], 1)
    assert name3 is None and not interp3.focus.has_focus
    assert mask_interpretation(None, known) is None


def test_what_the_mask_leaves_out_no_longer_competes_for_the_isolation():
    """Two things stand out equally (z 21 and 20, far apart): neither stands alone, so the
    interpreter's novelty is capped at 1 + 4 - 2 = 3, under a gate of 4. With one of them masked
    (a known object) and the interpreter's ``isolation_z``, the other's novelty is recomputed
    among the cells left and is its own z; without ``isolation_z``, the cap stays."""
    from hybridfocus.focus.novelty import NoveltyInterpreter

    it = NoveltyInterpreter(gate_z=4.0, cell_z=2.0, isolation_z=2.0, warmup_frames=1, warmup_s=0.0)
    rng = np.random.default_rng(0)
    for t in range(3):
        it.interpret_scores(rng.normal(0.0, 1.0, (6, 8)), 32, t)
    score = rng.normal(0.0, 1.0, (6, 8)) * 0.2
    score[1, 1], score[4, 6] = 21.0, 20.0
    interp = it.interpret_scores(score * it.sigma_ + it.mean_, 32, 9)
    assert interp.novelty == pytest.approx(1.0 + 4.0 - 2.0, abs=0.05) and not interp.focus.has_focus
    known = np.zeros((6, 8), bool)
    known[0:3, 0:3] = True
    alone = mask_interpretation(interp, known, isolation_z=2.0)
    assert alone.novelty == pytest.approx(20.0, abs=0.05)
    assert mask_interpretation(interp, known).novelty == pytest.approx(interp.novelty)
    nothing = mask_interpretation(interp, np.zeros((6, 8), bool), isolation_z=2.0)
    assert nothing.novelty == pytest.approx(interp.novelty)  # an empty mask changes nothing
